/* cache.h: the content-addressed, resumable result store of the coordinator: one SQLite file
 * of artifacts, each keyed by a 32-byte hash of everything it depends on and made of numbered
 * chunks with CRC-32C checksums. A put is all or nothing; a corrupt chunk reads as missing.
 * One prt_cache_t is used by one thread at a time; processes may share the file. Failures are
 * PRT_ERR_CACHE (SQLite, corrupt rows) or PRT_ERR_ARG (the caller's bad argument), with a
 * message in the object (prt_cache_errmsg). docs/cache.md has the format and the rules. */
#ifndef PRT_CACHE_H
#define PRT_CACHE_H

#include "prt_error.h"
#include "sha256.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PRT_CACHE_SCHEMA_VERSION 3        /* the schema this program reads and writes (3: a
                                             bake stores occlusion coefficients) */
#define PRT_CACHE_KEY_SIZE 32             /* bytes in an artifact key (a SHA-256) */
#define PRT_CACHE_KIND_MAX 63             /* longest kind string, bytes */
#define PRT_CACHE_MAX_CHUNKS (1u << 28)   /* most chunks an artifact may have */
#define PRT_CACHE_BUSY_TIMEOUT_MS 30000   /* how long a call waits for another process's lock */

/* ---------------------------------------------------------------------------------------
 * Key builder: a SHA-256 over a canonical encoding of typed fields (docs/cache.md). Each
 * field is a one-byte tag and its value in little-endian order, lengths included, so two
 * different sequences of fields never encode to the same bytes. The builder starts with the
 * field str("prtfarm cache key v1"). Plain data: copy it to fork a key in progress. */
typedef struct prt_cache_key {
    prt_sha256_t sha; /* the running hash of the encoded fields */
} prt_cache_key_t;

/* Starts a key. This function can't fail. */
void prt_cache_key_init(prt_cache_key_t *key);

/* Adds a byte string: tag 'B', u64 length, the bytes (data may be NULL when len is 0).
 * This function can't fail. */
void prt_cache_key_add_bytes(prt_cache_key_t *key, const void *data, size_t len);

/* Adds an unsigned integer: tag 'U', 8 bytes little-endian. This function can't fail. */
void prt_cache_key_add_u64(prt_cache_key_t *key, uint64_t value);

/* Adds a double: tag 'F', its IEEE-754 bits as 8 bytes little-endian, with -0 written as +0
 * and every NaN as 0x7ff8000000000000. This function can't fail. */
void prt_cache_key_add_f64(prt_cache_key_t *key, double value);

/* Adds a text: tag 'S', u64 length, the bytes without the NUL (NULL adds ""). This function
 * can't fail. */
void prt_cache_key_add_str(prt_cache_key_t *key, const char *text);

/* Finishes the key: its 32 bytes into out and, if hex is not NULL, its 64 lowercase hex
 * digits and a NUL into hex. key is unusable until the next init. This function can't
 * fail. */
void prt_cache_key_final(prt_cache_key_t *key, uint8_t out[PRT_CACHE_KEY_SIZE], char hex[65]);

/* ---------------------------------------------------------------------------------------
 * The cache. */
typedef struct prt_cache prt_cache_t;

/* Flags of prt_cache_open. 0 opens an existing cache for reading and writing. */
#define PRT_CACHE_CREATE 1u   /* create the file (and the schema) when missing or empty */
#define PRT_CACHE_READONLY 2u /* open an existing cache for reading only (no CREATE with it) */
#define PRT_CACHE_SET_ASIDE 4u /* with CREATE: a file that is not a sound cache is renamed
                                  (prt_cache_set_aside) and a new one made; prt_cache_notice */

/* Opens the cache at path (flags: 0, CREATE, READONLY or CREATE | SET_ASIDE); with
 * PRT_CACHE_CREATE a missing file, or an SQLite database with no table at all, gets the schema. Returns PRT_OK and *out,
 * or leaves *out NULL, fills err (may be NULL) and creates no file without CREATE: PRT_ERR_ARG
 * for a NULL or empty path or CREATE with READONLY; PRT_ERR_CACHE naming the file for one that
 * cannot be opened, is not a prtfarm cache or has another schema version (docs/cache.md,
 * "Opening", has the messages). */
prt_rc_t prt_cache_open(const char *path, unsigned flags, prt_cache_t **out, prt_err_t *err);

/* What open (with PRT_CACHE_SET_ASIDE) or prt_cache_heal set aside and why, one line ("" when
 * nothing). Never NULL. This function can't fail. */
const char *prt_cache_notice(const prt_cache_t *self);

/* Renames the file at path to PATH.corrupt-N (the first N free), its -wal and -shm beside it,
 * and the new name into moved (cap bytes, may be NULL). PRT_OK or PRT_ERR_CACHE. */
prt_rc_t prt_cache_set_aside(const char *path, char *moved, size_t cap, prt_err_t *err);

/* Whether a call on self failed because SQLite found a page of the file malformed (a damaged
 * B-tree or overflow page, not a chunk's checksum): the file should be set aside with
 * prt_cache_heal. This function can't fail. */
bool prt_cache_malformed(const prt_cache_t *self);

/* Sets self's file aside (prt_cache_set_aside), starts a new cache at its path and copies in
 * every artifact and every chunk the old file still reads sound (length and CRC-32C); the
 * rest is left to be computed again. self is then the new cache and prt_cache_notice says
 * what was done. *kept: chunks copied, *lost: rows that did not read (each may be NULL).
 * PRT_OK, PRT_ERR_ARG (read-only) or PRT_ERR_CACHE (self then good only for close). */
prt_rc_t prt_cache_heal(prt_cache_t *self, uint64_t *kept, uint64_t *lost);

/* Closes the cache (finalizes its statements, checkpoints the WAL when it is the last
 * connection) and sets *self_p to NULL. Safe on NULL and twice. This function can't fail. */
void prt_cache_close(prt_cache_t **self_p);

/* The message of the last failed call on self ("" after a success). Never NULL; valid until
 * the next call on self. This function can't fail. */
const char *prt_cache_errmsg(const prt_cache_t *self);

/* ---------------------------------------------------------------------------------------
 * Artifacts. */

/* What the cache knows of one artifact. The strings belong to the cache: valid until the
 * next call on it (in prt_cache_list, until the callback returns). */
typedef struct prt_cache_artifact {
    uint8_t key[PRT_CACHE_KEY_SIZE]; /* the artifact's key */
    char key_hex[65];                /* the key as 64 lowercase hex digits */
    const char *kind;                /* what it is: "occlusion", "transfer", "image", ... */
    const char *settings;            /* human-readable settings it was made with, for `cache ls` */
    uint64_t chunk_count;            /* how many chunks make it complete */
    uint64_t chunks_present;         /* how many chunk rows exist (unverified) */
    uint64_t bytes;                  /* sum of the present chunks' recorded lengths */
    int64_t created;                 /* when it was first put, Unix time in seconds (UTC) */
} prt_cache_artifact_t;

/* Declares the artifact key, creating its row if new: kind is 1..PRT_CACHE_KIND_MAX bytes of
 * printable ASCII, settings any text (NULL for ""), chunk_count 1..PRT_CACHE_MAX_CHUNKS;
 * *created (may be NULL) tells whether a row was made. The same kind and chunk_count again is
 * a no-op (the first settings and created time are kept); another kind or chunk count is
 * PRT_ERR_CACHE naming both (the caller's key misses a setting). Returns PRT_OK, PRT_ERR_ARG
 * (bad argument, read-only cache) or PRT_ERR_CACHE. */
prt_rc_t prt_cache_artifact_put(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                const char *kind, const char *settings, uint64_t chunk_count,
                                bool *created);

/* Looks up key. On success returns PRT_OK and sets *found; when found, *info is filled (its
 * strings valid until the next call on self). Returns PRT_ERR_CACHE on a database failure or
 * a corrupt artifact row. */
prt_rc_t prt_cache_artifact_get(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                prt_cache_artifact_t *info, bool *found);

/* Deletes artifact key and all its chunks in one transaction; *found tells whether it was
 * there. The file keeps its size: SQLite reuses the pages for later puts. Returns PRT_OK,
 * PRT_ERR_ARG (read-only cache) or PRT_ERR_CACHE. */
prt_rc_t prt_cache_artifact_delete(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                   bool *found);

/* Called by prt_cache_list for each artifact; a return other than 0 stops the listing. */
typedef int (prt_cache_list_fn)(void *ctx, const prt_cache_artifact_t *info);

/* Calls fn for every artifact, ordered by kind, then creation time, then key. Returns
 * PRT_OK (also when fn stopped it early) or PRT_ERR_CACHE. */
prt_rc_t prt_cache_list(prt_cache_t *self, prt_cache_list_fn *fn, void *ctx);

/* ---------------------------------------------------------------------------------------
 * Chunks. */

/* One chunk to store with prt_cache_put_batch. */
typedef struct prt_cache_chunk {
    uint64_t index;   /* chunk number, < the artifact's chunk_count */
    const void *data; /* its bytes (may be NULL when length is 0) */
    size_t length;    /* how many bytes */
} prt_cache_chunk_t;

/* Chunks of one artifact, one entry of a prt_cache_put_batch. */
typedef struct prt_cache_batch {
    const uint8_t *key;              /* the artifact's key (PRT_CACHE_KEY_SIZE bytes) */
    const prt_cache_chunk_t *chunks; /* its chunks */
    size_t count;                    /* how many */
} prt_cache_batch_t;

/* Stores the chunks of several artifacts (declared with prt_cache_artifact_put), each with its
 * CRC-32C and length, in one transaction: all or none (the first error rolls back and is
 * returned). First put wins: the same bytes again are a no-op, other bytes PRT_ERR_CACHE
 * ("chunk N of artifact K differs from the stored one"); a corrupt stored chunk is replaced.
 * *stored_count (may be NULL): chunks written, 0 after an error. PRT_ERR_ARG: unknown key,
 * index >= chunk_count, read-only cache; PRT_ERR_CACHE: the database failed. */
prt_rc_t prt_cache_put_batch(prt_cache_t *self, const prt_cache_batch_t *batches, size_t count,
                             size_t *stored_count);

/* The state of a chunk as a read found it. */
typedef enum prt_cache_chunk_state {
    PRT_CACHE_CHUNK_OK = 0,      /* present and its checksum and length verified */
    PRT_CACHE_CHUNK_MISSING = 1, /* no such row (or no such artifact) */
    PRT_CACHE_CHUNK_CORRUPT = 2, /* a row whose bytes fail their checksum or length */
    PRT_CACHE_CHUNK_ERROR = 3    /* the database failed: the state is unknown */
} prt_cache_chunk_state_t;

/* Reads chunk index of artifact key and verifies it. On success returns PRT_OK, *data a
 * malloc'd copy of its bytes (free it; never NULL, even for 0 bytes) and *length. Otherwise
 * returns PRT_ERR_CACHE with a message (missing, corrupt, or the database's failure) or
 * PRT_ERR_NOMEM, and *data NULL, *length 0. If state is not NULL it tells which. */
prt_rc_t prt_cache_get(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index,
                       void **data, size_t *length, prt_cache_chunk_state_t *state);

/* Reads the whole of artifact key into dst (total bytes): chunk i holds chunk_size bytes (the
 * last one the rest of total) at dst + i * chunk_size; the artifact's chunk_count must be
 * ceil(total / chunk_size). Each chunk is verified in dst. Returns PRT_OK, or PRT_ERR_CACHE
 * (the artifact or a chunk missing, a chunk of another length or failing its checksum: the
 * message names it; dst is then partly written), or PRT_ERR_ARG (chunk_size 0). */
prt_rc_t prt_cache_read_all(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE], void *dst,
                            size_t chunk_size, size_t total);

/* Which chunks of artifact key are present, for a resume. On success returns PRT_OK,
 * *present a malloc'd array of the artifact's chunk_count bytes (1: present, 0: not; free
 * it) and *present_count the number of 1s. With verify, every present chunk is read and
 * checked, and a corrupt one counts as absent (and is deleted when the cache is writable);
 * without, a row counts as present (cheap: no chunk data is read). Returns PRT_ERR_ARG for an
 * unknown key, PRT_ERR_CACHE or PRT_ERR_NOMEM, with *present NULL and *present_count 0. */
prt_rc_t prt_cache_present(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE], bool verify,
                           uint8_t **present, uint64_t *present_count);

/* Called by prt_cache_verify and prt_cache_present_checked for each bad chunk, with a
 * one-line reason. */
typedef void (prt_cache_bad_fn)(void *ctx, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index,
                                const char *reason);

/* prt_cache_present with verify, bad (may be NULL) called for each corrupt chunk before it is
 * deleted (a writable cache): the reuse check of a bake. */
prt_rc_t prt_cache_present_checked(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                   prt_cache_bad_fn *bad, void *ctx, uint8_t **present,
                                   uint64_t *present_count);

/* Deletes chunks indices[0..count-1] of artifact key (absent ones are no error), in one
 * transaction: a result found wrong is computed again. Returns PRT_OK, PRT_ERR_ARG (unknown
 * key, read-only cache) or PRT_ERR_CACHE, with the message in the cache's errmsg. */
prt_rc_t prt_cache_delete_chunks(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                 const uint64_t *indices, size_t count);

/* Sets *complete to whether every chunk of artifact key has a row (unverified; false for an
 * unknown key). Returns PRT_OK or PRT_ERR_CACHE. */
prt_rc_t prt_cache_complete(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                            bool *complete);

/* Called by prt_cache_foreach with each chunk's verified bytes (valid during the call); a
 * return other than PRT_OK stops the walk and is returned by prt_cache_foreach. */
typedef prt_rc_t (prt_cache_chunk_fn)(void *ctx, uint64_t index, const void *data,
                                      size_t length);

/* Calls fn for each present chunk of artifact key in index order, after verifying it. A
 * corrupt chunk stops the walk with PRT_ERR_CACHE naming it (fn has seen the chunks
 * before it). Missing chunks are skipped: check prt_cache_complete first when they matter.
 * Returns PRT_OK, fn's code, PRT_ERR_ARG (unknown key) or PRT_ERR_CACHE. */
prt_rc_t prt_cache_foreach(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                           prt_cache_chunk_fn *fn, void *ctx);

/* As prt_cache_read_all, but one chunk at a time: each into buf (chunk_size bytes, reused),
 * verified, then fn(ctx, index, buf, length) in index order; fn's code other than PRT_OK
 * stops the walk and is returned. For artifacts used as they are read, without holding them
 * whole (the light of a render from hundreds of megabytes of transfer matrices). */
prt_rc_t prt_cache_read_each(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE], void *buf,
                             size_t chunk_size, size_t total, prt_cache_chunk_fn *fn, void *ctx);

/* The SHA-256 of artifact key's chunks' bytes concatenated in index order, nothing else: so
 * an artifact cut into contiguous chunks of another size has the same digest. Requires every
 * chunk present and valid: returns PRT_ERR_CACHE for an incomplete artifact ("12 of 74 chunks
 * missing") or a corrupt chunk, PRT_ERR_ARG for an unknown key. hex (may be NULL) gets the 64
 * hex digits. */
prt_rc_t prt_cache_digest(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                          uint8_t digest[PRT_SHA256_DIGEST_SIZE], char hex[65]);

/* What prt_cache_verify found. */
typedef struct prt_cache_verify_report {
    uint64_t artifacts; /* artifacts examined */
    uint64_t good;      /* chunks whose checksum and length verified */
    uint64_t bad;       /* corrupt chunks (and rows with an index out of range) */
    uint64_t missing;   /* chunks not present (chunk_count minus present rows) */
    uint64_t deleted;   /* bad chunks deleted (with PRT_CACHE_VERIFY_DELETE) */
    uint64_t bytes;     /* bytes of the good chunks */
} prt_cache_verify_report_t;

#define PRT_CACHE_VERIFY_DELETE 1u /* prt_cache_verify flag: delete the bad chunks found */

/* Reads and checks every chunk of artifact key, or of every artifact when key is NULL, and
 * fills *report. bad (may be NULL) is called for each bad chunk. With PRT_CACHE_VERIFY_DELETE
 * the bad chunks are deleted afterwards (PRT_ERR_ARG on a read-only cache). Finding bad
 * chunks is not a failure: returns PRT_OK and counts them; PRT_ERR_ARG for an unknown key,
 * PRT_ERR_CACHE on a database failure (the report is then partial). */
prt_rc_t prt_cache_verify(prt_cache_t *self, const uint8_t *key, unsigned flags,
                          prt_cache_bad_fn *bad, void *ctx, prt_cache_verify_report_t *report);

#ifdef __cplusplus
}
#endif

#endif
