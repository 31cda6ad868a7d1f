/* simulate.c: the answers of prt-worker --simulate (simulate.h). */
#include "simulate.h"

#include "jobloop.h"
#include "occlusion.h"
#include "sh.h"
#include "trace.h"

#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

/* The parts of a vertex job's result: zero bits (OCCLUSION, OCCLUSION_LIST) and zero
 * coefficients. */
static prt_rc_t vertex_parts(const prt_msg_scene_t *scene, const prt_msg_job_t *j,
                             prt_msg_result_t *r, uint8_t **mem, prt_err_t *e)
{
    if (j->vertex_end > scene->vertex_count || j->vertex_begin > j->vertex_end)
        return prt_err_set(e, PRT_ERR_ARG, "job range %llu..%llu is outside the scene's %u "
                           "vertices", (unsigned long long)j->vertex_begin,
                           (unsigned long long)j->vertex_end, scene->vertex_count);
    size_t V = (size_t)(j->vertex_end - j->vertex_begin);
    size_t bits = V * prt_occlusion_stride(scene->dir_count) * 8;
    size_t coeffs = V * prt_sh_count(2 * (int)scene->degree) * 4;
    if (!(*mem = calloc(1, bits + coeffs)))
        return prt_err_set(e, PRT_ERR_NOMEM, "out of memory for %zu vertices", V);
    unsigned k = 0;
    if (j->kind == PRT_JOB_OCCLUSION || j->kind == PRT_JOB_OCCLUSION_LIST) {
        r->parts[k] = *mem;
        r->part_len[k++] = bits;
    }
    r->parts[k] = *mem + bits;
    r->part_len[k++] = coeffs;
    r->part_count = (uint16_t)k;
    return PRT_OK;
}

/* The part of a tile job's result: misses (no triangle, t infinite, looking down z) for a
 * trace tile, black pixels for a reference tile. */
static prt_rc_t tile_part(const prt_msg_job_t *j, prt_msg_result_t *r, uint8_t **mem,
                          prt_err_t *e)
{
    uint64_t n = (uint64_t)j->tile.w * j->tile.h;
    if (n > JOBLOOP_MAX_TILE_PIXELS)
        return prt_err_set(e, PRT_ERR_UNSUPPORTED, "job %llu: a tile of %llu pixels is above "
                           "this worker's %d", (unsigned long long)j->job_id,
                           (unsigned long long)n, JOBLOOP_MAX_TILE_PIXELS);
    bool trace = j->kind == PRT_JOB_TRACE_TILE;
    size_t size = trace ? sizeof(prt_trace_pixel_t) : PRT_PROTO_REFERENCE_PIXEL_SIZE;
    if (!(*mem = calloc(n ? (size_t)n : 1, size)))
        return prt_err_set(e, PRT_ERR_NOMEM, "out of memory for a tile of %llu pixels",
                           (unsigned long long)n);
    prt_trace_pixel_t miss = {.triangle = PRT_NO_HIT, .t = INFINITY, .dir = {0, 0, 1}};
    for (uint64_t i = 0; trace && i < n; i++) memcpy(*mem + i * size, &miss, size);
    r->parts[0] = *mem;
    r->part_len[0] = n * size;
    r->part_count = 1;
    return PRT_OK;
}

prt_rc_t simulate_result(const prt_msg_scene_t *scene, const uint8_t *scene_hash,
                         const prt_msg_job_t *j, prt_buf_t *buf, prt_err_t *e)
{
    prt_msg_result_t r = {0};
    uint8_t *mem = NULL;
    prt_rc_t rc;
    r.job_id = j->job_id;
    r.kind = j->kind;
    memcpy(r.scene_hash, scene_hash, sizeof r.scene_hash);
    if (j->kind == PRT_JOB_OCCLUSION || j->kind == PRT_JOB_COEFFS ||
        j->kind == PRT_JOB_OCCLUSION_LIST)
        rc = vertex_parts(scene, j, &r, &mem, e);
    else if (j->kind == PRT_JOB_TRACE_TILE || j->kind == PRT_JOB_REFERENCE_TILE)
        rc = tile_part(j, &r, &mem, e);
    else
        rc = prt_err_set(e, PRT_ERR_UNSUPPORTED, "job kind %s is not handled by this worker",
                         prt_proto_job_kind_name(j->kind));
    if (rc == PRT_OK) rc = prt_proto_encode_result(buf, &r, e);
    free(mem);
    return rc;
}
