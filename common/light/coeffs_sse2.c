/* coeffs_sse2.c: the SSE2 path of the occlusion coefficients (see coeffs.h), x86-64 only
 * (elsewhere this file is empty and prt_simd_available says false). Lanes run across
 * coefficients; blocks of BLOCK vectors stay in registers over every set bit of a vertex. */
#include "coeffs_impl.h"

#if defined(__x86_64__)

#include <emmintrin.h>

/* Vectors of 2 doubles summed together over one walk of a vertex's bits. */
#define BLOCK 14
/* Vertices that walk a block together (the vertex order inside changes no sum). */
#define GROUP 32
/* The most a block may hold (the cases of the block switch). */
#define BLOCK_MAX 16
_Static_assert(BLOCK <= BLOCK_MAX, "a block is at most BLOCK_MAX vectors");

/* Vectors v0 .. v0 + n - 1 (n <= BLOCK_MAX, coefficients 2 v0 ..) of one vertex into out.
 * This function can't fail. */
static inline __attribute__((always_inline)) void sse2_block(const prt_coeffs_t *self,
                                                             const uint64_t *row, size_t v0,
                                                             size_t n, float *out)
{
    __m128d acc[BLOCK_MAX];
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
    size_t blocks = (vectors + BLOCK - 1) / BLOCK;
    /* A group of vertices walks one block of coefficients after the other: the block's
     * columns of the table (a fraction of it) stay in the cache for the whole group. */
    for (size_t r0 = 0; r0 < V; r0 += GROUP) {
        size_t r1 = V - r0 < GROUP ? V : r0 + GROUP;
        /* Blocks of nearly equal size, each a constant in its case (registers, no spill). */
        for (size_t b = 0, v0 = 0; b < blocks; b++) {
            size_t n = (vectors - v0 + (blocks - b) - 1) / (blocks - b);
            for (size_t r = r0; r < r1; r++) {
                const uint64_t *row = bits + r * words_per_vertex;
                float *o = out + r * count;
#define BLOCK_CASE(k) \
    case k: sse2_block(self, row, v0, k, o); break
            switch (n) {
                BLOCK_CASE(1); BLOCK_CASE(2); BLOCK_CASE(3); BLOCK_CASE(4);
                BLOCK_CASE(5); BLOCK_CASE(6); BLOCK_CASE(7); BLOCK_CASE(8);
                BLOCK_CASE(9); BLOCK_CASE(10); BLOCK_CASE(11); BLOCK_CASE(12);
                BLOCK_CASE(13); BLOCK_CASE(14); BLOCK_CASE(15); BLOCK_CASE(16);
            default: break;
            }
#undef BLOCK_CASE
            }
            v0 += n;
        }
    }
}

#endif
