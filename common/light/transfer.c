/* transfer.c: transfer matrices and relight from occlusion coefficients by the Gaunt table,
 * in fixed-order sums (see transfer.h). */
#include "transfer.h"

#include "parallel.h"

#include "gaunt.h"
#include "sh.h"

#include <assert.h>
#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

/* N at the highest degree. */
#define NMAX ((PRT_MAX_DEGREE + 1) * (PRT_MAX_DEGREE + 1))

/* NK at the highest degree. */
#define NKMAX ((2 * PRT_MAX_DEGREE + 1) * (2 * PRT_MAX_DEGREE + 1))

/* Vertices prt_transfer_from_coeffs sums together (lanes of double; 35 KB of stack). */
#define FROM_LANES 4

/* The relight kernel's block: TILE outputs (vectors of eight floats) of GROUP vertices, their
 * accumulators in registers (the fastest shape measured at L = 7 and 15). */
#define TILE 16
#define GROUP 5

/* The AVX2 build of the relight kernel (GCC or Clang on x86-64). */
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define RELIGHT_HAVE_AVX2 1
#else
#define RELIGHT_HAVE_AVX2 0
#endif

struct prt_transfer {
    int L;              /* degree */
    size_t N;           /* (L+1)^2 */
    size_t NK;          /* (2L+1)^2, coefficients of c */
    size_t packed;      /* N (N + 1) / 2 */
    prt_gaunt_t *gaunt; /* pairs j <= k < N, third index i < NK */
};

struct prt_relight {
    int L;             /* degree */
    size_t N;          /* (L+1)^2 */
    size_t NK;         /* (2L+1)^2 */
    size_t width;      /* floats a row of At: 3 N rounded up to whole tiles */
    size_t tiles;      /* width / TILE */
    size_t *tile_rows; /* tiles: the rows i < tile_rows[t] that reach an output of tile t */
    float *At;         /* NK x width, i-major: At[i width + 3 j + c] = A_c[j][i]; 0 elsewhere */
    bool avx2;         /* the processor has AVX2: use the AVX2 build */
};

/* ---- M from c --------------------------------------------------------------------------- */

prt_transfer_t *prt_transfer_new(int L, prt_err_t *err)
{
    prt_transfer_t *self = NULL;
    if (L < 0 || L > PRT_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG, "transfer: degree %d outside 0 .. %d", L,
                    PRT_MAX_DEGREE);
        goto fail;
    }
    self = calloc(1, sizeof *self);
    if (!self) {
        prt_err_set(err, PRT_ERR_NOMEM, "transfer: out of memory for degree %d", L);
        goto fail;
    }
    self->L = L;
    self->N = prt_sh_count(L);
    self->NK = prt_sh_count(2 * L);
    self->packed = self->N * (self->N + 1) / 2;
    self->gaunt = prt_gaunt_new_pairs(L, 2 * L, err);
    if (!self->gaunt) goto fail;
    return self;
fail:
    prt_transfer_destroy(&self);
    return NULL;
}

void prt_transfer_destroy(prt_transfer_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_gaunt_destroy(&(*self_p)->gaunt);
    free(*self_p);
    *self_p = NULL;
}

int prt_transfer_degree(const prt_transfer_t *self) { return self->L; }
size_t prt_transfer_packed_count(const prt_transfer_t *self) { return self->packed; }

prt_rc_t prt_transfer_from_coeffs(const prt_transfer_t *self, const float *coeffs,
                                  size_t stride, size_t V, float *out, prt_err_t *err)
{
    assert(self);
    if (V > 0 && (!coeffs || !out))
        return prt_err_set(err, PRT_ERR_ARG, "transfer: %s is NULL for %zu vertices",
                           coeffs ? "out" : "coeffs", V);
    if (stride < self->NK)
        return prt_err_set(err, PRT_ERR_ARG,
                           "transfer: stride %zu is below the %zu coefficients of degree %d",
                           stride, self->NK, 2 * self->L);
    /* FROM_LANES vertices at a time, lane l of ct holding vertex v0 + l's c in double (unused
     * lanes 0): each lane runs the pair's sum in the same order, so a vertex's bytes do not
     * depend on its lane or on V. */
    double ct[NKMAX * FROM_LANES];
    const size_t NK = self->NK, P = self->packed;
    for (size_t v0 = 0; v0 < V; v0 += FROM_LANES) {
        size_t nv = V - v0 < FROM_LANES ? V - v0 : FROM_LANES;
        for (size_t i = 0; i < NK; i++)
            for (size_t l = 0; l < FROM_LANES; l++)
                ct[i * FROM_LANES + l] = l < nv ? (double)coeffs[(v0 + l) * stride + i] : 0.0;
        float *M = out + v0 * P;
        for (size_t p = 0; p < P; p++) {
            const uint16_t *idx;
            const double *val;
            size_t n = prt_gaunt_pair_entries(self->gaunt, p, &idx, &val);
            double s[FROM_LANES] = {0};
            for (size_t e = 0; e < n; e++) {
                const double *x = ct + (size_t)idx[e] * FROM_LANES;
                for (size_t l = 0; l < FROM_LANES; l++) s[l] += x[l] * val[e];
            }
            for (size_t l = 0; l < nv; l++) M[l * P + p] = (float)s[l];
        }
    }
    return PRT_OK;
}

prt_rc_t prt_transfer_numeric(const double *dirs, const double *weights, size_t S, int L,
                              const uint64_t *bits, size_t words_per_vertex, size_t V,
                              double *out, prt_err_t *err)
{
    if (!dirs || !weights || S == 0)
        return prt_err_set(err, PRT_ERR_ARG, "transfer numeric: %s",
                           S == 0 ? "no directions" : dirs ? "weights is NULL" : "dirs is NULL");
    if (L < 0 || L > PRT_MAX_DEGREE)
        return prt_err_set(err, PRT_ERR_ARG, "transfer numeric: degree %d outside 0 .. %d", L,
                           PRT_MAX_DEGREE);
    if (V == 0) return PRT_OK;
    if (!bits || !out)
        return prt_err_set(err, PRT_ERR_ARG, "transfer numeric: %s is NULL for %zu vertices",
                           bits ? "out" : "bits", V);
    if (words_per_vertex < (S + 63) / 64)
        return prt_err_set(err, PRT_ERR_ARG,
                           "transfer numeric: %zu words a vertex cannot hold %zu directions",
                           words_per_vertex, S);
    size_t N = prt_sh_count(L), packed = N * (N + 1) / 2;
    prt_rc_t rc = PRT_OK;
    prt_sh_table_t *table = prt_sh_table_new(L);
    double *y = S <= SIZE_MAX / sizeof(double) / N ? malloc(S * N * sizeof *y) : NULL;
    if (!table || !y) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "transfer numeric: out of memory for %zu x %zu",
                         S, N);
        goto done;
    }
    for (size_t s = 0; s < S; s++) prt_sh_eval_with(table, L, dirs + 3 * s, y + s * N);
    for (size_t v = 0; v < V; v++) {
        const uint64_t *row = bits + v * words_per_vertex;
        double *M = out + v * packed;
        for (size_t p = 0; p < packed; p++) M[p] = 0.0;
        for (size_t s = 0; s < S; s++) {
            if (!((row[s / 64] >> (s % 64)) & 1u)) continue;
            const double *ys = y + s * N;
            size_t p = 0;
            for (size_t j = 0; j < N; j++) {
                double wy = weights[s] * ys[j];
                for (size_t k = j; k < N; k++) M[p++] += wy * ys[k];
            }
        }
    }
done:
    free(y);
    prt_sh_table_destroy(&table);
    return rc;
}

void prt_transfer_apply(const float *M_packed, int L, const float *e, float *out)
{
    assert(L >= 0 && L <= PRT_MAX_DEGREE);
    double acc[NMAX] = {0};
    size_t N = prt_sh_count(L), p = 0;
    for (size_t j = 0; j < N; j++) {
        double ej = e[j], sum = (double)M_packed[p++] * ej; /* the diagonal M_jj */
        for (size_t k = j + 1; k < N; k++, p++) {
            double m = M_packed[p];
            sum += m * e[k];
            acc[k] += m * ej;
        }
        acc[j] += sum;
    }
    for (size_t j = 0; j < N; j++) out[j] = (float)acc[j];
}

/* ---- relight ------------------------------------------------------------------------------ */

/* Packed offset of pair (j, k), j <= k < n. */
static inline size_t pair_index(size_t n, size_t j, size_t k)
{
    return j * n - j * (j - 1) / 2 + (k - j);
}

prt_relight_t *prt_relight_new(int L, const double *env, prt_err_t *err)
{
    prt_relight_t *self = NULL;
    prt_gaunt_t *gaunt = NULL;
    double *acc = NULL;
    if (L < 0 || L > PRT_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG, "relight: degree %d outside 0 .. %d", L,
                    PRT_MAX_DEGREE);
        goto fail;
    }
    if (!env) {
        prt_err_set(err, PRT_ERR_ARG, "relight: env is NULL");
        goto fail;
    }
    size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L);
    for (size_t q = 0; q < 3 * N; q++)
        if (!isfinite(env[q])) {
            prt_err_set(err, PRT_ERR_ARG, "relight: env coefficient %zu of channel %zu is %g",
                        q % N, q / N, env[q]);
            goto fail;
        }
    if (!(self = calloc(1, sizeof *self))) goto nomem;
    self->L = L;
    self->N = N;
    self->NK = NK;
    self->width = (3 * N + TILE - 1) / TILE * TILE;
    self->tiles = self->width / TILE;
    self->tile_rows = malloc(self->tiles * sizeof *self->tile_rows);
    self->At = calloc(NK * self->width, sizeof *self->At);
    acc = malloc(3 * NK * sizeof *acc);
    if (!self->tile_rows || !self->At || !acc) goto nomem;
    if (!(gaunt = prt_gaunt_new_pairs(L, 2 * L, err))) goto fail;
#if RELIGHT_HAVE_AVX2
    self->avx2 = __builtin_cpu_supports("avx2");
#endif
    /* A_c[j][i] = sum_k G(i,j,k) e_c,k, k ascending; rows i of degree > deg(j) + L are zero
     * by the selection rules (G(i,j,k) = 0 unless deg(i) <= deg(j) + deg(k)). */
    for (size_t j = 0; j < N; j++) {
        for (size_t q = 0; q < 3 * NK; q++) acc[q] = 0.0;
        for (size_t k = 0; k < N; k++) {
            const uint16_t *idx;
            const double *val;
            size_t n = prt_gaunt_pair_entries(
                gaunt, j <= k ? pair_index(N, j, k) : pair_index(N, k, j), &idx, &val);
            for (int c = 0; c < 3; c++) {
                double ek = env[(size_t)c * N + k];
                double *a = acc + (size_t)c * NK;
                for (size_t e = 0; e < n; e++) a[idx[e]] += val[e] * ek;
            }
        }
        size_t reach = prt_sh_count(prt_sh_degree_of(j) + L);
        for (size_t i = 0; i < reach; i++)
            for (size_t c = 0; c < 3; c++)
                self->At[i * self->width + 3 * j + c] = (float)acc[c * NK + i];
    }
    /* Tile t holds outputs 3 j + c in [t TILE, (t + 1) TILE): the rows up to the degree its
     * last j reaches. */
    for (size_t t = 0; t < self->tiles; t++) {
        size_t jlast = ((t + 1) * TILE - 1) / 3;
        if (jlast >= N) jlast = N - 1;
        self->tile_rows[t] = prt_sh_count(prt_sh_degree_of(jlast) + L);
    }
    goto done;
nomem:
    prt_err_set(err, PRT_ERR_NOMEM, "relight: out of memory for degree %d", L);
fail:
    prt_relight_destroy(&self);
done:
    prt_gaunt_destroy(&gaunt);
    free(acc);
    return self;
}

void prt_relight_destroy(prt_relight_t **self_p)
{
    if (!self_p || !*self_p) return;
    free((*self_p)->tile_rows);
    free((*self_p)->At);
    free(*self_p);
    *self_p = NULL;
}

int prt_relight_degree(const prt_relight_t *self) { return self->L; }

/* The shared data of one prt_relight_vertices call. */
typedef struct relight_job {
    const prt_relight_t *self; /* the matrix */
    const float *coeffs;       /* V rows of stride floats */
    size_t stride;             /* floats from one vertex's row to the next */
    float *light;              /* V * 3 * N output */
} relight_job_t;

#if defined(__GNUC__) || defined(__clang__)
/* Eight float lanes (GCC/Clang vector extension): one AVX register, or two SSE registers in
 * the baseline build; the same lane-by-lane operations either way. */
typedef float v8f_t __attribute__((vector_size(32)));
#define RELIGHT_HAVE_V8 1
#else
#define RELIGHT_HAVE_V8 0
#endif

/* Vertices v0 .. v1 - 1, GROUP at a time (a short last group repeats its last vertex, the
 * copies dropped): for each tile, its TILE accumulators of every vertex of the group get
 * A[i] c_i for rows i < tile_rows ascending, one multiply and one add each, lanes across
 * outputs only. So every output is the same float sum in every path, group and thread (a
 * tile's rows past an output's reach hold A = 0: adding 0 c_i changes no finite sum). */
static inline __attribute__((always_inline)) void
relight_body(const relight_job_t *job, size_t v0, size_t v1)
{
    const prt_relight_t *self = job->self;
    const size_t N = self->N, W = self->width;
    for (size_t v = v0; v < v1; v += GROUP) {
        size_t nv = v1 - v < GROUP ? v1 - v : GROUP;
        const float *cv[GROUP];
        for (size_t g = 0; g < GROUP; g++)
            cv[g] = job->coeffs + (v + (g < nv ? g : nv - 1)) * job->stride;
        for (size_t t = 0; t < self->tiles; t++) {
            const float *a = self->At + t * TILE;
            size_t rows = self->tile_rows[t];
#if RELIGHT_HAVE_V8
            v8f_t acc[GROUP][TILE / 8] = {{{0}}};
            for (size_t i = 0; i < rows; i++, a += W) {
                float x[GROUP];
                for (size_t g = 0; g < GROUP; g++) x[g] = cv[g][i];
                for (size_t u = 0; u < TILE / 8; u++) {
                    v8f_t au;
                    memcpy(&au, a + 8 * u, sizeof au);
                    for (size_t g = 0; g < GROUP; g++) acc[g][u] += au * x[g];
                }
            }
#else
            float acc[GROUP][TILE] = {{0}};
            for (size_t i = 0; i < rows; i++, a += W)
                for (size_t g = 0; g < GROUP; g++)
                    for (size_t u = 0; u < TILE; u++) acc[g][u] += a[u] * cv[g][i];
#endif
            /* Output q = 3 j + c of the tile goes to light[(v * 3 + c) * N + j]. */
            size_t qend = 3 * N - t * TILE < TILE ? 3 * N - t * TILE : TILE;
            for (size_t g = 0; g < nv; g++) {
                float lane[TILE], *l = job->light + (v + g) * 3 * N;
                memcpy(lane, acc[g], sizeof lane);
                for (size_t u = 0, q = t * TILE; u < qend; u++, q++) l[q % 3 * N + q / 3] = lane[u];
            }
        }
    }
}

static void relight_range_base(const relight_job_t *job, size_t v0, size_t v1)
{
    relight_body(job, v0, v1);
}

#if RELIGHT_HAVE_AVX2
__attribute__((target("avx2"))) static void relight_range_avx2(const relight_job_t *job,
                                                                size_t v0, size_t v1)
{
    relight_body(job, v0, v1);
}
#endif

/* Relights vertices [v0, v1) of the call ctx (a prt_range_fn). */
static void relight_range(void *ctx, size_t v0, size_t v1, int slot)
{
    (void)slot;
    const relight_job_t *job = ctx;
#if RELIGHT_HAVE_AVX2
    if (job->self->avx2) {
        relight_range_avx2(job, v0, v1);
        return;
    }
#endif
    relight_range_base(job, v0, v1);
}

prt_rc_t prt_relight_vertices(const prt_relight_t *self, const float *coeffs, size_t stride,
                              size_t V, int threads, float *light, prt_err_t *err)
{
    assert(self);
    if (V > 0 && (!coeffs || !light))
        return prt_err_set(err, PRT_ERR_ARG, "relight: %s is NULL for %zu vertices",
                           coeffs ? "light" : "coeffs", V);
    if (stride < self->NK)
        return prt_err_set(err, PRT_ERR_ARG,
                           "relight: stride %zu is below the %zu coefficients of degree %d",
                           stride, self->NK, 2 * self->L);
    if (threads < 0)
        return prt_err_set(err, PRT_ERR_ARG, "relight: thread count %d is negative", threads);
    if (V == 0) return PRT_OK;
    relight_job_t job = {self, coeffs, stride, light};
    prt_parallel_for(threads, V, relight_range, &job);
    return PRT_OK;
}
