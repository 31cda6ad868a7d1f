/* coeffs_avx2.c: the AVX2 path of the occlusion coefficients (see coeffs.h), x86-64 only and
 * the one file built with -mavx2 (elsewhere it is empty and prt_simd_available says false).
 * Lanes run across coefficients; blocks of BLOCK vectors stay in registers over every set
 * bit of a vertex. */
#include "coeffs_impl.h"

#if defined(__x86_64__)

#include <immintrin.h>
#include <string.h>

/* Vectors of 4 doubles summed together over one walk of a vertex's bits. */
#define BLOCK 14

/* Vectors v0 .. v0 + n - 1 (n <= BLOCK, coefficients 4 v0 ..) of one vertex into out.
 * This function can't fail. */
static inline __attribute__((always_inline)) void avx2_block(const prt_coeffs_t *self,
                                                             const uint64_t *row, size_t v0,
                                                             size_t n, float *out)
{
    __m256d acc[BLOCK];
#pragma GCC unroll 16
    for (size_t j = 0; j < n; j++)
        acc[j] = _mm256_setzero_pd();
    for (size_t w = 0; w < self->words; w++) {
        uint64_t word = prt_coeffs_word(self, row, w);
        while (word) {
            size_t s = 64 * w + (size_t)__builtin_ctzll(word);
            word &= word - 1;
            const double *t = self->table + s * self->stride + 4 * v0;
#pragma GCC unroll 16
            for (size_t j = 0; j < n; j++)
                acc[j] = _mm256_add_pd(acc[j], _mm256_load_pd(t + 4 * j));
        }
    }
    size_t count = self->count;
#pragma GCC unroll 16
    for (size_t j = 0; j < n; j++) {
        size_t i = 4 * (v0 + j);
        __m128 f = _mm256_cvtpd_ps(acc[j]);
        if (i + 4 <= count) {
            _mm_storeu_ps(out + i, f);
        } else if (i < count) {
            float tail[4];
            _mm_storeu_ps(tail, f);
            memcpy(out + i, tail, (count - i) * sizeof *tail);
        }
    }
}

void prt_coeffs_avx2(const prt_coeffs_t *self, const uint64_t *bits, size_t words_per_vertex,
                     size_t V, float *out)
{
    size_t count = self->count, vectors = self->stride / 4;
    for (size_t r = 0; r < V; r++) {
        const uint64_t *row = bits + r * words_per_vertex;
        float *o = out + r * count;
        size_t v0 = 0;
        for (; v0 + BLOCK <= vectors; v0 += BLOCK)
            avx2_block(self, row, v0, BLOCK, o);
        /* The rest with a block of its own size, so it too stays in registers. */
        switch (vectors - v0) {
        case 0: break;
        case 1: avx2_block(self, row, v0, 1, o); break;
        case 2: avx2_block(self, row, v0, 2, o); break;
        case 3: avx2_block(self, row, v0, 3, o); break;
        case 4: avx2_block(self, row, v0, 4, o); break;
        case 5: avx2_block(self, row, v0, 5, o); break;
        case 6: avx2_block(self, row, v0, 6, o); break;
        case 7: avx2_block(self, row, v0, 7, o); break;
        case 8: avx2_block(self, row, v0, 8, o); break;
        case 9: avx2_block(self, row, v0, 9, o); break;
        case 10: avx2_block(self, row, v0, 10, o); break;
        case 11: avx2_block(self, row, v0, 11, o); break;
        case 12: avx2_block(self, row, v0, 12, o); break;
        default: avx2_block(self, row, v0, 13, o); break;
        }
    }
}

#endif
