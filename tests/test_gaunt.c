/* test_gaunt.c: real Gaunt coefficients against closed forms and an independent exact
 * product rule, their sparsity, and transfer matrices against direct integration. */
#include "testutil.h"

#include "gaunt.h"
#include "sh.h"

#include <math.h>
#include <stdio.h>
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

/* A reference product rule on the sphere: nt-point Gauss-Legendre in cos t (computed here
 * in long double, independently of the library) times np equal azimuths. It integrates
 * every spherical polynomial of degree <= min(2 nt - 1, np - 1) exactly. Fills the node
 * count, weights and Y_i at every node (row q, stride N). */
typedef struct rule {
    int L;        /* degree of the stored Y values */
    size_t nodes; /* nt * np */
    long double *w; /* weights, summing to 4 pi */
    double *y;    /* nodes x N values Y_i(x_q) */
} rule_t;

/* P_n(t) and P_n'(t) in long double. */
static void legendre_ld(int n, long double t, long double *pn, long double *dpn)
{
    long double p0 = 1, p1 = t;
    for (int j = 2; j <= n; j++) {
        long double p2 = ((2 * j - 1) * t * p1 - (j - 1) * p0) / j;
        p0 = p1;
        p1 = p2;
    }
    *pn = p1;
    *dpn = n * (p0 - t * p1) / (1 - t * t);
}

static rule_t rule_new(int L, int nt, int np)
{
    const long double pi = 3.141592653589793238462643383279502884L;
    size_t N = prt_sh_count(L);
    rule_t r = {L, (size_t)nt * (size_t)np, NULL, NULL};
    r.w = malloc(r.nodes * sizeof *r.w);
    r.y = malloc(r.nodes * N * sizeof *r.y);
    assert_non_null(r.w);
    assert_non_null(r.y);
    for (int a = 0; a < nt; a++) {
        long double t = cosl(pi * (a + 0.75L) / (nt + 0.5L)), pn, dp;
        for (int it = 0; it < 100; it++) {
            legendre_ld(nt, t, &pn, &dp);
            long double dx = pn / dp;
            t -= dx;
            if (fabsl(dx) < 1e-19L) break;
        }
        legendre_ld(nt, t, &pn, &dp);
        long double wt = 2 / ((1 - t * t) * dp * dp);
        for (int b = 0; b < np; b++) {
            size_t q = (size_t)a * (size_t)np + (size_t)b;
            long double p = 2 * pi * b / np, s = sqrtl(1 - t * t);
            double dir[3] = {(double)(s * cosl(p)), (double)(s * sinl(p)), (double)t};
            prt_sh_eval(L, dir, r.y + q * N);
            r.w[q] = wt * 2 * pi / np;
        }
    }
    return r;
}

static void rule_free(rule_t *r)
{
    free(r->w);
    free(r->y);
}

/* |(l1 l2 l3; 0 0 0)|^2 by its closed form (J = l1 + l2 + l3 even, triangle holds). */
static double threej000_squared(int l1, int l2, int l3)
{
    int J = l1 + l2 + l3, g = J / 2;
    double lg = lgamma(J - 2 * l1 + 1.0) + lgamma(J - 2 * l2 + 1.0) + lgamma(J - 2 * l3 + 1.0) -
                lgamma(J + 2.0) +
                2.0 * (lgamma(g + 1.0) - lgamma(g - l1 + 1.0) - lgamma(g - l2 + 1.0) -
                       lgamma(g - l3 + 1.0));
    return exp(lg);
}

static prt_gaunt_t *make(int L)
{
    prt_err_t err = {0};
    prt_gaunt_t *g = prt_gaunt_new(L, &err);
    if (!g) fail_msg("prt_gaunt_new(%d): %s", L, err.msg);
    return g;
}

static void test_degree_zero_and_accessors(void **state)
{
    (void)state;
    prt_gaunt_t *g = make(0);
    assert_int_equal(prt_gaunt_degree(g), 0);
    assert_int_equal(prt_gaunt_size(g), 1);
    assert_int_equal(prt_gaunt_packed_count(g), 1);
    assert_int_equal(prt_gaunt_count(g), 1);
    assert_true(fabs(prt_gaunt_get(g, 0, 0, 0) - 1.0 / sqrt(4 * PI)) < 1e-16);
    prt_gaunt_destroy(&g);
    assert_null(g);
    prt_gaunt_destroy(&g);
    prt_gaunt_destroy(NULL);

    g = make(7);
    assert_int_equal(prt_gaunt_degree(g), 7);
    assert_int_equal(prt_gaunt_size(g), 64);
    assert_int_equal(prt_gaunt_packed_count(g), 2080);
    prt_gaunt_destroy(&g);
}

/* Y_0 is the constant 1/sqrt(4 pi), so G(0, i, j) = delta_ij / sqrt(4 pi), in any order. */
static void test_constant_row(void **state)
{
    (void)state;
    int L = 16;
    prt_gaunt_t *g = make(L);
    size_t N = prt_sh_count(L);
    for (size_t i = 0; i < N; i++)
        for (size_t j = 0; j < N; j++) {
            double want = (i == j) ? 1.0 / sqrt(4 * PI) : 0.0;
            assert_true(fabs(prt_gaunt_get(g, 0, i, j) - want) < 1e-15);
            assert_true(prt_gaunt_get(g, i, 0, j) == prt_gaunt_get(g, 0, i, j));
            assert_true(prt_gaunt_get(g, i, j, 0) == prt_gaunt_get(g, 0, i, j));
        }
    prt_gaunt_destroy(&g);
}

/* m = 0: G = sqrt((2l1+1)(2l2+1)(2l3+1)/(4 pi)) (l1 l2 l3; 0 0 0)^2, and exactly 0 when
 * l1 + l2 + l3 is odd or the triangle fails. */
static void test_zonal_closed_form(void **state)
{
    (void)state;
    int L = 16;
    prt_gaunt_t *g = make(L);
    for (int l1 = 0; l1 <= L; l1++)
        for (int l2 = 0; l2 <= L; l2++)
            for (int l3 = 0; l3 <= L; l3++) {
                double got = prt_gaunt_get(g, prt_sh_index(l1, 0), prt_sh_index(l2, 0),
                                           prt_sh_index(l3, 0));
                int tri = abs(l1 - l2) <= l3 && l3 <= l1 + l2;
                if ((l1 + l2 + l3) % 2 || !tri) {
                    assert_true(got == 0.0);
                    continue;
                }
                double want = sqrt((2.0 * l1 + 1) * (2.0 * l2 + 1) * (2.0 * l3 + 1) / (4 * PI)) *
                              threej000_squared(l1, l2, l3);
                if (fabs(got - want) > 1e-13)
                    fail_msg("(%d %d %d): %.17g, closed form %.17g", l1, l2, l3, got, want);
            }
    prt_gaunt_destroy(&g);
}

/* Every coefficient at degree L against the reference rule, every permutation, and the
 * number of non-zeros against a direct count of the reference's non-zeros. */
static void check_all_against_rule(int L, int nt, int np)
{
    prt_gaunt_t *g = make(L);
    rule_t r = rule_new(L, nt, np);
    size_t N = prt_sh_count(L), nonzero = 0;
    long double *wij = malloc(r.nodes * sizeof *wij);
    assert_non_null(wij);
    double maxerr = 0.0;
    for (size_t i = 0; i < N; i++)
        for (size_t j = i; j < N; j++) {
            for (size_t q = 0; q < r.nodes; q++)
                wij[q] = r.w[q] * r.y[q * N + i] * r.y[q * N + j];
            for (size_t k = j; k < N; k++) {
                long double s = 0;
                for (size_t q = 0; q < r.nodes; q++) s += wij[q] * r.y[q * N + k];
                double ref = (double)s, got = prt_gaunt_get(g, i, j, k);
                double perms[5] = {prt_gaunt_get(g, i, k, j), prt_gaunt_get(g, j, i, k),
                                   prt_gaunt_get(g, j, k, i), prt_gaunt_get(g, k, i, j),
                                   prt_gaunt_get(g, k, j, i)};
                for (int p = 0; p < 5; p++) assert_true(perms[p] == got);
                double e = fabs(got - ref);
                if (e > maxerr) maxerr = e;
                if (e > 1e-12)
                    fail_msg("L=%d G(%zu,%zu,%zu) = %.17g, rule %.17g", L, i, j, k, got, ref);
                /* the reference has no values between rounding noise and true non-zeros */
                if (fabs(ref) > 1e-13 && fabs(ref) < 1e-10)
                    fail_msg("L=%d G(%zu,%zu,%zu): ambiguous reference %.3g", L, i, j, k, ref);
                if (fabs(ref) >= 1e-10) nonzero++;
                if (got != 0.0) assert_true(fabs(got) >= PRT_GAUNT_ZERO);
            }
        }
    assert_int_equal(prt_gaunt_count(g), nonzero);
    free(wij);
    rule_free(&r);
    prt_gaunt_destroy(&g);
}

static void test_all_coefficients_degree_4(void **state)
{
    (void)state;
    check_all_against_rule(4, 20, 40); /* exact to degree 39, 3L = 12 needed */
}

static void test_all_coefficients_degree_7(void **state)
{
    (void)state;
    check_all_against_rule(7, 12, 24); /* exact to degree 23, 3L = 21 needed */
}

static void test_all_coefficients_degree_10(void **state)
{
    (void)state;
    check_all_against_rule(10, 16, 31); /* exact to degree 30 = 3L */
}

/* M = gaunt transfer of the coefficients c of a band-limited o (degree L) equals
 * integral o Y_j Y_k, exact on a rule for degree 3L; the float variant agrees to float
 * rounding; the packing is row-major upper triangle. */
static void check_transfer(int L, uint64_t seed)
{
    prt_gaunt_t *g = make(L);
    size_t N = prt_sh_count(L), P = prt_gaunt_packed_count(g);
    assert_int_equal(P, N * (N + 1) / 2);
    rule_t r = rule_new(L, (3 * L + 2) / 2 + 1, 3 * L + 3);
    double *c = malloc(N * sizeof *c), *M = malloc(P * sizeof *M);
    float *cf = malloc(N * sizeof *cf), *Mf = malloc(P * sizeof *Mf);
    long double *o = malloc(r.nodes * sizeof *o);
    assert_true(c && M && cf && Mf && o);
    for (size_t i = 0; i < N; i++) {
        c[i] = 2.0 * uniform(&seed) - 1.0;
        cf[i] = (float)c[i];
    }
    for (size_t q = 0; q < r.nodes; q++) {
        long double s = 0;
        for (size_t i = 0; i < N; i++) s += (long double)c[i] * r.y[q * N + i];
        o[q] = s * r.w[q];
    }
    prt_gaunt_transfer(g, c, M);
    prt_gaunt_transfer_f(g, cf, Mf);
    double maxabs = 0.0;
    for (size_t p = 0; p < P; p++) maxabs = fmax(maxabs, fabs(M[p]));
    size_t p = 0;
    for (size_t j = 0; j < N; j++)
        for (size_t k = j; k < N; k++, p++) {
            long double s = 0;
            for (size_t q = 0; q < r.nodes; q++) s += o[q] * r.y[q * N + j] * r.y[q * N + k];
            if (fabs(M[p] - (double)s) > 1e-12)
                fail_msg("L=%d M(%zu,%zu) = %.17g, integral %.17Lg", L, j, k, M[p], s);
            if (fabs(Mf[p] - M[p]) > 1e-5 * maxabs)
                fail_msg("L=%d float M(%zu,%zu) = %.9g, double %.17g", L, j, k, Mf[p], M[p]);
        }
    free(c);
    free(M);
    free(cf);
    free(Mf);
    free(o);
    rule_free(&r);
    prt_gaunt_destroy(&g);
}

static void test_transfer_matches_integral(void **state)
{
    (void)state;
    check_transfer(3, 1);
    check_transfer(7, 2);
    check_transfer(10, 3);
}

/* The transfer of a constant occlusion o = 1 (c_0 = sqrt(4 pi)) is the identity. */
static void test_transfer_of_constant_is_identity(void **state)
{
    (void)state;
    int L = 12;
    prt_gaunt_t *g = make(L);
    size_t N = prt_sh_count(L), P = prt_gaunt_packed_count(g);
    double *c = calloc(N, sizeof *c), *M = malloc(P * sizeof *M);
    assert_true(c && M);
    c[0] = sqrt(4 * PI);
    prt_gaunt_transfer(g, c, M);
    size_t p = 0;
    for (size_t j = 0; j < N; j++)
        for (size_t k = j; k < N; k++, p++)
            assert_true(fabs(M[p] - (j == k ? 1.0 : 0.0)) < 1e-14);
    free(c);
    free(M);
    prt_gaunt_destroy(&g);
}

/* The batch form equals one prt_gaunt_transfer_f call per vertex, bit for bit, for block
 * sizes around its block of 8 (partial blocks, one vertex, none). */
static void test_batch_matches_single(void **state)
{
    (void)state;
    const int Ls[] = {0, 2, 7};
    const size_t ns[] = {0, 1, 7, 8, 9, 21};
    for (size_t a = 0; a < sizeof Ls / sizeof Ls[0]; a++) {
        prt_gaunt_t *g = make(Ls[a]);
        size_t N = prt_gaunt_size(g), P = prt_gaunt_packed_count(g), nmax = 21;
        float *c = malloc(nmax * N * sizeof *c), *one = malloc(nmax * P * sizeof *one);
        float *all = malloc((nmax * P + 1) * sizeof *all);
        assert_true(c && one && all);
        uint64_t seed = 5;
        for (size_t i = 0; i < nmax * N; i++) c[i] = (float)(2.0 * uniform(&seed) - 1.0);
        for (size_t v = 0; v < nmax; v++) prt_gaunt_transfer_f(g, c + v * N, one + v * P);
        for (size_t b = 0; b < sizeof ns / sizeof ns[0]; b++) {
            size_t n = ns[b];
            for (size_t i = 0; i <= nmax * P; i++) all[i] = -7.0f;
            prt_gaunt_transfer_batch_f(g, n, c, all);
            assert_memory_equal(all, one, n * P * sizeof *all);
            for (size_t i = n * P; i <= nmax * P; i++) /* nothing written past row n */
                assert_true(all[i] == -7.0f);
        }
        free(c);
        free(one);
        free(all);
        prt_gaunt_destroy(&g);
    }
}

/* The largest degree builds; the triangle G(i, j, k) = 0 for l3 > l1 + l2 holds there too. */
static void test_max_degree(void **state)
{
    (void)state;
    int L = PRT_GAUNT_MAX_DEGREE;
    prt_gaunt_t *g = make(L);
    assert_int_equal(prt_gaunt_degree(g), L);
    assert_true(prt_gaunt_count(g) > 0);
    size_t N = prt_sh_count(L);
    for (size_t i = 0; i < N; i += 37)
        assert_true(fabs(prt_gaunt_get(g, 0, i, i) - 1.0 / sqrt(4 * PI)) < 1e-15);
    assert_true(prt_gaunt_get(g, prt_sh_index(3, 1), prt_sh_index(4, -2), prt_sh_index(L, 3)) ==
                0.0);
    int l = L / 2;
    double want = sqrt((2.0 * l + 1) * (2.0 * l + 1) * (2.0 * L + 1) / (4 * PI)) *
                  threej000_squared(l, l, L);
    assert_true(fabs(prt_gaunt_get(g, prt_sh_index(l, 0), prt_sh_index(l, 0),
                                   prt_sh_index(L, 0)) - want) < 1e-13);
    prt_gaunt_destroy(&g);
}

static void test_bad_degree(void **state)
{
    (void)state;
    prt_err_t err = {0};
    assert_null(prt_gaunt_new(-1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "-1"));
    prt_err_clear(&err);
    assert_null(prt_gaunt_new(PRT_GAUNT_MAX_DEGREE + 1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    char want[32];
    snprintf(want, sizeof want, "%d", PRT_GAUNT_MAX_DEGREE + 1);
    if (!strstr(err.msg, want)) fail_msg("message '%s' lacks '%s'", err.msg, want);
    assert_null(prt_gaunt_new(1000, NULL));
}

/* The mixed table of pairs of degree <= L and a third index of degree <= 2L: every value
 * equals the full table of degree 2L's (1e-13), nothing is missing or extra, each pair's
 * indices ascend, and the triples are counted once. */
static void check_pairs(int L)
{
    prt_err_t err = {0};
    prt_gaunt_t *full = make(2 * L);
    prt_gaunt_t *mix = prt_gaunt_new_pairs(L, 2 * L, &err);
    if (!mix) fail_msg("prt_gaunt_new_pairs(%d, %d): %s", L, 2 * L, err.msg);
    size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L);
    assert_int_equal(prt_gaunt_degree(mix), L);
    assert_int_equal(prt_gaunt_size(mix), N);
    assert_int_equal(prt_gaunt_third_degree(mix), 2 * L);
    assert_int_equal(prt_gaunt_third_size(mix), NK);
    assert_int_equal(prt_gaunt_packed_count(mix), N * (N + 1) / 2);
    size_t p = 0, stored = 0, triples = 0;
    for (size_t j = 0; j < N; j++)
        for (size_t k = j; k < N; k++, p++) {
            const uint16_t *idx;
            const double *val;
            size_t n = prt_gaunt_pair_entries(mix, p, &idx, &val), e = 0;
            for (size_t i = 0; i < NK; i++) {
                double want = prt_gaunt_get(full, i, j, k), got = prt_gaunt_get(mix, i, j, k);
                if (fabs(got - want) > 1e-13)
                    fail_msg("L = %d: G(%zu, %zu, %zu) = %.17g, full table %.17g", L, i, j, k,
                             got, want);
                if (want != 0.0) {
                    stored++;
                    triples += i >= k;
                    assert_true(e < n && idx[e] == i);
                    e++;
                }
            }
            assert_int_equal(e, n);
        }
    assert_int_equal(triples, prt_gaunt_count(mix));
    assert_true(stored > 0);
    prt_gaunt_destroy(&mix);
    prt_gaunt_destroy(&full);
}

static void test_pairs_match_full_table(void **state)
{
    (void)state;
    check_pairs(2);
    check_pairs(5);
    check_pairs(7);
}

/* K = L is prt_gaunt_new(L) entry for entry; transfers from a mixed table read NK
 * coefficients; bad degrees are PRT_ERR_ARG. */
static void test_pairs_square_and_bad(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_gaunt_t *full = make(4), *mix = prt_gaunt_new_pairs(4, 4, &err);
    assert_non_null(mix);
    assert_int_equal(prt_gaunt_count(mix), prt_gaunt_count(full));
    for (size_t p = 0; p < prt_gaunt_packed_count(full); p++) {
        const uint16_t *i1, *i2;
        const double *v1, *v2;
        size_t n1 = prt_gaunt_pair_entries(full, p, &i1, &v1);
        size_t n2 = prt_gaunt_pair_entries(mix, p, &i2, &v2);
        assert_int_equal(n1, n2);
        for (size_t e = 0; e < n1; e++) {
            assert_int_equal(i1[e], i2[e]);
            assert_true(fabs(v1[e] - v2[e]) < 1e-14);
        }
    }
    prt_gaunt_destroy(&mix);
    prt_gaunt_destroy(&full);
    /* M from a mixed table of K = 2L: o = 1 (c_0 = sqrt(4 pi), the rest 0 of NK) gives I. */
    mix = prt_gaunt_new_pairs(3, 6, &err);
    assert_non_null(mix);
    double c[49] = {sqrt(4 * PI)}, M[136];
    prt_gaunt_transfer(mix, c, M);
    for (size_t j = 0, q = 0; j < 16; j++)
        for (size_t k = j; k < 16; k++, q++) assert_true(fabs(M[q] - (j == k)) < 1e-14);
    prt_gaunt_destroy(&mix);
    int bad[][2] = {{-1, 0}, {3, 2}, {3, 7}, {17, 33}};
    for (size_t b = 0; b < sizeof bad / sizeof bad[0]; b++) {
        prt_err_clear(&err);
        assert_null(prt_gaunt_new_pairs(bad[b][0], bad[b][1], &err));
        assert_int_equal(err.rc, PRT_ERR_ARG);
    }
    assert_null(prt_gaunt_new_pairs(-1, -1, NULL));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_degree_zero_and_accessors),
        cmocka_unit_test(test_constant_row),
        cmocka_unit_test(test_zonal_closed_form),
        cmocka_unit_test(test_all_coefficients_degree_4),
        cmocka_unit_test(test_all_coefficients_degree_7),
        cmocka_unit_test(test_all_coefficients_degree_10),
        cmocka_unit_test(test_transfer_matches_integral),
        cmocka_unit_test(test_transfer_of_constant_is_identity),
        cmocka_unit_test(test_batch_matches_single),
        cmocka_unit_test(test_max_degree),
        cmocka_unit_test(test_bad_degree),
        cmocka_unit_test(test_pairs_match_full_table),
        cmocka_unit_test(test_pairs_square_and_bad),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
