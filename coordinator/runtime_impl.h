/* runtime_impl.h: private to the farm runtime (runtime.c, intake.c, job_kinds.c,
 * runtime_opts.c): the
 * state of a run, its jobs as records, and the helpers the files share. Include runtime.h
 * instead. */
#ifndef PRT_RUNTIME_IMPL_H
#define PRT_RUNTIME_IMPL_H

#include "chunks.h"
#include "clock.h"
#include "farm.h"
#include "pool.h"
#include "runtime.h"

#include "cache.h"
#include "proto.h"

#include <czmq.h>
#include <stdbool.h>
#include <stdint.h>

#define HEARTBEAT_MS 1000    /* heartbeat interval, both ways */
#define MAX_FAILURES 4       /* attempts of a job before the bake fails */
#define MAX_CREDIT 256       /* most jobs one worker may hold, whatever it asks */
#define LOG_FULL_LIMIT 50    /* dropped messages logged in full before only every 1000th */
#define BATCH_CHUNKS 4096    /* most chunks of accepted results held before they are written */
#define BATCH_JOBS 256       /* most accepted results held before they are written */
#define FLUSH_MS 50          /* longest an accepted result waits to be written */
#define SCENE_BYTES_PER_MS 10000 /* the slowest a worker is taken to receive and check a SCENE
                                    (10 MB/s, a loaded machine): silence meanwhile is no loss */
#define BATCH_BYTES (64u << 20) /* most bytes of accepted results held before they are written */
#define PEERS_MAX 1024       /* most workers registered at once */
#define PEERS_PER_HOST 256   /* ... from one network address (Peer-Address) */
#define PEER_MAX_DROPS 64    /* bad messages from a registered worker before it is cut off */
#define PEER_SNDHWM (MAX_CREDIT + 64) /* messages queued to one connection */
#define PEER_RECV_BYTES (32u << 20)   /* bytes of largest frames queued from one connection */
#define PEER_ADDR_MAX 64     /* bytes of a peer's address kept, NUL included */

/* A message sent to many peers from one copy (peers.c). */
typedef struct shared_msg shared_msg_t;

/* What the runtime keeps of a worker slot beyond the scheduler's view (peers.c). */
typedef struct peer {
    char addr[PEER_ADDR_MAX]; /* its network address, "local" on the pool's socket */
    uint32_t drops;           /* bad messages it sent */
} peer_t;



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
    uint64_t bytes;                            /* its parts' bytes */
} pending_t;

/* A job's verification (verify.c): the digests of the answers awaiting a check. */
typedef struct job_check {
    uint8_t round;         /* answers held: 0, 1 (waiting for a second), 2 (they differ) */
    int who[2];            /* the workers that gave them */
    uint8_t digest[2][32]; /* their SHA-256 over the parts */
    pending_t *held;       /* the first answer's frames, written if no check can be made */
} job_check_t;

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
    uint64_t end;    /* ... one past the last (with a cast order, bake_t.order: positions in
                        it, the vertices order[begin .. end - 1]) */
    uint64_t band;   /* TRACE, REFERENCE: its band, the chunk of its artifact */
} job_t;

/* The artifacts a batch writes, in the order of the cache batch. */
typedef enum batch_artifact {
    BATCH_BITS = 0,      /* occlusion bits */
    BATCH_COEFFS = 1,    /* occlusion coefficients */
    BATCH_TRACE = 2,     /* the image's trace */
    BATCH_REFERENCE = 3, /* the reference image */
    BATCH_ARTIFACTS = 4
} batch_artifact_t;

/* A farm kept between runs (runtime.h): what a run borrows from it and gives back. */
struct bake_session {
    const bake_opts_t *o;        /* the farm options of its runs */
    uint64_t part_max;           /* largest result part of its plans (the frame limit) */
    farm_t *farm;                /* the scheduler and its workers, NULL before a first run */
    pool_t *pool;                /* local workers, NULL until started (or with --workers 0) */
    zsock_t *routers[2];         /* as in bake_t, NULL until opened */
    void *socks[2];              /* their libzmq handles */
    zactor_t *auth;              /* the ZAP handler, or NULL */
    zsock_t *status;             /* REP socket of --status, or NULL */
    peer_t *peers;               /* per worker slot: address and bad messages */
    int peer_cap;                /* slots of peers allocated */
    size_t asset;                /* the asset of the current run, from 1 (0: none named) */
    size_t assets;               /* assets of the batch */
    char label[256];             /* the current asset, for progress and status */
};

/* A running bake. */
typedef struct bake {
    const char *name;            /* the command, for messages */
    bake_session_t *session;     /* the farm it borrows (a batch's run), or NULL */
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
    prt_buf_t scene_buf;         /* the SCENE, encoded once (then moved into scene) */
    shared_msg_t *scene;         /* the SCENE every registration is sent, one shared copy */
    size_t scene_bytes;          /* its size */
    shared_msg_t *env;           /* the ENVMAP likewise (with ref), or NULL */
    peer_t *peers;               /* per worker slot: address and bad messages */
    int peer_cap;                /* slots of peers allocated */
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
    uint64_t *job_bits;          /* COEFFS jobs: one job's cached bits, read from the cache
                                    as it is sent (dispatch; else NULL) */
    uint32_t *order;             /* the cast order of the vertex jobs (vertex_order.h): position
                                    -> vertex, OCCLUSION jobs going out as OCCLUSION_LIST;
                                    NULL: the mesh's order */
    uint32_t *order_at;          /* its inverse, vertex -> position (with order) */
    uint8_t *job_list;           /* with order: one job's vertices, little-endian u32, written
                                    as it is sent */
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
    prt_cache_chunk_t *batch[BATCH_ARTIFACTS]; /* the batch's chunks of each artifact (vertex
                                                  ones batch_max * chunk_room, bands batch_max) */
    size_t batch_n[BATCH_ARTIFACTS];           /* how many of each */
    job_check_t *checks;         /* the jobs' verification (--verify-fraction > 0), or NULL */
    uint64_t verified_jobs;      /* answers confirmed by another worker's */
    uint64_t mismatches;         /* checks that found two answers different */
    uint64_t unverified;         /* drawn for a check no other worker could make */
    size_t quarantined;          /* workers quarantined (distinct pid@host) */
    int liar;                    /* a worker found wrong, to quarantine (-1: none) */
    size_t liar_job;             /* the job it was found wrong on */
    int64_t stuck_since;         /* when a check began to wait for a worker that is not there */
} bake_t;

/* One kind of job (job_kinds.c), the way the runtime sends it, checks its RESULT and writes
 * it; part[k] is the result's part k, len[k] its byte length. */
typedef struct job_ops {
    uint16_t wire_kind; /* PRT_JOB_* it goes out as */
    unsigned parts;     /* parts its RESULT has */
    void (*encode)(const bake_t *b, const job_t *job, prt_msg_job_t *msg); /* its own fields */
    void (*sizes)(const bake_t *b, const job_t *job, uint64_t len[2]);    /* parts' lengths */
    prt_rc_t (*check)(const bake_t *b, size_t j, const job_t *job, const uint8_t *const part[2],
                      const uint64_t len[2], prt_err_t *err); /* values, sizes matched */
    prt_rc_t (*take)(bake_t *b, const job_t *job, const uint8_t *const part[2]); /* to batch */
} job_ops_t;

/* The operations of kind. This function can't fail. */
const job_ops_t *job_ops(job_kind_t kind);

/* The PRT_JOB_* kind job goes out as (an OCCLUSION job in a cast order: OCCLUSION_LIST).
 * This function can't fail. */
uint16_t job_wire_kind(const bake_t *b, const job_t *job);

/* Vertex i (from 0) of vertex job `job`. This function can't fail. */
static inline uint64_t job_vertex(const bake_t *b, const job_t *job, uint64_t i)
{
    return b->order ? b->order[job->begin + i] : job->begin + i;
}


/* A log line on stderr (clearing the progress line first). This function can't fail. */
void logf_line(bake_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Logs a dropped message (in full for the first ones, then every 1000th). Can't fail. */
void log_drop(bake_t *b, const char *why);

/* The camera and tile of a band job. This function can't fail. */
const prt_camera_t *band_tile(const bake_t *b, const job_t *job, prt_msg_tile_t *tile);

/* True for tcp:// endpoints whose host is not a loopback address. Can't fail. */
bool tcp_beyond_loopback(const char *ep);

/* A RESULT r of worker w (who names it for logs; parts, n: the message's frames): checked
 * against its job, then accepted into the batch (its frames moved there), dropped as a
 * duplicate, or refused (the worker then gets no more jobs). intake.c. */
void intake_result(bake_t *b, int w, const prt_msg_result_t *r, const char *who,
                   zmq_msg_t *parts, int n);

/* When the last cache call failed on a malformed file: sets it aside and starts a new cache
 * with what it still held (prt_cache_heal), says so on stderr, declares the run's artifacts
 * in it and returns true; *lost (may be NULL): rows of the old file that did not read. Else
 * false (err set when the heal itself failed). runtime.c. */
bool runtime_cache_heal(bake_t *b, uint64_t *lost, prt_err_t *err);

/* Writes the batch of accepted results to the cache and marks their jobs done (intake.c). */
void intake_flush(bake_t *b);

/* Takes buf's bytes (buf is left empty) into a message shared by every send; NULL when out
 * of memory (buf untouched). */
shared_msg_t *shared_msg_new(prt_buf_t *buf);

/* Drops the run's reference (the bytes go once ZeroMQ holds no frame of them); sets *self_p
 * to NULL. Safe on NULL and twice. This function can't fail. */
void shared_msg_release(shared_msg_t **self_p);

/* Sends s to the worker of identity without copying its bytes (never blocks: a full queue
 * drops it). This function can't fail. */
void send_shared(bake_t *b, const void *identity, size_t len, shared_msg_t *s);

/* The network address of the peer that sent frame on socket si ("local" on the pool's
 * socket or when unknown), into out (cap bytes). This function can't fail. */
void peer_address(int si, zmq_msg_t *frame, char *out, size_t cap);

/* Whether a READY from identity at addr may register: not when that connection is
 * registered or was cut off, nor past PEERS_MAX or PEERS_PER_HOST (each refusal logged as a
 * dropped message). This function can't fail. */
bool peer_admit(bake_t *b, const void *id, size_t idlen, const char *addr, const char *who);

/* Notes worker slot w's address. Returns false when out of memory. */
bool peer_registered(bake_t *b, int w, const char *addr);

/* Worker w (or -1) sent count bad messages: past PEER_MAX_DROPS in all it is cut off, with
 * one log line. This function can't fail. */
void peer_dropped(bake_t *b, int w, uint64_t count);

/* Sizes the queues of ROUTER socket si: PEER_SNDHWM messages out, PEER_RECV_BYTES of frames
 * of max_frame bytes in. This function can't fail. */
void peer_set_hwm(bake_t *b, int si, int64_t max_frame);

/* Workers cut off so far. This function can't fail. */
int peers_cut_off(const bake_t *b);

/* Moves result r of job j (the message's n frames, left empty) into *p. Can't fail. */
void intake_hold(pending_t *p, size_t j, const prt_msg_result_t *r, zmq_msg_t *parts, int n);

/* Moves a held result into the batch (held is left empty); writes a full batch. Can't fail. */
void intake_add_held(bake_t *b, pending_t *held);

/* ---- verify.c: results computed again by other workers (docs/operations.md) ---------- */

/* Draws the jobs to check (--verify-fraction) and allocates their records. PRT_OK or
 * PRT_ERR_NOMEM with err set. */
prt_rc_t verify_init(bake_t *b, prt_err_t *err);

/* Frees the records and the answers they hold. Safe twice. This function can't fail. */
void verify_free(bake_t *b);

/* Result r of job j from worker w, accepted by the scheduler: true when the verification
 * kept it (held until another worker's answer, or compared and set aside), false when it is
 * to go into the batch now (not drawn, confirmed, or the majority of three). */
bool verify_result(bake_t *b, int w, size_t j, const prt_msg_result_t *r, zmq_msg_t *parts,
                   int n);

/* After a result went into the batch: quarantines the worker verify_result found wrong, if
 * any, and has every result it gave computed again (chunks it wrote deleted). Can't fail. */
void verify_settle(bake_t *b);

/* From the loop's tick: a check no worker can make (for a while with --bind) is given up,
 * its answer written unverified; two differing answers with no third worker fail the bake. */
void verify_tick(bake_t *b, int64_t now_ms);

#endif
