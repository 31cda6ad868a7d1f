/* coeffs_impl.h: private to the coefficient kernels (coeffs.c, coeffs_scalar.c,
 * coeffs_sse2.c, coeffs_avx2.c): the table record, the bit walk they share and each path's
 * entry point. Not part of the public interface: include coeffs.h instead. */
#ifndef PRT_COEFFS_IMPL_H
#define PRT_COEFFS_IMPL_H

#include "coeffs.h"

/* The table record: T in padded, aligned rows, and what a kernel needs to walk the bits. */
struct prt_coeffs {
    int degree;         /* K */
    size_t count;       /* (K+1)^2 coefficients a vertex */
    size_t stride;      /* doubles a table row: count rounded up to a multiple of 4 */
    size_t directions;  /* S */
    size_t words;       /* words of bits that hold directions: ceil(S / 64) */
    uint64_t last_mask; /* the bits of word words - 1 that are directions */
    double *table;      /* S * stride doubles, 32-byte aligned, zero padding */
};

/* The bits of word w of a vertex's row that name directions (bits past S cleared).
 * This function can't fail. */
static inline uint64_t prt_coeffs_word(const prt_coeffs_t *self, const uint64_t *row, size_t w)
{
    return w + 1 == self->words ? row[w] & self->last_mask : row[w];
}

/* The kernels, one per path: rows r < V of bits (words_per_vertex words each, at least
 * self->words) into rows of out (self->count floats each), by the sum coeffs.h defines.
 * Arguments are checked by prt_coeffs_from_bits. The SSE2 and AVX2 ones exist on x86-64
 * only. These functions can't fail. */
void prt_coeffs_scalar(const prt_coeffs_t *self, const uint64_t *bits, size_t words_per_vertex,
                       size_t V, float *out);
void prt_coeffs_sse2(const prt_coeffs_t *self, const uint64_t *bits, size_t words_per_vertex,
                     size_t V, float *out);
void prt_coeffs_avx2(const prt_coeffs_t *self, const uint64_t *bits, size_t words_per_vertex,
                     size_t V, float *out);

#endif
