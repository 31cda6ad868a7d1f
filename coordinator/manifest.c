/* manifest.c: a batch's manifest read, line by line, into the assets' options (through
 * bake_opts_option, so a key takes what its option takes), planned and ordered. */
#include "manifest.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define MANIFEST_MAX_BYTES (16u << 20) /* largest manifest read */

/* The keys a line may set: the settings and the options of one bake's jobs. */
static const char *const ASSET_KEYS[] = {"mesh",         "directions",    "pattern",
                                         "degree",       "order",         "accel",
                                         "job-vertices", "order-window", "lease-seconds",
                                         "verify-fraction"};
/* The options of the whole batch: one farm, one cache. */
static const char *const BATCH_KEYS[] = {"cache", "workers", "worker-threads", "bind",
                                         "insecure", "curve-secret", "curve-allow", "status",
                                         "quiet", "verify", "manifest"};

static bool in_list(const char *key, const char *const *list, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!strcmp(key, list[i])) return true;
    return false;
}

/* The file's bytes, NUL-terminated (malloc'd), or NULL with err set. */
static char *read_text(const char *path, prt_err_t *err)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        prt_err_set(err, PRT_ERR_IO, "%s: %s", path, strerror(errno));
        return NULL;
    }
    char *text = malloc(MANIFEST_MAX_BYTES + 1);
    size_t n = text ? fread(text, 1, MANIFEST_MAX_BYTES + 1, f) : 0;
    bool failed = ferror(f);
    fclose(f);
    if (!text || failed || n > MANIFEST_MAX_BYTES) {
        prt_err_set(err, !text ? PRT_ERR_NOMEM : PRT_ERR_IO, "%s: %s", path,
                    !text ? "out of memory" : failed ? "read error" : "larger than 16 MB");
        free(text);
        return NULL;
    }
    text[n] = '\0';
    return text;
}

/* PATH resolved against the manifest's folder (absolute ones kept), malloc'd; NULL when out
 * of memory. */
static char *resolve(const char *manifest, const char *path)
{
    const char *slash = strrchr(manifest, '/');
    int dir = path[0] == '/' || !slash ? 0 : (int)(slash - manifest) + 1;
    size_t cap = (size_t)dir + strlen(path) + 1;
    char *out = malloc(cap);
    if (out) snprintf(out, cap, "%.*s%s", dir, manifest, path);
    return out;
}

/* One word key=value of a line into a's options (the mesh path into *mesh). */
static prt_rc_t take_word(manifest_asset_t *a, char *word, const char **mesh, prt_err_t *err)
{
    char *eq = strchr(word, '=');
    if (!eq || eq == word) return prt_err_set(err, PRT_ERR_ARG, "'%s' is not key=value", word);
    *eq = '\0';
    const char *key = word, *value = eq + 1;
    if (in_list(key, BATCH_KEYS, sizeof BATCH_KEYS / sizeof *BATCH_KEYS))
        return prt_err_set(err, PRT_ERR_ARG, "%s is the whole batch's: give --%s on the "
                           "command line", key, key);
    if (!in_list(key, ASSET_KEYS, sizeof ASSET_KEYS / sizeof *ASSET_KEYS))
        return prt_err_set(err, PRT_ERR_ARG, "unknown key '%s' (mesh, directions, pattern, "
                           "degree, accel, job-vertices, order-window, lease-seconds, "
                           "verify-fraction)", key);
    if (!*value) return prt_err_set(err, PRT_ERR_ARG, "%s: empty value", key);
    if (!strcmp(key, "mesh")) {
        if (*mesh) return prt_err_set(err, PRT_ERR_ARG, "mesh given twice");
        *mesh = value;
        return PRT_OK;
    }
    char opt[32];
    snprintf(opt, sizeof opt, "--%s", key);
    char *argv[] = {opt, (char *)value};
    int i = 0;
    if (bake_opts_option(&a->o, 2, argv, &i, err) == 1) return PRT_OK;
    size_t skip = strncmp(err->msg, "--", 2) ? 0 : 2; /* "directions: ...", as written */
    memmove(err->msg, err->msg + skip, strlen(err->msg + skip) + 1);
    return err->rc ? err->rc : PRT_ERR_ARG;
}

/* Line number line (text, NUL-terminated, comment cut) into asset a; *empty when it holds
 * no word. */
static prt_rc_t take_line(manifest_t *m, const char *path, char *text, manifest_asset_t *a,
                          bool *empty, prt_err_t *err)
{
    const char *mesh = NULL;
    char *save = NULL;
    *empty = true;
    for (char *w = strtok_r(text, " \t\r", &save); w; w = strtok_r(NULL, " \t\r", &save)) {
        *empty = false;
        if (take_word(a, w, &mesh, err)) return err->rc;
    }
    if (*empty) return PRT_OK;
    if (!mesh) return prt_err_set(err, PRT_ERR_ARG, "no mesh=PATH");
    char *full = resolve(path, mesh);
    if (!full) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    m->paths[m->count] = full;
    a->o.set.mesh_path = full;
    if (access(full, R_OK) != 0)
        return prt_err_set(err, PRT_ERR_IO, "mesh=%s: %s", full, strerror(errno));
    return farm_plan_make(&a->o.set, &a->plan, err);
}

/* Most vertices first, ties in the manifest's order. */
static int larger_first(const void *pa, const void *pb)
{
    const manifest_asset_t *a = pa, *b = pb;
    size_t va = a->plan.mesh->vertex_count, vb = b->plan.mesh->vertex_count;
    if (va != vb) return va > vb ? -1 : 1;
    return a->index < b->index ? -1 : a->index > b->index;
}

prt_rc_t manifest_load(const char *path, const bake_opts_t *defaults, manifest_t *m,
                       prt_err_t *err)
{
    memset(m, 0, sizeof *m);
    if (!(m->text = read_text(path, err))) return err->rc;
    size_t lines = 1;
    for (const char *p = m->text; *p; p++) lines += *p == '\n';
    m->assets = calloc(lines, sizeof *m->assets);
    m->paths = calloc(lines, sizeof *m->paths);
    if (!m->assets || !m->paths) {
        manifest_clear(m);
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    }
    char *next = m->text;
    for (unsigned line = 1; next; line++) {
        char *text = next, *nl = strchr(text, '\n');
        next = nl ? nl + 1 : NULL;
        if (nl) *nl = '\0';
        char *hash = strchr(text, '#');
        if (hash) *hash = '\0';
        manifest_asset_t *a = &m->assets[m->count];
        a->o = *defaults;
        a->line = line;
        a->index = m->count;
        bool empty;
        prt_err_t e = {0};
        if (take_line(m, path, text, a, &empty, &e)) {
            farm_plan_clear(&a->plan);
            m->count += m->paths[m->count] != NULL; /* its path is freed with the others */
            manifest_clear(m);
            return prt_err_set(err, e.rc, "%s:%u: %s", path, line, e.msg);
        }
        if (!empty) m->count++;
    }
    if (m->count == 0) {
        manifest_clear(m);
        return prt_err_set(err, PRT_ERR_ARG, "%s: no asset (a line mesh=PATH [key=value ...])",
                           path);
    }
    qsort(m->assets, m->count, sizeof *m->assets, larger_first);
    return PRT_OK;
}

void manifest_clear(manifest_t *m)
{
    for (size_t i = 0; m->assets && i < m->count; i++) farm_plan_clear(&m->assets[i].plan);
    for (size_t i = 0; m->paths && i < m->count; i++) free(m->paths[i]);
    free(m->assets);
    free(m->paths);
    free(m->text);
    memset(m, 0, sizeof *m);
}
