/* test_sampling.c: the seeded generator, Gauss-Legendre rules against closed forms and exact
 * polynomial integrals, every pattern's point count and weights (METHOD.md section 3),
 * orthonormality of the SH basis on a Gauss product rule, hemisphere subsets, bad input. */
#include "testutil.h"

#include "rng.h"
#include "sampling.h"
#include "sh.h"

#include <cblas.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* ---- rng ---- */

static void test_rng_deterministic_and_seeding(void **state)
{
    (void)state;
    prt_rng_t a, b;
    prt_rng_seed(&a, 0);
    /* splitmix64's first output from state 0 is a published constant. */
    assert_true(a.s[0] == 0xe220a8397b1dcdafULL);
    prt_rng_seed(&b, 0);
    for (int i = 0; i < 1000; i++)
        assert_true(prt_rng_next(&a) == prt_rng_next(&b));
    prt_rng_seed(&b, 1);
    int same = 0;
    for (int i = 0; i < 1000; i++)
        same += prt_rng_next(&a) == prt_rng_next(&b);
    assert_int_equal(same, 0);
}

/* Seeded moments: for 10^6 draws the sample mean of a uniform has standard deviation
 * 0.29/1000, so the bounds below (about 10 sigma) hold for any decent generator. */
static void test_rng_distributions(void **state)
{
    (void)state;
    prt_rng_t r;
    prt_rng_seed(&r, 12345);
    const int n = 1000000;
    double su = 0, sn = 0, sn2 = 0, sd[3] = {0, 0, 0}, szz = 0;
    for (int i = 0; i < n; i++) {
        double u = prt_rng_uniform(&r);
        assert_true(u >= 0.0 && u < 1.0);
        assert_true(u * 0x1p53 == floor(u * 0x1p53));
        su += u;
        double g = prt_rng_normal(&r);
        sn += g;
        sn2 += g * g;
        double d[3];
        prt_rng_sphere(&r, d);
        assert_true(fabs(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0) < 1e-15);
        for (int k = 0; k < 3; k++) sd[k] += d[k];
        szz += d[2] * d[2];
    }
    assert_true(fabs(su / n - 0.5) < 0.003);
    assert_true(fabs(sn / n) < 0.01);
    assert_true(fabs(sn2 / n - 1.0) < 0.015);
    for (int k = 0; k < 3; k++) assert_true(fabs(sd[k] / n) < 0.006);
    assert_true(fabs(szz / n - 1.0 / 3.0) < 0.003); /* E[z^2] = 1/3 on the sphere */
}

/* ---- Gauss-Legendre ---- */

static void gl_alloc(size_t n, double **x, double **w)
{
    *x = malloc(n * sizeof **x);
    *w = malloc(n * sizeof **w);
    assert_non_null(*x);
    assert_non_null(*w);
}

static void test_gauss_legendre_closed_forms(void **state)
{
    (void)state;
    double x[3], w[3];
    prt_err_t err = {0};
    assert_int_equal(prt_gauss_legendre(1, x, w, &err), PRT_OK);
    assert_true(x[0] == 0.0 && fabs(w[0] - 2.0) < 1e-15);
    assert_int_equal(prt_gauss_legendre(2, x, w, &err), PRT_OK);
    /* nodes to an ulp (1.1e-16 here) */
    assert_true(fabs(x[0] + 1.0 / sqrt(3.0)) < 2e-16 && fabs(x[1] - 1.0 / sqrt(3.0)) < 2e-16);
    assert_true(fabs(w[0] - 1.0) < 1e-15 && fabs(w[1] - 1.0) < 1e-15);
    assert_int_equal(prt_gauss_legendre(3, x, w, &err), PRT_OK);
    assert_true(fabs(x[0] + sqrt(0.6)) < 2e-16 && x[1] == 0.0 && !signbit(x[1]) && fabs(x[2] - sqrt(0.6)) < 2e-16);
    assert_true(fabs(w[0] - 5.0 / 9) < 1e-15 && fabs(w[1] - 8.0 / 9) < 1e-15 &&
                fabs(w[2] - 5.0 / 9) < 1e-15);
    assert_int_equal(prt_gauss_legendre(0, x, w, &err), PRT_ERR_ARG);
    assert_int_equal(err.rc, PRT_ERR_ARG);
}

/* sum_i w_i x_i^k = integral_{-1}^{1} x^k dx = 2/(k+1) (k even), 0 (k odd), for k <= 2n-1.
 * Tolerance: 1e-14 absolute, and for even k relative (k + 20) ulps: a node rounded by half
 * an ulp moves x^k by k/2 ulps relative, which no rule stored in doubles can avoid. */
static void check_gl_exactness(size_t n)
{
    double *x, *w;
    gl_alloc(n, &x, &w);
    prt_err_t err = {0};
    assert_int_equal(prt_gauss_legendre(n, x, w, &err), PRT_OK);
    double sw = 0;
    for (size_t i = 0; i < n; i++) {
        assert_true(x[i] > -1.0 && x[i] < 1.0 && w[i] > 0.0);
        if (i) assert_true(x[i - 1] < x[i]);
        sw += w[i];
    }
    assert_true(fabs(sw - 2.0) < 1e-13);
    double *xp = malloc(n * sizeof *xp); /* x_i^k, updated in place */
    assert_non_null(xp);
    for (size_t i = 0; i < n; i++) xp[i] = 1.0;
    double maxerr = 0;
    for (size_t k = 0; k <= 2 * n - 1; k++) {
        double s = 0;
        for (size_t i = 0; i < n; i++) {
            s += w[i] * xp[i];
            xp[i] *= x[i];
        }
        double exact = (k % 2) ? 0.0 : 2.0 / (double)(k + 1);
        double e = fabs(s - exact);
        if (e > maxerr) maxerr = e;
        if (e > 1e-14 || (exact > 0 && e > (double)(k + 20) * 2.2e-16 * exact))
            fail_msg("n = %zu, k = %zu: sum %.17g, exact %.17g", n, k, s, exact);
    }
    if (maxerr > 1e-14) fail_msg("n = %zu: max error %.3g", n, maxerr);
    free(xp);
    free(x);
    free(w);
}

static void test_gauss_legendre_exact_polynomials(void **state)
{
    (void)state;
    const size_t ns[] = {1, 2, 5, 50, 1000};
    for (size_t i = 0; i < sizeof ns / sizeof ns[0]; i++) check_gl_exactness(ns[i]);
}

/* A large rule: symmetric, ascending, weights summing to 2, and the extreme node matching
 * the Bessel-zero asymptotic t_1 ~ j_{0,1} / (n + 1/2) to its O(n^-2) relative accuracy. */
static void test_gauss_legendre_large(void **state)
{
    (void)state;
    size_t n = 5001;
    double *x, *w;
    gl_alloc(n, &x, &w);
    prt_err_t err = {0};
    assert_int_equal(prt_gauss_legendre(n, x, w, &err), PRT_OK);
    double sw = 0;
    for (size_t i = 0; i < n; i++) {
        sw += w[i];
        assert_true(x[i] == -x[n - 1 - i] && w[i] == w[n - 1 - i]);
        if (i) assert_true(x[i - 1] < x[i]);
    }
    assert_true(x[n / 2] == 0.0);
    assert_true(fabs(sw - 2.0) < 1e-12);
    double j01 = 2.404825557695772768621631879;
    double t1 = j01 / ((double)n + 0.5);
    assert_true(fabs(acos(x[n - 1]) - t1) < 0.1 / ((double)n * n) * t1);
    /* integral of x^(2n-2) = 2/(2n-1), sharply peaked at the ends. */
    double s = 0;
    for (size_t i = 0; i < n; i++) s += w[i] * pow(x[i], (double)(2 * n - 2));
    assert_true(fabs(s - 2.0 / (double)(2 * n - 1)) < 1e-12 * (2.0 / (double)(2 * n - 1)));
    free(x);
    free(w);
}

/* ---- patterns ---- */

static size_t isqrt_ref(size_t x)
{
    size_t r = 0;
    while ((r + 1) * (r + 1) <= x) r++;
    return r;
}

static size_t expected_count(prt_pattern_t p, size_t M)
{
    size_t n = isqrt_ref(M);
    switch (p) {
    case PRT_PATTERN_ELON:
    case PRT_PATTERN_UNI:
    case PRT_PATTERN_MC: return n * n;
    case PRT_PATTERN_ZP: n = isqrt_ref(M / 2); return 2 * n * n;
    case PRT_PATTERN_FIBONACCI: return M;
    case PRT_PATTERN_ELAT: {
        size_t c = 0;
        for (size_t k = 1; k <= n; k++) c += (size_t)floor(n * sin(PI * (k - 0.5) / n)) + 1;
        return c;
    }
    }
    return 0;
}

static void test_patterns_counts_weights_unit(void **state)
{
    (void)state;
    const size_t Ms[] = {1, 2, 3, 8, 64, 100, 500, 999, 1000, 10000, 45602};
    for (int p = PRT_PATTERN_ELON; p <= PRT_PATTERN_FIBONACCI; p++)
        for (size_t i = 0; i < sizeof Ms / sizeof Ms[0]; i++) {
            size_t M = Ms[i];
            if (p == PRT_PATTERN_ZP && M < 2) continue;
            prt_samples_t s = {0};
            prt_err_t err = {0};
            assert_int_equal(prt_samples_make((prt_pattern_t)p, M, 7, &s, &err), PRT_OK);
            if (s.count != expected_count((prt_pattern_t)p, M))
                fail_msg("%s M=%zu: %zu points, expected %zu", prt_pattern_name(p), M, s.count,
                         expected_count((prt_pattern_t)p, M));
            long double sw = 0; /* a double sum of 45,602 terms drifts by 1e-12 itself */
            for (size_t j = 0; j < s.count; j++) {
                const double *d = s.dirs + 3 * j;
                assert_true(fabs(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0) < 1e-15);
                assert_true(s.weights[j] > 0.0);
                sw += s.weights[j];
            }
            if (fabsl(sw - 4 * PI) > 1e-12 * 4 * PI)
                fail_msg("%s M=%zu: weights sum to %.17Lg", prt_pattern_name(p), M, sw);
            prt_samples_free(&s);
            prt_samples_free(&s);
            assert_int_equal(s.count, 0);
            assert_null(s.dirs);
        }
    /* E-Lat keeps about 0.64 M points (2/pi of the square grid). */
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_ELAT, 10000, 0, &s, NULL), PRT_OK);
    assert_true(s.count > 6300 && s.count < 6500);
    prt_samples_free(&s);
}

/* The grids put their points where METHOD.md says: check elon, uni, elat, zp and fibonacci
 * coordinates against the formulas, and mc's points inside their E-Lon cells. */
static void test_pattern_positions(void **state)
{
    (void)state;
    prt_samples_t s = {0};
    size_t n = 7;
    assert_int_equal(prt_samples_make(PRT_PATTERN_ELON, 50, 0, &s, NULL), PRT_OK);
    for (size_t k = 1; k <= n; k++)
        for (size_t l = 0; l < n; l++) {
            const double *d = s.dirs + 3 * ((k - 1) * n + l);
            assert_true(fabs(d[2] - (1.0 - (2.0 * k - 1) / n)) < 1e-15);
            double p = atan2(d[1], d[0]);
            if (p < -1e-12) p += 2 * PI;
            assert_true(fabs(p - 2 * PI * l / n) < 1e-13);
            assert_true(fabs(s.weights[(k - 1) * n + l] - 4 * PI / 49) < 1e-15);
        }
    prt_samples_free(&s);

    assert_int_equal(prt_samples_make(PRT_PATTERN_UNI, 50, 0, &s, NULL), PRT_OK);
    for (size_t k = 1; k <= n; k++) {
        double t = PI * (k - 0.5) / n;
        const double *d = s.dirs + 3 * ((k - 1) * n);
        assert_true(fabs(acos(d[2]) - t) < 1e-13);
        /* METHOD.md's (pi/n)(2 pi/n) sin t up to the factor 2 sin(pi/2n)/(pi/n) */
        double approx = (PI / n) * (2 * PI / n) * sin(t);
        assert_true(fabs(s.weights[(k - 1) * n] / approx - 1.0) < (PI / n) * (PI / n) / 24 * 1.01);
    }
    prt_samples_free(&s);

    assert_int_equal(prt_samples_make(PRT_PATTERN_ELAT, 50, 0, &s, NULL), PRT_OK);
    size_t j = 0;
    for (size_t k = 1; k <= n; k++) {
        double t = PI * (k - 0.5) / n;
        size_t m = (size_t)floor(n * sin(t)) + 1;
        double area = 2 * PI * (cos(t - PI / (2 * n)) - cos(t + PI / (2 * n))) / m;
        for (size_t l = 0; l < m; l++, j++) {
            assert_true(fabs(s.dirs[3 * j + 2] - cos(t)) < 1e-15);
            assert_true(fabs(s.weights[j] - area) < 1e-14 * area);
        }
    }
    assert_int_equal(j, s.count);
    prt_samples_free(&s);

    /* Z-P: n = floor(sqrt(M/2)) = 3 rings of 6 at the zeros of P_3 (0, +-sqrt(3/5)). */
    assert_int_equal(prt_samples_make(PRT_PATTERN_ZP, 19, 0, &s, NULL), PRT_OK);
    assert_int_equal(s.count, 18);
    const double zs[3] = {sqrt(0.6), 0.0, -sqrt(0.6)}, gs[3] = {5.0 / 9, 8.0 / 9, 5.0 / 9};
    for (size_t k = 0; k < 3; k++)
        for (size_t l = 0; l < 6; l++) {
            assert_true(fabs(s.dirs[3 * (6 * k + l) + 2] - zs[k]) < 1e-15);
            assert_true(fabs(s.weights[6 * k + l] - gs[k] * 2 * PI / 6) < 1e-15);
        }
    prt_samples_free(&s);

    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, 101, 0, &s, NULL), PRT_OK);
    double ga = PI * (3 - sqrt(5.0));
    for (size_t k = 0; k < 101; k++) {
        const double *d = s.dirs + 3 * k;
        assert_true(fabs(d[2] - (1.0 - (2.0 * k + 1) / 101)) < 1e-15);
        double st = sqrt(1 - d[2] * d[2]);
        assert_true(fabs(d[0] - st * cos(k * ga)) < 1e-12 && fabs(d[1] - st * sin(k * ga)) < 1e-12);
    }
    prt_samples_free(&s);

    prt_samples_t s2 = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_MC, 50, 99, &s, NULL), PRT_OK);
    assert_int_equal(prt_samples_make(PRT_PATTERN_MC, 50, 99, &s2, NULL), PRT_OK);
    assert_memory_equal(s.dirs, s2.dirs, 3 * s.count * sizeof *s.dirs);
    prt_samples_free(&s2);
    assert_int_equal(prt_samples_make(PRT_PATTERN_MC, 50, 100, &s2, NULL), PRT_OK);
    assert_true(memcmp(s.dirs, s2.dirs, 3 * s.count * sizeof *s.dirs) != 0);
    prt_samples_free(&s2);
    for (size_t k = 0; k < n; k++)
        for (size_t l = 0; l < n; l++) {
            const double *d = s.dirs + 3 * (k * n + l);
            assert_true(d[2] <= 1.0 - 2.0 * k / n + 1e-15 && d[2] >= 1.0 - 2.0 * (k + 1) / n - 1e-15);
            double p = atan2(d[1], d[0]);
            if (p < 0) p += 2 * PI;
            assert_true(p >= 2 * PI * l / n - 1e-12 && p <= 2 * PI * (l + 1) / n + 1e-12);
            assert_true(fabs(s.weights[k * n + l] - 4 * PI / 49) < 1e-15);
        }
    prt_samples_free(&s);
}

/* ---- orthonormality on a Gauss product rule ---- */

/* G[:, J] = Y^T W Y[:, J] over the rule, streamed in row blocks with one DGEMM each; the
 * columns J are given by degree ranges. Returns max |G(i,j) - delta_ij|. */
static double gram_columns_error(int L, const prt_samples_t *s, const size_t *cols, size_t nc)
{
    size_t N = prt_sh_count(L), B = 256;
    prt_sh_table_t *tab = prt_sh_table_new(L);
    double *Y = malloc(B * N * sizeof *Y), *Z = malloc(B * nc * sizeof *Z);
    double *G = calloc(N * nc, sizeof *G);
    assert_non_null(tab);
    assert_non_null(Y);
    assert_non_null(Z);
    assert_non_null(G);
    for (size_t j0 = 0; j0 < s->count; j0 += B) {
        size_t b = s->count - j0 < B ? s->count - j0 : B;
        prt_sh_eval_batch_with(tab, L, b, s->dirs + 3 * j0, Y);
        for (size_t r = 0; r < b; r++)
            for (size_t c = 0; c < nc; c++) Z[r * nc + c] = s->weights[j0 + r] * Y[r * N + cols[c]];
        cblas_dgemm(CblasRowMajor, CblasTrans, CblasNoTrans, (int)N, (int)nc, (int)b, 1.0, Y,
                    (int)N, Z, (int)nc, 1.0, G, (int)nc);
    }
    double maxerr = 0;
    for (size_t i = 0; i < N; i++)
        for (size_t c = 0; c < nc; c++) {
            double e = fabs(G[i * nc + c] - (i == cols[c] ? 1.0 : 0.0));
            if (e > maxerr) maxerr = e;
        }
    free(Y);
    free(Z);
    free(G);
    prt_sh_table_destroy(&tab);
    return maxerr;
}

static void test_orthonormal_on_gauss_product(void **state)
{
    (void)state;
    prt_err_t err = {0};
    /* Full Gram matrices at low degree: L+1 rings and 2L+2 azimuths make Y_i Y_j (degree
     * <= 2L < 2L+2) exact. */
    const int Ls[] = {0, 1, 5, 20, 40};
    for (size_t t = 0; t < sizeof Ls / sizeof Ls[0]; t++) {
        int L = Ls[t];
        prt_samples_t s = {0};
        assert_int_equal(prt_samples_gauss_product((size_t)L + 1, 2 * (size_t)L + 2, &s, &err),
                         PRT_OK);
        size_t N = prt_sh_count(L);
        size_t *cols = malloc(N * sizeof *cols);
        assert_non_null(cols);
        for (size_t i = 0; i < N; i++) cols[i] = i;
        double e = gram_columns_error(L, &s, cols, N);
        if (e > 1e-12) fail_msg("L = %d: Gram error %.3g", L, e);
        free(cols);
        prt_samples_free(&s);
    }
    /* L = 100 (N = 10201): every row of the Gram matrix against all columns of degrees 0, 1,
     * 2, 37, 99 and 100 (the full matrix would be ~10^12 flops). */
    int L = 100;
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_gauss_product(101, 202, &s, &err), PRT_OK);
    const int degs[] = {0, 1, 2, 37, 99, 100};
    size_t cols[600], nc = 0;
    for (size_t d = 0; d < sizeof degs / sizeof degs[0]; d++)
        for (int m = -degs[d]; m <= degs[d]; m++) cols[nc++] = prt_sh_index(degs[d], m);
    double e = gram_columns_error(L, &s, cols, nc);
    if (e > 1e-12) fail_msg("L = 100: Gram error %.3g", e);
    prt_samples_free(&s);
}

/* One ring too few breaks exactness: Y_L^0 squared is not integrated exactly by L rings. */
static void test_gauss_product_degree_limit(void **state)
{
    (void)state;
    int L = 10;
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_gauss_product((size_t)L, 2 * (size_t)L + 2, &s, NULL), PRT_OK);
    size_t col = prt_sh_index(L, 0);
    assert_true(gram_columns_error(L, &s, &col, 1) > 1e-6);
    prt_samples_free(&s);
}

/* ---- hemisphere ---- */

static void test_hemisphere_subset(void **state)
{
    (void)state;
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_ELON, 400, 0, &s, NULL), PRT_OK);
    size_t *idx = malloc(s.count * sizeof *idx);
    assert_non_null(idx);
    /* +z: E-Lon rings k <= n/2 have cos t > 0 (n = 20: the first 10 rings, 200 points). */
    const double up[3] = {0, 0, 1};
    size_t c = prt_samples_hemisphere(&s, up, idx);
    assert_int_equal(c, 200);
    for (size_t i = 0; i < c; i++) assert_int_equal(idx[i], i);
    /* A general normal, not unit length. */
    const double nrm[3] = {0.3, -2.0, 0.7};
    c = prt_samples_hemisphere(&s, nrm, idx);
    size_t expect = 0;
    for (size_t j = 0; j < s.count; j++) {
        const double *d = s.dirs + 3 * j;
        if (d[0] * nrm[0] + d[1] * nrm[1] + d[2] * nrm[2] > 0) {
            assert_true(expect < c);
            assert_int_equal(idx[expect], j);
            expect++;
        }
    }
    assert_int_equal(c, expect);
    assert_true(c > 150 && c < 250);
    free(idx);
    prt_samples_free(&s);
}

/* ---- bad input ---- */

static void test_bad_input(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_pattern_t p = PRT_PATTERN_MC;
    const char *names[] = {"elon", "elat", "uni", "zp", "mc", "fibonacci"};
    for (int i = 0; i < 6; i++) {
        assert_int_equal(prt_pattern_parse(names[i], &p, &err), PRT_OK);
        assert_int_equal(p, i);
        assert_string_equal(prt_pattern_name(p), names[i]);
    }
    assert_int_equal(prt_pattern_parse("gauss", &p, &err), PRT_ERR_ARG);
    assert_int_equal(p, PRT_PATTERN_FIBONACCI); /* unchanged */
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "gauss"));
    assert_non_null(strstr(err.msg, "elon, elat, uni, zp, mc, fibonacci"));
    assert_null(strchr(err.msg, '\n'));
    assert_int_equal(prt_pattern_parse(NULL, &p, NULL), PRT_ERR_ARG);

    prt_samples_t s = {0};
    prt_err_clear(&err);
    assert_int_equal(prt_samples_make(PRT_PATTERN_ELON, 0, 0, &s, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "M = 0"));
    assert_int_equal(s.count, 0);
    assert_null(s.dirs);
    assert_int_equal(prt_samples_make(PRT_PATTERN_ZP, 1, 0, &s, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "too small"));
    assert_null(strchr(err.msg, '\n'));
    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, 0, 0, &s, &err), PRT_ERR_ARG);
    assert_int_equal(prt_samples_make(PRT_PATTERN_UNI, (size_t)1 << 40, 0, &s, &err), PRT_ERR_ARG);
    assert_int_equal(prt_samples_gauss_product(0, 5, &s, &err), PRT_ERR_ARG);
    assert_int_equal(prt_samples_gauss_product(5, 0, &s, &err), PRT_ERR_ARG);
    assert_null(s.dirs);
    prt_samples_free(&s);
    prt_samples_free(NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rng_deterministic_and_seeding),
        cmocka_unit_test(test_rng_distributions),
        cmocka_unit_test(test_gauss_legendre_closed_forms),
        cmocka_unit_test(test_gauss_legendre_exact_polynomials),
        cmocka_unit_test(test_gauss_legendre_large),
        cmocka_unit_test(test_patterns_counts_weights_unit),
        cmocka_unit_test(test_pattern_positions),
        cmocka_unit_test(test_orthonormal_on_gauss_product),
        cmocka_unit_test(test_gauss_product_degree_limit),
        cmocka_unit_test(test_hemisphere_subset),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
