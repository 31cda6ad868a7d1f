/* coeffs.h: the occlusion's SH coefficients from its bits (METHOD.md section 6), the
 * per-vertex artifact of a bake: c_i = sum_s w_s o(x_s) Y_i(x_s), i < (K+1)^2, K = 2L, over the
 * direction set (x_s, w_s); a lower degree's c is a prefix of this one, to the bit. Every SIMD
 * path gives the same bytes for any vertex, block, thread count or processor: docs/sh.md says
 * how. A table is read-only after creation: share it between threads without locks. */
#ifndef PRT_COEFFS_H
#define PRT_COEFFS_H

#include "degree.h"
#include "prt_error.h"
#include "simd.h"

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The highest degree K of c: twice the highest SH degree of a bake. */
#define PRT_COEFFS_MAX_DEGREE (2 * PRT_MAX_DEGREE)

typedef struct prt_coeffs prt_coeffs_t;

/* Builds the table of the direction set (dirs: 3 * S unit vectors, weights: S weights, as
 * prt_samples_t holds them) at degree K, 0 <= K <= PRT_COEFFS_MAX_DEGREE. Y is always
 * evaluated at PRT_COEFFS_MAX_DEGREE and cut, so a table of lower K is a prefix of one of
 * higher K. Returns it, or NULL with err set: PRT_ERR_ARG (S = 0 or above 2^31, NULL array,
 * K out of range, a table over 2 GiB), PRT_ERR_NUMERIC (a direction or weight not finite),
 * PRT_ERR_NOMEM. */
prt_coeffs_t *prt_coeffs_new(const double *dirs, const double *weights, size_t S, int K,
                             prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_coeffs_destroy(prt_coeffs_t **self_p);

/* The degree K, the coefficients a vertex (K+1)^2 and the directions S. Can't fail. */
int prt_coeffs_degree(const prt_coeffs_t *self);
size_t prt_coeffs_count(const prt_coeffs_t *self);
size_t prt_coeffs_directions(const prt_coeffs_t *self);

/* The table T, owned by the table and 32-byte aligned: S rows, row s starting at
 * s * prt_coeffs_table_stride, T[s][i] = w_s Y_i(x_s) for i < prt_coeffs_count and 0.0 in
 * the padding after. This function can't fail. */
const double *prt_coeffs_table(const prt_coeffs_t *self);

/* The doubles from one row of the table to the next: prt_coeffs_count rounded up to a
 * multiple of 4. This function can't fail. */
size_t prt_coeffs_table_stride(const prt_coeffs_t *self);

/* The coefficients of V vertices: row r of bits (words_per_vertex words, occlusion.h's
 * layout: direction s is bit s % 64 of word s / 64; bits past S are ignored) gives row r of
 * out (prt_coeffs_count floats, rows contiguous). simd picks the path (PRT_SIMD_AUTO: what
 * prt_simd_resolve picks); every path gives the same bytes. V = 0 is a no-op.
 * Returns PRT_OK; PRT_ERR_ARG for NULL bits or out with V > 0, words_per_vertex below
 * ceil(S / 64), or a path this processor lacks (the message names it). */
prt_rc_t prt_coeffs_from_bits(const prt_coeffs_t *self, const uint64_t *bits,
                              size_t words_per_vertex, size_t V, prt_simd_t simd, float *out,
                              prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
