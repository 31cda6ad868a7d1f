/* farm.h: the bake's plan (settings, mesh, direction set, cache keys, fixed chunking) and its
 * scheduler (job queue, leases, retries, worker table with credit and heartbeats). Nothing
 * here touches a socket: the runtime (runtime.h) moves the messages, this module decides.
 * docs/cache.md has the artifacts' bytes, their chunks of FARM_CHUNK_VERTICES vertices
 * (whatever the job size) and their keys. */
#ifndef PRT_FARM_H
#define PRT_FARM_H

#include "accel.h"
#include "cache.h"
#include "camera.h"
#include "mesh.h"
#include "proto.h"
#include "prt_error.h"
#include "reference.h"
#include "sampling.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define FARM_FORMAT_VERSION 2      /* version of the bake's result bytes, in every key */
#define FARM_CHUNK_VERTICES 64     /* vertices per cache chunk (fixed: part of the format) */
#define FARM_MAX_JOB_BYTES (256u << 20) /* largest result of one job, bytes */
#define FARM_DEFAULT_CACHE "prt-cache.db" /* cache file when --cache is not given */

/* ---------------------------------------------------------------------------------------
 * Settings: what the result depends on, from the command line. */
typedef struct farm_settings {
    const char *mesh_path;          /* --mesh FILE (required) */
    long directions;                /* --directions: target size of the direction set */
    prt_pattern_t pattern;          /* --pattern */
    long degree;                    /* --degree: SH degree L (coefficients to 2L) */
    prt_accel_kind_t accel;         /* --accel */
    const char *cache_path;         /* --cache FILE */
} farm_settings_t;

/* Fills *s with the defaults (1000 fibonacci directions, degree 7, the default backend,
 * prt-cache.db). This function can't fail. */
void farm_settings_init(farm_settings_t *s);

/* If argv[*i] is one of the settings' options, consumes it and its value (advancing *i) and
 * returns 1; returns 0 if it is not one of them; returns -1 with err set ("--order: ...")
 * for a bad or missing value. */
int farm_settings_option(farm_settings_t *s, int argc, char **argv, int *i, prt_err_t *err);

/* The usage lines of the settings' options (for the commands' --help). Can't fail. */
const char *farm_settings_usage(void);

/* ---------------------------------------------------------------------------------------
 * Plan: the settings made concrete. */
typedef struct farm_plan {
    prt_mesh_t *mesh;                       /* the loaded mesh */
    prt_samples_t samples;                  /* the direction set */
    float eps;                              /* ray offset (prt_occlusion_default_eps) */
    int degree;                             /* SH degree L */
    int coeff_degree;                       /* degree of the coefficients baked, 2L */
    size_t coeff_count;                     /* floats a vertex, (2L+1)^2 */
    size_t stride_words;                    /* uint64 words of bits a vertex */
    uint64_t chunk_count;                   /* chunks of each artifact */
    uint8_t occlusion_key[PRT_CACHE_KEY_SIZE]; /* key of the occlusion artifact */
    uint8_t transfer_key[PRT_CACHE_KEY_SIZE];  /* key of the coefficients of degree 2L */
    prt_cache_key_t coeffs_base;            /* the coefficients' key before their degree */
    char occlusion_settings[512];           /* human-readable settings of the occlusion */
    char transfer_settings[640];            /* ... and of the coefficients */
    prt_msg_scene_t scene;                  /* the SCENE to send (arrays point into mesh and
                                               samples) */
} farm_plan_t;

/* Loads the mesh, makes the direction set and derives eps, sizes and keys. Returns PRT_OK,
 * or the loader's / sampler's code with err set; *plan then holds nothing to free. */
prt_rc_t farm_plan_make(const farm_settings_t *s, farm_plan_t *plan, prt_err_t *err);

/* Frees what the plan owns and zeroes it. Safe twice. This function can't fail. */
void farm_plan_clear(farm_plan_t *plan);

/* Declares both artifacts in cache (prt_cache_artifact_put). Returns PRT_OK or the cache's
 * code, with its message in err. */
prt_rc_t farm_plan_declare(const farm_plan_t *plan, prt_cache_t *cache, prt_err_t *err);

/* The key of the plan's coefficients at degree K, and their human-readable settings (cap
 * bytes, may be NULL). This function can't fail. */
void farm_coeffs_key(const farm_plan_t *plan, int K, uint8_t key[PRT_CACHE_KEY_SIZE],
                     char *settings, size_t cap);

/* The coefficients cache holds complete (every chunk present, unverified) at the lowest
 * degree K >= 2 L, L <= the plan's degree or not: *K_out = K and key, or *K_out = -1.
 * Returns PRT_OK or PRT_ERR_CACHE with err set. */
prt_rc_t farm_find_coeffs(const farm_plan_t *plan, prt_cache_t *cache, int L, int *K_out,
                          uint8_t key[PRT_CACHE_KEY_SIZE], prt_err_t *err);

/* ---------------------------------------------------------------------------------------
 * Trace: the primary rays of an image, as jobs of FARM_TRACE_ROWS full rows. Its artifact
 * "trace" has one chunk a band: the bands' pixels in row-major order, prt_trace_pixel_t
 * layout (28 bytes, little-endian), so the artifact's bytes are the image's trace buffer.
 * Its key: the mesh's content hash, the backend, the camera (eye, look-at, up, field of
 * view, width, height) and the band height: a new environment or material reuses it. */
#define FARM_TRACE_ROWS 16 /* image rows a trace chunk and job (fixed: part of the format) */

typedef struct farm_trace {
    prt_camera_t camera;                /* the camera, width and height */
    uint64_t tile_count;                /* bands: ceil(height / FARM_TRACE_ROWS) */
    uint8_t key[PRT_CACHE_KEY_SIZE];    /* key of the trace artifact */
    char settings[768];                 /* its human-readable settings */
} farm_trace_t;

/* Checks cam (prt_camera_frame) and fills *t for the plan's mesh and s's backend. Returns
 * PRT_OK or PRT_ERR_ARG with err set. */
prt_rc_t farm_trace_make(const farm_plan_t *plan, const farm_settings_t *s,
                         const prt_camera_t *cam, farm_trace_t *t, prt_err_t *err);

/* The tile of band k < t->tile_count. This function can't fail. */
void farm_trace_tile(const farm_trace_t *t, uint64_t k, prt_msg_tile_t *tile);

/* Declares the trace artifact in cache. Returns PRT_OK or the cache's code, err set. */
prt_rc_t farm_trace_declare(const farm_trace_t *t, prt_cache_t *cache, prt_err_t *err);

/* ---------------------------------------------------------------------------------------
 * Reference: the image integrated without spherical harmonics (reference.h), as jobs of
 * FARM_TRACE_ROWS full rows like the trace. Its artifact "reference" has one chunk a band:
 * the band's pixels in row-major order, 6 floats each (diffuse R, G, B, specular R, G, B),
 * little-endian; its key is in docs/cache.md. */

/* What a reference integrates with (the command line's --spp, --shininess, --seed, --sampler). */
typedef struct farm_reference_ask {
    uint32_t spp;                     /* samples a pixel, 1 .. PRT_REFERENCE_MAX_SPP */
    double shininess;                 /* Phong exponent of the specular layer, 0 .. 1e6 */
    uint64_t seed;                    /* the random numbers' key */
    prt_reference_sampler_t sampler;  /* how the samples are drawn */
} farm_reference_ask_t;

typedef struct farm_reference {
    prt_camera_t camera;                /* the camera, width and height */
    uint64_t tile_count;                /* bands: ceil(height / FARM_TRACE_ROWS) */
    uint32_t spp;                       /* samples a pixel */
    double shininess;                   /* Phong exponent of the specular layer */
    uint64_t seed;                      /* the random numbers' key */
    prt_reference_sampler_t sampler;    /* how the samples are drawn */
    prt_msg_envmap_t env;               /* the map to send (pixels are the caller's) */
    uint8_t key[PRT_CACHE_KEY_SIZE];    /* key of the reference artifact */
    char settings[1024];                /* its human-readable settings */
} farm_reference_t;

/* Checks cam and ask and fills *r (env's pixels are borrowed: they must outlive *r). Returns
 * PRT_OK, PRT_ERR_ARG (bad camera, spp, shininess or sampler, a map the wire would refuse). */
prt_rc_t farm_reference_make(const farm_plan_t *plan, const farm_settings_t *s,
                             const prt_camera_t *cam, const prt_msg_envmap_t *env,
                             const farm_reference_ask_t *ask, farm_reference_t *r,
                             prt_err_t *err);

/* The name of a sampler on the command line ("sobol", "random"), and back: PRT_OK, or
 * PRT_ERR_ARG naming the option a. */
const char *farm_sampler_name(prt_reference_sampler_t sampler);
prt_rc_t farm_parse_sampler(const char *a, const char *v, prt_reference_sampler_t *out,
                            prt_err_t *err);

/* Declares the reference artifact in cache. Returns PRT_OK or the cache's code, err set. */
prt_rc_t farm_reference_declare(const farm_reference_t *r, prt_cache_t *cache, prt_err_t *err);

/* The tile of band k of an image of cam's size (trace and reference bands alike). Can't fail. */
void farm_band_tile(const prt_camera_t *cam, uint64_t k, prt_msg_tile_t *tile);

/* ---------------------------------------------------------------------------------------
 * Scheduler. */
typedef struct farm farm_t;

/* What a worker is to the scheduler (a copy, for display). */
typedef struct farm_worker_info {
    uint32_t pid;            /* its process id, as it announced it */
    char hostname[PRT_PROTO_HOSTNAME_MAX + 1]; /* its host, as it announced it */
    uint32_t threads;        /* its compute threads */
    uint32_t credit;         /* most jobs it may hold */
    uint32_t held;           /* jobs it holds now */
    uint64_t done;           /* results accepted from it */
    uint32_t window;         /* most jobs it may hold now (slow start, below) */
    bool alive;              /* false once it stopped answering or was replaced */
    bool cut_off;            /* judged hostile or broken: no more jobs, its identity refused */
    bool quarantined;        /* its answers were found wrong: refused for the rest of the run */
} farm_worker_info_t;

/* Dispatch is fair to honest workers and starves a hoarder (docs/operations.md, "Limits"):
 * a worker holds at most its window, FARM_FIRST_WINDOW (or its credit if lower) until it
 * answers, one more for each result accepted (up to its credit), halved on each expired
 * lease; FARM_PEER_EXPIRIES expiries with no answer between cut it off. */
#define FARM_FIRST_WINDOW 4
#define FARM_PEER_EXPIRIES 3

/* What became of an answer. */
typedef enum farm_answer {
    FARM_ACCEPT = 0,    /* the first answer of a job the worker holds: use it */
    FARM_DUPLICATE = 1, /* the job was already done (first result wins), or this worker's
                           answer of it awaits a check: drop it */
    FARM_NOT_HELD = 2   /* the worker does not hold that job (or the id is unknown): drop */
} farm_answer_t;

/* Called by farm_tick for every event worth a log line (a worker lost, a lease expired). */
typedef void (farm_log_fn)(void *ctx, const char *line);

/* Creates the scheduler for job_count jobs; done[j] != 0 marks job j as already in the
 * cache (reused). Job ids are (a random 31-bit nonce << 32) | (j + 1), so ids of another
 * run are unknown here. lease_ms: a job's lease; heartbeat_ms: the interval (a worker is
 * lost after 3 silent intervals); max_failures: attempts before the bake fails (4).
 * Returns NULL on an allocation failure. */
farm_t *farm_new(size_t job_count, const uint8_t *done, int64_t lease_ms, int64_t heartbeat_ms,
                 int max_failures);

/* Starts the next run on the same workers (a batch of bakes): job_count jobs, done and
 * lease_ms as in farm_new, a new nonce; workers keep their slots, windows and standing, hold
 * nothing and count as seen at now_ms. Returns false on an allocation failure (unchanged). */
bool farm_next_run(farm_t *self, size_t job_count, const uint8_t *done, int64_t lease_ms,
                   int64_t now_ms);

/* True when id is a job id of the run before the last farm_next_run (a late answer). Can't
 * fail. */
bool farm_job_of_last_run(const farm_t *self, uint64_t id);

/* Frees the scheduler and sets *self_p to NULL. Safe on NULL and twice. Can't fail. */
void farm_destroy(farm_t **self_p);

/* Counts: all jobs, jobs done (reused included), jobs reused from the cache, jobs waiting
 * in the queue, workers alive. These functions can't fail. */
size_t farm_job_count(const farm_t *self);
size_t farm_jobs_done(const farm_t *self);
size_t farm_jobs_reused(const farm_t *self);
size_t farm_jobs_queued(const farm_t *self);
size_t farm_workers_alive(const farm_t *self);

/* The wire id of job j. This function can't fail. */
uint64_t farm_job_id(const farm_t *self, size_t j);

/* The job of a wire id: returns true and *j when id is one of this run's jobs. */
bool farm_job_lookup(const farm_t *self, uint64_t id, size_t *j);

/* Registers the worker of this identity (1..256 bytes) after its READY, at time now_ms.
 * An identity already registered is replaced (its held jobs go back to the queue).
 * Returns its index (>= 0), or -1 for a length outside 1..256 or an allocation failure. */
int farm_worker_add(farm_t *self, const void *identity, size_t len, const prt_msg_ready_t *ready,
                    int64_t now_ms);

/* The live worker of this identity, or -1. This function can't fail. */
int farm_worker_find(const farm_t *self, const void *identity, size_t len);

/* The identity of worker w (*len bytes). This function can't fail. */
const void *farm_worker_identity(const farm_t *self, int w, size_t *len);

/* A copy of worker w's state. This function can't fail. */
void farm_worker_get(const farm_t *self, int w, farm_worker_info_t *info);

/* Number of worker slots (alive or not), for iteration. This function can't fail. */
int farm_worker_slots(const farm_t *self);

/* Notes a sign of life of worker w. This function can't fail. */
void farm_worker_seen(farm_t *self, int w, int64_t now_ms);

/* Worker w may be silent until until_ms (it is decoding the SCENE it was sent); it is lost
 * when three heartbeats pass after then with no message. This function can't fail. */
void farm_worker_quiet(farm_t *self, int w, int64_t until_ms);

/* Marks live workers announcing pid on host as lost (a local worker seen to exit): their
 * jobs go back to the queue, as a failure with reason. Returns how many. Can't fail. */
int farm_worker_lost_pid(farm_t *self, uint32_t pid, const char *host, const char *reason);

/* Stops trusting worker w (it sent a malformed answer, or went over a limit): it is cut off,
 * gets no more jobs, and the jobs leased to it go back to the queue without counting as
 * failures (a hostile peer cannot fail the bake that way). This function can't fail. */
void farm_worker_drop(farm_t *self, int w, const char *reason);

/* Worker w is one of this run's local pool: its failures count against a job from its first
 * job on (a remote worker's only once it has had a result accepted). Can't fail. */
void farm_worker_trust(farm_t *self, int w);

/* True when a worker of this identity was cut off (its READY must be refused). Can't fail. */
bool farm_worker_was_cut_off(const farm_t *self, const void *identity, size_t len);

/* True when worker w holds job j's current lease or accepted answer. Can't fail. */
bool farm_worker_holds(const farm_t *self, int w, size_t j);

/* Leases the next queued job to the live worker with the most room left in its window (the
 * first slot on a tie). Returns true with *w and *j, false when the queue is empty or no
 * worker has room. Can't fail. */
bool farm_dispatch(farm_t *self, int64_t now_ms, int *w, size_t *j);

/* A RESULT of job j from worker w: releases w's hold and says what to do with it. On
 * FARM_ACCEPT the job is in hand (no lease expires, no lost worker requeues it): call
 * farm_job_done once the result is stored, or farm_job_failed (w or -1) if it could not be
 * used. This function can't fail. */
farm_answer_t farm_result(farm_t *self, int w, size_t j);

/* Marks job j done. This function can't fail. */
void farm_job_done(farm_t *self, size_t j);

/* Job j failed (an ERROR from worker w, w may be -1; or a result that could not be used):
 * releases w's hold, counts a failure with message and puts the job back in the queue,
 * unless that was its last attempt: then the bake has failed (farm_failed). A worker w >= 0
 * that does not hold the job's current lease only loses its hold: nothing is counted. One
 * not proven (no result accepted, not trusted) counts a strike instead, and is cut off at
 * FARM_PEER_EXPIRIES: returns true then. Can't fail. */
bool farm_job_failed(farm_t *self, int w, size_t j, const char *message);

/* Expires leases older than lease_ms and loses workers silent for 3 heartbeat intervals
 * (their jobs go back to the queue), logging each through log (may be NULL). An expiry or a
 * loss counts as a failure of the job only on a worker that had a result accepted (a peer
 * that never answered is no evidence against a job). Call it only when every message
 * received so far has been handled. This function can't fail. */
void farm_tick(farm_t *self, int64_t now_ms, farm_log_fn *log, void *ctx);

/* ---------------------------------------------------------------------------------------
 * Verification (docs/operations.md): a job computed again by other workers, and the workers
 * found wrong shut out. */

/* Job j, in hand after worker w's answer (FARM_ACCEPT), goes back to the queue for a worker
 * that has no answer of it awaiting a check (at most 2 wait). Can't fail. */
void farm_job_recheck(farm_t *self, size_t j, int w);

/* Job j starts over: no answer awaits a check, and a done job is queued again (no longer
 * done). A leased one keeps its lease. This function can't fail. */
void farm_job_restart(farm_t *self, size_t j);

/* Whether job j is done. This function can't fail. */
bool farm_job_is_done(const farm_t *self, size_t j);

/* Worker k (0 or 1) whose answer of job j awaits a check, or -1. Can't fail. */
int farm_job_checker(const farm_t *self, size_t j, int k);

/* Leases a job waiting for a check to the live worker with free credit that has no answer
 * of it awaiting a check. Call it before farm_dispatch. Returns true with *w and *j, false
 * when none can go now. This function can't fail. */
bool farm_dispatch_check(farm_t *self, int64_t now_ms, int *w, size_t *j);

/* True with *j when job j waits for a check that no live worker may make, and nothing else
 * is leased, in hand or queued (no worker can come free). This function can't fail. */
bool farm_check_stuck(const farm_t *self, size_t *j);

/* Quarantines worker w and every slot of its identity or pid@host: they are dropped (their
 * leases go back to the queue, uncounted) and refused from now on. Returns how many slots.
 * This function can't fail. */
int farm_worker_quarantine(farm_t *self, int w, const char *reason);

/* Whether a READY from identity (len bytes) announcing ready's pid@host is refused: it is a
 * quarantined worker's. This function can't fail. */
bool farm_worker_refused(const farm_t *self, const void *identity, size_t len,
                         const prt_msg_ready_t *ready);

/* The jobs whose answers were accepted from worker w in this run (*n of them, repeats
 * possible), valid until the next answer from w or farm_destroy; _take also forgets them
 * (the next call returns those accepted since). These functions can't fail. */
const size_t *farm_worker_answered(const farm_t *self, int w, size_t *n);
const size_t *farm_worker_take_answered(farm_t *self, int w, size_t *n);

/* True once a job has failed max_failures times; *message (may be NULL) gets its last
 * failure. This function can't fail. */
bool farm_failed(const farm_t *self, const char **message);

/* True when every job is done. This function can't fail. */
bool farm_finished(const farm_t *self);

#endif
