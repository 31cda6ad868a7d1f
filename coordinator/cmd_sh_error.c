/* cmd_sh_error.c: the sh-error study. How well does a sampling pattern with a projection
 * method (quadrature or least squares) reproduce a function on the sphere, degree by degree,
 * against the best any method can do (the exact projection)? METHOD.md section 3. */
#include "cli.h"
#include "commands.h"

#include "envmap.h"
#include "project.h"
#include "rng.h"
#include "sampling.h"
#include "sh.h"
#include "zonal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TEST_DIRECTIONS 100000
#define TEST_SEED 20261212u

enum fn_kind { FN_HEMISPHERE, FN_BANDLIMITED, FN_ENV };

/* The function under study and what it needs to be evaluated. */
typedef struct study_fn {
    enum fn_kind kind;        /* which function */
    int band_degree;          /* bandlimited: its degree */
    uint64_t band_seed;       /* bandlimited: seed of its coefficients */
    double *band_coeffs;      /* bandlimited: (band_degree+1)^2 coefficients */
    prt_sh_table_t *table;    /* bandlimited: recursion table at band_degree */
    prt_envmap_t *env;        /* env: the map */
    const char *env_path;     /* env: its file */
} study_fn_t;

/* The largest degree of a bandlimited function: its basis row lives on the stack of each
 * evaluation (1.3 MB at 400), so evaluation is reentrant and may run on any thread. */
#define BAND_MAX_DEGREE 400

static double fn_eval(const double dir[3], void *ctx)
{
    study_fn_t *f = ctx;
    switch (f->kind) {
    case FN_HEMISPHERE:
        /* 1 where t < pi/2, 0 where t > pi/2, and the mean 1/2 on the equator itself: the
         * same L2 function as "1 where t <= pi/2", but a quadrature node that falls exactly
         * on the jump (Z-P with an odd ring count has a ring at z = 0) must take the value
         * the SH series converges to there, not one side of it. */
        return dir[2] > 0.0 ? 1.0 : dir[2] < 0.0 ? 0.0 : 0.5;
    case FN_BANDLIMITED: {
        size_t N = prt_sh_count(f->band_degree);
        double y[N];
        prt_sh_eval_with(f->table, f->band_degree, dir, y);
        double s = 0.0;
        for (size_t i = 0; i < N; i++) s += f->band_coeffs[i] * y[i];
        return s;
    }
    case FN_ENV:
        return prt_envmap_luminance(f->env, dir);
    }
    return NAN;
}

static void usage(FILE *out)
{
    fprintf(out,
        "usage: prt-coordinator sh-error --function F --pattern P --samples M\n"
        "                                [--methods quad,qr] [--degrees A-B] [--format text|csv]\n"
        "                                [--dominance] [--seed S]\n"
        "\n"
        "Projects F onto spherical harmonics with pattern P of about M points by each method,\n"
        "for every degree A..B, and prints the relative L2 error measured at %d seeded random\n"
        "directions, with a last row 'optimum': the error of the exact projection.\n"
        "\n"
        "  --function F   hemisphere            1 where t <= pi/2, else 0 (exact optimum in closed form)\n"
        "                 bandlimited:L:SEED    random normal coefficients up to degree L\n"
        "                 env:FILE.exr          luminance of a lat-long EXR environment map\n"
        "  --pattern P    elon | elat | uni | zp | mc | fibonacci\n"
        "  --samples M    target point count; grids round it (the count used is printed)\n"
        "  --methods      comma list of quad (quadrature with the pattern's weights) and qr\n"
        "                 (least squares by QR); default quad,qr\n"
        "  --degrees A-B  degrees to study, 0 <= A <= B <= %d; default 3-10\n"
        "  --format       text (a table, degrees as columns) or csv (method,degree,relerr)\n"
        "  --dominance    also print the pattern's diagonal dominance at degree B\n"
        "  --seed S       seed of the mc pattern (default 1)\n",
        TEST_DIRECTIONS, PRT_SH_MAX_DEGREE);
}

/* Parses F into f; returns PRT_OK or PRT_ERR_ARG / an envmap error. */
static prt_rc_t parse_function(const char *s, study_fn_t *f, prt_err_t *err)
{
    if (!strcmp(s, "hemisphere")) {
        f->kind = FN_HEMISPHERE;
        return PRT_OK;
    }
    if (!strncmp(s, "bandlimited:", 12)) {
        char buf[128];
        snprintf(buf, sizeof buf, "%s", s + 12);
        char *colon = strchr(buf, ':');
        if (!colon)
            return prt_err_set(err, PRT_ERR_ARG, "--function: '%s' is not bandlimited:L:SEED", s);
        *colon = '\0';
        long L;
        prt_rc_t rc = cli_parse_long("--function bandlimited degree", buf, 0, BAND_MAX_DEGREE, &L, err);
        if (rc) return rc;
        rc = cli_parse_u64("--function bandlimited seed", colon + 1, &f->band_seed, err);
        if (rc) return rc;
        f->kind = FN_BANDLIMITED;
        f->band_degree = (int)L;
        size_t N = prt_sh_count(f->band_degree);
        f->band_coeffs = malloc(N * sizeof *f->band_coeffs);
        f->table = prt_sh_table_new(f->band_degree);
        if (!f->band_coeffs || !f->table) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        prt_rng_t rng;
        prt_rng_seed(&rng, f->band_seed);
        for (size_t i = 0; i < N; i++) f->band_coeffs[i] = prt_rng_normal(&rng);
        return PRT_OK;
    }
    if (!strncmp(s, "env:", 4)) {
        f->kind = FN_ENV;
        f->env_path = s + 4;
        return prt_envmap_load(f->env_path, PRT_ENV_LATLONG, &f->env, err);
    }
    return prt_err_set(err, PRT_ERR_ARG,
                       "--function: unknown function '%s' (hemisphere, bandlimited:L:SEED, env:FILE.exr)", s);
}

/* The exact projection of f at degree L into c ((L+1)^2 values). For the hemisphere the
 * closed form (zonal coefficients of max(0,x)^0, only m = 0); for a band-limited function its
 * own coefficients, truncated; for a map a dense Gauss-Legendre product rule (2 rings a map
 * row, at least 2(L+1), so the rule is exact for the band and does not alias the map). */
static prt_rc_t optimum_coeffs(study_fn_t *f, int L, double *c, prt_err_t *err)
{
    size_t N = prt_sh_count(L);
    memset(c, 0, N * sizeof *c);
    switch (f->kind) {
    case FN_HEMISPHERE: {
        double *g = malloc(((size_t)L + 1) * sizeof *g);
        if (!g) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        prt_rc_t rc = prt_zonal_power_cosine(L, 0.0, g, err);
        for (int l = 0; rc == PRT_OK && l <= L; l++) c[prt_sh_index(l, 0)] = g[l];
        free(g);
        return rc;
    }
    case FN_BANDLIMITED: {
        size_t Nb = prt_sh_count(f->band_degree);
        memcpy(c, f->band_coeffs, (N < Nb ? N : Nb) * sizeof *c);
        return PRT_OK;
    }
    case FN_ENV: {
        size_t rings = 2 * (size_t)prt_envmap_height(f->env);
        if (rings < 2 * ((size_t)L + 1)) rings = 2 * ((size_t)L + 1);
        prt_samples_t s = {0};
        prt_rc_t rc = prt_samples_gauss_product(rings, 2 * rings, &s, err);
        double *v = NULL;
        if (rc) goto done;
        v = malloc(s.count * sizeof *v);
        if (!v) {
            rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
            goto done;
        }
        rc = prt_sphfun_eval_many(fn_eval, f, PRT_SPHFUN_REENTRANT, s.count, s.dirs, v, err);
        if (rc == PRT_OK) rc = prt_project_quad(L, &s, v, c, err);
    done:
        free(v);
        prt_samples_free(&s);
        return rc;
    }
    }
    return PRT_ERR_INTERNAL;
}

int cmd_sh_error(int argc, char **argv)
{
    prt_err_t err = {0};
    const char *function = NULL, *pattern_name = NULL, *format = "text";
    const char *methods = "quad,qr", *degrees = "3-10";
    long samples = 0, A = 0, B = 0;
    uint64_t seed = 1;
    int dominance = 0;
    prt_pattern_t pattern;

    for (int i = 1; i < argc; i++) {
        const char *o = argv[i], *v = NULL;
        if (!strcmp(o, "--help") || !strcmp(o, "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(o, "--dominance")) {
            dominance = 1;
            continue;
        }
        if (!strcmp(o, "--function") || !strcmp(o, "--pattern") || !strcmp(o, "--samples") ||
            !strcmp(o, "--methods") || !strcmp(o, "--degrees") || !strcmp(o, "--format") ||
            !strcmp(o, "--seed")) {
            if (!(v = cli_value(argc, argv, &i, &err))) goto usage_error;
        } else {
            prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s'", o);
            goto usage_error;
        }
        if (!strcmp(o, "--function")) function = v;
        else if (!strcmp(o, "--pattern")) pattern_name = v;
        else if (!strcmp(o, "--samples")) {
            if (cli_parse_long(o, v, 1, 100000000, &samples, &err)) goto usage_error;
        } else if (!strcmp(o, "--methods")) methods = v;
        else if (!strcmp(o, "--degrees")) degrees = v;
        else if (!strcmp(o, "--format")) format = v;
        else if (!strcmp(o, "--seed")) {
            if (cli_parse_u64(o, v, &seed, &err)) goto usage_error;
        }
    }
    if (!function || !pattern_name || !samples) {
        prt_err_set(&err, PRT_ERR_ARG, "--function, --pattern and --samples are required");
        goto usage_error;
    }
    if (prt_pattern_parse(pattern_name, &pattern, &err)) goto usage_error;
    if (cli_parse_range("--degrees", degrees, 0, PRT_SH_MAX_DEGREE, &A, &B, &err)) goto usage_error;
    if (strcmp(format, "text") && strcmp(format, "csv")) {
        prt_err_set(&err, PRT_ERR_ARG, "--format: '%s' is neither text nor csv", format);
        goto usage_error;
    }
    int use_quad = 0, use_qr = 0;
    {
        char buf[64];
        snprintf(buf, sizeof buf, "%s", methods);
        for (char *t = strtok(buf, ","); t; t = strtok(NULL, ",")) {
            if (!strcmp(t, "quad")) use_quad = 1;
            else if (!strcmp(t, "qr")) use_qr = 1;
            else {
                prt_err_set(&err, PRT_ERR_ARG, "--methods: unknown method '%s' (quad, qr)", t);
                goto usage_error;
            }
        }
        if (!use_quad && !use_qr) {
            prt_err_set(&err, PRT_ERR_ARG, "--methods: no method given (quad, qr)");
            goto usage_error;
        }
    }

    int status = 1;
    study_fn_t fn = {0};
    prt_samples_t s = {0};
    prt_errtest_t *test = NULL;
    int ndeg = (int)(B - A + 1), nmethods = use_quad + use_qr + 1;
    size_t NB = prt_sh_count((int)B);
    double *values = NULL, *all = NULL, *relerr = NULL, *quad = NULL;
    int *set_degree = NULL;
    const double **set_coeffs = NULL;

    if (parse_function(function, &fn, &err)) goto fail;
    if (prt_samples_make(pattern, (size_t)samples, seed, &s, &err)) goto fail;
    if (use_qr && s.count < NB) {
        prt_err_set(&err, PRT_ERR_ARG,
                    "--samples: %zu %s points are too few for least squares at degree %ld "
                    "(needs at least %zu)", s.count, prt_pattern_name(pattern), B, NB);
        goto fail;
    }
    values = malloc(s.count * sizeof *values);
    size_t nsets = (size_t)ndeg * nmethods;
    all = calloc(nsets * NB, sizeof *all);
    relerr = malloc(nsets * sizeof *relerr);
    set_degree = malloc(nsets * sizeof *set_degree);
    set_coeffs = malloc(nsets * sizeof *set_coeffs);
    quad = malloc(NB * sizeof *quad);
    if (!values || !all || !relerr || !set_degree || !set_coeffs || !quad) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory for %zu coefficient sets", nsets);
        goto fail;
    }
    if (prt_sphfun_eval_many(fn_eval, &fn, PRT_SPHFUN_REENTRANT, s.count, s.dirs, values, &err))
        goto fail;

    /* Set k = method * ndeg + (degree - A); method order: quad, qr, optimum. */
    int mrow = 0;
    if (use_quad) {
        /* Quadrature coefficients do not depend on the truncation: project once at B. */
        if (prt_project_quad((int)B, &s, values, quad, &err)) goto fail;
        for (int d = 0; d < ndeg; d++)
            memcpy(all + ((size_t)mrow * ndeg + d) * NB, quad, prt_sh_count((int)A + d) * sizeof *quad);
        mrow++;
    }
    if (use_qr) {
        for (int d = 0; d < ndeg; d++)
            if (prt_project_lsq((int)A + d, &s, values, all + ((size_t)mrow * ndeg + d) * NB, &err))
                goto fail;
        mrow++;
    }
    if (optimum_coeffs(&fn, (int)B, quad, &err)) goto fail;
    for (int d = 0; d < ndeg; d++)
        memcpy(all + ((size_t)mrow * ndeg + d) * NB, quad, prt_sh_count((int)A + d) * sizeof *quad);
    for (size_t k = 0; k < nsets; k++) {
        set_degree[k] = (int)A + (int)(k % ndeg);
        set_coeffs[k] = all + k * NB;
    }

    test = prt_errtest_new_ex(TEST_DIRECTIONS, TEST_SEED, fn_eval, &fn, PRT_SPHFUN_REENTRANT, &err);
    if (!test) goto fail;
    if (prt_errtest_relerr(test, nsets, set_degree, set_coeffs, relerr, &err)) goto fail;

    const char *names[3];
    int nm = 0;
    if (use_quad) names[nm++] = "quad";
    if (use_qr) names[nm++] = "qr";
    names[nm++] = "optimum";
    if (!strcmp(format, "csv")) {
        printf("method,degree,relerr\n");
        for (int m = 0; m < nm; m++)
            for (int d = 0; d < ndeg; d++)
                printf("%s,%d,%.6e\n", names[m], (int)A + d, relerr[m * ndeg + d]);
    } else {
        printf("sh-error: function=%s pattern=%s samples=%zu (target %ld) test_directions=%d\n",
               function, prt_pattern_name(pattern), s.count, samples, TEST_DIRECTIONS);
        printf("%-8s", "degree");
        for (int d = 0; d < ndeg; d++) printf(" %11d", (int)A + d);
        printf("\n");
        for (int m = 0; m < nm; m++) {
            printf("%-8s", names[m]);
            for (int d = 0; d < ndeg; d++) {
                double e = relerr[m * ndeg + d];
                printf(e >= 1e-3 || e == 0.0 ? " %11.6f" : " %11.3e", e);
            }
            printf("\n");
        }
    }
    if (dominance) {
        double dmax;
        if (prt_dominance((int)B, &s, &dmax, &err)) goto fail;
        if (!strcmp(format, "csv")) printf("dominance,%ld,%.6e\n", B, dmax);
        else printf("dominance: degree=%ld d_max=%.6e\n", B, dmax);
    }
    status = 0;
fail:
    if (status) {
        fprintf(stderr, "sh-error: %s\n", err.msg);
        if (err.rc == PRT_ERR_ARG) status = 2; /* a bad command line, not a failed study */
    }
    prt_errtest_destroy(&test);
    prt_samples_free(&s);
    prt_envmap_destroy(&fn.env);
    prt_sh_table_destroy(&fn.table);
    free(fn.band_coeffs);
    free(values);
    free(all);
    free(relerr);
    free(set_degree);
    free(set_coeffs);
    free(quad);
    return status;

usage_error:
    fprintf(stderr, "sh-error: %s (try --help)\n", err.msg);
    return 2;
}
