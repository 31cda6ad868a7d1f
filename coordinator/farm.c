/* farm.c: the bake's plan and its scheduler. */
#include "farm.h"

#include "cli.h"
#include "coeffs.h"
#include "mesh_store.h"
#include "occlusion.h"
#include "reference.h"
#include "sha256.h"
#include "transfer.h"

#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the bake's result bytes are little-endian: this host is not"
#endif

/* ---------------------------------------------------------------------------------------
 * Settings. */

void farm_settings_init(farm_settings_t *s)
{
    memset(s, 0, sizeof *s);
    s->directions = 1000;
    s->pattern = PRT_PATTERN_FIBONACCI;
    s->degree = 7;
    s->accel = prt_accel_default();
    s->cache_path = FARM_DEFAULT_CACHE;
}

const char *farm_settings_usage(void)
{
    return "  --mesh FILE         the mesh (OFF, PLY, OBJ, STL)\n"
           "  --directions M      size of the global direction set (default 1000)\n"
           "  --pattern P         elon | elat | uni | zp | mc | fibonacci (default fibonacci)\n"
           "  --degree L          SH degree, 0..16 (default 7): the bake keeps the occlusion's\n"
           "                      coefficients to degree 2L, which serve every degree up to L\n"
           "                      (--order L: its old name, kept for this release)\n"
           "  --accel A           embree | grid | brute (default embree when built in)\n"
           "  --cache FILE        the cache (default " FARM_DEFAULT_CACHE ")\n";
}

int farm_settings_option(farm_settings_t *s, int argc, char **argv, int *i, prt_err_t *err)
{
    const char *o = argv[*i];
    if (strcmp(o, "--mesh") && strcmp(o, "--directions") && strcmp(o, "--pattern") &&
        strcmp(o, "--degree") && strcmp(o, "--order") && strcmp(o, "--accel") &&
        strcmp(o, "--cache"))
        return 0;
    const char *v = cli_value(argc, argv, i, err);
    if (!v) return -1;
    prt_rc_t rc = PRT_OK;
    if (!strcmp(o, "--mesh")) {
        s->mesh_path = v;
    } else if (!strcmp(o, "--cache")) {
        if (!*v) rc = prt_err_set(err, PRT_ERR_ARG, "--cache: empty file name");
        s->cache_path = v;
    } else if (!strcmp(o, "--directions")) {
        rc = cli_parse_long(o, v, 1, PRT_PROTO_MAX_DIRECTIONS, &s->directions, err);
    } else if (!strcmp(o, "--degree") || !strcmp(o, "--order")) { /* --order: the old name */
        rc = cli_parse_long(o, v, 0, PRT_MAX_DEGREE, &s->degree, err);
    } else if (!strcmp(o, "--pattern")) {
        rc = prt_pattern_parse(v, &s->pattern, err);
    } else if (!strcmp(o, "--accel")) {
        rc = prt_accel_kind_parse(v, &s->accel, err);
        if (!rc && !prt_accel_kind_available(s->accel))
            rc = prt_err_set(err, PRT_ERR_UNSUPPORTED, "--accel: %s is not built into this program", v);
    }
    return rc ? -1 : 1;
}

/* ---------------------------------------------------------------------------------------
 * Plan. */

static const char *base_name(const char *path)
{
    const char *slash = strrchr(path, '/');
    return slash ? slash + 1 : path;
}

/* The mesh (read back from the cache when it holds it) and the direction set of s, checked
 * against the wire's limits. */
static prt_rc_t plan_load(const farm_settings_t *s, farm_plan_t *plan, prt_err_t *err)
{
    prt_rc_t rc = mesh_store_load(s->cache_path, s->mesh_path, MESH_STORE_MIN_BYTES, NULL,
                                  &plan->mesh, NULL, err);
    if (rc) return rc;
    if (plan->mesh->vertex_count > PRT_PROTO_MAX_VERTICES ||
        plan->mesh->triangle_count > PRT_PROTO_MAX_TRIANGLES)
        return prt_err_set(err, PRT_ERR_UNSUPPORTED,
                           "%s: %zu vertices, %zu triangles: too many for a bake", s->mesh_path,
                           plan->mesh->vertex_count, plan->mesh->triangle_count);
    rc = prt_samples_make(s->pattern, (size_t)s->directions, 0, &plan->samples, err);
    if (rc) return rc;
    if (plan->samples.count > PRT_PROTO_MAX_DIRECTIONS)
        return prt_err_set(err, PRT_ERR_ARG, "--directions: the pattern has %zu points, over %d",
                           plan->samples.count, PRT_PROTO_MAX_DIRECTIONS);
    return PRT_OK;
}

/* The keys and settings of the occlusion and of its coefficients at degree 2L. */
static void plan_keys(const farm_settings_t *s, farm_plan_t *plan)
{
    /* The direction set enters the key by its bytes, not only its name and size. */
    prt_sha256_t sha;
    uint8_t dir_hash[32];
    prt_sha256_init(&sha);
    prt_sha256_update(&sha, plan->samples.dirs, 3 * plan->samples.count * sizeof(double));
    prt_sha256_update(&sha, plan->samples.weights, plan->samples.count * sizeof(double));
    prt_sha256_final(&sha, dir_hash);

    const char *accel = prt_accel_kind_name(s->accel);
    prt_cache_key_t base;
    prt_cache_key_init(&base);
    prt_cache_key_add_str(&base, "prtfarm bake");
    prt_cache_key_add_u64(&base, FARM_FORMAT_VERSION);
    prt_cache_key_add_bytes(&base, plan->mesh->hash, sizeof plan->mesh->hash);
    prt_cache_key_add_str(&base, prt_pattern_name(s->pattern));
    prt_cache_key_add_u64(&base, plan->samples.count);
    prt_cache_key_add_bytes(&base, dir_hash, sizeof dir_hash);
    prt_cache_key_add_f64(&base, plan->eps);
    prt_cache_key_add_str(&base, accel);
    prt_cache_key_add_u64(&base, FARM_CHUNK_VERTICES);
    prt_cache_key_t k = base;
    prt_cache_key_add_str(&k, "occlusion");
    prt_cache_key_final(&k, plan->occlusion_key, NULL);
    plan->coeffs_base = base;
    prt_cache_key_add_str(&plan->coeffs_base, "occlusion coefficients");

    char mesh_hex[65];
    prt_sha256_hex(plan->mesh->hash, mesh_hex);
    snprintf(plan->occlusion_settings, sizeof plan->occlusion_settings,
             "mesh=%s mesh_hash=%.16s vertices=%zu pattern=%s dirs=%zu eps=%.9g accel=%s chunk=%d",
             base_name(s->mesh_path), mesh_hex, plan->mesh->vertex_count,
             prt_pattern_name(s->pattern), plan->samples.count, (double)plan->eps, accel,
             FARM_CHUNK_VERTICES);
    farm_coeffs_key(plan, plan->coeff_degree, plan->transfer_key, plan->transfer_settings,
                    sizeof plan->transfer_settings);
}

/* The SCENE message of the plan (its arrays point into the mesh and the samples). */
static void plan_scene(const farm_settings_t *s, farm_plan_t *plan)
{
    prt_msg_scene_t *sc = &plan->scene;
    sc->vertex_count = (uint32_t)plan->mesh->vertex_count;
    sc->triangle_count = (uint32_t)plan->mesh->triangle_count;
    sc->dir_count = (uint32_t)plan->samples.count;
    sc->degree = (uint16_t)plan->degree;
    sc->eps = plan->eps;
    snprintf(sc->accel, sizeof sc->accel, "%s", prt_accel_kind_name(s->accel));
    sc->positions = plan->mesh->positions;
    sc->normals = plan->mesh->normals;
    sc->triangles = plan->mesh->triangles;
    sc->dirs = plan->samples.dirs;
    sc->weights = plan->samples.weights;
}

prt_rc_t farm_plan_make(const farm_settings_t *s, farm_plan_t *plan, prt_err_t *err)
{
    memset(plan, 0, sizeof *plan);
    if (!s->mesh_path) return prt_err_set(err, PRT_ERR_ARG, "--mesh FILE is required");
    prt_rc_t rc = plan_load(s, plan, err);
    if (rc) {
        farm_plan_clear(plan);
        return rc;
    }
    plan->eps = prt_occlusion_default_eps(plan->mesh);
    plan->degree = (int)s->degree;
    plan->stride_words = prt_occlusion_stride(plan->samples.count);
    plan->coeff_degree = 2 * plan->degree;
    plan->coeff_count = (size_t)(plan->coeff_degree + 1) * (size_t)(plan->coeff_degree + 1);
    plan->chunk_count = (plan->mesh->vertex_count + FARM_CHUNK_VERTICES - 1) / FARM_CHUNK_VERTICES;
    plan_keys(s, plan);
    plan_scene(s, plan);
    return PRT_OK;
}

void farm_plan_clear(farm_plan_t *plan)
{
    prt_mesh_destroy(&plan->mesh);
    prt_samples_free(&plan->samples);
    memset(plan, 0, sizeof *plan);
}

prt_rc_t farm_plan_declare(const farm_plan_t *plan, prt_cache_t *cache, prt_err_t *err)
{
    prt_rc_t rc = prt_cache_artifact_put(cache, plan->occlusion_key, "occlusion",
                                         plan->occlusion_settings, plan->chunk_count, NULL);
    if (!rc)
        rc = prt_cache_artifact_put(cache, plan->transfer_key, "transfer", plan->transfer_settings,
                                    plan->chunk_count, NULL);
    if (rc) prt_err_set(err, rc, "%s", prt_cache_errmsg(cache));
    return rc;
}

/* Starts the key of an image artifact: its name, the format, the mesh, the backend, the
 * camera (the fields in this order are part of the format). */
static void image_key(prt_cache_key_t *k, const char *name, const farm_plan_t *plan,
                      const char *accel, const prt_camera_t *cam)
{
    prt_cache_key_init(k);
    prt_cache_key_add_str(k, name);
    prt_cache_key_add_u64(k, FARM_FORMAT_VERSION);
    prt_cache_key_add_bytes(k, plan->mesh->hash, sizeof plan->mesh->hash);
    prt_cache_key_add_str(k, accel);
    for (int i = 0; i < 3; i++) prt_cache_key_add_f64(k, cam->eye[i]);
    for (int i = 0; i < 3; i++) prt_cache_key_add_f64(k, cam->look_at[i]);
    for (int i = 0; i < 3; i++) prt_cache_key_add_f64(k, cam->up[i]);
    prt_cache_key_add_f64(k, cam->fov_y_deg);
    prt_cache_key_add_u64(k, cam->width);
    prt_cache_key_add_u64(k, cam->height);
}

prt_rc_t farm_trace_make(const farm_plan_t *plan, const farm_settings_t *s,
                         const prt_camera_t *cam, farm_trace_t *t, prt_err_t *err)
{
    memset(t, 0, sizeof *t);
    prt_camera_frame_t frame;
    prt_rc_t rc = prt_camera_frame(cam, &frame, err);
    if (rc) return rc;
    if (cam->width > PRT_PROTO_MAX_IMAGE || cam->height > PRT_PROTO_MAX_IMAGE)
        return prt_err_set(err, PRT_ERR_ARG, "image of %ux%u pixels: at most %d a side",
                           cam->width, cam->height, PRT_PROTO_MAX_IMAGE);
    t->camera = *cam;
    t->tile_count = (cam->height + FARM_TRACE_ROWS - 1) / FARM_TRACE_ROWS;
    const char *accel = prt_accel_kind_name(s->accel);
    prt_cache_key_t k;
    image_key(&k, "prtfarm trace", plan, accel, cam);
    prt_cache_key_add_u64(&k, FARM_TRACE_ROWS);
    prt_cache_key_final(&k, t->key, NULL);
    char mesh_hex[65];
    prt_sha256_hex(plan->mesh->hash, mesh_hex);
    snprintf(t->settings, sizeof t->settings,
             "mesh=%s mesh_hash=%.16s accel=%s eye=%.9g,%.9g,%.9g at=%.9g,%.9g,%.9g "
             "up=%.9g,%.9g,%.9g fov=%.9g size=%ux%u rows=%d",
             base_name(s->mesh_path), mesh_hex, accel, cam->eye[0], cam->eye[1], cam->eye[2],
             cam->look_at[0], cam->look_at[1], cam->look_at[2], cam->up[0], cam->up[1],
             cam->up[2], cam->fov_y_deg, cam->width, cam->height, FARM_TRACE_ROWS);
    return PRT_OK;
}

void farm_band_tile(const prt_camera_t *cam, uint64_t k, prt_msg_tile_t *tile)
{
    uint32_t y0 = (uint32_t)(k * FARM_TRACE_ROWS), h = cam->height - y0;
    *tile = (prt_msg_tile_t){0, y0, cam->width, h < FARM_TRACE_ROWS ? h : FARM_TRACE_ROWS};
}

void farm_trace_tile(const farm_trace_t *t, uint64_t k, prt_msg_tile_t *tile)
{
    farm_band_tile(&t->camera, k, tile);
}

const char *farm_sampler_name(prt_reference_sampler_t sampler)
{
    return sampler == PRT_REFERENCE_OWEN_SOBOL ? "sobol" : "random";
}

prt_rc_t farm_parse_sampler(const char *a, const char *v, prt_reference_sampler_t *out,
                            prt_err_t *err)
{
    if (!strcmp(v, "sobol")) *out = PRT_REFERENCE_OWEN_SOBOL;
    else if (!strcmp(v, "random")) *out = PRT_REFERENCE_RANDOM;
    else return prt_err_set(err, PRT_ERR_ARG, "%s %s: sobol or random", a, v);
    return PRT_OK;
}

prt_rc_t farm_reference_make(const farm_plan_t *plan, const farm_settings_t *s,
                             const prt_camera_t *cam, const prt_msg_envmap_t *env,
                             const farm_reference_ask_t *ask, farm_reference_t *r,
                             prt_err_t *err)
{
    memset(r, 0, sizeof *r);
    farm_trace_t t;
    prt_rc_t rc = farm_trace_make(plan, s, cam, &t, err); /* the same camera checks */
    if (rc) return rc;
    uint32_t spp = ask->spp;
    double shininess = ask->shininess;
    if (spp < 1 || spp > PRT_REFERENCE_MAX_SPP)
        return prt_err_set(err, PRT_ERR_ARG, "--spp %u: 1 .. %d", spp, PRT_REFERENCE_MAX_SPP);
    if (!(shininess >= 0 && shininess <= 1e6))
        return prt_err_set(err, PRT_ERR_ARG, "--shininess %g: 0 .. 1e6", shininess);
    if (ask->sampler != PRT_REFERENCE_RANDOM && ask->sampler != PRT_REFERENCE_OWEN_SOBOL)
        return prt_err_set(err, PRT_ERR_ARG, "unknown sampler %d", (int)ask->sampler);
    r->camera = *cam;
    r->tile_count = t.tile_count;
    r->spp = spp;
    r->shininess = shininess;
    r->seed = ask->seed;
    r->sampler = ask->sampler;
    r->env = *env;
    rc = prt_proto_envmap_hash(env, r->env.env_hash, err);
    if (rc) return rc;
    const char *accel = prt_accel_kind_name(s->accel);
    prt_cache_key_t k;
    image_key(&k, "prtfarm reference", plan, accel, cam);
    prt_cache_key_add_bytes(&k, r->env.env_hash, sizeof r->env.env_hash);
    prt_cache_key_add_u64(&k, spp);
    prt_cache_key_add_f64(&k, shininess);
    prt_cache_key_add_u64(&k, r->seed);
    prt_cache_key_add_u64(&k, (uint64_t)r->sampler);
    prt_cache_key_add_f64(&k, plan->eps);
    prt_cache_key_add_u64(&k, FARM_TRACE_ROWS);
    prt_cache_key_final(&k, r->key, NULL);
    char env_hex[65];
    prt_sha256_hex(r->env.env_hash, env_hex);
    snprintf(r->settings, sizeof r->settings, "%s env_hash=%.16s spp=%u shininess=%.9g seed=%llu "
             "sampler=%s eps=%.9g", t.settings, env_hex, spp, shininess,
             (unsigned long long)r->seed, farm_sampler_name(r->sampler), (double)plan->eps);
    return PRT_OK;
}

prt_rc_t farm_reference_declare(const farm_reference_t *r, prt_cache_t *cache, prt_err_t *err)
{
    prt_rc_t rc = prt_cache_artifact_put(cache, r->key, "reference", r->settings, r->tile_count, NULL);
    if (rc) prt_err_set(err, rc, "%s", prt_cache_errmsg(cache));
    return rc;
}

prt_rc_t farm_trace_declare(const farm_trace_t *t, prt_cache_t *cache, prt_err_t *err)
{
    prt_rc_t rc = prt_cache_artifact_put(cache, t->key, "trace", t->settings, t->tile_count, NULL);
    if (rc) prt_err_set(err, rc, "%s", prt_cache_errmsg(cache));
    return rc;
}

void farm_coeffs_key(const farm_plan_t *plan, int K, uint8_t key[PRT_CACHE_KEY_SIZE],
                     char *settings, size_t cap)
{
    prt_cache_key_t k = plan->coeffs_base;
    prt_cache_key_add_u64(&k, (uint64_t)K);
    prt_cache_key_final(&k, key, NULL);
    if (settings)
        snprintf(settings, cap, "%s coefficients=%d (degrees 0..%d)", plan->occlusion_settings, K,
                 K / 2);
}

prt_rc_t farm_find_coeffs(const farm_plan_t *plan, prt_cache_t *cache, int L, int *K_out,
                          uint8_t key[PRT_CACHE_KEY_SIZE], prt_err_t *err)
{
    *K_out = -1;
    for (int K = 2 * L; K <= PRT_COEFFS_MAX_DEGREE; K += 2) {
        bool complete = false;
        farm_coeffs_key(plan, K, key, NULL, 0);
        if (prt_cache_complete(cache, key, &complete))
            return prt_err_set(err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
        if (complete) {
            *K_out = K;
            return PRT_OK;
        }
    }
    return PRT_OK;
}

/* ---------------------------------------------------------------------------------------
 * Scheduler. */

/* A job's states: queued, leased to a worker, accepted (its result in hand, waiting to be
 * stored: no lease to expire, no worker to lose), done. */
enum { JOB_QUEUED = 0, JOB_LEASED = 1, JOB_DONE = 2, JOB_ACCEPTED = 3 };

/* One job's state. */
typedef struct farm_job {
    uint8_t state;          /* JOB_QUEUED, JOB_LEASED, JOB_ACCEPTED or JOB_DONE */
    uint8_t in_queue;       /* 1 while an entry of the queue names it */
    uint8_t failures;       /* failed attempts so far */
    int holder;             /* worker of the current lease (or accepted answer), -1 if none */
    int64_t lease_start_ms; /* when the current lease began */
    uint8_t checkers;       /* workers in checked_by: the job waits for another's answer */
    uint8_t in_check;       /* 1 while the check list names it */
    int checked_by[2];      /* workers whose answers of this job await a check */
} farm_job_t;

/* One worker's slot. */
typedef struct farm_worker {
    uint8_t identity[256];    /* its ROUTER identity */
    size_t identity_len;      /* bytes of identity */
    farm_worker_info_t info;  /* what it announced and holds */
    int64_t last_seen_ms;     /* its last sign of life */
    int64_t quiet_until_ms;   /* silence counts only after then (farm_worker_quiet) */
    size_t *held;             /* jobs it holds (info.held of them), capacity info.credit */
    uint32_t strikes;         /* leases expired on it, or its ERRORs while unproven, since
                                 its last answer */
    bool trusted;             /* one of this run's local pool (farm_worker_trust) */
    size_t *answered;         /* jobs whose answers were accepted from it in this run */
    size_t answered_n;        /* how many */
    size_t answered_cap;      /* room */
} farm_worker_t;

struct farm {
    size_t job_count;          /* jobs of the bake */
    farm_job_t *jobs;          /* their states */
    size_t *queue;             /* ring of queued jobs, capacity job_count */
    size_t queue_head;         /* index of the ring's first entry */
    size_t queue_len;          /* entries in the ring (some may be stale) */
    size_t queued;             /* jobs in state JOB_QUEUED */
    size_t done;               /* jobs done, reused included */
    size_t reused;             /* jobs found in the cache */
    uint64_t nonce;            /* high 32 bits of this run's job ids */
    uint64_t last_nonce;       /* ... and of the run before (farm_next_run), 0 if none */
    farm_worker_t *workers;    /* worker slots */
    int worker_count;          /* slots used */
    int worker_cap;            /* slots allocated */
    int64_t lease_ms;          /* a lease's length */
    int64_t heartbeat_ms;      /* the heartbeat interval */
    int max_failures;          /* attempts before the bake fails */
    size_t *checks;            /* the check list: queued jobs that need another worker, capacity
                                  job_count (some entries may be stale) */
    size_t check_len;          /* entries in it */
    bool failed;               /* a job failed its last attempt */
    char failure[PRT_PROTO_TEXT_MAX + 128]; /* the last failure's message */
};

static uint64_t random_nonce(void)
{
    uint32_t v = 0;
    int fd = open("/dev/urandom", O_RDONLY | O_CLOEXEC);
    if (fd >= 0) {
        if (read(fd, &v, sizeof v) != (ssize_t)sizeof v) v = 0;
        close(fd);
    }
    if (!v) v = (uint32_t)time(NULL) ^ ((uint32_t)getpid() << 16);
    v &= 0x7fffffffu;
    return v ? v : 1;
}

/* Gives self a table of job_count jobs (done[j]: reused) under a nonce not its last one,
 * freeing the old table. Returns false on an allocation failure (self unchanged). */
static bool jobs_init(farm_t *self, size_t job_count, const uint8_t *done)
{
    farm_job_t *jobs = calloc(job_count ? job_count : 1, sizeof *jobs);
    size_t *queue = calloc(job_count ? job_count : 1, sizeof *queue);
    size_t *checks = calloc(job_count ? job_count : 1, sizeof *checks);
    if (!jobs || !queue || !checks) {
        free(jobs);
        free(queue);
        free(checks);
        return false;
    }
    free(self->jobs);
    free(self->queue);
    free(self->checks);
    self->jobs = jobs;
    self->queue = queue;
    self->checks = checks;
    self->job_count = job_count;
    self->queue_head = self->queue_len = self->queued = self->done = self->reused = 0;
    self->check_len = 0;
    self->failed = false;
    self->failure[0] = '\0';
    self->last_nonce = self->nonce;
    do self->nonce = random_nonce();
    while (self->nonce == self->last_nonce);
    for (size_t j = 0; j < job_count; j++) {
        self->jobs[j].holder = -1;
        if (done && done[j]) {
            self->jobs[j].state = JOB_DONE;
            self->done++;
            self->reused++;
        } else {
            self->jobs[j].state = JOB_QUEUED;
            self->jobs[j].in_queue = 1;
            self->queue[self->queue_len++] = j;
            self->queued++;
        }
    }
    return true;
}

farm_t *farm_new(size_t job_count, const uint8_t *done, int64_t lease_ms, int64_t heartbeat_ms,
                 int max_failures)
{
    farm_t *self = calloc(1, sizeof *self);
    if (!self) return NULL;
    if (!jobs_init(self, job_count, done)) {
        farm_destroy(&self);
        return NULL;
    }
    self->last_nonce = 0;
    self->lease_ms = lease_ms;
    self->heartbeat_ms = heartbeat_ms;
    self->max_failures = max_failures;
    return self;
}

bool farm_next_run(farm_t *self, size_t job_count, const uint8_t *done, int64_t lease_ms,
                   int64_t now_ms)
{
    if (!jobs_init(self, job_count, done)) return false;
    self->lease_ms = lease_ms;
    for (int w = 0; w < self->worker_count; w++) {
        farm_worker_t *wk = &self->workers[w];
        wk->info.held = 0;
        wk->answered_n = 0;
        if (wk->info.alive) wk->last_seen_ms = now_ms;
    }
    return true;
}

bool farm_job_of_last_run(const farm_t *self, uint64_t id)
{
    return self->last_nonce && (id >> 32) == self->last_nonce;
}

void farm_destroy(farm_t **self_p)
{
    if (!self_p || !*self_p) return;
    farm_t *self = *self_p;
    for (int w = 0; w < self->worker_count; w++) {
        free(self->workers[w].held);
        free(self->workers[w].answered);
    }
    free(self->workers);
    free(self->checks);
    free(self->jobs);
    free(self->queue);
    free(self);
    *self_p = NULL;
}

size_t farm_job_count(const farm_t *self) { return self->job_count; }
size_t farm_jobs_done(const farm_t *self) { return self->done; }
size_t farm_jobs_reused(const farm_t *self) { return self->reused; }
size_t farm_jobs_queued(const farm_t *self) { return self->queued; }
int farm_worker_slots(const farm_t *self) { return self->worker_count; }

size_t farm_workers_alive(const farm_t *self)
{
    size_t n = 0;
    for (int w = 0; w < self->worker_count; w++) n += self->workers[w].info.alive;
    return n;
}

uint64_t farm_job_id(const farm_t *self, size_t j)
{
    return (self->nonce << 32) | (uint64_t)(j + 1);
}

bool farm_job_lookup(const farm_t *self, uint64_t id, size_t *j)
{
    if ((id >> 32) != self->nonce) return false;
    uint64_t low = id & 0xffffffffu;
    if (low == 0 || low > self->job_count) return false;
    *j = (size_t)(low - 1);
    return true;
}

static void enqueue(farm_t *self, size_t j)
{
    farm_job_t *job = &self->jobs[j];
    if (job->state != JOB_QUEUED) {
        job->state = JOB_QUEUED;
        self->queued++;
    }
    job->holder = -1;
    if (job->checkers) { /* it waits for a worker that has not answered it */
        if (!job->in_check) self->checks[self->check_len++] = j;
        job->in_check = 1;
        return;
    }
    if (job->in_queue) return;
    job->in_queue = 1;
    self->queue[(self->queue_head + self->queue_len) % self->job_count] = j;
    self->queue_len++;
}

/* Counts a failure of job j; requeues it unless that was its last attempt. */
static void fail_job(farm_t *self, size_t j, const char *message)
{
    farm_job_t *job = &self->jobs[j];
    if (job->state == JOB_DONE) return;
    if (job->failures < 255) job->failures++;
    if (job->failures >= self->max_failures && !self->failed) {
        self->failed = true;
        snprintf(self->failure, sizeof self->failure, "job %zu failed %d times; last: %.*s", j,
                 job->failures, PRT_PROTO_TEXT_MAX + 64, message);
    }
    enqueue(self, j);
}

/* Removes one entry j from worker w's held jobs; returns whether there was one. */
static bool release(farm_t *self, int w, size_t j)
{
    if (w < 0 || w >= self->worker_count) return false;
    farm_worker_t *wk = &self->workers[w];
    for (uint32_t k = 0; k < wk->info.held; k++) {
        if (wk->held[k] == j) {
            wk->held[k] = wk->held[--wk->info.held];
            return true;
        }
    }
    return false;
}

/* Worker w is gone: the jobs leased to it go back to the queue, as failures if count. */
static void lose_worker(farm_t *self, int w, const char *reason, bool count)
{
    farm_worker_t *wk = &self->workers[w];
    char msg[PRT_PROTO_TEXT_MAX + 64];
    snprintf(msg, sizeof msg, "worker %u@%s %s", wk->info.pid, wk->info.hostname, reason);
    for (uint32_t k = 0; k < wk->info.held; k++) {
        size_t j = wk->held[k];
        if (self->jobs[j].state != JOB_LEASED || self->jobs[j].holder != w) continue;
        if (count) fail_job(self, j, msg);
        else enqueue(self, j);
    }
    wk->info.held = 0;
    wk->info.alive = false;
}

/* How many more jobs worker wk may hold now: its window less what it holds. */
static uint32_t window_room(const farm_worker_t *wk)
{
    return wk->info.window > wk->info.held ? wk->info.window - wk->info.held : 0;
}

/* Whether worker w's failures tell about the job: it has had a result accepted, or it is
 * one of the run's local pool. */
static bool proven(const farm_worker_t *wk) { return wk->info.done > 0 || wk->trusted; }

/* Worker wk answered a job it held: its strikes are forgiven, and an accepted result widens
 * its window by one, up to its credit (slow start). */
static void answered(farm_worker_t *wk, bool accepted)
{
    wk->strikes = 0;
    if (accepted && wk->info.window < wk->info.credit) wk->info.window++;
}

/* Cuts worker w off (logged once, with the reason): its leases go back to the queue
 * without counting, it gets no more jobs, and its identity is refused from now on. */
static void cut_off(farm_t *self, int w, const char *reason, farm_log_fn *log, void *ctx)
{
    farm_worker_t *wk = &self->workers[w];
    char line[PRT_PROTO_TEXT_MAX + 2 * PRT_PROTO_HOSTNAME_MAX + 128];
    snprintf(line, sizeof line, "worker %u@%s cut off: %s; it gets no more jobs", wk->info.pid,
             wk->info.hostname, reason);
    if (log) log(ctx, line);
    lose_worker(self, w, reason, false);
    wk->info.cut_off = true;
}

int farm_worker_find(const farm_t *self, const void *identity, size_t len)
{
    for (int w = 0; w < self->worker_count; w++) {
        const farm_worker_t *wk = &self->workers[w];
        if (wk->info.alive && wk->identity_len == len && !memcmp(wk->identity, identity, len))
            return w;
    }
    return -1;
}

int farm_worker_add(farm_t *self, const void *identity, size_t len, const prt_msg_ready_t *ready,
                    int64_t now_ms)
{
    if (len == 0 || len > sizeof self->workers[0].identity) return -1;
    int old = farm_worker_find(self, identity, len);
    if (old >= 0) lose_worker(self, old, "registered again", false);
    if (self->worker_count == self->worker_cap) {
        int cap = self->worker_cap ? 2 * self->worker_cap : 8;
        farm_worker_t *p = realloc(self->workers, (size_t)cap * sizeof *p);
        if (!p) return -1;
        self->workers = p;
        self->worker_cap = cap;
    }
    farm_worker_t *wk = &self->workers[self->worker_count];
    memset(wk, 0, sizeof *wk);
    wk->info.credit = ready->credit;
    wk->held = calloc(ready->credit, sizeof *wk->held);
    if (!wk->held) return -1;
    memcpy(wk->identity, identity, len);
    wk->identity_len = len;
    wk->info.pid = ready->pid;
    snprintf(wk->info.hostname, sizeof wk->info.hostname, "%s", ready->hostname);
    wk->info.threads = ready->threads;
    wk->info.window = ready->credit < FARM_FIRST_WINDOW ? ready->credit : FARM_FIRST_WINDOW;
    wk->info.alive = true;
    wk->last_seen_ms = now_ms;
    return self->worker_count++;
}

const void *farm_worker_identity(const farm_t *self, int w, size_t *len)
{
    *len = self->workers[w].identity_len;
    return self->workers[w].identity;
}

void farm_worker_get(const farm_t *self, int w, farm_worker_info_t *info)
{
    *info = self->workers[w].info;
}

void farm_worker_seen(farm_t *self, int w, int64_t now_ms)
{
    if (w >= 0 && w < self->worker_count) self->workers[w].last_seen_ms = now_ms;
}

void farm_worker_quiet(farm_t *self, int w, int64_t until_ms)
{
    if (w >= 0 && w < self->worker_count) self->workers[w].quiet_until_ms = until_ms;
}

int farm_worker_lost_pid(farm_t *self, uint32_t pid, const char *host, const char *reason)
{
    int n = 0;
    for (int w = 0; w < self->worker_count; w++) {
        farm_worker_t *wk = &self->workers[w];
        if (wk->info.alive && wk->info.pid == pid && !strcmp(wk->info.hostname, host)) {
            lose_worker(self, w, reason, true);
            n++;
        }
    }
    return n;
}

void farm_worker_trust(farm_t *self, int w)
{
    if (w >= 0 && w < self->worker_count) self->workers[w].trusted = true;
}

void farm_worker_drop(farm_t *self, int w, const char *reason)
{
    if (w >= 0 && w < self->worker_count && self->workers[w].info.alive) {
        lose_worker(self, w, reason, false);
        self->workers[w].info.cut_off = true;
    }
}

bool farm_worker_was_cut_off(const farm_t *self, const void *identity, size_t len)
{
    for (int w = 0; w < self->worker_count; w++) {
        const farm_worker_t *wk = &self->workers[w];
        if (wk->info.cut_off && wk->identity_len == len && !memcmp(wk->identity, identity, len))
            return true;
    }
    return false;
}

bool farm_worker_holds(const farm_t *self, int w, size_t j)
{
    if (j >= self->job_count || w < 0) return false;
    const farm_job_t *job = &self->jobs[j];
    return (job->state == JOB_LEASED || job->state == JOB_ACCEPTED) && job->holder == w;
}

/* Queued job j goes to worker w (which has room) from now_ms. */
static void lease_job(farm_t *self, size_t j, int w, int64_t now_ms)
{
    farm_job_t *job = &self->jobs[j];
    job->state = JOB_LEASED;
    self->queued--;
    job->holder = w;
    job->lease_start_ms = now_ms;
    farm_worker_t *wk = &self->workers[w];
    wk->held[wk->info.held++] = j;
}

bool farm_dispatch(farm_t *self, int64_t now_ms, int *w_out, size_t *j_out)
{
    if (self->failed) return false;
    int best = -1;
    uint32_t best_room = 0;
    for (int w = 0; w < self->worker_count; w++) {
        const farm_worker_t *wk = &self->workers[w];
        uint32_t room = window_room(wk);
        if (wk->info.alive && room > best_room) {
            best = w;
            best_room = room;
        }
    }
    if (best < 0) return false;
    while (self->queue_len > 0) {
        size_t j = self->queue[self->queue_head];
        self->queue_head = (self->queue_head + 1) % self->job_count;
        self->queue_len--;
        farm_job_t *job = &self->jobs[j];
        job->in_queue = 0;
        if (job->state != JOB_QUEUED || job->checkers) continue; /* stale entry */
        lease_job(self, j, best, now_ms);
        *w_out = best;
        *j_out = j;
        return true;
    }
    return false;
}

/* Whether worker w has an answer of job j awaiting a check. */
static bool checked_by(const farm_job_t *job, int w)
{
    for (int k = 0; k < job->checkers; k++)
        if (job->checked_by[k] == w) return true;
    return false;
}

/* Notes that worker w's answer of job j was accepted; false on an allocation failure. */
static bool note_answer(farm_worker_t *wk, size_t j)
{
    if (wk->answered_n == wk->answered_cap) {
        size_t cap = wk->answered_cap ? 2 * wk->answered_cap : 64;
        size_t *p = realloc(wk->answered, cap * sizeof *p);
        if (!p) return false;
        wk->answered = p;
        wk->answered_cap = cap;
    }
    wk->answered[wk->answered_n++] = j;
    return true;
}

farm_answer_t farm_result(farm_t *self, int w, size_t j)
{
    if (j >= self->job_count || !release(self, w, j)) return FARM_NOT_HELD;
    farm_job_t *job = &self->jobs[j];
    bool first = job->state != JOB_DONE && job->state != JOB_ACCEPTED && !checked_by(job, w);
    answered(&self->workers[w], first);
    if (!first) return FARM_DUPLICATE;
    if (!note_answer(&self->workers[w], j)) return FARM_NOT_HELD; /* out of memory */
    if (job->state == JOB_QUEUED) self->queued--;
    job->state = JOB_ACCEPTED;
    job->holder = w; /* who answered: an unusable result is its failure */
    self->workers[w].info.done++;
    return FARM_ACCEPT;
}

void farm_job_done(farm_t *self, size_t j)
{
    farm_job_t *job = &self->jobs[j];
    if (job->state == JOB_DONE) return;
    if (job->state == JOB_QUEUED) self->queued--;
    job->state = JOB_DONE;
    job->holder = -1;
    job->checkers = 0;
    self->done++;
}

bool farm_job_failed(farm_t *self, int w, size_t j, const char *message)
{
    if (j >= self->job_count) return false;
    release(self, w, j);
    farm_job_t *job = &self->jobs[j];
    /* An ERROR from a worker without the job's current lease or accepted answer (never its,
     * expired, moved or done): dropped, no failure counted. */
    if (w >= 0 && ((job->state != JOB_LEASED && job->state != JOB_ACCEPTED) || job->holder != w))
        return false;
    if (w >= 0 && !proven(&self->workers[w])) {
        /* From a peer that never gave a usable result: no evidence against the job, which
         * goes back uncounted; its FARM_PEER_EXPIRIES-th such failure cuts it off. */
        farm_worker_t *wk = &self->workers[w];
        enqueue(self, j);
        if (++wk->strikes >= FARM_PEER_EXPIRIES && wk->info.alive) {
            lose_worker(self, w, "failed its jobs", false);
            wk->info.cut_off = true;
            return true;
        }
        return false;
    }
    if (job->state == JOB_LEASED && job->holder != w) {
        /* Not from a worker (w is -1) while one holds the lease: count, keep the lease. */
        if (job->failures < 255) job->failures++;
        if (job->failures >= self->max_failures && !self->failed) {
            self->failed = true;
            snprintf(self->failure, sizeof self->failure, "job %zu failed %d times; last: %s", j,
                     job->failures, message);
        }
        return false;
    }
    fail_job(self, j, message);
    return false;
}

/* Job j's lease expired: logged; the job goes back to the queue, as a failure only if its
 * holder had answered before; the holder's window halves, and its FARM_PEER_EXPIRIES-th
 * expiry with no answer between cuts it off. */
static void expire_lease(farm_t *self, size_t j, farm_log_fn *log, void *ctx)
{
    int w = self->jobs[j].holder;
    farm_worker_t *wk = &self->workers[w];
    char line[PRT_PROTO_TEXT_MAX + 128];
    snprintf(line, sizeof line, "job %zu: lease of %g s expired on worker %u@%s", j,
             (double)self->lease_ms / 1000, wk->info.pid, wk->info.hostname);
    if (log) log(ctx, line);
    if (proven(wk)) fail_job(self, j, line);
    else enqueue(self, j);
    if (wk->info.window > 1) wk->info.window /= 2;
    if (++wk->strikes >= FARM_PEER_EXPIRIES && wk->info.alive) {
        snprintf(line, sizeof line, "%u leases expired with no answer", wk->strikes);
        cut_off(self, w, line, log, ctx);
    }
}

void farm_tick(farm_t *self, int64_t now_ms, farm_log_fn *log, void *ctx)
{
    char line[PRT_PROTO_TEXT_MAX + 128];
    for (int w = 0; w < self->worker_count; w++) {
        farm_worker_t *wk = &self->workers[w];
        int64_t since = wk->last_seen_ms > wk->quiet_until_ms ? wk->last_seen_ms : wk->quiet_until_ms;
        if (wk->info.alive && now_ms - since > 3 * self->heartbeat_ms) {
            snprintf(line, sizeof line, "worker %u@%s lost: no message for %.1f s",
                     wk->info.pid, wk->info.hostname, (double)(now_ms - wk->last_seen_ms) / 1000);
            if (log) log(ctx, line);
            lose_worker(self, w, "stopped answering", proven(wk));
        }
    }
    for (size_t j = 0; j < self->job_count; j++) {
        farm_job_t *job = &self->jobs[j];
        if (job->state == JOB_LEASED && now_ms - job->lease_start_ms > self->lease_ms)
            expire_lease(self, j, log, ctx);
    }
}

bool farm_failed(const farm_t *self, const char **message)
{
    if (message) *message = self->failure;
    return self->failed;
}

bool farm_finished(const farm_t *self) { return self->done == self->job_count; }

/* ---------------------------------------------------------------------------------------
 * Verification: jobs computed again by another worker, and quarantined workers. */

void farm_job_recheck(farm_t *self, size_t j, int w)
{
    farm_job_t *job = &self->jobs[j];
    if (job->state != JOB_ACCEPTED || job->checkers >= 2) return;
    job->checked_by[job->checkers++] = w;
    enqueue(self, j);
}

void farm_job_restart(farm_t *self, size_t j)
{
    farm_job_t *job = &self->jobs[j];
    job->checkers = 0;
    if (job->state == JOB_DONE) {
        self->done--;
        enqueue(self, j);
    } else if (job->state == JOB_QUEUED) {
        enqueue(self, j); /* from the check list into the ring */
    }
}

bool farm_job_is_done(const farm_t *self, size_t j) { return self->jobs[j].state == JOB_DONE; }

/* The live worker with free credit and no answer of job j awaiting a check with the most
 * free credit, or -1. */
static int check_worker(const farm_t *self, const farm_job_t *job, bool need_credit)
{
    int best = -1;
    uint32_t best_room = 0;
    for (int w = 0; w < self->worker_count; w++) {
        const farm_worker_t *wk = &self->workers[w];
        uint32_t room = window_room(wk);
        if (!wk->info.alive || checked_by(job, w)) continue;
        if (!need_credit) return w;
        if (room > best_room) {
            best = w;
            best_room = room;
        }
    }
    return best;
}

bool farm_dispatch_check(farm_t *self, int64_t now_ms, int *w_out, size_t *j_out)
{
    if (self->failed) return false;
    size_t keep = 0;
    bool leased = false;
    for (size_t k = 0; k < self->check_len; k++) {
        size_t j = self->checks[k];
        farm_job_t *job = &self->jobs[j];
        if (job->state != JOB_QUEUED || !job->checkers) { /* stale entry */
            job->in_check = 0;
            continue;
        }
        int w = leased ? -1 : check_worker(self, job, true);
        if (w < 0) {
            self->checks[keep++] = j;
            continue;
        }
        job->in_check = 0;
        lease_job(self, j, w, now_ms);
        *w_out = w;
        *j_out = j;
        leased = true;
    }
    self->check_len = keep;
    return leased;
}

bool farm_check_stuck(const farm_t *self, size_t *j_out)
{
    if (self->failed || self->check_len == 0) return false;
    size_t waiting = 0;
    for (size_t j = 0; j < self->job_count; j++) {
        const farm_job_t *job = &self->jobs[j];
        if (job->state == JOB_LEASED || job->state == JOB_ACCEPTED ||
            (job->state == JOB_QUEUED && !job->checkers))
            return false; /* work in flight or waiting: a worker may yet come free */
        waiting += job->state == JOB_QUEUED;
    }
    for (size_t k = 0; waiting && k < self->check_len; k++) {
        const farm_job_t *job = &self->jobs[self->checks[k]];
        if (job->state == JOB_QUEUED && job->checkers && check_worker(self, job, false) < 0) {
            *j_out = self->checks[k];
            return true;
        }
    }
    return false;
}

int farm_job_checker(const farm_t *self, size_t j, int k)
{
    const farm_job_t *job = &self->jobs[j];
    return k < job->checkers ? job->checked_by[k] : -1;
}

/* Whether slot s is the peer of identity or of pid@host. */
static bool same_peer(const farm_worker_t *s, const void *identity, size_t len, uint32_t pid,
                      const char *host)
{
    return (s->identity_len == len && !memcmp(s->identity, identity, len)) ||
           (s->info.pid == pid && !strcmp(s->info.hostname, host));
}

int farm_worker_quarantine(farm_t *self, int w, const char *reason)
{
    farm_worker_t *liar = &self->workers[w];
    uint32_t pid = liar->info.pid;
    char host[sizeof liar->info.hostname];
    snprintf(host, sizeof host, "%s", liar->info.hostname);
    int n = 0;
    for (int s = 0; s < self->worker_count; s++) {
        farm_worker_t *wk = &self->workers[s];
        if (wk->info.quarantined || !same_peer(wk, liar->identity, liar->identity_len, pid, host))
            continue;
        if (wk->info.alive) lose_worker(self, s, reason, false);
        wk->info.quarantined = true;
        n++;
    }
    return n;
}

bool farm_worker_refused(const farm_t *self, const void *identity, size_t len,
                         const prt_msg_ready_t *ready)
{
    for (int s = 0; s < self->worker_count; s++) {
        const farm_worker_t *wk = &self->workers[s];
        if (wk->info.quarantined && same_peer(wk, identity, len, ready->pid, ready->hostname))
            return true;
    }
    return false;
}

const size_t *farm_worker_answered(const farm_t *self, int w, size_t *n)
{
    *n = self->workers[w].answered_n;
    return self->workers[w].answered;
}

const size_t *farm_worker_take_answered(farm_t *self, int w, size_t *n)
{
    farm_worker_t *wk = &self->workers[w];
    *n = wk->answered_n;
    wk->answered_n = 0;
    return wk->answered;
}
