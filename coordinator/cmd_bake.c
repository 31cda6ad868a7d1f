/* cmd_bake.c: the bake. Splits the mesh's vertices into jobs, skips those whose chunks the
 * cache holds (cache hit, resume), hands the rest to workers over a ROUTER socket by credit,
 * checks every answer against its job and writes each result to the cache as it arrives.
 * The decisions (queue, leases, retries, lost workers) are farm.h's; the local workers are
 * pool.h's; this file moves messages and reports. */
#include "cli.h"
#include "bake.h"
#include "chunks.h"
#include "commands.h"
#include "farm.h"
#include "pool.h"

#include "cache.h"
#include "proto.h"
#include "trace.h"
#include "zmq_parts.h"

#include <czmq.h>
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/stat.h>
#include <unistd.h>

#define HEARTBEAT_MS 1000    /* heartbeat interval, both ways */
#define MAX_FAILURES 4       /* attempts of a job before the bake fails */
#define MAX_CREDIT 256       /* most jobs one worker may hold, whatever it asks */
#define LOG_FULL_LIMIT 50    /* dropped messages logged in full before only every 1000th */
#define BATCH_CHUNKS 4096    /* most chunks of accepted results held before they are written */
#define BATCH_JOBS 256       /* most accepted results held before they are written */
#define FLUSH_MS 50          /* longest an accepted result waits to be written */
#define BATCH_BYTES (64u << 20) /* most bytes of accepted results held before they are written */


/* An accepted result waiting to be written with the others of its batch: the message's
 * frames are kept as they came (no copy). */
typedef struct pending {
    size_t job;                                /* the job it answers */
    uint64_t rays;                             /* the rays it reports */
    zmq_msg_t parts[PRT_PROTO_MAX_FRAMES + 1]; /* the message's frames, moved here */
    int part_count;                            /* how many of them */
    int frame[2];                              /* which holds its parts (occlusion: bits [0]
                                                  and coefficients [1]; others: [0]) */
    size_t offset[2];                          /* where in that frame they start */
} pending_t;

/* What a job computes: a record built once, when the run is planned. */
typedef enum job_kind {
    JOB_OCCLUSION = 0, /* a vertex range: bits and coefficients */
    JOB_COEFFS = 1,    /* a vertex range whose bits the cache holds: coefficients only */
    JOB_TRACE = 2,     /* a band of the image's primary rays */
    JOB_REFERENCE = 3  /* a band of the reference image */
} job_kind_t;

typedef struct job {
    job_kind_t kind; /* what it computes */
    uint64_t begin;  /* OCCLUSION, COEFFS: first vertex ... */
    uint64_t end;    /* ... one past the last */
    uint64_t band;   /* TRACE, REFERENCE: its band, the chunk of its artifact */
} job_t;

/* A running bake. */
typedef struct bake {
    const char *name;            /* the command, for messages */
    const bake_opts_t *o;        /* its options */
    const farm_plan_t *plan;     /* mesh, directions, keys */
    const farm_trace_t *trace;   /* the image's trace bands, or NULL */
    prt_cache_t *cache;          /* the store */
    farm_t *farm;                /* the scheduler */
    pool_t *pool;                /* local workers, NULL with --workers 0 */
    zsock_t *routers[2];         /* ROUTER sockets: [0] the local pool's ipc endpoint,
                                    [1] the --bind endpoints (CURVE with --curve-secret) */
    void *socks[2];              /* their libzmq handles (NULL when unused) */
    zactor_t *auth;              /* the ZAP handler admitting --curve-allow keys, or NULL */
    zsock_t *status;             /* REP socket of --status, or NULL */
    prt_buf_t scene_buf;         /* the SCENE, encoded once */
    prt_buf_t buf;               /* scratch for other messages */
    uint8_t scene_hash[PRT_PROTO_HASH_SIZE]; /* what JOBs and RESULTs name */
    job_t *jobs;                 /* the jobs of the run: bake_jobs vertex ranges, then
                                    trace_jobs trace bands, then the reference bands */
    size_t job_count;            /* how many */
    size_t bake_jobs;            /* vertex jobs (the first ones) */
    size_t trace_jobs;           /* trace bands (after them) */
    size_t chunk_room;           /* most chunks of an artifact one vertex job completes */
    chunks_t *occ_chunks;        /* the occlusion artifact's chunks, gathered */
    chunks_t *coeff_chunks;      /* the coefficients' chunks, gathered */
    uint64_t *cached_bits;       /* the bits the cache holds, for COEFFS jobs (else NULL) */
    const farm_reference_t *ref; /* the reference's bands (the last jobs), or NULL */
    prt_buf_t env_buf;           /* the ENVMAP, encoded once (with ref) */
    uint64_t rays;               /* rays of the results accepted */
    uint64_t vertices_done;      /* vertices of the jobs done (reused included) */
    size_t workers_max;          /* most workers alive at once */
    uint64_t dropped;            /* messages dropped */
    uint64_t duplicates;         /* late duplicate results dropped */
    int64_t start_ms;            /* when the bake began */
    bool progress;               /* draw progress on stderr */
    bool progress_drawn;         /* a progress line is on the terminal */
    const char *stage;           /* what the bake is doing, for the progress line */
    char hostname[PRT_PROTO_HOSTNAME_MAX + 1]; /* this host, to recognise local workers */
    prt_err_t fatal;             /* why the bake stops early, rc PRT_OK if it does not */
    pending_t *pending;          /* accepted results not written yet (batch_max of room) */
    size_t pending_count;        /* how many */
    uint64_t pending_bytes;      /* their result bytes */
    int64_t pending_since;       /* when the oldest of them was accepted (ms) */
    size_t batch_max;            /* most results a batch holds */
    prt_cache_chunk_t *batch_bits; /* the batch's occlusion chunks (batch_max * chunk_room) */
    prt_cache_chunk_t *batch_coeffs; /* the batch's coefficient chunks (as many) */
    prt_cache_chunk_t *batch_trace; /* the batch's trace chunks (batch_max) */
    prt_cache_chunk_t *batch_ref;   /* the batch's reference chunks (batch_max) */
} bake_t;

static volatile sig_atomic_t interrupted = 0;

static void on_signal(int sig)
{
    (void)sig;
    interrupted = 1;
}

static int64_t now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

static const char FARM_USAGE[] =
    "  --job-vertices K    vertices a job, 1 or more (default 512); the cache keeps its own\n"
    "                      chunks, so any job size gives the same bytes\n"
    "  --workers N         local prt-worker processes (default: one per core; 0: only\n"
    "                      remote workers through --bind)\n"
    "  --worker-threads T  compute threads of each local worker (default 1)\n"
    "  --bind ENDPOINT     also accept remote workers there (e.g. tcp://0.0.0.0:5555);\n"
    "                      a TCP endpoint beyond loopback needs CURVE or --insecure\n"
    "  --insecure          allow --bind to a non-loopback TCP endpoint without encryption\n"
    "  --curve-secret FILE encrypt the --bind endpoints with CURVE, with this key pair\n"
    "                      (the NAME_secret file of prt-coordinator keygen NAME) ...\n"
    "  --curve-allow DIR   ... and admit only workers whose public key file is in DIR\n"
    "                      (local pool workers use the private ipc endpoint)\n"
    "  --lease-seconds S   a job not answered in S seconds goes back to the queue\n"
    "                      (default 120)\n"
    "  --verify            check the checksum of every chunk the cache holds before\n"
    "                      reusing it (a corrupt one is computed again)\n"
    "  --status ENDPOINT   answer prt-coordinator status --connect ENDPOINT there\n"
    "                      (e.g. ipc:///tmp/bake.status or tcp://127.0.0.1:5556)\n"
    "  --quiet             no progress line\n";

const char *bake_opts_usage(void)
{
    static char text[sizeof FARM_USAGE + 4096];
    if (!text[0]) snprintf(text, sizeof text, "%s%s", farm_settings_usage(), FARM_USAGE);
    return text;
}

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator bake --mesh FILE [options]\n"
            "\n"
            "Bakes the occlusion bits of every vertex of FILE and their SH coefficients to\n"
            "degree 2L (from which the transfer matrices of every order up to L follow)\n"
            "through workers, into the cache. What the cache holds already is not computed\n"
            "again; coefficients of a new order come from cached bits without casting a ray.\n"
            "\n"
            "%s"
            "\n"
            "The last line printed is always\n"
            "  bake: vertices=V rays=R jobs=J reused_jobs=U workers=W seconds=S mrays_per_s=M\n",
            bake_opts_usage());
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

static void logf_line(bake_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void logf_line(bake_t *b, const char *fmt, ...)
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
static void log_drop(bake_t *b, const char *why)
{
    b->dropped++;
    if (b->dropped <= LOG_FULL_LIMIT || b->dropped % 1000 == 0)
        logf_line(b, "dropped a message (%llu so far): %s", (unsigned long long)b->dropped, why);
}

static double elapsed_s(const bake_t *b) { return (double)(now_ms() - b->start_ms) / 1000.0; }

static void draw_progress(bake_t *b)
{
    if (!b->progress) return;
    double s = elapsed_s(b);
    size_t done = b->farm ? farm_jobs_done(b->farm) : 0, reused = b->farm ? farm_jobs_reused(b->farm) : 0;
    double mrays = s > 0 ? (double)b->rays / s / 1e6 : 0;
    char eta[32] = "--";
    size_t computed = done - reused, left = b->job_count - done;
    if (computed > 0 && s > 0) snprintf(eta, sizeof eta, "%.0f s", s / (double)computed * (double)left);
    fprintf(stderr, "\r\033[K%s: %s  jobs %zu/%zu  vertices %llu/%zu  %.2f Mrays/s  ETA %s  workers %zu",
            b->name, b->stage, done, b->job_count, (unsigned long long)b->vertices_done,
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
static const prt_camera_t *band_tile(const bake_t *b, const job_t *job, prt_msg_tile_t *tile)
{
    const prt_camera_t *cam = job->kind == JOB_TRACE ? &b->trace->camera : &b->ref->camera;
    farm_band_tile(cam, job->band, tile);
    return cam;
}

static void dispatch(bake_t *b)
{
    int w;
    size_t j;
    while (!b->fatal.rc && farm_dispatch(b->farm, now_ms(), &w, &j)) {
        prt_msg_job_t job = {0};
        job.job_id = farm_job_id(b->farm, j);
        memcpy(job.scene_hash, b->scene_hash, sizeof job.scene_hash);
        const job_t *jb = &b->jobs[j];
        switch (jb->kind) {
        case JOB_OCCLUSION:
        case JOB_COEFFS:
            job.kind = jb->kind == JOB_OCCLUSION ? PRT_JOB_OCCLUSION : PRT_JOB_COEFFS;
            job.vertex_begin = jb->begin;
            job.vertex_end = jb->end;
            if (jb->kind == JOB_COEFFS) {
                job.bits = (const uint8_t *)(b->cached_bits + jb->begin * b->plan->stride_words);
                job.bits_len = (jb->end - jb->begin) * b->plan->stride_words * 8;
            }
            break;
        case JOB_TRACE:
            job.kind = PRT_JOB_TRACE_TILE;
            job.camera = *band_tile(b, jb, &job.tile);
            break;
        case JOB_REFERENCE:
            job.kind = PRT_JOB_REFERENCE_TILE;
            job.camera = *band_tile(b, jb, &job.tile);
            memcpy(job.env_hash, b->ref->env.env_hash, sizeof job.env_hash);
            job.spp = b->ref->spp;
            job.shininess = b->ref->shininess;
            job.seed = b->ref->seed;
            break;
        }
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

static void heartbeat_all(bake_t *b)
{
    if (prt_proto_encode_heartbeat(&b->buf, NULL) != PRT_OK) return;
    for (int w = 0; w < farm_worker_slots(b->farm); w++) {
        farm_worker_info_t info;
        farm_worker_get(b->farm, w, &info);
        if (!info.alive) continue;
        size_t len;
        const void *id = farm_worker_identity(b->farm, w, &len);
        send_to(b, id, len, &b->buf);
    }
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
static void flush_pending(bake_t *b)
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
    if (b->pending_count == 0) b->pending_since = now_ms();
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
    if (b->pending_count == b->batch_max || b->pending_bytes >= BATCH_BYTES) flush_pending(b);
}

static void on_ready(bake_t *b, const void *id, size_t idlen, const prt_msg_ready_t *ready)
{
    prt_msg_ready_t r = *ready;
    if (r.credit > MAX_CREDIT) r.credit = MAX_CREDIT;
    int w = farm_worker_add(b->farm, id, idlen, &r, now_ms());
    if (w < 0) {
        log_drop(b, "out of memory for a worker");
        return;
    }
    size_t alive = farm_workers_alive(b->farm);
    if (alive > b->workers_max) b->workers_max = alive;
    send_to(b, id, idlen, &b->scene_buf);
    if (b->ref) send_to(b, id, idlen, &b->env_buf);
}

static void on_result(bake_t *b, int w, const prt_msg_result_t *r, const char *who,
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

/* Handles one message from ROUTER socket si (parts[0] is the sender's routing id). An
 * accepted RESULT's parts are moved into the batch (left empty: closing them is harmless). */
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
        farm_worker_seen(b->farm, w, now_ms());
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
    /* A READY of another protocol version: refuse it in our version, so it can say why. */
    const uint8_t *h = frames[0].data;
    if (frames[0].len >= 8 && !memcmp(h, "PRTF", 4)) {
        unsigned version = h[4] | (unsigned)h[5] << 8, type = h[6] | (unsigned)h[7] << 8;
        if (version != PRT_PROTO_VERSION) {
            if (type == PRT_MSG_READY) {
                logf_line(b, "refused %s: it speaks protocol version %u, this coordinator %d",
                          who, version, PRT_PROTO_VERSION);
                prt_msg_error_t e = {0};
                e.code = PRT_ERR_PROTOCOL;
                snprintf(e.message, sizeof e.message,
                         "protocol version %u, expected %d: this coordinator refuses the worker",
                         version, PRT_PROTO_VERSION);
                if (prt_proto_encode_error(&b->buf, &e, NULL) == PRT_OK) send_to(b, id, idlen, &b->buf);
                return;
            }
        }
    }
    if (prt_proto_decode(frames, (size_t)n - 1, &msg, &err) != PRT_OK) {
        char why[1200];
        snprintf(why, sizeof why, "%s: %s", who, err.msg);
        log_drop(b, why);
        return;
    }
    if (msg.type == PRT_MSG_READY) {
        on_ready(b, id, idlen, &msg.u.ready);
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
        on_result(b, w, &msg.u.result, who, parts, n);
        break;
    case PRT_MSG_ERROR: {
        size_t j;
        char text[PRT_PROTO_TEXT_MAX + 400];
        snprintf(text, sizeof text, "%s: %s", who, msg.u.error.message);
        if (msg.u.error.job_id && farm_job_lookup(b->farm, msg.u.error.job_id, &j)) {
            logf_line(b, "job %zu failed on %s", j, text);
            farm_job_failed(b->farm, w, j, text);
        } else {
            logf_line(b, "%s", text);
        }
        break;
    }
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

/* ---------------------------------------------------------------------------------------
 * Status. */

/* A worker's state for status: busy (holds jobs), idle (alive, holds none), lost (no longer
 * alive: it stopped answering, exited or was dropped). */
static const char *worker_state(const farm_worker_info_t *i)
{
    if (!i->alive) return "lost";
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
                            "workers: %zu alive\n",
                            b->stage, b->o->set.mesh_path, b->plan->mesh->vertex_count, done,
                            b->job_count, reused, farm_jobs_queued(b->farm),
                            (unsigned long long)b->vertices_done, b->plan->mesh->vertex_count,
                            (unsigned long long)b->rays, s > 0 ? (double)b->rays / s / 1e6 : 0, s, eta,
                            (unsigned long long)b->duplicates, farm_workers_alive(b->farm));
    for (int w = 0; w < farm_worker_slots(b->farm) && len < cap; w++) {
        farm_worker_info_t i;
        farm_worker_get(b->farm, w, &i);
        len += (size_t)snprintf(text + len, cap - len,
                                "  worker %u@%s host=%s pid=%u state=%s threads=%u credit=%u held=%u "
                                "done=%llu %s\n", i.pid, i.hostname, i.hostname, i.pid, worker_state(&i),
                                i.threads, i.credit, i.held, (unsigned long long)i.done,
                                i.alive ? "alive" : "gone");
    }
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

/* True for tcp:// endpoints whose host is not a loopback address. */
static bool tcp_beyond_loopback(const char *ep)
{
    if (strncmp(ep, "tcp://", 6)) return false;
    const char *host = ep + 6;
    return strncmp(host, "127.", 4) && strncmp(host, "localhost:", 10) && strncmp(host, "[::1]:", 6);
}

/* Which chunks of artifact key the cache holds (*have, malloc'd), checked with --verify. */
static prt_rc_t present_chunks(bake_t *b, const uint8_t *key, uint8_t **have, prt_err_t *err)
{
    uint64_t n;
    prt_rc_t rc = prt_cache_present(b->cache, key, b->o->verify, have, &n);
    if (rc) prt_err_set(err, rc, "%s", prt_cache_errmsg(b->cache));
    return rc;
}

/* Copies one cached occlusion chunk into b->cached_bits. */
static prt_rc_t take_bits(void *ctx, uint64_t index, const void *data, size_t length)
{
    bake_t *b = ctx;
    uint64_t begin, end;
    if (index >= chunks_count(b->occ_chunks)) return PRT_ERR_CACHE;
    chunks_range(b->occ_chunks, index, &begin, &end);
    size_t want = (size_t)(end - begin) * b->plan->stride_words * 8;
    if (length != want) return PRT_ERR_CACHE;
    memcpy(b->cached_bits + begin * b->plan->stride_words, data, length);
    return PRT_OK;
}

/* Whether every chunk of [begin, end) is marked in have. */
static bool range_held(const uint8_t *have, uint64_t begin, uint64_t end)
{
    for (uint64_t c = begin / FARM_CHUNK_VERTICES; c * FARM_CHUNK_VERTICES < end; c++)
        if (!have[c]) return false;
    return true;
}

/* The vertex jobs of the bake: which the cache holds (done), which need coefficients only
 * (their bits are cached: COEFFS jobs, whose bits are read here), the chunkings that gather
 * the results. Coefficients complete at a higher degree serve this order: nothing to do. */
static prt_rc_t plan_vertex_jobs(bake_t *b, uint8_t *done, prt_err_t *err)
{
    const farm_plan_t *plan = b->plan;
    uint8_t *occ = NULL, *coe = NULL, key[PRT_CACHE_KEY_SIZE];
    int degree;
    bool need_bits = false;
    prt_rc_t rc = farm_find_coeffs(plan, b->cache, plan->order, &degree, key, err);
    if (rc) return rc;
    if (degree > plan->coeff_degree) {
        memset(done, 1, b->bake_jobs);
        return PRT_OK;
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
    uint64_t V = plan->mesh->vertex_count;
    b->occ_chunks = chunks_new(V, FARM_CHUNK_VERTICES, plan->stride_words * 8, occ);
    b->coeff_chunks = chunks_new(V, FARM_CHUNK_VERTICES, plan->coeff_count * 4, coe);
    if (!b->occ_chunks || !b->coeff_chunks) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        goto done;
    }
    if (need_bits) {
        b->cached_bits = calloc(V * plan->stride_words, sizeof *b->cached_bits);
        if (!b->cached_bits) {
            rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the cached bits");
            goto done;
        }
        rc = prt_cache_foreach(b->cache, plan->occlusion_key, take_bits, b);
        if (rc)
            prt_err_set(err, PRT_ERR_CACHE, "reading the cached occlusion bits: %s (try --verify)",
                        prt_cache_errmsg(b->cache)[0] ? prt_cache_errmsg(b->cache)
                                                      : "a chunk of the wrong size");
    }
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
    /* A worker holds at most MAX_CREDIT jobs: a peer that lets this many messages pile up
     * (say by sending READY after READY, each answered with a SCENE) loses the excess. */
    zsock_set_sndhwm(b->routers[si], 4 * MAX_CREDIT + 64);
    zsock_set_rcvhwm(b->routers[si], 10000);
    /* No frame may be larger than the largest part of a RESULT. */
    uint64_t vertex = b->plan->coeff_count * 4 > b->plan->stride_words * 8
                          ? b->plan->coeff_count * 4 : b->plan->stride_words * 8;
    uint64_t part = (uint64_t)b->o->job_vertices * vertex;
    if (b->trace) {
        uint64_t band = (uint64_t)b->trace->camera.width * FARM_TRACE_ROWS * sizeof(prt_trace_pixel_t);
        if (band > part) part = band;
    }
    if (b->ref) {
        uint64_t band = (uint64_t)b->ref->camera.width * FARM_TRACE_ROWS * 24;
        if (band > part) part = band;
    }
    int64_t maxmsg = (int64_t)part + 4096;
    zmq_setsockopt(b->socks[si], ZMQ_MAXMSGSIZE, &maxmsg, sizeof maxmsg);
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
    int64_t next_heartbeat = now_ms() + HEARTBEAT_MS, next_progress = 0, next_tick = 0;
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
            int64_t due = b->pending_since + FLUSH_MS - now_ms();
            wait = due < 0 ? 0 : due < wait ? (long)due : wait;
        }
        int rc = zmq_poll(items, count + (b->status ? 1 : 0), wait);
        if (rc > 0 && b->status && (items[count].revents & ZMQ_POLLIN)) answer_status(b);
        if (rc < 0 && errno != EINTR) {
            prt_err_set(&b->fatal, PRT_ERR_INTERNAL, "poll: %s", zmq_strerror(errno));
            break;
        }
        bool drained = true;
        int64_t t0 = now_ms();
        for (int k = 0; k < count; k++) {
            for (;;) {
                zmq_msg_t parts[PRT_PROTO_MAX_FRAMES + 1];
                bool too_many;
                int n = prt_zmq_recv_parts(b->socks[socks[k]], parts, PRT_PROTO_MAX_FRAMES + 1, &too_many);
                if (n < 0) break;
                on_message(b, socks[k], parts, n, too_many);
                for (int i = 0; i < n; i++) zmq_msg_close(&parts[i]);
                dispatch(b);
                if (b->fatal.rc || farm_finished(b->farm) || now_ms() - t0 > 250) {
                    drained = false;
                    break;
                }
            }
        }
        /* Accepted results are written in batches: when a batch is full (add_pending), when
         * its oldest result has waited FLUSH_MS, and at once when they are all the bake
         * still lacks. A crash loses at most the jobs in flight and these few. */
        int64_t now = now_ms();
        if (b->pending_count &&
            (now - b->pending_since >= FLUSH_MS ||
             farm_jobs_done(b->farm) + b->pending_count == farm_job_count(b->farm)))
            flush_pending(b);
        dispatch(b);
        if (now >= next_tick) {
            if (drained) farm_tick(b->farm, now, farm_log, b);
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
    flush_pending(b); /* an interrupted bake keeps what it was sent */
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

void bake_opts_init(bake_opts_t *o)
{
    memset(o, 0, sizeof *o);
    farm_settings_init(&o->set);
    o->job_vertices = 512;
    o->workers = -1;
    o->threads = 1;
    o->lease_s = 120;
}

int bake_opts_option(bake_opts_t *o, int argc, char **argv, int *i, prt_err_t *err)
{
    int r = farm_settings_option(&o->set, argc, argv, i, err);
    if (r != 0) return r;
    const char *a = argv[*i], *v;
    if (!strcmp(a, "--quiet")) {
        o->quiet = true;
        return 1;
    }
    if (!strcmp(a, "--insecure")) {
        o->insecure = true;
        return 1;
    }
    if (!strcmp(a, "--verify")) {
        o->verify = true;
        return 1;
    }
    if (strcmp(a, "--job-vertices") && strcmp(a, "--workers") && strcmp(a, "--worker-threads") &&
        strcmp(a, "--bind") && strcmp(a, "--lease-seconds") && strcmp(a, "--curve-secret") &&
        strcmp(a, "--curve-allow") && strcmp(a, "--status"))
        return 0;
    if (!(v = cli_value(argc, argv, i, err))) return -1;
    prt_rc_t rc = PRT_OK;
    if (!strcmp(a, "--job-vertices")) {
        rc = cli_parse_long(a, v, 1, 1L << 20, &o->job_vertices, err);
    } else if (!strcmp(a, "--workers")) {
        rc = cli_parse_long(a, v, 0, 1024, &o->workers, err);
    } else if (!strcmp(a, "--worker-threads")) {
        rc = cli_parse_long(a, v, 1, PRT_PROTO_MAX_THREADS, &o->threads, err);
    } else if (!strcmp(a, "--curve-secret")) {
        o->curve_secret = v;
    } else if (!strcmp(a, "--curve-allow")) {
        o->curve_allow = v;
    } else if (!strcmp(a, "--status")) {
        o->status = v;
    } else if (!strcmp(a, "--lease-seconds")) {
        rc = cli_parse_double(a, v, 0.1, 86400 * 7, &o->lease_s, err);
    } else if (o->bind_count == BAKE_MAX_BINDS) {
        rc = prt_err_set(err, PRT_ERR_ARG, "--bind: at most %d endpoints", BAKE_MAX_BINDS);
    } else {
        o->binds[o->bind_count++] = v;
    }
    return rc ? -1 : 1;
}

prt_rc_t bake_opts_finish(bake_opts_t *o, prt_err_t *err)
{
    if (!o->set.mesh_path) return prt_err_set(err, PRT_ERR_ARG, "--mesh FILE is required (try --help)");
    if (o->workers < 0) {
        long cores = sysconf(_SC_NPROCESSORS_ONLN);
        o->workers = cores > 0 ? cores : 1;
    }
    if (o->workers == 0 && o->bind_count == 0)
        return prt_err_set(err, PRT_ERR_ARG, "--workers 0 needs --bind ENDPOINT for remote workers");
    if (!o->curve_secret != !o->curve_allow)
        return prt_err_set(err, PRT_ERR_ARG, "--curve-secret and --curve-allow go together");
    if (o->curve_secret && o->bind_count == 0)
        return prt_err_set(err, PRT_ERR_ARG, "--curve-secret needs --bind ENDPOINT");
    for (int i = 0; i < o->bind_count; i++)
        if (tcp_beyond_loopback(o->binds[i]) && !o->insecure && !o->curve_secret)
            return prt_err_set(err, PRT_ERR_ARG, "--bind %s: a TCP endpoint beyond loopback would be "
                               "unencrypted and open to anyone; add --insecure to accept that",
                               o->binds[i]);
    return PRT_OK;
}

int bake_run(const char *name, const bake_opts_t *o, const farm_plan_t *plan, bool bake,
             const farm_trace_t *trace, const farm_reference_t *ref, bake_report_t *rep,
             prt_err_t *err)
{
    for (int i = 0; i < o->bind_count; i++)
        if (tcp_beyond_loopback(o->binds[i]) && !o->curve_secret)
            fprintf(stderr, "prt-coordinator %s: warning: %s is not encrypted (--insecure)\n",
                    name, o->binds[i]);

    bake_t b = {0};
    uint8_t *done = NULL;
    int code = 1;
    memset(rep, 0, sizeof *rep);
    b.name = name;
    b.o = o;
    b.plan = plan;
    b.trace = trace;
    b.ref = ref;
    b.start_ms = now_ms();
    b.progress = !o->quiet && isatty(STDERR_FILENO);
    b.stage = "checking the cache";
    if (gethostname(b.hostname, sizeof b.hostname - 1) != 0 || !b.hostname[0])
        snprintf(b.hostname, sizeof b.hostname, "localhost");
    for (char *p = b.hostname; *p; p++)
        if (*p < 0x20 || *p > 0x7e) *p = '?';
    zsys_handler_set(NULL);
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    uint64_t per_vertex = plan->stride_words * 8 + plan->coeff_count * 4;
    uint64_t K = (uint64_t)o->job_vertices, V = plan->mesh->vertex_count;
    if (K * per_vertex > FARM_MAX_JOB_BYTES || K * plan->stride_words * 8 > PRT_PROTO_MAX_JOB_BITS) {
        prt_err_set(err, PRT_ERR_ARG, "--job-vertices %ld: a job of %llu MB is too large; "
                    "use fewer vertices a job", o->job_vertices,
                    (unsigned long long)(K * per_vertex >> 20));
        goto fail;
    }
    b.bake_jobs = bake ? (size_t)((V + K - 1) / K) : 0;
    b.trace_jobs = trace ? (size_t)trace->tile_count : 0;
    b.job_count = b.bake_jobs + b.trace_jobs + (ref ? (size_t)ref->tile_count : 0);
    b.chunk_room = (size_t)((K + FARM_CHUNK_VERTICES - 1) / FARM_CHUNK_VERTICES + 1);
    b.batch_max = b.chunk_room >= BATCH_CHUNKS ? 1 : BATCH_CHUNKS / b.chunk_room;
    if (b.batch_max > BATCH_JOBS) b.batch_max = BATCH_JOBS;
    b.pending = calloc(b.batch_max, sizeof *b.pending);
    b.batch_bits = calloc(b.batch_max * b.chunk_room, sizeof *b.batch_bits);
    b.batch_coeffs = calloc(b.batch_max * b.chunk_room, sizeof *b.batch_coeffs);
    b.batch_trace = calloc(b.batch_max, sizeof *b.batch_trace);
    b.batch_ref = calloc(b.batch_max, sizeof *b.batch_ref);
    b.jobs = calloc(b.job_count ? b.job_count : 1, sizeof *b.jobs);
    done = calloc(b.job_count ? b.job_count : 1, 1);
    if (!b.pending || !b.batch_bits || !b.batch_coeffs || !b.batch_trace || !b.batch_ref ||
        !b.jobs || !done) {
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        goto fail;
    }
    if (prt_cache_open(o->set.cache_path, PRT_CACHE_CREATE, &b.cache, err)) goto fail;
    if (trace && farm_trace_declare(trace, b.cache, err)) goto fail;
    if (ref && farm_reference_declare(ref, b.cache, err)) goto fail;
    if (plan_jobs(&b, bake, done, err)) goto fail;
    b.farm = farm_new(b.job_count, done, (int64_t)(o->lease_s * 1000), HEARTBEAT_MS, MAX_FAILURES);
    if (!b.farm) {
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        goto fail;
    }
    for (size_t j = 0; j < b.bake_jobs; j++) {
        if (!done[j]) continue;
        b.vertices_done += b.jobs[j].end - b.jobs[j].begin;
        rep->reused_jobs++;
    }
    for (size_t j = b.bake_jobs; j < b.bake_jobs + b.trace_jobs; j++) rep->trace_reused += done[j];
    for (size_t j = b.bake_jobs + b.trace_jobs; j < b.job_count; j++) rep->ref_reused += done[j];
    if (!farm_finished(b.farm)) {
        if (prt_proto_encode_scene(&b.scene_buf, &plan->scene, err)) goto fail;
        if (prt_proto_scene_hash(&plan->scene, b.scene_hash, err)) goto fail;
        if (o->workers > 0 && !(b.pool = pool_new(err))) goto fail;
        if (open_sockets(&b, err)) goto fail;
        if (ref && prt_proto_encode_envmap(&b.env_buf, &ref->env, err)) goto fail;
        b.stage = rep->reused_jobs < b.bake_jobs ? "baking"
                  : rep->trace_reused < b.trace_jobs ? "tracing" : "integrating";
        if (b.pool && pool_start(b.pool, (int)o->workers, (int)o->threads, err)) goto fail;
        run(&b);
        b.stage = "stopping";
        stop_local_workers(&b);
        if (b.pool) pool_stop(b.pool, 3000);
        const char *why;
        if (interrupted) {
            prt_err_set(err, PRT_ERR_INTERNAL, "interrupted; the next identical command resumes");
            goto fail;
        }
        if (b.fatal.rc) {
            *err = b.fatal;
            goto fail;
        }
        if (farm_failed(b.farm, &why)) {
            prt_err_set(err, PRT_ERR_INTERNAL, "%s", why);
            goto fail;
        }
    }
    code = 0;
fail:
    clear_progress(&b);
    rep->jobs = b.bake_jobs;
    rep->trace_jobs = b.trace_jobs;
    rep->ref_jobs = b.job_count - b.bake_jobs - b.trace_jobs;
    rep->rays = b.rays;
    rep->workers = b.workers_max;
    rep->seconds = elapsed_s(&b);
    if (b.dropped && !o->quiet)
        fprintf(stderr, "prt-coordinator %s: %llu bad messages dropped\n", name,
                (unsigned long long)b.dropped);
    if (b.duplicates && !o->quiet)
        fprintf(stderr, "prt-coordinator %s: %llu result%s came twice (jobs done twice), "
                "dropped\n", name, (unsigned long long)b.duplicates, b.duplicates == 1 ? "" : "s");
    for (size_t k = 0; k < b.pending_count; k++)
        for (int i = 0; i < b.pending[k].part_count; i++) zmq_msg_close(&b.pending[k].parts[i]);
    free(b.pending);
    free(b.batch_bits);
    free(b.batch_coeffs);
    free(b.jobs);
    free(b.cached_bits);
    chunks_destroy(&b.occ_chunks);
    chunks_destroy(&b.coeff_chunks);
    free(b.batch_trace);
    free(b.batch_ref);
    prt_buf_free(&b.env_buf);
    pool_destroy(&b.pool);
    zsock_destroy(&b.routers[0]);
    zsock_destroy(&b.routers[1]);
    zactor_destroy(&b.auth);
    zsock_destroy(&b.status);
    farm_destroy(&b.farm);
    prt_cache_close(&b.cache);
    prt_buf_free(&b.scene_buf);
    prt_buf_free(&b.buf);
    free(done);
    return code;
}

int cmd_bake(int argc, char **argv)
{
    bake_opts_t o;
    prt_err_t err = {0};
    bake_opts_init(&o);
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        int r = bake_opts_option(&o, argc, argv, &i, &err);
        if (r == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
        if (r <= 0) {
            fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
            return 2;
        }
    }
    if (bake_opts_finish(&o, &err)) {
        fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
        return 2;
    }
    farm_plan_t plan = {0};
    bake_report_t rep = {0};
    int code = 1;
    double t0 = (double)now_ms();
    if (farm_plan_make(&o.set, &plan, &err) == PRT_OK) {
        code = bake_run("bake", &o, &plan, true, NULL, NULL, &rep, &err);
        if (code && err.rc == PRT_ERR_ARG) code = 2;
        if (code) fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
        double s = ((double)now_ms() - t0) / 1000.0;
        printf("bake: vertices=%zu rays=%llu jobs=%zu reused_jobs=%zu workers=%zu seconds=%.3f "
               "mrays_per_s=%.2f\n",
               plan.mesh->vertex_count, (unsigned long long)rep.rays, rep.jobs, rep.reused_jobs,
               rep.workers, s, s > 0 ? (double)rep.rays / s / 1e6 : 0.0);
        fflush(stdout);
    } else {
        fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
    }
    farm_plan_clear(&plan);
    return code;
}

/* ---------------------------------------------------------------------------------------
 * keygen: a CURVE key pair for a coordinator or a worker. */
int cmd_keygen(int argc, char **argv)
{
    if (argc != 2 || argv[1][0] == '-') {
        fprintf(argc == 2 && (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) ? stdout : stderr,
                "usage: prt-coordinator keygen NAME\n"
                "Writes a CURVE key pair: NAME (the public key, to give to the other side: a\n"
                "worker's into the coordinator's --curve-allow folder, the coordinator's to\n"
                "prt-worker --curve-server) and NAME_secret (mode 0600, for --curve-secret).\n");
        return argc == 2 && (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) ? 0 : 2;
    }
    const char *name = argv[1];
    char secret[4096];
    if (snprintf(secret, sizeof secret, "%s_secret", name) >= (int)sizeof secret) {
        fprintf(stderr, "prt-coordinator keygen: %s: name too long\n", name);
        return 2;
    }
    if (zsys_file_exists(name) || zsys_file_exists(secret)) {
        fprintf(stderr, "prt-coordinator keygen: %s or %s exists already; not overwritten\n", name,
                secret);
        return 1;
    }
    zsys_handler_set(NULL);
    zcert_t *cert = zcert_new();
    int code = 1;
    if (!cert) {
        fprintf(stderr, "prt-coordinator keygen: cannot make a key pair\n");
        return 1;
    }
    mode_t old = umask(077);
    int rc = zcert_save_secret(cert, secret);
    umask(old);
    if (rc == 0) rc = zcert_save_public(cert, name);
    if (rc != 0) {
        fprintf(stderr, "prt-coordinator keygen: cannot write %s / %s\n", name, secret);
        goto done;
    }
    chmod(secret, 0600);
    printf("keygen: public=%s secret=%s\n", name, secret);
    code = 0;
done:
    zcert_destroy(&cert);
    return code;
}

/* ---------------------------------------------------------------------------------------
 * status: asks a running bake (started with --status ENDPOINT) how it is doing. */
int cmd_status(int argc, char **argv)
{
    const char *endpoint = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            printf("usage: prt-coordinator status --connect ENDPOINT\n"
                   "Prints the stage, progress and workers of the bake started with --status ENDPOINT.\n");
            return 0;
        }
        if (!strcmp(argv[i], "--connect") && i + 1 < argc) {
            endpoint = argv[++i];
        } else {
            fprintf(stderr, "prt-coordinator status: unknown option '%s' (try --help)\n", argv[i]);
            return 2;
        }
    }
    if (!endpoint) {
        fprintf(stderr, "prt-coordinator status: --connect ENDPOINT is required\n");
        return 2;
    }
    zsys_handler_set(NULL);
    int code = 1;
    zsock_t *req = zsock_new(ZMQ_REQ);
    if (!req) {
        fprintf(stderr, "prt-coordinator status: cannot create a ZeroMQ socket\n");
        return 1;
    }
    zsock_set_linger(req, 0);
    zsock_set_rcvtimeo(req, 5000);
    zsock_set_maxmsgsize(req, 16 << 20);
    if (zsock_connect(req, "%s", endpoint) != 0) {
        fprintf(stderr, "prt-coordinator status: cannot connect to '%s'\n", endpoint);
        goto done;
    }
    zstr_send(req, "status");
    char *text = zstr_recv(req);
    if (!text) {
        fprintf(stderr, "prt-coordinator status: no answer from %s in 5 s (is a bake running "
                        "with --status %s?)\n", endpoint, endpoint);
        goto done;
    }
    fputs(text, stdout);
    zstr_free(&text);
    code = 0;
done:
    zsock_destroy(&req);
    return code;
}
