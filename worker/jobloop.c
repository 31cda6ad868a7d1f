/* jobloop.c: scenes and compute threads of a worker. */
#include "jobloop.h"

#include "accel.h"
#include "coeffs.h"
#include "envmap.h"
#include "envsample.h"
#include "mesh.h"
#include "occlusion.h"
#include "reference.h"
#include "simulate.h"
#include "trace.h"

#include <czmq.h>
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "results are sent as little-endian bytes: this host is not"
#endif

/* A trace RESULT is the memory of a prt_trace_pixel_t array (docs/protocol.md): 28 bytes,
 * the fields in wire order, no padding. */
_Static_assert(sizeof(prt_trace_pixel_t) == PRT_PROTO_TRACE_PIXEL_SIZE, "trace pixel size");
_Static_assert(offsetof(prt_trace_pixel_t, triangle) == 0 && offsetof(prt_trace_pixel_t, u) == 4 &&
               offsetof(prt_trace_pixel_t, v) == 8 && offsetof(prt_trace_pixel_t, t) == 12 &&
               offsetof(prt_trace_pixel_t, dir) == 16, "trace pixel layout");
_Static_assert(sizeof(float) == 4 && FLT_MANT_DIG == 24, "IEEE-754 binary32 floats");
/* The wire's limits and values are the kernels': the worker is where both meet. */
_Static_assert(PRT_PROTO_MAX_SPP == PRT_REFERENCE_MAX_SPP, "reference spp limit");
_Static_assert(PRT_PROTO_ENV_LATLONG == PRT_ENV_LATLONG && PRT_PROTO_ENV_PROBE == PRT_ENV_PROBE,
               "ENVMAP mapping values");
_Static_assert(PRT_PROTO_MAX_ENV_SIDE == PRT_IMAGE_MAX_SIDE &&
               PRT_PROTO_MAX_ENV_PIXELS == PRT_IMAGE_MAX_PIXELS, "ENVMAP limits are exr_io.h's");
/* A reference RESULT is the memory of prt_reference_tile's out array: 6 floats a pixel. */
_Static_assert(6 * sizeof(float) == PRT_PROTO_REFERENCE_PIXEL_SIZE, "reference pixel size");

/* A scene kept by the worker. Fields below `lock` are written once, by the builds: the
 * ray caster by the first job of any kind, the coefficients' table by the first vertex job. */
typedef struct scene {
    uint8_t hash[PRT_PROTO_HASH_SIZE]; /* its content hash */
    int refs;                     /* the loop's reference plus one per queued / running job
                                     (guarded by the loop's lock) */
    prt_msg_scene_t msg;          /* the decoded settings and arrays (taken over; the mesh
                                     takes positions, normals and triangles when built) */
    pthread_mutex_t lock;         /* held while building */
    bool accel_built;             /* the mesh and accel build ran (successfully or not) */
    prt_err_t accel_err;          /* its failure, rc PRT_OK if none */
    bool built;                   /* the table build ran (successfully or not) */
    prt_err_t build_err;          /* its failure (or the accel build's), rc PRT_OK if none */
    prt_mesh_t *mesh;             /* positions, normals, triangles */
    prt_accel_t *accel;           /* the ray caster */
    prt_coeffs_t *coeffs;         /* the table of the occlusion's coefficients, degree 2L */
    size_t stride;                /* words of bits a vertex */
    size_t coeff_count;           /* floats of coefficients a vertex */
} scene_t;

/* An environment map kept by the worker (the last ENVMAP). The map is made when it arrives;
 * the sampler, written once, by the first reference job. */
typedef struct env {
    uint8_t hash[PRT_PROTO_HASH_SIZE]; /* its content hash (the ENVMAP's) */
    int refs;                     /* the loop's reference plus one per queued / running job
                                     (guarded by the loop's lock) */
    prt_envmap_t *map;            /* the map, its rotation set */
    pthread_mutex_t lock;         /* held while building the sampler */
    bool sampler_built;           /* the sampler build ran (successfully or not) */
    prt_err_t sampler_err;        /* its failure, rc PRT_OK if none */
    prt_envsample_t *sampler;     /* importance sampling of the map */
} env_t;

/* A queued job. */
typedef struct task {
    prt_msg_job_t job;     /* what to compute (a COEFFS job's bits, an OCCLUSION_LIST job's
                              vertices point into extra) */
    uint8_t *extra;        /* a copy of the JOB's second frame (COEFFS: the occlusion bits,
                              OCCLUSION_LIST: the vertices), else NULL */
    scene_t *scene;        /* its scene (a reference), NULL if unknown */
    env_t *env;            /* REFERENCE_TILE: its environment map (a reference), NULL if
                              unknown or another kind */
    uint64_t generation;   /* the connection it came on */
    struct task *next;     /* the queue's next task */
} task_t;

struct jobloop {
    pthread_mutex_t lock;  /* guards everything below and the scenes' refs */
    pthread_cond_t wake;   /* signalled on a new task and on stop */
    task_t *head;          /* queue of tasks, oldest first */
    task_t *tail;          /* its last task */
    scene_t *current;      /* the scene of the last SCENE */
    env_t *current_env;    /* the map of the last ENVMAP */
    bool stop;             /* the threads must exit */
    int thread_count;      /* threads started */
    pthread_t *threads;    /* their handles */
    char results[256];     /* the inproc endpoint of answers */
    int job_delay_ms;      /* testing aid: sleep before each job */
    bool simulate;         /* testing aid: answer with simulate.h's results, no rays */
    pthread_mutex_t reference_lock; /* held by the one reference job running: each runs on
                                       all thread_count threads, so they take turns */
};

static void scene_free(scene_t *s)
{
    if (!s) return;
    prt_coeffs_destroy(&s->coeffs);
    prt_accel_destroy(&s->accel);
    prt_mesh_destroy(&s->mesh);
    free(s->msg.positions);
    free(s->msg.normals);
    free(s->msg.triangles);
    free(s->msg.dirs);
    free(s->msg.weights);
    pthread_mutex_destroy(&s->lock);
    free(s);
}

/* Drops one reference (the caller holds the loop's lock). */
static void scene_unref(scene_t *s)
{
    if (s && --s->refs == 0) scene_free(s);
}

static void env_free(env_t *v)
{
    if (!v) return;
    prt_envsample_destroy(&v->sampler);
    prt_envmap_destroy(&v->map);
    pthread_mutex_destroy(&v->lock);
    free(v);
}

/* Drops one reference (the caller holds the loop's lock). */
static void env_unref(env_t *v)
{
    if (v && --v->refs == 0) env_free(v);
}

/* Builds the map's sampler once. Returns its build result. */
static prt_rc_t env_build_sampler(env_t *v, prt_err_t *err)
{
    pthread_mutex_lock(&v->lock);
    if (!v->sampler_built) {
        v->sampler = prt_envsample_new(v->map, &v->sampler_err);
        if (!v->sampler && !v->sampler_err.rc)
            prt_err_set(&v->sampler_err, PRT_ERR_INTERNAL, "cannot build the map's sampler");
        v->sampler_built = true;
    }
    prt_rc_t rc = v->sampler_err.rc;
    if (rc) *err = v->sampler_err;
    pthread_mutex_unlock(&v->lock);
    return rc;
}

/* Builds the scene's mesh and ray caster once (the caller holds s->lock). Returns the
 * build's result. */
static prt_rc_t scene_build_accel_locked(scene_t *s)
{
    if (!s->accel_built) {
        prt_err_t *e = &s->accel_err;
        prt_msg_scene_t *m = &s->msg;
        /* The mesh takes the arrays over, whatever the outcome. */
        prt_rc_t rc = prt_mesh_adopt_with_normals("scene", m->positions, m->normals,
                                                  m->vertex_count, m->triangles,
                                                  m->triangle_count, &s->mesh, e);
        m->positions = m->normals = NULL;
        m->triangles = NULL;
        if (rc == PRT_OK) prt_accel_new_by_name(m->accel, s->mesh, &s->accel, e);
        s->accel_built = true;
    }
    return s->accel_err.rc;
}

/* Builds the scene's ray caster once. Returns its build result. */
static prt_rc_t scene_build_accel(scene_t *s, prt_err_t *err)
{
    pthread_mutex_lock(&s->lock);
    prt_rc_t rc = scene_build_accel_locked(s);
    if (rc) *err = s->accel_err;
    pthread_mutex_unlock(&s->lock);
    return rc;
}

/* Builds all the scene's structures once (ray caster and the coefficients' table). Returns
 * the build's result. */
static prt_rc_t scene_build(scene_t *s, prt_err_t *err)
{
    pthread_mutex_lock(&s->lock);
    if (!s->built) {
        prt_err_t *e = &s->build_err;
        prt_msg_scene_t *m = &s->msg;
        if (scene_build_accel_locked(s)) {
            *e = s->accel_err;
            goto done;
        }
        if (2 * m->degree > PRT_COEFFS_MAX_DEGREE) {
            prt_err_set(e, PRT_ERR_UNSUPPORTED, "SH degree %u is above this worker's %d", m->degree,
                        PRT_COEFFS_MAX_DEGREE / 2);
            goto done;
        }
        s->coeffs = prt_coeffs_new(m->dirs, m->weights, m->dir_count, 2 * m->degree, e);
        if (!s->coeffs) goto done;
        s->stride = prt_occlusion_stride(m->dir_count);
        s->coeff_count = prt_coeffs_count(s->coeffs);
    done:
        s->built = true;
    }
    pthread_mutex_unlock(&s->lock);
    if (s->build_err.rc) *err = s->build_err;
    return s->build_err.rc;
}

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

/* Sends buf's frames after the generation frame. */
static void send_answer(zsock_t *push, uint64_t generation, const prt_buf_t *buf)
{
    prt_frame_t frames[PRT_PROTO_MAX_FRAMES];
    size_t n = prt_buf_frames(buf, frames);
    uint8_t gen[8];
    for (int i = 0; i < 8; i++) gen[i] = (uint8_t)(generation >> (8 * i));
    void *h = zsock_resolve(push);
    zmq_send(h, gen, sizeof gen, n ? ZMQ_SNDMORE : 0);
    for (size_t i = 0; i < n; i++)
        zmq_send(h, frames[i].data, frames[i].len, i + 1 < n ? ZMQ_SNDMORE : 0);
}

static void send_error(zsock_t *push, prt_buf_t *buf, const task_t *t, const prt_err_t *e)
{
    prt_msg_error_t me = {0};
    me.job_id = t->job.job_id;
    me.code = e->rc ? (uint32_t)e->rc : PRT_ERR_INTERNAL;
    snprintf(me.message, sizeof me.message, "%s", e->msg[0] ? e->msg : prt_rc_name(e->rc));
    if (prt_proto_encode_error(buf, &me, NULL) == PRT_OK) send_answer(push, t->generation, buf);
}

/* Traces the tile of a tile job (trace or reference): one primary ray per pixel, on the
 * scene's ray caster (built here if need be), into *out (malloc'd; the caller frees it).
 * Returns PRT_OK, or fills *e and returns its code with *out NULL. */
static prt_rc_t trace_pixels(scene_t *s, const prt_msg_job_t *j, prt_trace_pixel_t **out,
                             prt_err_t *e)
{
    prt_trace_pixel_t *pixels = NULL;
    prt_rc_t rc;
    uint64_t n = (uint64_t)j->tile.w * j->tile.h;
    *out = NULL;
    if (n > JOBLOOP_MAX_TILE_PIXELS)
        return prt_err_set(e, PRT_ERR_UNSUPPORTED, "job %llu: a tile of %llu pixels is above "
                           "this worker's %d", (unsigned long long)j->job_id,
                           (unsigned long long)n, JOBLOOP_MAX_TILE_PIXELS);
    /* The kernel casts the eye to float: beyond float range the rays would start nowhere. */
    for (int i = 0; i < 3; i++)
        if (!(fabs(j->camera.eye[i]) <= FLT_MAX))
            return prt_err_set(e, PRT_ERR_ARG, "job %llu: the camera's eye is beyond float range",
                               (unsigned long long)j->job_id);
    if ((rc = scene_build_accel(s, e)) != PRT_OK) return rc;
    pixels = malloc((size_t)n * sizeof *pixels);
    if (!pixels)
        return prt_err_set(e, PRT_ERR_NOMEM, "out of memory for a tile of %llu pixels",
                           (unsigned long long)n);
    prt_tile_t tile = {j->tile.x0, j->tile.y0, j->tile.w, j->tile.h};
    if ((rc = prt_trace_tile(&j->camera, s->accel, &tile, pixels, e)) != PRT_OK) {
        free(pixels);
        return rc;
    }
    *out = pixels;
    return PRT_OK;
}

/* Runs a trace job: one primary ray per pixel of the tile, on the scene's ray caster.
 * Sends its RESULT, or fills *e and returns its code. */
static prt_rc_t run_trace(zsock_t *push, prt_buf_t *buf, const task_t *t, prt_err_t *e)
{
    scene_t *s = t->scene;
    const prt_msg_job_t *j = &t->job;
    prt_trace_pixel_t *pixels = NULL;
    uint64_t n = (uint64_t)j->tile.w * j->tile.h;
    prt_rc_t rc = trace_pixels(s, j, &pixels, e);
    if (rc != PRT_OK) goto done;
    prt_msg_result_t r = {0};
    r.job_id = j->job_id;
    r.kind = PRT_JOB_TRACE_TILE;
    memcpy(r.scene_hash, s->hash, sizeof r.scene_hash);
    r.rays = n;
    r.part_count = 1;
    r.parts[0] = (const uint8_t *)pixels;
    r.part_len[0] = n * sizeof *pixels;
    if ((rc = prt_proto_encode_result(buf, &r, e)) != PRT_OK) goto done;
    send_answer(push, t->generation, buf);
done:
    free(pixels);
    return rc;
}

/* Runs a reference job: the tile's primary rays (as a trace job), then the reference kernel
 * on them with the job's environment map, on all the worker's threads (one reference job at
 * a time). Sends its RESULT, or fills *e and returns its code. */
static prt_rc_t run_reference(jobloop_t *self, zsock_t *push, prt_buf_t *buf, const task_t *t,
                              prt_err_t *e)
{
    scene_t *s = t->scene;
    env_t *v = t->env;
    const prt_msg_job_t *j = &t->job;
    prt_trace_pixel_t *pixels = NULL;
    float *out = NULL;
    prt_rc_t rc;
    if (!v) {
        rc = prt_err_set(e, PRT_ERR_ARG, "job %llu names an unknown environment map (this "
                         "worker has no ENVMAP of that hash)", (unsigned long long)j->job_id);
        goto done;
    }
    if ((rc = trace_pixels(s, j, &pixels, e)) != PRT_OK) goto done;
    if ((rc = env_build_sampler(v, e)) != PRT_OK) goto done;
    size_t n = (size_t)j->tile.w * j->tile.h;
    out = malloc(n * PRT_PROTO_REFERENCE_PIXEL_SIZE);
    if (!out) {
        rc = prt_err_set(e, PRT_ERR_NOMEM, "out of memory for a tile of %zu pixels", n);
        goto done;
    }
    prt_reference_params_t params = {.spp = j->spp, .shininess = j->shininess,
                                     .eps = s->msg.eps, .seed = j->seed,
                                     .width = j->camera.width,
                                     .sampler = (prt_reference_sampler_t)j->sampler};
    prt_tile_t tile = {j->tile.x0, j->tile.y0, j->tile.w, j->tile.h};
    pthread_mutex_lock(&self->reference_lock);
    pthread_mutex_lock(&self->lock);
    bool stopping = self->stop;
    pthread_mutex_unlock(&self->lock);
    if (stopping) { /* the loop is being destroyed: nobody will read the answer */
        pthread_mutex_unlock(&self->reference_lock);
        rc = prt_err_set(e, PRT_ERR_INTERNAL, "job %llu: the worker is stopping",
                         (unsigned long long)j->job_id);
        goto done;
    }
    rc = prt_reference_tile(s->mesh, s->accel, v->map, v->sampler, &params, &tile, pixels,
                            self->thread_count, out, e);
    pthread_mutex_unlock(&self->reference_lock);
    if (rc != PRT_OK) goto done;
    /* The kernel counts no rays: report its bound, 3 spp shadow rays a pixel that hit. */
    uint64_t hits = 0;
    for (size_t i = 0; i < n; i++) hits += pixels[i].triangle != PRT_NO_HIT;
    prt_msg_result_t r = {0};
    r.job_id = j->job_id;
    r.kind = PRT_JOB_REFERENCE_TILE;
    memcpy(r.scene_hash, s->hash, sizeof r.scene_hash);
    r.rays = 3 * (uint64_t)j->spp * hits;
    r.part_count = 1;
    r.parts[0] = (const uint8_t *)out;
    r.part_len[0] = (uint64_t)n * PRT_PROTO_REFERENCE_PIXEL_SIZE;
    if ((rc = prt_proto_encode_result(buf, &r, e)) != PRT_OK) goto done;
    send_answer(push, t->generation, buf);
done:
    free(pixels);
    free(out);
    return rc;
}

/* The vertices an OCCLUSION_LIST job lists (little-endian in its frame) into list, each
 * checked against the scene's V. Returns PRT_OK or PRT_ERR_ARG with *e set. */
static prt_rc_t job_list(const prt_msg_job_t *j, size_t V, uint32_t *list, uint32_t scene_V,
                         prt_err_t *e)
{
    for (size_t i = 0; i < V; i++) {
        const uint8_t *p = j->vertices + 4 * i;
        list[i] = (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 |
                  (uint32_t)p[3] << 24;
        if (list[i] >= scene_V)
            return prt_err_set(e, PRT_ERR_ARG, "job %llu lists vertex %u, outside the scene's "
                               "%u vertices", (unsigned long long)j->job_id, list[i], scene_V);
    }
    return PRT_OK;
}

/* Runs a vertex job: an OCCLUSION job casts the range's rays (prt_occlusion_bake) and
 * projects the bits, an OCCLUSION_LIST job likewise for the vertices it lists; a COEFFS job
 * projects the bits it carries. Sends its RESULT, or fills *e and returns its code. */
static prt_rc_t run_vertices(zsock_t *push, prt_buf_t *buf, const task_t *t, prt_err_t *e)
{
    scene_t *s = t->scene;
    const prt_msg_job_t *j = &t->job;
    uint64_t *bits = NULL;
    float *coeffs = NULL;
    uint32_t *list = NULL;
    uint64_t rays = 0;
    prt_rc_t rc;
    if (j->vertex_end > s->msg.vertex_count) {
        rc = prt_err_set(e, PRT_ERR_ARG, "job range %llu..%llu is outside the scene's %u vertices",
                         (unsigned long long)j->vertex_begin, (unsigned long long)j->vertex_end,
                         s->msg.vertex_count);
        goto done;
    }
    if ((rc = scene_build(s, e)) != PRT_OK) goto done;
    size_t V = (size_t)(j->vertex_end - j->vertex_begin);
    if (j->kind == PRT_JOB_COEFFS && j->bits_len != (uint64_t)V * s->stride * 8) {
        rc = prt_err_set(e, PRT_ERR_ARG, "job %llu carries %llu bytes of bits, the scene's %zu "
                         "directions need %zu", (unsigned long long)j->job_id,
                         (unsigned long long)j->bits_len, (size_t)s->msg.dir_count,
                         V * s->stride * 8);
        goto done;
    }
    bits = malloc(V * s->stride * sizeof *bits);
    coeffs = malloc(V * s->coeff_count * sizeof *coeffs);
    bool listed = j->kind == PRT_JOB_OCCLUSION_LIST;
    if (listed) list = malloc(V * sizeof *list);
    if (!bits || !coeffs || (listed && !list)) {
        rc = prt_err_set(e, PRT_ERR_NOMEM, "out of memory for %zu vertices", V);
        goto done;
    }
    if (j->kind == PRT_JOB_COEFFS) {
        memcpy(bits, j->bits, V * s->stride * sizeof *bits); /* aligned, little-endian words */
    } else {
        memset(bits, 0, V * s->stride * sizeof *bits);
        prt_occlusion_job_t oj;
        prt_occlusion_job_init(&oj, s->mesh, s->accel, s->msg.dirs, s->msg.dir_count);
        oj.eps = s->msg.eps;
        oj.v0 = listed ? 0 : (size_t)j->vertex_begin;
        oj.v1 = listed ? V : (size_t)j->vertex_end;
        oj.threads = 1;
        if (listed && (rc = job_list(j, V, list, s->msg.vertex_count, e)) != PRT_OK) goto done;
        oj.vertices = list;
        if ((rc = prt_occlusion_bake(&oj, bits, &rays, e)) != PRT_OK) goto done;
    }
    rc = prt_coeffs_from_bits(s->coeffs, bits, s->stride, V, PRT_SIMD_AUTO, coeffs, e);
    if (rc) goto done;
    prt_msg_result_t r = {0};
    r.job_id = j->job_id;
    r.kind = j->kind;
    memcpy(r.scene_hash, s->hash, sizeof r.scene_hash);
    r.rays = rays;
    unsigned k = 0;
    if (j->kind != PRT_JOB_COEFFS) {
        r.parts[k] = (const uint8_t *)bits;
        r.part_len[k++] = V * s->stride * sizeof *bits;
    }
    r.parts[k] = (const uint8_t *)coeffs;
    r.part_len[k++] = V * s->coeff_count * sizeof *coeffs;
    r.part_count = (uint16_t)k;
    if ((rc = prt_proto_encode_result(buf, &r, e)) != PRT_OK) goto done;
    send_answer(push, t->generation, buf);
done:
    free(bits);
    free(coeffs);
    free(list);
    return rc;
}

/* Runs one task and sends its answer. */
static void run_task(jobloop_t *self, zsock_t *push, prt_buf_t *buf, const task_t *t)
{
    prt_err_t e = {0};
    scene_t *s = t->scene;
    if (self->job_delay_ms > 0) sleep_ms(self->job_delay_ms);
    if (!s) {
        prt_err_set(&e, PRT_ERR_ARG, "job %llu names a scene this worker does not have",
                    (unsigned long long)t->job.job_id);
        goto fail;
    }
    if (self->simulate) {
        if (simulate_result(&s->msg, s->hash, &t->job, buf, &e) != PRT_OK) goto fail;
        send_answer(push, t->generation, buf);
        return;
    }
    if (t->job.kind == PRT_JOB_TRACE_TILE) {
        if (run_trace(push, buf, t, &e) != PRT_OK) goto fail;
        return;
    }
    if (t->job.kind == PRT_JOB_REFERENCE_TILE) {
        if (run_reference(self, push, buf, t, &e) != PRT_OK) goto fail;
        return;
    }
    if (t->job.kind != PRT_JOB_OCCLUSION && t->job.kind != PRT_JOB_COEFFS &&
        t->job.kind != PRT_JOB_OCCLUSION_LIST) {
        prt_err_set(&e, PRT_ERR_UNSUPPORTED, "job kind %s is not handled by this worker",
                    prt_proto_job_kind_name(t->job.kind));
        goto fail;
    }
    if (run_vertices(push, buf, t, &e) == PRT_OK) return;
fail:
    send_error(push, buf, t, &e);
}

static void *thread_main(void *arg)
{
    jobloop_t *self = arg;
    prt_buf_t buf = {0};
    zsock_t *push = zsock_new_push(NULL);
    if (push) {
        zsock_set_linger(push, 0);
        zsock_set_sndhwm(push, 0);
        if (zsock_connect(push, "%s", self->results) != 0) zsock_destroy(&push);
    }
    for (;;) {
        pthread_mutex_lock(&self->lock);
        while (!self->stop && !self->head) pthread_cond_wait(&self->wake, &self->lock);
        if (self->stop) {
            pthread_mutex_unlock(&self->lock);
            break;
        }
        task_t *t = self->head;
        self->head = t->next;
        if (!self->head) self->tail = NULL;
        pthread_mutex_unlock(&self->lock);
        if (push) run_task(self, push, &buf, t);
        pthread_mutex_lock(&self->lock);
        scene_unref(t->scene);
        env_unref(t->env);
        pthread_mutex_unlock(&self->lock);
        free(t->extra);
        free(t);
    }
    zsock_destroy(&push);
    prt_buf_free(&buf);
    return NULL;
}

jobloop_t *jobloop_new(int threads, const char *results, int job_delay_ms, prt_err_t *err)
{
    jobloop_t *self = calloc(1, sizeof *self);
    if (!self || threads < 1 || threads > PRT_PROTO_MAX_THREADS) {
        free(self);
        prt_err_set(err, self ? PRT_ERR_ARG : PRT_ERR_NOMEM, "cannot start %d compute threads", threads);
        return NULL;
    }
    pthread_mutex_init(&self->lock, NULL);
    pthread_cond_init(&self->wake, NULL);
    pthread_mutex_init(&self->reference_lock, NULL);
    snprintf(self->results, sizeof self->results, "%s", results);
    self->job_delay_ms = job_delay_ms;
    self->threads = calloc((size_t)threads, sizeof *self->threads);
    if (!self->threads) {
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        goto fail;
    }
    for (int i = 0; i < threads; i++) {
        if (pthread_create(&self->threads[i], NULL, thread_main, self) != 0) {
            prt_err_set(err, PRT_ERR_INTERNAL, "cannot start compute thread %d", i + 1);
            goto fail;
        }
        self->thread_count++;
    }
    return self;
fail:
    jobloop_destroy(&self);
    return NULL;
}

void jobloop_simulate(jobloop_t *self)
{
    pthread_mutex_lock(&self->lock);
    self->simulate = true;
    pthread_mutex_unlock(&self->lock);
}

void jobloop_drop(jobloop_t *self)
{
    pthread_mutex_lock(&self->lock);
    task_t *t = self->head;
    self->head = self->tail = NULL;
    while (t) {
        task_t *next = t->next;
        scene_unref(t->scene);
        env_unref(t->env);
        free(t->extra);
        free(t);
        t = next;
    }
    pthread_mutex_unlock(&self->lock);
}

void jobloop_destroy(jobloop_t **self_p)
{
    if (!self_p || !*self_p) return;
    jobloop_t *self = *self_p;
    jobloop_drop(self);
    pthread_mutex_lock(&self->lock);
    self->stop = true;
    pthread_cond_broadcast(&self->wake);
    pthread_mutex_unlock(&self->lock);
    for (int i = 0; i < self->thread_count; i++) pthread_join(self->threads[i], NULL);
    free(self->threads);
    pthread_mutex_lock(&self->lock);
    scene_unref(self->current);
    self->current = NULL;
    env_unref(self->current_env);
    self->current_env = NULL;
    pthread_mutex_unlock(&self->lock);
    pthread_mutex_destroy(&self->lock);
    pthread_cond_destroy(&self->wake);
    pthread_mutex_destroy(&self->reference_lock);
    free(self);
    *self_p = NULL;
}

prt_rc_t jobloop_scene(jobloop_t *self, prt_msg_scene_t *scene)
{
    pthread_mutex_lock(&self->lock);
    bool same = self->current && !memcmp(self->current->hash, scene->scene_hash, PRT_PROTO_HASH_SIZE);
    pthread_mutex_unlock(&self->lock);
    if (same) return PRT_OK;
    scene_t *s = calloc(1, sizeof *s);
    if (!s) return PRT_ERR_NOMEM;
    pthread_mutex_init(&s->lock, NULL);
    memcpy(s->hash, scene->scene_hash, sizeof s->hash);
    s->msg = *scene;
    scene->positions = NULL;
    scene->normals = NULL;
    scene->triangles = NULL;
    scene->dirs = NULL;
    scene->weights = NULL;
    s->refs = 1;
    pthread_mutex_lock(&self->lock);
    scene_unref(self->current);
    self->current = s;
    pthread_mutex_unlock(&self->lock);
    return PRT_OK;
}

prt_rc_t jobloop_envmap(jobloop_t *self, prt_msg_envmap_t *envmap, prt_err_t *err)
{
    pthread_mutex_lock(&self->lock);
    bool same = self->current_env &&
                !memcmp(self->current_env->hash, envmap->env_hash, PRT_PROTO_HASH_SIZE);
    pthread_mutex_unlock(&self->lock);
    if (same) return PRT_OK;
    env_t *v = calloc(1, sizeof *v);
    if (!v) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for an environment map");
    /* The map takes the pixels (success or not). */
    prt_image_t img = {.width = (int)envmap->width, .height = (int)envmap->height,
                       .channels = 3, .pixels = envmap->pixels};
    envmap->pixels = NULL;
    v->map = prt_envmap_from_image(&img, (prt_env_mapping_t)envmap->mapping);
    if (!v->map) {
        free(v);
        return prt_err_set(err, PRT_ERR_NOMEM, "cannot make a %ux%u %s environment map (out of "
                           "memory)", envmap->width, envmap->height,
                           prt_envmap_mapping_name((prt_env_mapping_t)envmap->mapping));
    }
    prt_envmap_set_rotation(v->map, envmap->ypr_deg[0], envmap->ypr_deg[1], envmap->ypr_deg[2]);
    pthread_mutex_init(&v->lock, NULL);
    memcpy(v->hash, envmap->env_hash, sizeof v->hash);
    v->refs = 1;
    pthread_mutex_lock(&self->lock);
    env_unref(self->current_env);
    self->current_env = v;
    pthread_mutex_unlock(&self->lock);
    return PRT_OK;
}

prt_rc_t jobloop_job(jobloop_t *self, const prt_msg_job_t *job, uint64_t generation)
{
    task_t *t = calloc(1, sizeof *t);
    if (!t) return PRT_ERR_NOMEM;
    t->job = *job;
    /* The frame the bits or vertices point into is the caller's: keep a copy. */
    const uint8_t *extra = job->bits_len ? job->bits : job->vertices;
    size_t extra_len = (size_t)(job->bits_len ? job->bits_len : job->vertices_len);
    if (extra_len) {
        if (!(t->extra = malloc(extra_len))) {
            free(t);
            return PRT_ERR_NOMEM;
        }
        memcpy(t->extra, extra, extra_len);
        if (job->bits_len) t->job.bits = t->extra;
        else t->job.vertices = t->extra;
    }
    t->generation = generation;
    pthread_mutex_lock(&self->lock);
    if (self->current && !memcmp(self->current->hash, job->scene_hash, PRT_PROTO_HASH_SIZE)) {
        t->scene = self->current;
        t->scene->refs++;
    }
    if (job->kind == PRT_JOB_REFERENCE_TILE && self->current_env &&
        !memcmp(self->current_env->hash, job->env_hash, PRT_PROTO_HASH_SIZE)) {
        t->env = self->current_env;
        t->env->refs++;
    }
    if (self->tail) self->tail->next = t;
    else self->head = t;
    self->tail = t;
    pthread_cond_signal(&self->wake);
    pthread_mutex_unlock(&self->lock);
    return PRT_OK;
}
