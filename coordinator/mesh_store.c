/* mesh_store.c: meshes kept in the cache as loaded (mesh_store.h, docs/cache.md "Meshes"). */
#include "mesh_store.h"
#include "sha256.h"

#include <sys/stat.h>

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "a stored mesh's arrays are little-endian: this host is not"
#endif

#define MESH_STORE_VERSION 1          /* of the keys and the layout below */
#define MESH_CHUNK_BYTES (1u << 20)   /* bytes in a chunk of an array */
#define MESH_HEAD_BYTES (PRT_CACHE_KEY_SIZE + PRT_MESH_RECORD_SIZE) /* the key, the record */
#define MESH_SETTLED_S 2              /* a file's times must be this much older than the hash
                                         for its stat identity to be trusted (racy git) */
#define MESH_READ_BYTES (1u << 20)    /* bytes hashed at a time */

/* The three arrays of a stored mesh, each its own artifact. */
static const char *const part_kind[3] = {"mesh-positions", "mesh-normals", "mesh-triangles"};

void mesh_store_key(const uint8_t content[32], const char *ext, const prt_mesh_load_opts_t *opts,
                    uint8_t key[PRT_CACHE_KEY_SIZE])
{
    prt_cache_key_t k;
    prt_cache_key_init(&k);
    prt_cache_key_add_str(&k, "prtfarm mesh");
    prt_cache_key_add_u64(&k, MESH_STORE_VERSION);
    prt_cache_key_add_bytes(&k, content, 32);
    prt_cache_key_add_str(&k, ext);
    prt_cache_key_add_u64(&k, opts && opts->weld);
    prt_cache_key_add_u64(&k, opts && opts->drop_unreferenced);
    prt_cache_key_final(&k, key, NULL);
}

static void part_key(const uint8_t key[PRT_CACHE_KEY_SIZE], int part,
                     uint8_t out[PRT_CACHE_KEY_SIZE])
{
    prt_cache_key_t k;
    prt_cache_key_init(&k);
    prt_cache_key_add_str(&k, "prtfarm mesh part");
    prt_cache_key_add_bytes(&k, key, PRT_CACHE_KEY_SIZE);
    prt_cache_key_add_str(&k, part_kind[part]);
    prt_cache_key_final(&k, out, NULL);
}

static void *part_array(const prt_mesh_t *m, int part)
{
    return part == 0 ? (void *)m->positions : part == 1 ? (void *)m->normals : (void *)m->triangles;
}

static size_t part_bytes(const prt_mesh_t *m, int part)
{
    return 12 * (part < 2 ? m->vertex_count : m->triangle_count);
}

static uint64_t part_chunks(size_t bytes)
{
    return (bytes + MESH_CHUNK_BYTES - 1) / MESH_CHUNK_BYTES;
}

static prt_rc_t cache_fail(prt_cache_t *cache, prt_err_t *err)
{
    return prt_err_set(err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
}

/* The head chunk of key, checked to be this key's, and the mesh its record makes. */
static prt_rc_t get_head(prt_cache_t *cache, const uint8_t key[PRT_CACHE_KEY_SIZE],
                         const char *name, uint64_t max_bytes, prt_mesh_t **out, prt_err_t *err)
{
    void *head = NULL;
    size_t len = 0;
    if (prt_cache_get(cache, key, 0, &head, &len, NULL)) return cache_fail(cache, err);
    prt_rc_t rc;
    if (len != MESH_HEAD_BYTES || memcmp(head, key, PRT_CACHE_KEY_SIZE) != 0)
        rc = prt_err_set(err, PRT_ERR_CACHE, "%s: the stored head (%zu bytes) is not this "
                         "mesh's", name, len);
    else
        rc = prt_mesh_from_record(name, (const uint8_t *)head + PRT_CACHE_KEY_SIZE,
                                  PRT_MESH_RECORD_SIZE, max_bytes, out, err);
    free(head);
    return rc;
}

/* Artifact key is of kind and has chunk_count chunks. */
static prt_rc_t expect_artifact(prt_cache_t *cache, const uint8_t key[PRT_CACHE_KEY_SIZE],
                                const char *name, const char *kind, uint64_t chunk_count,
                                bool *found, prt_err_t *err)
{
    prt_cache_artifact_t info;
    if (prt_cache_artifact_get(cache, key, &info, found)) return cache_fail(cache, err);
    if (!*found)
        return prt_err_set(err, PRT_ERR_CACHE, "%s: the stored %s is missing", name, kind);
    if (strcmp(info.kind, kind) != 0 || info.chunk_count != chunk_count)
        return prt_err_set(err, PRT_ERR_CACHE, "%s: the stored %s is a '%s' of %llu chunks, not "
                           "%llu", name, kind, info.kind, (unsigned long long)info.chunk_count,
                           (unsigned long long)chunk_count);
    return PRT_OK;
}

prt_rc_t mesh_store_get(prt_cache_t *cache, const uint8_t key[PRT_CACHE_KEY_SIZE],
                        const char *name, uint64_t max_bytes, prt_mesh_t **out, bool *found,
                        prt_err_t *err)
{
    prt_cache_artifact_t info;
    prt_mesh_t *m = NULL;
    bool f, complete = false;
    *out = NULL;
    if (!name) name = "mesh";
    if (prt_cache_artifact_get(cache, key, &info, found)) return cache_fail(cache, err);
    if (!*found) return PRT_OK;
    prt_rc_t rc = expect_artifact(cache, key, name, "mesh", 1, &f, err);
    if (!rc && prt_cache_complete(cache, key, &complete)) rc = cache_fail(cache, err);
    if (!rc && complete) rc = get_head(cache, key, name, max_bytes, &m, err);
    for (int p = 0; !rc && complete && p < 3; p++) {
        uint8_t pk[PRT_CACHE_KEY_SIZE];
        size_t bytes = part_bytes(m, p);
        part_key(key, p, pk);
        rc = expect_artifact(cache, pk, name, part_kind[p], part_chunks(bytes), &f, err);
        if (!rc && prt_cache_complete(cache, pk, &complete)) rc = cache_fail(cache, err);
        if (!rc && complete &&
            prt_cache_read_all(cache, pk, part_array(m, p), MESH_CHUNK_BYTES, bytes))
            rc = cache_fail(cache, err);
    }
    /* A store cut short (rows declared, chunks not all written) is no mesh yet, not damage. */
    if (!rc && !complete) *found = false;
    if (!rc && complete) rc = prt_mesh_check_stored(name, &m, err);
    if (rc || !complete) {
        prt_mesh_destroy(&m);
        return rc;
    }
    *out = m;
    return PRT_OK;
}

prt_rc_t mesh_store_put(prt_cache_t *cache, const uint8_t key[PRT_CACHE_KEY_SIZE],
                        const char *settings, const prt_mesh_t *mesh, prt_err_t *err)
{
    uint8_t head[MESH_HEAD_BYTES], pk[3][PRT_CACHE_KEY_SIZE];
    memcpy(head, key, PRT_CACHE_KEY_SIZE);
    prt_mesh_record(mesh, head + PRT_CACHE_KEY_SIZE);
    uint64_t total = 1;
    for (int p = 0; p < 3; p++) total += part_chunks(part_bytes(mesh, p));
    prt_cache_chunk_t *chunks = malloc(total * sizeof *chunks);
    if (!chunks) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory storing the mesh");
    prt_cache_batch_t batches[4] = {{key, chunks, 1}};
    chunks[0] = (prt_cache_chunk_t){0, head, sizeof head};
    prt_rc_t rc = prt_cache_artifact_put(cache, key, "mesh", settings, 1, NULL);
    size_t used = 1;
    for (int p = 0; !rc && p < 3; p++) {
        size_t bytes = part_bytes(mesh, p), n = (size_t)part_chunks(bytes);
        const uint8_t *a = part_array(mesh, p);
        part_key(key, p, pk[p]);
        rc = prt_cache_artifact_put(cache, pk[p], part_kind[p], settings, n, NULL);
        batches[p + 1] = (prt_cache_batch_t){pk[p], chunks + used, n};
        for (size_t i = 0; i < n; i++, used++) {
            size_t at = i * MESH_CHUNK_BYTES;
            size_t len = bytes - at < MESH_CHUNK_BYTES ? bytes - at : MESH_CHUNK_BYTES;
            chunks[used] = (prt_cache_chunk_t){i, a + at, len};
        }
    }
    if (!rc) rc = prt_cache_put_batch(cache, batches, 4, NULL);
    free(chunks);
    return rc ? prt_err_set(err, rc, "%s", prt_cache_errmsg(cache)) : PRT_OK;
}

/* ---------------------------------------------------------------------------------------
 * The file: its stat identity and its content hash. */

typedef struct file_id {
    int64_t v[7]; /* device, inode, size, mtime s and ns, ctime s and ns */
} file_id_t;

static bool file_id_of(const char *path, file_id_t *id)
{
    struct stat st;
    if (stat(path, &st) != 0 || !S_ISREG(st.st_mode)) return false;
    *id = (file_id_t){{(int64_t)st.st_dev, (int64_t)st.st_ino, (int64_t)st.st_size,
                       (int64_t)st.st_mtim.tv_sec, st.st_mtim.tv_nsec, (int64_t)st.st_ctim.tv_sec,
                       st.st_ctim.tv_nsec}};
    return true;
}

static bool file_id_same(const file_id_t *a, const file_id_t *b)
{
    return memcmp(a->v, b->v, sizeof a->v) == 0;
}

/* Whether the file's times are at least MESH_SETTLED_S before now_s: a change to the file
 * after now_s would then show in its times. */
static bool file_id_settled(const file_id_t *id, time_t now_s)
{
    return id->v[3] + MESH_SETTLED_S <= (int64_t)now_s && id->v[5] + MESH_SETTLED_S <= (int64_t)now_s;
}

static void file_id_key(const file_id_t *id, uint8_t key[PRT_CACHE_KEY_SIZE])
{
    prt_cache_key_t k;
    prt_cache_key_init(&k);
    prt_cache_key_add_str(&k, "prtfarm mesh file");
    prt_cache_key_add_u64(&k, MESH_STORE_VERSION);
    for (int i = 0; i < 7; i++) prt_cache_key_add_u64(&k, (uint64_t)id->v[i]);
    prt_cache_key_final(&k, key, NULL);
}

/* The SHA-256 of the file's bytes into out; false if it cannot be read. */
static bool hash_file(const char *path, uint8_t out[32])
{
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    uint8_t *buf = malloc(MESH_READ_BYTES);
    prt_sha256_t st;
    prt_sha256_init(&st);
    ssize_t n = -1;
    while (buf && ((n = read(fd, buf, MESH_READ_BYTES)) > 0 || (n < 0 && errno == EINTR)))
        if (n > 0) prt_sha256_update(&st, buf, (size_t)n);
    close(fd);
    free(buf);
    if (n != 0) return false;
    prt_sha256_final(&st, out);
    return true;
}

/* The content hash recorded for a stat identity (its artifact "mesh-file": one chunk of 32
 * bytes); false when there is none or it does not read. */
static bool recorded_content(prt_cache_t *cache, const uint8_t idkey[PRT_CACHE_KEY_SIZE],
                             uint8_t content[32])
{
    void *data = NULL;
    size_t len = 0;
    prt_cache_artifact_t info;
    bool found = false, ok = false;
    if (prt_cache_artifact_get(cache, idkey, &info, &found) == PRT_OK && found &&
        strcmp(info.kind, "mesh-file") == 0 && info.chunk_count == 1 &&
        prt_cache_get(cache, idkey, 0, &data, &len, NULL) == PRT_OK && len == 32) {
        memcpy(content, data, 32);
        ok = true;
    }
    free(data);
    return ok;
}

static prt_rc_t record_content(prt_cache_t *cache, const uint8_t idkey[PRT_CACHE_KEY_SIZE],
                               const uint8_t content[32], const char *settings)
{
    prt_cache_chunk_t c = {0, content, 32};
    prt_cache_batch_t b = {idkey, &c, 1};
    prt_rc_t rc = prt_cache_artifact_put(cache, idkey, "mesh-file", settings, 1, NULL);
    return rc ? rc : prt_cache_put_batch(cache, &b, 1, NULL);
}

/* ---------------------------------------------------------------------------------------
 * The load. */

/* What one load knows: the cache, the file's identity and content, the key. */
typedef struct mesh_load {
    const char *cache_path;            /* the cache file */
    const char *mesh_path;             /* the mesh file */
    prt_cache_t *cache;                /* open, or NULL: parse only */
    bool writable;                     /* the cache was opened for writing */
    file_id_t id;                      /* the file's stat identity before its bytes were read */
    time_t hashed_at;                  /* when (wall clock, s) the content was known */
    uint8_t idkey[PRT_CACHE_KEY_SIZE]; /* the key of the identity's record */
    bool recorded;                     /* the content came from that record */
    bool have_key;                     /* content and key are known */
    uint8_t content[32];               /* the SHA-256 of the file's bytes */
    uint8_t key[PRT_CACHE_KEY_SIZE];   /* the mesh's key */
} mesh_load_t;

/* Opens the cache when its file exists, for writing if it can. */
static void open_cache(mesh_load_t *l)
{
    if (!l->cache_path || access(l->cache_path, F_OK) != 0) return;
    l->writable = access(l->cache_path, W_OK) == 0 &&
                  prt_cache_open(l->cache_path, 0, &l->cache, NULL) == PRT_OK;
    if (!l->writable) prt_cache_open(l->cache_path, PRT_CACHE_READONLY, &l->cache, NULL);
}

/* The bytes the cache's files hold: more than any artifact in them. */
static uint64_t cache_bytes(const char *cache_path)
{
    char wal[4096];
    struct stat st;
    uint64_t n = stat(cache_path, &st) == 0 ? (uint64_t)st.st_size : 0;
    snprintf(wal, sizeof wal, "%s-wal", cache_path);
    if (stat(wal, &st) == 0) n += (uint64_t)st.st_size;
    return n;
}

/* The file's extension in lower case into ext ("" when none). */
static void extension_of(const char *path, char ext[16])
{
    const char *slash = strrchr(path, '/'), *base = slash ? slash + 1 : path;
    const char *dot = strrchr(base, '.');
    size_t n = 0;
    if (dot && dot != base)
        for (const char *p = dot + 1; *p && n < 15; p++) ext[n++] = (char)tolower((unsigned char)*p);
    ext[n] = '\0';
}

/* The content of the file and its mesh's key, from the identity's record or by hashing. */
static void find_key(mesh_load_t *l, const prt_mesh_load_opts_t *opts)
{
    file_id_t after;
    if (!file_id_of(l->mesh_path, &l->id)) return;
    l->hashed_at = time(NULL);
    file_id_key(&l->id, l->idkey);
    l->recorded = recorded_content(l->cache, l->idkey, l->content);
    if (!l->recorded &&
        !(hash_file(l->mesh_path, l->content) && file_id_of(l->mesh_path, &after) &&
          file_id_same(&l->id, &after)))
        return;
    char ext[16];
    extension_of(l->mesh_path, ext);
    mesh_store_key(l->content, ext, opts, l->key);
    l->have_key = true;
}

/* Stores the parsed mesh (and the identity's record) when the file has not changed since its
 * content was hashed and its times are settled; a failure is one line on stderr. */
static void store(mesh_load_t *l, const prt_mesh_t *m)
{
    file_id_t now;
    if (!l->writable || !l->have_key || !file_id_of(l->mesh_path, &now) ||
        !file_id_same(&l->id, &now) || !file_id_settled(&l->id, l->hashed_at))
        return;
    char settings[512], hex[65];
    const char *slash = strrchr(l->mesh_path, '/');
    prt_sha256_hex(m->hash, hex);
    snprintf(settings, sizeof settings, "mesh=%s vertices=%zu triangles=%zu mesh_hash=%.16s",
             slash ? slash + 1 : l->mesh_path, m->vertex_count, m->triangle_count, hex);
    prt_err_t err = {0};
    prt_rc_t rc = mesh_store_put(l->cache, l->key, settings, m, &err);
    if (!rc && !l->recorded && record_content(l->cache, l->idkey, l->content, settings))
        rc = prt_err_set(&err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(l->cache));
    if (rc)
        fprintf(stderr, "prt-coordinator: %s: the mesh of %s is not stored (%s)\n",
                l->cache_path, l->mesh_path, err.msg);
}

/* Deletes the chunks of the stored mesh that did not read, so that the parsed one replaces
 * them. Failures leave them: the next load reads them as damaged again. */
static void forget(mesh_load_t *l)
{
    for (int p = -1; p < 3; p++) {
        uint8_t k[PRT_CACHE_KEY_SIZE];
        prt_cache_artifact_t info;
        bool found = false;
        if (p < 0) memcpy(k, l->key, sizeof k);
        else part_key(l->key, p, k);
        if (prt_cache_artifact_get(l->cache, k, &info, &found) || !found) continue;
        uint64_t n = info.chunk_count, *idx = malloc(n * sizeof *idx);
        for (uint64_t i = 0; idx && i < n; i++) idx[i] = i;
        if (idx) prt_cache_delete_chunks(l->cache, k, idx, (size_t)n);
        free(idx);
    }
}

prt_rc_t mesh_store_load(const char *cache_path, const char *mesh_path, uint64_t min_bytes,
                         const prt_mesh_load_opts_t *opts, prt_mesh_t **out,
                         mesh_source_t *source, prt_err_t *err)
{
    mesh_load_t l = {.cache_path = cache_path, .mesh_path = mesh_path};
    struct stat st;
    *out = NULL;
    if (source) *source = MESH_PARSED;
    if (mesh_path && stat(mesh_path, &st) == 0 && (uint64_t)st.st_size >= min_bytes)
        open_cache(&l);
    if (l.cache) find_key(&l, opts);
    if (l.have_key) {
        bool found = false;
        prt_err_t gerr = {0};
        prt_rc_t rc = mesh_store_get(l.cache, l.key, mesh_path, cache_bytes(cache_path), out,
                                     &found, &gerr);
        if (rc == PRT_OK && found) {
            if (!l.recorded && l.writable && file_id_settled(&l.id, l.hashed_at))
                record_content(l.cache, l.idkey, l.content, "");
            if (source) *source = MESH_FROM_CACHE;
            prt_cache_close(&l.cache);
            return PRT_OK;
        }
        if (rc) {
            fprintf(stderr, "prt-coordinator: %s: the stored mesh of %s does not read (%s); "
                    "parsing the file\n", cache_path, mesh_path, gerr.msg);
            if (l.writable) forget(&l);
        }
    }
    prt_rc_t rc = prt_mesh_load(mesh_path, opts, out, err);
    if (rc == PRT_OK && l.cache) store(&l, *out);
    prt_cache_close(&l.cache);
    return rc;
}
