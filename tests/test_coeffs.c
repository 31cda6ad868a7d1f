/* test_coeffs.c: the occlusion coefficients c from bits against a plain double sum, at three
 * degrees on two direction sets; every SIMD path the same bytes; bits past S, V = 0 and bad
 * arguments; the prefix property; a row's bytes independent of its block; the bunny's real
 * bits; and the SIMD path names and their choice from the environment. */
#include "testutil.h"

#include "accel.h"
#include "coeffs.h"
#include "mesh.h"
#include "occlusion.h"
#include "rng.h"
#include "sampling.h"
#include "sh.h"
#include "simd.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const prt_simd_t PATHS[] = {PRT_SIMD_SCALAR, PRT_SIMD_SSE2, PRT_SIMD_AVX2};
#define PATH_COUNT 3

/* Random bits: every word of every row random, so the bits past S are garbage too. */
static uint64_t *random_bits(size_t V, size_t words, uint64_t seed)
{
    prt_rng_t rng;
    prt_rng_seed(&rng, seed);
    uint64_t *bits = malloc((V * words + 1) * sizeof *bits);
    assert_non_null(bits);
    for (size_t k = 0; k < V * words; k++)
        bits[k] = prt_rng_next(&rng);
    return bits;
}

static prt_samples_t make_set(prt_pattern_t p, size_t M)
{
    prt_samples_t s = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_samples_make(p, M, 0, &s, &err), PRT_OK);
    return s;
}

/* The reference: c_i = sum_s w_s o_s Y_i(x_s) in double, for one row of bits. */
static void reference_row(const prt_samples_t *s, int K, const uint64_t *row, double *c)
{
    size_t N = prt_sh_count(K);
    double *y = malloc(N * sizeof *y);
    assert_non_null(y);
    memset(c, 0, N * sizeof *c);
    for (size_t q = 0; q < s->count; q++) {
        if (!((row[q / 64] >> (q % 64)) & 1))
            continue;
        prt_sh_eval(K, s->dirs + 3 * q, y);
        for (size_t i = 0; i < N; i++)
            c[i] += s->weights[q] * y[i];
    }
    free(y);
}

/* The largest |c - reference| over rows r of V with r % step == 0. */
static double worst_vs_reference(const prt_samples_t *s, int K, const uint64_t *bits,
                                 size_t words, size_t V, size_t step, const float *c)
{
    size_t N = prt_sh_count(K);
    double *ref = malloc(N * sizeof *ref), worst = 0;
    assert_non_null(ref);
    for (size_t r = 0; r < V; r += step) {
        reference_row(s, K, bits + r * words, ref);
        for (size_t i = 0; i < N; i++)
            worst = fmax(worst, fabs((double)c[r * N + i] - ref[i]));
    }
    free(ref);
    return worst;
}

/* c on every available path; each must be the bytes of SCALAR. Returns SCALAR's c. */
static float *all_paths_agree(const prt_coeffs_t *t, const uint64_t *bits, size_t words, size_t V)
{
    size_t N = prt_coeffs_count(t);
    prt_err_t err = {0};
    float *base = malloc((V * N + 1) * sizeof *base), *c = malloc((V * N + 1) * sizeof *c);
    assert_non_null(base);
    assert_non_null(c);
    assert_int_equal(prt_coeffs_from_bits(t, bits, words, V, PRT_SIMD_SCALAR, base, &err), PRT_OK);
    for (int p = 0; p < PATH_COUNT; p++) {
        if (!prt_simd_available(PATHS[p]))
            continue;
        memset(c, 0xa5, V * N * sizeof *c);
        assert_int_equal(prt_coeffs_from_bits(t, bits, words, V, PATHS[p], c, &err), PRT_OK);
        if (memcmp(c, base, V * N * sizeof *c) != 0)
            fail_msg("path %s differs from scalar at K = %d", prt_simd_name(PATHS[p]),
                     prt_coeffs_degree(t));
    }
    assert_int_equal(prt_coeffs_from_bits(t, bits, words, V, PRT_SIMD_AUTO, c, &err), PRT_OK);
    assert_memory_equal(c, base, V * N * sizeof *c);
    free(c);
    return base;
}

/* ---- tests ------------------------------------------------------------------------------ */

static void test_simd_names(void **state)
{
    (void)state;
    prt_err_t err = {0};
    for (int k = 0; k <= 3; k++) {
        prt_simd_t p = PRT_SIMD_AUTO;
        assert_int_equal(prt_simd_parse(prt_simd_name((prt_simd_t)k), &p, &err), PRT_OK);
        assert_int_equal(p, k);
    }
    assert_string_equal(prt_simd_name((prt_simd_t)7), "unknown");
    prt_simd_t p = PRT_SIMD_SSE2;
    assert_int_equal(prt_simd_parse("avx512", &p, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "avx512"));
    assert_int_equal(p, PRT_SIMD_SSE2); /* untouched */
    assert_int_equal(prt_simd_parse(NULL, &p, &err), PRT_ERR_ARG);
    assert_true(prt_simd_available(PRT_SIMD_AUTO));
    assert_true(prt_simd_available(PRT_SIMD_SCALAR));
    assert_false(prt_simd_available((prt_simd_t)7));
#if defined(__x86_64__)
    assert_true(prt_simd_available(PRT_SIMD_SSE2));
#endif
}

static void test_simd_resolve(void **state)
{
    (void)state;
    const char *saved = getenv("PRT_SIMD");
    char *keep = saved ? strdup(saved) : NULL;
    prt_simd_t widest = prt_simd_available(PRT_SIMD_AVX2)   ? PRT_SIMD_AVX2
                        : prt_simd_available(PRT_SIMD_SSE2) ? PRT_SIMD_SSE2
                                                            : PRT_SIMD_SCALAR;
    unsetenv("PRT_SIMD");
    assert_int_equal(prt_simd_resolve(PRT_SIMD_AUTO), widest);
    setenv("PRT_SIMD", "scalar", 1);
    assert_int_equal(prt_simd_resolve(PRT_SIMD_AUTO), PRT_SIMD_SCALAR);
    assert_int_equal(prt_simd_resolve(PRT_SIMD_SSE2), PRT_SIMD_SSE2); /* not AUTO: as given */
    setenv("PRT_SIMD", "sse2", 1);
    assert_int_equal(prt_simd_resolve(PRT_SIMD_AUTO),
                     prt_simd_available(PRT_SIMD_SSE2) ? PRT_SIMD_SSE2 : widest);
    setenv("PRT_SIMD", "bogus", 1);
    assert_int_equal(prt_simd_resolve(PRT_SIMD_AUTO), widest);
    setenv("PRT_SIMD", "auto", 1);
    assert_int_equal(prt_simd_resolve(PRT_SIMD_AUTO), widest);
    if (keep)
        setenv("PRT_SIMD", keep, 1);
    else
        unsetenv("PRT_SIMD");
    free(keep);
}

static void test_table(void **state)
{
    (void)state;
    prt_samples_t s = make_set(PRT_PATTERN_FIBONACCI, 100);
    prt_err_t err = {0};
    const int K = 5;
    prt_coeffs_t *t = prt_coeffs_new(s.dirs, s.weights, s.count, K, &err);
    assert_non_null(t);
    assert_int_equal(prt_coeffs_degree(t), K);
    assert_int_equal(prt_coeffs_count(t), 36);
    assert_int_equal(prt_coeffs_directions(t), 100);
    assert_int_equal(prt_coeffs_table_stride(t), 36);
    prt_coeffs_t *t6 = prt_coeffs_new(s.dirs, s.weights, s.count, 6, &err);
    assert_non_null(t6);
    assert_int_equal(prt_coeffs_table_stride(t6), 52); /* 49 rounded up */
    const double *T = prt_coeffs_table(t6);
    assert_int_equal((uintptr_t)T % 32, 0);
    double y[1089];
    for (size_t q = 0; q < s.count; q++) {
        prt_sh_eval(PRT_COEFFS_MAX_DEGREE, s.dirs + 3 * q, y);
        for (size_t i = 0; i < 49; i++) {
            double want = s.weights[q] * y[i];
            assert_memory_equal(&T[q * 52 + i], &want, sizeof want);
        }
        for (size_t i = 49; i < 52; i++)
            assert_true(T[q * 52 + i] == 0.0);
    }
    prt_coeffs_destroy(&t6);
    prt_coeffs_destroy(&t);
    prt_coeffs_destroy(&t); /* safe twice */
    assert_null(t);
    prt_coeffs_destroy(NULL);
    prt_samples_free(&s);
}

/* c against the double reference, at K = 4, 14, 24 on Fibonacci and Z-P sets. */
static void test_reference(void **state)
{
    (void)state;
    const prt_pattern_t patterns[] = {PRT_PATTERN_FIBONACCI, PRT_PATTERN_ZP};
    const int degrees[] = {4, 14, 24};
    for (int p = 0; p < 2; p++) {
        prt_samples_t s = make_set(patterns[p], 1000);
        size_t words = prt_occlusion_stride(s.count), V = 6;
        uint64_t *bits = random_bits(V, words, 11 + (uint64_t)p);
        for (int d = 0; d < 3; d++) {
            prt_err_t err = {0};
            prt_coeffs_t *t = prt_coeffs_new(s.dirs, s.weights, s.count, degrees[d], &err);
            assert_non_null(t);
            float *c = all_paths_agree(t, bits, words, V);
            double worst = worst_vs_reference(&s, degrees[d], bits, words, V, 1, c);
            if (!(worst < 1e-5))
                fail_msg("%s, K = %d: |c - reference| = %g", prt_pattern_name(patterns[p]),
                         degrees[d], worst);
            free(c);
            prt_coeffs_destroy(&t);
        }
        free(bits);
        prt_samples_free(&s);
    }
}

/* Every path the same bytes at degrees whose rows end anywhere within a vector and a block. */
static void test_paths_identical(void **state)
{
    (void)state;
    prt_samples_t s = make_set(PRT_PATTERN_FIBONACCI, 777);
    size_t words = prt_occlusion_stride(s.count), V = 5;
    uint64_t *bits = random_bits(V, words, 5);
    for (int K = 0; K <= PRT_COEFFS_MAX_DEGREE; K++) {
        prt_err_t err = {0};
        prt_coeffs_t *t = prt_coeffs_new(s.dirs, s.weights, s.count, K, &err);
        assert_non_null(t);
        free(all_paths_agree(t, bits, words, V));
        prt_coeffs_destroy(&t);
    }
    free(bits);
    prt_samples_free(&s);
}

/* Bits past S, in the last direction word and in extra words, change nothing. */
static void test_bits_past_s(void **state)
{
    (void)state;
    prt_samples_t s = make_set(PRT_PATTERN_FIBONACCI, 200); /* 3 words + 8 bits */
    prt_err_t err = {0};
    prt_coeffs_t *t = prt_coeffs_new(s.dirs, s.weights, s.count, 14, &err);
    assert_non_null(t);
    size_t N = prt_coeffs_count(t), wide = 6, V = 3;
    uint64_t *noisy = random_bits(V, wide, 9), *clean = calloc(V * 4, sizeof *clean);
    assert_non_null(clean);
    for (size_t r = 0; r < V; r++) {
        memcpy(clean + 4 * r, noisy + wide * r, 4 * sizeof *clean);
        clean[4 * r + 3] &= ((uint64_t)1 << 8) - 1;
    }
    float *a = malloc(V * N * sizeof *a), *b = malloc(V * N * sizeof *b);
    assert_non_null(a);
    assert_non_null(b);
    for (int p = 0; p < PATH_COUNT; p++) {
        if (!prt_simd_available(PATHS[p]))
            continue;
        assert_int_equal(prt_coeffs_from_bits(t, noisy, wide, V, PATHS[p], a, &err), PRT_OK);
        assert_int_equal(prt_coeffs_from_bits(t, clean, 4, V, PATHS[p], b, &err), PRT_OK);
        assert_memory_equal(a, b, V * N * sizeof *a);
    }
    /* No bit set: all zeros. */
    memset(clean, 0, V * 4 * sizeof *clean);
    assert_int_equal(prt_coeffs_from_bits(t, clean, 4, 1, PRT_SIMD_AUTO, a, &err), PRT_OK);
    for (size_t i = 0; i < N; i++)
        assert_true(a[i] == 0.0f);
    free(a);
    free(b);
    free(noisy);
    free(clean);
    prt_coeffs_destroy(&t);
    prt_samples_free(&s);
}

static void test_bad_arguments(void **state)
{
    (void)state;
    prt_samples_t s = make_set(PRT_PATTERN_FIBONACCI, 130); /* 3 words */
    prt_err_t err = {0};
    assert_null(prt_coeffs_new(NULL, s.weights, s.count, 4, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_coeffs_new(s.dirs, NULL, s.count, 4, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_coeffs_new(s.dirs, s.weights, 0, 4, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_coeffs_new(s.dirs, s.weights, s.count, -1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_coeffs_new(s.dirs, s.weights, s.count, PRT_COEFFS_MAX_DEGREE + 1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "33"));
    assert_null(prt_coeffs_new(s.dirs, s.weights, (size_t)1 << 31, 32, &err)); /* > 2 GiB */
    assert_int_equal(err.rc, PRT_ERR_ARG);
    double w = s.weights[7];
    s.weights[7] = NAN;
    assert_null(prt_coeffs_new(s.dirs, s.weights, s.count, 4, &err));
    assert_int_equal(err.rc, PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "7"));
    s.weights[7] = w;
    double d = s.dirs[3 * 9 + 1];
    s.dirs[3 * 9 + 1] = INFINITY;
    assert_null(prt_coeffs_new(s.dirs, s.weights, s.count, 4, &err));
    assert_int_equal(err.rc, PRT_ERR_NUMERIC);
    s.dirs[3 * 9 + 1] = d;

    prt_coeffs_t *t = prt_coeffs_new(s.dirs, s.weights, s.count, 4, &err);
    assert_non_null(t);
    uint64_t bits[3] = {1, 2, 3};
    float out[25];
    /* V = 0 is a no-op, whatever the arrays. */
    assert_int_equal(prt_coeffs_from_bits(t, NULL, 3, 0, PRT_SIMD_AUTO, NULL, &err), PRT_OK);
    assert_int_equal(prt_coeffs_from_bits(t, NULL, 3, 1, PRT_SIMD_AUTO, out, &err), PRT_ERR_ARG);
    assert_int_equal(prt_coeffs_from_bits(t, bits, 3, 1, PRT_SIMD_AUTO, NULL, &err), PRT_ERR_ARG);
    assert_int_equal(prt_coeffs_from_bits(t, bits, 2, 1, PRT_SIMD_AUTO, out, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "2 words"));
    assert_int_equal(prt_coeffs_from_bits(NULL, bits, 3, 1, PRT_SIMD_AUTO, out, &err), PRT_ERR_ARG);
    assert_int_equal(prt_coeffs_from_bits(t, bits, 3, 1, (prt_simd_t)9, out, &err), PRT_ERR_ARG);
    for (int p = 0; p < PATH_COUNT; p++)
        if (!prt_simd_available(PATHS[p])) {
            assert_int_equal(prt_coeffs_from_bits(t, bits, 3, 1, PATHS[p], out, &err), PRT_ERR_ARG);
            assert_non_null(strstr(err.msg, prt_simd_name(PATHS[p])));
        }
    assert_int_equal(prt_coeffs_from_bits(t, bits, 3, 1, PRT_SIMD_AUTO, out, &err), PRT_OK);
    prt_coeffs_destroy(&t);
    prt_samples_free(&s);
}

/* The table and c of degree 10 are, byte for byte, prefixes of those of degree 14. */
static void test_prefix(void **state)
{
    (void)state;
    prt_samples_t s = make_set(PRT_PATTERN_ZP, 1000);
    prt_err_t err = {0};
    prt_coeffs_t *lo = prt_coeffs_new(s.dirs, s.weights, s.count, 10, &err);
    prt_coeffs_t *hi = prt_coeffs_new(s.dirs, s.weights, s.count, 14, &err);
    assert_non_null(lo);
    assert_non_null(hi);
    size_t Sl = prt_coeffs_table_stride(lo), Sh = prt_coeffs_table_stride(hi);
    for (size_t q = 0; q < s.count; q++)
        assert_memory_equal(prt_coeffs_table(lo) + q * Sl, prt_coeffs_table(hi) + q * Sh,
                            121 * sizeof(double));
    size_t words = prt_occlusion_stride(s.count), V = 4;
    uint64_t *bits = random_bits(V, words, 3);
    float *a = malloc(V * 121 * sizeof *a), *b = malloc(V * 225 * sizeof *b);
    assert_non_null(a);
    assert_non_null(b);
    for (int p = 0; p < PATH_COUNT; p++) {
        if (!prt_simd_available(PATHS[p]))
            continue;
        assert_int_equal(prt_coeffs_from_bits(lo, bits, words, V, PATHS[p], a, &err), PRT_OK);
        assert_int_equal(prt_coeffs_from_bits(hi, bits, words, V, PATHS[p], b, &err), PRT_OK);
        for (size_t r = 0; r < V; r++)
            assert_memory_equal(a + 121 * r, b + 225 * r, 121 * sizeof *a);
    }
    free(a);
    free(b);
    free(bits);
    prt_coeffs_destroy(&lo);
    prt_coeffs_destroy(&hi);
    prt_samples_free(&s);
}

/* A vertex's row is the same bytes computed among 37 rows or alone. */
static void test_block_independence(void **state)
{
    (void)state;
    prt_samples_t s = make_set(PRT_PATTERN_FIBONACCI, 1000);
    prt_err_t err = {0};
    prt_coeffs_t *t = prt_coeffs_new(s.dirs, s.weights, s.count, 14, &err);
    assert_non_null(t);
    size_t N = prt_coeffs_count(t), words = prt_occlusion_stride(s.count), V = 37;
    uint64_t *bits = random_bits(V, words, 37);
    float *all = malloc(V * N * sizeof *all), *one = malloc(N * sizeof *one);
    assert_non_null(all);
    assert_non_null(one);
    for (int p = 0; p < PATH_COUNT; p++) {
        if (!prt_simd_available(PATHS[p]))
            continue;
        assert_int_equal(prt_coeffs_from_bits(t, bits, words, V, PATHS[p], all, &err), PRT_OK);
        for (size_t r = 0; r < V; r++) {
            assert_int_equal(prt_coeffs_from_bits(t, bits + r * words, words, 1, PATHS[p], one, &err),
                             PRT_OK);
            assert_memory_equal(one, all + r * N, N * sizeof *one);
        }
    }
    free(all);
    free(one);
    free(bits);
    prt_coeffs_destroy(&t);
    prt_samples_free(&s);
}

/* The bunny's real occlusion bits: every path the same bytes, and the reference. */
static void test_bunny(void **state)
{
    (void)state;
    const char *path = tu_data_path("bunny00.off");
    if (!path || access(path, R_OK) != 0)
        skip();
    prt_err_t err = {0};
    prt_mesh_t *m = NULL;
    prt_accel_t *accel = NULL;
    assert_int_equal(prt_mesh_load(path, NULL, &m, &err), PRT_OK);
    assert_int_equal(prt_accel_new(prt_accel_default(), m, &accel, &err), PRT_OK);
    prt_samples_t s = make_set(PRT_PATTERN_FIBONACCI, 1000);
    size_t words = prt_occlusion_stride(s.count);
    size_t V = m->vertex_count < 2048 ? m->vertex_count : 2048;
    uint64_t *bits = malloc(V * words * sizeof *bits);
    assert_non_null(bits);
    prt_occlusion_job_t job;
    prt_occlusion_job_init(&job, m, accel, s.dirs, s.count);
    job.v1 = V;
    job.threads = 2;
    assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_OK);
    const int degrees[] = {14, 24};
    for (int d = 0; d < 2; d++) {
        prt_coeffs_t *t = prt_coeffs_new(s.dirs, s.weights, s.count, degrees[d], &err);
        assert_non_null(t);
        float *c = all_paths_agree(t, bits, words, V);
        double worst = worst_vs_reference(&s, degrees[d], bits, words, V, 16, c);
        if (!(worst < 1e-5))
            fail_msg("bunny, K = %d: |c - reference| = %g", degrees[d], worst);
        free(c);
        prt_coeffs_destroy(&t);
    }
    free(bits);
    prt_samples_free(&s);
    prt_accel_destroy(&accel);
    prt_mesh_destroy(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_simd_names),
        cmocka_unit_test(test_simd_resolve),
        cmocka_unit_test(test_table),
        cmocka_unit_test(test_reference),
        cmocka_unit_test(test_paths_identical),
        cmocka_unit_test(test_bits_past_s),
        cmocka_unit_test(test_bad_arguments),
        cmocka_unit_test(test_prefix),
        cmocka_unit_test(test_block_independence),
        cmocka_unit_test(test_bunny),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
