/* trace.c: the trace kernel, rays cast in batches of one tile row. */
#include "trace.h"

#include <math.h>

#define TRACE_BATCH 64

prt_rc_t prt_trace_tile(const prt_camera_t *cam, const prt_accel_t *accel,
                        const prt_tile_t *tile, prt_trace_pixel_t *out, prt_err_t *err)
{
    prt_camera_frame_t frame;
    prt_rc_t rc = prt_camera_frame(cam, &frame, err);
    if (rc != PRT_OK)
        return rc;
    if (tile->w == 0 || tile->h == 0 || tile->x0 >= cam->width || tile->y0 >= cam->height ||
        tile->w > cam->width - tile->x0 || tile->h > cam->height - tile->y0)
        return prt_err_set(err, PRT_ERR_ARG, "tile %ux%u at (%u, %u) is empty or outside the %ux%u image",
                           tile->w, tile->h, tile->x0, tile->y0, cam->width, cam->height);
    prt_ray_t rays[TRACE_BATCH];
    prt_hit_t hits[TRACE_BATCH];
    for (uint32_t y = 0; y < tile->h; y++) {
        for (uint32_t x = 0; x < tile->w; x += TRACE_BATCH) {
            uint32_t n = tile->w - x < TRACE_BATCH ? tile->w - x : TRACE_BATCH;
            for (uint32_t i = 0; i < n; i++) {
                prt_camera_ray(&frame, tile->x0 + x + i + 0.5, tile->y0 + y + 0.5, rays[i].org, rays[i].dir);
                rays[i].tnear = 0.0f;
                rays[i].tfar = INFINITY;
            }
            prt_accel_intersect_batch(accel, rays, n, hits);
            prt_trace_pixel_t *row = out + (size_t)y * tile->w + x;
            for (uint32_t i = 0; i < n; i++) {
                row[i].triangle = hits[i].triangle;
                row[i].u = hits[i].u;
                row[i].v = hits[i].v;
                row[i].t = hits[i].triangle == PRT_NO_HIT ? INFINITY : hits[i].t;
                for (int k = 0; k < 3; k++)
                    row[i].dir[k] = rays[i].dir[k];
            }
        }
    }
    return PRT_OK;
}
