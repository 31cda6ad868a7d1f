/* cmd_study.c: `prt-coordinator study`: how far the SH images are from the ground truth, and
 * how that distance falls as the degree grows. Renders the reference once (two seeds, so its
 * own noise is measured too), bakes once at the highest degree (whose coefficients serve every
 * lower one), then at each degree relights and compares the diffuse and specular layers with
 * the reference over the covered pixels; prints a table and draws it (common/io/figure.h). */
#include "runtime.h"
#include "clock.h"
#include "cli.h"
#include "commands.h"
#include "farm.h"
#include "image_opts.h"
#include "vertex_light.h"

#include "cache.h"
#include "envmap.h"
#include "figure.h"
#include "panels.h"
#include "reference.h"
#include "sh.h"
#include "shade.h"
#include "transfer.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define STUDY_MAX_DEGREES 17

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator study --mesh FILE --env FILE --degrees A-B [options]\n"
            "\n"
            "Renders the reference of the scene (prt-coordinator reference) and, at every SH\n"
            "degree from A to B, the SH image (prt-coordinator render), and measures the\n"
            "relative L2 error of the diffuse and specular layers against the reference over\n"
            "the covered pixels. The reference is rendered with two seeds: their difference\n"
            "gives its own noise, the floor under which no error can be measured. Everything\n"
            "comes from the cache when it is there; one bake at degree B serves every degree\n"
            "(each relights from the prefix of the occlusion's coefficients).\n"
            "\n"
            "  --degrees A-B       SH degrees (1 .. %d; default 1-12; --orders A-B: its old name,\n"
            "                      kept for this release)\n"
            "  --spp K             samples a pixel of the reference (default 256)\n"
            "  --seed N            the reference's seed (the second is N + 1; default 1)\n"
            "  --sampler S         the reference's: sobol (default) or random (reference --help)\n"
            "  --plot FILE.png     draw the table\n"
            "  --figure FILE.png   draw the study as a panel: the reference, the SH images at A,\n"
            "                      its doublings and B (at most %d) with their error heat maps,\n"
            "                      the table's plot (docs/figures.md)\n"
            "  (--out is not needed; --env, --mesh and the camera, material and farm options are\n"
            "   those of render)\n"
            "%s%s"
            "\n"
            "The table has a row a degree: degree, coefficients, diffuse and specular relative\n"
            "errors, the same net of the reference's noise (sqrt(err^2 - noise^2): the noise\n"
            "is independent of the SH image, so it adds to the squared error), bake seconds\n"
            "(the one bake, on the first row; 0 when cached), relight seconds (projection,\n"
            "A(e), light, shading). The last line printed is always\n"
            "  study: degrees=A-B spp=K diffuse_noise=D specular_noise=S floor_degree=F\n"
            "         rise_degree=R seconds=T\n"
            "(F: the first degree whose raw diffuse error is at most sqrt(2) x the noise, 0 if\n"
            "none; R: the first degree before F whose error is not below the one before, 0 if\n"
            "it falls at every degree.)\n",
            PRT_MAX_DEGREE, PRT_PANEL_MAX - 1, image_opts_usage(), bake_opts_usage());
}

/* A study: its options, its scene and images, and the table it fills. */
typedef struct study {
    image_opts_t r;              /* camera, map and material (render's options) */
    bake_opts_t o;               /* the farm and the bake's settings */
    long spp, lo, hi;            /* --spp, --degrees lo-hi */
    uint64_t seed;               /* --seed of the first reference */
    prt_reference_sampler_t sampler; /* --sampler of the reference */
    const char *plot_path;       /* --plot FILE.png, or NULL */
    farm_plan_t plan;            /* the bake at degree hi */
    farm_trace_t trace;          /* the image's primary rays */
    prt_camera_t cam;            /* the camera */
    prt_msg_envmap_t msg;        /* the map as the wire carries it */
    prt_envmap_t *env;           /* the map, turned */
    prt_shade_layers_t lay;      /* the SH image's layers (coverage from the trace) */
    prt_trace_pixel_t *pixels;   /* the trace */
    float *refs[2];              /* the reference of each seed: 6 floats a pixel */
    float *light;                /* the vertex light, V x 3 x N at degree hi */
    double *coeffs;              /* the map's coefficients, 3 x N */
    double noise[2];             /* the reference's own noise: diffuse, specular */
    size_t rows;                 /* rows of the table */
    double degree[STUDY_MAX_DEGREES];            /* each row's degree */
    double err[2][STUDY_MAX_DEGREES];            /* relative errors: diffuse, specular */
    double net[2][STUDY_MAX_DEGREES];            /* the same net of the noise */
    double noise_row[2][STUDY_MAX_DEGREES];      /* the noise, a row each (for the plot) */
    const char *figure_path;                     /* --figure FILE.png, or NULL */
    size_t nshown;                               /* degrees whose image the figure shows */
    int shown_degree[PRT_PANEL_MAX - 1];         /* ... those degrees */
    double shown_err[PRT_PANEL_MAX - 1];         /* ... their diffuse errors */
    float *shown[PRT_PANEL_MAX - 1];             /* ... their diffuse layers, 3 floats a pixel */
} study_t;

/* The study's own options (image_own_fn): --spp, --seed, --degrees (--orders, its old name),
 * --plot; --out and --png are refused (the study writes no image). */
static int study_option(void *ctx, int argc, char **argv, int *i, prt_err_t *err)
{
    study_t *st = ctx;
    const char *a = argv[*i];
    if (!strcmp(a, "--out") || !strcmp(a, "--png")) {
        prt_err_set(err, PRT_ERR_ARG, "%s: the study writes no image (use render or reference)", a);
        return -1;
    }
    if (strcmp(a, "--spp") && strcmp(a, "--seed") && strcmp(a, "--degrees") &&
        strcmp(a, "--orders") && strcmp(a, "--plot") && strcmp(a, "--figure") &&
        strcmp(a, "--sampler"))
        return 0;
    const char *v = cli_value(argc, argv, i, err);
    if (!v) return -1;
    prt_rc_t rc = PRT_OK;
    if (!strcmp(a, "--spp")) rc = cli_parse_long(a, v, 1, PRT_REFERENCE_MAX_SPP, &st->spp, err);
    else if (!strcmp(a, "--seed")) rc = cli_parse_u64(a, v, &st->seed, err);
    else if (!strcmp(a, "--sampler")) rc = farm_parse_sampler(a, v, &st->sampler, err);
    else if (!strcmp(a, "--plot")) st->plot_path = v;
    else if (!strcmp(a, "--figure")) st->figure_path = v;
    else rc = cli_parse_range(a, v, 1, PRT_MAX_DEGREE, &st->lo, &st->hi, err);
    return rc ? -1 : 1;
}

/* The map, the plan at degree hi, the camera, the trace and the buffers. */
static prt_rc_t study_prepare(study_t *st, prt_err_t *err)
{
    if (image_load_env(&st->r, &st->msg, &st->env, err)) return err->rc;
    st->o.set.degree = st->hi;
    if (farm_plan_make(&st->o.set, &st->plan, err) ||
        image_opts_camera(&st->r, st->plan.mesh, &st->cam, err) ||
        farm_trace_make(&st->plan, &st->o.set, &st->cam, &st->trace, err))
        return err->rc;
    size_t V = st->plan.mesh->vertex_count, P = (size_t)st->cam.width * st->cam.height;
    size_t N = prt_sh_count((int)st->hi);
    st->pixels = malloc(P * sizeof *st->pixels);
    st->refs[0] = malloc(P * 6 * sizeof(float));
    st->refs[1] = malloc(P * 6 * sizeof(float));
    st->light = malloc(V * 3 * N * sizeof *st->light);
    st->coeffs = malloc(3 * N * sizeof *st->coeffs);
    if (!st->pixels || !st->refs[0] || !st->refs[1] || !st->light || !st->coeffs)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    return PRT_OK;
}

/* The reference with two seeds (through the farm, or the cache), the trace, the coverage and
 * the reference's own noise: two seeds differ by sqrt(2) times it. */
static prt_rc_t study_references(study_t *st, prt_err_t *err)
{
    size_t P = (size_t)st->cam.width * st->cam.height;
    prt_cache_t *cache = NULL;
    bake_report_t rep = {0};
    farm_reference_t ref;
    for (int k = 0; k < 2; k++) {
        uint64_t seed = st->seed + (uint64_t)k;
        farm_reference_ask_t ask = {(uint32_t)st->spp, st->r.shininess, seed, st->sampler};
        if (farm_reference_make(&st->plan, &st->o.set, &st->cam, &st->msg, &ask, &ref, err) ||
            bake_run("study", &st->o, &st->plan, false, &st->trace, &ref, &rep, err) ||
            prt_cache_open(st->o.set.cache_path, PRT_CACHE_READONLY, &cache, err))
            goto fail;
        if (image_read_bands(cache, ref.key, &st->cam, 6 * sizeof(float), st->refs[k], err) ||
            (k == 0 && image_read_bands(cache, st->trace.key, &st->cam, sizeof *st->pixels,
                                        st->pixels, err)))
            goto fail;
        prt_cache_close(&cache);
        printf("study: reference seed=%llu spp=%ld seconds=%.3f%s\n", (unsigned long long)seed,
               st->spp, rep.seconds, rep.ref_reused == rep.ref_jobs ? " (cached)" : "");
    }
    /* Coverage from the shading of the trace (as render has it). */
    if (image_geometry_layers(st->plan.mesh, st->pixels, &st->cam, (int)st->r.threads, &st->lay,
                              err))
        goto fail;
    prt_reference_noise(st->refs[0], st->refs[1], st->lay.coverage, P, st->noise);
    return PRT_OK;
fail:
    prt_cache_close(&cache);
    return err->rc;
}

/* The SH image at degree L from the prefix of the bake's coefficients, its errors against the
 * reference (a row of the table, printed). */
static prt_rc_t study_degree(study_t *st, long L, double bake_s, prt_err_t *err)
{
    size_t P = (size_t)st->cam.width * st->cam.height;
    prt_cache_t *cache = NULL;
    prt_relight_t *relight = NULL;
    prt_shade_ctx_t *ctx = NULL;
    double t = prt_clock_s();
    if (prt_envmap_project_auto(st->env, (int)L, st->coeffs, err) ||
        !(relight = prt_relight_new((int)L, st->coeffs, err)) ||
        prt_cache_open(st->o.set.cache_path, PRT_CACHE_READONLY, &cache, err) ||
        image_vertex_light(cache, &st->plan, relight, (int)st->r.threads, NULL, 0, NULL, st->light,
                           err) ||
        !(ctx = prt_shade_ctx_new((int)L, st->r.shininess, err)) ||
        prt_shade_tile(ctx, st->plan.mesh, st->light, st->pixels, (int)st->r.threads, &st->lay, err))
        goto done;
    double relight_s = prt_clock_s() - t;
    size_t j = st->rows++;
    const float *layers[2] = {st->lay.diffuse, st->lay.specular};
    st->degree[j] = (double)L;
    for (int layer = 0; layer < 2; layer++) {
        double e =
            prt_reference_relerr(layers[layer], 3, 0, st->refs[0], layer, st->lay.coverage, P);
        double n = st->noise[layer];
        /* The reference's noise is independent of the SH image, so the expected squared error
         * is the SH image's own plus the noise's: the net error removes the latter. */
        st->err[layer][j] = e;
        st->net[layer][j] = sqrt(fmax(0, e * e - n * n));
        st->noise_row[layer][j] = n;
    }
    for (size_t k = 0; k < st->nshown; k++)
        if (st->shown_degree[k] == (int)L) {
            memcpy(st->shown[k], st->lay.diffuse, P * 3 * sizeof(float));
            st->shown_err[k] = st->err[0][j];
        }
    printf("%-7ld %-12zu %-15.6f %-16.6f %-12.6f %-13.6f %-13.3f %.3f\n", L, prt_sh_count((int)L),
           st->err[0][j], st->err[1][j], st->net[0][j], st->net[1][j], bake_s, relight_s);
    fflush(stdout);
done:
    prt_cache_close(&cache);
    prt_relight_destroy(&relight);
    prt_shade_ctx_destroy(&ctx);
    return err->rc;
}

/* Where the raw diffuse error meets the reference's noise: the first row whose error is at
 * most sqrt(2) x the noise (the SH image's own error then at most the noise: the rows after
 * it differ by noise), or 0 if none; and in *rise the first degree up to it whose error is not
 * below the previous one's (0: it falls at every degree up to there). Prints both. */
static long study_floor(const study_t *st, long *rise)
{
    long floor = 0;
    *rise = 0;
    for (size_t j = 0; j < st->rows && !floor; j++) {
        if (j > 0 && !*rise && !(st->err[0][j] < st->err[0][j - 1])) *rise = (long)st->degree[j];
        if (st->err[0][j] <= sqrt(2.0) * st->noise[0]) floor = (long)st->degree[j];
    }
    char falls[64] = "yes";
    if (*rise) snprintf(falls, sizeof falls, "no, it rises at degree %ld", *rise);
    if (floor)
        printf("study: the diffuse error meets the reference's noise at degree %ld (raw error <= "
               "sqrt(2) x noise); up to it, it falls at every degree: %s\n", floor, falls);
    else
        printf("study: the diffuse error stays above the reference's noise to degree %ld; it "
               "falls at every degree: %s\n", st->hi, falls);
    return floor;
}

/* Draws the table into st->plot_path (figure.h's plot on a 900 x 600 canvas). */
static prt_rc_t study_plot(const study_t *st, prt_err_t *err)
{
    prt_figure_series_t series[6] = {
        {"diffuse", st->rows, st->degree, st->err[0], false},
        {"specular", st->rows, st->degree, st->err[1], false},
        {"diffuse, net of the noise", st->rows, st->degree, st->net[0], false},
        {"specular, net of the noise", st->rows, st->degree, st->net[1], false},
        {"reference noise, diffuse", st->rows, st->degree, st->noise_row[0], true},
        {"reference noise, specular", st->rows, st->degree, st->noise_row[1], true}};
    char title[128];
    snprintf(title, sizeof title, "SH image vs reference (%ld spp)", st->spp);
    prt_figure_plot_t plot = {title, "SH degree L", "relative L2 error", true, 6, series};
    prt_figure_t *fig = prt_figure_new(900, 600);
    if (!fig) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the plot");
    prt_rc_t rc = prt_figure_plot(fig, 0, 0, 900, 600, &plot, err);
    if (!rc) rc = prt_figure_write_png(fig, st->plot_path, err);
    prt_figure_destroy(&fig);
    return rc;
}

/* The degrees the figure shows: lo, its doublings below hi, and hi (1, 2, 4, 8, 12 for
 * 1-12), at most PRT_PANEL_MAX - 1; and their buffers. */
static prt_rc_t study_figure_prepare(study_t *st, prt_err_t *err)
{
    size_t P = (size_t)st->cam.width * st->cam.height;
    st->nshown = 0;
    for (long L = st->lo; st->nshown < PRT_PANEL_MAX - 1; L = L * 2 < st->hi ? L * 2 : st->hi) {
        st->shown_degree[st->nshown++] = (int)L;
        if (L == st->hi) break;
    }
    for (size_t k = 0; k < st->nshown; k++)
        if (!(st->shown[k] = malloc(P * 3 * sizeof(float))))
            return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the figure");
    return PRT_OK;
}

/* Draws the study panel into st->figure_path. */
static prt_rc_t study_figure(const study_t *st, prt_err_t *err)
{
    float *ref = malloc((size_t)st->cam.width * st->cam.height * 3 * sizeof *ref);
    if (!ref) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the figure");
    for (size_t i = 0; i < (size_t)st->cam.width * st->cam.height; i++)
        memcpy(ref + 3 * i, st->refs[0] + 6 * i, 3 * sizeof *ref); /* the diffuse layer */
    prt_panel_study_t p = {.width = (int)st->cam.width, .height = (int)st->cam.height,
                           .coverage = st->lay.coverage, .reference = ref, .spp = st->spp,
                           .nimages = st->nshown, .images = (const float *const *)st->shown,
                           .image_degrees = st->shown_degree, .image_errors = st->shown_err,
                           .nrows = st->rows, .degrees = st->degree, .diffuse = st->err[0],
                           .specular = st->err[1], .net = st->net[0], .noise = st->noise_row[0]};
    prt_rc_t rc = prt_panel_study(&p, st->figure_path, err);
    free(ref);
    if (!rc) printf("study: wrote %s\n", st->figure_path);
    return rc;
}

static void study_free(study_t *st)
{
    for (size_t k = 0; k < st->nshown; k++) free(st->shown[k]);
    prt_shade_layers_free(&st->lay);
    prt_envmap_destroy(&st->env);
    farm_plan_clear(&st->plan);
    free(st->msg.pixels);
    free(st->pixels);
    free(st->refs[0]);
    free(st->refs[1]);
    free(st->light);
    free(st->coeffs);
}

int cmd_study(int argc, char **argv)
{
    study_t st = {.spp = 256, .lo = 1, .hi = 12, .seed = 1, .sampler = PRT_REFERENCE_OWEN_SOBOL};
    image_opts_init(&st.r);
    st.r.out_path = "(none)";
    bake_opts_init(&st.o);
    int code = image_command_parse("study", argc, argv, usage, study_option, &st, &st.r, &st.o);
    if (code >= 0) return code;
    code = 1;
    prt_err_t err = {0};
    bake_report_t rep = {0};
    double t0 = prt_clock_s();
    if (study_prepare(&st, &err) || (st.figure_path && study_figure_prepare(&st, &err)) ||
        study_references(&st, &err))
        goto fail;
    /* One bake at the highest degree: its coefficients serve every lower one. */
    double tb = prt_clock_s();
    if (bake_run("study", &st.o, &st.plan, true, &st.trace, NULL, &rep, &err)) goto fail;
    double bake_s = rep.reused_jobs == rep.jobs ? 0 : prt_clock_s() - tb;
    printf("%-7s %-12s %-15s %-16s %-12s %-13s %-13s %s\n", "degree", "coefficients",
           "diffuse_relerr", "specular_relerr", "diffuse_net", "specular_net", "bake_seconds",
           "relight_seconds");
    for (long L = st.lo; L <= st.hi; L++)
        if (study_degree(&st, L, L == st.lo ? bake_s : 0.0, &err)) goto fail;
    printf("study: reference noise: diffuse %.6f specular %.6f (relative, from two seeds)\n",
           st.noise[0], st.noise[1]);
    long rise, floor = study_floor(&st, &rise);
    if (st.plot_path && study_plot(&st, &err)) goto fail;
    if (st.figure_path && study_figure(&st, &err)) goto fail;
    printf("study: degrees=%ld-%ld spp=%ld diffuse_noise=%.6f specular_noise=%.6f "
           "floor_degree=%ld rise_degree=%ld seconds=%.3f\n", st.lo, st.hi, st.spp, st.noise[0],
           st.noise[1], floor, rise, prt_clock_s() - t0);
    fflush(stdout);
    code = 0;
fail:
    if (code) fprintf(stderr, "prt-coordinator study: %s\n", err.msg);
    study_free(&st);
    return code;
}
