/* view_data.h: what `view` serves, built once before serving and read-only after: the page's
 * files from the web folder and the data endpoints of one mesh, its occlusion coefficients
 * and its maps, each a little-endian binary body, with a JSON manifest naming them
 * (docs/viewer.md lists the formats). */
#ifndef PRT_VIEW_DATA_H
#define PRT_VIEW_DATA_H

#include "envmap.h"
#include "http_server.h"
#include "mesh.h"
#include "prt_error.h"

#include <stddef.h>

#define VIEW_MAX_MAPS 16          /* most --env maps */
#define VIEW_PREVIEW_WIDTH 512    /* the background preview of a map: lat-long, RGB floats */
#define VIEW_PREVIEW_HEIGHT 256

/* One body served. */
typedef struct view_blob {
    char path[64];    /* its route */
    const char *type; /* its Content-Type */
    void *data;       /* its bytes, owned */
    size_t size;      /* how many */
} view_blob_t;

/* Everything served, and the manifest's parts gathered on the way. */
typedef struct view_data {
    view_blob_t blobs[HTTP_MAX_ROUTES]; /* the bodies */
    size_t count;                       /* how many */
    char maps_json[8192];               /* the manifest's "maps" entries so far */
} view_data_t;

/* Reads the page's files (index.html served at "/", viewer.js, viewer.css,
 * relight_worker.js) from web_dir.
 * PRT_OK, or PRT_ERR_IO naming the file. */
prt_rc_t view_data_add_page(view_data_t *d, const char *web_dir, prt_err_t *err);

/* Loads the map at path, projects it to degree L (prt_envmap_project_auto, unturned) and adds
 * map index's coefficients (3 (L+1)^2 float64, channel-major) and its lat-long preview.
 * PRT_OK, or the loader's code with err set. */
prt_rc_t view_data_add_map(view_data_t *d, int index, const char *path,
                           prt_env_mapping_t mapping, int L, prt_err_t *err);

/* Adds the mesh (positions, normals: V x 3 float32; indices: T x 3 uint32), the coefficients
 * (V x stride float32, taken: freed with d) and the manifest. PRT_OK or PRT_ERR_NOMEM. */
prt_rc_t view_data_add_mesh(view_data_t *d, const prt_mesh_t *mesh, int L, float *coeffs,
                            size_t stride, prt_err_t *err);

/* The routes of everything added, into routes (HTTP_MAX_ROUTES); returns their count. This
 * function can't fail. */
size_t view_data_routes(const view_data_t *d, http_route_t *routes);

/* Frees every body and zeroes *d. Safe twice. This function can't fail. */
void view_data_clear(view_data_t *d);

#endif
