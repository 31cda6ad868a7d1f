/* test_project.c: quadrature and least-squares projection of band-limited functions (exact
 * on Z-P and Gauss product grids), reconstruction, the relative-error test, pattern
 * dominance, and bad input. */
#include "testutil.h"

#include "project.h"
#include "rng.h"
#include "sampling.h"
#include "sh.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* A band-limited function: f = sum_i c_i Y_i at degree L. */
typedef struct band {
    int L;         /* degree */
    double *c;     /* (L+1)^2 coefficients */
    double *y;     /* scratch */
} band_t;

static band_t band_new(int L, uint64_t seed)
{
    band_t b = {L, malloc(prt_sh_count(L) * sizeof(double)), malloc(prt_sh_count(L) * sizeof(double))};
    assert_non_null(b.c);
    assert_non_null(b.y);
    prt_rng_t r;
    prt_rng_seed(&r, seed);
    for (size_t i = 0; i < prt_sh_count(L); i++) b.c[i] = prt_rng_normal(&r);
    return b;
}

static void band_free(band_t *b)
{
    free(b->c);
    free(b->y);
}

static double band_eval(const double dir[3], void *ctx)
{
    band_t *b = ctx;
    return prt_sh_reconstruct(b->L, b->c, dir, b->y);
}

static double *values_at(const prt_samples_t *s, prt_sphfun_t f, void *ctx)
{
    double *v = malloc(s->count * sizeof *v);
    assert_non_null(v);
    for (size_t j = 0; j < s->count; j++) v[j] = f(s->dirs + 3 * j, ctx);
    return v;
}

static double max_diff(const double *a, const double *b, size_t n)
{
    double m = 0;
    for (size_t i = 0; i < n; i++) m = fmax(m, fabs(a[i] - b[i]));
    return m;
}

/* ---- reconstruction ---- */

static void test_reconstruct(void **state)
{
    (void)state;
    int L = 12;
    size_t N = prt_sh_count(L);
    band_t b = band_new(L, 3);
    double *y = malloc(N * sizeof *y);
    prt_sh_table_t *tab = prt_sh_table_new(L);
    assert_non_null(y);
    assert_non_null(tab);
    const double d[3] = {0.2, -0.5, 0.7};
    prt_sh_eval(L, d, y);
    double direct = 0;
    for (size_t i = 0; i < N; i++) direct += b.c[i] * y[i];
    assert_true(fabs(prt_sh_reconstruct(L, b.c, d, y) - direct) < 1e-13);
    assert_true(fabs(prt_sh_reconstruct_with(tab, L, b.c, d, y) - direct) < 1e-13);
    /* Degree 0: the constant c_0 / sqrt(4 pi). */
    assert_true(fabs(prt_sh_reconstruct(0, b.c, d, y) - b.c[0] * 0.28209479177387814347) < 1e-16);
    prt_sh_table_destroy(&tab);
    free(y);
    band_free(&b);
}

/* ---- quadrature ---- */

/* Z-P with n rings is exact for products of degree <= 2n-2: projecting f of degree n-1
 * returns f's coefficients, and projecting at a lower degree truncates them exactly. */
static void check_zp_exact(size_t n)
{
    int L = (int)n - 1;
    size_t N = prt_sh_count(L);
    prt_samples_t s = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_ZP, 2 * n * n + 1, 0, &s, &err), PRT_OK);
    assert_int_equal(s.count, 2 * n * n);
    band_t b = band_new(L, 100 + n);
    double *v = values_at(&s, band_eval, &b), *a = malloc(N * sizeof *a);
    assert_non_null(a);
    assert_int_equal(prt_project_quad(L, &s, v, a, &err), PRT_OK);
    double e = max_diff(a, b.c, N);
    if (e > 1e-12) fail_msg("Z-P n = %zu: coefficient error %.3g", n, e);
    if (L > 2) {
        assert_int_equal(prt_project_quad(L / 2, &s, v, a, &err), PRT_OK);
        assert_true(max_diff(a, b.c, prt_sh_count(L / 2)) < 1e-12);
    }
    free(v);
    free(a);
    band_free(&b);
    prt_samples_free(&s);
}

static void test_zp_projects_band_limited_exactly(void **state)
{
    (void)state;
    const size_t ns[] = {1, 2, 8, 31, 61};
    for (size_t i = 0; i < sizeof ns / sizeof ns[0]; i++) check_zp_exact(ns[i]);
}

/* One degree too many on the same grid is not exact: a Z-P grid of n rings cannot resolve
 * degree n (products reach degree 2n). */
static void test_zp_not_exact_beyond(void **state)
{
    (void)state;
    size_t n = 8;
    int L = (int)n;
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_ZP, 2 * n * n, 0, &s, NULL), PRT_OK);
    band_t b = band_new(L, 5);
    double *v = values_at(&s, band_eval, &b), *a = malloc(prt_sh_count(L) * sizeof *a);
    assert_int_equal(prt_project_quad(L, &s, v, a, NULL), PRT_OK);
    assert_true(max_diff(a, b.c, prt_sh_count(L)) > 1e-3);
    free(v);
    free(a);
    band_free(&b);
    prt_samples_free(&s);
}

/* The ring-by-ring sum equals the plain sum_j w_j f_j Y_i(x_j), on patterns of rings
 * (E-Lat, whose rings differ in size), of single points (MC, Fibonacci) and of rings with
 * some zero values (skipped points). */
static void test_quad_matches_direct_sum(void **state)
{
    (void)state;
    int L = 14;
    size_t N = prt_sh_count(L);
    const prt_pattern_t pats[] = {PRT_PATTERN_ELAT, PRT_PATTERN_UNI, PRT_PATTERN_MC,
                                  PRT_PATTERN_FIBONACCI};
    double *y = malloc(N * sizeof *y), *a = malloc(N * sizeof *a), *ref = malloc(N * sizeof *ref);
    double *mag = malloc(N * sizeof *mag);
    assert_non_null(y);
    assert_non_null(a);
    assert_non_null(ref);
    assert_non_null(mag);
    for (size_t k = 0; k < sizeof pats / sizeof pats[0]; k++) {
        prt_samples_t s = {0};
        assert_int_equal(prt_samples_make(pats[k], 900, 5, &s, NULL), PRT_OK);
        double *v = malloc(s.count * sizeof *v);
        assert_non_null(v);
        for (size_t j = 0; j < s.count; j++) {
            const double *d = s.dirs + 3 * j;
            v[j] = (j % 7 == 3) ? 0.0 : exp(d[0]) + d[1] * d[2] - 0.3 * d[2];
        }
        memset(ref, 0, N * sizeof *ref);
        memset(mag, 0, N * sizeof *mag);
        for (size_t j = 0; j < s.count; j++) {
            prt_sh_eval(L, s.dirs + 3 * j, y);
            for (size_t i = 0; i < N; i++) {
                ref[i] += s.weights[j] * v[j] * y[i];
                mag[i] += fabs(s.weights[j] * v[j] * y[i]);
            }
        }
        assert_int_equal(prt_project_quad(L, &s, v, a, NULL), PRT_OK);
        for (size_t i = 0; i < N; i++)
            if (fabs(a[i] - ref[i]) > 1e-14 * (mag[i] + 1e-300) + 1e-15)
                fail_msg("%s: coefficient %zu is %.17g, direct sum %.17g",
                         prt_pattern_name(pats[k]), i, a[i], ref[i]);
        free(v);
        prt_samples_free(&s);
    }
    free(y);
    free(a);
    free(ref);
    free(mag);
}

/* ---- least squares ---- */

/* On a Gauss product grid exact at degree L, QR and quadrature both return the
 * coefficients of a band-limited f; least squares also does so on any pattern with enough
 * points (here a Fibonacci set), where quadrature does not. */
static void test_lsq_agrees_with_quadrature(void **state)
{
    (void)state;
    int L = 10;
    size_t N = prt_sh_count(L);
    prt_err_t err = {0};
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_gauss_product((size_t)L + 1, 2 * (size_t)L + 2, &s, &err), PRT_OK);
    band_t b = band_new(L, 11);
    double *v = values_at(&s, band_eval, &b);
    double *aq = malloc(N * sizeof *aq), *al = malloc(N * sizeof *al);
    assert_non_null(aq);
    assert_non_null(al);
    assert_int_equal(prt_project_quad(L, &s, v, aq, &err), PRT_OK);
    assert_int_equal(prt_project_lsq(L, &s, v, al, &err), PRT_OK);
    assert_true(max_diff(aq, b.c, N) < 1e-12);
    assert_true(max_diff(al, b.c, N) < 1e-12);
    assert_true(max_diff(aq, al, N) < 1e-12);
    free(v);
    prt_samples_free(&s);

    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, 3 * N, 0, &s, &err), PRT_OK);
    v = values_at(&s, band_eval, &b);
    assert_int_equal(prt_project_lsq(L, &s, v, al, &err), PRT_OK);
    assert_true(max_diff(al, b.c, N) < 1e-12);
    assert_int_equal(prt_project_quad(L, &s, v, aq, &err), PRT_OK);
    assert_true(max_diff(aq, b.c, N) > 1e-6); /* equal weights are not an exact rule */
    free(v);
    prt_samples_free(&s);
    free(aq);
    free(al);
    band_free(&b);
}

/* ---- error test ---- */

static double zero_fn(const double dir[3], void *ctx)
{
    (void)dir;
    (void)ctx;
    return 0.0;
}

static double nan_fn(const double dir[3], void *ctx)
{
    (void)ctx;
    return dir[2] > 0.9 ? NAN : 1.0;
}

static void test_errtest(void **state)
{
    (void)state;
    int L = 20;
    size_t N = prt_sh_count(L);
    prt_err_t err = {0};
    band_t b = band_new(L, 21);
    prt_errtest_t *t = prt_errtest_new(100000, 42, band_eval, &b, &err);
    assert_non_null(t);
    assert_int_equal(prt_errtest_count(t), 100000);
    /* Directions: unit, seeded (the same seed draws the same ones), values are f there. */
    const double *d = prt_errtest_dirs(t), *fv = prt_errtest_values(t);
    for (size_t j = 0; j < 100000; j += 997) {
        assert_true(fabs(d[3 * j] * d[3 * j] + d[3 * j + 1] * d[3 * j + 1] + d[3 * j + 2] * d[3 * j + 2] - 1) < 1e-15);
        assert_true(fv[j] == band_eval(d + 3 * j, &b));
    }
    prt_rng_t r;
    prt_rng_seed(&r, 42);
    double d0[3];
    prt_rng_sphere(&r, d0);
    assert_memory_equal(d0, d, sizeof d0);
    /* ||f||^2 / (4 pi) = sum c_i^2 / (4 pi): the RMS is its Monte Carlo estimate. */
    double c2 = 0;
    for (size_t i = 0; i < N; i++) c2 += b.c[i] * b.c[i];
    assert_true(fabs(prt_errtest_norm(t) / sqrt(c2 / (4 * 3.14159265358979323846)) - 1) < 0.02);

    double *zero = calloc(N, sizeof *zero), *trunc = malloc(N * sizeof *trunc);
    assert_non_null(zero);
    assert_non_null(trunc);
    memcpy(trunc, b.c, N * sizeof *trunc);
    const int degrees[4] = {L, 0, L - 1, L};
    const double *sets[4] = {b.c, zero, trunc, b.c};
    double rel[4];
    assert_int_equal(prt_errtest_relerr(t, 4, degrees, sets, rel, &err), PRT_OK);
    assert_true(rel[0] < 1e-13);
    assert_true(fabs(rel[1] - 1.0) < 1e-14);
    assert_true(rel[3] == rel[0]);
    /* Dropping degree L leaves the energy of its 2L+1 coefficients, estimated by the test. */
    double cl2 = 0;
    for (int m = -L; m <= L; m++) cl2 += b.c[prt_sh_index(L, m)] * b.c[prt_sh_index(L, m)];
    assert_true(fabs(rel[2] / sqrt(cl2 / c2) - 1) < 0.05);
    /* A set alone gives the same figure as in a batch. */
    double alone;
    assert_int_equal(prt_errtest_relerr(t, 1, &degrees[2], &sets[2], &alone, &err), PRT_OK);
    assert_true(fabs(alone - rel[2]) < 1e-15);
    assert_int_equal(prt_errtest_relerr(t, 0, NULL, NULL, NULL, &err), PRT_OK);
    const int bad = -1;
    assert_int_equal(prt_errtest_relerr(t, 1, &bad, sets, rel, &err), PRT_ERR_ARG);

    prt_errtest_destroy(&t);
    assert_null(t);
    prt_errtest_destroy(&t);
    free(zero);
    free(trunc);
    band_free(&b);
}

static void test_errtest_bad_input(void **state)
{
    (void)state;
    prt_err_t err = {0};
    assert_null(prt_errtest_new(0, 1, zero_fn, NULL, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_errtest_new(1000, 1, nan_fn, NULL, &err));
    assert_int_equal(err.rc, PRT_ERR_NUMERIC);
    assert_null(strchr(err.msg, '\n'));
    prt_errtest_t *t = prt_errtest_new(100, 1, zero_fn, NULL, &err);
    assert_non_null(t);
    double c = 1.0, rel;
    const double *sets[1] = {&c};
    const int deg = 0;
    assert_int_equal(prt_errtest_relerr(t, 1, &deg, sets, &rel, &err), PRT_ERR_NUMERIC);
    prt_errtest_destroy(&t);
}

/* ---- dominance ---- */

static void test_dominance(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_samples_t s = {0};
    double d = -1;
    /* Z-P with n rings is exact at degree n-1: D = I. */
    const size_t ns[] = {1, 4, 11, 31};
    for (size_t k = 0; k < sizeof ns / sizeof ns[0]; k++) {
        assert_int_equal(prt_samples_make(PRT_PATTERN_ZP, 2 * ns[k] * ns[k], 0, &s, &err), PRT_OK);
        assert_int_equal(prt_dominance((int)ns[k] - 1, &s, &d, &err), PRT_OK);
        if (!(d >= 0 && d < 1e-12)) fail_msg("Z-P n = %zu: dominance %.3g", ns[k], d);
        /* ... and not at degree n. */
        assert_int_equal(prt_dominance((int)ns[k], &s, &d, &err), PRT_OK);
        assert_true(d > 1e-3);
        prt_samples_free(&s);
    }
    /* E-Lon with 100 points at degree 8 (81 coefficients): far from diagonal. */
    assert_int_equal(prt_samples_make(PRT_PATTERN_ELON, 100, 0, &s, &err), PRT_OK);
    assert_int_equal(prt_dominance(8, &s, &d, &err), PRT_OK);
    assert_true(d > 0.1);
    /* ... and at degree 1 nearly (not exactly) diagonal. */
    assert_int_equal(prt_dominance(1, &s, &d, &err), PRT_OK);
    assert_true(d > 0 && d < 0.05);
    prt_samples_free(&s);
    /* Degree 0 on any pattern: one coefficient, d = 0. */
    assert_int_equal(prt_samples_make(PRT_PATTERN_MC, 50, 3, &s, &err), PRT_OK);
    assert_int_equal(prt_dominance(0, &s, &d, &err), PRT_OK);
    assert_true(d == 0.0);
    assert_int_equal(prt_dominance(200, &s, &d, &err), PRT_ERR_ARG); /* 40401^2 doubles */
    prt_samples_free(&s);
}

/* ---- bad input ---- */

static void test_bad_input(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_samples_t s = {0};
    double a[400], *v;
    /* lsq with fewer directions than coefficients: the message gives both numbers. */
    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, 60, 0, &s, &err), PRT_OK);
    v = calloc(s.count, sizeof *v);
    assert_non_null(v);
    assert_int_equal(prt_project_lsq(7, &s, v, a, &err), PRT_ERR_ARG);
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "M too small for degree"));
    assert_non_null(strstr(err.msg, "60"));
    assert_non_null(strstr(err.msg, "64"));
    assert_null(strchr(err.msg, '\n'));
    /* Degree out of range. */
    assert_int_equal(prt_project_quad(-1, &s, v, a, &err), PRT_ERR_ARG);
    assert_int_equal(prt_project_quad(PRT_SH_MAX_DEGREE + 1, &s, v, a, &err), PRT_ERR_ARG);
    assert_int_equal(prt_project_lsq(-1, &s, v, a, &err), PRT_ERR_ARG);
    /* A NaN value. */
    v[7] = NAN;
    assert_int_equal(prt_project_quad(3, &s, v, a, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "7"));
    assert_int_equal(prt_project_lsq(3, &s, v, a, &err), PRT_ERR_NUMERIC);
    free(v);
    prt_samples_free(&s);
    /* Empty pattern. */
    assert_int_equal(prt_project_quad(3, &s, a, a, &err), PRT_ERR_ARG);
    /* Rank deficient: on E-Lon with 10 azimuths, sin(5 p) vanishes at every point, so the
     * columns of Y_5^-5 and Y_6^-5 are (numerically) zero. */
    assert_int_equal(prt_samples_make(PRT_PATTERN_ELON, 100, 0, &s, &err), PRT_OK);
    v = malloc(s.count * sizeof *v);
    assert_non_null(v);
    for (size_t j = 0; j < s.count; j++) v[j] = s.dirs[3 * j + 2];
    assert_int_equal(prt_project_lsq(4, &s, v, a, &err), PRT_OK);
    assert_int_equal(prt_project_lsq(6, &s, v, a, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "rank deficient"));
    free(v);
    prt_samples_free(&s);
    /* A least-squares matrix over 2 GiB is refused before any allocation. */
    assert_int_equal(prt_samples_make(PRT_PATTERN_ZP, 45602, 0, &s, &err), PRT_OK);
    assert_int_equal(prt_project_lsq(150, &s, s.weights, a, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "GiB"));
    prt_samples_free(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_reconstruct),
        cmocka_unit_test(test_zp_projects_band_limited_exactly),
        cmocka_unit_test(test_zp_not_exact_beyond),
        cmocka_unit_test(test_quad_matches_direct_sum),
        cmocka_unit_test(test_lsq_agrees_with_quadrature),
        cmocka_unit_test(test_errtest),
        cmocka_unit_test(test_errtest_bad_input),
        cmocka_unit_test(test_dominance),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
