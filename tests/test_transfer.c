/* test_transfer.c: the transfer matrix from occlusion coefficients (the Gaunt route) against
 * the direct numeric integral, the relight A(e) c against M e, the relight's bytes across
 * threads, blocks and strides, a closed form, and bad input. The coefficients are projected
 * here by a plain double loop, independently of the library. */
#include "testutil.h"

#include "sampling.h"
#include "sh.h"
#include "transfer.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* Directions of every test: 1000 Fibonacci points, weight 4 pi / 1000. */
#define S_DIRS 1000

/* A small seeded generator (splitmix64). */
static uint64_t next_u64(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static double uniform(uint64_t *state) { return (double)(next_u64(state) >> 11) * 0x1p-53; }

static prt_samples_t fibonacci(void)
{
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, S_DIRS, 0, &s, NULL), PRT_OK);
    assert_int_equal(s.count, S_DIRS);
    return s;
}

/* Words of one vertex's bits. */
#define WORDS ((S_DIRS + 63) / 64)

/* Random bits: each direction visible with probability 1/2. */
static void random_bits(uint64_t *seed, uint64_t row[WORDS])
{
    for (size_t w = 0; w < WORDS; w++) row[w] = next_u64(seed);
}

/* A half-plane occluder over a vertex with normal +z: directions above the tangent plane are
 * visible unless they pass through the wall x >= 0.5 z (a half-plane leaning over the
 * vertex). */
static void half_plane_bits(const prt_samples_t *s, uint64_t row[WORDS])
{
    memset(row, 0, WORDS * sizeof *row);
    for (size_t q = 0; q < s->count; q++) {
        const double *d = s->dirs + 3 * q;
        if (d[2] > 0 && d[0] < 0.5 * d[2]) row[q / 64] |= (uint64_t)1 << (q % 64);
    }
}

/* c_i = sum_s w_s o(x_s) Y_i(x_s) for i < (K+1)^2, in double, rounded to float. */
static void project(const prt_samples_t *s, int K, const uint64_t row[WORDS], float *c)
{
    size_t NK = prt_sh_count(K);
    double *y = malloc(NK * sizeof *y), *acc = calloc(NK, sizeof *acc);
    assert_non_null(y);
    assert_non_null(acc);
    for (size_t q = 0; q < s->count; q++) {
        if (!((row[q / 64] >> (q % 64)) & 1u)) continue;
        prt_sh_eval(K, s->dirs + 3 * q, y);
        for (size_t i = 0; i < NK; i++) acc[i] += s->weights[q] * y[i];
    }
    for (size_t i = 0; i < NK; i++) c[i] = (float)acc[i];
    free(y);
    free(acc);
}

static prt_transfer_t *make_transfer(int L)
{
    prt_err_t err = {0};
    prt_transfer_t *t = prt_transfer_new(L, &err);
    if (!t) fail_msg("prt_transfer_new(%d): %s", L, err.msg);
    return t;
}

/* sum_i c_i G(i,j,k) equals the numeric sum_s w_s o_s Y_j Y_k (1e-5) for three random
 * vertices and a half-plane occluder. */
static void check_gaunt_vs_numeric(int L)
{
    prt_samples_t s = fibonacci();
    prt_transfer_t *t = make_transfer(L);
    assert_int_equal(prt_transfer_degree(t), L);
    size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L), P = N * (N + 1) / 2;
    assert_int_equal(prt_transfer_packed_count(t), P);
    enum { V = 4 };
    uint64_t bits[V][WORDS], seed = 77 + (uint64_t)L;
    for (int v = 0; v < V - 1; v++) random_bits(&seed, bits[v]);
    half_plane_bits(&s, bits[V - 1]);
    float *c = malloc(V * NK * sizeof *c), *M = malloc(V * P * sizeof *M);
    double *Mn = malloc(V * P * sizeof *Mn);
    assert_non_null(c);
    assert_non_null(M);
    assert_non_null(Mn);
    for (int v = 0; v < V; v++) project(&s, 2 * L, bits[v], c + v * NK);
    prt_err_t err = {0};
    assert_int_equal(prt_transfer_from_coeffs(t, c, NK, V, M, &err), PRT_OK);
    assert_int_equal(
        prt_transfer_numeric(s.dirs, s.weights, s.count, L, &bits[0][0], WORDS, V, Mn, &err),
        PRT_OK);
    double worst = 0;
    for (size_t q = 0; q < V * P; q++) worst = fmax(worst, fabs((double)M[q] - Mn[q]));
    if (!(worst <= 1e-5)) fail_msg("L = %d: max |M_gaunt - M_numeric| = %g", L, worst);
    /* M_00 = c_0 / sqrt(4 pi) (G(0,0,0) = 1 / sqrt(4 pi)) */
    for (int v = 0; v < V; v++)
        assert_true(fabs(Mn[v * P] - c[v * NK] / sqrt(4 * PI)) < 1e-6);
    free(c);
    free(M);
    free(Mn);
    prt_transfer_destroy(&t);
    prt_samples_free(&s);
}

static void test_gaunt_vs_numeric_2(void **state)
{
    (void)state;
    check_gaunt_vs_numeric(2);
}

static void test_gaunt_vs_numeric_7(void **state)
{
    (void)state;
    check_gaunt_vs_numeric(7);
}

static void test_gaunt_vs_numeric_12(void **state)
{
    (void)state;
    check_gaunt_vs_numeric(12);
}

/* M of a vertex is the same bytes alone and in any block, and from rows of a larger stride
 * (order 3 from order-7-sized rows). */
static void test_from_coeffs_bytes(void **state)
{
    (void)state;
    prt_samples_t s = fibonacci();
    const int L = 3;
    size_t NK = prt_sh_count(2 * L), NK7 = prt_sh_count(14), P = 136;
    enum { V = 11 };
    uint64_t seed = 3, row[WORDS];
    float *c = malloc(V * NK7 * sizeof *c), *c3 = malloc(V * NK * sizeof *c3);
    float *all = malloc(V * P * sizeof *all), *wide = malloc(V * P * sizeof *wide), one[136];
    assert_true(c && c3 && all && wide);
    for (int v = 0; v < V; v++) {
        random_bits(&seed, row);
        project(&s, 14, row, c + v * NK7);
        memcpy(c3 + v * NK, c + v * NK7, NK * sizeof *c);
    }
    prt_transfer_t *t = make_transfer(L);
    assert_int_equal(prt_transfer_from_coeffs(t, c3, NK, V, all, NULL), PRT_OK);
    assert_int_equal(prt_transfer_from_coeffs(t, c, NK7, V, wide, NULL), PRT_OK);
    assert_memory_equal(all, wide, V * P * sizeof *all);
    for (int v = 0; v < V; v++) {
        assert_int_equal(prt_transfer_from_coeffs(t, c3 + v * NK, NK, 1, one, NULL), PRT_OK);
        assert_memory_equal(one, all + v * P, sizeof one);
    }
    prt_transfer_destroy(&t);
    free(c), free(c3), free(all), free(wide);
    prt_samples_free(&s);
}

static prt_relight_t *make_relight(int L, const double *env)
{
    prt_err_t err = {0};
    prt_relight_t *r = prt_relight_new(L, env, &err);
    if (!r) fail_msg("prt_relight_new(%d): %s", L, err.msg);
    assert_int_equal(prt_relight_degree(r), L);
    return r;
}

/* A(e) c equals prt_transfer_apply(M, e) with M = sum_i c_i G (1e-5 of the largest value of
 * the channel), for several random environments, random and geometric occlusion. */
static void test_relight_matches_apply(void **state)
{
    (void)state;
    prt_samples_t s = fibonacci();
    const int degrees[] = {1, 4, 7};
    uint64_t seed = 4242;
    for (size_t d = 0; d < sizeof degrees / sizeof degrees[0]; d++) {
        int L = degrees[d];
        size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L), P = N * (N + 1) / 2;
        enum { V = 5 };
        uint64_t bits[V][WORDS];
        for (int v = 0; v < V - 1; v++) random_bits(&seed, bits[v]);
        half_plane_bits(&s, bits[V - 1]);
        float *c = malloc(V * NK * sizeof *c), *M = malloc(V * P * sizeof *M);
        float *light = malloc(V * 3 * N * sizeof *light), *e = malloc(3 * N * sizeof *e);
        float *ref = malloc(N * sizeof *ref);
        double *env = malloc(3 * N * sizeof *env);
        assert_true(c && M && light && e && ref && env);
        for (int v = 0; v < V; v++) project(&s, 2 * L, bits[v], c + v * NK);
        prt_transfer_t *t = make_transfer(L);
        assert_int_equal(prt_transfer_from_coeffs(t, c, NK, V, M, NULL), PRT_OK);
        for (int trial = 0; trial < 4; trial++) {
            for (size_t q = 0; q < 3 * N; q++) {
                e[q] = (float)(2 * uniform(&seed) - 1) / (float)(1 + prt_sh_degree_of(q % N));
                env[q] = e[q];
            }
            prt_relight_t *r = make_relight(L, env);
            assert_int_equal(prt_relight_vertices(r, c, NK, V, 1, light, NULL), PRT_OK);
            for (int v = 0; v < V; v++)
                for (int ch = 0; ch < 3; ch++) {
                    prt_transfer_apply(M + v * P, L, e + ch * N, ref);
                    const float *got = light + (v * 3 + ch) * N;
                    double big = 0, worst = 0;
                    for (size_t j = 0; j < N; j++) {
                        big = fmax(big, fabs(ref[j]));
                        worst = fmax(worst, fabs((double)got[j] - ref[j]));
                    }
                    if (!(worst <= 1e-5 * big))
                        fail_msg("L = %d vertex %d channel %d: |A c - M e| = %g of %g", L, v,
                                 ch, worst, big);
                }
            prt_relight_destroy(&r);
        }
        prt_transfer_destroy(&t);
        free(c);
        free(M);
        free(light);
        free(e);
        free(ref);
        free(env);
    }
    prt_samples_free(&s);
}

/* The same bytes for 1, 2 and 3 threads, for a vertex alone and in a block, and from rows of
 * a larger stride (order 5 from order-7-sized rows equals order 5 from order-5 rows). */
static void test_relight_bytes(void **state)
{
    (void)state;
    prt_samples_t s = fibonacci();
    const int L = 7, L5 = 5;
    size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L), N5 = prt_sh_count(L5),
           NK5 = prt_sh_count(2 * L5);
    enum { V = 37 };
    uint64_t seed = 99, row[WORDS];
    float *c = malloc(V * NK * sizeof *c), *c5 = malloc(V * NK5 * sizeof *c5);
    assert_non_null(c);
    assert_non_null(c5);
    for (int v = 0; v < V; v++) {
        random_bits(&seed, row);
        project(&s, 2 * L, row, c + v * NK);
        memcpy(c5 + v * NK5, c + v * NK, NK5 * sizeof *c); /* the prefix, by construction */
    }
    double env[3 * 64];
    for (size_t q = 0; q < 3 * N; q++) env[q] = 2 * uniform(&seed) - 1;
    prt_relight_t *r = make_relight(L, env);
    float *one = malloc(V * 3 * N * sizeof *one), *other = malloc(V * 3 * N * sizeof *other);
    assert_non_null(one);
    assert_non_null(other);
    assert_int_equal(prt_relight_vertices(r, c, NK, V, 0, one, NULL), PRT_OK);
    for (int threads = 1; threads <= 3; threads++) {
        memset(other, 0xff, V * 3 * N * sizeof *other);
        assert_int_equal(prt_relight_vertices(r, c, NK, V, threads, other, NULL), PRT_OK);
        assert_memory_equal(one, other, V * 3 * N * sizeof *one);
    }
    assert_int_equal(prt_relight_vertices(r, c, NK, V, 100, other, NULL), PRT_OK);
    assert_memory_equal(one, other, V * 3 * N * sizeof *one);
    for (int v = 0; v + 1 < V; v += 5) { /* alone, and as the first of a pair */
        float alone[3 * 64];
        assert_int_equal(prt_relight_vertices(r, c + v * NK, NK, 1, 1, alone, NULL), PRT_OK);
        assert_memory_equal(alone, one + v * 3 * N, sizeof alone);
        assert_int_equal(prt_relight_vertices(r, c + v * NK, NK, 2, 1, other, NULL), PRT_OK);
        assert_memory_equal(other, one + v * 3 * N, sizeof alone);
    }
    prt_relight_destroy(&r);

    /* Order 5: env's first N5 coefficients of each channel; stride NK (order 7) vs NK5. */
    double env5[3 * 36];
    for (int ch = 0; ch < 3; ch++) memcpy(env5 + ch * N5, env + ch * N, N5 * sizeof *env);
    r = make_relight(L5, env5);
    float *l5 = malloc(V * 3 * N5 * sizeof *l5), *l7 = malloc(V * 3 * N5 * sizeof *l7);
    assert_non_null(l5);
    assert_non_null(l7);
    assert_int_equal(prt_relight_vertices(r, c5, NK5, V, 2, l5, NULL), PRT_OK);
    assert_int_equal(prt_relight_vertices(r, c, NK, V, 3, l7, NULL), PRT_OK);
    assert_memory_equal(l5, l7, V * 3 * N5 * sizeof *l5);
    prt_relight_destroy(&r);
    prt_relight_destroy(&r);
    prt_relight_destroy(NULL);
    free(l5);
    free(l7);
    free(one);
    free(other);
    free(c);
    free(c5);
    prt_samples_free(&s);
}

/* Nothing in the way (o = 1: c = (sqrt(4 pi), 0, ...), so M = I): the light is the
 * environment itself, light_c,j = e_c,j. At L = 0 with a constant map:
 * A = G(0,0,0) e = e / sqrt(4 pi), times c_0 = sqrt(4 pi) gives e. Up to the highest degree. */
static void test_relight_unoccluded_closed_form(void **state)
{
    (void)state;
    const int degrees[] = {0, 3, PRT_MAX_DEGREE};
    for (size_t d = 0; d < sizeof degrees / sizeof degrees[0]; d++) {
        int L = degrees[d];
        size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L), P = N * (N + 1) / 2;
        float *c = calloc(2 * NK, sizeof *c), *light = malloc(2 * 3 * N * sizeof *light);
        float *M = malloc(P * sizeof *M);
        double *env = malloc(3 * N * sizeof *env);
        assert_true(c && light && M && env);
        c[0] = c[NK] = (float)sqrt(4 * PI);
        for (size_t q = 0; q < 3 * N; q++) env[q] = 0.25 + 0.5 * (double)q;
        prt_relight_t *r = make_relight(L, env);
        assert_int_equal(prt_relight_vertices(r, c, NK, 2, 2, light, NULL), PRT_OK);
        for (size_t q = 0; q < 2 * 3 * N; q++)
            if (!(fabs(light[q] - env[q % (3 * N)]) <= 1e-6 * env[q % (3 * N)]))
                fail_msg("L = %d: light %zu = %.9g, want %.9g", L, q, light[q],
                         env[q % (3 * N)]);
        prt_relight_destroy(&r);
        prt_transfer_t *t = make_transfer(L);
        assert_int_equal(prt_transfer_from_coeffs(t, c, NK, 1, M, NULL), PRT_OK);
        for (size_t j = 0, p = 0; j < N; j++)
            for (size_t k = j; k < N; k++, p++) assert_true(fabs(M[p] - (j == k)) < 1e-6);
        prt_transfer_destroy(&t);
        free(c), free(light), free(M), free(env);
    }
}

static void test_bad_arguments(void **state)
{
    (void)state;
    prt_err_t err = {0};
    assert_null(prt_transfer_new(-1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "-1"));
    prt_err_clear(&err);
    assert_null(prt_transfer_new(PRT_MAX_DEGREE + 1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_transfer_new(100, NULL));

    prt_transfer_t *t = make_transfer(2);
    float c[25] = {0}, M[45];
    prt_err_clear(&err);
    assert_int_equal(prt_transfer_from_coeffs(t, NULL, 25, 1, M, &err), PRT_ERR_ARG);
    assert_int_equal(prt_transfer_from_coeffs(t, c, 25, 1, NULL, &err), PRT_ERR_ARG);
    prt_err_clear(&err);
    assert_int_equal(prt_transfer_from_coeffs(t, c, 24, 1, M, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "24"));
    assert_int_equal(prt_transfer_from_coeffs(t, NULL, 25, 0, NULL, NULL), PRT_OK);
    prt_transfer_destroy(&t);
    prt_transfer_destroy(&t);
    prt_transfer_destroy(NULL);

    prt_samples_t s = fibonacci();
    uint64_t bits[WORDS] = {0};
    double Mn[45];
    const double *D = s.dirs, *W = s.weights;
    assert_int_equal(prt_transfer_numeric(NULL, W, S_DIRS, 2, bits, WORDS, 1, Mn, NULL),
                     PRT_ERR_ARG);
    assert_int_equal(prt_transfer_numeric(D, NULL, S_DIRS, 2, bits, WORDS, 1, Mn, NULL),
                     PRT_ERR_ARG);
    assert_int_equal(prt_transfer_numeric(D, W, 0, 2, bits, WORDS, 1, Mn, NULL), PRT_ERR_ARG);
    assert_int_equal(prt_transfer_numeric(D, W, S_DIRS, 17, bits, WORDS, 1, Mn, NULL),
                     PRT_ERR_ARG);
    assert_int_equal(prt_transfer_numeric(D, W, S_DIRS, 2, NULL, WORDS, 1, Mn, NULL),
                     PRT_ERR_ARG);
    assert_int_equal(prt_transfer_numeric(D, W, S_DIRS, 2, bits, WORDS, 1, NULL, NULL),
                     PRT_ERR_ARG);
    prt_err_clear(&err);
    assert_int_equal(prt_transfer_numeric(D, W, S_DIRS, 2, bits, WORDS - 1, 1, Mn, &err),
                     PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "15"));
    prt_samples_free(&s);

    double env[27] = {1};
    prt_err_clear(&err);
    assert_null(prt_relight_new(-1, env, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_relight_new(PRT_MAX_DEGREE + 1, env, NULL));
    assert_null(prt_relight_new(2, NULL, NULL));
    env[13] = NAN;
    prt_err_clear(&err);
    assert_null(prt_relight_new(2, env, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "coefficient 4 of channel 1"));
    env[13] = INFINITY;
    assert_null(prt_relight_new(2, env, NULL));
    env[13] = 0;
    prt_relight_t *r = make_relight(2, env);
    float light[27];
    assert_int_equal(prt_relight_vertices(r, NULL, 25, 1, 1, light, NULL), PRT_ERR_ARG);
    assert_int_equal(prt_relight_vertices(r, c, 25, 1, 1, NULL, NULL), PRT_ERR_ARG);
    prt_err_clear(&err);
    assert_int_equal(prt_relight_vertices(r, c, 24, 1, 1, light, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "24"));
    assert_int_equal(prt_relight_vertices(r, c, 25, 1, -1, light, NULL), PRT_ERR_ARG);
    assert_int_equal(prt_relight_vertices(r, NULL, 25, 0, 2, NULL, NULL), PRT_OK);
    prt_relight_destroy(&r);
}

/* prt_transfer_apply on a hand-made symmetric matrix against the dense product. */
static void test_apply(void **state)
{
    (void)state;
    const int L = 3;
    size_t N = prt_sh_count(L);
    float M[136], e[16], out[16];
    uint64_t seed = 5;
    double dense[16][16];
    for (size_t j = 0, p = 0; j < N; j++)
        for (size_t k = j; k < N; k++, p++) {
            M[p] = (float)(2 * uniform(&seed) - 1);
            dense[j][k] = dense[k][j] = M[p];
        }
    for (size_t j = 0; j < N; j++) e[j] = (float)uniform(&seed);
    prt_transfer_apply(M, L, e, out);
    for (size_t j = 0; j < N; j++) {
        double want = 0;
        for (size_t k = 0; k < N; k++) want += dense[j][k] * e[k];
        assert_true(fabs(out[j] - want) < 1e-6);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gaunt_vs_numeric_2),
        cmocka_unit_test(test_gaunt_vs_numeric_7),
        cmocka_unit_test(test_gaunt_vs_numeric_12),
        cmocka_unit_test(test_from_coeffs_bytes),
        cmocka_unit_test(test_relight_matches_apply),
        cmocka_unit_test(test_relight_bytes),
        cmocka_unit_test(test_relight_unoccluded_closed_form),
        cmocka_unit_test(test_bad_arguments),
        cmocka_unit_test(test_apply),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
