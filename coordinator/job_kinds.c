/* job_kinds.c: what each kind of job is on its way through the runtime, behind one tag
 * (job_t.kind): the JOB it goes out as, the sizes and values its RESULT must have, and the
 * artifact chunks the result fills. runtime.c sends, intake.c checks and writes through it. */
#include "runtime_impl.h"

#include "trace.h"

#include <math.h>
#include <string.h>

/* ---- the checks of a result's values -------------------------------------------------- */

/* Each pixel of a trace band a miss (no triangle, t infinite) or a hit on a triangle of the
 * mesh at a finite t >= 0, barycentrics finite, direction finite and of unit length. */
static prt_rc_t check_trace_pixels(const bake_t *b, size_t j, const prt_msg_tile_t *tile,
                                   const uint8_t *data, prt_err_t *err)
{
    uint64_t pixels = (uint64_t)tile->w * tile->h, T = b->plan->mesh->triangle_count;
    for (uint64_t k = 0; k < pixels; k++) {
        prt_trace_pixel_t px;
        memcpy(&px, data + k * sizeof px, sizeof px);
        double d2 = (double)px.dir[0] * px.dir[0] + (double)px.dir[1] * px.dir[1] +
                    (double)px.dir[2] * px.dir[2];
        bool hit = px.triangle != PRT_NO_HIT;
        bool ok = isfinite(px.u) && isfinite(px.v) && fabs(d2 - 1) < 1e-3 &&
                  (hit ? px.triangle < T && isfinite(px.t) && px.t >= 0
                       : px.t == INFINITY && px.u == 0 && px.v == 0);
        if (!ok)
            return prt_err_set(err, PRT_ERR_PROTOCOL, "result of job %zu: pixel (%llu, %llu) is "
                               "not a valid hit or miss", j,
                               (unsigned long long)(tile->x0 + k % tile->w),
                               (unsigned long long)(tile->y0 + k / tile->w));
    }
    return PRT_OK;
}

/* n floats finite (an exponent field not all ones) and, with nonnegative, >= 0; loaded a
 * word at a time where they lie (a frame need not be aligned). */
static prt_rc_t check_floats(size_t j, const uint8_t *data, uint64_t n, bool nonnegative,
                             const char *what, prt_err_t *err)
{
    for (uint64_t k0 = 0; k0 < n; k0 += 1024) {
        size_t m = n - k0 < 1024 ? (size_t)(n - k0) : 1024;
        uint32_t bad = 0;
        for (size_t k = 0; k < m; k++) {
            uint32_t word;
            memcpy(&word, data + 4 * (k0 + k), 4);
            bad |= (word & 0x7f800000u) == 0x7f800000u;
            if (nonnegative) bad |= (word >> 31) & (word != 0x80000000u);
        }
        if (bad)
            return prt_err_set(err, PRT_ERR_PROTOCOL, "result of job %zu: %s near value %llu is "
                               "%s", j, what, (unsigned long long)k0,
                               nonnegative ? "negative or not finite" : "not finite");
    }
    return PRT_OK;
}

/* No vertex of an occlusion result has bits past the direction count. */
static prt_rc_t check_bits(const bake_t *b, size_t j, const job_t *job, const uint8_t *bits,
                           prt_err_t *err)
{
    size_t D = b->plan->samples.count, stride = b->plan->stride_words;
    if (D % 64 == 0) return PRT_OK;
    uint64_t pad = ~((UINT64_C(1) << (D % 64)) - 1);
    for (uint64_t v = 0; v < job->end - job->begin; v++) {
        uint64_t word;
        memcpy(&word, bits + (v * stride + stride - 1) * 8, 8);
        if (word & pad)
            return prt_err_set(err, PRT_ERR_PROTOCOL, "result of job %zu: vertex %llu has bits "
                               "past direction %zu", j,
                               (unsigned long long)job_vertex(b, job, v), D);
    }
    return PRT_OK;
}

/* ---- vertex jobs: OCCLUSION (bits and coefficients), COEFFS (coefficients of cached bits) */

static void vertex_encode(const bake_t *b, const job_t *job, prt_msg_job_t *msg)
{
    msg->vertex_begin = job->begin;
    msg->vertex_end = job->end;
    if (b->order && job->kind == JOB_OCCLUSION) {
        uint8_t *p = b->job_list;
        for (uint64_t i = 0; i < job->end - job->begin; i++, p += 4) {
            uint32_t v = b->order[job->begin + i];
            p[0] = (uint8_t)v, p[1] = (uint8_t)(v >> 8), p[2] = (uint8_t)(v >> 16);
            p[3] = (uint8_t)(v >> 24);
        }
        msg->vertices = b->job_list;
        msg->vertices_len = 4 * (job->end - job->begin);
    }
    if (job->kind == JOB_COEFFS) {
        msg->bits = (const uint8_t *)b->job_bits;
        msg->bits_len = (job->end - job->begin) * b->plan->stride_words * 8;
    }
}

static void occlusion_sizes(const bake_t *b, const job_t *job, uint64_t len[2])
{
    len[0] = (job->end - job->begin) * b->plan->stride_words * 8;
    len[1] = (job->end - job->begin) * b->plan->coeff_count * 4;
}

static void coeffs_sizes(const bake_t *b, const job_t *job, uint64_t len[2])
{
    len[0] = (job->end - job->begin) * b->plan->coeff_count * 4;
}

static prt_rc_t occlusion_check(const bake_t *b, size_t j, const job_t *job,
                                const uint8_t *const part[2], const uint64_t len[2],
                                prt_err_t *err)
{
    prt_rc_t rc = check_bits(b, j, job, part[0], err);
    return rc ? rc : check_floats(j, part[1], len[1] / 4, false, "a coefficient", err);
}

static prt_rc_t coeffs_check(const bake_t *b, size_t j, const job_t *job,
                             const uint8_t *const part[2], const uint64_t len[2], prt_err_t *err)
{
    (void)b, (void)job;
    return check_floats(j, part[0], len[0] / 4, false, "a coefficient", err);
}

/* Adds the chunks of artifact a that the vertex range's part completes to the batch. */
static prt_rc_t vertex_take_part(bake_t *b, const job_t *job, batch_artifact_t a,
                                 chunks_t *chunks, const uint8_t *part)
{
    size_t n = 0;
    prt_cache_chunk_t *out = b->batch[a] + b->batch_n[a];
    prt_rc_t rc = b->order ? chunks_add_list(chunks, b->order + job->begin, job->end - job->begin,
                                             part, out, &n, &b->fatal)
                           : chunks_add(chunks, job->begin, job->end, part, out, &n, &b->fatal);
    b->batch_n[a] += n;
    return rc;
}

static prt_rc_t occlusion_take(bake_t *b, const job_t *job, const uint8_t *const part[2])
{
    prt_rc_t rc = vertex_take_part(b, job, BATCH_BITS, b->occ_chunks, part[0]);
    return rc ? rc : vertex_take_part(b, job, BATCH_COEFFS, b->coeff_chunks, part[1]);
}

static prt_rc_t coeffs_take(bake_t *b, const job_t *job, const uint8_t *const part[2])
{
    return vertex_take_part(b, job, BATCH_COEFFS, b->coeff_chunks, part[0]);
}

/* ---- band jobs: TRACE (primary rays), REFERENCE (the integrated image) ----------------- */

static void trace_encode(const bake_t *b, const job_t *job, prt_msg_job_t *msg)
{
    msg->camera = *band_tile(b, job, &msg->tile);
}

static void reference_encode(const bake_t *b, const job_t *job, prt_msg_job_t *msg)
{
    msg->camera = *band_tile(b, job, &msg->tile);
    memcpy(msg->env_hash, b->ref->env.env_hash, sizeof msg->env_hash);
    msg->spp = b->ref->spp;
    msg->shininess = b->ref->shininess;
    msg->seed = b->ref->seed;
    msg->sampler = (uint32_t)b->ref->sampler;
}

static uint64_t band_bytes(const bake_t *b, const job_t *job)
{
    prt_msg_tile_t tile;
    band_tile(b, job, &tile);
    return (uint64_t)tile.w * tile.h *
           (job->kind == JOB_TRACE ? PRT_PROTO_TRACE_PIXEL_SIZE : PRT_PROTO_REFERENCE_PIXEL_SIZE);
}

static void band_sizes(const bake_t *b, const job_t *job, uint64_t len[2])
{
    len[0] = band_bytes(b, job);
}

static prt_rc_t trace_check(const bake_t *b, size_t j, const job_t *job,
                            const uint8_t *const part[2], const uint64_t len[2], prt_err_t *err)
{
    (void)len;
    prt_msg_tile_t tile;
    band_tile(b, job, &tile);
    return check_trace_pixels(b, j, &tile, part[0], err);
}

static prt_rc_t reference_check(const bake_t *b, size_t j, const job_t *job,
                                const uint8_t *const part[2], const uint64_t len[2],
                                prt_err_t *err)
{
    (void)b, (void)job;
    return check_floats(j, part[0], len[0] / 4, true, "a pixel", err);
}

/* A band is one chunk of its artifact, the part as it came. */
static prt_rc_t band_take(bake_t *b, const job_t *job, const uint8_t *const part[2])
{
    batch_artifact_t a = job->kind == JOB_TRACE ? BATCH_TRACE : BATCH_REFERENCE;
    b->batch[a][b->batch_n[a]++] = (prt_cache_chunk_t){job->band, part[0], band_bytes(b, job)};
    return PRT_OK;
}

/* ---- the table ------------------------------------------------------------------------ */

static const job_ops_t kinds[] = {
    [JOB_OCCLUSION] = {PRT_JOB_OCCLUSION, 2, vertex_encode, occlusion_sizes, occlusion_check,
                       occlusion_take},
    [JOB_COEFFS] = {PRT_JOB_COEFFS, 1, vertex_encode, coeffs_sizes, coeffs_check, coeffs_take},
    [JOB_TRACE] = {PRT_JOB_TRACE_TILE, 1, trace_encode, band_sizes, trace_check, band_take},
    [JOB_REFERENCE] = {PRT_JOB_REFERENCE_TILE, 1, reference_encode, band_sizes, reference_check,
                       band_take},
};

const job_ops_t *job_ops(job_kind_t kind)
{
    return &kinds[kind];
}

uint16_t job_wire_kind(const bake_t *b, const job_t *job)
{
    return b->order && job->kind == JOB_OCCLUSION ? PRT_JOB_OCCLUSION_LIST
                                                  : kinds[job->kind].wire_kind;
}
