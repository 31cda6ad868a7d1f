/* cmd_reference.c: `prt-coordinator reference`: the ground truth of a render. The same scene,
 * camera and layers as `render`, with the light integrated directly at every shaded point
 * (environment x visibility x lobe, reference.h) by workers, over bands of the image; the
 * trace comes from the cache (shared with `render` of the same camera), the bands' results
 * go into the cache too, and the layers are composited and written as `render` does. */
#include "runtime.h"
#include "clock.h"
#include "cli.h"
#include "commands.h"
#include "farm.h"
#include "image_opts.h"

#include "cache.h"
#include "envmap.h"
#include "reference.h"
#include "shade.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator reference --mesh FILE --env FILE --out FILE.exr [options]\n"
            "\n"
            "Renders the ground truth of `prt-coordinator render` with the same options: at\n"
            "every shaded point the environment times the visibility times the lobe,\n"
            "integrated by Monte Carlo (the map's luminance and the lobe sampled, combined by\n"
            "multiple importance sampling) through workers, over bands of the image. The EXR\n"
            "has the same layers as render's, so `prt-coordinator compare` takes them one to\n"
            "one. Cached like everything else: the same command again reads the bands back.\n"
            "\n"
            "  --spp K             samples a pixel and layer (default 64)\n"
            "  --seed N            the random numbers' key (default 1)\n"
            "%s%s"
            "\n"
            "The last line printed is always\n"
            "  reference: width=W height=H spp=K stages_reused=LIST seconds=S\n",
            image_opts_usage(), bake_opts_usage());
}

/* The reference's own options. */
typedef struct reference_own {
    long spp;      /* --spp */
    uint64_t seed; /* --seed */
} reference_own_t;

static int reference_option(void *ctx, int argc, char **argv, int *i, prt_err_t *err)
{
    reference_own_t *own = ctx;
    const char *a = argv[*i];
    if (strcmp(a, "--spp") && strcmp(a, "--seed")) return 0;
    const char *v = cli_value(argc, argv, i, err);
    if (!v) return -1;
    prt_rc_t rc = !strcmp(a, "--spp") ? cli_parse_long(a, v, 1, PRT_REFERENCE_MAX_SPP, &own->spp, err)
                                      : cli_parse_u64(a, v, &own->seed, err);
    return rc ? -1 : 1;
}

int cmd_reference(int argc, char **argv)
{
    image_opts_t r;
    image_opts_init(&r);
    bake_opts_t o;
    bake_opts_init(&o);
    reference_own_t own = {64, 1};
    prt_err_t err = {0};
    int parsed = image_command_parse("reference", argc, argv, usage, reference_option, &own, &r, &o);
    if (parsed >= 0) return parsed;
    long spp = own.spp;
    uint64_t seed = own.seed;

    int code = 1;
    double t0 = prt_clock_s(), t;
    farm_plan_t plan = {0};
    farm_trace_t trace;
    farm_reference_t ref;
    prt_msg_envmap_t msg = {0};
    prt_envmap_t *env = NULL;
    prt_cache_t *cache = NULL;
    prt_shade_layers_t lay = {0};
    prt_trace_pixel_t *pixels = NULL;
    float *values = NULL, *rgba = NULL;
    bake_report_t rep = {0};

    if (image_load_env(&r, &msg, &env, &err)) goto fail;
    double t_env = prt_clock_s() - t0;
    t = prt_clock_s();
    if (farm_plan_make(&o.set, &plan, &err)) goto fail;
    prt_camera_t cam;
    if (image_opts_camera(&r, plan.mesh, &cam, &err) ||
        farm_trace_make(&plan, &o.set, &cam, &trace, &err) ||
        farm_reference_make(&plan, &o.set, &cam, &msg, (uint32_t)spp, r.shininess, seed, &ref, &err))
        goto fail;
    double t_load = prt_clock_s() - t;

    t = prt_clock_s();
    if (bake_run("reference", &o, &plan, false, &trace, &ref, &rep, &err)) goto fail;
    double t_farm = prt_clock_s() - t;

    t = prt_clock_s();
    size_t P = (size_t)cam.width * cam.height;
    size_t band = (size_t)cam.width * FARM_TRACE_ROWS;
    pixels = malloc(P * sizeof *pixels);
    values = malloc(P * 6 * sizeof *values);
    rgba = malloc(P * 4 * sizeof *rgba);
    if (!pixels || !values || !rgba) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory for %zu pixels", P);
        goto fail;
    }
    if (prt_cache_open(o.set.cache_path, PRT_CACHE_READONLY, &cache, &err)) goto fail;
    if (prt_cache_read_all(cache, trace.key, pixels, band * sizeof *pixels, P * sizeof *pixels) ||
        prt_cache_read_all(cache, ref.key, values, band * 6 * sizeof *values, P * 6 * sizeof *values)) {
        prt_err_set(&err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
        goto fail;
    }
    prt_cache_close(&cache);
    double t_read = prt_clock_s() - t;

    /* Coverage, depth and normal as render has them, then the reference's layers. */
    t = prt_clock_s();
    if (image_geometry_layers(plan.mesh, pixels, &cam, (int)r.threads, &lay, &err)) goto fail;
    for (size_t i = 0; i < P; i++)
        for (int c = 0; c < 3; c++) {
            lay.diffuse[3 * i + (size_t)c] = values[6 * i + (size_t)c];
            lay.specular[3 * i + (size_t)c] = values[6 * i + 3 + (size_t)c];
        }
    prt_composite_t comp = {(float)r.kd, (float)r.ks,
                            {(float)r.albedo[0], (float)r.albedo[1], (float)r.albedo[2]},
                            {(float)r.background[0], (float)r.background[1], (float)r.background[2]}};
    if (prt_shade_composite(&lay, pixels, r.flat_background ? NULL : env, &comp, rgba, &err))
        goto fail;
    if (image_write_outputs(&r, &lay, rgba, &err)) goto fail;
    double t_write = prt_clock_s() - t;

    bool trace_reused = rep.trace_reused == rep.trace_jobs, ref_reused = rep.ref_reused == rep.ref_jobs;
    printf("reference: stage env seconds=%.3f\n", t_env);
    printf("reference: stage load seconds=%.3f (mesh, camera)\n", t_load);
    printf("reference: stage trace+integrate seconds=%.3f trace_jobs=%zu reused_trace_jobs=%zu "
           "jobs=%zu reused_jobs=%zu workers=%zu rays=%llu\n",
           t_farm, rep.trace_jobs, rep.trace_reused, rep.ref_jobs, rep.ref_reused, rep.workers,
           (unsigned long long)rep.rays);
    printf("reference: stage read seconds=%.3f\n", t_read);
    printf("reference: stage composite+write seconds=%.3f (%s)\n", t_write, r.out_path);
    printf("reference: width=%u height=%u spp=%ld stages_reused=%s seconds=%.3f\n", cam.width,
           cam.height, spp, trace_reused && ref_reused ? "trace,reference"
                            : trace_reused            ? "trace"
                            : ref_reused              ? "reference"
                                                      : "none",
           prt_clock_s() - t0);
    fflush(stdout);
    code = 0;
fail:
    if (code) fprintf(stderr, "prt-coordinator reference: %s\n", err.msg);
    prt_cache_close(&cache);
    prt_shade_layers_free(&lay);
    prt_envmap_destroy(&env);
    farm_plan_clear(&plan);
    free(msg.pixels);
    free(pixels);
    free(values);
    free(rgba);
    return code;
}
