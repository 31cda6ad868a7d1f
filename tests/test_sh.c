/* test_sh.c: the real SH basis against closed forms, a long-double reference recursion to
 * degree 2700, and the bounds theory gives up to degree 1000. */
#include "testutil.h"

#include "sh.h"

#include <math.h>
#include <stdlib.h>

static const double PI = 3.14159265358979323846;

static void dir_of(double t, double p, double d[3])
{
    d[0] = sin(t) * cos(p);
    d[1] = sin(t) * sin(p);
    d[2] = cos(t);
}

/* Closed forms of degrees 0..2 without the Condon-Shortley phase. */
static void test_low_degree_closed_form(void **state)
{
    (void)state;
    double y[9];
    for (int k = 0; k < 50; k++) {
        double t = 0.07 + k * 0.061, p = 0.3 + k * 0.127, d[3];
        dir_of(t, p, d);
        prt_sh_eval(2, d, y);
        double x = d[0], yy = d[1], z = d[2];
        double c0 = sqrt(1 / (4 * PI)), c1 = sqrt(3 / (4 * PI));
        double c2 = sqrt(15 / (4 * PI)), c20 = sqrt(5 / (16 * PI));
        double expect[9] = {c0, c1 * yy, c1 * z, c1 * x, c2 * x * yy, c2 * yy * z,
                            c20 * (3 * z * z - 1), c2 * x * z, 0.5 * c2 * (x * x - yy * yy)};
        for (int i = 0; i < 9; i++)
            assert_true(fabs(y[i] - expect[i]) < 1e-15);
    }
}

static void test_index(void **state)
{
    (void)state;
    assert_int_equal(prt_sh_count(7), 64);
    assert_int_equal(prt_sh_index(0, 0), 0);
    assert_int_equal(prt_sh_index(1, -1), 1);
    assert_int_equal(prt_sh_index(7, 7), 63);
    for (size_t i = 0; i < 100000; i += 7) {
        int l = prt_sh_degree_of(i);
        assert_true((size_t)l * l <= i && i < (size_t)(l + 1) * (l + 1));
    }
}

/* Reference: the same recursion in long double (64-bit mantissa, 15-bit exponent: no
 * underflow anywhere in this range), with trig calls for the azimuth. */
static void reference(int L, long double ct, long double st, long double p, long double *y)
{
    long double pmm = sqrtl(1.0L / (4.0L * 3.14159265358979323846264338L));
    for (int m = 0; m <= L; m++) {
        if (m > 0) pmm *= sqrtl((2.0L * m + 1) / (2.0L * m)) * st;
        long double p2 = 0, p1 = pmm;
        for (int l = m; l <= L; l++) {
            long double v;
            if (l == m) v = pmm;
            else if (l == m + 1) v = sqrtl(2.0L * m + 3) * ct * pmm;
            else {
                long double ll = (long double)l * l, mm = (long double)m * m, l1 = l - 1;
                long double a = sqrtl((4 * ll - 1) / (ll - mm));
                long double b = sqrtl((l1 * l1 - mm) / (4 * l1 * l1 - 1));
                v = a * (ct * p1 - b * p2);
            }
            if (l > m) { p2 = p1; p1 = v; }
            size_t base = (size_t)l * l + l;
            if (m == 0) y[base] = v;
            else {
                y[base + m] = sqrtl(2.0L) * cosl(m * p) * v;
                y[base - m] = sqrtl(2.0L) * sinl(m * p) * v;
            }
        }
    }
}

/* Compares prt_sh_eval with the long-double recursion fed the very same cos t, sin t and
 * azimuth that the double code derives from the vector (its normalisation rounds cos t by
 * an ulp, which moves Y_l^m by up to ~l^2 ulps near the poles: that is the function's
 * conditioning, not the recursion's error, so it is kept out of the comparison). */
static void check_against_reference(int L, double t, double p, double tol)
{
    size_t N = prt_sh_count(L);
    double *y = malloc(N * sizeof *y);
    long double *r = malloc(N * sizeof *r);
    assert_non_null(y);
    assert_non_null(r);
    double d[3];
    dir_of(t, p, d);
    prt_sh_eval(L, d, y);
    double n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    double x = d[0] / n, yy = d[1] / n, z = d[2] / n, rho = sqrt(x * x + yy * yy);
    reference(L, z, rho, atan2l(yy / rho, x / rho), r);
    double maxerr = 0;
    int finite = 1;
    for (size_t i = 0; i < N; i++) {
        finite &= isfinite(y[i]);
        double e = fabs((double)(y[i] - r[i]));
        if (e > maxerr) maxerr = e;
    }
    free(y);
    free(r);
    assert_true(finite);
    if (maxerr > tol)
        fail_msg("L=%d t=%.17g p=%.17g: max abs error %.3g > %.3g", L, t, p, maxerr, tol);
}

static void test_reference_degree_1000(void **state)
{
    (void)state;
    const double ts[] = {1e-12, 1e-6, 1e-3, 0.05, 0.3, 1.0, PI / 2, 2.2, PI - 1e-3, PI - 1e-9};
    for (size_t k = 0; k < sizeof ts / sizeof ts[0]; k++)
        check_against_reference(1000, ts[k], 0.7 + k, 1e-10);
}

static void test_reference_degree_2700(void **state)
{
    (void)state;
    /* Far beyond where an unscaled seed underflows (0.2^m < 1e-308 for m > 440). */
    const double ts[] = {1e-4, 0.2, 1.3};
    for (size_t k = 0; k < sizeof ts / sizeof ts[0]; k++)
        check_against_reference(2700, ts[k], 1.1 + k, 1e-9);
}

/* |Y_l^m| <= sqrt((2l+1)/(4 pi)) for every l, m (real basis: the sqrt(2) of m != 0 is
 * compensated by |P_l^m| K <= sqrt((2l+1)/(8 pi))); and sum_m Y_l^m(w)^2 = (2l+1)/(4 pi)
 * (the addition theorem) at every direction, poles included. */
static void test_bounds_and_addition_theorem_1000(void **state)
{
    (void)state;
    int L = 1000;
    size_t N = prt_sh_count(L);
    double *y = malloc(N * sizeof *y);
    assert_non_null(y);
    double dirs[][3] = {{0, 0, 1}, {0, 0, -1}, {1, 0, 0}, {0, 1, 0}, {1e-300, 0, 1},
                        {0.3, -0.4, 0.5}, {-1, -1, -1e-9}, {1e-8, 1e-8, -1}};
    for (size_t k = 0; k < sizeof dirs / sizeof dirs[0]; k++) {
        prt_sh_eval(L, dirs[k], y);
        for (int l = 0; l <= L; l++) {
            double bound = sqrt((2.0 * l + 1) / (4 * PI));
            double sum = 0;
            for (int m = -l; m <= l; m++) {
                double v = y[prt_sh_index(l, m)];
                assert_true(isfinite(v));
                assert_true(fabs(v) <= bound * (1 + 1e-9));
                sum += v * v;
            }
            double want = (2.0 * l + 1) / (4 * PI);
            if (fabs(sum - want) > 1e-9 * want)
                fail_msg("addition theorem l=%d dir %zu: %.17g vs %.17g", l, k, sum, want);
        }
    }
    free(y);
}

static void test_zonal_matches_m0(void **state)
{
    (void)state;
    int L = 300;
    size_t N = prt_sh_count(L);
    double *y = malloc(N * sizeof *y), y0[301];
    for (int k = 0; k <= 20; k++) {
        double x = -1 + k * 0.1, d[3] = {sqrt(fmax(0, 1 - x * x)), 0, x};
        prt_sh_eval(L, d, y);
        prt_sh_eval_zonal(L, x, y0);
        for (int l = 0; l <= L; l++)
            assert_true(fabs(y0[l] - y[prt_sh_index(l, 0)]) < 1e-12);
    }
    free(y);
}

static void test_batch_matches_single(void **state)
{
    (void)state;
    int L = 12, n = 37;
    size_t N = prt_sh_count(L);
    double dirs[37 * 3], *yb = malloc(n * N * sizeof *yb), ys[169];
    for (int j = 0; j < n; j++) dir_of(0.1 * j, 0.37 * j, dirs + 3 * j);
    prt_sh_eval_batch(L, n, dirs, yb);
    for (int j = 0; j < n; j++) {
        prt_sh_eval(L, dirs + 3 * j, ys);
        for (size_t i = 0; i < N; i++) assert_true(yb[j * N + i] == ys[i]);
    }
    free(yb);
}

static void test_table_bit_identical(void **state)
{
    (void)state;
    int L = 200;
    size_t N = prt_sh_count(L);
    prt_sh_table_t *tab = prt_sh_table_new(L);
    assert_non_null(tab);
    assert_int_equal(prt_sh_table_degree(tab), L);
    double *a = malloc(N * sizeof *a), *b = malloc(N * sizeof *b);
    for (int k = 0; k < 40; k++) {
        double d[3];
        dir_of(k * 0.0805, k * 0.31, d);
        for (int LL = 0; LL <= L; LL += 50) {
            prt_sh_eval(LL, d, a);
            prt_sh_eval_with(tab, LL, d, b);
            assert_memory_equal(a, b, prt_sh_count(LL) * sizeof *a);
        }
    }
    free(a);
    free(b);
    prt_sh_table_destroy(&tab);
    assert_null(tab);
    prt_sh_table_destroy(&tab);
}

/* The four-lane batch path is bit-identical to single evaluation, also for groups that mix
 * near-pole directions (which take the scaled path) with ordinary ones, and for tails. */
static void test_batch_with_bit_identical(void **state)
{
    (void)state;
    const int degrees[] = {0, 1, 7, 30, 150, 700};
    for (size_t q = 0; q < sizeof degrees / sizeof degrees[0]; q++) {
        int L = degrees[q];
        size_t N = prt_sh_count(L), n = 23;
        prt_sh_table_t *tab = prt_sh_table_new(L);
        double dirs[23 * 3], *yb = malloc(n * N * sizeof *yb), *ys = malloc(N * sizeof *ys);
        assert_non_null(tab);
        for (size_t j = 0; j < n; j++) dir_of(j % 5 == 3 ? 1e-7 * j : 0.137 * j, 0.41 * j, dirs + 3 * j);
        dirs[3 * 9] = 0, dirs[3 * 9 + 1] = 0, dirs[3 * 9 + 2] = -1; /* a pole */
        prt_sh_eval_batch_with(tab, L, n, dirs, yb);
        for (size_t j = 0; j < n; j++) {
            prt_sh_eval(L, dirs + 3 * j, ys);
            assert_memory_equal(yb + j * N, ys, N * sizeof *ys);
        }
        free(yb);
        free(ys);
        prt_sh_table_destroy(&tab);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_low_degree_closed_form),
        cmocka_unit_test(test_index),
        cmocka_unit_test(test_reference_degree_1000),
        cmocka_unit_test(test_reference_degree_2700),
        cmocka_unit_test(test_bounds_and_addition_theorem_1000),
        cmocka_unit_test(test_zonal_matches_m0),
        cmocka_unit_test(test_batch_matches_single),
        cmocka_unit_test(test_table_bit_identical),
        cmocka_unit_test(test_batch_with_bit_identical),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
