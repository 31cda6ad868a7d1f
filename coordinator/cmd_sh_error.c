/* cmd_sh_error.c: the sh-error study. How well does a sampling pattern with a projection
 * method (quadrature or least squares) reproduce a function on the sphere, degree by degree,
 * against the best any method can do (the exact projection)? METHOD.md section 3. */
#include "cli.h"
#include "commands.h"
#include "sh_error.h"

#include "env_load.h"
#include "envmap.h"
#include "project.h"
#include "rng.h"
#include "sampling.h"
#include "sh.h"
#include "zonal.h"

#include <math.h>
#include <stdbool.h>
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
        return env_load(f->env_path, PRT_ENV_LATLONG, &f->env, err);
    }
    return prt_err_set(err, PRT_ERR_ARG,
                       "--function: unknown function '%s' (hemisphere, bandlimited:L:SEED, env:FILE.exr)", s);
}

/* One channel of a map (-1: its luminance, as fn_eval takes it), for the projection. */
typedef struct env_channel {
    const prt_envmap_t *env; /* the map */
    int channel;             /* -1 luminance, 0 1 2: R G B */
} env_channel_t;

static double env_channel_eval(const double dir[3], void *ctx)
{
    const env_channel_t *e = ctx;
    if (e->channel < 0) return prt_envmap_luminance(e->env, dir);
    float rgb[3];
    prt_envmap_sample(e->env, dir, rgb);
    return rgb[e->channel];
}

/* A map's exact projection: a dense Gauss-Legendre product rule (2 rings a map row, at least
 * 2(L+1), so the rule is exact for the band and does not alias the map). */
prt_rc_t sh_error_env_coeffs(const prt_envmap_t *env, int L, int channel, double *c,
                             prt_err_t *err)
{
    env_channel_t e = {env, channel};
    size_t rings = 2 * (size_t)prt_envmap_height(env);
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
    rc = prt_sphfun_eval_many(env_channel_eval, &e, PRT_SPHFUN_REENTRANT, s.count, s.dirs, v, err);
    if (rc == PRT_OK) rc = prt_project_quad(L, &s, v, c, err);
done:
    free(v);
    prt_samples_free(&s);
    return rc;
}

prt_rc_t sh_error_env_relerr(const prt_envmap_t *env, size_t n, const int *degrees,
                             double *relerr, prt_err_t *err)
{
    int B = 0;
    for (size_t k = 0; k < n; k++) B = degrees[k] > B ? degrees[k] : B;
    double *c = malloc(prt_sh_count(B) * sizeof *c);
    const double **sets = malloc((n ? n : 1) * sizeof *sets);
    env_channel_t e = {env, -1};
    prt_errtest_t *test = NULL;
    prt_rc_t rc = PRT_OK;
    if (!c || !sets) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        goto done;
    }
    if ((rc = sh_error_env_coeffs(env, B, -1, c, err))) goto done;
    for (size_t k = 0; k < n; k++) sets[k] = c; /* a lower degree is a prefix */
    test = prt_errtest_new_ex(TEST_DIRECTIONS, TEST_SEED, env_channel_eval, &e,
                              PRT_SPHFUN_REENTRANT, err);
    if (!test) rc = err->rc ? err->rc : PRT_ERR_INTERNAL;
    else rc = prt_errtest_relerr(test, n, degrees, sets, relerr, err);
done:
    prt_errtest_destroy(&test);
    free(sets);
    free(c);
    return rc;
}

/* The exact projection of f at degree L into c ((L+1)^2 values). For the hemisphere the
 * closed form (zonal coefficients of max(0,x)^0, only m = 0); for a band-limited function its
 * own coefficients, truncated; for a map sh_error_env_coeffs of its luminance. */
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
    case FN_ENV:
        return sh_error_env_coeffs(f->env, L, -1, c, err);
    }
    return PRT_ERR_INTERNAL;
}

/* The command line. */
typedef struct sh_error_opts {
    const char *function;     /* --function F */
    prt_pattern_t pattern;    /* --pattern P */
    long samples;             /* --samples M */
    bool use_quad, use_qr;    /* --methods */
    long A, B;                /* --degrees A-B */
    bool csv;                 /* --format csv (else text) */
    bool dominance;           /* --dominance */
    uint64_t seed;            /* --seed S */
} sh_error_opts_t;

/* The methods of --methods ("quad,qr") into o. PRT_OK or PRT_ERR_ARG with err set. */
static prt_rc_t parse_methods(const char *methods, sh_error_opts_t *o, prt_err_t *err)
{
    char buf[64];
    snprintf(buf, sizeof buf, "%s", methods);
    for (char *t = strtok(buf, ","); t; t = strtok(NULL, ",")) {
        if (!strcmp(t, "quad")) o->use_quad = true;
        else if (!strcmp(t, "qr")) o->use_qr = true;
        else return prt_err_set(err, PRT_ERR_ARG, "--methods: unknown method '%s' (quad, qr)", t);
    }
    if (!o->use_quad && !o->use_qr)
        return prt_err_set(err, PRT_ERR_ARG, "--methods: no method given (quad, qr)");
    return PRT_OK;
}

/* Checks the options together and parses the ones read as text. PRT_OK or PRT_ERR_ARG /
 * the parser's code with err set. */
static prt_rc_t finish_options(const char *pattern_name, const char *methods,
                               const char *degrees, const char *format, sh_error_opts_t *o,
                               prt_err_t *err)
{
    if (!o->function || !pattern_name || !o->samples)
        return prt_err_set(err, PRT_ERR_ARG, "--function, --pattern and --samples are required");
    prt_rc_t rc = prt_pattern_parse(pattern_name, &o->pattern, err);
    if (!rc) rc = cli_parse_range("--degrees", degrees, 0, PRT_SH_MAX_DEGREE, &o->A, &o->B, err);
    if (rc) return rc;
    if (strcmp(format, "text") && strcmp(format, "csv"))
        return prt_err_set(err, PRT_ERR_ARG, "--format: '%s' is neither text nor csv", format);
    o->csv = !strcmp(format, "csv");
    return parse_methods(methods, o, err);
}

/* The command line into o: -1 to go on, else the exit code (0 after --help, 2 for a bad
 * command line, its error printed). */
static int parse_options(int argc, char **argv, sh_error_opts_t *o)
{
    prt_err_t err = {0};
    const char *pattern_name = NULL, *format = "text", *methods = "quad,qr", *degrees = "3-10";
    *o = (sh_error_opts_t){.seed = 1};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "--dominance")) {
            o->dominance = true;
            continue;
        }
        if (!strcmp(a, "--function") || !strcmp(a, "--pattern") || !strcmp(a, "--samples") ||
            !strcmp(a, "--methods") || !strcmp(a, "--degrees") || !strcmp(a, "--format") ||
            !strcmp(a, "--seed")) {
            if (!(v = cli_value(argc, argv, &i, &err))) goto usage_error;
        } else {
            prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s'", a);
            goto usage_error;
        }
        if (!strcmp(a, "--function")) o->function = v;
        else if (!strcmp(a, "--pattern")) pattern_name = v;
        else if (!strcmp(a, "--samples")) {
            if (cli_parse_long(a, v, 1, 100000000, &o->samples, &err)) goto usage_error;
        } else if (!strcmp(a, "--methods")) methods = v;
        else if (!strcmp(a, "--degrees")) degrees = v;
        else if (!strcmp(a, "--format")) format = v;
        else if (cli_parse_u64(a, v, &o->seed, &err)) goto usage_error;
    }
    if (finish_options(pattern_name, methods, degrees, format, o, &err)) goto usage_error;
    return -1;
usage_error:
    fprintf(stderr, "sh-error: %s (try --help)\n", err.msg);
    return 2;
}

/* The study: the function, the pattern's points, the coefficient sets of every method and
 * degree (set k = method * ndeg + (degree - A); methods in the order quad, qr, optimum) and
 * their errors. */
typedef struct sh_error {
    study_fn_t fn;              /* the function */
    prt_samples_t s;            /* the pattern's points */
    int ndeg, nmethods;         /* degrees A..B, methods with the optimum */
    size_t NB, nsets;           /* coefficients at degree B, coefficient sets */
    double *values;             /* the function at the points */
    double *all;                /* nsets x NB coefficients */
    double *relerr;             /* the error of each set */
    double *quad;               /* NB coefficients: quadrature, then the optimum */
    int *set_degree;            /* each set's degree */
    const double **set_coeffs;  /* each set's coefficients (into all) */
} sh_error_t;

/* The function, the points (enough of them for least squares), the buffers and the function's
 * values at the points. */
static prt_rc_t sh_error_prepare(const sh_error_opts_t *o, sh_error_t *st, prt_err_t *err)
{
    st->ndeg = (int)(o->B - o->A + 1);
    st->nmethods = o->use_quad + o->use_qr + 1;
    st->NB = prt_sh_count((int)o->B);
    st->nsets = (size_t)st->ndeg * (size_t)st->nmethods;
    prt_rc_t rc = parse_function(o->function, &st->fn, err);
    if (!rc) rc = prt_samples_make(o->pattern, (size_t)o->samples, o->seed, &st->s, err);
    if (rc) return rc;
    if (o->use_qr && st->s.count < st->NB)
        return prt_err_set(err, PRT_ERR_ARG,
                           "--samples: %zu %s points are too few for least squares at degree %ld "
                           "(needs at least %zu)", st->s.count, prt_pattern_name(o->pattern), o->B,
                           st->NB);
    st->values = malloc(st->s.count * sizeof *st->values);
    st->all = calloc(st->nsets * st->NB, sizeof *st->all);
    st->relerr = malloc(st->nsets * sizeof *st->relerr);
    st->set_degree = malloc(st->nsets * sizeof *st->set_degree);
    st->set_coeffs = malloc(st->nsets * sizeof *st->set_coeffs);
    st->quad = malloc(st->NB * sizeof *st->quad);
    if (!st->values || !st->all || !st->relerr || !st->set_degree || !st->set_coeffs || !st->quad)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu coefficient sets", st->nsets);
    return prt_sphfun_eval_many(fn_eval, &st->fn, PRT_SPHFUN_REENTRANT, st->s.count, st->s.dirs,
                                st->values, err);
}

/* Copies the degree-B coefficients st->quad, truncated, into every degree of method row. */
static void fill_truncations(const sh_error_opts_t *o, sh_error_t *st, int row)
{
    for (int d = 0; d < st->ndeg; d++)
        memcpy(st->all + ((size_t)row * st->ndeg + d) * st->NB, st->quad,
               prt_sh_count((int)o->A + d) * sizeof *st->quad);
}

/* Every method's coefficient sets, then their errors at the test directions. */
static prt_rc_t sh_error_measure(const sh_error_opts_t *o, sh_error_t *st, prt_err_t *err)
{
    int row = 0;
    prt_rc_t rc;
    if (o->use_quad) {
        /* Quadrature coefficients do not depend on the truncation: project once at B. */
        if ((rc = prt_project_quad((int)o->B, &st->s, st->values, st->quad, err))) return rc;
        fill_truncations(o, st, row++);
    }
    if (o->use_qr) {
        for (int d = 0; d < st->ndeg; d++)
            if ((rc = prt_project_lsq((int)o->A + d, &st->s, st->values,
                                      st->all + ((size_t)row * st->ndeg + d) * st->NB, err)))
                return rc;
        row++;
    }
    if ((rc = optimum_coeffs(&st->fn, (int)o->B, st->quad, err))) return rc;
    fill_truncations(o, st, row);
    for (size_t k = 0; k < st->nsets; k++) {
        st->set_degree[k] = (int)o->A + (int)(k % (size_t)st->ndeg);
        st->set_coeffs[k] = st->all + k * st->NB;
    }
    prt_errtest_t *test = prt_errtest_new_ex(TEST_DIRECTIONS, TEST_SEED, fn_eval, &st->fn,
                                             PRT_SPHFUN_REENTRANT, err);
    if (!test) return err->rc ? err->rc : PRT_ERR_INTERNAL;
    rc = prt_errtest_relerr(test, st->nsets, st->set_degree, st->set_coeffs, st->relerr, err);
    prt_errtest_destroy(&test);
    return rc;
}

/* The errors as CSV rows or as a table with the degrees as columns. */
static void sh_error_report(const sh_error_opts_t *o, const sh_error_t *st)
{
    const char *names[3];
    int nm = 0, ndeg = st->ndeg;
    if (o->use_quad) names[nm++] = "quad";
    if (o->use_qr) names[nm++] = "qr";
    names[nm++] = "optimum";
    if (o->csv) {
        printf("method,degree,relerr\n");
        for (int m = 0; m < nm; m++)
            for (int d = 0; d < ndeg; d++)
                printf("%s,%d,%.6e\n", names[m], (int)o->A + d, st->relerr[m * ndeg + d]);
        return;
    }
    printf("sh-error: function=%s pattern=%s samples=%zu (target %ld) test_directions=%d\n",
           o->function, prt_pattern_name(o->pattern), st->s.count, o->samples, TEST_DIRECTIONS);
    printf("%-8s", "degree");
    for (int d = 0; d < ndeg; d++) printf(" %11d", (int)o->A + d);
    printf("\n");
    for (int m = 0; m < nm; m++) {
        printf("%-8s", names[m]);
        for (int d = 0; d < ndeg; d++) {
            double e = st->relerr[m * ndeg + d];
            printf(e >= 1e-3 || e == 0.0 ? " %11.6f" : " %11.3e", e);
        }
        printf("\n");
    }
}

/* The pattern's diagonal dominance at degree B, printed. */
static prt_rc_t sh_error_dominance(const sh_error_opts_t *o, const sh_error_t *st, prt_err_t *err)
{
    double dmax;
    prt_rc_t rc = prt_dominance((int)o->B, &st->s, &dmax, err);
    if (rc) return rc;
    if (o->csv) printf("dominance,%ld,%.6e\n", o->B, dmax);
    else printf("dominance: degree=%ld d_max=%.6e\n", o->B, dmax);
    return PRT_OK;
}

static void sh_error_free(sh_error_t *st)
{
    prt_samples_free(&st->s);
    prt_envmap_destroy(&st->fn.env);
    prt_sh_table_destroy(&st->fn.table);
    free(st->fn.band_coeffs);
    free(st->values);
    free(st->all);
    free(st->relerr);
    free(st->set_degree);
    free(st->set_coeffs);
    free(st->quad);
}

int cmd_sh_error(int argc, char **argv)
{
    sh_error_opts_t o;
    int status = parse_options(argc, argv, &o);
    if (status >= 0) return status;
    status = 1;
    prt_err_t err = {0};
    sh_error_t st = {0};
    if (sh_error_prepare(&o, &st, &err) || sh_error_measure(&o, &st, &err)) goto fail;
    sh_error_report(&o, &st);
    if (o.dominance && sh_error_dominance(&o, &st, &err)) goto fail;
    status = 0;
fail:
    if (status) {
        fprintf(stderr, "sh-error: %s\n", err.msg);
        if (err.rc == PRT_ERR_ARG) status = 2; /* a bad command line, not a failed study */
    }
    sh_error_free(&st);
    return status;
}
