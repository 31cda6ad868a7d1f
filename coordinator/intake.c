/* intake.c: the results of a farm run: each RESULT checked against its job record (kind,
 * scene, part sizes, then every value), accepted into a batch, and the batch written to the
 * cache in one transaction, vertex results gathered into the cache's fixed chunks
 * (chunks.h). The scheduler (farm.h) says which answers count. */
#include "runtime_impl.h"

#include "trace.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Checks the one part of a trace band's RESULT: each pixel a miss (no triangle, t infinite)
 * or a hit on a triangle of the mesh at a finite t >= 0, barycentrics finite, direction
 * finite and of unit length. PRT_OK or PRT_ERR_PROTOCOL. */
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

/* Checks n floats of a result part: finite (an exponent field not all ones) and, with
 * nonnegative, >= 0. Loaded a word at a time where they lie (a frame need not be aligned).
 * PRT_OK or PRT_ERR_PROTOCOL naming what. */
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

/* Checks that no vertex of an occlusion RESULT has bits past the direction count. */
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
                               "past direction %zu", j, (unsigned long long)(job->begin + v), D);
    }
    return PRT_OK;
}

/* Checks a RESULT against job j: kind, scene, the parts' count and sizes, then their values
 * (bits past the direction count zero, floats finite, pixels valid). Returns PRT_OK or
 * PRT_ERR_PROTOCOL with err set. */
static prt_rc_t check_result(const bake_t *b, size_t j, const prt_msg_result_t *r, prt_err_t *err)
{
    static const uint16_t wire_kind[] = {PRT_JOB_OCCLUSION, PRT_JOB_COEFFS, PRT_JOB_TRACE_TILE,
                                         PRT_JOB_REFERENCE_TILE};
    const job_t *job = &b->jobs[j];
    uint64_t len[2] = {0, 0}, V = job->end - job->begin;
    unsigned parts = 1;
    prt_msg_tile_t tile = {0};
    switch (job->kind) {
    case JOB_OCCLUSION:
        parts = 2;
        len[0] = V * b->plan->stride_words * 8;
        len[1] = V * b->plan->coeff_count * 4;
        break;
    case JOB_COEFFS:
        len[0] = V * b->plan->coeff_count * 4;
        break;
    case JOB_TRACE:
    case JOB_REFERENCE:
        band_tile(b, job, &tile);
        len[0] = (uint64_t)tile.w * tile.h * (job->kind == JOB_TRACE ? PRT_PROTO_TRACE_PIXEL_SIZE
                                                                     : PRT_PROTO_REFERENCE_PIXEL_SIZE);
        break;
    }
    if (r->kind != wire_kind[job->kind])
        return prt_err_set(err, PRT_ERR_PROTOCOL, "result of job %zu is of kind %s, expected %s",
                           j, prt_proto_job_kind_name(r->kind),
                           prt_proto_job_kind_name(wire_kind[job->kind]));
    if (memcmp(r->scene_hash, b->scene_hash, sizeof b->scene_hash))
        return prt_err_set(err, PRT_ERR_PROTOCOL, "result of job %zu names another scene", j);
    if (r->part_count != parts || r->part_len[0] != len[0] ||
        (parts == 2 && r->part_len[1] != len[1]))
        return prt_err_set(err, PRT_ERR_PROTOCOL, "result of job %zu has %u parts of %llu and "
                           "%llu bytes, expected %u of %llu and %llu", j, r->part_count,
                           (unsigned long long)r->part_len[0],
                           (unsigned long long)(r->part_count > 1 ? r->part_len[1] : 0), parts,
                           (unsigned long long)len[0], (unsigned long long)len[1]);
    switch (job->kind) {
    case JOB_OCCLUSION: {
        prt_rc_t rc = check_bits(b, j, job, r->parts[0], err);
        return rc ? rc : check_floats(j, r->parts[1], len[1] / 4, false, "a coefficient", err);
    }
    case JOB_COEFFS:
        return check_floats(j, r->parts[0], len[0] / 4, false, "a coefficient", err);
    case JOB_TRACE:
        return check_trace_pixels(b, j, &tile, r->parts[0], err);
    case JOB_REFERENCE:
        return check_floats(j, r->parts[0], len[0] / 4, true, "a pixel", err);
    }
    return PRT_OK;
}

/* Where the bytes at ptr lie among parts[1..n-1]: *frame (-1 for NULL) and *offset. */
static void locate(const zmq_msg_t *parts, int n, const uint8_t *ptr, int *frame, size_t *offset)
{
    *frame = -1;
    *offset = 0;
    for (int i = 1; ptr && i < n; i++) {
        const uint8_t *d = zmq_msg_data((zmq_msg_t *)&parts[i]);
        size_t len = zmq_msg_size((zmq_msg_t *)&parts[i]);
        if (ptr >= d && ptr < d + len) {
            *frame = i;
            *offset = (size_t)(ptr - d);
            return;
        }
    }
}

static const uint8_t *pending_part(pending_t *p, int k)
{
    if (p->frame[k] < 0) return NULL;
    return (const uint8_t *)zmq_msg_data(&p->parts[p->frame[k]]) + p->offset[k];
}

/* Writes the batch of accepted results to the cache, chunk by chunk: one transaction for
 * the whole batch, every artifact. A vertex job's chunks are gathered by the artifacts'
 * chunkings (a chunk shared with a job of a later batch waits for it). Then marks the jobs
 * done. On a failure, or when the bake is failing already, nothing is marked done (b->fatal
 * says why). Frees the batch's frames whatever happens. */
void intake_flush(bake_t *b)
{
    if (b->pending_count == 0) return;
    size_t nb = 0, nc = 0, nt = 0, nr = 0;
    prt_rc_t rc = b->fatal.rc;
    for (size_t k = 0; !rc && k < b->pending_count; k++) {
        pending_t *p = &b->pending[k];
        const job_t *job = &b->jobs[p->job];
        size_t n = 0;
        switch (job->kind) {
        case JOB_OCCLUSION:
            rc = chunks_add(b->occ_chunks, job->begin, job->end, pending_part(p, 0),
                            b->batch_bits + nb, &n, &b->fatal);
            nb += n;
            if (!rc)
                rc = chunks_add(b->coeff_chunks, job->begin, job->end, pending_part(p, 1),
                                b->batch_coeffs + nc, &n, &b->fatal);
            nc += n;
            break;
        case JOB_COEFFS:
            rc = chunks_add(b->coeff_chunks, job->begin, job->end, pending_part(p, 0),
                            b->batch_coeffs + nc, &n, &b->fatal);
            nc += n;
            break;
        case JOB_TRACE:
        case JOB_REFERENCE: {
            prt_msg_tile_t tile;
            band_tile(b, job, &tile);
            size_t pixels = (size_t)tile.w * tile.h;
            if (job->kind == JOB_TRACE)
                b->batch_trace[nt++] = (prt_cache_chunk_t){job->band, pending_part(p, 0),
                                                           pixels * PRT_PROTO_TRACE_PIXEL_SIZE};
            else
                b->batch_ref[nr++] = (prt_cache_chunk_t){job->band, pending_part(p, 0),
                                                         pixels * PRT_PROTO_REFERENCE_PIXEL_SIZE};
            break;
        }
        }
    }
    if (!rc) {
        prt_cache_batch_t all[4] = {{b->plan->occlusion_key, b->batch_bits, nb},
                                    {b->plan->transfer_key, b->batch_coeffs, nc},
                                    {b->trace ? b->trace->key : NULL, b->batch_trace, nt},
                                    {b->ref ? b->ref->key : NULL, b->batch_ref, nr}};
        rc = prt_cache_put_batch(b->cache, all, 4, NULL);
        if (rc) prt_err_set(&b->fatal, rc, "%s", prt_cache_errmsg(b->cache));
    }
    if (b->occ_chunks) chunks_release(b->occ_chunks);
    if (b->coeff_chunks) chunks_release(b->coeff_chunks);
    for (size_t k = 0; k < b->pending_count; k++) {
        pending_t *p = &b->pending[k];
        const job_t *job = &b->jobs[p->job];
        if (!rc) {
            farm_job_done(b->farm, p->job);
            b->rays += p->rays;
            if (p->job < b->bake_jobs) {
                b->vertices_done += job->end - job->begin;
                if (b->job_count > b->bake_jobs && b->vertices_done == b->plan->mesh->vertex_count)
                    b->stage = b->trace_jobs ? "tracing" : "integrating";
            }
        }
        for (int i = 0; i < p->part_count; i++) zmq_msg_close(&p->parts[i]);
        p->part_count = 0;
    }
    b->pending_count = 0;
    b->pending_bytes = 0;
}

/* Takes the accepted result r of job j into the batch: moves the message's frames (parts,
 * n of them) there, leaving parts empty. Writes the batch when it is full. */
static void add_pending(bake_t *b, size_t j, const prt_msg_result_t *r, zmq_msg_t *parts, int n)
{
    if (b->pending_count == 0) b->pending_since = prt_clock_ms();
    pending_t *p = &b->pending[b->pending_count++];
    p->job = j;
    p->rays = r->rays;
    for (int k = 0; k < 2; k++)
        locate(parts, n, k < r->part_count ? r->parts[k] : NULL, &p->frame[k], &p->offset[k]);
    for (int i = 0; i < n; i++) {
        zmq_msg_init(&p->parts[i]);
        zmq_msg_move(&p->parts[i], &parts[i]);
    }
    p->part_count = n;
    b->pending_bytes += r->part_len[0] + (r->part_count > 1 ? r->part_len[1] : 0);
    if (b->pending_count == b->batch_max || b->pending_bytes >= BATCH_BYTES) intake_flush(b);
}

void intake_result(bake_t *b, int w, const prt_msg_result_t *r, const char *who,
                   zmq_msg_t *parts, int n)
{
    size_t j;
    prt_err_t err = {0};
    if (!farm_job_lookup(b->farm, r->job_id, &j)) {
        char why[1200];
        snprintf(why, sizeof why, "%s: result for unknown job id %llu", who,
                 (unsigned long long)r->job_id);
        log_drop(b, why);
        return;
    }
    if (check_result(b, j, r, &err) != PRT_OK) {
        char why[1200];
        snprintf(why, sizeof why, "%s: %s", who, err.msg);
        log_drop(b, why);
        logf_line(b, "%s sent a malformed result: it gets no more jobs", who);
        farm_worker_drop(b->farm, w, "sent a malformed result");
        return;
    }
    switch (farm_result(b->farm, w, j)) {
    case FARM_ACCEPT:
        add_pending(b, j, r, parts, n);
        break;
    case FARM_DUPLICATE:
        b->duplicates++;
        break;
    case FARM_NOT_HELD: {
        char why[1200];
        snprintf(why, sizeof why, "%s: result for job %zu it does not hold", who, j);
        log_drop(b, why);
        break;
    }
    }
}

