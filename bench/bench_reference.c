/* bench_reference.c: figures of the reference kernel (reference.h) on a real scene.
 *
 *   bench-reference [--mesh FILE] [--env FILE] [--size 512] [--spp 16,64,256] [--threads 2]
 *                   [--shininess 32] [--accel NAME] [--tile 64]
 *
 * The mesh is FILE, else $PRT_DATA_DIR/bunny00.off; the map FILE, else
 * $PRT_DATA_DIR/courtyard.exr (lat-long). The camera frames the mesh (prt_camera_auto, 40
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
 * The last line says whether a size x size image at the largest spp fits in a minute. */
#include "accel.h"
#include "camera.h"
#include "envmap.h"
#include "envsample.h"
#include "mesh.h"
#include "occlusion.h"
#include "reference.h"
#include "trace.h"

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

int main(int argc, char **argv)
{
    const char *mesh_path = NULL, *env_path = NULL, *accel_name = NULL, *spp_list = "16,64,256";
    int size = 512, threads = 2, tile_px = 64;
    double shininess = 32;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) die("an option lacks its value", NULL);
        if (!strcmp(a, "--mesh")) mesh_path = v;
        else if (!strcmp(a, "--env")) env_path = v;
        else if (!strcmp(a, "--size")) size = atoi(v);
        else if (!strcmp(a, "--spp")) spp_list = v;
        else if (!strcmp(a, "--threads")) threads = atoi(v);
        else if (!strcmp(a, "--shininess")) shininess = atof(v);
        else if (!strcmp(a, "--accel")) accel_name = v;
        else if (!strcmp(a, "--tile")) tile_px = atoi(v);
        else {
            fprintf(stderr, "usage: bench-reference [--mesh FILE] [--env FILE] [--size 512] "
                            "[--spp 16,64,256] [--threads 2] [--shininess 32] [--accel NAME] "
                            "[--tile 64]\n");
            return 2;
        }
        i++;
    }
    if (size < 1 || size > 16384 || threads < 1 || tile_px < 1) die("an option is out of range", NULL);
    const char *dir = getenv("PRT_DATA_DIR");
    char mp[4096], ep[4096];
    if (!mesh_path && dir) snprintf(mp, sizeof mp, "%s/bunny00.off", dir), mesh_path = mp;
    if (!env_path && dir) snprintf(ep, sizeof ep, "%s/courtyard.exr", dir), env_path = ep;
    if (!mesh_path || !env_path) die("give --mesh and --env, or set PRT_DATA_DIR", NULL);

    prt_err_t err = {0};
    prt_mesh_t *mesh = NULL;
    if (prt_mesh_load(mesh_path, NULL, &mesh, &err) != PRT_OK) die("mesh", &err);
    prt_envmap_t *env = NULL;
    if (prt_envmap_load(env_path, PRT_ENV_LATLONG, &env, &err) != PRT_OK) die("map", &err);
    double t0 = now_s();
    prt_envsample_t *sampler = prt_envsample_new(env, &err);
    if (!sampler) die("sampler", &err);
    double t_sampler = now_s() - t0;
    prt_accel_t *accel = NULL;
    if ((accel_name ? prt_accel_new_by_name(accel_name, mesh, &accel, &err)
                    : prt_accel_new(prt_accel_default(), mesh, &accel, &err)) != PRT_OK)
        die("accel", &err);
    printf("mesh=%s triangles=%zu map=%s map_size=%dx%d sampler_seconds=%.3f accel=%s "
           "threads=%d size=%d tile=%d shininess=%g\n",
           mesh_path, mesh->triangle_count, env_path, prt_envmap_width(env),
           prt_envmap_height(env), t_sampler, prt_accel_kind_name(prt_accel_kind(accel)), threads,
           size, tile_px, shininess);

    prt_camera_t cam;
    const double view[3] = {0.3, 0.4, 1.0};
    if (prt_camera_auto(mesh->bounds_min, mesh->bounds_max, 40, (uint32_t)size, (uint32_t)size,
                        view, NULL, &cam, &err) != PRT_OK)
        die("camera", &err);
    size_t npx = (size_t)size * size, hits = 0;
    prt_trace_pixel_t *px = xmalloc(npx * sizeof *px);
    prt_tile_t whole = {0, 0, (uint32_t)size, (uint32_t)size};
    if (prt_trace_tile(&cam, accel, &whole, px, &err) != PRT_OK) die("trace", &err);
    for (size_t i = 0; i < npx; i++) hits += px[i].triangle != PRT_NO_HIT;

    size_t tmax = (size_t)tile_px * tile_px;
    prt_trace_pixel_t *tp = xmalloc(tmax * sizeof *tp);
    float *out = xmalloc(tmax * 6 * sizeof *out);
    double last_seconds = 0;
    uint32_t last_spp = 0;
    for (const char *s = spp_list; *s;) {
        char *end;
        unsigned long spp = strtoul(s, &end, 10);
        if (end == s) die("bad --spp list", NULL);
        s = *end == ',' ? end + 1 : end;
        prt_reference_params_t p = {(uint32_t)spp, shininess, prt_occlusion_default_eps(mesh),
                                    1, (uint32_t)size};
        double a = now_s();
        for (int y0 = 0; y0 < size; y0 += tile_px)
            for (int x0 = 0; x0 < size; x0 += tile_px) {
                prt_tile_t t = {(uint32_t)x0, (uint32_t)y0,
                                (uint32_t)(x0 + tile_px <= size ? tile_px : size - x0),
                                (uint32_t)(y0 + tile_px <= size ? tile_px : size - y0)};
                for (uint32_t y = 0; y < t.h; y++)
                    memcpy(tp + (size_t)y * t.w, px + (size_t)(y0 + y) * size + x0,
                           t.w * sizeof *tp);
                if (prt_reference_tile(mesh, accel, env, sampler, &p, &t, tp, threads, out,
                                       &err) != PRT_OK)
                    die("reference", &err);
            }
        double sec = now_s() - a;
        double dirs = 3.0 * (double)spp * (double)hits, samples = 4.0 * (double)spp * hits;
        printf("spp=%lu seconds=%.3f hit_pixels=%zu directions=%.0f mdirections_per_s=%.2f "
               "msamples_per_s=%.2f\n",
               spp, sec, hits, dirs, dirs / sec / 1e6, samples / sec / 1e6);
        fflush(stdout);
        last_seconds = sec, last_spp = (uint32_t)spp;
    }
    if (last_spp)
        printf("target: %dx%d at spp %u on %d threads in %.1f s: %s a minute\n", size, size,
               last_spp, threads, last_seconds, last_seconds < 60 ? "within" : "over");
    free(tp);
    free(out);
    free(px);
    prt_accel_destroy(&accel);
    prt_envsample_destroy(&sampler);
    prt_envmap_destroy(&env);
    prt_mesh_destroy(&mesh);
    return 0;
}
