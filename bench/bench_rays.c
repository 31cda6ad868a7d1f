/* bench_rays.c: ray-casting figures of each backend on a mesh, against the bare Embree loop.
 *
 *   bench-rays --mesh FILE [--directions 1000] [--threads T] [--accel all|embree|grid|brute]
 *              [--sample-vertices 300] [--repeat 3] [--image 512]
 *
 * One line per backend, key=value:
 *   accel=NAME vertices= triangles= build_ms= occlusion_rays= occlusion_mrays_per_s=
 *   primary_mrays_per_s= visible_fraction= agree_vs_embree= ...
 * Occlusion is the kernel of occlusion.h over the Fibonacci direction set (eps the default,
 * 1e-4 of the box diagonal). embree and grid bake every vertex; brute, far too slow for that,
 * bakes a fixed sample of vertices (sample_vertices=K: K distinct vertices drawn by
 * prt_rng seeded with 20240611, the same on every run and machine). agree_vs_embree is the
 * fraction of cast rays whose bit equals Embree's, over the vertices the line baked
 * (agree_vertices=all or sample). Primary rays: an auto-framed image (--image pixels wide,
 * 3/4 as high; brute uses an eighth of that) traced in 32x32 tiles over the threads.
 * Timed figures are the best of --repeat runs (the machine may be shared).
 *
 * Then the bare Embree loop, the same rays over the same threads written against the Embree
 * API directly (its own device and a scene built as the backend builds its own; rtcOccluded1,
 * and packets of 8 and 16 rays from one vertex): accel=embree-bare best=VARIANT occlusion_mrays_per_s= ... with the backend's
 * ratio to it (embree_vs_bare=) and whether its bits equal the backend's.
 *
 * Last line: bake_seconds= the whole occlusion bake of the mesh with the default backend,
 * mesh load (with normals), direction set, accel build and every vertex's bits included. */
#include "accel.h"
#include "camera.h"
#include "mesh.h"
#include "occlusion.h"
#include "rng.h"
#include "sampling.h"
#include "trace.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#ifdef HAVE_EMBREE
#include <embree3/rtcore.h>
#endif

#define SAMPLE_SEED 20240611u

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

typedef struct options {
    const char *mesh;     /* mesh file */
    size_t directions;    /* size of the Fibonacci direction set */
    int threads;          /* threads for every figure */
    const char *accel;    /* all, or one backend name */
    size_t sample;        /* vertices of the fixed sample */
    int repeat;           /* timed runs; the best is kept */
    uint32_t image;       /* primary-ray image width */
} options_t;

static void usage(void)
{
    fprintf(stderr, "usage: bench-rays --mesh FILE [--directions 1000] [--threads T] "
                    "[--accel all|embree|grid|brute] [--sample-vertices 300] [--repeat 3] [--image 512]\n");
}

/* ---- fixed vertex sample: a probe mesh holding copies of the sampled vertices ---- */

typedef struct probe {
    prt_mesh_t mesh; /* vertex_count = sample size; positions, normals copied; bounds of the full mesh */
    size_t *index;   /* original index of each sampled vertex */
} probe_t;

static int probe_make(const prt_mesh_t *m, size_t k, probe_t *p)
{
    memset(p, 0, sizeof *p);
    if (k > m->vertex_count)
        k = m->vertex_count;
    p->index = malloc(k * sizeof *p->index);
    p->mesh.positions = malloc(3 * k * sizeof(float));
    p->mesh.normals = malloc(3 * k * sizeof(float));
    uint8_t *taken = calloc(m->vertex_count, 1);
    if (!p->index || !p->mesh.positions || !p->mesh.normals || !taken) {
        free(taken);
        return -1;
    }
    prt_rng_t rng;
    prt_rng_seed(&rng, SAMPLE_SEED);
    for (size_t i = 0; i < k;) {
        size_t v = (size_t)(prt_rng_uniform(&rng) * (double)m->vertex_count);
        if (taken[v])
            continue;
        taken[v] = 1;
        p->index[i] = v;
        memcpy(p->mesh.positions + 3 * i, m->positions + 3 * v, 3 * sizeof(float));
        memcpy(p->mesh.normals + 3 * i, m->normals + 3 * v, 3 * sizeof(float));
        i++;
    }
    free(taken);
    p->mesh.vertex_count = k;
    memcpy(p->mesh.bounds_min, m->bounds_min, sizeof m->bounds_min);
    memcpy(p->mesh.bounds_max, m->bounds_max, sizeof m->bounds_max);
    return 0;
}

static void probe_free(probe_t *p)
{
    free(p->index);
    free(p->mesh.positions);
    free(p->mesh.normals);
}

/* ---- primary rays over tiles ---- */

typedef struct primary_ctx {
    const prt_camera_t *cam;  /* the auto-framed camera */
    const prt_accel_t *accel; /* backend */
    atomic_uint next;         /* next tile */
    uint32_t tiles_x;         /* tiles per row */
    uint32_t tiles;           /* tiles in all */
    atomic_ulong hits;        /* pixels that hit */
} primary_ctx_t;

static void *primary_worker(void *arg)
{
    primary_ctx_t *c = arg;
    prt_trace_pixel_t buf[32 * 32];
    unsigned long hits = 0;
    for (;;) {
        uint32_t t = atomic_fetch_add(&c->next, 1);
        if (t >= c->tiles)
            break;
        prt_tile_t tile = {(t % c->tiles_x) * 32, (t / c->tiles_x) * 32, 32, 32};
        if (tile.x0 + tile.w > c->cam->width) tile.w = c->cam->width - tile.x0;
        if (tile.y0 + tile.h > c->cam->height) tile.h = c->cam->height - tile.y0;
        if (prt_trace_tile(c->cam, c->accel, &tile, buf, NULL) != PRT_OK)
            continue;
        for (uint32_t i = 0; i < tile.w * tile.h; i++)
            hits += buf[i].triangle != PRT_NO_HIT;
    }
    atomic_fetch_add(&c->hits, hits);
    return NULL;
}

static void run_threads(int threads, void *(*fn)(void *), void *arg)
{
    pthread_t tid[64];
    int n = 0;
    for (int i = 1; i < threads && i < 64; i++)
        if (pthread_create(&tid[n], NULL, fn, arg) == 0)
            n++;
    fn(arg);
    for (int i = 0; i < n; i++)
        pthread_join(tid[i], NULL);
}

/* Rays per second of an image traced with accel, best of repeat. */
static double primary_rate(const prt_accel_t *accel, const prt_mesh_t *mesh, uint32_t width,
                           int threads, int repeat)
{
    prt_camera_t cam;
    uint32_t height = width * 3 / 4 ? width * 3 / 4 : 1;
    if (prt_camera_auto(mesh->bounds_min, mesh->bounds_max, 40.0, width, height, NULL, NULL, &cam, NULL) != PRT_OK)
        return 0;
    double best = 0;
    for (int r = 0; r < repeat; r++) {
        primary_ctx_t c = {.cam = &cam, .accel = accel};
        c.tiles_x = (width + 31) / 32;
        c.tiles = c.tiles_x * ((height + 31) / 32);
        atomic_init(&c.next, 0);
        atomic_init(&c.hits, 0);
        double t0 = now_s();
        run_threads(threads, primary_worker, &c);
        double rate = (double)width * height / (now_s() - t0);
        if (rate > best)
            best = rate;
    }
    return best;
}

/* ---- the bare Embree loop ---- */

#ifdef HAVE_EMBREE
typedef struct bare_ctx {
    RTCScene scene;           /* the bare loop's own scene */
    const prt_mesh_t *mesh;   /* vertices (positions, normals) */
    const float *dirs;        /* float directions */
    size_t count;             /* number of directions */
    float eps;                /* ray offset */
    int variant;              /* 1, 8, 16 */
    uint64_t *bits;           /* output rows, stride words */
    size_t stride;            /* words per row */
    atomic_size_t next;       /* next vertex */
    atomic_ulong rays;        /* rays cast */
} bare_ctx_t;

static void *bare_worker(void *arg)
{
    bare_ctx_t *c = arg;
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    unsigned long rays = 0;
    struct RTCRay16 r16;
    struct RTCRay8 r8;
    unsigned lane_dir[16];
    _Alignas(64) int valid[16]; /* Embree loads the mask as one aligned vector */
    for (;;) {
        size_t a = atomic_fetch_add(&c->next, 32);
        if (a >= c->mesh->vertex_count)
            break;
        size_t b = a + 32 < c->mesh->vertex_count ? a + 32 : c->mesh->vertex_count;
        for (size_t v = a; v < b; v++) {
            const float *p = c->mesh->positions + 3 * v, *n = c->mesh->normals + 3 * v;
            float o[3] = {p[0] + c->eps * n[0], p[1] + c->eps * n[1], p[2] + c->eps * n[2]};
            uint64_t *row = c->bits + v * c->stride;
            memset(row, 0, c->stride * sizeof *row);
            if (c->variant == 1) {
                for (size_t j = 0; j < c->count; j++) {
                    const float *w = c->dirs + 3 * j;
                    if (!(w[0] * n[0] + w[1] * n[1] + w[2] * n[2] > 0.0f))
                        continue;
                    struct RTCRay ray = {o[0], o[1], o[2], 0.0f, w[0], w[1], w[2], 0.0f, INFINITY, UINT32_MAX, 0, 0};
                    rtcOccluded1(c->scene, &ctx, &ray);
                    rays++;
                    if (!(ray.tfar < 0.0f))
                        row[j >> 6] |= (uint64_t)1 << (j & 63);
                }
                continue;
            }
            const int W = c->variant;
            for (int i = 0; i < W; i++) {
                if (W == 16) {
                    r16.org_x[i] = o[0]; r16.org_y[i] = o[1]; r16.org_z[i] = o[2];
                    r16.tnear[i] = 0.0f; r16.time[i] = 0.0f; r16.mask[i] = UINT32_MAX;
                    r16.id[i] = (unsigned)i; r16.flags[i] = 0;
                } else {
                    r8.org_x[i] = o[0]; r8.org_y[i] = o[1]; r8.org_z[i] = o[2];
                    r8.tnear[i] = 0.0f; r8.time[i] = 0.0f; r8.mask[i] = UINT32_MAX;
                    r8.id[i] = (unsigned)i; r8.flags[i] = 0;
                }
            }
            int m = 0;
            for (size_t j = 0; j <= c->count; j++) {
                int flush = j == c->count;
                if (!flush) {
                    const float *w = c->dirs + 3 * j;
                    if (!(w[0] * n[0] + w[1] * n[1] + w[2] * n[2] > 0.0f))
                        continue;
                    if (W == 16) {
                        r16.dir_x[m] = w[0]; r16.dir_y[m] = w[1]; r16.dir_z[m] = w[2]; r16.tfar[m] = INFINITY;
                    } else {
                        r8.dir_x[m] = w[0]; r8.dir_y[m] = w[1]; r8.dir_z[m] = w[2]; r8.tfar[m] = INFINITY;
                    }
                    lane_dir[m++] = (unsigned)j;
                    flush = m == W;
                }
                if (flush && m > 0) {
                    for (int i = 0; i < W; i++)
                        valid[i] = i < m ? -1 : 0;
                    if (W == 16)
                        rtcOccluded16(valid, c->scene, &ctx, &r16);
                    else
                        rtcOccluded8(valid, c->scene, &ctx, &r8);
                    for (int i = 0; i < m; i++) {
                        float tf = W == 16 ? r16.tfar[i] : r8.tfar[i];
                        if (!(tf < 0.0f))
                            row[lane_dir[i] >> 6] |= (uint64_t)1 << (lane_dir[i] & 63);
                    }
                    rays += (unsigned long)m;
                    m = 0;
                }
            }
        }
    }
    atomic_fetch_add(&c->rays, rays);
    return NULL;
}
#endif

/* ---- one backend's figures ---- */

typedef struct figures {
    double build_ms;          /* accel build, best of repeat */
    uint64_t rays;            /* occlusion rays cast */
    double mrays;             /* occlusion Mrays/s, best of repeat */
    double primary;           /* primary Mrays/s */
    double visible;           /* visible fraction of cast rays */
    uint64_t *bits;           /* occlusion rows of the baked vertices */
} figures_t;

static double visible_fraction(const uint64_t *bits, size_t rows, size_t stride, uint64_t rays)
{
    uint64_t ones = 0;
    for (size_t k = 0; k < rows * stride; k++)
        ones += (uint64_t)__builtin_popcountll(bits[k]);
    return rays ? (double)ones / (double)rays : 0.0;
}

/* Fraction of cast rays (directions above the tangent plane of each vertex) with equal bits. */
static double agreement(const uint64_t *a, const uint64_t *b, size_t rows, size_t stride, uint64_t rays)
{
    uint64_t diff = 0;
    for (size_t k = 0; k < rows * stride; k++)
        diff += (uint64_t)__builtin_popcountll(a[k] ^ b[k]);
    return rays ? 1.0 - (double)diff / (double)rays : 1.0;
}

/* One timed bake of verts with accel; returns Mrays/s (0 on failure). */
static double bake_rate(const prt_accel_t *accel, const prt_mesh_t *mesh, const prt_mesh_t *verts,
                        const float *dirs, size_t count, int threads, uint64_t *bits)
{
    prt_occlusion_job_t job;
    uint64_t rays = 0;
    prt_occlusion_job_init(&job, verts, accel, NULL, count);
    job.dirs_f = dirs;
    job.eps = prt_occlusion_default_eps(mesh);
    job.threads = threads;
    double t0 = now_s();
    if (prt_occlusion_bake(&job, bits, &rays, NULL) != PRT_OK)
        return 0;
    return 1e-6 * (double)rays / (now_s() - t0);
}

static int run_backend(prt_accel_kind_t kind, const prt_mesh_t *mesh, const prt_mesh_t *verts,
                       const float *dirs, size_t count, const options_t *o, figures_t *f,
                       prt_accel_t **keep)
{
    prt_err_t err = {0};
    prt_accel_t *accel = NULL;
    memset(f, 0, sizeof *f);
    f->build_ms = INFINITY;
    int builds = kind == PRT_ACCEL_BRUTE ? 1 : o->repeat;
    for (int r = 0; r < builds; r++) {
        prt_accel_destroy(&accel);
        double t0 = now_s();
        if (prt_accel_new(kind, mesh, &accel, &err) != PRT_OK) {
            fprintf(stderr, "bench-rays: %s: %s\n", prt_accel_kind_name(kind), err.msg);
            return -1;
        }
        f->build_ms = fmin(f->build_ms, 1e3 * (now_s() - t0));
    }
    size_t stride = prt_occlusion_stride(count);
    f->bits = malloc(verts->vertex_count * stride * sizeof *f->bits);
    if (!f->bits)
        goto fail;
    prt_occlusion_job_t job;
    prt_occlusion_job_init(&job, verts, accel, NULL, count);
    job.dirs_f = dirs;
    job.eps = prt_occlusion_default_eps(mesh);
    job.threads = o->threads;
    int runs = kind == PRT_ACCEL_BRUTE ? 1 : o->repeat;
    for (int r = 0; r < runs; r++) {
        double t0 = now_s();
        if (prt_occlusion_bake(&job, f->bits, &f->rays, &err) != PRT_OK) {
            fprintf(stderr, "bench-rays: occlusion: %s\n", err.msg);
            goto fail;
        }
        f->mrays = fmax(f->mrays, 1e-6 * (double)f->rays / (now_s() - t0));
    }
    f->visible = visible_fraction(f->bits, verts->vertex_count, stride, f->rays);
    uint32_t width = kind == PRT_ACCEL_BRUTE ? o->image / 8 : o->image;
    f->primary = 1e-6 * primary_rate(accel, mesh, width ? width : 1, o->threads, runs);
    *keep = accel;
    return 0;
fail:
    prt_accel_destroy(&accel);
    return -1;
}

int main(int argc, char **argv)
{
    options_t o = {NULL, 1000, 0, "all", 300, 3, 512};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) { usage(); return 2; }
        if (strcmp(a, "--mesh") == 0) o.mesh = v;
        else if (strcmp(a, "--directions") == 0) o.directions = strtoul(v, NULL, 10);
        else if (strcmp(a, "--threads") == 0) o.threads = atoi(v);
        else if (strcmp(a, "--accel") == 0) o.accel = v;
        else if (strcmp(a, "--sample-vertices") == 0) o.sample = strtoul(v, NULL, 10);
        else if (strcmp(a, "--repeat") == 0) o.repeat = atoi(v);
        else if (strcmp(a, "--image") == 0) o.image = (uint32_t)strtoul(v, NULL, 10);
        else { usage(); return 2; }
        i++;
    }
    if (!o.mesh || o.directions == 0 || o.repeat < 1 || o.sample == 0) { usage(); return 2; }
    if (o.threads <= 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        o.threads = n > 0 ? (int)n : 1;
    }
    int want[3] = {0, 0, 0};
    if (strcmp(o.accel, "all") == 0) {
        want[PRT_ACCEL_EMBREE] = prt_accel_kind_available(PRT_ACCEL_EMBREE);
        want[PRT_ACCEL_GRID] = want[PRT_ACCEL_BRUTE] = 1;
    } else {
        prt_accel_kind_t k;
        prt_err_t err = {0};
        if (prt_accel_kind_parse(o.accel, &k, &err) != PRT_OK) {
            fprintf(stderr, "bench-rays: %s\n", err.msg);
            return 2;
        }
        want[k] = 1;
    }

    int status = 1;
    prt_err_t err = {0};
    prt_mesh_t *mesh = NULL;
    prt_samples_t samples = {0};
    float *dirs = NULL;
    probe_t probe = {0};
    figures_t fig[3] = {{0}};
    prt_accel_t *accels[3] = {NULL, NULL, NULL};
    uint64_t *ref_sample = NULL; /* Embree's bits on the probe vertices */
    if (prt_mesh_load(o.mesh, NULL, &mesh, &err) != PRT_OK ||
        prt_samples_make(PRT_PATTERN_FIBONACCI, o.directions, 0, &samples, &err) != PRT_OK) {
        fprintf(stderr, "bench-rays: %s\n", err.msg);
        goto done;
    }
    size_t count = samples.count, stride = prt_occlusion_stride(count);
    dirs = malloc(3 * count * sizeof *dirs);
    if (!dirs || probe_make(mesh, o.sample, &probe) != 0) {
        fprintf(stderr, "bench-rays: out of memory\n");
        goto done;
    }
    for (size_t k = 0; k < 3 * count; k++)
        dirs[k] = (float)samples.dirs[k];

    /* Embree first: it is the reference of agree_vs_embree. */
    int order[3] = {PRT_ACCEL_EMBREE, PRT_ACCEL_GRID, PRT_ACCEL_BRUTE};
    if (prt_accel_kind_available(PRT_ACCEL_EMBREE) && (want[PRT_ACCEL_GRID] || want[PRT_ACCEL_BRUTE]))
        want[PRT_ACCEL_EMBREE] = want[PRT_ACCEL_EMBREE] ? 1 : 2; /* 2: reference only, not printed */
    double bare_best = 0;
    for (int oi = 0; oi < 3; oi++) {
        int k = order[oi];
        if (!want[k])
            continue;
        const prt_mesh_t *verts = k == PRT_ACCEL_BRUTE ? &probe.mesh : mesh;
        if (run_backend((prt_accel_kind_t)k, mesh, verts, dirs, count, &o, &fig[k], &accels[k]) != 0)
            goto done;
        if (k == PRT_ACCEL_EMBREE) {
            ref_sample = malloc(probe.mesh.vertex_count * stride * sizeof *ref_sample);
            if (!ref_sample)
                goto done;
            for (size_t i = 0; i < probe.mesh.vertex_count; i++)
                memcpy(ref_sample + i * stride, fig[k].bits + probe.index[i] * stride, stride * sizeof *ref_sample);
        }
        if (want[k] == 2)
            continue;
        double agree = NAN;
        const char *over = k == PRT_ACCEL_BRUTE ? "sample" : "all";
        if (fig[PRT_ACCEL_EMBREE].bits) {
            if (k == PRT_ACCEL_BRUTE)
                agree = agreement(fig[k].bits, ref_sample, probe.mesh.vertex_count, stride, fig[k].rays);
            else
                agree = agreement(fig[k].bits, fig[PRT_ACCEL_EMBREE].bits, mesh->vertex_count, stride, fig[k].rays);
        }
        char line[1024];
        int len = snprintf(line, sizeof line, "accel=%s vertices=%zu triangles=%zu threads=%d directions=%zu build_ms=%.1f "
               "occlusion_rays=%llu occlusion_mrays_per_s=%.4g primary_mrays_per_s=%.4g "
               "visible_fraction=%.6f agree_vs_embree=%.7f agree_vertices=%s",
               prt_accel_kind_name((prt_accel_kind_t)k), mesh->vertex_count, mesh->triangle_count,
               o.threads, count, fig[k].build_ms, (unsigned long long)fig[k].rays, fig[k].mrays,
               fig[k].primary, fig[k].visible, agree, over);
        if (k == PRT_ACCEL_BRUTE)
            snprintf(line + len, sizeof line - (size_t)len, " sample_vertices=%zu sample_seed=%u",
                     probe.mesh.vertex_count, SAMPLE_SEED);
        if (k == PRT_ACCEL_GRID && fig[PRT_ACCEL_EMBREE].mrays > 0)
            snprintf(line + len, sizeof line - (size_t)len, " grid_vs_embree=%.3f",
                     fig[k].mrays / fig[PRT_ACCEL_EMBREE].mrays);
        if (k != PRT_ACCEL_EMBREE || !prt_accel_kind_available(PRT_ACCEL_EMBREE)) {
            printf("%s\n", line);
            fflush(stdout);
        }
#ifdef HAVE_EMBREE
        if (k == PRT_ACCEL_EMBREE) {
            /* The bare loop: its own device and scene, the same rays and threads. */
            RTCDevice dev = rtcNewDevice(NULL);
            RTCScene scene = rtcNewScene(dev);
            RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
            float *vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, mesh->vertex_count);
            unsigned *ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, mesh->triangle_count);
            memcpy(vb, mesh->positions, 12 * mesh->vertex_count);
            memcpy(ib, mesh->triangles, 12 * mesh->triangle_count);
            rtcSetGeometryBuildQuality(g, RTC_BUILD_QUALITY_MEDIUM);
            rtcCommitGeometry(g);
            rtcAttachGeometry(scene, g);
            rtcReleaseGeometry(g);
            rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
            rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST); /* as the backend's scene */
            rtcCommitScene(scene);
            uint64_t *bare_bits = malloc(mesh->vertex_count * stride * sizeof *bare_bits);
            const int variants[3] = {1, 8, 16};
            double rate[3] = {0, 0, 0};
            int equal = 1;
            uint64_t *again = malloc(mesh->vertex_count * stride * sizeof *again);
            for (int r = 0; r < o.repeat && bare_bits && again; r++) {
                /* Interleaved with the bare runs, so both see the same machine. */
                fig[k].mrays = fmax(fig[k].mrays, bake_rate(accels[k], mesh, mesh, dirs, count, o.threads, again));
                for (int vi = 0; vi < 3; vi++) {
                    bare_ctx_t c = {.scene = scene, .mesh = mesh, .dirs = dirs, .count = count,
                                    .eps = prt_occlusion_default_eps(mesh), .variant = variants[vi],
                                    .bits = bare_bits, .stride = stride};
                    atomic_init(&c.next, 0);
                    atomic_init(&c.rays, 0);
                    double t0 = now_s();
                    run_threads(o.threads, bare_worker, &c);
                    rate[vi] = fmax(rate[vi], 1e-6 * (double)atomic_load(&c.rays) / (now_s() - t0));
                    equal &= memcmp(bare_bits, fig[k].bits, mesh->vertex_count * stride * sizeof *bare_bits) == 0;
                }
            }
            free(again);
            int best = 0;
            for (int vi = 1; vi < 3; vi++)
                if (rate[vi] > rate[best])
                    best = vi;
            bare_best = rate[best];
            /* The backend's line, its throughput now including the interleaved runs. */
            len = snprintf(line, sizeof line, "accel=embree vertices=%zu triangles=%zu threads=%d directions=%zu build_ms=%.1f "
                           "occlusion_rays=%llu occlusion_mrays_per_s=%.4g primary_mrays_per_s=%.4g "
                           "visible_fraction=%.6f agree_vs_embree=%.7f agree_vertices=all",
                           mesh->vertex_count, mesh->triangle_count, o.threads, count, fig[k].build_ms,
                           (unsigned long long)fig[k].rays, fig[k].mrays, fig[k].primary, fig[k].visible, 1.0);
            if (want[k] == 1) {
                printf("%s\n", line);
                fflush(stdout);
            }
            printf("accel=embree-bare threads=%d best=occluded%d occlusion_mrays_per_s=%.2f "
                   "occluded1_mrays_per_s=%.2f occluded8_mrays_per_s=%.2f occluded16_mrays_per_s=%.2f "
                   "embree_vs_bare=%.3f bits_equal_embree=%d\n",
                   o.threads, variants[best], bare_best, rate[0], rate[1], rate[2],
                   bare_best > 0 ? fig[k].mrays / bare_best : 0.0, equal);
            fflush(stdout);
            free(bare_bits);
            rtcReleaseScene(scene);
            rtcReleaseDevice(dev);
        }
#endif
    }
    (void)bare_best;

    /* The whole bake with the default backend, from the file. */
    {
        double t0 = now_s();
        prt_mesh_t *m2 = NULL;
        prt_accel_t *a2 = NULL;
        prt_samples_t s2 = {0};
        uint64_t *bits = NULL, rays = 0;
        double t_load = 0, t_build = 0;
        prt_rc_t rc = prt_mesh_load(o.mesh, NULL, &m2, &err);
        t_load = now_s();
        if (rc == PRT_OK)
            rc = prt_samples_make(PRT_PATTERN_FIBONACCI, o.directions, 0, &s2, &err);
        if (rc == PRT_OK)
            rc = prt_accel_new(prt_accel_default(), m2, &a2, &err);
        t_build = now_s();
        if (rc == PRT_OK && !(bits = malloc(m2->vertex_count * prt_occlusion_stride(s2.count) * sizeof *bits)))
            rc = prt_err_set(&err, PRT_ERR_NOMEM, "out of memory for the bits");
        if (rc == PRT_OK) {
            prt_occlusion_job_t job;
            prt_occlusion_job_init(&job, m2, a2, s2.dirs, s2.count);
            job.threads = o.threads;
            rc = prt_occlusion_bake(&job, bits, &rays, &err);
        }
        double t1 = now_s();
        if (rc == PRT_OK)
            printf("bake_seconds=%.3f accel=%s threads=%d vertices=%zu rays=%llu load_s=%.3f build_s=%.3f occlusion_s=%.3f\n",
                   t1 - t0, prt_accel_kind_name(prt_accel_default()), o.threads, m2->vertex_count,
                   (unsigned long long)rays, t_load - t0, t_build - t_load, t1 - t_build);
        else
            fprintf(stderr, "bench-rays: bake: %s\n", err.msg);
        free(bits);
        prt_accel_destroy(&a2);
        prt_samples_free(&s2);
        prt_mesh_destroy(&m2);
        if (rc != PRT_OK)
            goto done;
    }
    status = 0;
done:
    for (int k = 0; k < 3; k++) {
        free(fig[k].bits);
        prt_accel_destroy(&accels[k]);
    }
    free(ref_sample);
    probe_free(&probe);
    free(dirs);
    prt_samples_free(&samples);
    prt_mesh_destroy(&mesh);
    return status;
}
