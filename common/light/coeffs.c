/* coeffs.c: the coefficient table (weights times SH values), argument checks, and dispatch
 * to the SIMD paths by tag (see coeffs.h). */
#include "coeffs_impl.h"

#include "sh.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Tables larger than this are refused (coeffs.h). */
#define TABLE_MAX_BYTES ((size_t)1 << 31)

prt_coeffs_t *prt_coeffs_new(const double *dirs, const double *weights, size_t S, int K,
                             prt_err_t *err)
{
    prt_coeffs_t *self = NULL;
    prt_sh_table_t *sh = NULL;
    double *y = NULL;
    if (!dirs || !weights) {
        prt_err_set(err, PRT_ERR_ARG, "coefficient table: NULL %s", !dirs ? "directions" : "weights");
        goto fail;
    }
    if (S == 0 || S > ((size_t)1 << 31)) {
        prt_err_set(err, PRT_ERR_ARG, "coefficient table: %zu directions (expected 1 to 2^31)", S);
        goto fail;
    }
    if (K < 0 || K > PRT_COEFFS_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG, "coefficient table: degree %d out of range 0..%d", K,
                    PRT_COEFFS_MAX_DEGREE);
        goto fail;
    }
    size_t count = prt_sh_count(K), stride = (count + 3) & ~(size_t)3;
    if (S > TABLE_MAX_BYTES / (stride * sizeof(double))) {
        prt_err_set(err, PRT_ERR_ARG, "coefficient table: %zu directions at degree %d exceed 2 GiB", S, K);
        goto fail;
    }
    for (size_t s = 0; s < S; s++)
        if (!isfinite(dirs[3 * s]) || !isfinite(dirs[3 * s + 1]) || !isfinite(dirs[3 * s + 2]) ||
            !isfinite(weights[s])) {
            prt_err_set(err, PRT_ERR_NUMERIC, "coefficient table: direction %zu has a %s that is not finite",
                        s, isfinite(weights[s]) ? "coordinate" : "weight");
            goto fail;
        }
    self = calloc(1, sizeof *self);
    sh = prt_sh_table_new(PRT_COEFFS_MAX_DEGREE);
    y = malloc(prt_sh_count(PRT_COEFFS_MAX_DEGREE) * sizeof *y);
    if (self)
        self->table = aligned_alloc(32, S * stride * sizeof(double));
    if (!self || !sh || !y || !self->table) {
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the coefficient table (%zu directions, degree %d)",
                    S, K);
        goto fail;
    }
    self->degree = K;
    self->count = count;
    self->stride = stride;
    self->directions = S;
    self->words = (S + 63) / 64;
    self->last_mask = S % 64 ? ((uint64_t)1 << (S % 64)) - 1 : ~(uint64_t)0;
    for (size_t s = 0; s < S; s++) {
        /* Always the full degree, then cut: a lower K is a prefix of a higher one. */
        prt_sh_eval_with(sh, PRT_COEFFS_MAX_DEGREE, dirs + 3 * s, y);
        double *row = self->table + s * stride;
        for (size_t i = 0; i < count; i++)
            row[i] = weights[s] * y[i];
        for (size_t i = count; i < stride; i++)
            row[i] = 0.0;
    }
    free(y);
    prt_sh_table_destroy(&sh);
    return self;
fail:
    free(y);
    prt_sh_table_destroy(&sh);
    prt_coeffs_destroy(&self);
    return NULL;
}

void prt_coeffs_destroy(prt_coeffs_t **self_p)
{
    if (!self_p || !*self_p)
        return;
    free((*self_p)->table);
    free(*self_p);
    *self_p = NULL;
}

int prt_coeffs_degree(const prt_coeffs_t *self) { return self->degree; }
size_t prt_coeffs_count(const prt_coeffs_t *self) { return self->count; }
size_t prt_coeffs_directions(const prt_coeffs_t *self) { return self->directions; }
const double *prt_coeffs_table(const prt_coeffs_t *self) { return self->table; }
size_t prt_coeffs_table_stride(const prt_coeffs_t *self) { return self->stride; }

prt_rc_t prt_coeffs_from_bits(const prt_coeffs_t *self, const uint64_t *bits,
                              size_t words_per_vertex, size_t V, prt_simd_t simd, float *out,
                              prt_err_t *err)
{
    if (!self)
        return prt_err_set(err, PRT_ERR_ARG, "occlusion coefficients: NULL table");
    if (V > 0 && (!bits || !out))
        return prt_err_set(err, PRT_ERR_ARG, "occlusion coefficients: NULL %s for %zu vertices",
                           !bits ? "bits" : "output", V);
    if (words_per_vertex < self->words)
        return prt_err_set(err, PRT_ERR_ARG,
                           "occlusion coefficients: %zu words a vertex, %zu directions need %zu",
                           words_per_vertex, self->directions, self->words);
    if (!prt_simd_available(simd))
        return prt_err_set(err, PRT_ERR_ARG, "occlusion coefficients: SIMD path '%s' not available here",
                           prt_simd_name(simd));
    if (V == 0)
        return PRT_OK;
    switch (prt_simd_resolve(simd)) {
    case PRT_SIMD_SCALAR: prt_coeffs_scalar(self, bits, words_per_vertex, V, out); break;
#if defined(__x86_64__) /* the vector kernels exist on x86-64 only (simd.c says which run) */
    case PRT_SIMD_SSE2: prt_coeffs_sse2(self, bits, words_per_vertex, V, out); break;
    case PRT_SIMD_AVX2: prt_coeffs_avx2(self, bits, words_per_vertex, V, out); break;
#endif
    case PRT_SIMD_AUTO:
    default:
        return prt_err_set(err, PRT_ERR_INTERNAL, "occlusion coefficients: no kernel for path %d",
                           (int)simd);
    }
    return PRT_OK;
}
