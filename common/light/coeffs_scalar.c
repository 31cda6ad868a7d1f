/* coeffs_scalar.c: the plain C path of the occlusion coefficients (see coeffs.h). Blocks of
 * BLOCK coefficients are summed over every set bit of a vertex before the next block. */
#include "coeffs_impl.h"

/* Coefficients summed together over one walk of a vertex's bits. */
#define BLOCK 16

/* Coefficients i0 .. i0 + n - 1 (n <= BLOCK) of one vertex's row of bits into out.
 * This function can't fail. */
static inline __attribute__((always_inline)) void scalar_block(const prt_coeffs_t *self,
                                                               const uint64_t *row, size_t i0,
                                                               size_t n, float *out)
{
    double acc[BLOCK];
#pragma GCC unroll 16
    for (size_t j = 0; j < n; j++)
        acc[j] = 0.0;
    for (size_t w = 0; w < self->words; w++) {
        uint64_t word = prt_coeffs_word(self, row, w);
        while (word) {
            size_t s = 64 * w + (size_t)__builtin_ctzll(word);
            word &= word - 1;
            const double *t = self->table + s * self->stride + i0;
#pragma GCC unroll 16
            for (size_t j = 0; j < n; j++)
                acc[j] += t[j];
        }
    }
#pragma GCC unroll 16
    for (size_t j = 0; j < n; j++)
        out[i0 + j] = (float)acc[j];
}

void prt_coeffs_scalar(const prt_coeffs_t *self, const uint64_t *bits, size_t words_per_vertex,
                       size_t V, float *out)
{
    size_t count = self->count;
    for (size_t r = 0; r < V; r++) {
        const uint64_t *row = bits + r * words_per_vertex;
        float *o = out + r * count;
        size_t i0 = 0;
        for (; i0 + BLOCK <= count; i0 += BLOCK)
            scalar_block(self, row, i0, BLOCK, o);
        if (i0 < count)
            scalar_block(self, row, i0, count - i0, o);
    }
}
