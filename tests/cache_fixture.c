/* cache_fixture.c: puts of one artifact and deletions in the file, for the cache tests. */
#include "cache_fixture.h"

#include "testutil.h"

#include <sqlite3.h>

prt_rc_t cf_put(prt_cache_t *c, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index,
                const void *data, size_t length, bool *stored)
{
    prt_cache_chunk_t one = {index, data, length};
    size_t n = 0;
    prt_rc_t rc = cf_put_many(c, key, &one, 1, &n);
    if (stored) *stored = n == 1;
    return rc;
}

prt_rc_t cf_put_many(prt_cache_t *c, const uint8_t key[PRT_CACHE_KEY_SIZE],
                     const prt_cache_chunk_t *chunks, size_t count, size_t *stored_count)
{
    prt_cache_batch_t one = {key, chunks, count};
    return prt_cache_put_batch(c, &one, 1, stored_count);
}

/* Runs each statement of sql (NULL-terminated) with ?1 the key and ?2 index, in one
 * transaction on a connection of its own to path. */
static void run_keyed(const char *path, const char *const *sql,
                      const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index)
{
    sqlite3 *db = NULL;
    if (sqlite3_open_v2(path, &db, SQLITE_OPEN_READWRITE, NULL) != SQLITE_OK)
        fail_msg("%s: %s", path, sqlite3_errmsg(db));
    sqlite3_busy_timeout(db, PRT_CACHE_BUSY_TIMEOUT_MS);
    if (sqlite3_exec(db, "BEGIN IMMEDIATE", NULL, NULL, NULL) != SQLITE_OK)
        fail_msg("%s: BEGIN: %s", path, sqlite3_errmsg(db));
    for (size_t i = 0; sql[i]; i++) {
        sqlite3_stmt *s = NULL;
        if (sqlite3_prepare_v2(db, sql[i], -1, &s, NULL) != SQLITE_OK)
            fail_msg("%s: %s: %s", path, sql[i], sqlite3_errmsg(db));
        sqlite3_bind_blob(s, 1, key, PRT_CACHE_KEY_SIZE, SQLITE_STATIC);
        if (sqlite3_bind_parameter_count(s) > 1) sqlite3_bind_int64(s, 2, (sqlite3_int64)index);
        if (sqlite3_step(s) != SQLITE_DONE) fail_msg("%s: %s: %s", path, sql[i], sqlite3_errmsg(db));
        sqlite3_finalize(s);
    }
    if (sqlite3_exec(db, "COMMIT", NULL, NULL, NULL) != SQLITE_OK)
        fail_msg("%s: COMMIT: %s", path, sqlite3_errmsg(db));
    sqlite3_close(db);
}

void cf_delete_chunk(const char *path, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index)
{
    static const char *const sql[] = {
        "DELETE FROM chunk WHERE artifact = (SELECT id FROM artifact WHERE key = ?1) AND "
        "idx = ?2",
        NULL};
    run_keyed(path, sql, key, index);
}

void cf_delete_artifact(const char *path, const uint8_t key[PRT_CACHE_KEY_SIZE])
{
    static const char *const sql[] = {
        "DELETE FROM chunk WHERE artifact = (SELECT id FROM artifact WHERE key = ?1)",
        "DELETE FROM artifact WHERE key = ?1", NULL};
    run_keyed(path, sql, key, 0);
}
