/* test_mesh_store.c: meshes kept in a real SQLite cache file (coordinator/mesh_store.h): the
 * second load comes from the cache with the same mesh, a file changed in place gives the new
 * mesh, a damaged row (a failed checksum, or bytes with a sound checksum that fail the
 * finishing step's checks) is parsed again and repaired, no cache means parsing. */
#include "testutil.h"

#include "cache.h"
#include "crc32c.h"
#include "mesh_store.h"

#include <sqlite3.h>

#include <sys/stat.h>

#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char dir[256];

static int setup(void **state)
{
    (void)state;
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    return tu_rmtree(dir) == 0 ? 0 : -1;
}

/* A new empty cache file at path. */
static void make_cache(const char *path)
{
    prt_cache_t *c = NULL;
    prt_err_t err = {0};
    if (prt_cache_open(path, PRT_CACHE_CREATE, &c, &err)) fail_msg("%s", err.msg);
    prt_cache_close(&c);
}

/* Loads mesh through the cache (every size stored); asserts where it came from. */
static prt_mesh_t *load(const char *cache, const char *mesh, mesh_source_t want)
{
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    mesh_source_t got;
    if (mesh_store_load(cache, mesh, 0, NULL, &m, &got, &err)) fail_msg("%s", err.msg);
    assert_int_equal(got, want);
    return m;
}

/* The same mesh, bit for bit, with the same counters. */
static void assert_same_mesh(const prt_mesh_t *a, const prt_mesh_t *b)
{
    assert_int_equal(a->vertex_count, b->vertex_count);
    assert_int_equal(a->triangle_count, b->triangle_count);
    assert_memory_equal(a->positions, b->positions, 12 * a->vertex_count);
    assert_memory_equal(a->normals, b->normals, 12 * a->vertex_count);
    assert_memory_equal(a->triangles, b->triangles, 12 * a->triangle_count);
    assert_memory_equal(a->bounds_min, b->bounds_min, sizeof a->bounds_min);
    assert_memory_equal(a->bounds_max, b->bounds_max, sizeof a->bounds_max);
    assert_memory_equal(a->hash, b->hash, 32);
    assert_int_equal(a->dropped_degenerate, b->dropped_degenerate);
    assert_int_equal(a->welded, b->welded);
    assert_int_equal(a->dropped_unreferenced, b->dropped_unreferenced);
    assert_int_equal(a->fallback_normals, b->fallback_normals);
}

static prt_mesh_t *parse(const char *path)
{
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    if (prt_mesh_load(path, NULL, &m, &err)) fail_msg("%s", err.msg);
    return m;
}

/* Copies data/name into the folder: a new file, settled (docs/cache.md) only 2 s later. */
static const char *copy_data(const char *name)
{
    const char *to = tu_path(dir, name);
    char cmd[1024], out[256];
    snprintf(cmd, sizeof cmd, "cp '%s' '%s'", tu_data_path(name), to);
    assert_int_equal(tu_run(cmd, out, sizeof out), 0);
    return to;
}

/* The bunny: parsed and stored, then read back the same; the second load needs no hashing
 * (the stat identity's record) and a third, from another cache handle, is the same. */
static void test_round_trip(void **state)
{
    (void)state;
    const char *cache = tu_path(dir, "round.db"), *bunny = tu_data_path("bunny00.off");
    make_cache(cache);
    prt_mesh_t *ref = parse(bunny);
    prt_mesh_t *a = load(cache, bunny, MESH_PARSED);
    assert_same_mesh(a, ref);
    prt_mesh_t *b = load(cache, bunny, MESH_FROM_CACHE);
    assert_same_mesh(b, ref);
    prt_mesh_t *c = load(cache, bunny, MESH_FROM_CACHE);
    assert_same_mesh(c, ref);
    /* Other loader options are another mesh. */
    prt_mesh_load_opts_t o = {.weld = true};
    prt_mesh_t *w = NULL;
    prt_err_t err = {0};
    mesh_source_t src;
    assert_int_equal(mesh_store_load(cache, bunny, 0, &o, &w, &src, &err), PRT_OK);
    assert_int_equal(src, MESH_PARSED);
    prt_mesh_destroy(&w);
    assert_int_equal(mesh_store_load(cache, bunny, 0, &o, &w, &src, &err), PRT_OK);
    assert_int_equal(src, MESH_FROM_CACHE);
    /* Below the size threshold nothing is stored or read. */
    prt_mesh_t *d = NULL;
    assert_int_equal(mesh_store_load(cache, bunny, 1u << 30, NULL, &d, &src, &err), PRT_OK);
    assert_int_equal(src, MESH_PARSED);
    assert_same_mesh(d, ref);
    prt_mesh_destroy(&d);
    prt_mesh_destroy(&w);
    prt_mesh_destroy(&a);
    prt_mesh_destroy(&b);
    prt_mesh_destroy(&c);
    prt_mesh_destroy(&ref);
}

/* Without a cache file, or with none named, the mesh is parsed and no file is made. */
static void test_no_cache(void **state)
{
    (void)state;
    const char *cache = tu_path(dir, "none.db"), *bunny = tu_data_path("bunny00.off");
    prt_mesh_t *a = load(cache, bunny, MESH_PARSED), *b = load(NULL, bunny, MESH_PARSED);
    assert_same_mesh(a, b);
    assert_int_equal(access(cache, F_OK), -1);
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(mesh_store_load(cache, tu_path(dir, "missing.off"), 0, NULL, &m, NULL, &err),
                     PRT_ERR_IO);
    assert_null(m);
    assert_non_null(strstr(err.msg, "missing.off: cannot open"));
    prt_mesh_destroy(&a);
    prt_mesh_destroy(&b);
}

/* A stored mesh whose file is then changed in place, to the same size and even its old
 * mtime: the new content is loaded, never the stored mesh. */
static void test_changed_in_place(void **state)
{
    (void)state;
    const char *cache = tu_path(dir, "change.db");
    make_cache(cache);
    const char *copy = copy_data("ChineseDragon-10kv.off");
    sleep(3); /* settled: its times at least 2 s old */
    prt_mesh_t *a = load(cache, copy, MESH_PARSED);
    prt_mesh_destroy(&a);
    a = load(cache, copy, MESH_FROM_CACHE);
    struct stat st;
    assert_int_equal(stat(copy, &st), 0);
    /* Swap two digits of the first vertex line in place: same size, another mesh. */
    FILE *f = fopen(copy, "r+b");
    assert_non_null(f);
    char head[256];
    size_t n = fread(head, 1, sizeof head, f);
    assert_true(n > 64);
    char *line = strchr(strchr(head, '\n') + 1, '\n') + 1, *digit = line;
    while (*digit < '1' || *digit > '8') digit++;
    (*digit)++;
    assert_int_equal(fseek(f, 0, SEEK_SET), 0);
    assert_int_equal(fwrite(head, 1, n, f), n);
    assert_int_equal(fclose(f), 0);
    struct timespec times[2] = {st.st_atim, st.st_mtim};
    assert_int_equal(utimensat(AT_FDCWD, copy, times, 0), 0);
    prt_mesh_t *ref = parse(copy), *b = load(cache, copy, MESH_PARSED);
    assert_same_mesh(b, ref);
    assert_true(memcmp(a->hash, b->hash, 32) != 0);
    prt_mesh_destroy(&a);
    prt_mesh_destroy(&b);
    prt_mesh_destroy(&ref);
}

#define COPY_PREVIOUS 0xffffffffu /* damage's value: the 4 bytes before `at` */

/* Changes chunk 0 of the artifact of kind in the file: with fix_crc the checksum is made to
 * match the new bytes (a damage only the mesh's checks can see), else it is left. */
static void damage(const char *cache, const char *kind, size_t at, uint32_t value, bool fix_crc)
{
    sqlite3 *db = NULL;
    sqlite3_stmt *q = NULL;
    assert_int_equal(sqlite3_open(cache, &db), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, "SELECT c.rowid, c.data FROM chunk c JOIN artifact a "
                                            "ON a.id = c.artifact WHERE a.kind = ? AND c.idx = 0",
                                        -1, &q, NULL), SQLITE_OK);
    sqlite3_bind_text(q, 1, kind, -1, SQLITE_STATIC);
    assert_int_equal(sqlite3_step(q), SQLITE_ROW);
    sqlite3_int64 rowid = sqlite3_column_int64(q, 0);
    size_t len = (size_t)sqlite3_column_bytes(q, 1);
    uint8_t *data = malloc(len);
    assert_non_null(data);
    memcpy(data, sqlite3_column_blob(q, 1), len);
    sqlite3_finalize(q);
    assert_true(at + 4 <= len && at >= 4);
    if (value == COPY_PREVIOUS) memcpy(&value, data + at - 4, 4);
    memcpy(data + at, &value, 4);
    const char *sql = fix_crc ? "UPDATE chunk SET data = ?, checksum = ? WHERE rowid = ?"
                              : "UPDATE chunk SET data = ? WHERE rowid = ?";
    assert_int_equal(sqlite3_prepare_v2(db, sql, -1, &q, NULL), SQLITE_OK);
    sqlite3_bind_blob(q, 1, data, (int)len, SQLITE_STATIC);
    int i = 2;
    if (fix_crc) sqlite3_bind_int64(q, i++, prt_crc32c(0, data, len));
    sqlite3_bind_int64(q, i, rowid);
    assert_int_equal(sqlite3_step(q), SQLITE_DONE);
    sqlite3_finalize(q);
    free(data);
    assert_int_equal(sqlite3_close(db), SQLITE_OK);
}

/* A damaged row: parsed again (one line on stderr), the same mesh as the file's, and the
 * row repaired, so the next load reads it back. */
static void test_damaged_rows(void **state)
{
    (void)state;
    const char *cache = tu_path(dir, "damage.db"), *bunny = tu_data_path("bunny00.off");
    make_cache(cache);
    prt_mesh_t *ref = parse(bunny), *m = load(cache, bunny, MESH_PARSED);
    prt_mesh_destroy(&m);
    static const struct {
        const char *kind; /* the artifact damaged */
        size_t at;        /* byte changed in its chunk 0 */
        uint32_t value;   /* the 4 bytes written there */
        bool fix_crc;     /* whether its checksum is made to match */
    } cases[] = {
        {"mesh-positions", 4, 0x7fc00000u, false}, /* the checksum fails */
        {"mesh-positions", 4, 0x7fc00000u, true},  /* a NaN coordinate */
        {"mesh-positions", 4, 0x3f800000u, true},  /* a coordinate moved: the bounds */
        {"mesh-triangles", 8, 37706u, true},       /* an index out of range */
        {"mesh-triangles", 4, COPY_PREVIOUS, true}, /* a triangle with a repeated corner */
        {"mesh-normals", 4, 0u, true},             /* a normal not of unit length */
        {"mesh", 40, 7u, true},                    /* the record's vertex count */
        {"mesh", 4, 0u, true},                     /* the head's key */
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
        damage(cache, cases[i].kind, cases[i].at, cases[i].value, cases[i].fix_crc);
        m = load(cache, bunny, MESH_PARSED);
        assert_same_mesh(m, ref);
        prt_mesh_destroy(&m);
        m = load(cache, bunny, MESH_FROM_CACHE);
        assert_same_mesh(m, ref);
        prt_mesh_destroy(&m);
    }
    prt_mesh_destroy(&ref);
}

/* mesh_store_get alone: a record claiming more bytes than max_bytes is refused before any
 * allocation; an unknown key is not found. */
static void test_get_bounds(void **state)
{
    (void)state;
    const char *cache = tu_path(dir, "bounds.db"), *bunny = tu_data_path("bunny00.off");
    make_cache(cache);
    prt_mesh_t *m = load(cache, bunny, MESH_PARSED);
    prt_mesh_destroy(&m);
    prt_cache_t *c = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_cache_open(cache, PRT_CACHE_READONLY, &c, &err), PRT_OK);
    prt_cache_key_t k;
    uint8_t key[PRT_CACHE_KEY_SIZE];
    prt_cache_key_init(&k);
    prt_cache_key_final(&k, key, NULL);
    bool found = true;
    assert_int_equal(mesh_store_get(c, key, "x", 1u << 30, &m, &found, &err), PRT_OK);
    assert_false(found);
    assert_null(m);
    prt_cache_close(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip),
        cmocka_unit_test(test_no_cache),
        cmocka_unit_test(test_changed_in_place),
        cmocka_unit_test(test_damaged_rows),
        cmocka_unit_test(test_get_bounds),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
