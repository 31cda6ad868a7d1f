/* mesh_store.h: meshes kept in the cache as loaded, so that every command after the first
 * reads its mesh back instead of parsing the file. The file's content decides the key (found
 * through its stat identity, as git's index does); a stored mesh is checked as it is read, and
 * any doubt means parsing the file. docs/cache.md (Meshes) has the keys, layout and checks. */
#ifndef PRT_MESH_STORE_H
#define PRT_MESH_STORE_H

#include "cache.h"
#include "mesh.h"

/* Where a loaded mesh came from. */
typedef enum mesh_source {
    MESH_PARSED = 0,    /* parsed from the file (and stored, when the cache allowed it) */
    MESH_FROM_CACHE = 1 /* read back from the cache */
} mesh_source_t;

#define MESH_STORE_MIN_BYTES (8u << 20) /* smaller files are parsed, never stored (the
                                           commands' threshold; docs/cache.md) */

/* Loads mesh_path as prt_mesh_load does (same mesh, codes and messages), from the cache at
 * cache_path when it holds the mesh, else parsing it and storing it there; files of fewer
 * than min_bytes are only parsed. A missing, read-only or unopenable cache (or NULL
 * cache_path) means parsing only; a stored mesh that fails its checks is parsed again, said
 * in one line on stderr. *source may be NULL. */
prt_rc_t mesh_store_load(const char *cache_path, const char *mesh_path, uint64_t min_bytes,
                         const prt_mesh_load_opts_t *opts, prt_mesh_t **out,
                         mesh_source_t *source, prt_err_t *err);

/* The key of the mesh of a file whose bytes hash to content (SHA-256), loaded by its
 * extension ext (lower case) with opts (NULL: defaults). This function can't fail. */
void mesh_store_key(const uint8_t content[32], const char *ext, const prt_mesh_load_opts_t *opts,
                    uint8_t key[PRT_CACHE_KEY_SIZE]);

/* Reads the mesh stored under key: PRT_OK and *out, or *out NULL and *found false (no such
 * artifact, PRT_OK) or an error: PRT_ERR_CACHE (a chunk missing or damaged, rows that do not
 * agree), PRT_ERR_FORMAT / PRT_ERR_NUMERIC (the checks), PRT_ERR_NOMEM. The arrays may hold at
 * most max_bytes (a bound on what the cache's files can hold). name starts the messages. */
prt_rc_t mesh_store_get(prt_cache_t *cache, const uint8_t key[PRT_CACHE_KEY_SIZE],
                        const char *name, uint64_t max_bytes, prt_mesh_t **out, bool *found,
                        prt_err_t *err);

/* Stores mesh under key (settings names it in `cache ls`), all or nothing. PRT_OK, PRT_ERR_ARG
 * (read-only cache), PRT_ERR_CACHE or PRT_ERR_NOMEM. */
prt_rc_t mesh_store_put(prt_cache_t *cache, const uint8_t key[PRT_CACHE_KEY_SIZE],
                        const char *settings, const prt_mesh_t *mesh, prt_err_t *err);

#endif
