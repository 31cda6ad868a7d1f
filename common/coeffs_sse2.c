/* coeffs_sse2.c: the SSE2 path of the occlusion coefficients (see coeffs.h), x86-64 only
 * (elsewhere this file is empty and prt_simd_available says false). Lanes run across
 * coefficients; blocks of BLOCK vectors stay in registers over every set bit of a vertex. */
#include "coeffs_impl.h"

#if defined(__x86_64__)

#include <emmintrin.h>

/* Vectors of 2 doubles summed together over one walk of a vertex's bits. */
#define BLOCK 14

/* Vectors v0 .. v0 + n - 1 (n <= BLOCK, coefficients 2 v0 ..) of one vertex into out.
 * This function can't fail. */
static inline __attribute__((always_inline)) void sse2_block(const prt_coeffs_t *self,
                                                             const uint64_t *row, size_t v0,
                                                             size_t n, float *out)
{
    __m128d acc[BLOCK];
#pragma GCC unroll 16
    for (size_t j = 0; j < n; j++)
        acc[j] = _mm_setzero_pd();
    for (size_t w = 0; w < self->words; w++) {
        uint64_t word = prt_coeffs_word(self, row, w);
        while (word) {
            size_t s = 64 * w + (size_t)__builtin_ctzll(word);
            word &= word - 1;
            const double *t = self->table + s * self->stride + 2 * v0;
#pragma GCC unroll 16
            for (size_t j = 0; j < n; j++)
                acc[j] = _mm_add_pd(acc[j], _mm_load_pd(t + 2 * j));
        }
    }
    size_t count = self->count;
#pragma GCC unroll 16
    for (size_t j = 0; j < n; j++) {
        size_t i = 2 * (v0 + j);
        __m128 f = _mm_cvtpd_ps(acc[j]);
        if (i + 2 <= count)
            _mm_storel_pi((__m64 *)(void *)(out + i), f);
        else if (i < count)
            _mm_store_ss(out + i, f);
    }
}

void prt_coeffs_sse2(const prt_coeffs_t *self, const uint64_t *bits, size_t words_per_vertex,
                     size_t V, float *out)
{
    size_t count = self->count, vectors = self->stride / 2;
    for (size_t r = 0; r < V; r++) {
        const uint64_t *row = bits + r * words_per_vertex;
        float *o = out + r * count;
        size_t v0 = 0;
        for (; v0 + BLOCK <= vectors; v0 += BLOCK)
            sse2_block(self, row, v0, BLOCK, o);
        /* The rest with a block of its own size, so it too stays in registers. */
        switch (vectors - v0) {
        case 0: break;
        case 1: sse2_block(self, row, v0, 1, o); break;
        case 2: sse2_block(self, row, v0, 2, o); break;
        case 3: sse2_block(self, row, v0, 3, o); break;
        case 4: sse2_block(self, row, v0, 4, o); break;
        case 5: sse2_block(self, row, v0, 5, o); break;
        case 6: sse2_block(self, row, v0, 6, o); break;
        case 7: sse2_block(self, row, v0, 7, o); break;
        case 8: sse2_block(self, row, v0, 8, o); break;
        case 9: sse2_block(self, row, v0, 9, o); break;
        case 10: sse2_block(self, row, v0, 10, o); break;
        case 11: sse2_block(self, row, v0, 11, o); break;
        case 12: sse2_block(self, row, v0, 12, o); break;
        default: sse2_block(self, row, v0, 13, o); break;
        }
    }
}

#endif
