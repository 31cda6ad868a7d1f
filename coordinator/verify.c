/* verify.c: verified results. A drawn share of the jobs (--verify-fraction) is computed again
 * by another worker before it counts; the answers are compared by digest (results are the
 * same bits on every machine); two that differ go to a third worker, and the worker that
 * disagrees with the other two is quarantined and every result it gave is computed again.
 * The scheduler (farm.h) keeps the checks' queue; docs/operations.md has the rules. */
#include "runtime_impl.h"

#include "rng.h"
#include "sha256.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define VERIFY_WAIT_MS (3 * HEARTBEAT_MS) /* with --bind, how long a check waits for a worker */
#define VERIFY_LOG_LIMIT 10               /* unverified jobs named in the log, one by one */

/* Whether job j is drawn for a check: its wire id (a new random nonce each run) hashed to
 * [0, 1) falls below the fraction; 1 draws every job, 0 none. */
static bool drawn(const bake_t *b, size_t j)
{
    double f = b->o->verify_fraction;
    if (f >= 1) return true;
    if (f <= 0) return false;
    return prt_u01(prt_mix64(farm_job_id(b->farm, j))) < f;
}

prt_rc_t verify_init(bake_t *b, prt_err_t *err)
{
    b->liar = -1;
    if (b->o->verify_fraction <= 0) return PRT_OK;
    b->checks = calloc(b->job_count ? b->job_count : 1, sizeof *b->checks);
    if (!b->checks) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    return PRT_OK;
}

/* Drops the answer a check holds, if any. */
static void drop_held(job_check_t *c)
{
    if (c->held) {
        for (int i = 0; i < c->held->part_count; i++) zmq_msg_close(&c->held->parts[i]);
        free(c->held);
        c->held = NULL;
    }
    c->round = 0;
}

void verify_free(bake_t *b)
{
    for (size_t j = 0; b->checks && j < b->job_count; j++) drop_held(&b->checks[j]);
    free(b->checks);
    b->checks = NULL;
}

/* SHA-256 over the parts of r, each after its length. */
static void result_digest(const prt_msg_result_t *r, uint8_t out[32])
{
    prt_sha256_t h;
    prt_sha256_init(&h);
    for (unsigned k = 0; k < r->part_count; k++) {
        uint64_t len = r->part_len[k];
        prt_sha256_update(&h, &len, sizeof len);
        prt_sha256_update(&h, r->parts[k], (size_t)len);
    }
    prt_sha256_final(&h, out);
}

/* "worker PID@HOST" of slot w. */
static void worker_name(const bake_t *b, int w, char *out, size_t cap)
{
    farm_worker_info_t info;
    farm_worker_get(b->farm, w, &info);
    snprintf(out, cap, "worker %u@%s", info.pid, info.hostname);
}

/* The first answer of a drawn job: held, and the job queued for another worker. */
static bool first_answer(bake_t *b, job_check_t *c, int w, size_t j, const uint8_t d[32],
                         const prt_msg_result_t *r, zmq_msg_t *parts, int n)
{
    c->held = malloc(sizeof *c->held);
    if (!c->held) {
        b->unverified++;
        logf_line(b, "job %zu: out of memory to hold its result for a check; counted unverified", j);
        return false;
    }
    intake_hold(c->held, j, r, parts, n);
    c->who[0] = w;
    memcpy(c->digest[0], d, 32);
    c->round = 1;
    farm_job_recheck(b->farm, j, w);
    return true;
}

/* The second answer: the same confirms the job (written now); another asks a third worker. */
static bool second_answer(bake_t *b, job_check_t *c, int w, size_t j, const uint8_t d[32])
{
    if (!memcmp(d, c->digest[0], 32)) {
        b->verified_jobs++;
        drop_held(c);
        return false;
    }
    char first[320], second[320];
    worker_name(b, c->who[0], first, sizeof first);
    worker_name(b, w, second, sizeof second);
    b->mismatches++;
    logf_line(b, "job %zu: the results of %s and %s differ; a third worker decides", j, first,
              second);
    c->who[1] = w;
    memcpy(c->digest[1], d, 32);
    c->round = 2;
    farm_job_recheck(b->farm, j, w);
    return true;
}

/* The third answer: the one of the first two it equals is right (the third is written), the
 * other worker is to be quarantined; equal to neither, the job starts over as a failure. */
static bool third_answer(bake_t *b, job_check_t *c, int w, size_t j, const uint8_t d[32])
{
    int liar = !memcmp(d, c->digest[0], 32) ? c->who[1]
               : !memcmp(d, c->digest[1], 32) ? c->who[0] : -1;
    drop_held(c);
    if (liar < 0) {
        char text[400];
        snprintf(text, sizeof text, "job %zu: three workers gave three different results", j);
        logf_line(b, "%s; computing it again", text);
        farm_job_restart(b->farm, j);
        farm_job_failed(b->farm, w, j, text);
        return true;
    }
    b->verified_jobs++;
    b->liar = liar;
    b->liar_job = j;
    return false;
}

bool verify_result(bake_t *b, int w, size_t j, const prt_msg_result_t *r, zmq_msg_t *parts,
                   int n)
{
    if (!b->checks || !drawn(b, j)) return false;
    job_check_t *c = &b->checks[j];
    uint8_t d[32];
    result_digest(r, d);
    if (c->round == 0) return first_answer(b, c, w, j, d, r, parts, n);
    if (c->round == 1) return second_answer(b, c, w, j, d);
    return third_answer(b, c, w, j, d);
}

/* Done job j is to be computed again: no longer done, its verification forgotten. */
static void restart_job(bake_t *b, size_t j)
{
    if (b->checks) drop_held(&b->checks[j]);
    if (farm_job_is_done(b->farm, j) && j < b->bake_jobs)
        b->vertices_done -= b->jobs[j].end - b->jobs[j].begin;
    farm_job_restart(b->farm, j);
}

/* Deletes chunks idx[0..n-1] of artifact key from the cache; a failure stops the bake. */
static void delete_chunks(bake_t *b, const uint8_t *key, const uint64_t *idx, size_t n)
{
    if (n && prt_cache_delete_chunks(b->cache, key, idx, n) && !b->fatal.rc)
        prt_err_set(&b->fatal, PRT_ERR_CACHE, "%s", prt_cache_errmsg(b->cache));
}

/* Chunk c of one artifact, which this run wrote or is gathering, is deleted from the cache
 * (queued in idx, *n of 64) and gathered again from nothing: every done job but j that holds
 * one of its vertices is computed again too (its vertices in the chunk are gone). */
static void forget_chunk(bake_t *b, size_t j, chunks_t *chunks, const uint8_t *key, uint64_t c,
                         uint64_t idx[64], size_t *n)
{
    if (!chunks_forget(chunks, c)) return;
    uint64_t begin, end, K = (uint64_t)b->o->job_vertices;
    chunks_range(chunks, c, &begin, &end);
    if (b->order) {
        for (uint64_t v = begin; v < end; v++) {
            size_t k = (size_t)(b->order_at[v] / K);
            if (k != j && farm_job_is_done(b->farm, k)) restart_job(b, k);
        }
    } else {
        for (uint64_t k = begin / K; k * K < end && k < b->bake_jobs; k++)
            if (k != j && farm_job_is_done(b->farm, k)) restart_job(b, k);
    }
    idx[(*n)++] = c;
    if (*n == 64) {
        delete_chunks(b, key, idx, *n);
        *n = 0;
    }
}

/* Vertex job j's chunks of one artifact that this run wrote or is gathering are deleted from
 * the cache and gathered again from nothing (forget_chunk). */
static void forget_vertex_chunks(bake_t *b, size_t j, chunks_t *chunks, const uint8_t *key)
{
    const job_t *job = &b->jobs[j];
    uint64_t idx[64];
    size_t n = 0;
    if (b->order) {
        for (uint64_t i = job->begin; i < job->end; i++)
            forget_chunk(b, j, chunks, key, b->order[i] / FARM_CHUNK_VERTICES, idx, &n);
    } else {
        for (uint64_t c = job->begin / FARM_CHUNK_VERTICES; c * FARM_CHUNK_VERTICES < job->end;
             c++)
            forget_chunk(b, j, chunks, key, c, idx, &n);
    }
    delete_chunks(b, key, idx, n);
}

/* What this run wrote of done job j (answered by a quarantined worker) is deleted from the
 * cache, to be computed again. */
static void forget_written(bake_t *b, size_t j)
{
    const job_t *job = &b->jobs[j];
    if (job->kind == JOB_TRACE || job->kind == JOB_REFERENCE) {
        const uint8_t *key = job->kind == JOB_TRACE ? b->trace->key : b->ref->key;
        delete_chunks(b, key, &job->band, 1);
        return;
    }
    if (job->kind == JOB_OCCLUSION)
        forget_vertex_chunks(b, j, b->occ_chunks, b->plan->occlusion_key);
    forget_vertex_chunks(b, j, b->coeff_chunks, b->plan->transfer_key);
}

/* The jobs the quarantined workers answered in this run are computed again: first what was
 * written of the done ones is forgotten (whichever order they are restarted in), then they
 * all go back to the queue. Returns how many. */
static size_t redo_answered(bake_t *b)
{
    size_t total = 0, k = 0;
    for (int s = 0; s < farm_worker_slots(b->farm); s++) {
        farm_worker_info_t info;
        farm_worker_get(b->farm, s, &info);
        size_t n = 0;
        if (info.quarantined) farm_worker_answered(b->farm, s, &n);
        total += n;
    }
    size_t *jobs = malloc((total ? total : 1) * sizeof *jobs);
    uint8_t *was_done = malloc(total ? total : 1);
    if (!jobs || !was_done) {
        prt_err_set(&b->fatal, PRT_ERR_NOMEM, "out of memory");
        goto done;
    }
    for (int s = 0; s < farm_worker_slots(b->farm); s++) {
        farm_worker_info_t info;
        farm_worker_get(b->farm, s, &info);
        size_t n = 0;
        const size_t *list = info.quarantined ? farm_worker_take_answered(b->farm, s, &n) : NULL;
        for (size_t i = 0; i < n; i++, k++) {
            jobs[k] = list[i];
            was_done[k] = farm_job_is_done(b->farm, list[i]);
        }
    }
    for (k = 0; k < total; k++)
        if (was_done[k]) forget_written(b, jobs[k]);
    for (k = 0; k < total; k++) restart_job(b, jobs[k]);
done:
    free(jobs);
    free(was_done);
    return total;
}

void verify_settle(bake_t *b)
{
    if (b->liar < 0) return;
    int w = b->liar;
    b->liar = -1;
    char name[320];
    worker_name(b, w, name, sizeof name);
    if (farm_worker_quarantine(b->farm, w, "was quarantined") == 0) return; /* already */
    b->quarantined++;
    logf_line(b, "%s quarantined: its result of job %zu differs from two other workers'; it is "
              "refused for the rest of the bake and every result it gave is computed again",
              name, b->liar_job);
    intake_flush(b); /* every accepted result is written: the ones to redo are done */
    size_t redone = redo_answered(b);
    logf_line(b, "%zu results of %s go to other workers", redone, name);
}

/* Gives up the check of job j that no worker can make (see verify_tick). */
static void give_up(bake_t *b, size_t j)
{
    job_check_t *c = &b->checks[j];
    char first[320];
    worker_name(b, c->who[0], first, sizeof first);
    if (c->round == 2) {
        char second[320];
        worker_name(b, c->who[1], second, sizeof second);
        prt_err_set(&b->fatal, PRT_ERR_INTERNAL, "job %zu: %s and %s gave different results "
                    "and no third worker is there to decide (run again with more workers)", j,
                    first, second);
        return;
    }
    b->unverified++;
    if (b->unverified <= VERIFY_LOG_LIMIT)
        logf_line(b, "job %zu: no worker but %s to check its result; counted unverified%s", j,
                  first, b->unverified == VERIFY_LOG_LIMIT ? " (further ones not named)" : "");
    pending_t *held = c->held;
    c->held = NULL;
    c->round = 0;
    intake_add_held(b, held);
    free(held);
    intake_flush(b); /* done now: no worker that comes may take it */
}

void verify_tick(bake_t *b, int64_t now_ms)
{
    size_t j;
    if (!b->checks || !farm_check_stuck(b->farm, &j)) {
        b->stuck_since = 0;
        return;
    }
    if (!b->stuck_since) b->stuck_since = now_ms;
    if (b->o->bind_count > 0 && now_ms - b->stuck_since < VERIFY_WAIT_MS) return;
    do give_up(b, j);
    while (!b->fatal.rc && farm_check_stuck(b->farm, &j));
    b->stuck_since = 0;
}
