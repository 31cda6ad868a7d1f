/* cache_fixture.h: what the cache tests need beyond the cache's API: a put of one chunk or
 * of one artifact's chunks (through prt_cache_put_batch), and deletions made in the file
 * itself through a connection of their own, as with the sqlite3 shell. */
#ifndef PRT_CACHE_FIXTURE_H
#define PRT_CACHE_FIXTURE_H

#include "cache.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* prt_cache_put_batch of chunk index of artifact key alone; *stored (may be NULL) tells
 * whether it was written. Returns prt_cache_put_batch's code. */
prt_rc_t cf_put(prt_cache_t *c, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index,
                const void *data, size_t length, bool *stored);

/* prt_cache_put_batch of count chunks of artifact key alone. Returns its code. */
prt_rc_t cf_put_many(prt_cache_t *c, const uint8_t key[PRT_CACHE_KEY_SIZE],
                     const prt_cache_chunk_t *chunks, size_t count, size_t *stored_count);

/* Deletes chunk index of artifact key from the cache file at path (nothing if absent);
 * fails the test on a database error. */
void cf_delete_chunk(const char *path, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index);

/* Deletes artifact key and all its chunks from the cache file at path in one transaction
 * (nothing if absent); fails the test on a database error. */
void cf_delete_artifact(const char *path, const uint8_t key[PRT_CACHE_KEY_SIZE]);

#endif
