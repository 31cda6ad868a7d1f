/* cmd_reference.c: `prt-coordinator reference`: the ground truth of a render. The same scene,
 * camera and layers as `render`, with the light integrated directly at every shaded point
 * (environment x visibility x lobe, reference.h) by workers, over bands of the image; the
 * trace comes from the cache (shared with `render` of the same camera), the bands' results
 * go into the cache too, and the layers are composited and written as `render` does; --noise
 * renders the next seed too and prints the two seeds' difference (the study's noise). */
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

#include <stdbool.h>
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
            "  --sampler S         sobol (default): Owen-scrambled Sobol points per pixel, far\n"
            "                      less noise at the same spp; random: independent numbers\n"
            "  --noise             also render with seed N + 1 (not written; cached) and print\n"
            "                      the reference's own noise, a layer's relative L2 difference\n"
            "                      between the two seeds over the covered pixels over sqrt(2)\n"
            "                      (the study's reference noise for the same settings):\n"
            "                        reference: noise diffuse=X specular=Y\n"
            "%s%s"
            "\n"
            "The last line printed is always\n"
            "  reference: width=W height=H spp=K sampler=S stages_reused=LIST seconds=S\n",
            image_opts_usage(), bake_opts_usage());
}

/* The reference's own options. */
typedef struct reference_own {
    long spp;                        /* --spp */
    uint64_t seed;                   /* --seed */
    bool noise;                      /* --noise */
    prt_reference_sampler_t sampler; /* --sampler */
} reference_own_t;

static int reference_option(void *ctx, int argc, char **argv, int *i, prt_err_t *err)
{
    reference_own_t *own = ctx;
    const char *a = argv[*i];
    if (!strcmp(a, "--noise")) return own->noise = true, 1;
    if (strcmp(a, "--spp") && strcmp(a, "--seed") && strcmp(a, "--sampler")) return 0;
    const char *v = cli_value(argc, argv, i, err);
    if (!v) return -1;
    prt_rc_t rc = !strcmp(a, "--spp")    ? cli_parse_long(a, v, 1, PRT_REFERENCE_MAX_SPP,
                                                          &own->spp, err)
                  : !strcmp(a, "--seed") ? cli_parse_u64(a, v, &own->seed, err)
                                         : farm_parse_sampler(a, v, &own->sampler, err);
    return rc ? -1 : 1;
}

/* The seconds of each stage of a reference. */
typedef struct reference_times {
    double env, load, farm, read, write; /* the stages, in order */
    double noise;                        /* the second seed's (--noise) */
} reference_times_t;

/* The trace and the reference's values (6 floats a pixel: diffuse, specular) of cam's image,
 * read from the cache into buffers allocated here. */
static prt_rc_t reference_read(const bake_opts_t *o, const prt_camera_t *cam,
                               const farm_trace_t *trace, const farm_reference_t *ref,
                               prt_trace_pixel_t **pixels, float **values, prt_err_t *err)
{
    size_t P = (size_t)cam->width * cam->height;
    prt_cache_t *cache = NULL;
    *pixels = malloc(P * sizeof **pixels);
    *values = malloc(P * 6 * sizeof **values);
    if (!*pixels || !*values)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu pixels", P);
    prt_rc_t rc = prt_cache_open(o->set.cache_path, PRT_CACHE_READONLY, &cache, err);
    if (!rc) rc = image_read_bands(cache, trace->key, cam, sizeof **pixels, *pixels, err);
    if (!rc) rc = image_read_bands(cache, ref->key, cam, 6 * sizeof **values, *values, err);
    prt_cache_close(&cache);
    return rc;
}

/* Coverage, depth and normal as render has them, the reference's diffuse and specular, their
 * composite (rgba, allocated here) and the EXR and PNG. */
static prt_rc_t reference_write(const image_opts_t *r, const farm_plan_t *plan,
                                const prt_camera_t *cam, const prt_trace_pixel_t *pixels,
                                const float *values, const prt_envmap_t *env,
                                prt_shade_layers_t *lay, float **rgba, double *ev,
                                prt_err_t *err)
{
    size_t P = (size_t)cam->width * cam->height;
    if (!(*rgba = malloc(P * 4 * sizeof **rgba)))
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu pixels", P);
    prt_rc_t rc = image_geometry_layers(plan->mesh, pixels, cam, (int)r->threads, lay, err);
    if (rc) return rc;
    for (size_t i = 0; i < P; i++)
        for (int c = 0; c < 3; c++) {
            lay->diffuse[3 * i + (size_t)c] = values[6 * i + (size_t)c];
            lay->specular[3 * i + (size_t)c] = values[6 * i + 3 + (size_t)c];
        }
    rc = image_composite(r, lay, pixels, env, *rgba, err);
    if (!rc) rc = image_write_outputs(r, lay, *rgba, ev, err);
    return rc;
}

/* --noise: the reference of seed + 1 (through the farm, or the cache) and the noise of the
 * layers against values, seed's (prt_reference_noise over lay's coverage). */
static prt_rc_t reference_noise(const bake_opts_t *o, const farm_plan_t *plan,
                                const prt_camera_t *cam, const farm_trace_t *trace,
                                const prt_msg_envmap_t *msg, const reference_own_t *own,
                                double shininess, const float *values,
                                const prt_shade_layers_t *lay, double noise[2], prt_err_t *err)
{
    size_t P = (size_t)cam->width * cam->height;
    farm_reference_t ref;
    bake_report_t rep = {0};
    prt_cache_t *cache = NULL;
    float *second = malloc(P * 6 * sizeof *second);
    if (!second) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu pixels", P);
    farm_reference_ask_t ask = {(uint32_t)own->spp, shininess, own->seed + 1, own->sampler};
    prt_rc_t rc = farm_reference_make(plan, &o->set, cam, msg, &ask, &ref, err);
    if (!rc) rc = bake_run("reference", o, plan, false, trace, &ref, &rep, err);
    if (!rc) rc = prt_cache_open(o->set.cache_path, PRT_CACHE_READONLY, &cache, err);
    if (!rc) rc = image_read_bands(cache, ref.key, cam, 6 * sizeof *second, second, err);
    prt_cache_close(&cache);
    if (!rc) prt_reference_noise(values, second, lay->coverage, P, noise);
    free(second);
    return rc;
}

/* The stage lines and the last line. */
static void print_report(const image_opts_t *r, const prt_camera_t *cam, long spp,
                         prt_reference_sampler_t sampler, const bake_report_t *rep, const reference_times_t *t, double ev,
                         const double *noise, double total)
{
    bool trace_reused = rep->trace_reused == rep->trace_jobs;
    bool ref_reused = rep->ref_reused == rep->ref_jobs;
    char extra[48];
    image_print_stage("reference", "env", t->env, "\n");
    image_print_stage("reference", "load", t->load, " (mesh, camera)\n");
    image_print_stage("reference", "trace+integrate", t->farm, " trace_jobs=%zu "
                      "reused_trace_jobs=%zu jobs=%zu reused_jobs=%zu workers=%zu rays=%llu\n",
                      rep->trace_jobs, rep->trace_reused, rep->ref_jobs, rep->ref_reused,
                      rep->workers, (unsigned long long)rep->rays);
    image_print_stage("reference", "read", t->read, "\n");
    image_print_stage("reference", "composite+write", t->write, " (%s", r->out_path);
    image_print_png(r, ev);
    if (noise) {
        image_print_stage("reference", "noise", t->noise, " (seed N + 1)\n");
        printf("reference: noise diffuse=%.6f specular=%.6f\n", noise[0], noise[1]);
    }
    snprintf(extra, sizeof extra, " spp=%ld sampler=%s", spp, farm_sampler_name(sampler));
    image_print_last("reference", cam, extra, "trace", trace_reused, "reference", ref_reused,
                     total);
}

int cmd_reference(int argc, char **argv)
{
    image_opts_t r;
    image_opts_init(&r);
    bake_opts_t o;
    bake_opts_init(&o);
    reference_own_t own = {64, 1, false, PRT_REFERENCE_OWEN_SOBOL};
    prt_err_t err = {0};
    int code = image_command_parse("reference", argc, argv, usage, reference_option, &own, &r, &o);
    if (code >= 0) return code;
    code = 1;
    double t0 = prt_clock_s(), t = t0;
    reference_times_t times = {0};
    farm_plan_t plan = {0};
    farm_trace_t trace;
    farm_reference_t ref;
    prt_msg_envmap_t msg = {0};
    prt_envmap_t *env = NULL;
    prt_shade_layers_t lay = {0};
    prt_trace_pixel_t *pixels = NULL;
    float *values = NULL, *rgba = NULL;
    bake_report_t rep = {0};
    prt_camera_t cam;
#define STAGE(field) (times.field = prt_clock_s() - t, t = prt_clock_s())

    if (image_load_env(&r, &msg, &env, &err)) goto fail;
    STAGE(env);
    farm_reference_ask_t ask = {(uint32_t)own.spp, r.shininess, own.seed, own.sampler};
    if (farm_plan_make(&o.set, &plan, &err) || image_opts_camera(&r, plan.mesh, &cam, &err) ||
        farm_trace_make(&plan, &o.set, &cam, &trace, &err) ||
        farm_reference_make(&plan, &o.set, &cam, &msg, &ask, &ref, &err))
        goto fail;
    STAGE(load);
    if (bake_run("reference", &o, &plan, false, &trace, &ref, &rep, &err)) goto fail;
    STAGE(farm);
    if (reference_read(&o, &cam, &trace, &ref, &pixels, &values, &err)) goto fail;
    STAGE(read);
    double ev = 0;
    if (reference_write(&r, &plan, &cam, pixels, values, env, &lay, &rgba, &ev, &err)) goto fail;
    STAGE(write);
    double noise[2];
    if (own.noise && reference_noise(&o, &plan, &cam, &trace, &msg, &own, r.shininess, values,
                                     &lay, noise, &err))
        goto fail;
    STAGE(noise);
#undef STAGE
    print_report(&r, &cam, own.spp, own.sampler, &rep, &times, ev, own.noise ? noise : NULL,
                 prt_clock_s() - t0);
    code = 0;
fail:
    if (code) fprintf(stderr, "prt-coordinator reference: %s\n", err.msg);
    prt_shade_layers_free(&lay);
    prt_envmap_destroy(&env);
    farm_plan_clear(&plan);
    free(msg.pixels);
    free(pixels);
    free(values);
    free(rgba);
    return code;
}
