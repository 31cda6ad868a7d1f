/* vertex_light.h: the vertex light L_v = A(e) c_v (transfer.h) of an image's commands, relit
 * from the cache's coefficients chunk by chunk, for every vertex or only those an image's hits
 * touch, so that what a render holds grows with its image and not with its mesh
 * (docs/operations.md, "Scale"). */
#ifndef PRT_VERTEX_LIGHT_H
#define PRT_VERTEX_LIGHT_H

#include "cache.h"
#include "farm.h"
#include "mesh.h"
#include "prt_error.h"
#include "trace.h"
#include "transfer.h"

#include <stddef.h>
#include <stdint.h>

/* The part of a mesh that an image's hits touch. */
typedef struct image_visible {
    prt_mesh_t mesh;     /* the hit triangles and their corners, each renumbered in ascending
                            order of its number in the whole mesh (positions, normals copied) */
    uint32_t *vertices;  /* mesh.vertex_count: each vertex's number in the whole mesh */
} image_visible_t;

/* Fills *out with the part of mesh the P pixels hit and rewrites each hit pixel's triangle to
 * its number there (misses stay PRT_NO_HIT): shading that part gives the bytes of shading the
 * whole. PRT_OK, PRT_ERR_ARG (a pixel's triangle beyond the mesh: named), PRT_ERR_NOMEM. */
prt_rc_t image_visible_make(const prt_mesh_t *mesh, prt_trace_pixel_t *pixels, size_t P,
                            image_visible_t *out, prt_err_t *err);

/* Frees what *v holds and zeroes it; safe on a zeroed struct and twice. Can't fail. */
void image_visible_free(image_visible_t *v);

/* The light of the `count` vertices of plan in only (ascending; NULL: every vertex, count
 * ignored) at relight's degree into light (count x 3 x N floats, shade.h's layout, row k for
 * only[k]), from the coefficients the cache holds at the lowest degree >= 2L, read chunk by
 * chunk and relit on threads. With keep (render's) and only, their rows come from their seen
 * artifact (seen_store.h) when it is complete, and are kept as one when that pays. PRT_OK,
 * or PRT_ERR_CACHE (none complete, a bad chunk) / PRT_ERR_NOMEM with err set. */
typedef struct image_keep {
    const char *cache_path; /* the cache, opened for writing to keep the rows */
    bool read;              /* out: the rows came from their seen artifact */
    bool kept;              /* out: they were kept as one */
} image_keep_t;

prt_rc_t image_vertex_light(prt_cache_t *cache, const farm_plan_t *plan,
                            const prt_relight_t *relight, int threads, const uint32_t *only,
                            size_t count, image_keep_t *keep, float *light, prt_err_t *err);

/* Takes the light of vertices v0 .. v0 + n - 1 (n x 3 x N floats). PRT_OK goes on; any other
 * code stops the walk and is returned. */
typedef prt_rc_t(image_light_fn)(void *ctx, uint64_t v0, size_t n, const float *light);

/* As image_vertex_light for every vertex, handed to fn a group at a time in vertex order
 * (the whole light is never held). Returns as image_vertex_light, or fn's code. */
prt_rc_t image_vertex_light_each(prt_cache_t *cache, const farm_plan_t *plan,
                                 const prt_relight_t *relight, int threads, image_light_fn *fn,
                                 void *ctx, prt_err_t *err);

#endif
