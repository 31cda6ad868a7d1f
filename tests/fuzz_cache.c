/* fuzz_cache.c: libFuzzer target for the cache reader. Each input is written to the private
 * folder as input.db and opened read-only (prt_cache_open); when it opens, every artifact is
 * listed, looked up, walked, checked chunk by chunk, digested, and the whole file verified;
 * an artifact of kind "mesh" is also read as the commands read a stored mesh (mesh_store.h).
 * Whatever the bytes, each call returns a result or an error with a message, never a crash,
 * leak or hang. SQLite itself is not instrumented. Built and run by tests/fuzz.cmake. */
#include "cache.h"
#include "fuzz_util.h"
#include "mesh_store.h"

#include <sqlite3.h>

#include <stdlib.h>
#include <string.h>

#define MAX_ARTIFACTS 16       /* artifacts examined in one input */
#define MAX_PRESENT (1u << 16) /* largest chunk count read through prt_cache_present */

typedef struct listing {
    size_t count;                                       /* artifacts seen */
    uint8_t key[MAX_ARTIFACTS][PRT_CACHE_KEY_SIZE];     /* their keys */
    uint64_t chunk_count[MAX_ARTIFACTS];                /* their chunk counts */
    bool mesh[MAX_ARTIFACTS];                           /* of kind "mesh" */
} listing_t;

static int on_artifact(void *ctx, const prt_cache_artifact_t *info)
{
    listing_t *l = ctx;
    fuzz_check(info->kind && info->settings, "a listed artifact has its strings");
    memcpy(l->key[l->count], info->key, PRT_CACHE_KEY_SIZE);
    l->chunk_count[l->count] = info->chunk_count;
    l->mesh[l->count] = strcmp(info->kind, "mesh") == 0;
    return ++l->count == MAX_ARTIFACTS;
}

static prt_rc_t on_chunk(void *ctx, uint64_t index, const void *data, size_t length)
{
    (void)index;
    volatile uint8_t sum = 0; /* every byte is readable (ASan checks the reads) */
    for (size_t i = 0; i < length; i++) sum += ((const uint8_t *)data)[i];
    (void)sum;
    (*(uint64_t *)ctx)++;
    return PRT_OK;
}

static void on_bad(void *ctx, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index,
                   const char *reason)
{
    (void)ctx, (void)key, (void)index;
    fuzz_check(reason && reason[0], "a bad chunk has a reason");
}

/* A failed call has a message. */
static void check_rc(prt_cache_t *c, prt_rc_t rc)
{
    fuzz_check(rc == PRT_OK || prt_cache_errmsg(c)[0], "a failed cache call has a message");
}

static void read_chunks(prt_cache_t *c, const uint8_t *key, uint64_t chunk_count)
{
    uint64_t idx[3] = {0, 1, chunk_count ? chunk_count - 1 : 0};
    for (int i = 0; i < 3; i++) {
        void *data = NULL;
        size_t length = 0;
        prt_cache_chunk_state_t state;
        prt_rc_t rc = prt_cache_get(c, key, idx[i], &data, &length, &state);
        fuzz_check(rc == PRT_OK ? data != NULL && state == PRT_CACHE_CHUNK_OK
                                : data == NULL && length == 0 && state != PRT_CACHE_CHUNK_OK,
                   "a chunk read gives bytes or nothing");
        free(data);
    }
}

/* Reads artifact key every way. Its chunk count is the one of the row a lookup finds (a
 * damaged file may list two rows under one key), else the listed one. */
static void examine(prt_cache_t *c, const uint8_t *key, uint64_t listed_count)
{
    prt_cache_artifact_t info;
    bool found = false, complete = false;
    prt_rc_t got = prt_cache_artifact_get(c, key, &info, &found);
    check_rc(c, got);
    uint64_t chunk_count = got == PRT_OK && found ? info.chunk_count : listed_count;
    check_rc(c, prt_cache_complete(c, key, &complete));
    uint64_t seen = 0;
    check_rc(c, prt_cache_foreach(c, key, on_chunk, &seen));
    read_chunks(c, key, chunk_count);
    if (chunk_count <= MAX_PRESENT) {
        uint8_t *present = NULL;
        uint64_t present_count = 0;
        prt_rc_t rc = prt_cache_present_checked(c, key, on_bad, NULL, &present, &present_count);
        fuzz_check(rc == PRT_OK ? present != NULL && present_count <= chunk_count
                                : present == NULL && present_count == 0,
                   "a presence check gives its array or nothing");
        free(present);
    }
    uint8_t digest[PRT_SHA256_DIGEST_SIZE];
    check_rc(c, prt_cache_digest(c, key, digest, NULL));
}

/* Reads a stored mesh: a sound mesh, nothing (not found), or an error with a message, never
 * a mesh with an error. The arrays are bounded by the input's size, as the commands bound
 * them by the cache file's. */
static void read_mesh(prt_cache_t *c, const uint8_t *key, size_t size)
{
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    bool found = false;
    prt_rc_t rc = mesh_store_get(c, key, "input", size, &m, &found, &err);
    if (rc == PRT_OK && found) {
        fuzz_check(m && m->triangle_count > 0, "a stored mesh has triangles");
        for (size_t i = 0; i < 3 * m->triangle_count; i++)
            fuzz_check(m->triangles[i] < m->vertex_count, "a stored index is in range");
    } else {
        fuzz_check(!m && (rc == PRT_OK ? !found : err.msg[0] != '\0'),
                   "a stored mesh that does not read gives a message and no mesh");
    }
    prt_mesh_destroy(&m);
}

/* No lookaside and no bulk page-cache block: SQLite then allocates each object with malloc,
 * so ASan sees every block, and an input costs a few small allocations instead of a large
 * fresh mapping (several times the executions a second). */
int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc, (void)argv;
    if (sqlite3_config(SQLITE_CONFIG_LOOKASIDE, 0, 0) != SQLITE_OK ||
        sqlite3_config(SQLITE_CONFIG_PAGECACHE, (void *)NULL, 0, 0) != SQLITE_OK ||
        sqlite3_vfs_register(sqlite3_vfs_find("unix-none"), 1) != SQLITE_OK)
        fuzz_check(false, "sqlite3_config before the first use");
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char path[512];
    strcpy(path, fuzz_write("input.db", data, size));
    prt_cache_t *c = NULL;
    prt_err_t err = {0};
    prt_rc_t rc = prt_cache_open(path, PRT_CACHE_READONLY, &c, &err);
    fuzz_check(rc == PRT_OK ? c != NULL : c == NULL && fuzz_msg_names(err.msg, path),
               "an open gives a cache or an error naming the file");
    if (c) {
        listing_t l = {0};
        check_rc(c, prt_cache_list(c, on_artifact, &l));
        for (size_t i = 0; i < l.count; i++) {
            examine(c, l.key[i], l.chunk_count[i]);
            if (l.mesh[i]) read_mesh(c, l.key[i], size);
        }
        prt_cache_verify_report_t report;
        check_rc(c, prt_cache_verify(c, NULL, 0, on_bad, NULL, &report));
        prt_cache_close(&c);
        prt_cache_close(&c);
    }
    static const char *const files[] = {"input.db", "input.db-wal", "input.db-shm",
                                        "input.db-journal"};
    for (size_t i = 0; i < sizeof files / sizeof *files; i++) fuzz_remove(files[i]);
    return 0;
}
