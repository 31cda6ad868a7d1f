/* test_cache.c: the SQLite result store on real files in a temporary directory: round trips,
 * resume after reopening, first-put-wins, corruption made with the sqlite3 C API, digests,
 * refusal of foreign files and newer schemas, and the key builder's fixed vectors. */
#include "testutil.h"

#include "cache.h"
#include "cache_fixture.h"

#include <sqlite3.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* The temporary directories made by the tests, removed at the end. */
static char made_dirs[64][256];
static size_t made_count;

/* A fresh private temporary directory, removed by the group teardown. */
static const char *tmpdir(void)
{
    const char *d = tu_tmpdir();
    if (made_count < 64) snprintf(made_dirs[made_count++], sizeof made_dirs[0], "%s", d);
    return d;
}

static int remove_dirs(void **state)
{
    (void)state;
    for (size_t i = 0; i < made_count; i++) {
        char cmd[320];
        snprintf(cmd, sizeof cmd, "rm -rf '%.255s'", made_dirs[i]);
        tu_run(cmd, NULL, 0);
    }
    return 0;
}

/* A fresh cache file name in a new temporary directory. */
static const char *new_path(const char *name)
{
    static char buf[512];
    snprintf(buf, sizeof buf, "%s/%s", tmpdir(), name);
    return buf;
}

static prt_cache_t *open_ok(const char *path, unsigned flags)
{
    prt_cache_t *c = NULL;
    prt_err_t err = {0};
    prt_rc_t rc = prt_cache_open(path, flags, &c, &err);
    if (rc != PRT_OK) fail_msg("open %s: %s", path, err.msg);
    assert_non_null(c);
    return c;
}

static void make_key(const char *name, uint8_t key[PRT_CACHE_KEY_SIZE])
{
    prt_cache_key_t k;
    prt_cache_key_init(&k);
    prt_cache_key_add_str(&k, name);
    prt_cache_key_final(&k, key, NULL);
}

/* Deterministic content of chunk i of a test artifact: (i + 1) * 37 bytes. */
static size_t chunk_bytes(uint64_t i, uint8_t *buf)
{
    size_t n = (size_t)(i + 1) * 37;
    for (size_t j = 0; j < n; j++) buf[j] = (uint8_t)(i * 131 + j * 7 + 3);
    return n;
}

static void put_chunk(prt_cache_t *c, const uint8_t *key, uint64_t i)
{
    uint8_t buf[4096];
    size_t n = chunk_bytes(i, buf);
    bool stored = false;
    if (cf_put(c, key, i, buf, n, &stored) != PRT_OK)
        fail_msg("put %llu: %s", (unsigned long long)i, prt_cache_errmsg(c));
    assert_true(stored);
}

/* Runs sql on the file through a connection of its own. */
static void raw_exec(const char *path, const char *sql)
{
    sqlite3 *db = NULL;
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    char *msg = NULL;
    if (sqlite3_exec(db, sql, NULL, NULL, &msg) != SQLITE_OK) fail_msg("%s: %s", sql, msg);
    sqlite3_close(db);
}

/* Replaces the data of chunk idx (of every artifact) by the given blob (NULL: SQL NULL). */
static void raw_set_data(const char *path, int64_t idx, const void *data, int len)
{
    sqlite3 *db = NULL;
    sqlite3_stmt *s = NULL;
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, "UPDATE chunk SET data = ?1 WHERE idx = ?2", -1, &s,
                                        NULL), SQLITE_OK);
    if (data) sqlite3_bind_blob(s, 1, data, len, SQLITE_TRANSIENT);
    else sqlite3_bind_null(s, 1);
    sqlite3_bind_int64(s, 2, idx);
    assert_int_equal(sqlite3_step(s), SQLITE_DONE);
    assert_int_equal(sqlite3_changes(db), 1);
    sqlite3_finalize(s);
    sqlite3_close(db);
}

static void assert_contains(const char *text, const char *part)
{
    if (!strstr(text, part)) fail_msg("'%s' does not contain '%s'", text, part);
}

/* ---------------------------------------------------------------------------------------- */

static void test_key_vectors(void **state)
{
    (void)state;
    prt_cache_key_t k;
    uint8_t key[32];
    char hex[65];

    /* Only the leading field str("prtfarm cache key v1"): computed independently. */
    prt_cache_key_init(&k);
    prt_cache_key_final(&k, key, hex);
    assert_string_equal(hex, "5166543840683a43fbfab5a4375396f00fae1933f40e4ed19cb974d96606d97e");

    /* str, u64, f64 (1e-4 and -0), bytes, empty str: the documented encoding. */
    prt_cache_key_init(&k);
    prt_cache_key_add_str(&k, "occlusion");
    prt_cache_key_add_u64(&k, 37706);
    prt_cache_key_add_f64(&k, 1e-4);
    prt_cache_key_add_f64(&k, -0.0);
    prt_cache_key_add_bytes(&k, (const uint8_t[]){1, 2, 3}, 3);
    prt_cache_key_add_str(&k, NULL);
    prt_cache_key_final(&k, key, hex);
    assert_string_equal(hex, "9d775ed2bd96d00ed150c66cbbf840be7bf7ea004a6cb7fe13663462e715fd8f");

    /* The same bytes through prt_sha256, spelled out. */
    static const uint8_t enc[] = {
        'S', 20, 0, 0, 0, 0, 0, 0, 0, 'p', 'r', 't', 'f', 'a', 'r', 'm', ' ', 'c', 'a', 'c',
        'h', 'e', ' ', 'k', 'e', 'y', ' ', 'v', '1', 'U', 7, 0, 0, 0, 0, 0, 0, 0};
    uint8_t want[32];
    prt_sha256(enc, sizeof enc, want);
    prt_cache_key_init(&k);
    prt_cache_key_add_u64(&k, 7);
    prt_cache_key_final(&k, key, NULL);
    assert_memory_equal(key, want, 32);
}

/* Builds a key from a fixed sequence of fields, with field `change` altered (-1: none). */
static void variant_key(int change, uint8_t key[32])
{
    prt_cache_key_t k;
    prt_cache_key_init(&k);
    prt_cache_key_add_str(&k, change == 0 ? "transfer" : "occlusion");
    prt_cache_key_add_u64(&k, change == 1 ? 1001 : 1000);
    prt_cache_key_add_f64(&k, change == 2 ? nextafter(1e-4, 1) : 1e-4);
    uint8_t hash[32] = {0};
    if (change == 3) hash[31] = 1;
    prt_cache_key_add_bytes(&k, hash, change == 4 ? 31 : 32);
    if (change == 5) prt_cache_key_add_u64(&k, 0);
    if (change == 6) { /* the same text split differently */
        prt_cache_key_add_str(&k, "emb");
        prt_cache_key_add_str(&k, "ree");
    } else if (change == 7) { /* the same bytes as bytes, not text */
        prt_cache_key_add_bytes(&k, "embree", 6);
    } else {
        prt_cache_key_add_str(&k, "embree");
    }
    prt_cache_key_final(&k, key, NULL);
}

static void test_key_changes(void **state)
{
    (void)state;
    uint8_t keys[9][32];
    for (int i = -1; i < 8; i++) variant_key(i, keys[i + 1]);
    for (int i = 0; i < 9; i++)
        for (int j = i + 1; j < 9; j++)
            if (memcmp(keys[i], keys[j], 32) == 0) fail_msg("variants %d and %d collide", i - 1, j - 1);

    /* Canonical doubles: -0 is +0, every NaN is one NaN. */
    uint8_t a[32], b[32];
    prt_cache_key_t k;
    prt_cache_key_init(&k);
    prt_cache_key_add_f64(&k, 0.0);
    prt_cache_key_final(&k, a, NULL);
    prt_cache_key_init(&k);
    prt_cache_key_add_f64(&k, -0.0);
    prt_cache_key_final(&k, b, NULL);
    assert_memory_equal(a, b, 32);
    prt_cache_key_init(&k);
    prt_cache_key_add_f64(&k, NAN);
    prt_cache_key_final(&k, a, NULL);
    prt_cache_key_init(&k);
    prt_cache_key_add_f64(&k, -NAN);
    prt_cache_key_final(&k, b, NULL);
    assert_memory_equal(a, b, 32);
}

static void test_round_trip(void **state)
{
    (void)state;
    const char *path = new_path("rt.db");
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    uint8_t key[32];
    make_key("round trip", key);
    bool created = false;
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "order=7 dirs=1000", 5, &created),
                     PRT_OK);
    assert_true(created);
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "another text", 5, &created),
                     PRT_OK);
    assert_false(created);
    for (uint64_t i = 0; i < 4; i++) put_chunk(c, key, i);
    bool stored = false;
    assert_int_equal(cf_put(c, key, 4, NULL, 0, &stored), PRT_OK); /* empty chunk */
    assert_true(stored);

    uint8_t want[4096];
    for (uint64_t i = 0; i < 4; i++) {
        void *data = NULL;
        size_t n = 0;
        prt_cache_chunk_state_t st = PRT_CACHE_CHUNK_ERROR;
        assert_int_equal(prt_cache_get(c, key, i, &data, &n, &st), PRT_OK);
        assert_int_equal(st, PRT_CACHE_CHUNK_OK);
        assert_int_equal(n, chunk_bytes(i, want));
        assert_memory_equal(data, want, n);
        free(data);
    }
    void *data = NULL;
    size_t n = 99;
    assert_int_equal(prt_cache_get(c, key, 4, &data, &n, NULL), PRT_OK);
    assert_non_null(data);
    assert_int_equal(n, 0);
    free(data);

    prt_cache_artifact_t info;
    bool found = false;
    assert_int_equal(prt_cache_artifact_get(c, key, &info, &found), PRT_OK);
    assert_true(found);
    assert_string_equal(info.kind, "occlusion");
    assert_string_equal(info.settings, "order=7 dirs=1000"); /* the first text is kept */
    assert_int_equal(info.chunk_count, 5);
    assert_int_equal(info.chunks_present, 5);
    assert_int_equal(info.bytes, 37 * (1 + 2 + 3 + 4));
    assert_true(info.created > 1600000000);
    assert_memory_equal(info.key, key, 32);
    char hex[65];
    prt_sha256_hex(key, hex);
    assert_string_equal(info.key_hex, hex);

    uint8_t other[32];
    make_key("absent", other);
    assert_int_equal(prt_cache_artifact_get(c, other, &info, &found), PRT_OK);
    assert_false(found);
    prt_cache_close(&c);
    assert_null(c);
    prt_cache_close(&c);
}

static void test_arguments(void **state)
{
    (void)state;
    const char *path = new_path("args.db");
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    uint8_t key[32], other[32];
    make_key("a", key);
    make_key("b", other);
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "", 3, NULL), PRT_OK);
    /* Same key, another chunk count or kind: the key misses a setting. */
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "", 4, NULL), PRT_ERR_CACHE);
    assert_contains(prt_cache_errmsg(c), "with 3 chunks");
    assert_int_equal(prt_cache_artifact_put(c, key, "transfer", "", 3, NULL), PRT_ERR_CACHE);
    assert_int_equal(prt_cache_artifact_put(c, other, "", "", 3, NULL), PRT_ERR_ARG);
    assert_int_equal(prt_cache_artifact_put(c, other, "bad kind", "", 3, NULL), PRT_ERR_ARG);
    assert_int_equal(prt_cache_artifact_put(c, other, "x", "", 0, NULL), PRT_ERR_ARG);
    assert_int_equal(cf_put(c, key, 3, "x", 1, NULL), PRT_ERR_ARG);
    assert_contains(prt_cache_errmsg(c), "out of range");
    assert_int_equal(cf_put(c, other, 0, "x", 1, NULL), PRT_ERR_ARG);
    assert_contains(prt_cache_errmsg(c), "no artifact with key");
    void *data = (void *)1;
    size_t n = 5;
    prt_cache_chunk_state_t st;
    assert_int_equal(prt_cache_get(c, key, 1, &data, &n, &st), PRT_ERR_CACHE);
    assert_int_equal(st, PRT_CACHE_CHUNK_MISSING);
    assert_null(data);
    assert_int_equal(n, 0);
    assert_contains(prt_cache_errmsg(c), "missing");
    assert_int_equal(prt_cache_get(c, other, 0, &data, &n, &st), PRT_ERR_CACHE);
    assert_int_equal(st, PRT_CACHE_CHUNK_MISSING);
    uint8_t *present;
    uint64_t count;
    assert_int_equal(prt_cache_present(c, other, false, &present, &count), PRT_ERR_ARG);
    assert_null(present);
    bool complete = true;
    assert_int_equal(prt_cache_complete(c, other, &complete), PRT_OK);
    assert_false(complete);
    prt_cache_close(&c);

    prt_err_t err = {0};
    assert_int_equal(prt_cache_open(path, PRT_CACHE_CREATE | PRT_CACHE_READONLY, &c, &err),
                     PRT_ERR_ARG);
    assert_int_equal(prt_cache_open("", 0, &c, &err), PRT_ERR_ARG);
    assert_null(c);
}

static void test_resume_after_reopen(void **state)
{
    (void)state;
    const char *path = new_path("resume.db");
    uint8_t key[32];
    make_key("resume", key);
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, key, "transfer", "order=7", 6, NULL), PRT_OK);
    put_chunk(c, key, 0);
    put_chunk(c, key, 3);
    put_chunk(c, key, 4);
    prt_cache_close(&c);

    c = open_ok(path, 0);
    uint8_t *present = NULL;
    uint64_t count = 0;
    assert_int_equal(prt_cache_present(c, key, false, &present, &count), PRT_OK);
    static const uint8_t want[6] = {1, 0, 0, 1, 1, 0};
    assert_memory_equal(present, want, 6);
    assert_int_equal(count, 3);
    free(present);
    bool complete = true;
    assert_int_equal(prt_cache_complete(c, key, &complete), PRT_OK);
    assert_false(complete);
    /* Fill the gaps with one batch. */
    uint8_t b1[4096], b2[4096], b5[4096];
    prt_cache_chunk_t batch[3] = {{1, b1, chunk_bytes(1, b1)}, {2, b2, chunk_bytes(2, b2)},
                                  {5, b5, chunk_bytes(5, b5)}};
    size_t stored = 0;
    assert_int_equal(cf_put_many(c, key, batch, 3, &stored), PRT_OK);
    assert_int_equal(stored, 3);
    prt_cache_close(&c);

    c = open_ok(path, PRT_CACHE_READONLY);
    assert_int_equal(prt_cache_complete(c, key, &complete), PRT_OK);
    assert_true(complete);
    assert_int_equal(prt_cache_present(c, key, true, &present, &count), PRT_OK);
    assert_int_equal(count, 6);
    free(present);
    /* Writes are refused on a read-only cache. */
    assert_int_equal(cf_put(c, key, 0, "x", 1, NULL), PRT_ERR_ARG);
    assert_contains(prt_cache_errmsg(c), "read-only");
    prt_cache_verify_report_t rep;
    assert_int_equal(prt_cache_verify(c, key, PRT_CACHE_VERIFY_DELETE, NULL, NULL, &rep),
                     PRT_ERR_ARG); /* the cache's one delete on request */
    assert_contains(prt_cache_errmsg(c), "read-only");
    prt_cache_close(&c);
}

static void test_reput(void **state)
{
    (void)state;
    const char *path = new_path("reput.db");
    uint8_t key[32];
    make_key("reput", key);
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "", 4, NULL), PRT_OK);
    put_chunk(c, key, 0);

    uint8_t buf[4096];
    size_t n = chunk_bytes(0, buf);
    bool stored = true;
    assert_int_equal(cf_put(c, key, 0, buf, n, &stored), PRT_OK); /* identical: no-op */
    assert_false(stored);
    buf[5] ^= 1;
    assert_int_equal(cf_put(c, key, 0, buf, n, &stored), PRT_ERR_CACHE);
    assert_false(stored);
    assert_contains(prt_cache_errmsg(c), "differs from the stored one");
    assert_int_equal(cf_put(c, key, 0, buf, n - 1, &stored), PRT_ERR_CACHE);

    /* A batch with one differing chunk stores nothing. */
    uint8_t b1[4096];
    prt_cache_chunk_t batch[2] = {{1, b1, chunk_bytes(1, b1)}, {0, buf, n}};
    size_t count = 9;
    assert_int_equal(cf_put_many(c, key, batch, 2, &count), PRT_ERR_CACHE);
    assert_int_equal(count, 0);
    uint8_t *present;
    uint64_t pc;
    assert_int_equal(prt_cache_present(c, key, false, &present, &pc), PRT_OK);
    assert_int_equal(pc, 1);
    assert_int_equal(present[1], 0);
    free(present);

    /* The stored chunk is the first one. */
    void *data;
    size_t len;
    assert_int_equal(prt_cache_get(c, key, 0, &data, &len, NULL), PRT_OK);
    uint8_t want[4096];
    assert_int_equal(len, chunk_bytes(0, want));
    assert_memory_equal(data, want, len);
    free(data);
    prt_cache_close(&c);
}

/* Deleted chunks (a wrong result found) are absent, then take other bytes; deleting an absent
 * one is no error; an unknown key and a read-only cache are refused. */
static void test_delete_chunks(void **state)
{
    (void)state;
    const char *path = new_path("delete.db");
    uint8_t key[32], other[32];
    make_key("delete", key);
    make_key("unknown", other);
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "", 4, NULL), PRT_OK);
    for (uint64_t i = 0; i < 3; i++) put_chunk(c, key, i);
    const uint64_t gone[3] = {0, 2, 3};
    assert_int_equal(prt_cache_delete_chunks(c, key, gone, 3), PRT_OK);
    assert_int_equal(prt_cache_delete_chunks(c, key, gone, 0), PRT_OK);
    uint8_t *present;
    uint64_t pc;
    assert_int_equal(prt_cache_present(c, key, false, &present, &pc), PRT_OK);
    assert_int_equal(pc, 1);
    assert_int_equal(present[1], 1);
    free(present);
    uint8_t buf[4096];
    size_t n = chunk_bytes(0, buf);
    buf[5] ^= 1;
    bool stored = false;
    assert_int_equal(cf_put(c, key, 0, buf, n, &stored), PRT_OK); /* other bytes now */
    assert_true(stored);
    assert_int_equal(prt_cache_delete_chunks(c, other, gone, 1), PRT_ERR_ARG);
    prt_cache_close(&c);
    c = open_ok(path, PRT_CACHE_READONLY);
    assert_int_equal(prt_cache_delete_chunks(c, key, gone, 1), PRT_ERR_ARG);
    prt_cache_close(&c);
}

static void test_delete_artifact(void **state)
{
    (void)state;
    const char *path = new_path("delete_artifact.db");
    uint8_t key[32], kept[32];
    make_key("artifact gone", key);
    make_key("artifact kept", kept);
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, key, "seen", "", 3, NULL), PRT_OK);
    assert_int_equal(prt_cache_artifact_put(c, kept, "trace", "", 2, NULL), PRT_OK);
    for (uint64_t i = 0; i < 3; i++) put_chunk(c, key, i);
    for (uint64_t i = 0; i < 2; i++) put_chunk(c, kept, i);
    bool found = false;
    assert_int_equal(prt_cache_artifact_delete(c, key, &found), PRT_OK);
    assert_true(found);
    prt_cache_artifact_t info;
    assert_int_equal(prt_cache_artifact_get(c, key, &info, &found), PRT_OK);
    assert_false(found);
    uint8_t *present = NULL;
    uint64_t pc = 7;
    assert_int_equal(prt_cache_present(c, key, false, &present, &pc), PRT_ERR_ARG);
    assert_int_equal(prt_cache_artifact_delete(c, key, &found), PRT_OK);
    assert_false(found);
    /* Its chunks went with it: declared again, it has none; the other artifact is whole. */
    assert_int_equal(prt_cache_artifact_put(c, key, "seen", "", 3, NULL), PRT_OK);
    assert_int_equal(prt_cache_present(c, key, false, &present, &pc), PRT_OK);
    assert_int_equal(pc, 0);
    free(present);
    assert_int_equal(prt_cache_present(c, kept, true, &present, &pc), PRT_OK);
    assert_int_equal(pc, 2);
    free(present);
    prt_cache_close(&c);
    c = open_ok(path, PRT_CACHE_READONLY);
    assert_int_equal(prt_cache_artifact_delete(c, kept, &found), PRT_ERR_ARG);
    assert_false(found);
    prt_cache_close(&c);
}

static void test_corruption(void **state)
{
    (void)state;
    const char *path = new_path("corrupt.db");
    uint8_t key[32];
    make_key("corrupt", key);
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "", 5, NULL), PRT_OK);
    for (uint64_t i = 0; i < 5; i++) put_chunk(c, key, i);
    uint8_t digest_before[32];
    assert_int_equal(prt_cache_digest(c, key, digest_before, NULL), PRT_OK);
    prt_cache_close(&c);

    /* Chunk 1: one byte flipped. Chunk 2: one byte short. Chunk 3: NULL. */
    uint8_t buf[4096];
    size_t n = chunk_bytes(1, buf);
    buf[10] ^= 0x40;
    raw_set_data(path, 1, buf, (int)n);
    n = chunk_bytes(2, buf);
    raw_set_data(path, 2, buf, (int)n - 1);
    raw_set_data(path, 3, NULL, 0);

    c = open_ok(path, 0);
    static const struct { uint64_t idx; const char *why; } bad[] = {
        {1, "checksum mismatch"}, {2, "110 bytes, 111 recorded"}, {3, "NULL"}};
    for (size_t k = 0; k < 3; k++) {
        void *data = (void *)1;
        size_t len = 7;
        prt_cache_chunk_state_t st;
        assert_int_equal(prt_cache_get(c, key, bad[k].idx, &data, &len, &st), PRT_ERR_CACHE);
        assert_int_equal(st, PRT_CACHE_CHUNK_CORRUPT);
        assert_null(data);
        assert_int_equal(len, 0);
        assert_contains(prt_cache_errmsg(c), "corrupt");
        assert_contains(prt_cache_errmsg(c), bad[k].why);
    }
    prt_cache_verify_report_t rep;
    assert_int_equal(prt_cache_verify(c, NULL, 0, NULL, NULL, &rep), PRT_OK);
    assert_int_equal(rep.artifacts, 1);
    assert_int_equal(rep.good, 2);
    assert_int_equal(rep.bad, 3);
    assert_int_equal(rep.missing, 0);
    assert_int_equal(rep.deleted, 0);
    assert_int_equal(rep.bytes, 37 * (1 + 5));
    uint8_t d[32];
    assert_int_equal(prt_cache_digest(c, key, d, NULL), PRT_ERR_CACHE);
    assert_contains(prt_cache_errmsg(c), "chunk 1 of artifact");

    /* Unverified presence sees rows; verified presence drops the corrupt ones. */
    uint8_t *present;
    uint64_t count;
    assert_int_equal(prt_cache_present(c, key, false, &present, &count), PRT_OK);
    assert_int_equal(count, 5);
    free(present);

    /* Chunk 1 deleted by hand, chunk 2 replaced by a re-put, chunk 3 by verified presence. */
    cf_delete_chunk(path, key, 1);
    void *data;
    size_t len;
    prt_cache_chunk_state_t st;
    assert_int_equal(prt_cache_get(c, key, 1, &data, &len, &st), PRT_ERR_CACHE);
    assert_int_equal(st, PRT_CACHE_CHUNK_MISSING);
    bool stored = false;
    n = chunk_bytes(2, buf);
    assert_int_equal(cf_put(c, key, 2, buf, n, &stored), PRT_OK);
    assert_true(stored);
    assert_int_equal(prt_cache_present(c, key, true, &present, &count), PRT_OK);
    static const uint8_t want[5] = {1, 0, 1, 0, 1};
    assert_memory_equal(present, want, 5);
    assert_int_equal(count, 3);
    free(present);
    assert_int_equal(prt_cache_verify(c, key, 0, NULL, NULL, &rep), PRT_OK);
    assert_int_equal(rep.good, 3);
    assert_int_equal(rep.bad, 0);
    assert_int_equal(rep.missing, 2);

    /* Recompute: the digest is back. */
    put_chunk(c, key, 1);
    put_chunk(c, key, 3);
    char hex[65];
    assert_int_equal(prt_cache_digest(c, key, d, hex), PRT_OK);
    assert_memory_equal(d, digest_before, 32);
    prt_cache_close(&c);
}

/* verify's callback and its delete flag. */
static void count_bad(void *ctx, const uint8_t key[32], uint64_t index, const char *reason)
{
    (void)key;
    (void)reason;
    uint64_t *seen = ctx;
    seen[0]++;
    seen[1] = index;
}

static void test_verify_delete(void **state)
{
    (void)state;
    const char *path = new_path("verify.db");
    uint8_t k1[32], k2[32];
    make_key("one", k1);
    make_key("two", k2);
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, k1, "occlusion", "", 2, NULL), PRT_OK);
    assert_int_equal(prt_cache_artifact_put(c, k2, "transfer", "", 3, NULL), PRT_OK);
    put_chunk(c, k1, 0);
    put_chunk(c, k1, 1);
    put_chunk(c, k2, 0);
    prt_cache_close(&c);
    raw_exec(path, "UPDATE chunk SET checksum = (checksum + 1) % 4294967296 WHERE idx = 1");

    c = open_ok(path, 0);
    uint64_t seen[2] = {0, 0};
    prt_cache_verify_report_t rep;
    assert_int_equal(prt_cache_verify(c, NULL, PRT_CACHE_VERIFY_DELETE, count_bad, seen, &rep),
                     PRT_OK);
    assert_int_equal(rep.artifacts, 2);
    assert_int_equal(rep.good, 2);
    assert_int_equal(rep.bad, 1);
    assert_int_equal(rep.missing, 2);
    assert_int_equal(rep.deleted, 1);
    assert_int_equal(seen[0], 1);
    assert_int_equal(seen[1], 1);
    assert_int_equal(prt_cache_verify(c, NULL, 0, NULL, NULL, &rep), PRT_OK);
    assert_int_equal(rep.bad, 0);
    assert_int_equal(rep.missing, 3);
    prt_cache_close(&c);

    c = open_ok(path, PRT_CACHE_READONLY);
    assert_int_equal(prt_cache_verify(c, NULL, PRT_CACHE_VERIFY_DELETE, NULL, NULL, &rep),
                     PRT_ERR_ARG);
    prt_cache_close(&c);
}

/* Fills a cache with n_chunks chunks cutting `total` bytes of the same stream, put in the
 * given order (0: ascending, 1: descending, 2: odd first). */
static void fill(const char *path, const uint8_t *key, const uint8_t *stream, size_t total,
                 uint64_t n_chunks, int order)
{
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "", n_chunks, NULL), PRT_OK);
    size_t per = (total + n_chunks - 1) / n_chunks;
    for (uint64_t k = 0; k < n_chunks; k++) {
        uint64_t i = order == 0 ? k : order == 1 ? n_chunks - 1 - k
                                                 : (k < n_chunks / 2 ? 2 * k + 1 : 2 * (k - n_chunks / 2));
        size_t a = (size_t)i * per, b = a + per > total ? total : a + per;
        assert_int_equal(cf_put(c, key, i, stream + a, b - a, NULL), PRT_OK);
    }
    prt_cache_close(&c);
}

static void digest_of(const char *path, const uint8_t *key, uint8_t d[32])
{
    prt_cache_t *c = open_ok(path, PRT_CACHE_READONLY);
    char hex[65];
    if (prt_cache_digest(c, key, d, hex) != PRT_OK) fail_msg("%s", prt_cache_errmsg(c));
    char want[65];
    prt_sha256_hex(d, want);
    assert_string_equal(hex, want);
    prt_cache_close(&c);
}

static void test_digest(void **state)
{
    (void)state;
    const char *dir = tmpdir();
    char pa[600], pb[600], pc[600], pd[600];
    snprintf(pa, sizeof pa, "%s/a.db", dir);
    snprintf(pb, sizeof pb, "%s/b.db", dir);
    snprintf(pc, sizeof pc, "%s/c.db", dir);
    snprintf(pd, sizeof pd, "%s/d.db", dir);
    enum { TOTAL = 10000 };
    uint8_t stream[TOTAL];
    for (size_t i = 0; i < TOTAL; i++) stream[i] = (uint8_t)((i * 2654435761u) >> 13);
    uint8_t key[32];
    make_key("digest", key);

    fill(pa, key, stream, TOTAL, 8, 0);
    fill(pb, key, stream, TOTAL, 8, 1);
    fill(pc, key, stream, TOTAL, 2, 2); /* another chunking of the same bytes */
    uint8_t da[32], db[32], dc[32], want[32];
    digest_of(pa, key, da);
    digest_of(pb, key, db);
    digest_of(pc, key, dc);
    assert_memory_equal(da, db, 32);
    assert_memory_equal(da, dc, 32);
    prt_sha256(stream, TOTAL, want); /* nothing but the bytes */
    assert_memory_equal(da, want, 32);

    stream[4321] ^= 1;
    fill(pd, key, stream, TOTAL, 8, 0);
    uint8_t dd[32];
    digest_of(pd, key, dd);
    assert_memory_not_equal(da, dd, 32);

    /* An incomplete artifact has no digest. */
    prt_cache_t *c = open_ok(pa, 0);
    cf_delete_chunk(pa, key, 6);
    assert_int_equal(prt_cache_digest(c, key, dd, NULL), PRT_ERR_CACHE);
    assert_contains(prt_cache_errmsg(c), "1 of 8 chunks missing");
    prt_cache_close(&c);
}

/* foreach sees chunks in index order and stops on the callback's code. */
typedef struct walk_ctx {
    uint64_t indices[16]; /* indices seen */
    size_t count;         /* how many */
    uint64_t stop_at;     /* index at which to return PRT_ERR_ARG */
} walk_ctx_t;

static prt_rc_t walk_fn(void *ctx, uint64_t index, const void *data, size_t length)
{
    walk_ctx_t *w = ctx;
    uint8_t want[4096];
    assert_int_equal(length, chunk_bytes(index, want));
    assert_memory_equal(data, want, length);
    w->indices[w->count++] = index;
    return index == w->stop_at ? PRT_ERR_ARG : PRT_OK;
}

static void test_foreach_and_list(void **state)
{
    (void)state;
    const char *path = new_path("walk.db");
    uint8_t k1[32], k2[32];
    make_key("walk", k1);
    make_key("second", k2);
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, k1, "transfer", "a=1", 10, NULL), PRT_OK);
    assert_int_equal(prt_cache_artifact_put(c, k2, "occlusion", "b=2", 1, NULL), PRT_OK);
    const uint64_t order[] = {7, 2, 9, 0, 4};
    for (size_t i = 0; i < 5; i++) put_chunk(c, k1, order[i]);
    walk_ctx_t w = {.stop_at = 100};
    assert_int_equal(prt_cache_foreach(c, k1, walk_fn, &w), PRT_OK);
    assert_int_equal(w.count, 5);
    const uint64_t sorted[] = {0, 2, 4, 7, 9};
    for (size_t i = 0; i < 5; i++) assert_int_equal(w.indices[i], sorted[i]);
    walk_ctx_t w2 = {.stop_at = 4};
    assert_int_equal(prt_cache_foreach(c, k1, walk_fn, &w2), PRT_ERR_ARG);
    assert_int_equal(w2.count, 3);
    prt_cache_close(&c);
}

typedef struct list_ctx {
    char kinds[4][64];  /* kinds seen, in order */
    uint64_t present[4]; /* chunks_present seen */
    size_t count;        /* how many */
} list_ctx_t;

static int list_fn(void *ctx, const prt_cache_artifact_t *info)
{
    list_ctx_t *l = ctx;
    snprintf(l->kinds[l->count], sizeof l->kinds[0], "%s", info->kind);
    l->present[l->count] = info->chunks_present;
    l->count++;
    return 0;
}

static void test_list(void **state)
{
    (void)state;
    const char *path = new_path("list.db");
    uint8_t k1[32], k2[32];
    make_key("x", k1);
    make_key("y", k2);
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, k1, "transfer", "a=1", 10, NULL), PRT_OK);
    assert_int_equal(prt_cache_artifact_put(c, k2, "occlusion", "b=2", 3, NULL), PRT_OK);
    put_chunk(c, k1, 3);
    put_chunk(c, k2, 0);
    put_chunk(c, k2, 1);
    list_ctx_t l = {0};
    assert_int_equal(prt_cache_list(c, list_fn, &l), PRT_OK);
    assert_int_equal(l.count, 2);
    assert_string_equal(l.kinds[0], "occlusion");
    assert_int_equal(l.present[0], 2);
    assert_string_equal(l.kinds[1], "transfer");
    assert_int_equal(l.present[1], 1);
    cf_delete_artifact(path, k2);
    l.count = 0;
    assert_int_equal(prt_cache_list(c, list_fn, &l), PRT_OK);
    assert_int_equal(l.count, 1);
    prt_cache_close(&c);
    raw_exec(path, "SELECT 1"); /* the file stays an SQLite database */
}

/* A file whose key index points each key at the other artifact's row (found by
 * tests/fuzz_cache.c): a lookup refuses it instead of giving the other artifact's chunks. */
static void test_damaged_key_index(void **state)
{
    (void)state;
    char path[4096];
    snprintf(path, sizeof path, "%s/tests/fuzz-corpus/cache/regress-key-index.db",
             getenv("PRT_SOURCE_DIR"));
    prt_cache_t *c = open_ok(path, PRT_CACHE_READONLY);
    for (int i = 0; i < 2; i++) {
        uint8_t key[PRT_CACHE_KEY_SIZE];
        memset(key, i ? 0x22 : 0x11, sizeof key);
        prt_cache_artifact_t info;
        bool found = true;
        assert_int_equal(prt_cache_artifact_get(c, key, &info, &found), PRT_ERR_CACHE);
        assert_non_null(strstr(prt_cache_errmsg(c), "the key index leads to another artifact"));
        uint8_t *present = NULL;
        uint64_t count = 7;
        assert_int_equal(prt_cache_present(c, key, false, &present, &count), PRT_ERR_CACHE);
        assert_null(present);
        assert_int_equal(count, 0);
    }
    prt_cache_close(&c);
}

static void test_refuses_foreign_files(void **state)
{
    (void)state;
    const char *dir = tmpdir();
    char path[600];
    prt_cache_t *c = NULL;
    prt_err_t err = {0};

    /* Not a database at all. */
    snprintf(path, sizeof path, "%s/text.db", dir);
    const char text[] = "this is a text file, certainly not an SQLite database, long enough "
                        "to fill the header that SQLite reads first; more text, more text.\n";
    tu_write_file(path, text, sizeof text - 1);
    assert_int_equal(prt_cache_open(path, PRT_CACHE_CREATE, &c, &err), PRT_ERR_CACHE);
    assert_null(c);
    assert_contains(err.msg, path);
    assert_contains(err.msg, "is not a prtfarm cache");
    assert_int_equal(prt_cache_open(path, PRT_CACHE_READONLY, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "is not a prtfarm cache");

    /* Another program's database: refused, and left as it was. */
    snprintf(path, sizeof path, "%s/other.db", dir);
    raw_exec(path, "CREATE TABLE t (x); INSERT INTO t VALUES (1);");
    assert_int_equal(prt_cache_open(path, PRT_CACHE_CREATE, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "is not a prtfarm cache");
    raw_exec(path, "SELECT x FROM t");

    /* An existing empty file is a new cache with CREATE, not a cache without. */
    snprintf(path, sizeof path, "%s/empty.db", dir);
    tu_write_file(path, "", 0);
    assert_int_equal(prt_cache_open(path, 0, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "is not a prtfarm cache");
    c = open_ok(path, PRT_CACHE_CREATE);
    prt_cache_close(&c);
    c = open_ok(path, 0);
    prt_cache_close(&c);
}

static void test_schema_versions(void **state)
{
    (void)state;
    const char *path = new_path("schema.db");
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    prt_cache_close(&c);
    prt_err_t err = {0};

    raw_exec(path, "UPDATE meta SET value = '4' WHERE name = 'schema_version'");
    assert_int_equal(prt_cache_open(path, 0, &c, &err), PRT_ERR_CACHE);
    assert_null(c);
    assert_contains(err.msg, path);
    assert_contains(err.msg, "cache schema version 4 is newer than this program's 3");
    assert_int_equal(prt_cache_open(path, PRT_CACHE_READONLY, &c, &err), PRT_ERR_CACHE);
    assert_int_equal(prt_cache_open(path, PRT_CACHE_CREATE, &c, &err), PRT_ERR_CACHE);

    raw_exec(path, "UPDATE meta SET value = '1' WHERE name = 'schema_version'");
    assert_int_equal(prt_cache_open(path, 0, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "cache schema version 1 is older than this program's 3");
    /* A version-2 cache holds transfer matrices: refused, with the advice to re-bake. */
    raw_exec(path, "UPDATE meta SET value = '2' WHERE name = 'schema_version'");
    assert_int_equal(prt_cache_open(path, 0, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "cache schema version 2 is older than this program's 3");
    assert_contains(err.msg, "re-bake");

    raw_exec(path, "UPDATE meta SET value = 'one' WHERE name = 'schema_version'");
    assert_int_equal(prt_cache_open(path, 0, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "unknown cache schema version 'one'");
    raw_exec(path, "UPDATE meta SET value = '0' WHERE name = 'schema_version'");
    assert_int_equal(prt_cache_open(path, 0, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "unknown cache schema version '0'");
    raw_exec(path, "DELETE FROM meta WHERE name = 'schema_version'");
    assert_int_equal(prt_cache_open(path, 0, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "no schema version");

    raw_exec(path, "INSERT INTO meta VALUES ('schema_version', '3')");
    c = open_ok(path, 0);
    prt_cache_close(&c);
    raw_exec(path, "UPDATE meta SET value = 'something else' WHERE name = 'format'");
    assert_int_equal(prt_cache_open(path, 0, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "is not a prtfarm cache");
}

static void test_open_missing_and_wal(void **state)
{
    (void)state;
    const char *dir = tmpdir();
    char path[600];
    snprintf(path, sizeof path, "%s/missing.db", dir);
    prt_cache_t *c = (prt_cache_t *)&c;
    prt_err_t err = {0};
    assert_int_equal(prt_cache_open(path, PRT_CACHE_READONLY, &c, &err), PRT_ERR_CACHE);
    assert_null(c);
    assert_contains(err.msg, path);
    assert_int_equal(access(path, F_OK), -1); /* not created */
    assert_int_equal(prt_cache_open(path, 0, &c, &err), PRT_ERR_CACHE);
    assert_int_equal(access(path, F_OK), -1);
    snprintf(path, sizeof path, "%s/no/such/dir/x.db", dir);
    assert_int_equal(prt_cache_open(path, PRT_CACHE_CREATE, &c, &err), PRT_ERR_CACHE);
    assert_contains(err.msg, "cannot open");

    /* A new cache is in WAL mode, with the documented application id. */
    snprintf(path, sizeof path, "%s/wal.db", dir);
    c = open_ok(path, PRT_CACHE_CREATE);
    /* Its messages name the file as it was given. */
    uint8_t absent[32];
    make_key("absent", absent);
    uint8_t *none = NULL;
    uint64_t none_count = 0;
    assert_int_equal(prt_cache_present(c, absent, false, &none, &none_count), PRT_ERR_ARG);
    assert_int_equal(strncmp(prt_cache_errmsg(c), path, strlen(path)), 0);
    assert_int_equal(prt_cache_errmsg(c)[strlen(path)], ':');
    sqlite3 *db = NULL;
    sqlite3_stmt *s = NULL;
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, "PRAGMA journal_mode", -1, &s, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_step(s), SQLITE_ROW);
    assert_string_equal((const char *)sqlite3_column_text(s, 0), "wal");
    sqlite3_finalize(s);
    assert_int_equal(sqlite3_prepare_v2(db, "PRAGMA application_id", -1, &s, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_step(s), SQLITE_ROW);
    assert_int_equal(sqlite3_column_int(s, 0), 0x50525446);
    sqlite3_finalize(s);
    sqlite3_close(db);

    /* Two connections at once: a reader sees what the writer committed. */
    uint8_t key[32];
    make_key("wal", key);
    prt_cache_t *r = open_ok(path, PRT_CACHE_READONLY);
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "", 2, NULL), PRT_OK);
    put_chunk(c, key, 1);
    uint8_t *present;
    uint64_t count;
    assert_int_equal(prt_cache_present(r, key, true, &present, &count), PRT_OK);
    assert_int_equal(count, 1);
    assert_int_equal(present[1], 1);
    free(present);
    prt_cache_close(&r);
    prt_cache_close(&c);
}

typedef struct each {
    uint8_t *dst;
    size_t chunk;
    int calls;
    int stop_at; /* 0: never */
} each_t;

static prt_rc_t copy_each(void *ctx, uint64_t index, const void *data, size_t length)
{
    each_t *e = ctx;
    assert_int_equal(index, (uint64_t)e->calls);
    memcpy(e->dst + index * e->chunk, data, length);
    e->calls++;
    return e->stop_at && (uint64_t)e->stop_at == index ? PRT_ERR_NUMERIC : PRT_OK;
}

/* prt_cache_read_all: a whole artifact of fixed-size chunks into one buffer, and each way
 * it refuses: a missing chunk, a corrupt one, one of another length, another chunk count. */
static void test_read_all(void **state)
{
    (void)state;
    const char *path = new_path("read_all.db");
    uint8_t key[32], other[32];
    make_key("read all", key);
    make_key("other", other);
    enum { CHUNK = 1000, TOTAL = 4 * CHUNK + 321 };
    static uint8_t stream[TOTAL], back[TOTAL];
    for (size_t i = 0; i < TOTAL; i++) stream[i] = (uint8_t)(i * 131 + (i >> 7));
    prt_cache_t *c = open_ok(path, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, key, "transfer", "", 5, NULL), PRT_OK);
    assert_int_equal(prt_cache_artifact_put(c, other, "trace", "", 5, NULL), PRT_OK);
    for (uint64_t k = 0; k < 5; k++) { /* last chunk first: the order of puts is free */
        uint64_t i = 4 - k;
        size_t len = i < 4 ? CHUNK : TOTAL - 4 * CHUNK;
        assert_int_equal(cf_put(c, key, i, stream + i * CHUNK, len, NULL), PRT_OK);
    }
    for (uint64_t i = 0; i < 4; i++) assert_int_equal(cf_put(c, other, i, stream, CHUNK, NULL), PRT_OK);
    prt_cache_close(&c);

    c = open_ok(path, PRT_CACHE_READONLY);
    assert_int_equal(prt_cache_read_all(c, key, back, CHUNK, TOTAL), PRT_OK);
    assert_memory_equal(back, stream, TOTAL);
    assert_int_equal(prt_cache_read_all(c, key, back, CHUNK, 3 * CHUNK), PRT_ERR_CACHE);
    assert_contains(prt_cache_errmsg(c), "another chunk count");
    assert_int_equal(prt_cache_read_all(c, key, back, CHUNK + 1, TOTAL), PRT_ERR_CACHE);
    assert_int_equal(prt_cache_read_all(c, other, back, CHUNK, TOTAL), PRT_ERR_CACHE);
    assert_contains(prt_cache_errmsg(c), "chunk 4 of artifact");
    assert_contains(prt_cache_errmsg(c), "is missing");
    assert_int_equal(prt_cache_read_all(c, key, back, 0, TOTAL), PRT_ERR_ARG);
    /* One chunk at a time through a bounce buffer: the same bytes, in index order. */
    static uint8_t bounce[CHUNK];
    memset(back, 0, sizeof back);
    each_t each = {back, CHUNK, 0, 0};
    assert_int_equal(prt_cache_read_each(c, key, bounce, CHUNK, TOTAL, copy_each, &each), PRT_OK);
    assert_int_equal(each.calls, 5);
    assert_memory_equal(back, stream, TOTAL);
    each.calls = 0;
    each.stop_at = 2;
    assert_int_equal(prt_cache_read_each(c, key, bounce, CHUNK, TOTAL, copy_each, &each),
                     PRT_ERR_NUMERIC);
    assert_int_equal(each.calls, 3);
    prt_cache_close(&c);

    /* A flipped byte in chunk 2's data, then a checksum that lies about chunk 3. */
    raw_exec(path, "UPDATE chunk SET data = zeroblob(1000) WHERE idx = 2 AND artifact = "
                   "(SELECT id FROM artifact WHERE kind = 'transfer')");
    c = open_ok(path, PRT_CACHE_READONLY);
    assert_int_equal(prt_cache_read_all(c, key, back, CHUNK, TOTAL), PRT_ERR_CACHE);
    assert_contains(prt_cache_errmsg(c), "chunk 2 of artifact");
    assert_contains(prt_cache_errmsg(c), "checksum mismatch");
    prt_cache_close(&c);
    raw_exec(path, "UPDATE chunk SET data = zeroblob(999) WHERE idx = 2 AND artifact = "
                   "(SELECT id FROM artifact WHERE kind = 'transfer')");
    c = open_ok(path, PRT_CACHE_READONLY);
    assert_int_equal(prt_cache_read_all(c, key, back, CHUNK, TOTAL), PRT_ERR_CACHE);
    assert_contains(prt_cache_errmsg(c), "is corrupt");
    prt_cache_close(&c);
}

/* The middle leaf page of the chunk table of the file at path (SQLite's dbstat). */
static int64_t chunk_leaf(const char *path)
{
    sqlite3 *db = NULL;
    sqlite3_stmt *s = NULL;
    int64_t pages[256], n = 0;
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, "SELECT pageno FROM dbstat WHERE name = 'chunk' AND "
                                        "pagetype = 'leaf' ORDER BY pageno", -1, &s, NULL),
                     SQLITE_OK);
    while (n < 256 && sqlite3_step(s) == SQLITE_ROW) pages[n++] = sqlite3_column_int64(s, 0);
    sqlite3_finalize(s);
    sqlite3_close(db);
    assert_true(n >= 3);
    return pages[n / 2];
}

/* A file that opens fine with a damaged leaf page: the read that meets it fails and flags the
 * cache malformed; prt_cache_heal sets the file aside, and the new cache holds every chunk
 * that still read sound, byte for byte, and none of the others. */
static void test_heal(void **state)
{
    (void)state;
    const char *path = new_path("heal.db");
    char file[512], side[600];
    snprintf(file, sizeof file, "%s", path);
    snprintf(side, sizeof side, "%s.corrupt-1", file);
    uint8_t key[PRT_CACHE_KEY_SIZE], buf[4096];
    make_key("heal", key);
    prt_cache_t *c = open_ok(file, PRT_CACHE_CREATE);
    assert_int_equal(prt_cache_artifact_put(c, key, "occlusion", "heal", 40, NULL), PRT_OK);
    for (uint64_t i = 0; i < 40; i++) put_chunk(c, key, i);
    assert_false(prt_cache_malformed(c));
    prt_cache_close(&c);
    int64_t page = chunk_leaf(file);
    FILE *f = fopen(file, "r+b");
    assert_non_null(f);
    memset(buf, 0xff, 64);
    assert_int_equal(fseek(f, (long)((page - 1) * 8192), SEEK_SET), 0);
    assert_int_equal(fwrite(buf, 1, 64, f), 64);
    fclose(f);

    c = open_ok(file, PRT_CACHE_CREATE | PRT_CACHE_SET_ASIDE);
    assert_string_equal(prt_cache_notice(c), "");
    uint8_t *present = NULL;
    uint64_t count = 0, kept = 0, lost = 0;
    assert_int_equal(prt_cache_present(c, key, true, &present, &count), PRT_ERR_CACHE);
    assert_non_null(strstr(prt_cache_errmsg(c), "database disk image is malformed"));
    assert_true(prt_cache_malformed(c));
    assert_int_equal(prt_cache_heal(c, &kept, &lost), PRT_OK);
    assert_false(prt_cache_malformed(c));
    assert_true(kept > 0 && kept < 40 && lost > 0);
    char want[1400];
    snprintf(want, sizeof want, "%s is malformed (cannot read chunks: database disk image is "
             "malformed); set aside as %s, a new cache started with the %llu sound chunks it "
             "held (%llu rows did not read)", file, side, (unsigned long long)kept,
             (unsigned long long)lost);
    assert_string_equal(prt_cache_notice(c), want);
    assert_true(access(side, F_OK) == 0);
    assert_int_equal(prt_cache_present(c, key, true, &present, &count), PRT_OK);
    assert_int_equal(count, kept);
    for (uint64_t i = 0; i < 40; i++) {
        void *data = NULL;
        size_t len = 0;
        prt_cache_chunk_state_t st;
        prt_rc_t rc = prt_cache_get(c, key, i, &data, &len, &st);
        assert_int_equal(st, present[i] ? PRT_CACHE_CHUNK_OK : PRT_CACHE_CHUNK_MISSING);
        if (rc == PRT_OK) {
            assert_int_equal(len, chunk_bytes(i, buf));
            assert_memory_equal(data, buf, len);
        }
        free(data);
    }
    free(present);
    for (uint64_t i = 0; i < 40; i++) { /* what was lost can be put again */
        void *data = NULL;
        size_t len = 0;
        if (prt_cache_get(c, key, i, &data, &len, NULL) != PRT_OK) put_chunk(c, key, i);
        free(data);
    }
    bool complete = false;
    assert_int_equal(prt_cache_complete(c, key, &complete), PRT_OK);
    assert_true(complete);
    prt_cache_close(&c);

    c = open_ok(file, PRT_CACHE_READONLY);
    assert_int_equal(prt_cache_heal(c, NULL, NULL), PRT_ERR_ARG);
    prt_cache_close(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_read_all),
        cmocka_unit_test(test_key_vectors),
        cmocka_unit_test(test_key_changes),
        cmocka_unit_test(test_round_trip),
        cmocka_unit_test(test_arguments),
        cmocka_unit_test(test_resume_after_reopen),
        cmocka_unit_test(test_reput),
        cmocka_unit_test(test_delete_chunks),
        cmocka_unit_test(test_delete_artifact),
        cmocka_unit_test(test_corruption),
        cmocka_unit_test(test_verify_delete),
        cmocka_unit_test(test_digest),
        cmocka_unit_test(test_foreach_and_list),
        cmocka_unit_test(test_list),
        cmocka_unit_test(test_damaged_key_index),
        cmocka_unit_test(test_refuses_foreign_files),
        cmocka_unit_test(test_schema_versions),
        cmocka_unit_test(test_open_missing_and_wal),
        cmocka_unit_test(test_heal),
    };
    return cmocka_run_group_tests(tests, NULL, remove_dirs);
}
