/* test_transfer.c: transfer matrices from occlusion bits against the identity, the
 * hemisphere's closed forms and an independent double quadrature, a naive loop on random
 * bits, the Gaunt route, byte-for-byte determinism across blocks and threads, the packed
 * product M e, and bad input. */
#include "testutil.h"

#include "gaunt.h"
#include "sampling.h"
#include "sh.h"
#include "transfer.h"

#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* A small seeded generator (splitmix64). */
static uint64_t next_u64(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static double uniform(uint64_t *state) { return (double)(next_u64(state) >> 11) * 0x1p-53; }

static size_t packed_index(size_t N, size_t j, size_t k)
{
    if (j > k) {
        size_t t = j;
        j = k;
        k = t;
    }
    return j * N - j * (j - 1) / 2 + (k - j);
}

/* A direction set exact for spherical polynomials of degree <= 2 rings - 1 on each
 * hemisphere separately: `rings` Gauss-Legendre nodes in cos t on (0, 1) and as many on
 * (-1, 0), times `azimuths` equal azimuths. With rings >= L + 1 and azimuths > 2L it
 * integrates o Y_j Y_k exactly for o = 1 on z > 0 and every j, k < (L+1)^2. */
static prt_samples_t double_gauss(size_t rings, size_t azimuths)
{
    prt_samples_t s = {0};
    double *x = malloc(rings * sizeof *x), *g = malloc(rings * sizeof *g);
    assert_non_null(x);
    assert_non_null(g);
    assert_int_equal(prt_gauss_legendre(rings, x, g, NULL), PRT_OK);
    s.count = 2 * rings * azimuths;
    s.dirs = malloc(3 * s.count * sizeof *s.dirs);
    s.weights = malloc(s.count * sizeof *s.weights);
    assert_non_null(s.dirs);
    assert_non_null(s.weights);
    size_t q = 0;
    for (int half = 0; half < 2; half++) {
        for (size_t a = 0; a < rings; a++) {
            double z = half == 0 ? 0.5 * (x[a] + 1) : 0.5 * (x[a] - 1), r = sqrt(1 - z * z);
            for (size_t b = 0; b < azimuths; b++, q++) {
                double p = 2 * PI * (double)b / (double)azimuths;
                s.dirs[3 * q] = r * cos(p);
                s.dirs[3 * q + 1] = r * sin(p);
                s.dirs[3 * q + 2] = z;
                s.weights[q] = 0.5 * g[a] * 2 * PI / (double)azimuths;
            }
        }
    }
    free(x);
    free(g);
    return s;
}

/* One vertex's bits from a predicate over the directions, into a row of `words` words. */
static void bits_from_dirs(const prt_samples_t *s, int (*visible)(const double *d, void *ctx),
                           void *ctx, uint64_t *row, size_t words)
{
    memset(row, 0, words * sizeof *row);
    for (size_t j = 0; j < s->count; j++)
        if (visible(s->dirs + 3 * j, ctx)) row[j / 64] |= (uint64_t)1 << (j % 64);
}

static int vis_all(const double *d, void *ctx)
{
    (void)d, (void)ctx;
    return 1;
}

static int vis_upper(const double *d, void *ctx)
{
    (void)ctx;
    return d[2] > 0;
}

/* A smooth occluder: visible where a smooth function of the direction is positive. */
static int vis_smooth(const double *d, void *ctx)
{
    double phase = *(const double *)ctx;
    return 0.2 + 0.7 * d[2] + 0.4 * sin(3 * d[0] + phase) * cos(2 * d[1]) > 0;
}

/* Reference: M_jk = sum_s w_s o_s Y_j Y_k in double for one vertex row. */
static void naive_transfer(const prt_samples_t *s, int L, const uint64_t *row, double *M)
{
    size_t N = prt_sh_count(L), packed = N * (N + 1) / 2;
    double *y = malloc(N * sizeof *y);
    assert_non_null(y);
    memset(M, 0, packed * sizeof *M);
    for (size_t q = 0; q < s->count; q++) {
        if (!((row[q / 64] >> (q % 64)) & 1)) continue;
        prt_sh_eval(L, s->dirs + 3 * q, y);
        size_t p = 0;
        for (size_t j = 0; j < N; j++)
            for (size_t k = j; k < N; k++) M[p++] += s->weights[q] * y[j] * y[k];
    }
    free(y);
}

/* Random bits, each direction visible with probability 1/2, garbage past S in every row. */
static uint64_t *random_bits(size_t V, size_t words, uint64_t seed)
{
    uint64_t *bits = malloc(V * words * sizeof *bits);
    assert_non_null(bits);
    for (size_t i = 0; i < V * words; i++) bits[i] = next_u64(&seed);
    return bits;
}

/* OpenBLAS's thread count, through the same run-time look-up the library uses (0 when the
 * BLAS has no such control). */
static int blas_threads(int set)
{
    void *self = dlopen(NULL, RTLD_NOW);
    void *get = self ? dlsym(self, "openblas_get_num_threads") : NULL;
    void *put = self ? dlsym(self, "openblas_set_num_threads") : NULL;
    if (self) dlclose(self);
    if (!get || !put) return 0;
    int (*getf)(void);
    void (*setf)(int);
    memcpy(&getf, &get, sizeof get);
    memcpy(&setf, &put, sizeof put);
    if (set > 0) setf(set);
    return getf();
}

static double max_abs_diff(const float *a, const float *b, size_t n)
{
    double m = 0;
    for (size_t i = 0; i < n; i++) m = fmax(m, fabs((double)a[i] - (double)b[i]));
    return m;
}

/* ---- tests ------------------------------------------------------------------------------ */

static void test_identity_all_bits(void **state)
{
    (void)state;
    const int L = 7;
    prt_err_t err = {0};
    prt_samples_t s = {0};
    /* exact for total degree < min(2 * 8, 16) = 16 > 2L */
    assert_int_equal(prt_samples_gauss_product(8, 16, &s, &err), PRT_OK);
    prt_transfer_t *tr = prt_transfer_new(s.dirs, s.weights, s.count, L, &err);
    assert_non_null(tr);
    assert_int_equal(prt_transfer_degree(tr), L);
    assert_int_equal(prt_transfer_size(tr), 64);
    assert_int_equal(prt_transfer_packed_count(tr), 2080);
    assert_int_equal(prt_transfer_directions(tr), s.count);
    size_t words = (s.count + 63) / 64, packed = 2080;
    uint64_t *row = malloc(words * sizeof *row);
    float *M = malloc(packed * sizeof *M), *Mg = malloc(packed * sizeof *Mg);
    assert_non_null(row);
    assert_non_null(M);
    assert_non_null(Mg);
    bits_from_dirs(&s, vis_all, NULL, row, words);
    assert_int_equal(prt_transfer_from_bits(tr, row, words, 1, M, &err), PRT_OK);
    prt_gaunt_t *g = prt_gaunt_new(2 * L, &err);
    assert_non_null(g);
    prt_transfer_gaunt_t *route = prt_transfer_gaunt_new(tr, g, -1, &err);
    assert_non_null(route);
    assert_int_equal(prt_transfer_gaunt_degree(route), 2 * L);
    assert_int_equal(prt_transfer_from_bits_gaunt(route, row, words, 1, Mg, &err), PRT_OK);
    double worst = 0, worst_g = 0;
    for (size_t j = 0; j < 64; j++)
        for (size_t k = j; k < 64; k++) {
            double want = j == k ? 1.0 : 0.0;
            worst = fmax(worst, fabs(M[packed_index(64, j, k)] - want));
            worst_g = fmax(worst_g, fabs(Mg[packed_index(64, j, k)] - want));
        }
    assert_true(worst < 1e-5);
    assert_true(worst_g < 1e-5);
    /* o = 1 is band-limited: the routes agree to float precision */
    assert_true(max_abs_diff(M, Mg, packed) < 1e-5);
    prt_transfer_gaunt_destroy(&route);
    prt_transfer_gaunt_destroy(&route);
    prt_gaunt_destroy(&g);
    prt_transfer_destroy(&tr);
    prt_transfer_destroy(&tr); /* safe twice */
    assert_null(tr);
    free(row);
    free(M);
    free(Mg);
    prt_samples_free(&s);
}

static void test_hemisphere(void **state)
{
    (void)state;
    const int L = 7;
    const size_t N = 64, packed = 2080;
    prt_err_t err = {0};
    prt_samples_t s = double_gauss(L + 1, 2 * L + 2);
    prt_transfer_t *tr = prt_transfer_new(s.dirs, s.weights, s.count, L, &err);
    assert_non_null(tr);
    size_t words = (s.count + 63) / 64;
    uint64_t *row = malloc(words * sizeof *row);
    float *M = malloc(packed * sizeof *M), *Mg = malloc(packed * sizeof *Mg),
          *Mt = malloc(packed * sizeof *Mt);
    double *ref = malloc(packed * sizeof *ref);
    assert_non_null(row);
    assert_non_null(M);
    assert_non_null(Mg);
    assert_non_null(Mt);
    assert_non_null(ref);
    bits_from_dirs(&s, vis_upper, NULL, row, words);
    assert_int_equal(prt_transfer_from_bits(tr, row, words, 1, M, &err), PRT_OK);

    /* closed forms: M_jj = 1/2 (Y_j^2 is even in z), M_jk = 0 when Y_j Y_k is even in z and
     * j != k (Y_l^m(-z) = (-1)^(l+m) Y_l^m(z)), M_{0,2} = integral over z > 0 of
     * sqrt(1/4pi) sqrt(3/4pi) z = sqrt(3)/4 */
    for (int lj = 0; lj <= L; lj++)
        for (int mj = -lj; mj <= lj; mj++)
            for (int lk = 0; lk <= L; lk++)
                for (int mk = -lk; mk <= lk; mk++) {
                    size_t j = prt_sh_index(lj, mj), k = prt_sh_index(lk, mk);
                    double v = M[packed_index(N, j, k)];
                    if (j == k) assert_true(fabs(v - 0.5) < 2e-6);
                    else if ((lj + mj + lk + mk) % 2 == 0) assert_true(fabs(v) < 2e-6);
                }
    assert_true(fabs(M[packed_index(N, 0, 2)] - sqrt(3.0) / 4) < 2e-6);

    /* an independent double quadrature on a finer rule of the same kind, also exact */
    prt_samples_t fine = double_gauss(2 * L, 4 * L);
    size_t fine_words = (fine.count + 63) / 64;
    uint64_t *fine_row = malloc(fine_words * sizeof *fine_row);
    assert_non_null(fine_row);
    bits_from_dirs(&fine, vis_upper, NULL, fine_row, fine_words);
    naive_transfer(&fine, L, fine_row, ref);
    double worst = 0;
    for (size_t p = 0; p < packed; p++) worst = fmax(worst, fabs(M[p] - ref[p]));
    assert_true(worst < 2e-6);

    /* the Gaunt route at the default degree 2L agrees to float rounding ... */
    prt_gaunt_t *g = prt_gaunt_new(2 * L, &err);
    assert_non_null(g);
    prt_transfer_gaunt_t *route = prt_transfer_gaunt_new(tr, g, -1, &err);
    assert_non_null(route);
    assert_int_equal(prt_transfer_from_bits_gaunt(route, row, words, 1, Mg, &err), PRT_OK);
    assert_true(max_abs_diff(M, Mg, packed) < 1e-5);
    /* ... while projecting o only to degree L truncates it: a visible difference, and the
     * truncated M is no longer exact (e.g. M_77 of degree 2 x 2 needs o up to degree 4) */
    prt_transfer_gaunt_t *trunc = prt_transfer_gaunt_new(tr, g, L, &err);
    assert_non_null(trunc);
    assert_int_equal(prt_transfer_from_bits_gaunt(trunc, row, words, 1, Mt, &err), PRT_OK);
    double dt = max_abs_diff(M, Mt, packed);
    assert_true(dt > 1e-3);
    assert_true(dt < 1.0);
    /* up to degree L the truncated o is o's exact projection, so entries with l_j + l_k <= L
     * are still exact */
    for (size_t j = 0; j < N; j++)
        for (size_t k = j; k < N; k++)
            if (prt_sh_degree_of(j) + prt_sh_degree_of(k) <= L)
                assert_true(fabs(Mt[packed_index(N, j, k)] - ref[packed_index(N, j, k)]) < 1e-5);

    prt_transfer_gaunt_destroy(&trunc);
    prt_transfer_gaunt_destroy(&route);
    prt_gaunt_destroy(&g);
    prt_transfer_destroy(&tr);
    free(fine_row);
    prt_samples_free(&fine);
    free(row);
    free(M);
    free(Mg);
    free(Mt);
    free(ref);
    prt_samples_free(&s);
}

static void test_naive_random(void **state)
{
    (void)state;
    const int L = 4;
    const size_t N = 25, packed = N * (N + 1) / 2;
    prt_err_t err = {0};
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, 300, 0, &s, &err), PRT_OK);
    prt_transfer_t *tr = prt_transfer_new(s.dirs, s.weights, s.count, L, &err);
    assert_non_null(tr);
    size_t words = (s.count + 63) / 64 + 1; /* a wider row than needed: the extra is ignored */
    const size_t sizes[] = {1, 7, 512, 1000};
    double *ref = malloc(packed * sizeof *ref);
    assert_non_null(ref);
    for (size_t t = 0; t < sizeof sizes / sizeof sizes[0]; t++) {
        size_t V = sizes[t];
        uint64_t *bits = random_bits(V, words, 1234 + V);
        float *M = malloc(V * packed * sizeof *M);
        assert_non_null(M);
        assert_int_equal(prt_transfer_from_bits(tr, bits, words, V, M, &err), PRT_OK);
        /* every vertex of the small sets, a spread of them for the large ones */
        for (size_t v = 0; v < V; v += V > 64 ? 37 : 1) {
            naive_transfer(&s, L, bits + v * words, ref);
            for (size_t p = 0; p < packed; p++) assert_true(fabs(M[v * packed + p] - ref[p]) < 1e-5);
        }
        naive_transfer(&s, L, bits + (V - 1) * words, ref);
        for (size_t p = 0; p < packed; p++)
            assert_true(fabs(M[(V - 1) * packed + p] - ref[p]) < 1e-5);
        free(M);
        free(bits);
    }
    free(ref);
    prt_transfer_destroy(&tr);
    prt_samples_free(&s);
}

/* A job for two threads computing halves of a vertex range. */
typedef struct half_job {
    const prt_transfer_t *tr;          /* SGEMM route context */
    const prt_transfer_gaunt_t *route; /* Gaunt route, or NULL for the SGEMM route */
    const uint64_t *bits;              /* first row of the half */
    size_t words;                      /* words a row */
    size_t V;                          /* rows of the half */
    float *out;                        /* first output row of the half */
    prt_rc_t rc;                       /* the call's result */
} half_job_t;

static void *half_run(void *arg)
{
    half_job_t *h = arg;
    h->rc = h->route ? prt_transfer_from_bits_gaunt(h->route, h->bits, h->words, h->V, h->out, NULL)
                     : prt_transfer_from_bits(h->tr, h->bits, h->words, h->V, h->out, NULL);
    return NULL;
}

/* Computes the range [v0, v0 + n) of bits with the route and compares it with ref. */
static void expect_same(const prt_transfer_t *tr, const prt_transfer_gaunt_t *route,
                        const uint64_t *bits, size_t words, size_t v0, size_t n, size_t packed,
                        const float *ref)
{
    float *out = malloc(n * packed * sizeof *out);
    assert_non_null(out);
    prt_rc_t rc = route ? prt_transfer_from_bits_gaunt(route, bits + v0 * words, words, n, out, NULL)
                        : prt_transfer_from_bits(tr, bits + v0 * words, words, n, out, NULL);
    assert_int_equal(rc, PRT_OK);
    assert_memory_equal(out, ref + v0 * packed, n * packed * sizeof *out);
    free(out);
}

/* The determinism checks at degree L over a Fibonacci set of S directions. */
static void check_determinism(int L, size_t S)
{
    const size_t V = 1100, N = prt_sh_count(L), packed = N * (N + 1) / 2;
    prt_err_t err = {0};
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, S, 0, &s, &err), PRT_OK);
    prt_transfer_t *tr = prt_transfer_new(s.dirs, s.weights, s.count, L, &err);
    assert_non_null(tr);
    prt_gaunt_t *g = prt_gaunt_new(2 * L, &err);
    assert_non_null(g);
    prt_transfer_gaunt_t *route = prt_transfer_gaunt_new(tr, g, -1, &err);
    assert_non_null(route);
    size_t words = (s.count + 63) / 64;
    uint64_t *bits = random_bits(V, words, 99);
    float *ref = malloc(V * packed * sizeof *ref), *ref_g = malloc(V * packed * sizeof *ref_g);
    float *two = malloc(V * packed * sizeof *two);
    assert_non_null(ref);
    assert_non_null(ref_g);
    assert_non_null(two);

    /* reference: all at once (blocks of 512, 512, 76), BLAS asked for one thread */
    blas_threads(1);
    assert_int_equal(prt_transfer_from_bits(tr, bits, words, V, ref, &err), PRT_OK);
    assert_int_equal(prt_transfer_from_bits_gaunt(route, bits, words, V, ref_g, &err), PRT_OK);

    /* BLAS asked for two threads beforehand: the kernels put it back to one and the bytes are
     * the same for a vertex alone, in a block of 512 at offset 0 and at another offset, in a
     * short block and in the tail of a long call */
    for (int pass = 0; pass < 2; pass++) {
        const prt_transfer_gaunt_t *r = pass ? route : NULL;
        const float *want = pass ? ref_g : ref;
        const size_t ranges[][2] = {{700, 1}, {0, 1}, {V - 1, 1}, {0, 512}, {300, 512},
                                    {513, 7}, {37, 1063}};
        for (size_t t = 0; t < sizeof ranges / sizeof ranges[0]; t++) {
            int before = blas_threads(2);
            expect_same(tr, r, bits, words, ranges[t][0], ranges[t][1], packed, want);
            if (before) assert_int_equal(blas_threads(0), 1);
        }
    }

    /* two threads at once on halves of the range: the same bytes */
    for (int pass = 0; pass < 2; pass++) {
        blas_threads(2);
        half_job_t h[2] = {{tr, pass ? route : NULL, bits, words, 450, two, PRT_ERR_INTERNAL},
                           {tr, pass ? route : NULL, bits + 450 * words, words, V - 450,
                            two + 450 * packed, PRT_ERR_INTERNAL}};
        pthread_t th[2];
        for (int i = 0; i < 2; i++) assert_int_equal(pthread_create(&th[i], NULL, half_run, &h[i]), 0);
        for (int i = 0; i < 2; i++) pthread_join(th[i], NULL);
        assert_int_equal(h[0].rc, PRT_OK);
        assert_int_equal(h[1].rc, PRT_OK);
        assert_memory_equal(two, pass ? ref_g : ref, V * packed * sizeof *two);
    }

    /* the Gaunt route agrees with the SGEMM route on random bits too (the identity
     * Y_j Y_k = sum_i G(i,j,k) Y_i holds at every direction) */
    assert_true(max_abs_diff(ref, ref_g, V * packed) < 2e-5);

    free(bits);
    free(ref);
    free(ref_g);
    free(two);
    prt_transfer_gaunt_destroy(&route);
    prt_gaunt_destroy(&g);
    prt_transfer_destroy(&tr);
    prt_samples_free(&s);
}

/* The bake's shape (L = 7, 1000 directions), and a small one whose products OpenBLAS would
 * give to its small-matrix kernels if the shape followed the number of vertices. */
static void test_determinism(void **state)
{
    (void)state;
    check_determinism(7, 1000);
    check_determinism(2, 50);
}

static void test_gaunt_smooth(void **state)
{
    (void)state;
    const int L = 7;
    const size_t V = 24, packed = 2080;
    prt_err_t err = {0};
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, 1000, 0, &s, &err), PRT_OK);
    prt_transfer_t *tr = prt_transfer_new(s.dirs, s.weights, s.count, L, &err);
    assert_non_null(tr);
    prt_gaunt_t *g = prt_gaunt_new(2 * L, &err);
    assert_non_null(g);
    prt_transfer_gaunt_t *route = prt_transfer_gaunt_new(tr, g, -1, &err);
    assert_non_null(route);
    size_t words = (s.count + 63) / 64;
    uint64_t *bits = malloc(V * words * sizeof *bits);
    float *M = malloc(V * packed * sizeof *M), *Mg = malloc(V * packed * sizeof *Mg);
    double *ref = malloc(packed * sizeof *ref);
    assert_non_null(bits);
    assert_non_null(M);
    assert_non_null(Mg);
    assert_non_null(ref);
    for (size_t v = 0; v < V; v++) {
        double phase = 0.5 * (double)v;
        bits_from_dirs(&s, vis_smooth, &phase, bits + v * words, words);
    }
    assert_int_equal(prt_transfer_from_bits(tr, bits, words, V, M, &err), PRT_OK);
    assert_int_equal(prt_transfer_from_bits_gaunt(route, bits, words, V, Mg, &err), PRT_OK);
    assert_true(max_abs_diff(M, Mg, V * packed) < 1e-5);
    naive_transfer(&s, L, bits + 5 * words, ref);
    for (size_t p = 0; p < packed; p++) {
        assert_true(fabs(Mg[5 * packed + p] - ref[p]) < 1e-5);
        /* symmetric by construction, and in range: |M_jk| <= 1 (a contraction) */
        assert_true(fabs(M[5 * packed + p]) <= 1.0 + 1e-5);
    }
    free(bits);
    free(M);
    free(Mg);
    free(ref);
    prt_transfer_gaunt_destroy(&route);
    prt_gaunt_destroy(&g);
    prt_transfer_destroy(&tr);
    prt_samples_free(&s);
}

static void test_apply(void **state)
{
    (void)state;
    uint64_t seed = 7;
    for (int L = 0; L <= 8; L += 4) {
        size_t N = prt_sh_count(L), packed = N * (N + 1) / 2;
        float *M = malloc(packed * sizeof *M), e[81], out[81];
        assert_non_null(M);
        for (size_t p = 0; p < packed; p++) M[p] = (float)(2 * uniform(&seed) - 1);
        for (size_t i = 0; i < N; i++) e[i] = (float)(2 * uniform(&seed) - 1);
        prt_transfer_apply(M, L, e, out);
        for (size_t j = 0; j < N; j++) {
            double want = 0; /* the full symmetric matrix, row by row */
            for (size_t k = 0; k < N; k++) want += (double)M[packed_index(N, j, k)] * e[k];
            assert_true(fabs(out[j] - want) <= 1e-6 * (1 + fabs(want)));
        }
        free(M);
    }
    /* the identity maps e to itself exactly */
    float I[10] = {1, 0, 0, 0, 1, 0, 0, 1, 0, 1}, e[4] = {0.25f, -3, 7.5f, 1e-3f}, out[4];
    prt_transfer_apply(I, 1, e, out);
    assert_memory_equal(out, e, sizeof e);
}

static void test_bad_input(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, 130, 0, &s, &err), PRT_OK);

    assert_null(prt_transfer_new(s.dirs, s.weights, 0, 3, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "0 directions"));
    assert_null(prt_transfer_new(s.dirs, s.weights, s.count, -1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "degree -1"));
    assert_null(prt_transfer_new(s.dirs, s.weights, s.count, PRT_TRANSFER_MAX_DEGREE + 1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "degree 17"));
    assert_null(prt_transfer_new(NULL, s.weights, s.count, 3, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_transfer_new(s.dirs, s.weights, s.count, 99, NULL)); /* no record: fine */
    double keep = s.dirs[3 * 17 + 1];
    s.dirs[3 * 17 + 1] = NAN;
    assert_null(prt_transfer_new(s.dirs, s.weights, s.count, 3, &err));
    assert_int_equal(err.rc, PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "direction 17"));
    s.dirs[3 * 17 + 1] = keep;

    prt_transfer_t *tr = prt_transfer_new(s.dirs, s.weights, s.count, 3, &err);
    assert_non_null(tr);
    uint64_t bits[6] = {0};
    float out[2 * 136];
    /* 130 directions need 3 words a vertex */
    assert_int_equal(prt_transfer_from_bits(tr, bits, 2, 2, out, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "need 3"));
    assert_int_equal(prt_transfer_from_bits(tr, NULL, 3, 2, out, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "bits"));
    assert_int_equal(prt_transfer_from_bits(tr, bits, 3, 2, NULL, &err), PRT_ERR_ARG);
    assert_int_equal(prt_transfer_from_bits(tr, NULL, 0, 0, NULL, &err), PRT_OK); /* V = 0 */
    assert_int_equal(prt_transfer_from_bits(tr, bits, 3, 2, out, &err), PRT_OK);
    for (size_t i = 0; i < 2 * 136; i++) assert_true(out[i] == 0.0f); /* nothing visible */

    /* Gaunt route: a table of too low a degree, a projection degree above 2L */
    prt_gaunt_t *g3 = prt_gaunt_new(3, &err);
    assert_non_null(g3);
    assert_null(prt_transfer_gaunt_new(tr, g3, -1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "degree 3"));
    assert_non_null(strstr(err.msg, "needs 6"));
    assert_null(prt_transfer_gaunt_new(tr, g3, 7, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "above 2L = 6"));
    assert_null(prt_transfer_gaunt_new(NULL, g3, -1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    prt_transfer_gaunt_t *route = prt_transfer_gaunt_new(tr, g3, 3, &err); /* K = L: fine */
    assert_non_null(route);
    assert_int_equal(prt_transfer_from_bits_gaunt(route, bits, 1, 2, out, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "need 3"));
    assert_int_equal(prt_transfer_from_bits_gaunt(route, bits, 3, 2, out, &err), PRT_OK);
    for (size_t i = 0; i < 2 * 136; i++) assert_true(out[i] == 0.0f);

    prt_transfer_gaunt_destroy(&route);
    prt_gaunt_destroy(&g3);
    prt_transfer_destroy(&tr);
    prt_transfer_destroy(NULL);
    prt_transfer_gaunt_destroy(NULL);
    prt_samples_free(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_identity_all_bits),
        cmocka_unit_test(test_hemisphere),
        cmocka_unit_test(test_naive_random),
        cmocka_unit_test(test_determinism),
        cmocka_unit_test(test_gaunt_smooth),
        cmocka_unit_test(test_apply),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
