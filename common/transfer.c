/* transfer.c: transfer matrices from occlusion bits by SGEMM and by Gaunt coefficients. */
#include "transfer.h"

#include "sh.h"

#include <assert.h>
#include <cblas.h>
#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

struct prt_transfer {
    int L;           /* degree */
    size_t N;        /* coefficients, (L+1)^2 */
    size_t packed;   /* packed upper triangle, N (N + 1) / 2 */
    size_t S;        /* directions */
    size_t words;    /* words a vertex row needs, ceil(S / 64) */
    double *dirs;    /* 3 * S unit directions (copy) */
    double *weights; /* S quadrature weights (copy) */
    float *P;        /* S x packed: P[s][jk] = w_s Y_j(x_s) Y_k(x_s) */
};

struct prt_transfer_gaunt {
    int L;           /* degree of the transfer matrices */
    int K;           /* projection degree of o */
    size_t N;        /* (L+1)^2 */
    size_t NK;       /* (K+1)^2, coefficients of o */
    size_t packed;   /* N (N + 1) / 2 */
    size_t S;        /* directions */
    size_t words;    /* ceil(S / 64) */
    float *WY;       /* S x NK: w_s Y_i(x_s) */
    size_t *start;   /* packed + 1 offsets: pair p owns entries start[p] .. start[p+1]-1 */
    uint32_t *index; /* entry's i */
    float *value;    /* entry's G(i, j, k) */
};

/* ---- BLAS threading --------------------------------------------------------------------- */

typedef int (*blas_get_fn)(void);
typedef void (*blas_set_fn)(int);

static blas_get_fn blas_get_threads; /* openblas_get_num_threads, or NULL */
static blas_set_fn blas_set_threads; /* openblas_set_num_threads, or NULL */
static pthread_once_t blas_once = PTHREAD_ONCE_INIT;

/* Looks the OpenBLAS thread controls up in the process's global scope (libblas.so.3 of the
 * Debian OpenBLAS package does not export them itself; the libopenblas it loads does). */
static void blas_lookup(void)
{
    void *self = dlopen(NULL, RTLD_NOW);
    if (!self) return;
    void *get = dlsym(self, "openblas_get_num_threads");
    void *set = dlsym(self, "openblas_set_num_threads");
    if (get && set) {
        memcpy(&blas_get_threads, &get, sizeof get);
        memcpy(&blas_set_threads, &set, sizeof set);
    }
    /* The handle of the main program is never unloaded; closing it is harmless. */
    dlclose(self);
}

/* Makes OpenBLAS run on the calling thread only, so that sums do not depend on its thread
 * count (a no-op under another BLAS). */
static void blas_serial(void)
{
    pthread_once(&blas_once, blas_lookup);
    if (blas_get_threads && blas_get_threads() != 1) blas_set_threads(1);
}

/* ---- shared helpers --------------------------------------------------------------------- */

/* Unpacks rows v0 .. v0 + n - 1 of bits into the n x S 0/1 float matrix O. */
static void unpack_bits(const uint64_t *bits, size_t wpv, size_t v0, size_t n, size_t S,
                        float *O)
{
    for (size_t r = 0; r < n; r++) {
        const uint64_t *row = bits + (v0 + r) * wpv;
        float *o = O + r * S;
        for (size_t w = 0; w * 64 < S; w++) {
            uint64_t word = row[w];
            size_t end = S - w * 64 < 64 ? S - w * 64 : 64;
            for (size_t b = 0; b < end; b++) o[w * 64 + b] = (float)((word >> b) & 1u);
        }
    }
}

/* Checks the arguments common to both routes. */
static prt_rc_t check_bits_args(const uint64_t *bits, size_t wpv, size_t words, size_t S,
                                size_t V, const float *out, prt_err_t *err)
{
    if (V == 0) return PRT_OK;
    if (!bits || !out)
        return prt_err_set(err, PRT_ERR_ARG, "transfer: %s is NULL for %zu vertices",
                           bits ? "out" : "bits", V);
    if (wpv < words)
        return prt_err_set(err, PRT_ERR_ARG,
                           "transfer: %zu words a vertex cannot hold %zu directions (need %zu)",
                           wpv, S, words);
    if (V > SIZE_MAX / wpv)
        return prt_err_set(err, PRT_ERR_ARG, "transfer: %zu vertices of %zu words overflow", V,
                           wpv);
    return PRT_OK;
}

/* ---- context ---------------------------------------------------------------------------- */

prt_transfer_t *prt_transfer_new(const double *dirs, const double *weights, size_t S, int L,
                                 prt_err_t *err)
{
    prt_transfer_t *self = NULL;
    prt_sh_table_t *table = NULL;
    double *y = NULL;
    if (S == 0 || S > ((size_t)1 << 31)) {
        prt_err_set(err, PRT_ERR_ARG, "transfer: %zu directions (need 1 .. 2^31)", S);
        goto fail;
    }
    if (!dirs || !weights) {
        prt_err_set(err, PRT_ERR_ARG, "transfer: %s is NULL", dirs ? "weights" : "dirs");
        goto fail;
    }
    if (L < 0 || L > PRT_TRANSFER_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG, "transfer: degree %d outside 0 .. %d", L,
                    PRT_TRANSFER_MAX_DEGREE);
        goto fail;
    }
    size_t N = prt_sh_count(L), packed = N * (N + 1) / 2;
    if (S > PRT_TRANSFER_MAX_BYTES / sizeof(float) / packed) {
        prt_err_set(err, PRT_ERR_ARG,
                    "transfer: %zu directions x %zu packed values exceed %zu MB", S, packed,
                    PRT_TRANSFER_MAX_BYTES >> 20);
        goto fail;
    }
    for (size_t s = 0; s < S; s++) {
        const double *d = dirs + 3 * s;
        if (!isfinite(d[0]) || !isfinite(d[1]) || !isfinite(d[2]) || !isfinite(weights[s])) {
            prt_err_set(err, PRT_ERR_NUMERIC,
                        "transfer: direction %zu (%g, %g, %g) weight %g is not finite", s, d[0],
                        d[1], d[2], weights[s]);
            goto fail;
        }
    }
    self = calloc(1, sizeof *self);
    table = prt_sh_table_new(L);
    y = malloc(N * sizeof *y);
    if (!self || !table || !y) goto nomem;
    self->L = L;
    self->N = N;
    self->packed = packed;
    self->S = S;
    self->words = (S + 63) / 64;
    self->dirs = malloc(3 * S * sizeof *self->dirs);
    self->weights = malloc(S * sizeof *self->weights);
    self->P = malloc(S * packed * sizeof *self->P);
    if (!self->dirs || !self->weights || !self->P) goto nomem;
    memcpy(self->dirs, dirs, 3 * S * sizeof *dirs);
    memcpy(self->weights, weights, S * sizeof *weights);
    for (size_t s = 0; s < S; s++) {
        prt_sh_eval_with(table, L, dirs + 3 * s, y);
        float *row = self->P + s * packed;
        size_t p = 0;
        for (size_t j = 0; j < N; j++) {
            double wy = weights[s] * y[j];
            for (size_t k = j; k < N; k++) row[p++] = (float)(wy * y[k]);
        }
    }
    free(y);
    prt_sh_table_destroy(&table);
    return self;
nomem:
    prt_err_set(err, PRT_ERR_NOMEM, "transfer: out of memory for %zu directions at degree %d",
                S, L);
fail:
    free(y);
    prt_sh_table_destroy(&table);
    prt_transfer_destroy(&self);
    return NULL;
}

void prt_transfer_destroy(prt_transfer_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_transfer_t *self = *self_p;
    free(self->dirs);
    free(self->weights);
    free(self->P);
    free(self);
    *self_p = NULL;
}

int prt_transfer_degree(const prt_transfer_t *self) { return self->L; }
size_t prt_transfer_size(const prt_transfer_t *self) { return self->N; }
size_t prt_transfer_packed_count(const prt_transfer_t *self) { return self->packed; }
size_t prt_transfer_directions(const prt_transfer_t *self) { return self->S; }

/* ---- SGEMM route ------------------------------------------------------------------------ */

/* One fixed-shape product: rows 0 .. n-1 of the PRT_TRANSFER_BLOCK x S block O (the rest
 * zero) times the S x cols matrix B into n rows of out (stride cols). The BLAS always sees
 * the same shape, so it takes the same path (OpenBLAS has separate small-matrix kernels,
 * chosen by M N K, whose sums run in another order); a short block goes through tmp
 * (PRT_TRANSFER_BLOCK x cols) and its first n rows are copied out. */
static void block_product(const float *O, size_t n, size_t S, const float *B, size_t cols,
                          float *tmp, float *out)
{
    float *C = n == PRT_TRANSFER_BLOCK ? out : tmp;
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, PRT_TRANSFER_BLOCK, (int)cols, (int)S,
                1.0f, O, (int)S, B, (int)cols, 0.0f, C, (int)cols);
    if (C != out) memcpy(out, C, n * cols * sizeof *out);
}

/* Unpacks rows v0 .. v0 + n - 1 of bits into the first n rows of O and zeroes the rest of the
 * PRT_TRANSFER_BLOCK rows. */
static void fill_block(const uint64_t *bits, size_t wpv, size_t v0, size_t n, size_t S, float *O)
{
    unpack_bits(bits, wpv, v0, n, S, O);
    memset(O + n * S, 0, (PRT_TRANSFER_BLOCK - n) * S * sizeof *O);
}

prt_rc_t prt_transfer_from_bits(const prt_transfer_t *self, const uint64_t *bits,
                                size_t words_per_vertex, size_t V, float *out, prt_err_t *err)
{
    prt_rc_t rc = check_bits_args(bits, words_per_vertex, self->words, self->S, V, out, err);
    if (rc != PRT_OK || V == 0) return rc;
    float *O = malloc(PRT_TRANSFER_BLOCK * self->S * sizeof *O);
    float *tmp = V % PRT_TRANSFER_BLOCK
                     ? malloc(PRT_TRANSFER_BLOCK * self->packed * sizeof *tmp)
                     : NULL;
    if (!O || (V % PRT_TRANSFER_BLOCK && !tmp)) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "transfer: out of memory for a %d x %zu block",
                         PRT_TRANSFER_BLOCK, self->S);
        goto done;
    }
    blas_serial();
    for (size_t v0 = 0; v0 < V; v0 += PRT_TRANSFER_BLOCK) {
        size_t n = V - v0 < PRT_TRANSFER_BLOCK ? V - v0 : PRT_TRANSFER_BLOCK;
        fill_block(bits, words_per_vertex, v0, n, self->S, O);
        block_product(O, n, self->S, self->P, self->packed, tmp, out + v0 * self->packed);
    }
done:
    free(O);
    free(tmp);
    return rc;
}

/* ---- Gaunt route ------------------------------------------------------------------------ */

/* Vertices handled together by the triple-product loop (one vector lane each). */
#define GAUNT_LANES 16

prt_transfer_gaunt_t *prt_transfer_gaunt_new(const prt_transfer_t *transfer,
                                             const prt_gaunt_t *gaunt, int o_degree,
                                             prt_err_t *err)
{
    prt_transfer_gaunt_t *self = NULL;
    prt_sh_table_t *table = NULL;
    double *y = NULL;
    int *deg = NULL;
    if (!transfer || !gaunt) {
        prt_err_set(err, PRT_ERR_ARG, "transfer gaunt: %s is NULL",
                    transfer ? "gaunt table" : "transfer context");
        goto fail;
    }
    int L = transfer->L, K = o_degree < 0 ? 2 * L : o_degree;
    if (K > 2 * L) {
        prt_err_set(err, PRT_ERR_ARG,
                    "transfer gaunt: projection degree %d above 2L = %d (higher components of o "
                    "do not reach M)",
                    K, 2 * L);
        goto fail;
    }
    int need = K > L ? K : L;
    if (prt_gaunt_degree(gaunt) < need) {
        prt_err_set(err, PRT_ERR_ARG,
                    "transfer gaunt: the Gaunt table has degree %d, projection degree %d at "
                    "L = %d needs %d",
                    prt_gaunt_degree(gaunt), K, L, need);
        goto fail;
    }
    size_t S = transfer->S, N = transfer->N, NK = prt_sh_count(K), packed = transfer->packed;
    if (S > PRT_TRANSFER_MAX_BYTES / sizeof(float) / NK) {
        prt_err_set(err, PRT_ERR_ARG, "transfer gaunt: %zu directions x %zu coefficients exceed "
                    "%zu MB", S, NK, PRT_TRANSFER_MAX_BYTES >> 20);
        goto fail;
    }
    self = calloc(1, sizeof *self);
    table = prt_sh_table_new(K);
    y = malloc(NK * sizeof *y);
    deg = malloc(NK * sizeof *deg);
    if (!self || !table || !y || !deg) goto nomem;
    self->L = L;
    self->K = K;
    self->N = N;
    self->NK = NK;
    self->packed = packed;
    self->S = S;
    self->words = transfer->words;
    self->WY = malloc(S * NK * sizeof *self->WY);
    self->start = malloc((packed + 1) * sizeof *self->start);
    if (!self->WY || !self->start) goto nomem;
    for (size_t s = 0; s < S; s++) {
        prt_sh_eval_with(table, K, transfer->dirs + 3 * s, y);
        for (size_t i = 0; i < NK; i++)
            self->WY[s * NK + i] = (float)(transfer->weights[s] * y[i]);
    }
    for (size_t i = 0; i < NK; i++) deg[i] = prt_sh_degree_of(i);
    /* Two passes over the candidates (parity and triangle rule first): count, then fill. */
    for (int pass = 0; pass < 2; pass++) {
        size_t count = 0, p = 0;
        for (size_t j = 0; j < N; j++) {
            for (size_t k = j; k < N; k++, p++) {
                int lo = abs(deg[j] - deg[k]), hi = deg[j] + deg[k];
                self->start[p] = count;
                for (size_t i = (size_t)lo * (size_t)lo; i < NK; i++) { /* degree lo first */
                    if (deg[i] > hi) break;
                    if ((deg[i] + hi) % 2) continue;
                    double g = prt_gaunt_get(gaunt, i, j, k);
                    if (g == 0) continue;
                    if (pass == 1) {
                        self->index[count] = (uint32_t)i;
                        self->value[count] = (float)g;
                    }
                    count++;
                }
            }
        }
        self->start[packed] = count;
        if (pass == 0) {
            self->index = malloc((count ? count : 1) * sizeof *self->index);
            self->value = malloc((count ? count : 1) * sizeof *self->value);
            if (!self->index || !self->value) goto nomem;
        }
    }
    free(deg);
    free(y);
    prt_sh_table_destroy(&table);
    return self;
nomem:
    prt_err_set(err, PRT_ERR_NOMEM, "transfer gaunt: out of memory");
fail:
    free(deg);
    free(y);
    prt_sh_table_destroy(&table);
    prt_transfer_gaunt_destroy(&self);
    return NULL;
}

void prt_transfer_gaunt_destroy(prt_transfer_gaunt_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_transfer_gaunt_t *self = *self_p;
    free(self->WY);
    free(self->start);
    free(self->index);
    free(self->value);
    free(self);
    *self_p = NULL;
}

int prt_transfer_gaunt_degree(const prt_transfer_gaunt_t *self) { return self->K; }

/* M for n <= GAUNT_LANES vertices from their coefficients c (n rows of NK floats): lane l of
 * ct holds vertex l's coefficients (unused lanes 0), each M_jk a float sum over the pair's
 * entries in order, so a vertex's bytes do not depend on its lane or on n. */
static void gaunt_lanes(const prt_transfer_gaunt_t *self, size_t n, const float *c, float *ct,
                        float *out)
{
    memset(ct, 0, self->NK * GAUNT_LANES * sizeof *ct);
    for (size_t l = 0; l < n; l++)
        for (size_t i = 0; i < self->NK; i++) ct[i * GAUNT_LANES + l] = c[l * self->NK + i];
    for (size_t p = 0; p < self->packed; p++) {
        float acc[GAUNT_LANES] = {0};
        for (size_t e = self->start[p]; e < self->start[p + 1]; e++) {
            const float *ci = ct + (size_t)self->index[e] * GAUNT_LANES;
            float g = self->value[e];
            for (size_t l = 0; l < GAUNT_LANES; l++) acc[l] += ci[l] * g;
        }
        for (size_t l = 0; l < n; l++) out[l * self->packed + p] = acc[l];
    }
}

prt_rc_t prt_transfer_from_bits_gaunt(const prt_transfer_gaunt_t *self, const uint64_t *bits,
                                      size_t words_per_vertex, size_t V, float *out,
                                      prt_err_t *err)
{
    prt_rc_t rc = check_bits_args(bits, words_per_vertex, self->words, self->S, V, out, err);
    if (rc != PRT_OK || V == 0) return rc;
    float *O = malloc(PRT_TRANSFER_BLOCK * self->S * sizeof *O);
    float *c = malloc(PRT_TRANSFER_BLOCK * self->NK * sizeof *c);
    float *ct = malloc(self->NK * GAUNT_LANES * sizeof *ct);
    if (!O || !c || !ct) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "transfer gaunt: out of memory for a %d x %zu block",
                         PRT_TRANSFER_BLOCK, self->S);
        goto done;
    }
    blas_serial();
    for (size_t v0 = 0; v0 < V; v0 += PRT_TRANSFER_BLOCK) {
        size_t n = V - v0 < PRT_TRANSFER_BLOCK ? V - v0 : PRT_TRANSFER_BLOCK;
        fill_block(bits, words_per_vertex, v0, n, self->S, O);
        block_product(O, PRT_TRANSFER_BLOCK, self->S, self->WY, self->NK, NULL, c);
        for (size_t l0 = 0; l0 < n; l0 += GAUNT_LANES) {
            size_t m = n - l0 < GAUNT_LANES ? n - l0 : GAUNT_LANES;
            gaunt_lanes(self, m, c + l0 * self->NK, ct, out + (v0 + l0) * self->packed);
        }
    }
done:
    free(O);
    free(c);
    free(ct);
    return rc;
}

/* ---- shading helper --------------------------------------------------------------------- */

void prt_transfer_apply(const float *M_packed, int L, const float *e, float *out)
{
    assert(L >= 0 && L <= PRT_TRANSFER_MAX_DEGREE);
    enum { NMAX = (PRT_TRANSFER_MAX_DEGREE + 1) * (PRT_TRANSFER_MAX_DEGREE + 1) };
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
