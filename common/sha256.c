/* sha256.c: SHA-256 as specified in FIPS 180-4, section 6.2. The compression function has
 * two implementations giving the same digests: portable C, and the x86 SHA extensions
 * (SHA-NI), chosen at run time when the CPU has them. The choice is made here alone. */
#include "sha256.h"

#include <stdatomic.h>
#include <string.h>

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#define HAVE_SHA_NI 1
#include <cpuid.h>
#include <immintrin.h>
#else
#define HAVE_SHA_NI 0
#endif

static const uint32_t K[64] = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};

static uint32_t rotr(uint32_t x, unsigned n) { return (x >> n) | (x << (32 - n)); }

/* Compresses one 64-byte block into state (FIPS 180-4, 6.2.2), in portable C. */
static void compress_portable(uint32_t state[8], const uint8_t *p)
{
    uint32_t w[64];
    for (int t = 0; t < 16; t++)
        w[t] = (uint32_t)p[4 * t] << 24 | (uint32_t)p[4 * t + 1] << 16 |
               (uint32_t)p[4 * t + 2] << 8 | (uint32_t)p[4 * t + 3];
    for (int t = 16; t < 64; t++) {
        uint32_t s0 = rotr(w[t - 15], 7) ^ rotr(w[t - 15], 18) ^ (w[t - 15] >> 3);
        uint32_t s1 = rotr(w[t - 2], 17) ^ rotr(w[t - 2], 19) ^ (w[t - 2] >> 10);
        w[t] = w[t - 16] + s0 + w[t - 7] + s1;
    }
    uint32_t a = state[0], b = state[1], c = state[2], d = state[3];
    uint32_t e = state[4], f = state[5], g = state[6], h = state[7];
    for (int t = 0; t < 64; t++) {
        uint32_t S1 = rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25);
        uint32_t ch = (e & f) ^ (~e & g);
        uint32_t t1 = h + S1 + ch + K[t] + w[t];
        uint32_t S0 = rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22);
        uint32_t maj = (a & b) ^ (a & c) ^ (b & c);
        uint32_t t2 = S0 + maj;
        h = g;
        g = f;
        f = e;
        e = d + t1;
        d = c;
        c = b;
        b = a;
        a = t1 + t2;
    }
    state[0] += a;
    state[1] += b;
    state[2] += c;
    state[3] += d;
    state[4] += e;
    state[5] += f;
    state[6] += g;
    state[7] += h;
}

#if HAVE_SHA_NI
/* Compresses count 64-byte blocks from p into state with the SHA extensions. The state is
 * kept in the two registers the instructions want: abef = (a, b, e, f) and cdgh = (c, d, g,
 * h), highest lane first; each sha256rnds2 does two rounds, the message schedule four words
 * at a time is sha256msg1, an add of words t-7..t-4 and sha256msg2. */
__attribute__((target("sha,sse4.1"))) static void compress_sha_ni(uint32_t state[8],
                                                                   const uint8_t *p,
                                                                   size_t count)
{
    /* Byte order of each 32-bit word reversed: the message is big-endian. */
    const __m128i bswap = _mm_set_epi64x(0x0c0d0e0f08090a0bLL, 0x0405060700010203LL);
    __m128i dcba = _mm_loadu_si128((const __m128i *)&state[0]);
    __m128i hgfe = _mm_loadu_si128((const __m128i *)&state[4]);
    __m128i cdab = _mm_shuffle_epi32(dcba, 0xb1);
    __m128i efgh = _mm_shuffle_epi32(hgfe, 0x1b);
    __m128i abef = _mm_alignr_epi8(cdab, efgh, 8);
    __m128i cdgh = _mm_blend_epi16(efgh, cdab, 0xf0);
    for (; count > 0; count--, p += PRT_SHA256_BLOCK_SIZE) {
        __m128i abef_in = abef, cdgh_in = cdgh;
        __m128i w[4]; /* words 4g..4g+3 of the schedule, for the last four groups g, at g % 4 */
        /* Unrolled whole, w lives in registers and the branch goes (twice the speed). */
#pragma GCC unroll 16
        for (int g = 0; g < 16; g++) {
            __m128i cur;
            if (g < 4) {
                cur = _mm_shuffle_epi8(_mm_loadu_si128((const __m128i *)(p + 16 * g)), bswap);
            } else {
                __m128i older = w[g & 3], old = w[(g + 1) & 3];
                __m128i prev2 = w[(g + 2) & 3], prev = w[(g + 3) & 3];
                __m128i t = _mm_sha256msg1_epu32(older, old);
                t = _mm_add_epi32(t, _mm_alignr_epi8(prev, prev2, 4));
                cur = _mm_sha256msg2_epu32(t, prev);
            }
            w[g & 3] = cur;
            __m128i wk = _mm_add_epi32(cur, _mm_loadu_si128((const __m128i *)&K[4 * g]));
            cdgh = _mm_sha256rnds2_epu32(cdgh, abef, wk);
            abef = _mm_sha256rnds2_epu32(abef, cdgh, _mm_shuffle_epi32(wk, 0x0e));
        }
        abef = _mm_add_epi32(abef, abef_in);
        cdgh = _mm_add_epi32(cdgh, cdgh_in);
    }
    __m128i feba = _mm_shuffle_epi32(abef, 0x1b);
    __m128i dchg = _mm_shuffle_epi32(cdgh, 0xb1);
    _mm_storeu_si128((__m128i *)&state[0], _mm_blend_epi16(feba, dchg, 0xf0));
    _mm_storeu_si128((__m128i *)&state[4], _mm_alignr_epi8(dchg, feba, 8));
}

/* Whether this CPU has the SHA extensions (CPUID leaf 7, EBX bit 29) and SSE4.1 (leaf 1,
 * ECX bit 19), which the path also uses. */
static bool cpu_has_sha_ni(void)
{
    unsigned eax, ebx, ecx, edx;
    if (!__get_cpuid(1, &eax, &ebx, &ecx, &edx) || !(ecx & (1u << 19))) return false;
    if (__get_cpuid_max(0, NULL) < 7) return false;
    __cpuid_count(7, 0, eax, ebx, ecx, edx);
    return (ebx & (1u << 29)) != 0;
}
#else
static bool cpu_has_sha_ni(void) { return false; }
#endif

/* The compression in use: 0 not chosen yet, 1 portable, 2 SHA-NI. Set once (the same value
 * whichever thread sets it first) or by prt_sha256_force_portable. */
static atomic_int backend = 0;

static int backend_now(void)
{
    int b = atomic_load_explicit(&backend, memory_order_relaxed);
    if (b == 0) {
        b = cpu_has_sha_ni() ? 2 : 1;
        atomic_store_explicit(&backend, b, memory_order_relaxed);
    }
    return b;
}

/* Compresses count consecutive 64-byte blocks from p into state. */
static void compress_blocks(uint32_t state[8], const uint8_t *p, size_t count)
{
#if HAVE_SHA_NI
    if (backend_now() == 2) {
        compress_sha_ni(state, p, count);
        return;
    }
#endif
    for (; count > 0; count--, p += PRT_SHA256_BLOCK_SIZE) compress_portable(state, p);
}

void prt_sha256_force_portable(bool portable)
{
    atomic_store_explicit(&backend, portable ? 1 : (cpu_has_sha_ni() ? 2 : 1), memory_order_relaxed);
}

const char *prt_sha256_backend(void)
{
    return backend_now() == 2 ? "sha-ni" : "portable";
}

void prt_sha256_init(prt_sha256_t *ctx)
{
    static const uint32_t H0[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                   0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
    memcpy(ctx->state, H0, sizeof H0);
    ctx->length = 0;
    ctx->block_used = 0;
}

void prt_sha256_update(prt_sha256_t *ctx, const void *data, size_t len)
{
    const uint8_t *p = data;
    if (len == 0) return;
    ctx->length += len;
    if (ctx->block_used) {
        size_t take = PRT_SHA256_BLOCK_SIZE - ctx->block_used;
        if (take > len) take = len;
        memcpy(ctx->block + ctx->block_used, p, take);
        ctx->block_used += take;
        p += take;
        len -= take;
        if (ctx->block_used < PRT_SHA256_BLOCK_SIZE) return;
        compress_blocks(ctx->state, ctx->block, 1);
        ctx->block_used = 0;
    }
    if (len >= PRT_SHA256_BLOCK_SIZE) {
        size_t blocks = len / PRT_SHA256_BLOCK_SIZE;
        compress_blocks(ctx->state, p, blocks);
        p += blocks * PRT_SHA256_BLOCK_SIZE;
        len -= blocks * PRT_SHA256_BLOCK_SIZE;
    }
    if (len) {
        memcpy(ctx->block, p, len);
        ctx->block_used = len;
    }
}

void prt_sha256_final(prt_sha256_t *ctx, uint8_t out[PRT_SHA256_DIGEST_SIZE])
{
    uint64_t bits = ctx->length * 8;
    uint8_t pad[PRT_SHA256_BLOCK_SIZE + 8] = {0x80};
    /* 0x80, then zeros up to 56 mod 64, then the 64-bit big-endian bit length. */
    size_t padlen = (ctx->block_used < 56 ? 56 : 120) - ctx->block_used;
    uint8_t lenbytes[8];
    for (int i = 0; i < 8; i++) lenbytes[i] = (uint8_t)(bits >> (56 - 8 * i));
    prt_sha256_update(ctx, pad, padlen);
    prt_sha256_update(ctx, lenbytes, 8);
    for (int i = 0; i < 8; i++) {
        out[4 * i] = (uint8_t)(ctx->state[i] >> 24);
        out[4 * i + 1] = (uint8_t)(ctx->state[i] >> 16);
        out[4 * i + 2] = (uint8_t)(ctx->state[i] >> 8);
        out[4 * i + 3] = (uint8_t)ctx->state[i];
    }
    memset(ctx, 0, sizeof *ctx);
}

void prt_sha256(const void *data, size_t len, uint8_t out[PRT_SHA256_DIGEST_SIZE])
{
    prt_sha256_t ctx;
    prt_sha256_init(&ctx);
    prt_sha256_update(&ctx, data, len);
    prt_sha256_final(&ctx, out);
}

void prt_sha256_hex(const uint8_t digest[PRT_SHA256_DIGEST_SIZE], char hex[65])
{
    static const char digits[] = "0123456789abcdef";
    for (int i = 0; i < PRT_SHA256_DIGEST_SIZE; i++) {
        hex[2 * i] = digits[digest[i] >> 4];
        hex[2 * i + 1] = digits[digest[i] & 15];
    }
    hex[64] = '\0';
}
