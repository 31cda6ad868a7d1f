/* sha256.h: SHA-256 (FIPS 180-4), incremental and one-shot, for content hashes and cache keys;
 * computed by libsodium. */
#ifndef PRT_SHA256_H
#define PRT_SHA256_H

#include <sodium/crypto_hash_sha256.h>

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PRT_SHA256_DIGEST_SIZE 32 /* bytes in a digest */

/* The running state of one hash. Plain data: copy it to fork a hash in progress. */
typedef struct prt_sha256 {
    crypto_hash_sha256_state state; /* libsodium's running hash */
} prt_sha256_t;

/* Starts a new hash in ctx. This function can't fail. */
void prt_sha256_init(prt_sha256_t *ctx);

/* Feeds len bytes (data may be NULL when len is 0). This function can't fail. */
void prt_sha256_update(prt_sha256_t *ctx, const void *data, size_t len);

/* Pads, writes the 32-byte digest to out and leaves ctx unusable until the next init.
 * This function can't fail. */
void prt_sha256_final(prt_sha256_t *ctx, uint8_t out[PRT_SHA256_DIGEST_SIZE]);

/* One shot: the digest of len bytes of data into out. This function can't fail. */
void prt_sha256(const void *data, size_t len, uint8_t out[PRT_SHA256_DIGEST_SIZE]);

/* Writes the 64 lowercase hex digits of digest and a NUL into hex (65 bytes).
 * This function can't fail. */
void prt_sha256_hex(const uint8_t digest[PRT_SHA256_DIGEST_SIZE], char hex[65]);

#ifdef __cplusplus
}
#endif

#endif
