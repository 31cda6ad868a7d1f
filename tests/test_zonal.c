/* test_zonal.c: zonal coefficients (closed form against exact quadrature and known values),
 * rotation, convolution and Funk-Hecke against brute-force product-rule integration. */
#include "testutil.h"

#include "sh.h"
#include "zonal.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* A small seeded generator (splitmix64), uniform in [0, 1). */
static double uniform(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return (double)(z >> 11) * 0x1p-53;
}

static void random_dir(uint64_t *state, double d[3])
{
    double z = 2.0 * uniform(state) - 1.0, p = 2.0 * PI * uniform(state);
    double r = sqrt(fmax(0.0, 1.0 - z * z));
    d[0] = r * cos(p);
    d[1] = r * sin(p);
    d[2] = z;
}

/* An independent reference rule: n-point Gauss-Legendre on [-1, 1] in long double. */
static void gauss_legendre_ld(int n, long double *x, long double *w)
{
    const long double pi = 3.141592653589793238462643383279502884L;
    for (int k = 0; k < n; k++) {
        long double t = cosl(pi * (k + 0.75L) / (n + 0.5L)), dp = 1;
        for (int it = 0; it < 100; it++) {
            long double p0 = 1, p1 = t;
            for (int j = 2; j <= n; j++) {
                long double p2 = ((2 * j - 1) * t * p1 - (j - 1) * p0) / j;
                p0 = p1;
                p1 = p2;
            }
            dp = n * (p0 - t * p1) / (1 - t * t);
            long double dx = p1 / dp;
            t -= dx;
            if (fabsl(dx) < 1e-19L) break;
        }
        long double p0 = 1, p1 = t;
        for (int j = 2; j <= n; j++) {
            long double p2 = ((2 * j - 1) * t * p1 - (j - 1) * p0) / j;
            p0 = p1;
            p1 = p2;
        }
        dp = n * (p0 - t * p1) / (1 - t * t);
        x[k] = t;
        w[k] = 2 / ((1 - t * t) * dp * dp);
    }
}

static double power_fn(double x, void *ctx) { return pow(x, *(const double *)ctx); }

/* A polynomial zonal function of degree 4: 0.3 + x - 2 x^3 + 0.5 x^4. */
static double poly4(double x, void *ctx)
{
    (void)ctx;
    return 0.3 + x - 2.0 * x * x * x + 0.5 * x * x * x * x;
}

/* The bound |g_l| <= 2 pi sqrt((2l+1)/(4 pi)) integral_0^1 x^s dx (|P_l| <= 1): the natural
 * size of a coefficient, against which rounding in any method is measured. */
static double coeff_scale(int l, double s) { return sqrt(PI * (2.0 * l + 1.0)) / (s + 1.0); }

static void test_clamped_cosine_known_values(void **state)
{
    (void)state;
    double g[41];
    prt_err_t err = {0};
    assert_int_equal(prt_zonal_power_cosine(40, 1.0, g, &err), PRT_OK);
    assert_true(fabs(g[0] - sqrt(PI) / 2.0) < 1e-15);
    assert_true(fabs(g[1] - sqrt(PI / 3.0)) < 1e-15);
    assert_true(fabs(g[2] - sqrt(5.0 * PI) / 8.0) < 1e-15);
    for (int l = 3; l <= 40; l += 2) assert_true(g[l] == 0.0);
    for (int l = 2; l <= 40; l += 2) assert_true(g[l] != 0.0);

    /* s = 0, the hemisphere indicator: g_0 = sqrt(pi), even l >= 2 exactly zero. */
    assert_int_equal(prt_zonal_power_cosine(40, 0.0, g, &err), PRT_OK);
    assert_true(fabs(g[0] - sqrt(PI)) < 1e-15);
    assert_true(fabs(g[1] - sqrt(3.0 * PI) / 2.0) < 1e-15);
    for (int l = 2; l <= 40; l += 2) assert_true(g[l] == 0.0);
}

/* Integer s: x^s P_l(x) is a polynomial of degree s + l, integrated exactly on [0, 1] by
 * Gauss-Legendre with (s + L)/2 + 1 nodes. */
static void test_closed_form_vs_quadrature(void **state)
{
    (void)state;
    const double ss[] = {1, 2, 10, 50};
    enum { L = 60 };
    double a[L + 1], b[L + 1];
    prt_err_t err = {0};
    for (size_t t = 0; t < sizeof ss / sizeof ss[0]; t++) {
        double s = ss[t];
        assert_int_equal(prt_zonal_power_cosine(L, s, a, &err), PRT_OK);
        size_t nodes = (size_t)(s + L) / 2 + 1;
        assert_int_equal(prt_zonal_quadrature(L, power_fn, &s, 0.0, 1.0, nodes, b, &err), PRT_OK);
        for (int l = 0; l <= L; l++) {
            double d = fabs(a[l] - b[l]);
            if (d > 1e-13 * coeff_scale(l, s))
                fail_msg("s=%g l=%d: closed %.17g quadrature %.17g", s, l, a[l], b[l]);
            /* where the coefficient is not small against its scale, relative to itself (the
             * quadrature's rounding, not the closed form's, sets this tolerance) */
            if (fabs(a[l]) > 1e-2 * coeff_scale(l, s) && d > 1e-12 * fabs(a[l]))
                fail_msg("s=%g l=%d: relative %.3g", s, l, d / fabs(a[l]));
        }
    }
}

/* Non-integer s: x^s has a weak singularity at 0 and Gauss-Legendre converges as
 * nodes^-(2s+2), so with 1000 nodes s = 2.5 and 7.3 are exact to rounding. */
static void test_noninteger_exponent(void **state)
{
    (void)state;
    const double ss[] = {2.5, 7.3};
    enum { L = 30 };
    double a[L + 1], b[L + 1];
    prt_err_t err = {0};
    for (size_t t = 0; t < 2; t++) {
        double s = ss[t];
        assert_int_equal(prt_zonal_power_cosine(L, s, a, &err), PRT_OK);
        assert_int_equal(prt_zonal_quadrature(L, power_fn, &s, 0.0, 1.0, 1000, b, &err), PRT_OK);
        for (int l = 0; l <= L; l++)
            if (fabs(a[l] - b[l]) > 1e-12 * coeff_scale(l, s))
                fail_msg("s=%g l=%d: closed %.17g quadrature %.17g", s, l, a[l], b[l]);
    }
}

/* Large degree and exponent: finite, and for s = 1000 > L every coefficient is positive and
 * decreasing, and equal to exact quadrature (x^1000 P_l has degree <= 1100: 560 nodes; x^1000
 * magnifies the nodes' rounding a thousandfold, hence 1e-12 of the scale). */
static void test_large_degree_and_exponent(void **state)
{
    (void)state;
    prt_err_t err = {0};
    enum { L = 100 };
    double a[L + 1], b[L + 1];
    double s = 1000;
    assert_int_equal(prt_zonal_power_cosine(L, s, a, &err), PRT_OK);
    assert_int_equal(prt_zonal_quadrature(L, power_fn, &s, 0.0, 1.0, 560, b, &err), PRT_OK);
    for (int l = 0; l <= L; l++) {
        assert_true(isfinite(a[l]) && a[l] > 0.0);
        if (l >= 2) assert_true(a[l] / sqrt(2.0 * l + 1) < a[l - 2] / sqrt(2.0 * l - 3));
        if (fabs(a[l] - b[l]) > 1e-12 * coeff_scale(l, s))
            fail_msg("s=1000 l=%d: closed %.17g quadrature %.17g", l, a[l], b[l]);
    }

    int LL = PRT_SH_MAX_DEGREE;
    double *g = malloc(((size_t)LL + 1) * sizeof *g);
    assert_non_null(g);
    const double big[] = {0.0, 0.5, 1.0, 37.25, 1e6, 1e300, DBL_MAX};
    for (size_t t = 0; t < sizeof big / sizeof big[0]; t++) {
        assert_int_equal(prt_zonal_power_cosine(LL, big[t], g, &err), PRT_OK);
        for (int l = 0; l <= LL; l++) assert_true(isfinite(g[l]));
        assert_true(g[0] > 0.0);
    }
    free(g);
}

/* The rounding claim of zonal.h: the double recurrence against the same recurrence in long
 * double stays within (3 l + 8) ulps relative, for any s, while the value is a normal double
 * well above underflow (for s near l the coefficients reach 2^-l: 1e-301 at l = 1000);
 * below that the absolute error stays under 1e-300. */
static void test_rounding_bound(void **state)
{
    (void)state;
    enum { L = 2000 };
    double *g = malloc((L + 1) * sizeof *g);
    assert_non_null(g);
    const double ss[] = {0.0, 0.5, 1.0, 3.0000000001, 17.7, 999.5, 1000.0, 12345.678, 1e9};
    prt_err_t err = {0};
    for (size_t t = 0; t < sizeof ss / sizeof ss[0]; t++) {
        long double s = ss[t], ie = 1 / (s + 1), io = 1 / (s + 2);
        assert_int_equal(prt_zonal_power_cosine(L, ss[t], g, &err), PRT_OK);
        for (int l = 0; l <= L; l++) {
            long double il = (l % 2 == 0) ? ie : io;
            long double ref = sqrtl(3.141592653589793238462643383279502884L * (2 * l + 1)) * il;
            if (fabsl(ref) < 1e-290L) {
                assert_true(fabsl(g[l] - ref) < 1e-300L);
            } else {
                double rel = (double)fabsl((g[l] - ref) / ref);
                if (rel > (3.0 * l + 8.0) * DBL_EPSILON)
                    fail_msg("s=%g l=%d: relative error %.3g ulps", ss[t], l, rel / DBL_EPSILON);
            }
            long double r = (s - l) / (s + l + 3);
            if (l % 2 == 0) ie *= r;
            else io *= r;
        }
    }
    free(g);
}

/* sum_lm rotate(g, d)_lm Y_lm(w) = g(w . d) for a polynomial g of degree 4 <= L. */
static void test_rotate_reconstructs(void **state)
{
    (void)state;
    enum { L = 6, N = (L + 1) * (L + 1) };
    double g[L + 1], coeffs[N], y[N];
    prt_err_t err = {0};
    assert_int_equal(prt_zonal_quadrature(L, poly4, NULL, -1.0, 1.0, 8, g, &err), PRT_OK);
    assert_true(fabs(g[5]) < 1e-14 && fabs(g[6]) < 1e-14);
    uint64_t rng = 42;
    for (int k = 0; k < 200; k++) {
        double d[3], w[3];
        random_dir(&rng, d);
        random_dir(&rng, w);
        prt_zonal_rotate(L, g, d, coeffs);
        prt_sh_eval(L, w, y);
        double sum = 0.0;
        for (int i = 0; i < N; i++) sum += coeffs[i] * y[i];
        double x = w[0] * d[0] + w[1] * d[1] + w[2] * d[2];
        assert_true(fabs(sum - poly4(x, NULL)) < 1e-13);
    }
}

/* Funk-Hecke against the integral of F(w) g(w . d) by a product rule (Gauss-Legendre in
 * cos t, equal azimuths) exact for degree 6 + 4 = 10, in long double. */
static void test_funk_hecke_brute_force(void **state)
{
    (void)state;
    enum { L = 6, N = (L + 1) * (L + 1), NT = 12, NP = 24 };
    double g[L + 1], F[N], y[N], scratch[N];
    long double xt[NT], wt[NT];
    prt_err_t err = {0};
    gauss_legendre_ld(NT, xt, wt);
    assert_int_equal(prt_zonal_quadrature(L, poly4, NULL, -1.0, 1.0, 8, g, &err), PRT_OK);
    uint64_t rng = 7;
    for (int i = 0; i < N; i++) F[i] = 2.0 * uniform(&rng) - 1.0;
    for (int k = 0; k < 20; k++) {
        double d[3];
        random_dir(&rng, d);
        long double ref = 0;
        for (int a = 0; a < NT; a++)
            for (int b = 0; b < NP; b++) {
                double z = (double)xt[a], r = sqrt((1 - z) * (1 + z)), p = 2 * PI * b / NP;
                double w[3] = {r * cos(p), r * sin(p), z};
                prt_sh_eval(L, w, y);
                long double f = 0;
                for (int i = 0; i < N; i++) f += (long double)F[i] * y[i];
                double x = w[0] * d[0] + w[1] * d[1] + w[2] * d[2];
                ref += wt[a] * (2 * PI / NP) * f * poly4(x, NULL);
            }
        double got = prt_zonal_funk_hecke(L, F, g, d, scratch);
        if (fabs(got - (double)ref) > 1e-12)
            fail_msg("direction %d: funk-hecke %.17g, brute force %.17Lg", k, got, ref);
    }
}

/* convolve then evaluate = funk_hecke; in place gives the same bits. */
static void test_convolve_matches_funk_hecke(void **state)
{
    (void)state;
    enum { L = 12, N = (L + 1) * (L + 1) };
    double g[L + 1], F[N], H[N], y[N], scratch[N];
    prt_err_t err = {0};
    assert_int_equal(prt_zonal_power_cosine(L, 3.5, g, &err), PRT_OK);
    uint64_t rng = 99;
    for (int i = 0; i < N; i++) F[i] = 2.0 * uniform(&rng) - 1.0;
    prt_zonal_convolve(L, F, g, H);
    for (int k = 0; k < 50; k++) {
        double d[3];
        random_dir(&rng, d);
        prt_sh_eval(L, d, y);
        double sum = 0.0;
        for (int i = 0; i < N; i++) sum += H[i] * y[i];
        assert_true(fabs(sum - prt_zonal_funk_hecke(L, F, g, d, scratch)) < 1e-13);
    }
    prt_zonal_convolve(L, F, g, F);
    assert_memory_equal(F, H, sizeof H);
}

static double nan_fn(double x, void *ctx)
{
    (void)ctx;
    return x > 0.5 ? NAN : 1.0;
}

static void expect_error(prt_rc_t rc, const prt_err_t *err, prt_rc_t want, const char *needle)
{
    assert_int_equal(rc, want);
    assert_int_equal(err->rc, want);
    if (!strstr(err->msg, needle)) fail_msg("message '%s' lacks '%s'", err->msg, needle);
}

static void test_bad_input(void **state)
{
    (void)state;
    double g[8] = {0};
    prt_err_t err = {0};
    expect_error(prt_zonal_power_cosine(4, -1.0, g, &err), &err, PRT_ERR_ARG, "-1");
    expect_error(prt_zonal_power_cosine(4, NAN, g, &err), &err, PRT_ERR_ARG, "nan");
    expect_error(prt_zonal_power_cosine(4, INFINITY, g, &err), &err, PRT_ERR_ARG, "inf");
    expect_error(prt_zonal_power_cosine(-2, 1.0, g, &err), &err, PRT_ERR_ARG, "-2");
    for (int l = 0; l < 8; l++) assert_true(g[l] == 0.0); /* left untouched */
    assert_int_equal(prt_zonal_power_cosine(4, -1.0, g, NULL), PRT_ERR_ARG);

    double s = 1.0;
    expect_error(prt_zonal_quadrature(4, power_fn, &s, 0.5, 0.5, 10, g, &err), &err,
                 PRT_ERR_ARG, "[0.5, 0.5]");
    expect_error(prt_zonal_quadrature(4, power_fn, &s, -1.5, 1.0, 10, g, &err), &err,
                 PRT_ERR_ARG, "-1.5");
    expect_error(prt_zonal_quadrature(4, power_fn, &s, 0.0, 1.0, 0, g, &err), &err,
                 PRT_ERR_ARG, "0 nodes");
    expect_error(prt_zonal_quadrature(4, power_fn, &s, 0.0, 1.0, PRT_ZONAL_MAX_NODES + 1, g,
                                      &err), &err, PRT_ERR_ARG, "nodes");
    expect_error(prt_zonal_quadrature(-1, power_fn, &s, 0.0, 1.0, 10, g, &err), &err,
                 PRT_ERR_ARG, "-1");
    expect_error(prt_zonal_quadrature(4, nan_fn, NULL, 0.0, 1.0, 10, g, &err), &err,
                 PRT_ERR_NUMERIC, "nan");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_clamped_cosine_known_values),
        cmocka_unit_test(test_closed_form_vs_quadrature),
        cmocka_unit_test(test_noninteger_exponent),
        cmocka_unit_test(test_large_degree_and_exponent),
        cmocka_unit_test(test_rounding_bound),
        cmocka_unit_test(test_rotate_reconstructs),
        cmocka_unit_test(test_funk_hecke_brute_force),
        cmocka_unit_test(test_convolve_matches_funk_hecke),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
