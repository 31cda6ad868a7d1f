/* cache.c: the SQLite result store (format in docs/cache.md). */
#include "cache.h"
#include "crc32c.h"

#include <sqlite3.h>

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#define APPLICATION_ID 0x50525446 /* "PRTF": PRAGMA application_id of a cache file */
#define FORMAT_NAME "prtfarm cache"

/* The statements kept prepared, by role. */
enum {
    ST_BEGIN_READ,   /* BEGIN (deferred: a read snapshot) */
    ST_BEGIN_WRITE,  /* BEGIN IMMEDIATE (take the write lock now) */
    ST_COMMIT,       /* COMMIT */
    ST_ROLLBACK,     /* ROLLBACK */
    ST_ART_GET,      /* an artifact row by key */
    ST_ART_INSERT,   /* a new artifact row */
    ST_ART_STATS,    /* chunk rows and bytes of an artifact */
    ST_ART_ALL,      /* every artifact with its stats, in listing order */
    ST_ART_DELETE,   /* an artifact row */
    ST_ART_CHUNKS_DELETE, /* every chunk of an artifact */
    ST_CHUNK_GET,    /* one chunk's row */
    ST_CHUNK_PUT,    /* insert or replace one chunk */
    ST_CHUNK_DELETE, /* one chunk */
    ST_CHUNK_INDICES, /* the indices of an artifact's chunks, ascending */
    ST_CHUNK_ALL,    /* an artifact's chunks with data, ascending */
    ST_CHUNK_ROWS,   /* an artifact's chunks' rowids, lengths and checksums, ascending */
    ST_COUNT
};

static const char *const SQL[ST_COUNT] = {
    [ST_BEGIN_READ] = "BEGIN",
    [ST_BEGIN_WRITE] = "BEGIN IMMEDIATE",
    [ST_COMMIT] = "COMMIT",
    [ST_ROLLBACK] = "ROLLBACK",
    [ST_ART_GET] = "SELECT id, kind, settings, chunk_count, created, "
                   "(SELECT key FROM artifact NOT INDEXED WHERE id = a.id) "
                   "FROM artifact AS a WHERE key = ?1",
    [ST_ART_INSERT] = "INSERT INTO artifact(key, kind, settings, chunk_count, created) "
                      "VALUES (?1, ?2, ?3, ?4, ?5)",
    [ST_ART_STATS] = "SELECT count(*), coalesce(sum(length), 0) FROM chunk WHERE artifact = ?1",
    [ST_ART_ALL] = "SELECT a.id, a.key, a.kind, a.settings, a.chunk_count, a.created, "
                   "(SELECT count(*) FROM chunk c WHERE c.artifact = a.id), "
                   "(SELECT coalesce(sum(length), 0) FROM chunk c WHERE c.artifact = a.id) "
                   "FROM artifact a ORDER BY a.kind, a.created, a.key",
    [ST_ART_DELETE] = "DELETE FROM artifact WHERE id = ?1",
    [ST_ART_CHUNKS_DELETE] = "DELETE FROM chunk WHERE artifact = ?1",
    [ST_CHUNK_GET] = "SELECT length, checksum, data FROM chunk WHERE artifact = ?1 AND idx = ?2",
    [ST_CHUNK_PUT] = "INSERT OR REPLACE INTO chunk(artifact, idx, length, checksum, data) "
                     "VALUES (?1, ?2, ?3, ?4, ?5)",
    [ST_CHUNK_DELETE] = "DELETE FROM chunk WHERE artifact = ?1 AND idx = ?2",
    [ST_CHUNK_INDICES] = "SELECT idx FROM chunk WHERE artifact = ?1 ORDER BY idx",
    [ST_CHUNK_ALL] = "SELECT idx, length, checksum, data FROM chunk WHERE artifact = ?1 ORDER BY idx",
    [ST_CHUNK_ROWS] = "SELECT idx, rowid, length, checksum FROM chunk WHERE artifact = ?1 ORDER BY idx",
};

static const char SCHEMA[] =
    "PRAGMA application_id = 1347572806;\n"
    "CREATE TABLE meta (\n"
    "  name TEXT PRIMARY KEY NOT NULL,\n"
    "  value TEXT NOT NULL\n"
    ");\n"
    "INSERT INTO meta(name, value) VALUES ('format', 'prtfarm cache'), ('schema_version', '3');\n"
    "CREATE TABLE artifact (\n"
    "  id INTEGER PRIMARY KEY,\n"
    "  key BLOB NOT NULL UNIQUE,\n"
    "  kind TEXT NOT NULL,\n"
    "  settings TEXT NOT NULL,\n"
    "  chunk_count INTEGER NOT NULL,\n"
    "  created INTEGER NOT NULL\n"
    ");\n"
    "CREATE TABLE chunk (\n"
    "  artifact INTEGER NOT NULL REFERENCES artifact(id) ON DELETE CASCADE,\n"
    "  idx INTEGER NOT NULL,\n"
    "  length INTEGER NOT NULL,\n"
    "  checksum INTEGER NOT NULL,\n"
    "  data BLOB,\n"
    "  PRIMARY KEY (artifact, idx)\n"
    ");\n";

struct prt_cache {
    sqlite3 *db;                 /* the connection */
    char *path;                  /* the file name as given to prt_cache_open */
    bool readonly;               /* opened with PRT_CACHE_READONLY */
    sqlite3_stmt *st[ST_COUNT];  /* the prepared statements, by role */
    prt_err_t err;               /* the last error */
    char kind[PRT_CACHE_KIND_MAX + 1]; /* kind of the last prt_cache_artifact_get */
    char *settings;              /* settings of the last prt_cache_artifact_get (malloc) */
    bool damaged;                /* open found the file not a sound cache (set aside with
                                    PRT_CACHE_SET_ASIDE) */
    char notice[PRT_ERRMSG_MAX + 1100]; /* what open or heal set aside, "" if nothing */
    bool malformed;              /* a call found a page of the file malformed (SQLite's
                                    CORRUPT or NOTADB): prt_cache_heal sets it aside */
};

/* An artifact row as the chunk functions need it. */
typedef struct art_row {
    int64_t id;           /* its rowid */
    uint64_t chunk_count; /* chunks that make it complete */
} art_row_t;

/* ------------------------------------------------------------------------------------ */
/* Key builder. */

static void put_le64(uint8_t *p, uint64_t v)
{
    for (int i = 0; i < 8; i++) p[i] = (uint8_t)(v >> (8 * i));
}

static void key_tagged(prt_cache_key_t *key, char tag, const void *data, size_t len,
                       bool with_length)
{
    uint8_t head[9];
    head[0] = (uint8_t)tag;
    put_le64(head + 1, (uint64_t)len);
    prt_sha256_update(&key->sha, head, with_length ? 9 : 1);
    prt_sha256_update(&key->sha, data, len);
}

void prt_cache_key_init(prt_cache_key_t *key)
{
    prt_sha256_init(&key->sha);
    prt_cache_key_add_str(key, "prtfarm cache key v1");
}

void prt_cache_key_add_bytes(prt_cache_key_t *key, const void *data, size_t len)
{
    key_tagged(key, 'B', data, len, true);
}

void prt_cache_key_add_u64(prt_cache_key_t *key, uint64_t value)
{
    uint8_t b[8];
    put_le64(b, value);
    key_tagged(key, 'U', b, 8, false);
}

void prt_cache_key_add_f64(prt_cache_key_t *key, double value)
{
    uint64_t bits;
    if (value != value) bits = UINT64_C(0x7ff8000000000000);
    else if (value == 0) bits = 0;
    else memcpy(&bits, &value, sizeof bits);
    uint8_t b[8];
    put_le64(b, bits);
    key_tagged(key, 'F', b, 8, false);
}

void prt_cache_key_add_str(prt_cache_key_t *key, const char *text)
{
    if (!text) text = "";
    key_tagged(key, 'S', text, strlen(text), true);
}

void prt_cache_key_final(prt_cache_key_t *key, uint8_t out[PRT_CACHE_KEY_SIZE], char hex[65])
{
    prt_sha256_final(&key->sha, out);
    if (hex) prt_sha256_hex(out, hex);
}

/* ------------------------------------------------------------------------------------ */
/* Errors and small helpers. */

/* A database failure: PRT_ERR_CACHE "PATH: WHAT: sqlite's message". */
static prt_rc_t db_fail(prt_cache_t *self, const char *what)
{
    int code = sqlite3_errcode(self->db) & 0xff;
    if (code == SQLITE_CORRUPT || code == SQLITE_NOTADB) self->malformed = true;
    return prt_err_set(&self->err, PRT_ERR_CACHE, "%s: %s: %s", self->path, what,
                       sqlite3_errmsg(self->db));
}

static prt_rc_t readonly_fail(prt_cache_t *self)
{
    return prt_err_set(&self->err, PRT_ERR_ARG, "%s: the cache is open read-only", self->path);
}

static void key_hex(const uint8_t key[PRT_CACHE_KEY_SIZE], char hex[65])
{
    prt_sha256_hex(key, hex);
}

/* A short form of a key for messages: its first 16 hex digits. */
static const char *short_key(const uint8_t key[PRT_CACHE_KEY_SIZE], char buf[17])
{
    char hex[65];
    key_hex(key, hex);
    memcpy(buf, hex, 16);
    buf[16] = '\0';
    return buf;
}

static sqlite3_stmt *stmt(prt_cache_t *self, int which)
{
    sqlite3_stmt *s = self->st[which];
    sqlite3_reset(s);
    sqlite3_clear_bindings(s);
    return s;
}

/* Runs a statement that returns no row (BEGIN, COMMIT, a DELETE...). */
static prt_rc_t exec_stmt(prt_cache_t *self, sqlite3_stmt *s, const char *what)
{
    int rc = sqlite3_step(s);
    sqlite3_reset(s);
    if (rc != SQLITE_DONE) return db_fail(self, what);
    return PRT_OK;
}

static prt_rc_t txn_begin(prt_cache_t *self, bool write)
{
    return exec_stmt(self, stmt(self, write ? ST_BEGIN_WRITE : ST_BEGIN_READ),
                     write ? "cannot begin a write transaction" : "cannot begin a read");
}

/* Ends the open transaction: COMMIT when rc is PRT_OK (returning its failure), otherwise
 * ROLLBACK, keeping the message of rc. Returns the final code. */
static prt_rc_t txn_end(prt_cache_t *self, prt_rc_t rc)
{
    if (rc == PRT_OK) {
        rc = exec_stmt(self, stmt(self, ST_COMMIT), "cannot commit");
        if (rc == PRT_OK) return PRT_OK;
    }
    if (sqlite3_get_autocommit(self->db) == 0) {
        sqlite3_stmt *s = stmt(self, ST_ROLLBACK);
        sqlite3_step(s);
        sqlite3_reset(s);
    }
    return rc;
}

static bool kind_ok(const char *kind)
{
    if (!kind) return false;
    size_t n = strlen(kind);
    if (n == 0 || n > PRT_CACHE_KIND_MAX) return false;
    for (size_t i = 0; i < n; i++)
        if (kind[i] < 0x21 || kind[i] > 0x7e) return false;
    return true;
}

/* Looks up key's row; *found false when absent. A row of the wrong shape is PRT_ERR_CACHE.
 * When info is not NULL it also gets the kind, settings (copied into self) and created time;
 * the chunk statistics are left to the caller. */
static prt_rc_t art_lookup(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                           art_row_t *row, prt_cache_artifact_t *info, bool *found)
{
    char sk[17];
    prt_rc_t rc = PRT_OK;
    *found = false;
    sqlite3_stmt *s = stmt(self, ST_ART_GET);
    sqlite3_bind_blob(s, 1, key, PRT_CACHE_KEY_SIZE, SQLITE_STATIC);
    int step = sqlite3_step(s);
    if (step == SQLITE_DONE) goto done;
    if (step != SQLITE_ROW) {
        rc = db_fail(self, "cannot read an artifact");
        goto done;
    }
    /* A damaged key index can lead to another artifact's row: its key, read from the table
     * itself (not the index), must be the one asked for. */
    const void *row_key = sqlite3_column_blob(s, 5);
    if (sqlite3_column_bytes(s, 5) != PRT_CACHE_KEY_SIZE ||
        memcmp(row_key, key, PRT_CACHE_KEY_SIZE) != 0) {
        rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: artifact %s: the key index leads to "
                         "another artifact's row (a damaged file)", self->path, short_key(key, sk));
        goto done;
    }
    int64_t count = sqlite3_column_int64(s, 3);
    if (sqlite3_column_type(s, 3) != SQLITE_INTEGER || sqlite3_column_type(s, 1) != SQLITE_TEXT ||
        count < 1 || count > (int64_t)PRT_CACHE_MAX_CHUNKS) {
        rc = prt_err_set(&self->err, PRT_ERR_CACHE,
                         "%s: artifact %s has a corrupt row (kind or chunk_count)", self->path,
                         short_key(key, sk));
        goto done;
    }
    row->id = sqlite3_column_int64(s, 0);
    row->chunk_count = (uint64_t)count;
    if (info) {
        const unsigned char *settings = sqlite3_column_text(s, 2);
        char *copy = strdup(settings ? (const char *)settings : "");
        if (!copy) {
            rc = prt_err_set(&self->err, PRT_ERR_NOMEM, "%s: out of memory", self->path);
            goto done;
        }
        free(self->settings);
        self->settings = copy;
        snprintf(self->kind, sizeof self->kind, "%s", (const char *)sqlite3_column_text(s, 1));
        memset(info, 0, sizeof *info);
        memcpy(info->key, key, PRT_CACHE_KEY_SIZE);
        key_hex(key, info->key_hex);
        info->kind = self->kind;
        info->settings = self->settings;
        info->chunk_count = row->chunk_count;
        info->created = sqlite3_column_int64(s, 4);
    }
    *found = true;
done:
    sqlite3_reset(s);
    return rc;
}

/* Looks up key and fails with PRT_ERR_ARG when it is not there. */
static prt_rc_t art_require(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                            art_row_t *row)
{
    bool found;
    prt_rc_t rc = art_lookup(self, key, row, NULL, &found);
    if (rc != PRT_OK) return rc;
    if (!found) {
        char hex[65];
        key_hex(key, hex);
        return prt_err_set(&self->err, PRT_ERR_ARG, "%s: no artifact with key %s", self->path,
                           hex);
    }
    return PRT_OK;
}

/* Checks the chunk row whose length, checksum and data are columns c, c+1, c+2 of s. Returns
 * true and its bytes when it is sound; otherwise false and a reason in why. */
static bool chunk_check(sqlite3_stmt *s, int c, const void **data, size_t *length, char *why,
                        size_t why_cap)
{
    if (sqlite3_column_type(s, c) != SQLITE_INTEGER || sqlite3_column_int64(s, c) < 0) {
        snprintf(why, why_cap, "its recorded length is not a count");
        return false;
    }
    int64_t want = sqlite3_column_int64(s, c);
    if (sqlite3_column_type(s, c + 1) != SQLITE_INTEGER || sqlite3_column_int64(s, c + 1) < 0 ||
        sqlite3_column_int64(s, c + 1) > UINT32_MAX) {
        snprintf(why, why_cap, "its checksum is not a 32-bit integer");
        return false;
    }
    uint32_t sum = (uint32_t)sqlite3_column_int64(s, c + 1);
    int type = sqlite3_column_type(s, c + 2);
    if (type == SQLITE_NULL) {
        snprintf(why, why_cap, "its data is NULL");
        return false;
    }
    if (type != SQLITE_BLOB) {
        snprintf(why, why_cap, "its data is not a blob");
        return false;
    }
    const void *bytes = sqlite3_column_blob(s, c + 2);
    int have = sqlite3_column_bytes(s, c + 2);
    if ((int64_t)have != want) {
        snprintf(why, why_cap, "its data is %d bytes, %lld recorded", have, (long long)want);
        return false;
    }
    if (prt_crc32c(0, bytes, (size_t)have) != sum) {
        snprintf(why, why_cap, "checksum mismatch");
        return false;
    }
    static const uint8_t empty = 0;
    *data = bytes ? bytes : &empty;
    *length = (size_t)have;
    return true;
}

/* ------------------------------------------------------------------------------------ */
/* Open and close. */

/* Runs sql (no row expected) on db; returns the SQLite code. */
static int exec_sql(sqlite3 *db, const char *sql)
{
    return sqlite3_exec(db, sql, NULL, NULL, NULL);
}

/* Reads meta's value for name into buf; *found false when there is no such row. */
static int meta_get(sqlite3 *db, const char *name, char *buf, size_t cap, bool *found)
{
    sqlite3_stmt *s = NULL;
    *found = false;
    buf[0] = '\0';
    int rc = sqlite3_prepare_v2(db, "SELECT value FROM meta WHERE name = ?1", -1, &s, NULL);
    if (rc != SQLITE_OK) return rc;
    sqlite3_bind_text(s, 1, name, -1, SQLITE_STATIC);
    rc = sqlite3_step(s);
    if (rc == SQLITE_ROW) {
        const unsigned char *v = sqlite3_column_text(s, 0);
        snprintf(buf, cap, "%s", v ? (const char *)v : "");
        *found = true;
        rc = SQLITE_OK;
    } else if (rc == SQLITE_DONE) {
        rc = SQLITE_OK;
    }
    sqlite3_finalize(s);
    return rc;
}

/* Counts the schema objects of db (*objects) and whether a table "meta" is among them. */
static int schema_probe(sqlite3 *db, int64_t *objects, bool *has_meta)
{
    sqlite3_stmt *s = NULL;
    int rc = sqlite3_prepare_v2(db,
                                "SELECT count(*), coalesce(sum(type = 'table' AND name = 'meta'), 0) "
                                "FROM sqlite_master",
                                -1, &s, NULL);
    if (rc != SQLITE_OK) return rc;
    rc = sqlite3_step(s);
    if (rc == SQLITE_ROW) {
        *objects = sqlite3_column_int64(s, 0);
        *has_meta = sqlite3_column_int64(s, 1) > 0;
        rc = SQLITE_OK;
    }
    sqlite3_finalize(s);
    return rc;
}

/* Checks the meta table of an existing cache: the format name and the schema version. */
static prt_rc_t check_meta(prt_cache_t *self, prt_err_t *err)
{
    char value[64];
    bool found;
    self->damaged = true; /* until a version is read: anything short of one is garbage */
    int rc = meta_get(self->db, "format", value, sizeof value, &found);
    if (rc != SQLITE_OK)
        return prt_err_set(err, PRT_ERR_CACHE, "%s is not a prtfarm cache (%s)", self->path,
                           sqlite3_errmsg(self->db));
    if (!found || strcmp(value, FORMAT_NAME) != 0)
        return prt_err_set(err, PRT_ERR_CACHE, "%s is not a prtfarm cache (its meta table has no "
                           "format '" FORMAT_NAME "')", self->path);
    rc = meta_get(self->db, "schema_version", value, sizeof value, &found);
    if (rc != SQLITE_OK) return prt_err_set(err, PRT_ERR_CACHE, "%s: cannot read the schema "
                                            "version: %s", self->path, sqlite3_errmsg(self->db));
    if (!found)
        return prt_err_set(err, PRT_ERR_CACHE, "%s: cache has no schema version", self->path);
    long version = 0;
    bool digits = value[0] != '\0' && strlen(value) <= 9;
    for (const char *p = value; *p && digits; p++) {
        if (*p < '0' || *p > '9') digits = false;
        else version = version * 10 + (*p - '0');
    }
    if (!digits || version < 1)
        return prt_err_set(err, PRT_ERR_CACHE, "%s: unknown cache schema version '%s'",
                           self->path, value);
    self->damaged = false; /* a version, older or newer: refused as such, not set aside */
    if (version > PRT_CACHE_SCHEMA_VERSION)
        return prt_err_set(err, PRT_ERR_CACHE, "%s: cache schema version %ld is newer than this "
                           "program's %d; use a newer prtfarm", self->path, version,
                           PRT_CACHE_SCHEMA_VERSION);
    if (version != PRT_CACHE_SCHEMA_VERSION)
        return prt_err_set(err, PRT_ERR_CACHE, "%s: cache schema version %ld is older than this "
                           "program's %d (%s); re-bake into a new cache file", self->path,
                           version, PRT_CACHE_SCHEMA_VERSION,
                           version == 1 ? "its chunks carry SHA-256 checksums, now CRC-32C"
                                        : "it holds transfer matrices, now the occlusion's "
                                          "coefficients");
    return PRT_OK;
}

/* Creates the schema in the empty database, unless another process just did. */
static prt_rc_t create_schema(prt_cache_t *self, prt_err_t *err)
{
    if (exec_sql(self->db, "BEGIN IMMEDIATE") != SQLITE_OK)
        return prt_err_set(err, PRT_ERR_CACHE, "%s: cannot create the cache: %s", self->path,
                           sqlite3_errmsg(self->db));
    int64_t objects = 0;
    bool has_meta = false;
    int rc = schema_probe(self->db, &objects, &has_meta);
    if (rc == SQLITE_OK && objects == 0) rc = exec_sql(self->db, SCHEMA);
    if (rc == SQLITE_OK) rc = exec_sql(self->db, "COMMIT");
    if (rc != SQLITE_OK) {
        prt_rc_t r = prt_err_set(err, PRT_ERR_CACHE, "%s: cannot create the cache: %s",
                                 self->path, sqlite3_errmsg(self->db));
        exec_sql(self->db, "ROLLBACK");
        return r;
    }
    return PRT_OK;
}

/* Checks prt_cache_open's arguments. */
static prt_rc_t open_args(const char *path, unsigned flags, prt_err_t *err)
{
    if (!path || !*path) return prt_err_set(err, PRT_ERR_ARG, "cache: no file name");
    if ((flags & PRT_CACHE_CREATE) && (flags & PRT_CACHE_READONLY))
        return prt_err_set(err, PRT_ERR_ARG, "%s: a cache cannot be both created and read-only",
                           path);
    if ((flags & PRT_CACHE_SET_ASIDE) && !(flags & PRT_CACHE_CREATE))
        return prt_err_set(err, PRT_ERR_ARG, "%s: a cache is set aside only to create a new one",
                           path);
    if (flags & ~(PRT_CACHE_CREATE | PRT_CACHE_READONLY | PRT_CACHE_SET_ASIDE))
        return prt_err_set(err, PRT_ERR_ARG, "%s: unknown cache open flags 0x%x", path, flags);
    return PRT_OK;
}

/* Opens self's connection to self->path: read-only, or read-write (and created with
 * PRT_CACHE_CREATE), with extended result codes and the busy timeout. */
static prt_rc_t open_db(prt_cache_t *self, unsigned flags, prt_err_t *err)
{
    int oflags = self->readonly ? SQLITE_OPEN_READONLY
                                : SQLITE_OPEN_READWRITE | ((flags & PRT_CACHE_CREATE) ? SQLITE_OPEN_CREATE : 0);
    int rc = sqlite3_open_v2(self->path, &self->db, oflags, NULL);
    if (rc != SQLITE_OK)
        return prt_err_set(err, PRT_ERR_CACHE, "%s: cannot open the cache: %s", self->path,
                           self->db ? sqlite3_errmsg(self->db) : sqlite3_errstr(rc));
    sqlite3_extended_result_codes(self->db, 1);
    sqlite3_busy_timeout(self->db, PRT_CACHE_BUSY_TIMEOUT_MS);
    return PRT_OK;
}

/* Refuses a file shorter than its pages (cut off): PRAGMA page_count times page_size against
 * its length, when no WAL holds pages of it (a WAL's pages may lie past the file's end). */
static prt_rc_t check_length(prt_cache_t *self, prt_err_t *err)
{
    char wal[4096];
    struct stat f, w;
    snprintf(wal, sizeof wal, "%s-wal", self->path);
    if (stat(self->path, &f) != 0 || (stat(wal, &w) == 0 && w.st_size > 0)) return PRT_OK;
    sqlite3_stmt *s = NULL;
    int64_t pages = 0, size = 0;
    if (sqlite3_prepare_v2(self->db, "SELECT page_count, page_size FROM pragma_page_count, "
                           "pragma_page_size", -1, &s, NULL) == SQLITE_OK &&
        sqlite3_step(s) == SQLITE_ROW) {
        pages = sqlite3_column_int64(s, 0);
        size = sqlite3_column_int64(s, 1);
    }
    sqlite3_finalize(s);
    if ((int64_t)f.st_size >= pages * size) return PRT_OK;
    self->damaged = true;
    return prt_err_set(err, PRT_ERR_CACHE, "%s is not a prtfarm cache (cut off: %lld of its %lld "
                       "bytes)", self->path, (long long)f.st_size, (long long)(pages * size));
}

/* Makes sure the open database is a cache of this program's schema: a new or empty file gets
 * the schema (with PRT_CACHE_CREATE), any other file without the meta table is refused, and
 * the meta table is checked (check_meta). */
static prt_rc_t open_schema(prt_cache_t *self, unsigned flags, prt_err_t *err)
{
    int64_t objects = 0;
    bool has_meta = false;
    int rc = schema_probe(self->db, &objects, &has_meta);
    if (rc != SQLITE_OK) {
        self->damaged = (rc & 0xff) == SQLITE_NOTADB || (rc & 0xff) == SQLITE_CORRUPT;
        if ((rc & 0xff) == SQLITE_NOTADB)
            return prt_err_set(err, PRT_ERR_CACHE, "%s is not a prtfarm cache (%s)", self->path,
                               sqlite3_errmsg(self->db));
        return prt_err_set(err, PRT_ERR_CACHE, "%s: cannot read the cache: %s", self->path,
                           sqlite3_errmsg(self->db));
    }
    if (!has_meta) {
        self->damaged = objects != 0;
        if (objects != 0 || !(flags & PRT_CACHE_CREATE))
            return prt_err_set(err, PRT_ERR_CACHE, "%s is not a prtfarm cache (%s)", self->path,
                               objects ? "it has no meta table" : "empty database");
        /* A new (or empty) file: 8 KiB pages (docs/cache.md says why), then WAL, so the
         * schema is written through the WAL. */
        if (exec_sql(self->db, "PRAGMA page_size = 8192") != SQLITE_OK ||
            exec_sql(self->db, "PRAGMA journal_mode = WAL") != SQLITE_OK)
            return prt_err_set(err, PRT_ERR_CACHE, "%s: cannot set WAL mode: %s", self->path,
                               sqlite3_errmsg(self->db));
        prt_rc_t r = create_schema(self, err);
        if (r != PRT_OK) return r;
    } else {
        prt_rc_t r = check_length(self, err);
        if (r != PRT_OK) return r;
    }
    return check_meta(self, err);
}

/* The connection's modes (WAL and synchronous NORMAL when writable, foreign keys) and the
 * prepared statements. */
static prt_rc_t open_statements(prt_cache_t *self, prt_err_t *err)
{
    if (!self->readonly) {
        if (exec_sql(self->db, "PRAGMA journal_mode = WAL") != SQLITE_OK ||
            exec_sql(self->db, "PRAGMA synchronous = NORMAL") != SQLITE_OK)
            return prt_err_set(err, PRT_ERR_CACHE, "%s: cannot set WAL mode: %s", self->path,
                               sqlite3_errmsg(self->db));
    }
    exec_sql(self->db, "PRAGMA foreign_keys = ON");
    for (int i = 0; i < ST_COUNT; i++) {
        if (sqlite3_prepare_v3(self->db, SQL[i], -1, SQLITE_PREPARE_PERSISTENT, &self->st[i],
                               NULL) != SQLITE_OK) {
            self->damaged = true;
            return prt_err_set(err, PRT_ERR_CACHE, "%s is not a prtfarm cache (damaged schema: %s)",
                               self->path, sqlite3_errmsg(self->db));
        }
    }
    return PRT_OK;
}

/* One attempt of prt_cache_open; *damaged tells whether a failure was the file's garbage. */
static prt_rc_t open_once(const char *path, unsigned flags, prt_cache_t **out, bool *damaged,
                          prt_err_t *err)
{
    *damaged = false;
    prt_cache_t *self = calloc(1, sizeof *self);
    if (!self) return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
    prt_rc_t r = PRT_OK;
    self->path = strdup(path);
    if (!self->path) {
        r = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
        goto fail;
    }
    self->readonly = (flags & PRT_CACHE_READONLY) != 0;
    if ((r = open_db(self, flags, err)) != PRT_OK || (r = open_schema(self, flags, err)) != PRT_OK ||
        (r = open_statements(self, err)) != PRT_OK)
        goto fail;
    *out = self;
    return PRT_OK;
fail:
    *damaged = self->damaged;
    prt_cache_close(&self);
    return r;
}

prt_rc_t prt_cache_set_aside(const char *path, char *moved, size_t cap, prt_err_t *err)
{
    char side[4096], from[4096], to[4096 + 8];
    struct stat st;
    for (int n = 1; n < 1000; n++) {
        snprintf(side, sizeof side, "%s.corrupt-%d", path, n);
        if (stat(side, &st) != 0) break;
    }
    if (rename(path, side) != 0)
        return prt_err_set(err, PRT_ERR_CACHE, "%s: cannot set the damaged cache aside as %s: "
                           "%s", path, side, strerror(errno));
    static const char *const sides[] = {"-wal", "-shm", "-journal"};
    for (size_t i = 0; i < sizeof sides / sizeof *sides; i++) {
        snprintf(from, sizeof from, "%s%s", path, sides[i]);
        snprintf(to, sizeof to, "%s%s", side, sides[i]);
        if (stat(from, &st) == 0) rename(from, to);
    }
    if (moved && cap) snprintf(moved, cap, "%s", side);
    return PRT_OK;
}

/* ------------------------------------------------------------------------------------ */
/* Healing: a malformed file set aside, what it still holds copied into a new one. */

bool prt_cache_malformed(const prt_cache_t *self)
{
    return self && self->malformed;
}

/* An artifact copied from a set-aside file. */
typedef struct heal_art {
    int64_t id;          /* its rowid, the same in both files */
    int64_t chunk_count; /* its chunk count */
} heal_art_t;

/* Copies the sound artifact rows of old into self (inside its write transaction), their ids
 * and chunk counts into *arts (malloc'd, *count of them); the walk ends at the first row that
 * does not read. Fails only when self cannot be written. */
static prt_rc_t heal_artifacts(prt_cache_t *self, sqlite3 *old, heal_art_t **arts, size_t *count)
{
    sqlite3_stmt *q = NULL, *ins = NULL;
    size_t cap = 0;
    prt_rc_t rc = PRT_OK;
    if (sqlite3_prepare_v2(old, "SELECT id, key, kind, settings, chunk_count, created FROM "
                           "artifact", -1, &q, NULL) != SQLITE_OK)
        goto done; /* no artifact table to read: nothing to copy */
    if (sqlite3_prepare_v2(self->db, "INSERT OR IGNORE INTO artifact(id, key, kind, settings, "
                           "chunk_count, created) VALUES (?1, ?2, ?3, ?4, ?5, ?6)", -1, &ins,
                           NULL) != SQLITE_OK) {
        rc = db_fail(self, "cannot copy an artifact");
        goto done;
    }
    while (sqlite3_step(q) == SQLITE_ROW) {
        const char *kind = (const char *)sqlite3_column_text(q, 2);
        const unsigned char *settings = sqlite3_column_text(q, 3);
        int64_t id = sqlite3_column_int64(q, 0), n = sqlite3_column_int64(q, 4);
        if (sqlite3_column_type(q, 0) != SQLITE_INTEGER || sqlite3_column_type(q, 1) != SQLITE_BLOB ||
            sqlite3_column_bytes(q, 1) != PRT_CACHE_KEY_SIZE || !kind_ok(kind) ||
            sqlite3_column_type(q, 4) != SQLITE_INTEGER || n < 1 || n > (int64_t)PRT_CACHE_MAX_CHUNKS)
            continue;
        if (*count == cap) {
            heal_art_t *p = realloc(*arts, (cap = cap ? 2 * cap : 8) * sizeof *p);
            if (!p) {
                rc = prt_err_set(&self->err, PRT_ERR_NOMEM, "%s: out of memory", self->path);
                break;
            }
            *arts = p;
        }
        sqlite3_reset(ins);
        sqlite3_bind_int64(ins, 1, id);
        sqlite3_bind_blob(ins, 2, sqlite3_column_blob(q, 1), PRT_CACHE_KEY_SIZE, SQLITE_TRANSIENT);
        sqlite3_bind_text(ins, 3, kind, -1, SQLITE_TRANSIENT);
        sqlite3_bind_text(ins, 4, settings ? (const char *)settings : "", -1, SQLITE_TRANSIENT);
        sqlite3_bind_int64(ins, 5, n);
        sqlite3_bind_int64(ins, 6, sqlite3_column_int64(q, 5));
        if (sqlite3_step(ins) != SQLITE_DONE) {
            rc = db_fail(self, "cannot copy an artifact");
            break;
        }
        if (sqlite3_changes(self->db) == 1) (*arts)[(*count)++] = (heal_art_t){id, n};
    }
done:
    sqlite3_finalize(q);
    sqlite3_finalize(ins);
    return rc;
}

/* Whether the chunk row of q (artifact, idx in columns 0, 1) names a chunk of a copied
 * artifact. */
static bool heal_belongs(sqlite3_stmt *q, const heal_art_t *arts, size_t count)
{
    int64_t art = sqlite3_column_int64(q, 0), idx = sqlite3_column_int64(q, 1);
    if (sqlite3_column_type(q, 0) != SQLITE_INTEGER || sqlite3_column_type(q, 1) != SQLITE_INTEGER)
        return false;
    for (size_t i = 0; i < count; i++)
        if (arts[i].id == art) return idx >= 0 && idx < arts[i].chunk_count;
    return false;
}

/* Copies every chunk of old that reads and is sound into self (inside its write
 * transaction), row by row through the table's rowids, so a damaged page loses only the rows
 * it holds; *kept counts the chunks copied, *lost the rows that did not read or were not
 * sound. */
static prt_rc_t heal_chunks(prt_cache_t *self, sqlite3 *old, const heal_art_t *arts,
                            size_t count, uint64_t *kept, uint64_t *lost)
{
    sqlite3_stmt *q = NULL, *ins = NULL;
    int64_t last = 1024;
    prt_rc_t rc = PRT_OK;
    for (size_t i = 0; i < count; i++) last += 4 * arts[i].chunk_count;
    if (count == 0 || sqlite3_prepare_v2(old, "SELECT max(rowid) FROM chunk", -1, &q, NULL))
        goto done;
    if (sqlite3_step(q) == SQLITE_ROW) last = sqlite3_column_int64(q, 0); /* else the bound */
    sqlite3_finalize(q);
    if (sqlite3_prepare_v2(old, "SELECT artifact, idx, length, checksum, data FROM chunk WHERE "
                           "rowid = ?1", -1, &q, NULL) != SQLITE_OK)
        goto done;
    if (sqlite3_prepare_v2(self->db, SQL[ST_CHUNK_PUT], -1, &ins, NULL) != SQLITE_OK) {
        rc = db_fail(self, "cannot copy a chunk");
        goto done;
    }
    for (int64_t r = 1; r <= last; r++) {
        const void *d;
        size_t len;
        char why[128];
        sqlite3_reset(q);
        sqlite3_bind_int64(q, 1, r);
        int step = sqlite3_step(q);
        if (step == SQLITE_DONE) continue; /* no such row */
        if (step != SQLITE_ROW || !heal_belongs(q, arts, count) ||
            !chunk_check(q, 2, &d, &len, why, sizeof why)) {
            (*lost)++;
            continue;
        }
        sqlite3_reset(ins);
        for (int c = 0; c < 4; c++) sqlite3_bind_int64(ins, c + 1, sqlite3_column_int64(q, c));
        sqlite3_bind_blob64(ins, 5, d, (sqlite3_uint64)len, SQLITE_STATIC);
        if (sqlite3_step(ins) != SQLITE_DONE) {
            rc = db_fail(self, "cannot copy a chunk");
            break;
        }
        (*kept)++;
    }
done:
    sqlite3_finalize(q);
    sqlite3_finalize(ins);
    return rc;
}

/* Copies what the set-aside file at side still holds into self, in one transaction, and
 * counts the chunks kept and lost. A side that does not open or read gives nothing. */
static prt_rc_t heal_copy(prt_cache_t *self, const char *side, uint64_t *kept, uint64_t *lost)
{
    sqlite3 *old = NULL;
    heal_art_t *arts = NULL;
    size_t count = 0;
    *kept = *lost = 0;
    if (sqlite3_open_v2(side, &old, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
        sqlite3_close(old);
        return PRT_OK;
    }
    prt_rc_t rc = txn_begin(self, true);
    if (rc == PRT_OK) rc = heal_artifacts(self, old, &arts, &count);
    if (rc == PRT_OK) rc = heal_chunks(self, old, arts, count, kept, lost);
    rc = txn_end(self, rc);
    if (rc != PRT_OK) *kept = 0;
    free(arts);
    sqlite3_close(old);
    return rc;
}

/* The notice of a file set aside for reason as side, with what was copied from it. */
static void heal_notice(prt_cache_t *self, const char *reason, const char *side, uint64_t kept,
                        uint64_t lost)
{
    char copied[96] = "", unread[64] = "";
    if (kept)
        snprintf(copied, sizeof copied, " with the %llu sound chunks it held",
                 (unsigned long long)kept);
    if (kept && lost)
        snprintf(unread, sizeof unread, " (%llu rows did not read)", (unsigned long long)lost);
    snprintf(self->notice, sizeof self->notice,
             "%.*s; set aside as %.*s, a new cache started%s%s",
             PRT_ERRMSG_MAX, reason, 880, side, copied, unread);
}

prt_rc_t prt_cache_heal(prt_cache_t *self, uint64_t *kept, uint64_t *lost)
{
    char reason[PRT_ERRMSG_MAX + 64], side[1024];
    uint64_t k = 0, l = 0;
    const char *why = self->err.msg;
    size_t n = strlen(self->path);
    if (!strncmp(why, self->path, n) && !strncmp(why + n, ": ", 2)) why += n + 2;
    snprintf(reason, sizeof reason, "%s is malformed (%s)", self->path, why);
    prt_err_clear(&self->err);
    if (self->readonly) return readonly_fail(self);
    for (int i = 0; i < ST_COUNT; i++) {
        sqlite3_finalize(self->st[i]);
        self->st[i] = NULL;
    }
    sqlite3_close(self->db);
    self->db = NULL;
    prt_cache_t *fresh = NULL;
    bool damaged;
    prt_rc_t rc = prt_cache_set_aside(self->path, side, sizeof side, &self->err);
    if (rc == PRT_OK) rc = open_once(self->path, PRT_CACHE_CREATE, &fresh, &damaged, &self->err);
    if (rc != PRT_OK) return rc;
    self->db = fresh->db; /* self takes the new file's connection and statements */
    memcpy(self->st, fresh->st, sizeof self->st);
    fresh->db = NULL;
    memset(fresh->st, 0, sizeof fresh->st);
    prt_cache_close(&fresh);
    self->malformed = false;
    rc = heal_copy(self, side, &k, &l);
    heal_notice(self, reason, side, k, l);
    if (kept) *kept = k;
    if (lost) *lost = l;
    return rc;
}


prt_rc_t prt_cache_open(const char *path, unsigned flags, prt_cache_t **out, prt_err_t *err)
{
    *out = NULL;
    prt_err_clear(err);
    prt_rc_t r = open_args(path, flags, err);
    if (r != PRT_OK) return r;
    bool damaged;
    prt_err_t first = {0};
    r = open_once(path, flags & ~PRT_CACHE_SET_ASIDE, out, &damaged, &first);
    if (r != PRT_OK && damaged && (flags & PRT_CACHE_SET_ASIDE)) {
        char side[1024];
        if ((r = prt_cache_set_aside(path, side, sizeof side, err)) != PRT_OK) return r;
        if ((r = open_once(path, flags & ~PRT_CACHE_SET_ASIDE, out, &damaged, err)) != PRT_OK)
            return r;
        uint64_t kept, lost;
        if ((r = heal_copy(*out, side, &kept, &lost)) != PRT_OK) {
            if (err) *err = (*out)->err;
            prt_cache_close(out);
            return r;
        }
        heal_notice(*out, first.msg, side, kept, lost);
        return PRT_OK;
    }
    if (r != PRT_OK && err) *err = first;
    return r;
}

const char *prt_cache_notice(const prt_cache_t *self)
{
    return self ? self->notice : "";
}

void prt_cache_close(prt_cache_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_cache_t *self = *self_p;
    for (int i = 0; i < ST_COUNT; i++) sqlite3_finalize(self->st[i]);
    sqlite3_close(self->db);
    free(self->path);
    free(self->settings);
    free(self);
    *self_p = NULL;
}

const char *prt_cache_errmsg(const prt_cache_t *self)
{
    return self ? self->err.msg : "no cache";
}

/* ------------------------------------------------------------------------------------ */
/* Artifacts. */

prt_rc_t prt_cache_artifact_put(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                const char *kind, const char *settings, uint64_t chunk_count,
                                bool *created)
{
    char sk[17];
    prt_err_clear(&self->err);
    if (created) *created = false;
    if (self->readonly) return readonly_fail(self);
    if (!kind_ok(kind))
        return prt_err_set(&self->err, PRT_ERR_ARG, "%s: artifact kind must be 1..%d printable "
                           "characters", self->path, PRT_CACHE_KIND_MAX);
    if (chunk_count < 1 || chunk_count > PRT_CACHE_MAX_CHUNKS)
        return prt_err_set(&self->err, PRT_ERR_ARG, "%s: chunk count %llu is outside 1..%u",
                           self->path, (unsigned long long)chunk_count, PRT_CACHE_MAX_CHUNKS);
    prt_rc_t rc = txn_begin(self, true);
    if (rc != PRT_OK) return rc;
    sqlite3_stmt *s = stmt(self, ST_ART_GET);
    sqlite3_bind_blob(s, 1, key, PRT_CACHE_KEY_SIZE, SQLITE_STATIC);
    int step = sqlite3_step(s);
    if (step == SQLITE_ROW) {
        const unsigned char *old_kind = sqlite3_column_text(s, 1);
        int64_t old_count = sqlite3_column_int64(s, 3);
        if (!old_kind || strcmp((const char *)old_kind, kind) != 0 ||
            old_count != (int64_t)chunk_count)
            rc = prt_err_set(&self->err, PRT_ERR_CACHE,
                             "%s: artifact %s is stored as kind '%s' with %lld chunks, not '%s' "
                             "with %llu (its key misses a setting)",
                             self->path, short_key(key, sk), old_kind ? (const char *)old_kind : "",
                             (long long)old_count, kind, (unsigned long long)chunk_count);
        sqlite3_reset(s);
    } else if (step == SQLITE_DONE) {
        sqlite3_reset(s);
        s = stmt(self, ST_ART_INSERT);
        sqlite3_bind_blob(s, 1, key, PRT_CACHE_KEY_SIZE, SQLITE_STATIC);
        sqlite3_bind_text(s, 2, kind, -1, SQLITE_STATIC);
        sqlite3_bind_text(s, 3, settings ? settings : "", -1, SQLITE_STATIC);
        sqlite3_bind_int64(s, 4, (sqlite3_int64)chunk_count);
        sqlite3_bind_int64(s, 5, (sqlite3_int64)time(NULL));
        rc = exec_stmt(self, s, "cannot add an artifact");
        if (rc == PRT_OK && created) *created = true;
    } else {
        rc = db_fail(self, "cannot read an artifact");
        sqlite3_reset(s);
    }
    rc = txn_end(self, rc);
    if (rc != PRT_OK && created) *created = false;
    return rc;
}

prt_rc_t prt_cache_artifact_get(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                prt_cache_artifact_t *info, bool *found)
{
    prt_err_clear(&self->err);
    *found = false;
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    art_row_t row;
    bool have;
    rc = art_lookup(self, key, &row, info, &have);
    if (rc != PRT_OK || !have) return txn_end(self, rc);
    sqlite3_stmt *s = stmt(self, ST_ART_STATS);
    sqlite3_bind_int64(s, 1, row.id);
    if (sqlite3_step(s) == SQLITE_ROW) {
        info->chunks_present = (uint64_t)sqlite3_column_int64(s, 0);
        info->bytes = (uint64_t)sqlite3_column_int64(s, 1);
    } else {
        rc = db_fail(self, "cannot count chunks");
    }
    sqlite3_reset(s);
    rc = txn_end(self, rc);
    if (rc == PRT_OK) *found = true;
    return rc;
}

prt_rc_t prt_cache_artifact_delete(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                   bool *found)
{
    prt_err_clear(&self->err);
    *found = false;
    if (self->readonly) return readonly_fail(self);
    prt_rc_t rc = txn_begin(self, true);
    if (rc != PRT_OK) return rc;
    art_row_t row;
    rc = art_lookup(self, key, &row, NULL, found);
    const int which[2] = {ST_ART_CHUNKS_DELETE, ST_ART_DELETE}; /* the chunks first */
    for (int i = 0; i < 2 && rc == PRT_OK && *found; i++) {
        sqlite3_stmt *s = stmt(self, which[i]);
        sqlite3_bind_int64(s, 1, row.id);
        rc = exec_stmt(self, s, "cannot delete an artifact");
    }
    rc = txn_end(self, rc);
    if (rc != PRT_OK) *found = false;
    return rc;
}

prt_rc_t prt_cache_list(prt_cache_t *self, prt_cache_list_fn *fn, void *ctx)
{
    prt_err_clear(&self->err);
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    sqlite3_stmt *s = stmt(self, ST_ART_ALL);
    int step;
    while ((step = sqlite3_step(s)) == SQLITE_ROW) {
        prt_cache_artifact_t info;
        memset(&info, 0, sizeof info);
        const void *k = sqlite3_column_blob(s, 1);
        if (!k || sqlite3_column_bytes(s, 1) != PRT_CACHE_KEY_SIZE) continue; /* not ours */
        memcpy(info.key, k, PRT_CACHE_KEY_SIZE);
        key_hex(info.key, info.key_hex);
        const unsigned char *kind = sqlite3_column_text(s, 2);
        const unsigned char *settings = sqlite3_column_text(s, 3);
        info.kind = kind ? (const char *)kind : "";
        info.settings = settings ? (const char *)settings : "";
        int64_t count = sqlite3_column_int64(s, 4);
        info.chunk_count = count > 0 ? (uint64_t)count : 0;
        info.created = sqlite3_column_int64(s, 5);
        info.chunks_present = (uint64_t)sqlite3_column_int64(s, 6);
        info.bytes = (uint64_t)sqlite3_column_int64(s, 7);
        if (fn(ctx, &info) != 0) {
            step = SQLITE_DONE;
            break;
        }
    }
    if (step != SQLITE_DONE) rc = db_fail(self, "cannot list artifacts");
    sqlite3_reset(s);
    return txn_end(self, rc);
}

/* ------------------------------------------------------------------------------------ */
/* Chunks. */

/* Stores one chunk inside the open write transaction. *stored: whether it was written. */
static prt_rc_t put_locked(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                           const art_row_t *row, uint64_t index, const void *data, size_t length,
                           bool *stored)
{
    char sk[17];
    static const uint8_t empty = 0;
    *stored = false;
    if (index >= row->chunk_count)
        return prt_err_set(&self->err, PRT_ERR_ARG, "%s: chunk %llu of artifact %s is out of "
                           "range (it has %llu chunks)", self->path, (unsigned long long)index,
                           short_key(key, sk), (unsigned long long)row->chunk_count);
    if (length > 0 && !data)
        return prt_err_set(&self->err, PRT_ERR_ARG, "%s: chunk %llu has no data", self->path,
                           (unsigned long long)index);
    if (!data) data = &empty;
    uint32_t sum = prt_crc32c(0, data, length);

    sqlite3_stmt *s = stmt(self, ST_CHUNK_GET);
    sqlite3_bind_int64(s, 1, row->id);
    sqlite3_bind_int64(s, 2, (sqlite3_int64)index);
    int step = sqlite3_step(s);
    if (step == SQLITE_ROW) {
        const void *old;
        size_t old_len;
        char why[128];
        if (chunk_check(s, 0, &old, &old_len, why, sizeof why)) {
            bool same = old_len == length && memcmp(old, data, length) == 0;
            sqlite3_reset(s);
            if (same) return PRT_OK;
            return prt_err_set(&self->err, PRT_ERR_CACHE, "%s: chunk %llu of artifact %s differs "
                               "from the stored one (%zu bytes, stored %zu)", self->path,
                               (unsigned long long)index, short_key(key, sk), length, old_len);
        }
        /* The stored one is corrupt: replace it. */
    } else if (step != SQLITE_DONE) {
        prt_rc_t rc = db_fail(self, "cannot read a chunk");
        sqlite3_reset(s);
        return rc;
    }
    sqlite3_reset(s);

    s = stmt(self, ST_CHUNK_PUT);
    sqlite3_bind_int64(s, 1, row->id);
    sqlite3_bind_int64(s, 2, (sqlite3_int64)index);
    sqlite3_bind_int64(s, 3, (sqlite3_int64)length);
    sqlite3_bind_int64(s, 4, (sqlite3_int64)sum);
    if (sqlite3_bind_blob64(s, 5, data, (sqlite3_uint64)length, SQLITE_STATIC) != SQLITE_OK) {
        prt_rc_t rc = db_fail(self, "cannot bind a chunk");
        sqlite3_reset(s);
        return rc;
    }
    prt_rc_t rc = exec_stmt(self, s, "cannot store a chunk");
    sqlite3_clear_bindings(s);
    if (rc == PRT_OK) *stored = true;
    return rc;
}

prt_rc_t prt_cache_put_batch(prt_cache_t *self, const prt_cache_batch_t *batches, size_t count,
                             size_t *stored_count)
{
    prt_err_clear(&self->err);
    if (stored_count) *stored_count = 0;
    if (self->readonly) return readonly_fail(self);
    size_t total = 0;
    for (size_t a = 0; a < count; a++) total += batches[a].count;
    if (total == 0) return PRT_OK;
    prt_rc_t rc = txn_begin(self, true);
    if (rc != PRT_OK) return rc;
    size_t n = 0;
    for (size_t a = 0; rc == PRT_OK && a < count; a++) {
        const prt_cache_batch_t *bt = &batches[a];
        if (bt->count == 0) continue;
        art_row_t row;
        rc = art_require(self, bt->key, &row);
        for (size_t i = 0; rc == PRT_OK && i < bt->count; i++) {
            bool stored;
            rc = put_locked(self, bt->key, &row, bt->chunks[i].index, bt->chunks[i].data,
                            bt->chunks[i].length, &stored);
            n += stored;
        }
    }
    rc = txn_end(self, rc);
    if (rc == PRT_OK && stored_count) *stored_count = n;
    return rc;
}

/* prt_cache_read_all (fn NULL: chunk i into dst + i * chunk_size) and prt_cache_read_each
 * (fn given: every chunk into dst, then fn). */
static prt_rc_t read_chunks(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE], void *dst,
                            size_t chunk_size, size_t total, prt_cache_chunk_fn *fn, void *ctx)
{
    char sk[17];
    prt_err_clear(&self->err);
    if (chunk_size == 0 || (total > 0 && !dst))
        return prt_err_set(&self->err, PRT_ERR_ARG, "%s: bad read of artifact %s", self->path,
                           short_key(key, sk));
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    art_row_t row;
    bool found;
    sqlite3_blob *blob = NULL;
    sqlite3_stmt *s = NULL;
    rc = art_lookup(self, key, &row, NULL, &found);
    if (rc) goto done;
    uint64_t want = (total + chunk_size - 1) / chunk_size;
    if (!found || row.chunk_count != want) {
        rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: artifact %s %s", self->path,
                         short_key(key, sk), found ? "has another chunk count than the read asks"
                                                   : "is missing");
        goto done;
    }
    s = stmt(self, ST_CHUNK_ROWS);
    sqlite3_bind_int64(s, 1, row.id);
    uint64_t next = 0;
    int step;
    while ((step = sqlite3_step(s)) == SQLITE_ROW) {
        int64_t idx = sqlite3_column_int64(s, 0), rowid = sqlite3_column_int64(s, 1);
        int64_t len = sqlite3_column_int64(s, 2), sum = sqlite3_column_int64(s, 3);
        if (idx < 0 || (uint64_t)idx >= want) continue; /* out of range: never read */
        if ((uint64_t)idx != next) break;              /* chunk `next` is missing */
        size_t off = (size_t)idx * chunk_size, size = total - off < chunk_size ? total - off : chunk_size;
        uint8_t *to = (uint8_t *)dst + (fn ? 0 : off);
        if (sqlite3_column_type(s, 2) != SQLITE_INTEGER || len != (int64_t)size ||
            sqlite3_column_type(s, 3) != SQLITE_INTEGER || sum < 0 || sum > UINT32_MAX) {
            rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: chunk %llu of artifact %s is corrupt "
                             "(its length or checksum is not as recorded)", self->path,
                             (unsigned long long)idx, short_key(key, sk));
            goto done;
        }
        int r = blob ? sqlite3_blob_reopen(blob, rowid)
                     : sqlite3_blob_open(self->db, "main", "chunk", "data", rowid, 0, &blob);
        if (r == SQLITE_OK && sqlite3_blob_bytes(blob) != (int)size) r = SQLITE_MISMATCH;
        if (r == SQLITE_OK) r = sqlite3_blob_read(blob, to, (int)size, 0);
        if ((r & 0xff) == SQLITE_CORRUPT) self->malformed = true;
        if (r != SQLITE_OK || prt_crc32c(0, to, size) != (uint32_t)sum) {
            rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: chunk %llu of artifact %s is corrupt "
                             "(%s)", self->path, (unsigned long long)idx, short_key(key, sk),
                             r == SQLITE_OK ? "checksum mismatch" : "its data is not a blob of its length");
            goto done;
        }
        if (fn && (rc = fn(ctx, (uint64_t)idx, to, size)) != PRT_OK) goto done;
        next++;
    }
    if (step != SQLITE_ROW && step != SQLITE_DONE) {
        rc = db_fail(self, "cannot read chunks");
        goto done;
    }
    if (next != want)
        rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: chunk %llu of artifact %s is missing",
                         self->path, (unsigned long long)next, short_key(key, sk));
done:
    if (s) sqlite3_reset(s);
    if (blob) sqlite3_blob_close(blob);
    return txn_end(self, rc);
}

prt_rc_t prt_cache_read_all(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE], void *dst,
                            size_t chunk_size, size_t total)
{
    return read_chunks(self, key, dst, chunk_size, total, NULL, NULL);
}

prt_rc_t prt_cache_read_each(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE], void *buf,
                             size_t chunk_size, size_t total, prt_cache_chunk_fn *fn, void *ctx)
{
    if (!fn) return prt_err_set(&self->err, PRT_ERR_ARG, "%s: prt_cache_read_each without a function",
                                self->path);
    return read_chunks(self, key, buf, chunk_size, total, fn, ctx);
}

prt_rc_t prt_cache_get(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index,
                       void **data, size_t *length, prt_cache_chunk_state_t *state)
{
    char sk[17];
    prt_cache_chunk_state_t st = PRT_CACHE_CHUNK_ERROR;
    prt_err_clear(&self->err);
    *data = NULL;
    *length = 0;
    art_row_t row;
    bool found;
    prt_rc_t rc = art_lookup(self, key, &row, NULL, &found);
    if (rc != PRT_OK) goto done;
    if (!found || index >= row.chunk_count) {
        st = PRT_CACHE_CHUNK_MISSING;
        rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: chunk %llu of artifact %s is missing%s",
                         self->path, (unsigned long long)index, short_key(key, sk),
                         found ? " (out of range)" : " (no such artifact)");
        goto done;
    }
    sqlite3_stmt *s = stmt(self, ST_CHUNK_GET);
    sqlite3_bind_int64(s, 1, row.id);
    sqlite3_bind_int64(s, 2, (sqlite3_int64)index);
    int step = sqlite3_step(s);
    if (step == SQLITE_DONE) {
        st = PRT_CACHE_CHUNK_MISSING;
        rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: chunk %llu of artifact %s is missing",
                         self->path, (unsigned long long)index, short_key(key, sk));
    } else if (step != SQLITE_ROW) {
        rc = db_fail(self, "cannot read a chunk");
    } else {
        const void *bytes;
        size_t n;
        char why[128];
        if (!chunk_check(s, 0, &bytes, &n, why, sizeof why)) {
            st = PRT_CACHE_CHUNK_CORRUPT;
            rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: chunk %llu of artifact %s is corrupt "
                             "(%s): delete it to compute it again", self->path,
                             (unsigned long long)index, short_key(key, sk), why);
        } else {
            void *copy = malloc(n ? n : 1);
            if (!copy) {
                rc = prt_err_set(&self->err, PRT_ERR_NOMEM, "%s: out of memory for %zu bytes",
                                 self->path, n);
            } else {
                memcpy(copy, bytes, n);
                *data = copy;
                *length = n;
                st = PRT_CACHE_CHUNK_OK;
            }
        }
    }
    sqlite3_reset(s);
done:
    if (state) *state = st;
    return rc;
}

/* A growing list of chunk indices (the bad ones found by a scan). */
typedef struct index_list {
    uint64_t *items; /* the indices */
    size_t count;    /* how many */
    size_t cap;      /* allocated */
} index_list_t;

static bool index_list_push(index_list_t *l, uint64_t v)
{
    if (l->count == l->cap) {
        size_t cap = l->cap ? 2 * l->cap : 16;
        uint64_t *p = realloc(l->items, cap * sizeof *p);
        if (!p) return false;
        l->items = p;
        l->cap = cap;
    }
    l->items[l->count++] = v;
    return true;
}

/* Deletes the listed chunks of artifact id in one write transaction. */
static prt_rc_t delete_listed(prt_cache_t *self, int64_t id, const index_list_t *l)
{
    if (l->count == 0) return PRT_OK;
    prt_rc_t rc = txn_begin(self, true);
    if (rc != PRT_OK) return rc;
    for (size_t i = 0; rc == PRT_OK && i < l->count; i++) {
        sqlite3_stmt *s = stmt(self, ST_CHUNK_DELETE);
        sqlite3_bind_int64(s, 1, id);
        sqlite3_bind_int64(s, 2, (sqlite3_int64)l->items[i]);
        rc = exec_stmt(self, s, "cannot delete a chunk");
    }
    return txn_end(self, rc);
}

/* prt_cache_present, with bad (may be NULL) told of each corrupt chunk when verifying. */
static prt_rc_t present_scan(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                             bool verify, prt_cache_bad_fn *badfn, void *ctx, uint8_t **present,
                             uint64_t *present_count)
{
    prt_err_clear(&self->err);
    *present = NULL;
    *present_count = 0;
    uint8_t *map = NULL;
    uint64_t n = 0;
    index_list_t bad = {0};
    art_row_t row;
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    rc = art_require(self, key, &row);
    if (rc == PRT_OK) {
        map = calloc((size_t)row.chunk_count, 1);
        if (!map) rc = prt_err_set(&self->err, PRT_ERR_NOMEM, "%s: out of memory", self->path);
    }
    if (rc == PRT_OK) {
        sqlite3_stmt *s = stmt(self, verify ? ST_CHUNK_ALL : ST_CHUNK_INDICES);
        sqlite3_bind_int64(s, 1, row.id);
        int step;
        while ((step = sqlite3_step(s)) == SQLITE_ROW) {
            int64_t idx = sqlite3_column_int64(s, 0);
            if (sqlite3_column_type(s, 0) != SQLITE_INTEGER || idx < 0 ||
                (uint64_t)idx >= row.chunk_count)
                continue;
            const void *d;
            size_t len;
            char why[128];
            if (verify && !chunk_check(s, 1, &d, &len, why, sizeof why)) {
                if (badfn) badfn(ctx, key, (uint64_t)idx, why);
                if (!index_list_push(&bad, (uint64_t)idx)) {
                    rc = prt_err_set(&self->err, PRT_ERR_NOMEM, "%s: out of memory", self->path);
                    break;
                }
                continue;
            }
            if (!map[idx]) n++;
            map[idx] = 1;
        }
        if (rc == PRT_OK && step != SQLITE_DONE) rc = db_fail(self, "cannot read chunks");
        sqlite3_reset(s);
    }
    rc = txn_end(self, rc);
    if (rc == PRT_OK && !self->readonly) rc = delete_listed(self, row.id, &bad);
    if (rc != PRT_OK) goto fail;
    free(bad.items);
    *present = map;
    *present_count = n;
    return PRT_OK;
fail:
    free(bad.items);
    free(map);
    return rc;
}

prt_rc_t prt_cache_present(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE], bool verify,
                           uint8_t **present_map, uint64_t *present_count)
{
    return present_scan(self, key, verify, NULL, NULL, present_map, present_count);
}

prt_rc_t prt_cache_present_checked(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                   prt_cache_bad_fn *bad, void *ctx, uint8_t **present_map,
                                   uint64_t *present_count)
{
    return present_scan(self, key, true, bad, ctx, present_map, present_count);
}

prt_rc_t prt_cache_delete_chunks(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                 const uint64_t *indices, size_t count)
{
    prt_err_clear(&self->err);
    if (self->readonly) return readonly_fail(self);
    if (count == 0) return PRT_OK;
    art_row_t row;
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    rc = txn_end(self, art_require(self, key, &row));
    if (rc != PRT_OK) return rc;
    index_list_t l = {(uint64_t *)indices, count, count};
    return delete_listed(self, row.id, &l);
}

prt_rc_t prt_cache_complete(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                            bool *complete)
{
    prt_err_clear(&self->err);
    *complete = false;
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    art_row_t row;
    bool found;
    rc = art_lookup(self, key, &row, NULL, &found);
    if (rc == PRT_OK && found) {
        sqlite3_stmt *s = stmt(self, ST_CHUNK_INDICES);
        sqlite3_bind_int64(s, 1, row.id);
        uint64_t n = 0;
        int step;
        while ((step = sqlite3_step(s)) == SQLITE_ROW) {
            int64_t idx = sqlite3_column_int64(s, 0);
            if (sqlite3_column_type(s, 0) == SQLITE_INTEGER && idx >= 0 &&
                (uint64_t)idx < row.chunk_count)
                n++;
        }
        if (step != SQLITE_DONE) rc = db_fail(self, "cannot read chunks");
        sqlite3_reset(s);
        if (rc == PRT_OK) *complete = n == row.chunk_count;
    }
    rc = txn_end(self, rc);
    if (rc != PRT_OK) *complete = false;
    return rc;
}

/* Walks the chunks of artifact row in index order inside the open read transaction,
 * verifying each and calling fn; *seen counts the chunks passed to fn. */
static prt_rc_t walk(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                     const art_row_t *row, prt_cache_chunk_fn *fn, void *ctx, uint64_t *seen)
{
    char sk[17];
    prt_rc_t rc = PRT_OK;
    *seen = 0;
    sqlite3_stmt *s = stmt(self, ST_CHUNK_ALL);
    sqlite3_bind_int64(s, 1, row->id);
    int step;
    while ((step = sqlite3_step(s)) == SQLITE_ROW) {
        int64_t idx = sqlite3_column_int64(s, 0);
        if (sqlite3_column_type(s, 0) != SQLITE_INTEGER || idx < 0 ||
            (uint64_t)idx >= row->chunk_count)
            continue;
        const void *d;
        size_t len;
        char why[128];
        if (!chunk_check(s, 1, &d, &len, why, sizeof why)) {
            rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: chunk %lld of artifact %s is corrupt "
                             "(%s): delete it to compute it again", self->path, (long long)idx,
                             short_key(key, sk), why);
            break;
        }
        rc = fn(ctx, (uint64_t)idx, d, len);
        if (rc != PRT_OK) break;
        (*seen)++;
    }
    if (rc == PRT_OK && step != SQLITE_DONE) rc = db_fail(self, "cannot read chunks");
    sqlite3_reset(s);
    return rc;
}

prt_rc_t prt_cache_foreach(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                           prt_cache_chunk_fn *fn, void *ctx)
{
    prt_err_clear(&self->err);
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    art_row_t row;
    uint64_t seen;
    rc = art_require(self, key, &row);
    if (rc == PRT_OK) rc = walk(self, key, &row, fn, ctx, &seen);
    return txn_end(self, rc);
}

static prt_rc_t digest_chunk(void *ctx, uint64_t index, const void *data, size_t length)
{
    (void)index;
    prt_sha256_update(ctx, data, length);
    return PRT_OK;
}

prt_rc_t prt_cache_digest(prt_cache_t *self, const uint8_t key[PRT_CACHE_KEY_SIZE],
                          uint8_t digest[PRT_SHA256_DIGEST_SIZE], char hex[65])
{
    char sk[17];
    prt_err_clear(&self->err);
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    art_row_t row;
    uint64_t seen = 0;
    prt_sha256_t sha;
    prt_sha256_init(&sha);
    rc = art_require(self, key, &row);
    if (rc == PRT_OK) rc = walk(self, key, &row, digest_chunk, &sha, &seen);
    if (rc == PRT_OK && seen != row.chunk_count)
        rc = prt_err_set(&self->err, PRT_ERR_CACHE, "%s: artifact %s is incomplete: %llu of %llu "
                         "chunks missing", self->path, short_key(key, sk),
                         (unsigned long long)(row.chunk_count - seen),
                         (unsigned long long)row.chunk_count);
    rc = txn_end(self, rc);
    if (rc != PRT_OK) return rc;
    prt_sha256_final(&sha, digest);
    if (hex) prt_sha256_hex(digest, hex);
    return PRT_OK;
}

/* One artifact to verify. */
typedef struct verify_item {
    int64_t id;                      /* its rowid */
    uint8_t key[PRT_CACHE_KEY_SIZE]; /* its key */
    int64_t chunk_count;             /* its recorded chunk count (may be corrupt) */
} verify_item_t;

/* Verifies one artifact's chunks into *report, collecting the bad indices in *bad. */
static prt_rc_t verify_one(prt_cache_t *self, const verify_item_t *it, prt_cache_bad_fn *badfn,
                           void *ctx, prt_cache_verify_report_t *report, index_list_t *bad)
{
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    uint64_t in_range = 0;
    sqlite3_stmt *s = stmt(self, ST_CHUNK_ALL);
    sqlite3_bind_int64(s, 1, it->id);
    int step;
    while ((step = sqlite3_step(s)) == SQLITE_ROW) {
        int64_t idx = sqlite3_column_int64(s, 0);
        char why[128];
        const void *d;
        size_t len;
        bool ok;
        if (sqlite3_column_type(s, 0) != SQLITE_INTEGER || idx < 0 || idx >= it->chunk_count) {
            snprintf(why, sizeof why, "its index is outside 0..%lld", (long long)it->chunk_count - 1);
            ok = false;
        } else {
            in_range++;
            ok = chunk_check(s, 1, &d, &len, why, sizeof why);
        }
        if (ok) {
            report->good++;
            report->bytes += len;
        } else {
            report->bad++;
            if (badfn) badfn(ctx, it->key, (uint64_t)idx, why);
            if (!index_list_push(bad, (uint64_t)idx)) {
                rc = prt_err_set(&self->err, PRT_ERR_NOMEM, "%s: out of memory", self->path);
                break;
            }
        }
    }
    if (rc == PRT_OK && step != SQLITE_DONE) rc = db_fail(self, "cannot read chunks");
    sqlite3_reset(s);
    if (it->chunk_count > 0 && (uint64_t)it->chunk_count > in_range)
        report->missing += (uint64_t)it->chunk_count - in_range;
    return txn_end(self, rc);
}

prt_rc_t prt_cache_verify(prt_cache_t *self, const uint8_t *key, unsigned flags,
                          prt_cache_bad_fn *bad, void *ctx, prt_cache_verify_report_t *report)
{
    prt_err_clear(&self->err);
    memset(report, 0, sizeof *report);
    bool del = (flags & PRT_CACHE_VERIFY_DELETE) != 0;
    if (del && self->readonly) return readonly_fail(self);
    verify_item_t *items = NULL;
    size_t count = 0, cap = 0;
    index_list_t badl = {0};
    prt_rc_t rc = txn_begin(self, false);
    if (rc != PRT_OK) return rc;
    if (key) {
        art_row_t row;
        rc = art_require(self, key, &row);
        if (rc == PRT_OK) {
            items = malloc(sizeof *items);
            if (!items) rc = prt_err_set(&self->err, PRT_ERR_NOMEM, "%s: out of memory", self->path);
            else {
                items[0].id = row.id;
                memcpy(items[0].key, key, PRT_CACHE_KEY_SIZE);
                items[0].chunk_count = (int64_t)row.chunk_count;
                count = 1;
            }
        }
    } else {
        sqlite3_stmt *s = stmt(self, ST_ART_ALL);
        int step;
        while ((step = sqlite3_step(s)) == SQLITE_ROW) {
            if (count == cap) {
                size_t ncap = cap ? 2 * cap : 16;
                verify_item_t *p = realloc(items, ncap * sizeof *p);
                if (!p) {
                    rc = prt_err_set(&self->err, PRT_ERR_NOMEM, "%s: out of memory", self->path);
                    break;
                }
                items = p;
                cap = ncap;
            }
            verify_item_t *it = &items[count++];
            memset(it, 0, sizeof *it);
            it->id = sqlite3_column_int64(s, 0);
            const void *k = sqlite3_column_blob(s, 1);
            if (k && sqlite3_column_bytes(s, 1) == PRT_CACHE_KEY_SIZE)
                memcpy(it->key, k, PRT_CACHE_KEY_SIZE);
            it->chunk_count = sqlite3_column_int64(s, 4);
        }
        if (rc == PRT_OK && step != SQLITE_DONE) rc = db_fail(self, "cannot list artifacts");
        sqlite3_reset(s);
    }
    rc = txn_end(self, rc);
    for (size_t i = 0; rc == PRT_OK && i < count; i++) {
        badl.count = 0;
        report->artifacts++;
        rc = verify_one(self, &items[i], bad, ctx, report, &badl);
        if (rc == PRT_OK && del) {
            rc = delete_listed(self, items[i].id, &badl);
            if (rc == PRT_OK) report->deleted += badl.count;
        }
    }
    free(badl.items);
    free(items);
    return rc;
}
