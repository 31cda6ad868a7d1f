/* crc32c.h: CRC-32C (Castagnoli: reflected polynomial 0x82F63B78, initial value and final
 * XOR 0xFFFFFFFF; the check value of "123456789" is 0xE3069283), the checksum of every cache
 * chunk: a guard against torn or damaged storage, not against an adversary. The processor's
 * crc32 instruction is used when it has one, else a portable table; both give the same value.
 * docs/cache.md has why this checksum. */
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
