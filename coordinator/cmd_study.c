/* cmd_study.c: `prt-coordinator study`: how far the SH images are from the ground truth, and
 * how that distance falls as the degree grows. Renders the reference once (two seeds, so its
 * own noise is measured too), bakes once at the highest degree (whose coefficients serve every
 * lower one), then at each degree relights and compares the diffuse and specular layers with
 * the reference over the covered pixels; prints a table and draws it (common/io/plot.h). */
#include "runtime.h"
#include "clock.h"
#include "cli.h"
#include "commands.h"
#include "farm.h"
#include "image_opts.h"

#include "cache.h"
#include "envmap.h"
#include "plot.h"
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
            "  --plot FILE.png     draw the table\n"
            "  (--out is not needed; --env, --mesh and the camera, material and farm options are\n"
            "   those of render)\n"
            "%s%s"
            "\n"
            "The table has a row a degree: degree, coefficients, diffuse and specular relative\n"
            "errors, the same net of the reference's noise (sqrt(err^2 - noise^2): the noise\n"
            "is independent of the SH image, so it adds to the squared error), bake seconds\n"
            "(the one bake, on the first row; 0 when cached), relight seconds (projection,\n"
            "A(e), light, shading). The last line printed is always\n"
            "  study: degrees=A-B spp=K diffuse_noise=D specular_noise=S seconds=T\n",
            PRT_MAX_DEGREE, image_opts_usage(), bake_opts_usage());
}

/* Relative L2 error of layer (0 diffuse, 1 specular) of a (3 floats a pixel) against the
 * reference b (6 floats a pixel: diffuse, specular) over the covered pixels. */
static double relerr(const float *a, int a_stride, int a_off, const float *b, int layer,
                     const float *coverage, size_t P)
{
    double d2 = 0, b2 = 0;
    for (size_t i = 0; i < P; i++) {
        if (!(coverage[i] > 0.5f)) continue;
        for (int c = 0; c < 3; c++) {
            double x = a[(size_t)a_stride * i + (size_t)a_off + (size_t)c];
            double y = b[6 * i + 3 * (size_t)layer + (size_t)c];
            d2 += (x - y) * (x - y);
            b2 += y * y;
        }
    }
    return b2 > 0 ? sqrt(d2 / b2) : (d2 > 0 ? INFINITY : 0);
}

int cmd_study(int argc, char **argv)
{
    image_opts_t r;
    image_opts_init(&r);
    r.out_path = "(none)";
    bake_opts_t o;
    bake_opts_init(&o);
    long spp = 256, lo = 1, hi = 12;
    uint64_t seed = 1;
    const char *plot_path = NULL;
    prt_err_t err = {0};
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        const char *a = argv[i];
        int k = 0;
        if (!strcmp(a, "--spp") || !strcmp(a, "--seed") || !strcmp(a, "--degrees") ||
            !strcmp(a, "--orders") || !strcmp(a, "--plot")) {
            const char *v = cli_value(argc, argv, &i, &err);
            prt_rc_t rc = v ? PRT_OK : PRT_ERR_ARG;
            if (v && !strcmp(a, "--spp")) rc = cli_parse_long(a, v, 1, PRT_REFERENCE_MAX_SPP, &spp, &err);
            else if (v && !strcmp(a, "--seed")) rc = cli_parse_u64(a, v, &seed, &err);
            else if (v && (!strcmp(a, "--degrees") || !strcmp(a, "--orders")))
                rc = cli_parse_range(a, v, 1, PRT_MAX_DEGREE, &lo, &hi, &err);
            else if (v) plot_path = v;
            k = rc ? -1 : 1;
        } else if (!strcmp(a, "--out") || !strcmp(a, "--png")) {
            prt_err_set(&err, PRT_ERR_ARG, "%s: the study writes no image (use render or reference)", a);
            k = -1;
        }
        if (k == 0) k = image_opts_option(&r, argc, argv, &i, &err);
        if (k == 0) k = bake_opts_option(&o, argc, argv, &i, &err);
        if (k == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
        if (k <= 0) {
            fprintf(stderr, "prt-coordinator study: %s\n", err.msg);
            return 2;
        }
    }
    if (bake_opts_finish(&o, &err) || image_opts_finish(&r, &err)) {
        fprintf(stderr, "prt-coordinator study: %s\n", err.msg);
        return 2;
    }

    int code = 1;
    double t0 = prt_clock_s();
    farm_plan_t plan = {0};
    farm_trace_t trace;
    farm_reference_t ref;
    prt_msg_envmap_t msg = {0};
    prt_envmap_t *env = NULL;
    prt_cache_t *cache = NULL;
    prt_shade_ctx_t *ctx = NULL;
    prt_relight_t *relight = NULL;
    prt_shade_layers_t lay = {0};
    prt_trace_pixel_t *pixels = NULL;
    float *refs[2] = {NULL, NULL}, *light = NULL;
    double *coeffs = NULL;
    bake_report_t rep = {0};
    size_t n_degrees = (size_t)(hi - lo + 1);
    double degrees[STUDY_MAX_DEGREES], err_d[STUDY_MAX_DEGREES], err_s[STUDY_MAX_DEGREES];
    double noise_d[STUDY_MAX_DEGREES], noise_s[STUDY_MAX_DEGREES];
    double net_d[STUDY_MAX_DEGREES], net_s[STUDY_MAX_DEGREES];

    if (image_load_env(&r, &msg, &env, &err)) goto fail;
    o.set.degree = hi;
    if (farm_plan_make(&o.set, &plan, &err)) goto fail;
    prt_camera_t cam;
    if (image_opts_camera(&r, plan.mesh, &cam, &err) ||
        farm_trace_make(&plan, &o.set, &cam, &trace, &err))
        goto fail;
    size_t V = plan.mesh->vertex_count, P = (size_t)cam.width * cam.height;
    size_t band = (size_t)cam.width * FARM_TRACE_ROWS;
    pixels = malloc(P * sizeof *pixels);
    refs[0] = malloc(P * 6 * sizeof(float));
    refs[1] = malloc(P * 6 * sizeof(float));
    size_t Nmax = (size_t)(hi + 1) * (size_t)(hi + 1);
    light = malloc(V * 3 * Nmax * sizeof *light);
    coeffs = malloc(3 * Nmax * sizeof *coeffs);
    if (!pixels || !refs[0] || !refs[1] || !light || !coeffs) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory");
        goto fail;
    }

    /* The reference, twice. */
    for (int k = 0; k < 2; k++) {
        if (farm_reference_make(&plan, &o.set, &cam, &msg, (uint32_t)spp, r.shininess, seed + (uint64_t)k,
                                &ref, &err) ||
            bake_run("study", &o, &plan, false, &trace, &ref, &rep, &err) ||
            prt_cache_open(o.set.cache_path, PRT_CACHE_READONLY, &cache, &err))
            goto fail;
        if (prt_cache_read_all(cache, ref.key, refs[k], band * 6 * sizeof(float), P * 6 * sizeof(float)) ||
            (k == 0 && prt_cache_read_all(cache, trace.key, pixels, band * sizeof *pixels,
                                          P * sizeof *pixels))) {
            prt_err_set(&err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
            goto fail;
        }
        prt_cache_close(&cache);
        printf("study: reference seed=%llu spp=%ld seconds=%.3f%s\n",
               (unsigned long long)(seed + (uint64_t)k), spp, rep.seconds,
               rep.ref_reused == rep.ref_jobs ? " (cached)" : "");
    }
    /* Coverage from the shading of the trace (as render has it). */
    if (image_geometry_layers(plan.mesh, pixels, &cam, (int)r.threads, &lay, &err)) goto fail;
    /* The reference's own noise: two seeds differ by sqrt(2) times it. */
    double nd = relerr(refs[1], 6, 0, refs[0], 0, lay.coverage, P) / sqrt(2.0);
    double ns = relerr(refs[1], 6, 3, refs[0], 1, lay.coverage, P) / sqrt(2.0);
    /* One bake at the highest degree: its coefficients serve every lower one. */
    double tb = prt_clock_s();
    if (bake_run("study", &o, &plan, true, &trace, NULL, &rep, &err)) goto fail;
    double bake_s = rep.reused_jobs == rep.jobs ? 0 : prt_clock_s() - tb;

    printf("%-7s %-12s %-15s %-16s %-12s %-13s %-13s %s\n", "degree", "coefficients",
           "diffuse_relerr", "specular_relerr", "diffuse_net", "specular_net", "bake_seconds",
           "relight_seconds");
    for (long L = lo; L <= hi; L++) {
        double tr = prt_clock_s();
        size_t N = prt_sh_count((int)L);
        if (prt_envmap_project_auto(env, (int)L, coeffs, &err) ||
            !(relight = prt_relight_new((int)L, coeffs, &err)) ||
            prt_cache_open(o.set.cache_path, PRT_CACHE_READONLY, &cache, &err) ||
            image_vertex_light(cache, &plan, relight, (int)r.threads, light, &err))
            goto fail;
        prt_cache_close(&cache);
        prt_relight_destroy(&relight);
        if (!(ctx = prt_shade_ctx_new((int)L, r.shininess, &err)) ||
            prt_shade_tile(ctx, plan.mesh, light, pixels, (int)r.threads, &lay, &err))
            goto fail;
        prt_shade_ctx_destroy(&ctx);
        double relight_s = prt_clock_s() - tr;
        size_t j = (size_t)(L - lo);
        degrees[j] = (double)L;
        err_d[j] = relerr(lay.diffuse, 3, 0, refs[0], 0, lay.coverage, P);
        err_s[j] = relerr(lay.specular, 3, 0, refs[0], 1, lay.coverage, P);
        noise_d[j] = nd;
        noise_s[j] = ns;
        /* The reference's noise is independent of the SH image, so the expected squared error is
         * the SH image's own plus the noise's: the net error removes the latter. */
        net_d[j] = sqrt(fmax(0, err_d[j] * err_d[j] - nd * nd));
        net_s[j] = sqrt(fmax(0, err_s[j] * err_s[j] - ns * ns));
        printf("%-7ld %-12zu %-15.6f %-16.6f %-12.6f %-13.6f %-13.3f %.3f\n", L, N, err_d[j],
               err_s[j], net_d[j], net_s[j], L == lo ? bake_s : 0.0, relight_s);
        fflush(stdout);
    }
    printf("study: reference noise: diffuse %.6f specular %.6f (relative, from two seeds)\n", nd, ns);

    if (plot_path) {
        prt_plot_t *pl = prt_plot_new(900, 600);
        if (!pl) {
            prt_err_set(&err, PRT_ERR_NOMEM, "out of memory for the plot");
            goto fail;
        }
        char title[128];
        snprintf(title, sizeof title, "SH image vs reference (%ld spp)", spp);
        prt_plot_title(pl, title);
        prt_plot_xlabel(pl, "SH degree L");
        prt_plot_ylabel(pl, "relative L2 error");
        prt_plot_logy(pl, true);
        prt_rc_t rc = prt_plot_series(pl, "diffuse", n_degrees, degrees, err_d, &err);
        if (!rc) rc = prt_plot_series(pl, "specular", n_degrees, degrees, err_s, &err);
        if (!rc) rc = prt_plot_series(pl, "diffuse, net of the noise", n_degrees, degrees, net_d, &err);
        if (!rc) rc = prt_plot_series(pl, "specular, net of the noise", n_degrees, degrees, net_s, &err);
        if (!rc) rc = prt_plot_series(pl, "reference noise, diffuse", n_degrees, degrees, noise_d, &err);
        if (!rc) rc = prt_plot_series(pl, "reference noise, specular", n_degrees, degrees, noise_s, &err);
        if (!rc) rc = prt_plot_write_png(pl, plot_path, &err);
        prt_plot_destroy(&pl);
        if (rc) goto fail;
    }
    printf("study: degrees=%ld-%ld spp=%ld diffuse_noise=%.6f specular_noise=%.6f seconds=%.3f\n",
           lo, hi, spp, nd, ns, prt_clock_s() - t0);
    fflush(stdout);
    code = 0;
fail:
    if (code) fprintf(stderr, "prt-coordinator study: %s\n", err.msg);
    prt_cache_close(&cache);
    prt_shade_ctx_destroy(&ctx);
    prt_relight_destroy(&relight);
    prt_shade_layers_free(&lay);
    prt_envmap_destroy(&env);
    farm_plan_clear(&plan);
    free(msg.pixels);
    free(pixels);
    free(refs[0]);
    free(refs[1]);
    free(light);
    free(coeffs);
    return code;
}
