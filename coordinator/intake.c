/* intake.c: the results of a farm run: each RESULT checked against its job record (kind,
 * scene, part sizes, then every value: job_kinds.c), accepted into a batch, and the batch
 * written to the cache in one transaction, vertex results gathered into the cache's fixed
 * chunks (chunks.h). The scheduler (farm.h) says which answers count. */
#include "runtime_impl.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Checks a RESULT against job j: kind, scene, the parts' count and sizes, then their values
 * (bits past the direction count zero, floats finite, pixels valid). Returns PRT_OK or
 * PRT_ERR_PROTOCOL with err set. */
static prt_rc_t check_result(const bake_t *b, size_t j, const prt_msg_result_t *r, prt_err_t *err)
{
    const job_t *job = &b->jobs[j];
    const job_ops_t *ops = job_ops(job->kind);
    uint64_t len[2] = {0, 0};
    ops->sizes(b, job, len);
    if (r->kind != job_wire_kind(b, job))
        return prt_err_set(err, PRT_ERR_PROTOCOL, "result of job %zu is of kind %s, expected %s",
                           j, prt_proto_job_kind_name(r->kind),
                           prt_proto_job_kind_name(job_wire_kind(b, job)));
    if (memcmp(r->scene_hash, b->scene_hash, sizeof b->scene_hash))
        return prt_err_set(err, PRT_ERR_PROTOCOL, "result of job %zu names another scene", j);
    if (r->part_count != ops->parts || r->part_len[0] != len[0] ||
        (ops->parts == 2 && r->part_len[1] != len[1]))
        return prt_err_set(err, PRT_ERR_PROTOCOL, "result of job %zu has %u parts of %llu and "
                           "%llu bytes, expected %u of %llu and %llu", j, r->part_count,
                           (unsigned long long)r->part_len[0],
                           (unsigned long long)(r->part_count > 1 ? r->part_len[1] : 0),
                           ops->parts, (unsigned long long)len[0], (unsigned long long)len[1]);
    const uint8_t *const part[2] = {r->parts[0], ops->parts == 2 ? r->parts[1] : NULL};
    return ops->check(b, j, job, part, len, err);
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
    for (int a = 0; a < BATCH_ARTIFACTS; a++) b->batch_n[a] = 0;
    prt_rc_t rc = b->fatal.rc;
    for (size_t k = 0; !rc && k < b->pending_count; k++) {
        pending_t *p = &b->pending[k];
        const job_t *job = &b->jobs[p->job];
        const uint8_t *const part[2] = {pending_part(p, 0), pending_part(p, 1)};
        rc = job_ops(job->kind)->take(b, job, part);
    }
    if (!rc) {
        prt_cache_batch_t all[BATCH_ARTIFACTS] = {
            [BATCH_BITS] = {b->plan->occlusion_key, b->batch[BATCH_BITS], b->batch_n[BATCH_BITS]},
            [BATCH_COEFFS] = {b->plan->transfer_key, b->batch[BATCH_COEFFS],
                              b->batch_n[BATCH_COEFFS]},
            [BATCH_TRACE] = {b->trace ? b->trace->key : NULL, b->batch[BATCH_TRACE],
                             b->batch_n[BATCH_TRACE]},
            [BATCH_REFERENCE] = {b->ref ? b->ref->key : NULL, b->batch[BATCH_REFERENCE],
                                 b->batch_n[BATCH_REFERENCE]}};
        rc = prt_cache_put_batch(b->cache, all, BATCH_ARTIFACTS, NULL);
        uint64_t lost = 0;
        if (rc && runtime_cache_heal(b, &lost, NULL) &&
            !(rc = prt_cache_put_batch(b->cache, all, BATCH_ARTIFACTS, NULL)) && lost)
            prt_err_set(&b->fatal, PRT_ERR_CACHE, "%llu rows of the malformed cache did not "
                        "read; the same command again computes what they held",
                        (unsigned long long)lost);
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

void intake_hold(pending_t *p, size_t j, const prt_msg_result_t *r, zmq_msg_t *parts, int n)
{
    p->job = j;
    p->rays = r->rays;
    p->bytes = r->part_len[0] + (r->part_count > 1 ? r->part_len[1] : 0);
    for (int k = 0; k < 2; k++)
        locate(parts, n, k < r->part_count ? r->parts[k] : NULL, &p->frame[k], &p->offset[k]);
    for (int i = 0; i < n; i++) {
        zmq_msg_init(&p->parts[i]);
        zmq_msg_move(&p->parts[i], &parts[i]);
    }
    p->part_count = n;
}

void intake_add_held(bake_t *b, pending_t *held)
{
    if (b->pending_count == 0) b->pending_since = prt_clock_ms();
    pending_t *p = &b->pending[b->pending_count++];
    *p = *held;
    for (int i = 0; i < held->part_count; i++) {
        zmq_msg_init(&p->parts[i]);
        zmq_msg_move(&p->parts[i], &held->parts[i]);
    }
    held->part_count = 0;
    b->pending_bytes += p->bytes;
    if (b->pending_count == b->batch_max || b->pending_bytes >= BATCH_BYTES) intake_flush(b);
}

/* Takes the accepted result r of job j into the batch: moves the message's frames (parts,
 * n of them) there, leaving parts empty. Writes the batch when it is full. */
static void add_pending(bake_t *b, size_t j, const prt_msg_result_t *r, zmq_msg_t *parts, int n)
{
    if (b->pending_count == 0) b->pending_since = prt_clock_ms();
    pending_t *p = &b->pending[b->pending_count++];
    intake_hold(p, j, r, parts, n);
    b->pending_bytes += p->bytes;
    if (b->pending_count == b->batch_max || b->pending_bytes >= BATCH_BYTES) intake_flush(b);
}

void intake_result(bake_t *b, int w, const prt_msg_result_t *r, const char *who,
                   zmq_msg_t *parts, int n)
{
    size_t j;
    prt_err_t err = {0};
    if (!farm_job_lookup(b->farm, r->job_id, &j)) {
        if (farm_job_of_last_run(b->farm, r->job_id)) { /* the batch's previous asset */
            b->duplicates++;
            return;
        }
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
        if (verify_result(b, w, j, r, parts, n)) break; /* held for a check */
        add_pending(b, j, r, parts, n);
        verify_settle(b);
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

