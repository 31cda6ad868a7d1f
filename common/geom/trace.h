/* trace.h: the trace kernel: one primary ray per pixel of an image tile from a pinhole
 * camera, keeping what shading needs (METHOD.md section 7, step 3). A kernel: it takes a
 * camera, an accel and a tile and fills the caller's buffer; it knows nothing of jobs,
 * sockets or the cache. */
#ifndef PRT_TRACE_H
#define PRT_TRACE_H

#include "accel.h"
#include "camera.h"
#include "prt_error.h"

#include <stdint.h>

/* A rectangle of pixels: columns [x0, x0 + w), rows [y0, y0 + h), row 0 at the top. */
typedef struct prt_tile {
    uint32_t x0; /* first column */
    uint32_t y0; /* first row */
    uint32_t w;  /* number of columns */
    uint32_t h;  /* number of rows */
} prt_tile_t;

/* What a pixel's ray found: 28 bytes. */
typedef struct prt_trace_pixel {
    uint32_t triangle; /* the hit triangle, PRT_NO_HIT on a miss */
    float u;           /* barycentric weight of the triangle's V1 (0 on a miss) */
    float v;           /* barycentric weight of V2 (0 on a miss) */
    float t;           /* distance from the eye to the hit (the ray is unit length); INFINITY on a miss */
    float dir[3];      /* unit ray direction, kept on a miss too (the environment is looked up there) */
} prt_trace_pixel_t;

/* Traces the tile: out[(y - y0) * w + (x - x0)] for each pixel (x, y) of the tile, its ray
 * through the pixel centre, tnear 0, unbounded. Returns PRT_OK, or PRT_ERR_ARG (bad camera,
 * empty tile, tile not inside the image) with a message and out untouched. */
prt_rc_t prt_trace_tile(const prt_camera_t *cam, const prt_accel_t *accel,
                        const prt_tile_t *tile, prt_trace_pixel_t *out, prt_err_t *err);

#endif
