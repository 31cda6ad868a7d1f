/* bench_shade.c: figures of the shade kernel (shade.h).
 *
 *   bench-shade [--mesh FILE] [--size 1024] [--degree 7] [--shininess 20] [--zoom 1.3]
 *               [--threads T] [--repeat 3] [--accel NAME]
 *
 * The mesh is FILE, else $PRT_DATA_DIR/bunny00.off when that exists, else a procedural torus
 * (192 x 96 segments). Its occlusion coefficients (to degree 2L, transfer.h) are seeded
 * random values (the cost of the kernels does not depend on them) and the environment seeded
 * random coefficients; the per-vertex light is prt_relight_vertices' (A(e) built once).
 * The camera frames the mesh (prt_camera_auto, 40 degrees, from +z with a tilt) for a
 * size x size image, then narrows the field of view by the zoom factor (1.3: about 40% of the
 * bunny image's pixels hit), and the image is traced once as one tile.
 * Lines, key=value:
 *   mesh= vertices= triangles= order= coefficients= occlusion_coefficients=
 *   stage=relight_new seconds=
 *   stage=vertex_light threads= seconds= [cpu_seconds=] us_per_vertex= coeff_gb_per_s=
 *       [same_bytes_1t=yes|no]
 *   stage=trace accel= pixels= hits= hit_fraction= seconds=
 *   stage=shade threads= pixels= hits= seconds= [cpu_seconds=] mpixels_per_s= mhits_per_s=
 *       [same_bytes_1t=]
 *   stage=composite pixels= seconds= mpixels_per_s=
 * The vertex-light and shade stages run on 1 thread and, when T > 1, on T threads;
 * cpu_seconds (1-thread runs): the process's CPU time of the fastest run, which other
 * processes on a shared machine do not stretch; same_bytes_1t says whether the T-thread result equals the 1-thread one byte for byte.
 * Timed figures are the best of --repeat runs: the machine may be shared. Nothing here passes
 * or fails. */
#include "accel.h"
#include "camera.h"
#include "mesh.h"
#include "rng.h"
#include "sh.h"
#include "shade.h"
#include "trace.h"
#include "transfer.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* CPU time of the whole process (all threads): on a shared machine the 1-thread figure
 * without the time other processes took. */
static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double best_cpu; /* CPU seconds of the fastest run of the last time_* call */

static void die(const char *what, const prt_err_t *err)
{
    fprintf(stderr, "bench-shade: %s%s%s\n", what, err ? ": " : "", err ? err->msg : "");
    exit(1);
}

static void *xmalloc(size_t n)
{
    void *p = malloc(n);
    if (!p)
        die("out of memory", NULL);
    return p;
}

/* Best of `repeat` runs of prt_relight_vertices; returns seconds. */
static double time_light(const prt_relight_t *rl, const float *c, size_t NK, size_t V,
                         int threads, float *light, int repeat)
{
    double best = INFINITY;
    prt_err_t err = {0};
    for (int k = 0; k < repeat; k++) {
        double t0 = now_s(), c0 = cpu_s();
        if (prt_relight_vertices(rl, c, NK, V, threads, light, &err) != PRT_OK)
            die("vertex light", &err);
        double t = now_s() - t0, c = cpu_s() - c0;
        if (t < best)
            best = t;
        if (k == 0 || c < best_cpu)
            best_cpu = c;
    }
    return best;
}

static double time_shade(const prt_shade_ctx_t *ctx, const prt_mesh_t *mesh, const float *light,
                         const prt_trace_pixel_t *px, int threads, prt_shade_layers_t *lay,
                         int repeat)
{
    double best = INFINITY;
    prt_err_t err = {0};
    for (int k = 0; k < repeat; k++) {
        double t0 = now_s(), c0 = cpu_s();
        if (prt_shade_tile(ctx, mesh, light, px, threads, lay, &err) != PRT_OK)
            die("shade tile", &err);
        double t = now_s() - t0, c = cpu_s() - c0;
        if (t < best)
            best = t;
        if (k == 0 || c < best_cpu)
            best_cpu = c;
    }
    return best;
}

static int layers_equal(const prt_shade_layers_t *a, const prt_shade_layers_t *b)
{
    size_t n = (size_t)a->width * a->height;
    return !memcmp(a->diffuse, b->diffuse, 3 * n * sizeof(float)) &&
           !memcmp(a->specular, b->specular, 3 * n * sizeof(float)) &&
           !memcmp(a->normal, b->normal, 3 * n * sizeof(float)) &&
           !memcmp(a->coverage, b->coverage, n * sizeof(float)) &&
           !memcmp(a->depth, b->depth, n * sizeof(float));
}

int main(int argc, char **argv)
{
    const char *mesh_path = NULL, *accel_name = NULL;
    unsigned size = 1024;
    int L = 7, threads = 1, repeat = 3;
    double shininess = 20, zoom = 1.3;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--mesh") && v) mesh_path = argv[++i];
        else if (!strcmp(a, "--accel") && v) accel_name = argv[++i];
        else if (!strcmp(a, "--size") && v) size = (unsigned)strtoul(argv[++i], NULL, 10);
        else if ((!strcmp(a, "--degree") || !strcmp(a, "--order")) && v) L = atoi(argv[++i]);
        else if (!strcmp(a, "--shininess") && v) shininess = atof(argv[++i]);
        else if (!strcmp(a, "--zoom") && v) zoom = atof(argv[++i]);
        else if (!strcmp(a, "--threads") && v) threads = atoi(argv[++i]);
        else if (!strcmp(a, "--repeat") && v) repeat = atoi(argv[++i]);
        else {
            fprintf(stderr, "usage: bench-shade [--mesh FILE] [--size 1024] [--degree 7] "
                            "[--shininess 20] [--zoom 1.3] [--threads T] [--repeat 3] [--accel NAME]\n");
            return 2;
        }
    }
    if (size < 1 || size > 16384 || L < 0 || L > PRT_MAX_DEGREE || threads < 1 || repeat < 1 ||
        !(zoom >= 0.1 && zoom <= 100))
        die("an option is out of range", NULL);

    prt_err_t err = {0};
    prt_mesh_t *mesh = NULL;
    char data_path[4096];
    const char *dir = getenv("PRT_DATA_DIR");
    if (!mesh_path && dir) {
        snprintf(data_path, sizeof data_path, "%s/bunny00.off", dir);
        if (access(data_path, R_OK) == 0)
            mesh_path = data_path;
    }
    if (mesh_path) {
        if (prt_mesh_load(mesh_path, NULL, &mesh, &err) != PRT_OK)
            die("mesh", &err);
    } else if (prt_mesh_torus(192, 96, 1.0, 0.4, &mesh, &err) != PRT_OK) {
        die("torus", &err);
    }
    size_t V = mesh->vertex_count, N = prt_sh_count(L), NK = prt_sh_count(2 * L);
    printf("mesh=%s vertices=%zu triangles=%zu order=%d coefficients=%zu "
           "occlusion_coefficients=%zu\n",
           mesh_path ? mesh_path : "torus", V, mesh->triangle_count, L, N, NK);

    /* Seeded random occlusion coefficients and environment. */
    prt_rng_t rng;
    prt_rng_seed(&rng, 42);
    float *c = xmalloc(V * NK * sizeof *c);
    double *env = xmalloc(3 * N * sizeof *env);
    float *light = xmalloc(V * 3 * N * sizeof *light), *light_t = NULL;
    for (size_t i = 0; i < V * NK; i++) c[i] = (float)(0.1 * (2 * prt_rng_uniform(&rng) - 1));
    for (size_t i = 0; i < 3 * N; i++) env[i] = 2 * prt_rng_uniform(&rng) - 1;

    double r0 = now_s();
    prt_relight_t *rl = prt_relight_new(L, env, &err);
    if (!rl)
        die("relight", &err);
    printf("stage=relight_new seconds=%.4f\n", now_s() - r0);
    double gb = (double)V * NK * sizeof(float) / 1e9;
    double t1 = time_light(rl, c, NK, V, 1, light, repeat);
    printf("stage=vertex_light threads=1 seconds=%.4f cpu_seconds=%.4f us_per_vertex=%.3f "
           "coeff_gb_per_s=%.2f\n",
           t1, best_cpu, 1e6 * t1 / V, gb / t1);
    if (threads > 1) {
        light_t = xmalloc(V * 3 * N * sizeof *light_t);
        double tt = time_light(rl, c, NK, V, threads, light_t, repeat);
        printf("stage=vertex_light threads=%d seconds=%.4f us_per_vertex=%.3f coeff_gb_per_s=%.2f "
               "same_bytes_1t=%s\n",
               threads, tt, 1e6 * tt / V, gb / tt, !memcmp(light, light_t, V * 3 * N * sizeof *light) ? "yes" : "no");
    }
    prt_relight_destroy(&rl);
    free(c);

    /* Camera and trace. */
    prt_accel_t *accel = NULL;
    if ((accel_name ? prt_accel_new_by_name(accel_name, mesh, &accel, &err)
                    : prt_accel_new(prt_accel_default(), mesh, &accel, &err)) != PRT_OK)
        die("accel", &err);
    prt_camera_t cam;
    const double view[3] = {0.3, 0.4, 1.0};
    if (prt_camera_auto(mesh->bounds_min, mesh->bounds_max, 40, size, size, view, NULL, &cam, &err) != PRT_OK)
        die("camera", &err);
    cam.fov_y_deg = 2 * atan(tan(20 * M_PI / 180) / zoom) * 180 / M_PI;
    size_t pixels = (size_t)size * size, hits = 0;
    prt_trace_pixel_t *px = xmalloc(pixels * sizeof *px);
    prt_tile_t tile = {0, 0, size, size};
    double tr0 = now_s();
    if (prt_trace_tile(&cam, accel, &tile, px, &err) != PRT_OK)
        die("trace", &err);
    double tr = now_s() - tr0;
    for (size_t i = 0; i < pixels; i++) hits += px[i].triangle != PRT_NO_HIT;
    printf("stage=trace accel=%s pixels=%zu hits=%zu hit_fraction=%.4f seconds=%.4f\n",
           accel_name ? accel_name : "default", pixels, hits, (double)hits / pixels, tr);

    /* Shade. */
    prt_shade_ctx_t *ctx = prt_shade_ctx_new(L, shininess, &err);
    if (!ctx)
        die("context", &err);
    prt_shade_layers_t lay, lay_t = {0};
    if (prt_shade_layers_alloc(&lay, size, size, &err) != PRT_OK)
        die("layers", &err);
    double s1 = time_shade(ctx, mesh, light, px, 1, &lay, repeat);
    printf("stage=shade threads=1 pixels=%zu hits=%zu seconds=%.4f cpu_seconds=%.4f "
           "mpixels_per_s=%.2f mhits_per_s=%.3f\n",
           pixels, hits, s1, best_cpu, 1e-6 * pixels / s1, 1e-6 * hits / s1);
    if (threads > 1) {
        if (prt_shade_layers_alloc(&lay_t, size, size, &err) != PRT_OK)
            die("layers", &err);
        double st = time_shade(ctx, mesh, light, px, threads, &lay_t, repeat);
        printf("stage=shade threads=%d pixels=%zu hits=%zu seconds=%.4f mpixels_per_s=%.2f "
               "mhits_per_s=%.3f same_bytes_1t=%s\n",
               threads, pixels, hits, st, 1e-6 * pixels / st, 1e-6 * hits / st,
               layers_equal(&lay, &lay_t) ? "yes" : "no");
    }

    /* Composite against a background. */
    float *rgba = xmalloc(4 * pixels * sizeof *rgba);
    prt_composite_t cp = {0.8f, 0.2f, {0.9f, 0.8f, 0.7f}, {0.1f, 0.1f, 0.1f}};
    double cbest = INFINITY;
    for (int k = 0; k < repeat; k++) {
        double c0 = now_s();
        if (prt_shade_composite(&lay, px, NULL, &cp, rgba, &err) != PRT_OK)
            die("composite", &err);
        double c = now_s() - c0;
        if (c < cbest)
            cbest = c;
    }
    printf("stage=composite pixels=%zu seconds=%.4f mpixels_per_s=%.1f\n", pixels, cbest,
           1e-6 * pixels / cbest);

    free(rgba);
    prt_shade_layers_free(&lay);
    prt_shade_layers_free(&lay_t);
    prt_shade_ctx_destroy(&ctx);
    free(px);
    prt_accel_destroy(&accel);
    free(light);
    free(light_t);
    free(env);
    prt_mesh_destroy(&mesh);
    return 0;
}
