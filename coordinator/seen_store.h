/* seen_store.h: the coefficients of the vertices one image sees, kept in the cache as an
 * artifact of their own (kind "seen"), so that a relight of the same mesh and camera reads
 * those rows and not every chunk that holds one of them: at 2.4M vertices a 512 x 512 image
 * sees 7% of the vertices, spread over 99% of the chunks (docs/operations.md, "Scale").
 * Stored only where that saves (seen_store_pays); the rows are copies of verified chunks, so
 * the light is the same bits either way. */
#ifndef PRT_SEEN_STORE_H
#define PRT_SEEN_STORE_H

#include "cache.h"
#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define SEEN_STORE_ROWS 64   /* rows (vertices) a chunk of the artifact */
#define SEEN_STORE_RATIO 4   /* stored when the chunks read hold this many times the rows */

/* A seen artifact being written. */
typedef struct seen_store {
    prt_cache_t *cache;              /* a writable handle of the cache; NULL: not storing */
    uint8_t key[PRT_CACHE_KEY_SIZE]; /* the artifact's */
    size_t stride;                   /* floats a row */
    const char *name;                /* the command, for the one line of a failed put */
} seen_store_t;

/* Whether keeping count rows pays, against reading the chunks chunks that hold them (of
 * FARM_CHUNK_VERTICES vertices each). This function can't fail. */
bool seen_store_pays(size_t count, size_t chunks);

/* The key of the rows only[0 .. count) (ascending vertex numbers) of coefficient artifact
 * coeff_key (degree K): str("prtfarm seen"), u64(1), bytes(coeff_key), u64(K),
 * u64(SEEN_STORE_ROWS), bytes(SHA-256 of the numbers as u32 little-endian). Can't fail. */
void seen_store_key(const uint8_t coeff_key[PRT_CACHE_KEY_SIZE], int K, const uint32_t *only,
                    size_t count, uint8_t key[PRT_CACHE_KEY_SIZE]);

/* Opens the cache at path for writing and declares artifact key (count rows of stride
 * floats, degree K for its settings) into *s. Storing only saves time, so a failure leaves
 * s->cache NULL and prints one line to stderr; nothing is returned. */
void seen_store_begin(seen_store_t *s, const char *name, const char *path,
                      const uint8_t key[PRT_CACHE_KEY_SIZE], size_t count, size_t stride, int K);

/* Puts rows row0 .. row0 + n - 1 (row0 a multiple of SEEN_STORE_ROWS; n one, or the last
 * part of the artifact) as their chunks. A failure prints one line and stops storing. */
void seen_store_put(seen_store_t *s, size_t row0, size_t n, const float *rows);

/* Closes the handle. Safe when not storing. Can't fail. */
void seen_store_end(seen_store_t *s);

#endif
