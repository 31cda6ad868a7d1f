/* crc32c.h: CRC-32C (Castagnoli), the checksum of every cache chunk.
 *
 * CRC-32C is the CRC with the reflected polynomial 0x82F63B78, initial value and final XOR
 * 0xFFFFFFFF (the one of iSCSI, ext4 metadata and SSE 4.2's crc32 instruction); the check
 * value of the nine ASCII bytes "123456789" is 0xE3069283. It detects every error burst up to
 * 32 bits and any other damage with probability 1 - 2^-32: a guard against torn or damaged
 * storage, not against an adversary (the cache keys and digests are SHA-256).
 *
 * The processor's crc32 instruction is used when it has one (SSE 4.2, checked once at run
 * time), about 8 GB/s; otherwise a portable slicing-by-8 table, about 1 GB/s. Both give the
 * same value for the same bytes. */
#ifndef PRT_CRC32C_H
#define PRT_CRC32C_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The CRC-32C of len bytes at data (data may be NULL when len is 0). Continues a running
 * checksum: pass 0 to start, and the previous return value to extend it over the next bytes,
 * so prt_crc32c(prt_crc32c(0, a, n), b, m) is the checksum of a followed by b.
 * This function can't fail and is safe to call from any thread. */
uint32_t prt_crc32c(uint32_t crc, const void *data, size_t len);

/* The same by the portable table route alone (for tests that compare the two routes).
 * This function can't fail. */
uint32_t prt_crc32c_portable(uint32_t crc, const void *data, size_t len);

#ifdef __cplusplus
}
#endif

#endif
