/* sha256.c: SHA-256 through libsodium's crypto_hash_sha256, behind the project's names. */
#include "sha256.h"

#include <sodium.h>

#include <pthread.h>

_Static_assert(PRT_SHA256_DIGEST_SIZE == crypto_hash_sha256_BYTES, "digest size");

static pthread_once_t sodium_once = PTHREAD_ONCE_INIT;
/* sodium_init's answer: 0 or 1 started, -1 failed (its own lock), which leaves nothing the
 * hash uses unset: the hash goes on either way. */
static int sodium_status;

/* libsodium asks for sodium_init before its other functions; this runs it once. */
static void sodium_start(void) { sodium_status = sodium_init(); }

void prt_sha256_init(prt_sha256_t *ctx)
{
    pthread_once(&sodium_once, sodium_start);
    (void)crypto_hash_sha256_init(&ctx->state);
}

void prt_sha256_update(prt_sha256_t *ctx, const void *data, size_t len)
{
    if (len == 0) return;
    (void)crypto_hash_sha256_update(&ctx->state, data, (unsigned long long)len);
}

void prt_sha256_final(prt_sha256_t *ctx, uint8_t out[PRT_SHA256_DIGEST_SIZE])
{
    (void)crypto_hash_sha256_final(&ctx->state, out);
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
