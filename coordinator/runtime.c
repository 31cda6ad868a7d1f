/* runtime.c: the farm run behind bake, render, reference and study: plans the jobs of a run
 * as records (vertex ranges, trace and reference bands), skips those the cache holds (cache
 * hit, resume), hands the rest to workers over ROUTER sockets by credit, answers `status`,
 * and stops the local pool. The decisions (queue, leases, retries, lost workers) are
 * farm.h's, the local workers pool.h's, the results intake.c's; this file moves messages. */
#include "runtime_impl.h"
#include "clock.h"
#include "vertex_order.h"

#include "zmq_parts.h"

#include <errno.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static volatile sig_atomic_t interrupted = 0;

static void on_signal(int sig)
{
    (void)sig;
    interrupted = 1;
}


/* ---------------------------------------------------------------------------------------
 * Logging and progress. */

static void clear_progress(bake_t *b)
{
    if (b->progress_drawn) {
        fputs("\r\033[K", stderr);
        b->progress_drawn = false;
    }
}

void logf_line(bake_t *b, const char *fmt, ...)
{
    char line[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    clear_progress(b);
    fprintf(stderr, "prt-coordinator: %s\n", line);
}

static void farm_log(void *ctx, const char *line)
{
    logf_line(ctx, "%s", line);
}

/* Logs a dropped message (in full for the first ones, then every 1000th). */
void log_drop(bake_t *b, const char *why)
{
    b->dropped++;
    if (b->dropped <= LOG_FULL_LIMIT || b->dropped % 1000 == 0)
        logf_line(b, "dropped a message (%llu so far): %s", (unsigned long long)b->dropped, why);
}

static double elapsed_s(const bake_t *b) { return (double)(prt_clock_ms() - b->start_ms) / 1000.0; }

static void draw_progress(bake_t *b)
{
    if (!b->progress) return;
    double s = elapsed_s(b);
    size_t done = b->farm ? farm_jobs_done(b->farm) : 0, reused = b->farm ? farm_jobs_reused(b->farm) : 0;
    double mrays = s > 0 ? (double)b->rays / s / 1e6 : 0;
    char eta[32] = "--";
    size_t computed = done - reused, left = b->job_count - done;
    if (computed > 0 && s > 0) snprintf(eta, sizeof eta, "%.0f s", s / (double)computed * (double)left);
    char asset[48] = "";
    if (b->session && b->session->asset)
        snprintf(asset, sizeof asset, " asset %zu/%zu", b->session->asset, b->session->assets);
    fprintf(stderr, "\r\033[K%s%s: %s  jobs %zu/%zu  vertices %llu/%zu  %.2f Mrays/s  ETA %s  workers %zu",
            b->name, asset, b->stage, done, b->job_count, (unsigned long long)b->vertices_done,
            b->plan->mesh ? b->plan->mesh->vertex_count : 0, mrays, eta,
            b->farm ? farm_workers_alive(b->farm) : 0);
    fflush(stderr);
    b->progress_drawn = true;
}

/* ---------------------------------------------------------------------------------------
 * Sending. */

/* Sends buf's frames to the worker of identity (never blocks: a full queue drops it). A
 * worker's identity in the farm is the index of its socket (one byte) and its ROUTER
 * routing id. */
static void send_to(bake_t *b, const void *identity, size_t len, const prt_buf_t *buf)
{
    const uint8_t *id = identity;
    if (len < 2 || id[0] > 1 || !b->socks[id[0]]) return;
    void *sock = b->socks[id[0]];
    prt_frame_t frames[PRT_PROTO_MAX_FRAMES];
    size_t n = prt_buf_frames(buf, frames);
    if (zmq_send(sock, id + 1, len - 1, ZMQ_SNDMORE | ZMQ_DONTWAIT) < 0) return;
    for (size_t i = 0; i < n; i++)
        zmq_send(sock, frames[i].data, frames[i].len, ZMQ_DONTWAIT | (i + 1 < n ? ZMQ_SNDMORE : 0));
}

/* The camera and tile of a band job. */
const prt_camera_t *band_tile(const bake_t *b, const job_t *job, prt_msg_tile_t *tile)
{
    const prt_camera_t *cam = job->kind == JOB_TRACE ? &b->trace->camera : &b->ref->camera;
    farm_band_tile(cam, job->band, tile);
    return cam;
}

/* The cached occlusion bits of COEFFS job into b->job_bits, each chunk it spans read and
 * verified now (the reuse check verified them all; the bits are never held whole). A chunk
 * that does not read stops the run: the next bake's reuse check computes it again. */
static prt_rc_t read_job_bits(bake_t *b, const job_t *job)
{
    const size_t row = b->plan->stride_words * 8;
    for (uint64_t c = job->begin / FARM_CHUNK_VERTICES; c * FARM_CHUNK_VERTICES < job->end; c++) {
        uint64_t c0, c1;
        chunks_range(b->occ_chunks, c, &c0, &c1);
        uint64_t v0 = c0 > job->begin ? c0 : job->begin, v1 = c1 < job->end ? c1 : job->end;
        void *data = NULL;
        size_t length = 0;
        prt_rc_t rc = prt_cache_get(b->cache, b->plan->occlusion_key, c, &data, &length, NULL);
        if (!rc && length == (c1 - c0) * row)
            memcpy((uint8_t *)b->job_bits + (v0 - job->begin) * row,
                   (const uint8_t *)data + (v0 - c0) * row, (v1 - v0) * row);
        else
            prt_err_set(&b->fatal, PRT_ERR_CACHE, "the cached occlusion bits of chunk %llu did "
                        "not read (%s): run the bake again to compute them again",
                        (unsigned long long)c, rc ? prt_cache_errmsg(b->cache) : "its length");
        free(data);
        if (b->fatal.rc) return b->fatal.rc;
    }
    return PRT_OK;
}

static void dispatch(bake_t *b)
{
    int w;
    size_t j;
    while (!b->fatal.rc && (farm_dispatch_check(b->farm, prt_clock_ms(), &w, &j) ||
                            farm_dispatch(b->farm, prt_clock_ms(), &w, &j))) {
        prt_msg_job_t job = {0};
        job.job_id = farm_job_id(b->farm, j);
        memcpy(job.scene_hash, b->scene_hash, sizeof job.scene_hash);
        const job_t *jb = &b->jobs[j];
        job.kind = job_wire_kind(b, jb);
        if (jb->kind == JOB_COEFFS && read_job_bits(b, jb)) return;
        job_ops(jb->kind)->encode(b, jb, &job);
        prt_err_t err = {0};
        if (prt_proto_encode_job(&b->buf, &job, &err) != PRT_OK) {
            prt_err_set(&b->fatal, PRT_ERR_INTERNAL, "cannot encode a job: %s", err.msg);
            return;
        }
        size_t len;
        const void *id = farm_worker_identity(b->farm, w, &len);
        send_to(b, id, len, &b->buf);
    }
}

/* Sends buf, or shared when not NULL, to every live worker. This function can't fail. */
static void send_alive(bake_t *b, const prt_buf_t *buf, shared_msg_t *shared)
{
    for (int w = 0; w < farm_worker_slots(b->farm); w++) {
        farm_worker_info_t info;
        farm_worker_get(b->farm, w, &info);
        if (!info.alive) continue;
        size_t len;
        const void *id = farm_worker_identity(b->farm, w, &len);
        if (shared) send_shared(b, id, len, shared);
        else send_to(b, id, len, buf);
    }
}

static void heartbeat_all(bake_t *b)
{
    if (prt_proto_encode_heartbeat(&b->buf, NULL) == PRT_OK) send_alive(b, &b->buf, NULL);
}

/* ---------------------------------------------------------------------------------------
 * Receiving. */

static void identity_hex(const void *id, size_t len, char *out, size_t cap)
{
    const uint8_t *p = id;
    size_t k = 0;
    out[0] = '\0';
    for (size_t i = 0; i < len && k + 3 < cap; i++, k += 2) snprintf(out + k, cap - k, "%02x", p[i]);
}

/* A READY from a quarantined worker (same identity or pid@host) is answered with an ERROR
 * and logged. Returns true when it was one. */
static bool refuse_quarantined(bake_t *b, const void *id, size_t idlen,
                               const prt_msg_ready_t *ready)
{
    if (!farm_worker_refused(b->farm, id, idlen, ready)) return false;
    char why[400];
    snprintf(why, sizeof why, "worker %u@%.255s: READY refused: it is quarantined for wrong "
             "results", ready->pid, ready->hostname);
    log_drop(b, why);
    prt_msg_error_t e = {0};
    e.code = PRT_ERR_PROTOCOL;
    snprintf(e.message, sizeof e.message, "this worker is quarantined: its results were wrong");
    if (prt_proto_encode_error(&b->buf, &e, NULL) == PRT_OK) send_to(b, id, idlen, &b->buf);
    return true;
}

/* A READY: registers the connection (within the limits of peer_admit) and sends it the
 * SCENE (and ENVMAP) once. frame is one of the message's frames (for the peer's address). */
static void on_ready(bake_t *b, const void *id, size_t idlen, const prt_msg_ready_t *ready,
                     zmq_msg_t *frame, const char *who)
{
    char addr[PEER_ADDR_MAX];
    if (refuse_quarantined(b, id, idlen, ready)) return;
    peer_address(((const uint8_t *)id)[0], frame, addr, sizeof addr);
    if (!peer_admit(b, id, idlen, addr, who)) return;
    prt_msg_ready_t r = *ready;
    if (r.credit > MAX_CREDIT) r.credit = MAX_CREDIT;
    int w = farm_worker_add(b->farm, id, idlen, &r, prt_clock_ms());
    if (w < 0 || !peer_registered(b, w, addr)) {
        if (w >= 0) farm_worker_drop(b->farm, w, "out of memory");
        log_drop(b, "out of memory for a worker");
        return;
    }
    if (((const uint8_t *)id)[0] == 0) farm_worker_trust(b->farm, w); /* the local pool's socket */
    size_t alive = farm_workers_alive(b->farm);
    if (alive > b->workers_max) b->workers_max = alive;
    send_shared(b, id, idlen, b->scene);
    /* A worker checks the SCENE (its hash, every value) before it speaks again. */
    farm_worker_quiet(b->farm, w, prt_clock_ms() + (int64_t)(b->scene_bytes / SCENE_BYTES_PER_MS));
    if (b->ref) send_shared(b, id, idlen, b->env);
}

/* An ERROR from worker w: a failure of the job it names when w holds it, else dropped (a
 * peer cannot fail the jobs of others). */
static void on_error(bake_t *b, int w, const prt_msg_error_t *e, const char *who)
{
    size_t j = 0;
    char text[PRT_PROTO_TEXT_MAX + 400];
    snprintf(text, sizeof text, "%s: %s", who, e->message);
    bool known = e->job_id && farm_job_lookup(b->farm, e->job_id, &j);
    if (!e->job_id) {
        logf_line(b, "%s", text);
    } else if (!known && farm_job_of_last_run(b->farm, e->job_id)) {
        b->duplicates++; /* a late answer of the batch's previous asset */
    } else if (!known || !farm_worker_holds(b->farm, w, j)) {
        char why[PRT_PROTO_TEXT_MAX + 500];
        snprintf(why, sizeof why, "%s: ERROR for job id %llu, which it does not hold", who,
                 (unsigned long long)e->job_id);
        log_drop(b, why);
        if (known) farm_job_failed(b->farm, w, j, text); /* frees a late hold, counts nothing */
    } else {
        logf_line(b, "job %zu failed on %s", j, text);
        if (farm_job_failed(b->farm, w, j, text))
            logf_line(b, "%s cut off: %d failed jobs and no result; it gets no more jobs", who,
                      FARM_PEER_EXPIRIES);
    }
}

/* Handles one message from ROUTER socket si (parts[0] is the sender's routing id). An
 * accepted RESULT's parts are moved into the batch (left empty: closing them is harmless). */
/* A READY of another protocol version is refused in our version, so that the worker can say
 * why. Returns true when header frame f was one. */
static bool refuse_version(bake_t *b, const prt_frame_t *f, const char *who, const uint8_t *id,
                           size_t idlen)
{
    prt_proto_header_t h;
    if (prt_proto_header_decode(f->data, f->len, &h, NULL) == PRT_OK ||
        h.version == PRT_PROTO_VERSION || h.type != PRT_MSG_READY)
        return false;
    logf_line(b, "refused %s: it speaks protocol version %u, this coordinator %d", who,
              h.version, PRT_PROTO_VERSION);
    prt_msg_error_t e = {0};
    e.code = PRT_ERR_PROTOCOL;
    snprintf(e.message, sizeof e.message,
             "protocol version %u, expected %d: this coordinator refuses the worker", h.version,
             PRT_PROTO_VERSION);
    if (prt_proto_encode_error(&b->buf, &e, NULL) == PRT_OK) send_to(b, id, idlen, &b->buf);
    return true;
}

static void on_message(bake_t *b, int si, zmq_msg_t *parts, int n, bool too_many)
{
    char who[320], idhex[40];
    prt_err_t err = {0};
    prt_msg_t msg = {0};
    prt_frame_t frames[PRT_PROTO_MAX_FRAMES];
    uint8_t id[256];
    size_t idlen = zmq_msg_size(&parts[0]);
    if (idlen > 255) idlen = 255;
    id[0] = (uint8_t)si;
    memcpy(id + 1, zmq_msg_data(&parts[0]), idlen);
    idlen++;
    int w = farm_worker_find(b->farm, id, idlen);
    if (w >= 0) {
        farm_worker_info_t info;
        farm_worker_get(b->farm, w, &info);
        snprintf(who, sizeof who, "worker %u@%.255s", info.pid, info.hostname);
        farm_worker_seen(b->farm, w, prt_clock_ms());
    } else {
        identity_hex(id, idlen, idhex, sizeof idhex);
        snprintf(who, sizeof who, "peer %s", idhex);
    }
    if (too_many || n < 2) {
        char why[1200];
        snprintf(why, sizeof why, "%s: %s", who, too_many ? "more than 16 frames" : "no frame");
        log_drop(b, why);
        return;
    }
    for (int i = 1; i < n; i++) {
        frames[i - 1].data = zmq_msg_data(&parts[i]);
        frames[i - 1].len = zmq_msg_size(&parts[i]);
    }
    if (refuse_version(b, &frames[0], who, id, idlen)) return;
    if (prt_proto_decode(frames, (size_t)n - 1, &msg, &err) != PRT_OK) {
        char why[1200];
        snprintf(why, sizeof why, "%s: %s", who, err.msg);
        log_drop(b, why);
        return;
    }
    if (msg.type == PRT_MSG_READY) {
        on_ready(b, id, idlen, &msg.u.ready, &parts[1], who);
        goto done;
    }
    if (w < 0) {
        char why[1200];
        snprintf(why, sizeof why, "%s: %s from a peer that sent no READY", who,
                 prt_proto_type_name(msg.type));
        log_drop(b, why);
        goto done;
    }
    switch (msg.type) {
    case PRT_MSG_HEARTBEAT:
        break;
    case PRT_MSG_RESULT:
        intake_result(b, w, &msg.u.result, who, parts, n);
        break;
    case PRT_MSG_ERROR:
        on_error(b, w, &msg.u.error, who);
        break;
    default: {
        char why[1200];
        snprintf(why, sizeof why, "%s: unexpected %s", who, prt_proto_type_name(msg.type));
        log_drop(b, why);
        break;
    }
    }
done:
    prt_msg_clear(&msg);
}

/* Handles one message (on_message), then charges the bad ones to the registered worker that
 * sent them (peer_dropped: too many cut it off). */
static void on_peer_message(bake_t *b, int si, zmq_msg_t *parts, int n, bool too_many)
{
    uint8_t id[256];
    size_t idlen = n > 0 ? zmq_msg_size(&parts[0]) : 0;
    if (idlen > 255) idlen = 255;
    id[0] = (uint8_t)si;
    if (idlen) memcpy(id + 1, zmq_msg_data(&parts[0]), idlen);
    int w = idlen ? farm_worker_find(b->farm, id, idlen + 1) : -1;
    uint64_t dropped = b->dropped;
    on_message(b, si, parts, n, too_many);
    peer_dropped(b, w, b->dropped - dropped);
}

/* ---------------------------------------------------------------------------------------
 * Status. */

/* A worker's state for status: busy (holds jobs), idle (alive, holds none), lost (no longer
 * alive: it stopped answering or exited), cutoff (cut off: hostile, broken or over a limit). */
static const char *worker_state(const farm_worker_info_t *i)
{
    if (i->quarantined) return "quarantined";
    if (!i->alive) return i->cut_off ? "cutoff" : "lost";
    return i->held > 0 ? "busy" : "idle";
}

/* Answers one request on the status socket with the bake's state as text. */
static void answer_status(bake_t *b)
{
    zmsg_t *req = zmsg_recv(b->status); /* every frame of it, whatever it holds */
    zmsg_destroy(&req);
    double s = elapsed_s(b);
    size_t done = farm_jobs_done(b->farm), reused = farm_jobs_reused(b->farm);
    size_t computed = done - reused, left = b->job_count - done;
    char eta[32] = "--";
    if (computed > 0 && s > 0) snprintf(eta, sizeof eta, "%.0f s", s / (double)computed * (double)left);
    size_t cap = 4096 + (size_t)farm_worker_slots(b->farm) * 800, len = 0;
    char *text = malloc(cap);
    if (!text) {
        zstr_send(b->status, "out of memory");
        return;
    }
    len += (size_t)snprintf(text + len, cap - len,
                            "stage: %s\nmesh: %s (%zu vertices)\njobs: %zu/%zu done (%zu reused, %zu queued)\n"
                            "vertices: %llu/%zu\nrays: %llu (%.2f Mrays/s)\nelapsed: %.1f s\nETA: %s\n"
                            "duplicates: %llu (late results of jobs done twice, dropped)\n"
                            "verification: fraction %g, %llu verified, %llu mismatches, "
                            "%llu unverified, %zu quarantined\n"
                            "workers: %zu alive\n",
                            b->stage, b->o->set.mesh_path, b->plan->mesh->vertex_count, done,
                            b->job_count, reused, farm_jobs_queued(b->farm),
                            (unsigned long long)b->vertices_done, b->plan->mesh->vertex_count,
                            (unsigned long long)b->rays, s > 0 ? (double)b->rays / s / 1e6 : 0, s, eta,
                            (unsigned long long)b->duplicates, b->o->verify_fraction,
                            (unsigned long long)b->verified_jobs,
                            (unsigned long long)b->mismatches, (unsigned long long)b->unverified,
                            b->quarantined, farm_workers_alive(b->farm));
    for (int w = 0; w < farm_worker_slots(b->farm) && len < cap; w++) {
        farm_worker_info_t i;
        farm_worker_get(b->farm, w, &i);
        len += (size_t)snprintf(text + len, cap - len,
                                "  worker %u@%s host=%s pid=%u state=%s threads=%u credit=%u held=%u "
                                "done=%llu %s\n", i.pid, i.hostname, i.hostname, i.pid, worker_state(&i),
                                i.threads, i.credit, i.held, (unsigned long long)i.done,
                                i.alive ? "alive" : "gone");
    }
    if (b->session && b->session->asset && len < cap)
        snprintf(text + len, cap - len, "batch: asset %zu of %zu: %s\n", b->session->asset,
                 b->session->assets, b->session->label);
    zstr_send(b->status, text);
    free(text);
}

/* ---------------------------------------------------------------------------------------
 * Set-up. */

static void pool_exit(void *ctx, pid_t pid, const char *how)
{
    bake_t *b = ctx;
    char reason[128];
    snprintf(reason, sizeof reason, "exited (%s)", how);
    farm_worker_lost_pid(b->farm, (uint32_t)pid, b->hostname, reason);
    if (!interrupted && !farm_finished(b->farm))
        logf_line(b, "local worker %ld %s; starting another", (long)pid, how);
}


/* Says which chunk a reuse check found corrupt: it is deleted and computed again. */
static void bad_chunk(void *ctx, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index,
                      const char *reason)
{
    bake_t *b = ctx;
    char hex[65];
    prt_sha256_hex(key, hex);
    hex[16] = '\0';
    fprintf(stderr, "prt-coordinator %s: chunk %llu of artifact %s in %s is corrupt (%s); "
            "computing it again\n", b->name, (unsigned long long)index, hex,
            b->o->set.cache_path, reason);
}

/* Which chunks of artifact key the cache holds (*have, malloc'd), each read through its
 * checksum: a corrupt one counts as absent, is named on stderr and deleted. */
static prt_rc_t present_chunks(bake_t *b, const uint8_t *key, uint8_t **have, prt_err_t *err)
{
    uint64_t n;
    prt_rc_t rc = prt_cache_present_checked(b->cache, key, bad_chunk, b, have, &n);
    if (rc) prt_err_set(err, rc, "%s", prt_cache_errmsg(b->cache));
    return rc;
}

/* Whether every chunk of [begin, end) is marked in have. */
static bool range_held(const uint8_t *have, uint64_t begin, uint64_t end)
{
    for (uint64_t c = begin / FARM_CHUNK_VERTICES; c * FARM_CHUNK_VERTICES < end; c++)
        if (!have[c]) return false;
    return true;
}

/* Whether the vertex jobs go in the cast order (vertex_order.h): on a mesh of more than
 * --order-window vertices, unless the cache holds some chunk's bits without its
 * coefficients (COEFFS jobs read cached bits chunk by chunk: they keep the mesh's order). If
 * so, makes b->order, its inverse and the job list buffer, and plans again: a job is done when
 * the cache holds every chunk of each of its vertices, else it is an OCCLUSION job (vertices
 * of held chunks are cast again and their rows ignored: chunks_add_list). */
static prt_rc_t plan_order(bake_t *b, const uint8_t *occ, const uint8_t *coe, uint8_t *done,
                           prt_err_t *err)
{
    const prt_mesh_t *mesh = b->plan->mesh;
    uint64_t V = mesh->vertex_count, W = (uint64_t)b->o->order_window;
    uint64_t C = (V + FARM_CHUNK_VERTICES - 1) / FARM_CHUNK_VERTICES;
    if (W == 0 || V <= W) return PRT_OK;
    for (uint64_t c = 0; c < C; c++)
        if (!occ[c] != !coe[c]) return PRT_OK;
    b->order = malloc(V * sizeof *b->order);
    b->order_at = malloc(V * sizeof *b->order_at);
    b->job_list = malloc((size_t)b->o->job_vertices * 4);
    if (!b->order || !b->order_at || !b->job_list)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the cast order");
    prt_rc_t rc = prt_vertex_order(mesh, (uint32_t)W, b->order, err);
    if (rc) return rc;
    for (uint64_t i = 0; i < V; i++) b->order_at[b->order[i]] = (uint32_t)i;
    for (size_t j = 0; j < b->bake_jobs; j++) {
        job_t *job = &b->jobs[j];
        job->kind = JOB_OCCLUSION;
        done[j] = 1;
        for (uint64_t i = job->begin; done[j] && i < job->end; i++)
            done[j] = coe[b->order[i] / FARM_CHUNK_VERTICES] != 0;
    }
    return PRT_OK;
}

/* The vertex jobs of the bake: which the cache holds (done), which need coefficients only
 * (their bits are cached: COEFFS jobs, whose bits are read as each is sent), the chunkings
 * that gather the results. Coefficients complete at a higher degree serve this order. */
static prt_rc_t plan_vertex_jobs(bake_t *b, uint8_t *done, prt_err_t *err)
{
    const farm_plan_t *plan = b->plan;
    uint8_t *occ = NULL, *coe = NULL, key[PRT_CACHE_KEY_SIZE];
    int degree;
    bool need_bits = false;
    prt_rc_t rc = farm_find_coeffs(plan, b->cache, plan->degree, &degree, key, err);
    if (rc) return rc;
    if (degree >= 0 && b->o->check_on_read) { /* the reader verifies each chunk it takes */
        memset(done, 1, b->bake_jobs);
        return PRT_OK;
    }
    if (degree > plan->coeff_degree) {
        /* Complete at a higher degree serves this order only when every chunk is sound. */
        uint64_t sound = 0;
        rc = prt_cache_present_checked(b->cache, key, bad_chunk, b, &coe, &sound);
        free(coe);
        coe = NULL;
        if (rc) return prt_err_set(err, rc, "%s", prt_cache_errmsg(b->cache));
        uint64_t V = plan->mesh->vertex_count;
        if (sound == (V + FARM_CHUNK_VERTICES - 1) / FARM_CHUNK_VERTICES) {
            memset(done, 1, b->bake_jobs);
            return PRT_OK;
        }
    }
    if ((rc = farm_plan_declare(plan, b->cache, err)) ||
        (rc = present_chunks(b, plan->occlusion_key, &occ, err)) ||
        (rc = present_chunks(b, plan->transfer_key, &coe, err)))
        goto done;
    for (size_t j = 0; j < b->bake_jobs; j++) {
        job_t *job = &b->jobs[j];
        bool bits = range_held(occ, job->begin, job->end);
        done[j] = bits && range_held(coe, job->begin, job->end);
        job->kind = bits ? JOB_COEFFS : JOB_OCCLUSION;
        need_bits |= bits && !done[j];
    }
    if ((rc = plan_order(b, occ, coe, done, err))) goto done;
    uint64_t V = plan->mesh->vertex_count;
    b->occ_chunks = chunks_new(V, FARM_CHUNK_VERTICES, plan->stride_words * 8, occ);
    b->coeff_chunks = chunks_new(V, FARM_CHUNK_VERTICES, plan->coeff_count * 4, coe);
    if (!b->occ_chunks || !b->coeff_chunks) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        goto done;
    }
    size_t job_bytes = (size_t)b->o->job_vertices * plan->stride_words * 8;
    if (need_bits && !(b->job_bits = malloc(job_bytes)))
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for a job's cached bits");
done:
    free(occ);
    free(coe);
    return rc;
}

/* Plans the run: every job as a record (vertex ranges of --job-vertices, then the trace's
 * and the reference's bands), and done[j] for those the cache holds. */
static prt_rc_t plan_jobs(bake_t *b, bool bake, uint8_t *done, prt_err_t *err)
{
    uint64_t V = b->plan->mesh->vertex_count, K = (uint64_t)b->o->job_vertices;
    for (size_t j = 0; j < b->job_count; j++) {
        job_t *job = &b->jobs[j];
        if (j < b->bake_jobs) {
            job->kind = JOB_OCCLUSION;
            job->begin = j * K;
            job->end = job->begin + K < V ? job->begin + K : V;
        } else if (j < b->bake_jobs + b->trace_jobs) {
            job->kind = JOB_TRACE;
            job->band = j - b->bake_jobs;
        } else {
            job->kind = JOB_REFERENCE;
            job->band = j - b->bake_jobs - b->trace_jobs;
        }
    }
    prt_rc_t rc = bake ? plan_vertex_jobs(b, done, err) : PRT_OK;
    for (int stage = 0; !rc && stage < 2; stage++) {
        const uint8_t *key = stage == 0 ? (b->trace ? b->trace->key : NULL) : (b->ref ? b->ref->key : NULL);
        if (!key) continue;
        size_t first = b->bake_jobs + (stage == 0 ? 0 : b->trace_jobs);
        size_t count = stage == 0 ? b->trace_jobs : b->job_count - first;
        uint8_t *have = NULL;
        if ((rc = present_chunks(b, key, &have, err))) break;
        for (size_t k = 0; k < count; k++) done[first + k] = have[k];
        free(have);
    }
    return rc;
}

/* Creates ROUTER socket si with the frame size limit of this bake's results. */
static prt_rc_t new_router(bake_t *b, int si, prt_err_t *err)
{
    b->routers[si] = zsock_new(ZMQ_ROUTER);
    if (!b->routers[si]) return prt_err_set(err, PRT_ERR_INTERNAL, "cannot create a ZeroMQ socket");
    b->socks[si] = zsock_resolve(b->routers[si]);
    zsock_set_linger(b->routers[si], 0);
    /* No frame may be larger than the largest part of a RESULT (of any run of a batch). */
    uint64_t part = bake_part_max(b->o, b->plan);
    if (b->session && b->session->part_max > part) part = b->session->part_max;
    if (b->trace) {
        uint64_t band = (uint64_t)b->trace->camera.width * FARM_TRACE_ROWS * PRT_PROTO_TRACE_PIXEL_SIZE;
        if (band > part) part = band;
    }
    if (b->ref) {
        uint64_t band = (uint64_t)b->ref->camera.width * FARM_TRACE_ROWS *
                        PRT_PROTO_REFERENCE_PIXEL_SIZE;
        if (band > part) part = band;
    }
    int64_t maxmsg = (int64_t)part + 4096;
    zmq_setsockopt(b->socks[si], ZMQ_MAXMSGSIZE, &maxmsg, sizeof maxmsg);
    peer_set_hwm(b, si, maxmsg);
    return PRT_OK;
}

/* Sets CURVE up on the --bind socket: this coordinator's key pair, and a ZAP handler that
 * admits only the public keys found in --curve-allow. */
static prt_rc_t setup_curve(bake_t *b, prt_err_t *err)
{
    prt_rc_t rc = PRT_OK;
    zcert_t *cert = zcert_load(b->o->curve_secret);
    static const uint8_t zero[32] = {0};
    if (!cert) return prt_err_set(err, PRT_ERR_IO, "--curve-secret %s: not a readable key file", b->o->curve_secret);
    if (!memcmp(zcert_secret_key(cert), zero, sizeof zero)) {
        rc = prt_err_set(err, PRT_ERR_ARG, "--curve-secret %s: the file holds no secret key "
                         "(give the NAME_secret file of prt-coordinator keygen NAME)", b->o->curve_secret);
        goto done;
    }
    if (!zsys_file_exists(b->o->curve_allow)) {
        rc = prt_err_set(err, PRT_ERR_IO, "--curve-allow %s: no such folder", b->o->curve_allow);
        goto done;
    }
    b->auth = zactor_new(zauth, NULL);
    if (!b->auth) {
        rc = prt_err_set(err, PRT_ERR_INTERNAL, "cannot start the ZAP handler");
        goto done;
    }
    zstr_sendx(b->auth, "CURVE", b->o->curve_allow, NULL);
    zsock_wait(b->auth);
    zcert_apply(cert, b->routers[1]);
    zsock_set_curve_server(b->routers[1], 1);
    zsock_set_zap_domain(b->routers[1], "prtfarm");
done:
    zcert_destroy(&cert);
    return rc;
}

static prt_rc_t open_sockets(bake_t *b, prt_err_t *err)
{
    prt_rc_t rc;
    if (b->pool) {
        if ((rc = new_router(b, 0, err))) return rc;
        if (zsock_bind(b->routers[0], "%s", pool_endpoint(b->pool)) < 0)
            return prt_err_set(err, PRT_ERR_IO, "cannot bind %s: %s", pool_endpoint(b->pool),
                               zmq_strerror(errno));
    }
    if (b->o->status) {
        b->status = zsock_new(ZMQ_REP);
        if (!b->status) return prt_err_set(err, PRT_ERR_INTERNAL, "cannot create a ZeroMQ socket");
        zsock_set_linger(b->status, 0);
        zsock_set_maxmsgsize(b->status, 256);
        if (zsock_bind(b->status, "%s", b->o->status) < 0)
            return prt_err_set(err, PRT_ERR_IO, "--status %s: %s", b->o->status, zmq_strerror(errno));
    }
    if (b->o->bind_count == 0) return PRT_OK;
    if ((rc = new_router(b, 1, err))) return rc;
    if (b->o->curve_secret && (rc = setup_curve(b, err))) return rc;
    for (int i = 0; i < b->o->bind_count; i++) {
        if (zsock_bind(b->routers[1], "%s", b->o->binds[i]) < 0)
            return prt_err_set(err, PRT_ERR_IO, "--bind %s: %s", b->o->binds[i], zmq_strerror(errno));
    }
    return PRT_OK;
}

/* The event loop: until every job is done, the bake fails or a signal arrives. */
static void run(bake_t *b)
{
    int64_t next_heartbeat = prt_clock_ms() + HEARTBEAT_MS, next_progress = 0, next_tick = 0;
    while (!interrupted && !b->fatal.rc && !farm_finished(b->farm) && !farm_failed(b->farm, NULL)) {
        zmq_pollitem_t items[3];
        int socks[2], count = 0;
        for (int si = 0; si < 2; si++) {
            if (!b->socks[si]) continue;
            items[count] = (zmq_pollitem_t){b->socks[si], 0, ZMQ_POLLIN, 0};
            socks[count++] = si;
        }
        if (b->status) items[count] = (zmq_pollitem_t){zsock_resolve(b->status), 0, ZMQ_POLLIN, 0};
        long wait = 100;
        if (b->pending_count) {
            int64_t due = b->pending_since + FLUSH_MS - prt_clock_ms();
            wait = due < 0 ? 0 : due < wait ? (long)due : wait;
        }
        int rc = zmq_poll(items, count + (b->status ? 1 : 0), wait);
        if (rc > 0 && b->status && (items[count].revents & ZMQ_POLLIN)) answer_status(b);
        if (rc < 0 && errno != EINTR) {
            prt_err_set(&b->fatal, PRT_ERR_INTERNAL, "poll: %s", zmq_strerror(errno));
            break;
        }
        bool drained = true;
        int64_t t0 = prt_clock_ms();
        for (int k = 0; k < count; k++) {
            for (;;) {
                zmq_msg_t parts[PRT_PROTO_MAX_FRAMES + 1];
                bool too_many;
                int n = prt_zmq_recv_parts(b->socks[socks[k]], parts, PRT_PROTO_MAX_FRAMES + 1, &too_many);
                if (n < 0) break;
                on_peer_message(b, socks[k], parts, n, too_many);
                for (int i = 0; i < n; i++) zmq_msg_close(&parts[i]);
                dispatch(b);
                if (b->fatal.rc || farm_finished(b->farm) || prt_clock_ms() - t0 > 250) {
                    drained = false;
                    break;
                }
            }
        }
        /* Accepted results are written in batches: when a batch is full (add_pending), when
         * its oldest result has waited FLUSH_MS, and at once when they are all the bake
         * still lacks. A crash loses at most the jobs in flight and these few. */
        int64_t now = prt_clock_ms();
        if (b->pending_count &&
            (now - b->pending_since >= FLUSH_MS ||
             farm_jobs_done(b->farm) + b->pending_count == farm_job_count(b->farm)))
            intake_flush(b);
        dispatch(b);
        if (now >= next_tick) {
            if (drained) farm_tick(b->farm, now, farm_log, b);
            if (drained) verify_tick(b, now);
            if (b->pool) {
                pool_check(b->pool, pool_exit, b);
                if (pool_exhausted(b->pool) && farm_workers_alive(b->farm) == 0 && b->o->bind_count == 0)
                    prt_err_set(&b->fatal, PRT_ERR_INTERNAL,
                                "the local workers keep dying (restarts exhausted)");
            }
            size_t alive = farm_workers_alive(b->farm);
            if (alive > b->workers_max) b->workers_max = alive;
            dispatch(b);
            next_tick = now + 100;
        }
        if (now >= next_heartbeat) {
            heartbeat_all(b);
            next_heartbeat = now + HEARTBEAT_MS;
        }
        if (now >= next_progress) {
            draw_progress(b);
            next_progress = now + 250;
        }
    }
    intake_flush(b); /* an interrupted bake keeps what it was sent */
}

/* Sends STOP to the live workers this bake started. */
static void stop_local_workers(bake_t *b)
{
    if (!b->farm || !b->socks[0] || prt_proto_encode_stop(&b->buf, NULL) != PRT_OK) return;
    for (int w = 0; w < farm_worker_slots(b->farm); w++) {
        farm_worker_info_t info;
        farm_worker_get(b->farm, w, &info);
        if (!info.alive || !b->pool || !pool_has_pid(b->pool, (pid_t)info.pid) ||
            strcmp(info.hostname, b->hostname))
            continue;
        size_t len;
        const void *id = farm_worker_identity(b->farm, w, &len);
        send_to(b, id, len, &b->buf);
    }
}

/* Sets the run up: its name, options, host name, signal handlers and clock. */
static void run_init(bake_t *b, const char *name, const bake_opts_t *o, const farm_plan_t *plan,
                     const farm_trace_t *trace, const farm_reference_t *ref)
{
    b->name = name;
    b->o = o;
    b->plan = plan;
    b->trace = trace;
    b->ref = ref;
    b->start_ms = prt_clock_ms();
    b->progress = !o->quiet && isatty(STDERR_FILENO);
    b->stage = "checking the cache";
    if (gethostname(b->hostname, sizeof b->hostname - 1) != 0 || !b->hostname[0])
        snprintf(b->hostname, sizeof b->hostname, "localhost");
    for (char *p = b->hostname; *p; p++)
        if (*p < 0x20 || *p > 0x7e) *p = '?';
    prt_zmq_catch_signals(on_signal);
}

/* Sizes the run (jobs, batches) and allocates its tables; *done gets job_count flags. */
static prt_rc_t run_alloc(bake_t *b, bool bake, uint8_t **done, prt_err_t *err)
{
    const farm_plan_t *plan = b->plan;
    uint64_t per_vertex = plan->stride_words * 8 + plan->coeff_count * 4;
    uint64_t K = (uint64_t)b->o->job_vertices, V = plan->mesh->vertex_count;
    if (K * per_vertex > FARM_MAX_JOB_BYTES || K * plan->stride_words * 8 > PRT_PROTO_MAX_JOB_BITS)
        return prt_err_set(err, PRT_ERR_ARG, "--job-vertices %ld: a job of %llu MB is too large; "
                           "use fewer vertices a job", b->o->job_vertices,
                           (unsigned long long)(K * per_vertex >> 20));
    b->bake_jobs = bake ? (size_t)((V + K - 1) / K) : 0;
    b->trace_jobs = b->trace ? (size_t)b->trace->tile_count : 0;
    b->job_count = b->bake_jobs + b->trace_jobs + (b->ref ? (size_t)b->ref->tile_count : 0);
    b->chunk_room = (size_t)((K + FARM_CHUNK_VERTICES - 1) / FARM_CHUNK_VERTICES + 1);
    if (b->o->order_window > 0 && V > (uint64_t)b->o->order_window) /* listed: a chunk a row */
        b->chunk_room = (size_t)(K < V ? K : V);
    b->batch_max = b->chunk_room >= BATCH_CHUNKS ? 1 : BATCH_CHUNKS / b->chunk_room;
    if (b->batch_max > BATCH_JOBS) b->batch_max = BATCH_JOBS;
    b->pending = calloc(b->batch_max, sizeof *b->pending);
    bool batches = true;
    for (int a = 0; a < BATCH_ARTIFACTS; a++) {
        size_t room = a <= BATCH_COEFFS ? b->batch_max * b->chunk_room : b->batch_max;
        batches &= (b->batch[a] = calloc(room, sizeof *b->batch[a])) != NULL;
    }
    b->jobs = calloc(b->job_count ? b->job_count : 1, sizeof *b->jobs);
    *done = calloc(b->job_count ? b->job_count : 1, 1);
    if (!b->pending || !batches || !b->jobs || !*done)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    return PRT_OK;
}

/* Moves the encoded SCENE and ENVMAP into the copies every registration shares. */
static prt_rc_t share_messages(bake_t *b, prt_err_t *err)
{
    if (!(b->scene = shared_msg_new(&b->scene_buf)) ||
        (b->ref && !(b->env = shared_msg_new(&b->env_buf))))
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    return PRT_OK;
}

/* A batch's next run: its SCENE to every worker registered (each replaces its scene) and the
 * time to check it. */
static void announce_scene(bake_t *b)
{
    send_alive(b, NULL, b->scene);
    /* Each checks it before it speaks again, as a worker just registered (on_ready). */
    int64_t until = prt_clock_ms() + (int64_t)(b->scene_bytes / SCENE_BYTES_PER_MS);
    for (int w = 0; w < farm_worker_slots(b->farm); w++) farm_worker_quiet(b->farm, w, until);
    b->workers_max = farm_workers_alive(b->farm);
}

/* Runs what the cache lacks through the farm: the SCENE (and ENVMAP), sockets, the local
 * pool (a batch's from its earlier runs), the loop, then the pool stopped (unless a batch's).
 * PRT_OK, or why the run ended early. */
static prt_rc_t run_farm(bake_t *b, const bake_report_t *rep, prt_err_t *err)
{
    const bake_opts_t *o = b->o;
    bool opened = b->socks[0] || b->socks[1]; /* by an earlier run of the batch */
    if (prt_proto_encode_scene(&b->scene_buf, &b->plan->scene, err) ||
        prt_proto_scene_hash(&b->plan->scene, b->scene_hash, err))
        return err->rc;
    b->scene_bytes = b->scene_buf.len;
    if (!opened && o->workers > 0 && !(b->pool = pool_new(err))) return err->rc;
    if (!opened && open_sockets(b, err)) return err->rc;
    if (b->ref && prt_proto_encode_envmap(&b->env_buf, &b->ref->env, err)) return err->rc;
    if (share_messages(b, err)) return err->rc;
    b->stage = rep->reused_jobs < b->bake_jobs ? "baking"
               : rep->trace_reused < b->trace_jobs ? "tracing" : "integrating";
    if (opened) announce_scene(b);
    else if (b->pool && pool_start(b->pool, (int)o->workers, (int)o->threads, err)) return err->rc;
    run(b);
    if (!b->session) { /* a batch's workers stay for its next run */
        b->stage = "stopping";
        stop_local_workers(b);
        if (b->pool) pool_stop(b->pool, 3000);
    }
    const char *why;
    if (interrupted)
        return prt_err_set(err, PRT_ERR_INTERNAL, "interrupted; the next identical command resumes");
    if (b->fatal.rc) {
        *err = b->fatal;
        return err->rc;
    }
    if (farm_failed(b->farm, &why)) return prt_err_set(err, PRT_ERR_INTERNAL, "%s", why);
    return PRT_OK;
}

/* Frees the farm b holds: pool, sockets, ZAP handler, status socket, scheduler, peers.
 * This function can't fail. */
static void close_farm(bake_t *b)
{
    pool_destroy(&b->pool);
    zsock_destroy(&b->routers[0]);
    zsock_destroy(&b->routers[1]);
    b->socks[0] = b->socks[1] = NULL;
    zactor_destroy(&b->auth);
    zsock_destroy(&b->status);
    farm_destroy(&b->farm);
    free(b->peers);
    b->peers = NULL;
    b->peer_cap = 0;
}

/* Swaps the farm of run b (scheduler, pool, sockets, peers) with its session's: lends it
 * to the run at its start (the run's fields are empty) and gives it back at its end (the
 * session's are empty then). Nothing without a session. This function can't fail. */
#define SWAP(x, y) do { __typeof__(x) swap_ = (x); (x) = (y); (y) = swap_; } while (0)
static void session_swap(bake_t *b)
{
    bake_session_t *s = b->session;
    if (!s) return;
    SWAP(b->farm, s->farm);
    SWAP(b->pool, s->pool);
    SWAP(b->auth, s->auth);
    SWAP(b->status, s->status);
    SWAP(b->peers, s->peers);
    SWAP(b->peer_cap, s->peer_cap);
    for (int i = 0; i < 2; i++) {
        SWAP(b->routers[i], s->routers[i]);
        SWAP(b->socks[i], s->socks[i]);
    }
}

/* Fills the report, says what was dropped, and frees everything the run holds (a batch's
 * farm goes back to its session). */
static void run_finish(bake_t *b, bake_report_t *rep)
{
    clear_progress(b);
    rep->jobs = b->bake_jobs;
    rep->trace_jobs = b->trace_jobs;
    rep->ref_jobs = b->job_count - b->bake_jobs - b->trace_jobs;
    rep->rays = b->rays;
    rep->workers = b->workers_max;
    rep->seconds = elapsed_s(b);
    rep->verified_jobs = b->verified_jobs;
    rep->mismatches = b->mismatches;
    rep->unverified = b->unverified;
    rep->quarantined = b->quarantined;
    if (b->unverified && !b->o->quiet)
        fprintf(stderr, "prt-coordinator %s: %llu result%s drawn for a check stayed unverified "
                "(no other worker to compute %s)\n", b->name, (unsigned long long)b->unverified,
                b->unverified == 1 ? "" : "s", b->unverified == 1 ? "it" : "them");
    verify_free(b);
    if (b->dropped && !b->o->quiet)
        fprintf(stderr, "prt-coordinator %s: %llu bad messages dropped\n", b->name,
                (unsigned long long)b->dropped);
    int cut = peers_cut_off(b);
    if (cut && !b->o->quiet)
        fprintf(stderr, "prt-coordinator %s: %d worker%s cut off (hostile or broken), their jobs "
                "done by the others\n", b->name, cut, cut == 1 ? "" : "s");
    if (b->duplicates && !b->o->quiet)
        fprintf(stderr, "prt-coordinator %s: %llu result%s came twice (jobs done twice), "
                "dropped\n", b->name, (unsigned long long)b->duplicates,
                b->duplicates == 1 ? "" : "s");
    for (size_t k = 0; k < b->pending_count; k++)
        for (int i = 0; i < b->pending[k].part_count; i++) zmq_msg_close(&b->pending[k].parts[i]);
    session_swap(b); /* a batch's farm back to its session */
    free(b->pending);
    for (int a = 0; a < BATCH_ARTIFACTS; a++) free(b->batch[a]);
    free(b->jobs);
    free(b->job_bits);
    free(b->order);
    free(b->order_at);
    free(b->job_list);
    chunks_destroy(&b->occ_chunks);
    chunks_destroy(&b->coeff_chunks);
    prt_buf_free(&b->env_buf);
    close_farm(b);
    prt_cache_close(&b->cache);
    prt_buf_free(&b->scene_buf);
    shared_msg_release(&b->scene);
    shared_msg_release(&b->env);
    prt_buf_free(&b->buf);
}

/* Declares the artifacts the run writes (again after a heal: the new cache may lack them):
 * the trace's, the reference's and, once planned (occ_chunks made), the bake's. */
static prt_rc_t declare_run(bake_t *b, prt_err_t *err)
{
    if (b->trace && farm_trace_declare(b->trace, b->cache, err)) return err->rc;
    if (b->ref && farm_reference_declare(b->ref, b->cache, err)) return err->rc;
    if (b->occ_chunks && farm_plan_declare(b->plan, b->cache, err)) return err->rc;
    return PRT_OK;
}

bool runtime_cache_heal(bake_t *b, uint64_t *lost, prt_err_t *err)
{
    uint64_t kept, unread;
    if (!prt_cache_malformed(b->cache)) return false;
    if (prt_cache_heal(b->cache, &kept, &unread)) {
        prt_err_set(err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(b->cache));
        return false;
    }
    clear_progress(b);
    fprintf(stderr, "prt-coordinator %s: %s\n", b->name, prt_cache_notice(b->cache));
    if (lost) *lost = unread;
    return declare_run(b, err) == PRT_OK;
}

/* Declares the run's artifacts and plans its jobs (plan_jobs, done[j] for those the cache
 * holds); a cache found malformed on the way is set aside and started anew with what it still
 * held (runtime_cache_heal), and the run planned again on it, once. */
static prt_rc_t plan_run(bake_t *b, bool bake, uint8_t *done, prt_err_t *err)
{
    for (int attempt = 0;; attempt++) {
        if (!declare_run(b, err) && !plan_jobs(b, bake, done, err)) return PRT_OK;
        if (attempt > 0 || !runtime_cache_heal(b, NULL, err)) return err->rc;
        memset(done, 0, b->job_count ? b->job_count : 1);
        chunks_destroy(&b->occ_chunks);
        chunks_destroy(&b->coeff_chunks);
        free(b->job_bits);
        b->job_bits = NULL;
        free(b->order);
        free(b->order_at);
        free(b->job_list);
        b->order = b->order_at = NULL;
        b->job_list = NULL;
    }
}

/* The scheduler of run b: a new one, or the session's on to its next run. */
static prt_rc_t run_scheduler(bake_t *b, const uint8_t *done, prt_err_t *err)
{
    int64_t lease_ms = (int64_t)(b->o->lease_s * 1000);
    if (b->farm) {
        if (!farm_next_run(b->farm, b->job_count, done, lease_ms, prt_clock_ms()))
            return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        return PRT_OK;
    }
    b->farm = farm_new(b->job_count, done, lease_ms, HEARTBEAT_MS, MAX_FAILURES);
    return b->farm ? PRT_OK : prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
}

/* bake_run through session s (NULL: a farm of its own). */
static int run_plan(bake_session_t *s, const char *name, const bake_opts_t *o,
                    const farm_plan_t *plan, bool bake, const farm_trace_t *trace,
                    const farm_reference_t *ref, bake_report_t *rep, prt_err_t *err)
{
    for (int i = 0; i < o->bind_count && !(s && s->farm); i++)
        if (tcp_beyond_loopback(o->binds[i]) && !o->curve_secret)
            fprintf(stderr, "prt-coordinator %s: warning: %s is not encrypted (--insecure)\n",
                    name, o->binds[i]);
    bake_t b = {0};
    uint8_t *done = NULL;
    int code = 1;
    memset(rep, 0, sizeof *rep);
    run_init(&b, name, o, plan, trace, ref);
    b.session = s;
    session_swap(&b); /* a batch's farm lent to this run */
    if (run_alloc(&b, bake, &done, err)) goto fail;
    if (prt_cache_open(o->set.cache_path, PRT_CACHE_CREATE | PRT_CACHE_SET_ASIDE, &b.cache, err))
        goto fail;
    if (prt_cache_notice(b.cache)[0])
        fprintf(stderr, "prt-coordinator %s: %s\n", name, prt_cache_notice(b.cache));
    if (plan_run(&b, bake, done, err) || run_scheduler(&b, done, err)) goto fail;
    rep->order_window = b.order ? (uint64_t)o->order_window : 0;
    if (verify_init(&b, err)) goto fail;
    for (size_t j = 0; j < b.job_count; j++) {
        if (!done[j]) continue;
        if (j < b.bake_jobs) b.vertices_done += b.jobs[j].end - b.jobs[j].begin;
        size_t *reused = j < b.bake_jobs ? &rep->reused_jobs
                         : j < b.bake_jobs + b.trace_jobs ? &rep->trace_reused : &rep->ref_reused;
        (*reused)++;
    }
    if (!farm_finished(b.farm) && run_farm(&b, rep, err)) goto fail;
    code = 0;
fail:
    run_finish(&b, rep);
    free(done);
    return code;
}

int bake_run(const char *name, const bake_opts_t *o, const farm_plan_t *plan, bool bake,
             const farm_trace_t *trace, const farm_reference_t *ref, bake_report_t *rep,
             prt_err_t *err)
{
    return run_plan(NULL, name, o, plan, bake, trace, ref, rep, err);
}

prt_rc_t bake_run_read(const char *name, const bake_opts_t *o, const farm_plan_t *plan,
                       const farm_trace_t *trace, bake_report_t *rep, bake_read_fn *read,
                       void *ctx, prt_err_t *err)
{
    bake_opts_t listed = *o;
    listed.check_on_read = !o->verify;
    if (run_plan(NULL, name, &listed, plan, true, trace, NULL, rep, err))
        return err->rc ? err->rc : PRT_ERR_INTERNAL;
    prt_rc_t rc = read(ctx, err);
    if (rc != PRT_ERR_CACHE || !listed.check_on_read) return rc;
    fprintf(stderr, "prt-coordinator %s: %s; checking every chunk of the bake\n", name, err->msg);
    prt_err_clear(err);
    listed.check_on_read = false;
    if (run_plan(NULL, name, &listed, plan, true, trace, NULL, rep, err))
        return err->rc ? err->rc : PRT_ERR_INTERNAL;
    return read(ctx, err);
}

/* ---------------------------------------------------------------------------------------
 * Sessions: one farm for a batch of runs. */

uint64_t bake_part_max(const bake_opts_t *o, const farm_plan_t *plan)
{
    uint64_t vertex = plan->coeff_count * 4 > plan->stride_words * 8 ? plan->coeff_count * 4
                                                                      : plan->stride_words * 8;
    return (uint64_t)o->job_vertices * vertex;
}

bake_session_t *bake_session_new(const bake_opts_t *o, uint64_t part_max, prt_err_t *err)
{
    bake_session_t *s = calloc(1, sizeof *s);
    if (!s) {
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        return NULL;
    }
    s->o = o;
    s->part_max = part_max;
    return s;
}

void bake_session_asset(bake_session_t *self, size_t asset, size_t assets, const char *label)
{
    self->asset = asset;
    self->assets = assets;
    snprintf(self->label, sizeof self->label, "%s", label);
}

int bake_session_run(bake_session_t *self, const bake_opts_t *o, const farm_plan_t *plan,
                     bake_report_t *rep, prt_err_t *err)
{
    return run_plan(self, "bake", o, plan, true, NULL, NULL, rep, err);
}

void bake_session_destroy(bake_session_t **self_p)
{
    if (!self_p || !*self_p) return;
    bake_t b = {0};
    run_init(&b, "bake", (*self_p)->o, NULL, NULL, NULL);
    b.session = *self_p;
    session_swap(&b);
    stop_local_workers(&b);
    if (b.pool) pool_stop(b.pool, 3000);
    close_farm(&b);
    prt_buf_free(&b.buf);
    free(*self_p);
    *self_p = NULL;
}
