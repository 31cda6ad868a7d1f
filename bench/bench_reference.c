/* bench_reference.c: figures of the reference kernel (reference.h) on a real scene.
 *
 *   bench-reference [--mesh FILE] [--env FILE] [--size 512] [--spp 16,64,256] [--threads 2]
 *                   [--shininess 32] [--accel NAME] [--tile 64]
 *                   [--noise] [--sampler random|sobol|both] [--env-rotate Y,P,R]
 *
 * The mesh is FILE, else $PRT_DATA_DIR/bunny00.off; the map FILE, else
 * $PRT_DATA_DIR/courtyard.exr (lat-long), turned by --env-rotate (as render's). The camera frames the mesh (prt_camera_auto, 40
 * degrees, as bench-shade); the image is traced once, then shaded by prt_reference_tile in
 * tiles of --tile pixels (as a worker gets them), one call a tile with --threads threads.
 * One line per spp, key=value:
 *   spp= seconds= hit_pixels= directions= mdirections_per_s= msamples_per_s=
 * a "sample" being one per strategy and layer (4 spp a hit pixel: env and lobe for each
 * layer; the environment draw is shared by the layers, so 3 spp directions are drawn);
 * directions is an upper bound of the shadow rays (directions below the tangent plane or
 * carrying no light cast none), so mdirections_per_s bounds the shadow-ray rate from above;
 * on the default scene 89% of the directions cast a ray (2,648,184 of 2,971,920 at spp 16,
 * counted once with an instrumented copy of the kernel).
 * Measured (Release, Embree, --threads 2 on a 2-core machine shared with other jobs): spp 16
 * 0.97-2.0 s, spp 64 3.9-6.9 s, spp 256 26-30 s, 1.6-3.1 million directions a second.
 * The last line says whether a size x size image at the largest spp fits in a minute.
 *
 * --noise renders each spp with seeds 1 and 2 for each --sampler (default random; both: the
 * independent numbers, then the Owen-scrambled Sobol nets) and prints instead
 *   sampler= spp= seconds= cpu_seconds= diffuse_noise= specular_noise=
 *   diffuse_noise_x_sqrt_cpu_s=
 * seconds and cpu_seconds (all threads) the means of the two renders, the noise
 * prt_reference_noise's over the hit pixels (what `reference --noise` prints for the same
 * image), and noise x sqrt(cpu seconds) the figure to compare at equal time (Monte Carlo
 * noise falls as 1/sqrt(time); CPU time, as the wall clock of a shared machine varies with the
 * other jobs): lower is better.
 * bench/bench_reference_noise.sh runs it under the three maps. */
#include "accel.h"
#include "camera.h"
#include "envmap.h"
#include "envsample.h"
#include "mesh.h"
#include "occlusion.h"
#include "reference.h"
#include "trace.h"

#include <math.h>
#include <stdbool.h>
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

/* This process's CPU seconds (all threads): less sensitive than the wall clock to other jobs
 * on a shared machine. */
static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void die(const char *what, const prt_err_t *err)
{
    fprintf(stderr, "bench-reference: %s%s%s\n", what, err ? ": " : "", err ? err->msg : "");
    exit(1);
}

static void *xmalloc(size_t n)
{
    void *p = malloc(n);
    if (!p) die("out of memory", NULL);
    return p;
}

/* The scene: mesh, map, sampler, acceleration structure and the traced image. */
typedef struct bench_scene {
    prt_mesh_t *mesh;
    prt_envmap_t *env;
    prt_envsample_t *sampler;
    prt_accel_t *accel;
    prt_trace_pixel_t *px; /* size x size */
    float *coverage;       /* 1 at a hit, 0 at a miss */
    size_t hits;
    int size, threads, tile_px;
    double shininess;
    double rotate[3]; /* --env-rotate */
} bench_scene_t;

/* Renders the whole image with p into out (6 floats a pixel) tile by tile; returns seconds
 * and, in *cpu when not NULL, the CPU seconds. */
static double render_image(const bench_scene_t *b, const prt_reference_params_t *p, float *out,
                           double *cpu)
{
    prt_err_t err = {0};
    size_t tmax = (size_t)b->tile_px * b->tile_px;
    prt_trace_pixel_t *tp = xmalloc(tmax * sizeof *tp);
    float *to = xmalloc(tmax * 6 * sizeof *to);
    const int size = b->size, tile_px = b->tile_px;
    double a = now_s(), c = cpu_s();
    for (int y0 = 0; y0 < size; y0 += tile_px)
        for (int x0 = 0; x0 < size; x0 += tile_px) {
            prt_tile_t t = {(uint32_t)x0, (uint32_t)y0,
                            (uint32_t)(x0 + tile_px <= size ? tile_px : size - x0),
                            (uint32_t)(y0 + tile_px <= size ? tile_px : size - y0)};
            for (uint32_t y = 0; y < t.h; y++)
                memcpy(tp + (size_t)y * t.w, b->px + (size_t)(y0 + y) * size + x0,
                       t.w * sizeof *tp);
            if (prt_reference_tile(b->mesh, b->accel, b->env, b->sampler, p, &t, tp, b->threads,
                                   to, &err) != PRT_OK)
                die("reference", &err);
            for (uint32_t y = 0; y < t.h; y++)
                memcpy(out + 6 * ((size_t)(y0 + y) * size + x0), to + 6 * (size_t)y * t.w,
                       6 * t.w * sizeof *out);
        }
    double sec = now_s() - a;
    if (cpu) *cpu = cpu_s() - c;
    free(tp);
    free(to);
    return sec;
}

/* Loads the scene and traces the image. */
static void scene_load(bench_scene_t *b, const char *mesh_path, const char *env_path,
                       const char *accel_name)
{
    prt_err_t err = {0};
    if (prt_mesh_load(mesh_path, NULL, &b->mesh, &err) != PRT_OK) die("mesh", &err);
    if (prt_envmap_load(env_path, PRT_ENV_LATLONG, &b->env, &err) != PRT_OK) die("map", &err);
    prt_envmap_set_rotation(b->env, b->rotate[0], b->rotate[1], b->rotate[2]);
    double t0 = now_s();
    if (!(b->sampler = prt_envsample_new(b->env, &err))) die("sampler", &err);
    double t_sampler = now_s() - t0;
    if ((accel_name ? prt_accel_new_by_name(accel_name, b->mesh, &b->accel, &err)
                    : prt_accel_new(prt_accel_default(), b->mesh, &b->accel, &err)) != PRT_OK)
        die("accel", &err);
    printf("mesh=%s triangles=%zu map=%s map_size=%dx%d sampler_seconds=%.3f accel=%s "
           "threads=%d size=%d tile=%d shininess=%g\n",
           mesh_path, b->mesh->triangle_count, env_path, prt_envmap_width(b->env),
           prt_envmap_height(b->env), t_sampler, prt_accel_kind_name(prt_accel_kind(b->accel)),
           b->threads, b->size, b->tile_px, b->shininess);
    prt_camera_t cam;
    const double view[3] = {0.3, 0.4, 1.0};
    if (prt_camera_auto(b->mesh->bounds_min, b->mesh->bounds_max, 40, (uint32_t)b->size,
                        (uint32_t)b->size, view, NULL, &cam, &err) != PRT_OK)
        die("camera", &err);
    size_t npx = (size_t)b->size * b->size;
    b->px = xmalloc(npx * sizeof *b->px);
    b->coverage = xmalloc(npx * sizeof *b->coverage);
    prt_tile_t whole = {0, 0, (uint32_t)b->size, (uint32_t)b->size};
    if (prt_trace_tile(&cam, b->accel, &whole, b->px, &err) != PRT_OK) die("trace", &err);
    for (size_t i = 0; i < npx; i++) {
        b->coverage[i] = b->px[i].triangle != PRT_NO_HIT ? 1.0f : 0.0f;
        b->hits += b->px[i].triangle != PRT_NO_HIT;
    }
}

/* --noise: seeds 1 and 2 at spp with sampler, one line. */
static void noise_line(const bench_scene_t *b, uint32_t spp, prt_reference_sampler_t sampler,
                       float *out[2])
{
    double sec = 0, cpu = 0, noise[2];
    for (uint64_t seed = 1; seed <= 2; seed++) {
        prt_reference_params_t p = {spp, b->shininess, prt_occlusion_default_eps(b->mesh), seed,
                                    (uint32_t)b->size, sampler};
        double c;
        sec += render_image(b, &p, out[seed - 1], &c) / 2;
        cpu += c / 2;
    }
    prt_reference_noise(out[0], out[1], b->coverage, (size_t)b->size * b->size, noise);
    printf("sampler=%s spp=%u seconds=%.3f cpu_seconds=%.3f diffuse_noise=%.6f "
           "specular_noise=%.6f diffuse_noise_x_sqrt_cpu_s=%.6f\n",
           sampler == PRT_REFERENCE_RANDOM ? "random" : "sobol", spp, sec, cpu, noise[0],
           noise[1], noise[0] * sqrt(cpu));
    fflush(stdout);
}

int main(int argc, char **argv)
{
    const char *mesh_path = NULL, *env_path = NULL, *accel_name = NULL, *spp_list = "16,64,256";
    const char *sampler_name = "random";
    bench_scene_t b = {.size = 512, .threads = 2, .tile_px = 64, .shininess = 32};
    bool noise = false;
    prt_err_t err = {0};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--noise")) {
            noise = true;
            continue;
        }
        if (!v) die("an option lacks its value", NULL);
        if (!strcmp(a, "--mesh")) mesh_path = v;
        else if (!strcmp(a, "--env")) env_path = v;
        else if (!strcmp(a, "--size")) b.size = atoi(v);
        else if (!strcmp(a, "--spp")) spp_list = v;
        else if (!strcmp(a, "--threads")) b.threads = atoi(v);
        else if (!strcmp(a, "--shininess")) b.shininess = atof(v);
        else if (!strcmp(a, "--accel")) accel_name = v;
        else if (!strcmp(a, "--tile")) b.tile_px = atoi(v);
        else if (!strcmp(a, "--sampler")) sampler_name = v;
        else if (!strcmp(a, "--env-rotate")) {
            if (prt_envmap_parse_rotation(v, b.rotate, &err) != PRT_OK) die("--env-rotate", &err);
        }
        else {
            fprintf(stderr, "usage: bench-reference [--mesh FILE] [--env FILE] [--size 512] "
                            "[--spp 16,64,256] [--threads 2] [--shininess 32] [--accel NAME] "
                            "[--tile 64] [--noise] [--sampler random|sobol|both] "
                            "[--env-rotate Y,P,R]\n");
            return 2;
        }
        i++;
    }
    if (b.size < 1 || b.size > 16384 || b.threads < 1 || b.tile_px < 1)
        die("an option is out of range", NULL);
    bool use[2] = {!strcmp(sampler_name, "random") || !strcmp(sampler_name, "both"),
                   !strcmp(sampler_name, "sobol") || !strcmp(sampler_name, "both")};
    if (!use[0] && !use[1]) die("--sampler is random, sobol or both", NULL);
    const char *dir = getenv("PRT_DATA_DIR");
    char mp[4096], ep[4096];
    if (!mesh_path && dir) snprintf(mp, sizeof mp, "%s/bunny00.off", dir), mesh_path = mp;
    if (!env_path && dir) snprintf(ep, sizeof ep, "%s/courtyard.exr", dir), env_path = ep;
    if (!mesh_path || !env_path) die("give --mesh and --env, or set PRT_DATA_DIR", NULL);
    scene_load(&b, mesh_path, env_path, accel_name);

    size_t npx = (size_t)b.size * b.size;
    float *out[2] = {xmalloc(npx * 6 * sizeof(float)), xmalloc(npx * 6 * sizeof(float))};
    double last_seconds = 0;
    uint32_t last_spp = 0;
    for (const char *s = spp_list; *s;) {
        char *end;
        unsigned long spp = strtoul(s, &end, 10);
        if (end == s) die("bad --spp list", NULL);
        s = *end == ',' ? end + 1 : end;
        for (int k = 0; noise && k < 2; k++)
            if (use[k]) noise_line(&b, (uint32_t)spp, (prt_reference_sampler_t)k, out);
        if (noise) continue;
        prt_reference_params_t p = {(uint32_t)spp, b.shininess,
                                    prt_occlusion_default_eps(b.mesh), 1, (uint32_t)b.size,
                                    use[0] ? PRT_REFERENCE_RANDOM : PRT_REFERENCE_OWEN_SOBOL};
        double sec = render_image(&b, &p, out[0], NULL);
        double dirs = 3.0 * (double)spp * (double)b.hits, samples = 4.0 * (double)spp * b.hits;
        printf("spp=%lu seconds=%.3f hit_pixels=%zu directions=%.0f mdirections_per_s=%.2f "
               "msamples_per_s=%.2f\n",
               spp, sec, b.hits, dirs, dirs / sec / 1e6, samples / sec / 1e6);
        fflush(stdout);
        last_seconds = sec, last_spp = (uint32_t)spp;
    }
    if (last_spp)
        printf("target: %dx%d at spp %u on %d threads in %.1f s: %s a minute\n", b.size, b.size,
               last_spp, b.threads, last_seconds, last_seconds < 60 ? "within" : "over");
    free(out[0]);
    free(out[1]);
    free(b.px);
    free(b.coverage);
    prt_accel_destroy(&b.accel);
    prt_envsample_destroy(&b.sampler);
    prt_envmap_destroy(&b.env);
    prt_mesh_destroy(&b.mesh);
    return 0;
}
