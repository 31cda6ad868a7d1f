/* cmd_cache.c: `cache ls|verify|digest|rm`: what the cache holds, whether every chunk is
 * sound, the SHA-256 of an artifact's bytes in vertex order (so two bakes compare exactly),
 * and removing artifacts. */
#include "cli.h"
#include "commands.h"
#include "farm.h"

#include "cache.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator cache ls     [--cache FILE]\n"
            "       prt-coordinator cache verify [--cache FILE] [--delete] [bake settings]\n"
            "       prt-coordinator cache digest [--cache FILE] [bake settings]\n"
            "       prt-coordinator cache rm     [--cache FILE] (--kind KIND | KEY)...\n"
            "\n"
            "ls lists the artifacts. verify reads every chunk and checks its checksum (--delete\n"
            "removes the bad ones, so the next bake computes them again). digest prints, for\n"
            "each artifact, the SHA-256 of its bytes in vertex order: occlusion bits, their SH\n"
            "coefficients (\"transfer\"); equal digests mean identical results, whatever the\n"
            "job size, worker count or processor. With bake settings (--mesh FILE ...) verify\n"
            "and digest look only at that bake's artifacts; without, at every artifact.\n"
            "rm deletes the artifacts of a kind (e.g. seen: the rows a render keeps for its\n"
            "relights; trace; reference) or those whose key starts with KEY (8 or more hex\n"
            "digits, as ls prints it; each must name one artifact): what is deleted is computed\n"
            "again when needed. The file keeps its size; SQLite reuses the pages.\n"
            "\n"
            "bake settings:\n%s",
            farm_settings_usage());
}

static int list_one(void *ctx, const prt_cache_artifact_t *a)
{
    (void)ctx;
    char when[32] = "?";
    time_t t = (time_t)a->created;
    struct tm tm;
    if (gmtime_r(&t, &tm)) strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &tm);
    printf("%-10s %s chunks=%llu/%llu bytes=%llu created=%s %s\n", a->kind, a->key_hex,
           (unsigned long long)a->chunks_present, (unsigned long long)a->chunk_count,
           (unsigned long long)a->bytes, when, a->settings);
    return 0;
}

/* Keys of every artifact, gathered for a second pass. */
typedef struct key_list {
    uint8_t (*keys)[PRT_CACHE_KEY_SIZE]; /* the keys */
    char (*kinds)[PRT_CACHE_KIND_MAX + 1]; /* their kinds */
    size_t count;                        /* how many */
    size_t cap;                          /* allocated */
    bool nomem;                          /* an allocation failed */
} key_list_t;

static int collect(void *ctx, const prt_cache_artifact_t *a)
{
    key_list_t *l = ctx;
    if (l->count == l->cap) {
        size_t cap = l->cap ? 2 * l->cap : 16;
        void *k = realloc(l->keys, cap * sizeof *l->keys);
        if (k) l->keys = k;
        void *n = realloc(l->kinds, cap * sizeof *l->kinds);
        if (n) l->kinds = n;
        if (!k || !n) {
            l->nomem = true;
            return 1;
        }
        l->cap = cap;
    }
    memcpy(l->keys[l->count], a->key, PRT_CACHE_KEY_SIZE);
    snprintf(l->kinds[l->count], sizeof l->kinds[l->count], "%s", a->kind);
    l->count++;
    return 0;
}

static void report_bad(void *ctx, const uint8_t key[PRT_CACHE_KEY_SIZE], uint64_t index,
                       const char *reason)
{
    (void)ctx;
    char hex[65];
    prt_sha256_hex(key, hex);
    printf("bad: artifact %s chunk %llu: %s\n", hex, (unsigned long long)index, reason);
}

/* The keys to look at: the bake's two artifacts with --mesh, else every artifact. */
static prt_rc_t gather_keys(const farm_settings_t *set, prt_cache_t *cache, farm_plan_t *plan,
                            key_list_t *list, prt_err_t *err)
{
    if (!set->mesh_path) {
        if (prt_cache_list(cache, collect, list))
            return prt_err_set(err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
        return list->nomem ? prt_err_set(err, PRT_ERR_NOMEM, "out of memory") : PRT_OK;
    }
    if (farm_plan_make(set, plan, err)) return err->rc;
    list->keys = malloc(2 * sizeof *list->keys);
    list->kinds = malloc(2 * sizeof *list->kinds);
    if (!list->keys || !list->kinds) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    memcpy(list->keys[0], plan->occlusion_key, PRT_CACHE_KEY_SIZE);
    memcpy(list->keys[1], plan->transfer_key, PRT_CACHE_KEY_SIZE);
    snprintf(list->kinds[0], sizeof list->kinds[0], "occlusion");
    snprintf(list->kinds[1], sizeof list->kinds[1], "transfer");
    list->count = list->cap = 2;
    return PRT_OK;
}

/* Prints the digest or the verification of one artifact, adding the latter to *total.
 * Returns 0 (sound), 1 (absent, incomplete or bad) or -1 (the database failed). */
static int report_one(const char *verb, bool del, prt_cache_t *cache, const uint8_t *key,
                      const char *kind, prt_cache_verify_report_t *total)
{
    char hex[65];
    prt_sha256_hex(key, hex);
    prt_cache_artifact_t info;
    bool found = false;
    if (prt_cache_artifact_get(cache, key, &info, &found)) return -1;
    if (!found) {
        printf("%-10s %s absent\n", kind, hex);
        return 1;
    }
    if (!strcmp(verb, "digest")) {
        char dhex[65];
        uint8_t digest[PRT_SHA256_DIGEST_SIZE];
        bool ok = prt_cache_digest(cache, key, digest, dhex) == PRT_OK;
        printf("%-10s %s %s\n", kind, hex, ok ? dhex : prt_cache_errmsg(cache));
        return ok ? 0 : 1;
    }
    prt_cache_verify_report_t r = {0};
    if (prt_cache_verify(cache, key, del ? PRT_CACHE_VERIFY_DELETE : 0, report_bad, NULL, &r))
        return -1;
    printf("%-10s %s good=%llu bad=%llu missing=%llu%s\n", kind, hex, (unsigned long long)r.good,
           (unsigned long long)r.bad, (unsigned long long)r.missing,
           del && r.deleted ? " (bad chunks deleted)" : "");
    total->artifacts++;
    total->good += r.good;
    total->bad += r.bad;
    total->missing += r.missing;
    total->bytes += r.bytes;
    return 0;
}

/* Parses the verb's options into *set and *del. Returns -1 to go on, else the exit code. */
static int parse_cache(const char *verb, int argc, char **argv, farm_settings_t *set, bool *del)
{
    prt_err_t err = {0};
    for (int i = 2; i < argc; i++) {
        int r = farm_settings_option(set, argc, argv, &i, &err);
        if (r > 0) continue;
        if (r == 0 && (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h"))) {
            usage(stdout);
            return 0;
        }
        if (r == 0 && !strcmp(argv[i], "--delete") && !strcmp(verb, "verify")) {
            *del = true;
            continue;
        }
        if (r == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
        fprintf(stderr, "prt-coordinator cache %s: %s\n", verb, err.msg);
        return 2;
    }
    return -1;
}

/* What `cache rm` selects: kinds and key prefixes, and what it found. */
typedef struct rm_sel {
    const char **kinds, **keys;   /* argv's --kind values and KEY words */
    size_t kind_count, key_count; /* how many */
    size_t *key_hits;             /* artifacts each KEY matches */
    key_list_t chosen;            /* the artifacts to delete */
} rm_sel_t;

static bool rm_kind(const rm_sel_t *r, const char *kind)
{
    for (size_t i = 0; i < r->kind_count; i++)
        if (!strcmp(r->kinds[i], kind)) return true;
    return false;
}

static int rm_pick(void *ctx, const prt_cache_artifact_t *a)
{
    rm_sel_t *r = ctx;
    bool pick = rm_kind(r, a->kind);
    for (size_t i = 0; i < r->key_count; i++)
        if (!strncmp(a->key_hex, r->keys[i], strlen(r->keys[i]))) {
            r->key_hits[i]++;
            pick = true;
        }
    return pick ? collect(&r->chosen, a) : 0;
}

/* rm's words into r: 0 to go on, else the exit code (2: a bad command line). */
static int rm_parse(int argc, char **argv, const char **cache_path, rm_sel_t *r, prt_err_t *err)
{
    r->kinds = calloc((size_t)argc, sizeof *r->kinds);
    r->keys = calloc((size_t)argc, sizeof *r->keys);
    r->key_hits = calloc((size_t)argc, sizeof *r->key_hits);
    if (!r->kinds || !r->keys || !r->key_hits) {
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        return 1;
    }
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return -1;
        }
        if (!strcmp(a, "--cache") || !strcmp(a, "--kind")) {
            const char *v = cli_value(argc, argv, &i, err);
            if (!v) return 2;
            if (a[2] == 'c') *cache_path = v;
            else r->kinds[r->kind_count++] = v;
            continue;
        }
        size_t n = strlen(a);
        if (a[0] == '-' || n < 8 || n > 64 || strspn(a, "0123456789abcdef") != n) {
            prt_err_set(err, PRT_ERR_ARG, a[0] == '-' ? "unknown option '%s' (try --help)"
                        : "'%s' is not a key: 8 to 64 lowercase hex digits, as ls prints it", a);
            return 2;
        }
        r->keys[r->key_count++] = a;
    }
    if (r->kind_count + r->key_count == 0) {
        prt_err_set(err, PRT_ERR_ARG, "name what to delete: --kind KIND or a KEY (try --help)");
        return 2;
    }
    return 0;
}

/* Lists the artifacts r selects into r->chosen: 1 with err set when a KEY names none or
 * several (nothing is deleted then). */
static int rm_check(prt_cache_t *cache, rm_sel_t *r, prt_err_t *err)
{
    if (prt_cache_list(cache, rm_pick, r))
        prt_err_set(err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
    else if (r->chosen.nomem)
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    for (size_t i = 0; !err->rc && i < r->key_count; i++)
        if (r->key_hits[i] != 1)
            prt_err_set(err, PRT_ERR_ARG, "key %s matches %zu artifacts, not one (nothing "
                        "deleted)", r->keys[i], r->key_hits[i]);
    return err->rc ? 1 : 0;
}

/* Deletes r->chosen, a line each and one for all. */
static int rm_delete(prt_cache_t *cache, const rm_sel_t *r, prt_err_t *err)
{
    uint64_t chunks = 0, bytes = 0;
    size_t done = 0;
    for (size_t k = 0; k < r->chosen.count; k++) {
        prt_cache_artifact_t info;
        bool found;
        if (prt_cache_artifact_get(cache, r->chosen.keys[k], &info, &found) ||
            (found && prt_cache_artifact_delete(cache, r->chosen.keys[k], &found))) {
            prt_err_set(err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
            return 1;
        }
        if (!found) continue; /* gone meanwhile */
        printf("rm: %s %s chunks=%llu bytes=%llu\n", info.kind, info.key_hex,
               (unsigned long long)info.chunks_present, (unsigned long long)info.bytes);
        chunks += info.chunks_present;
        bytes += info.bytes;
        done++;
    }
    printf("rm: artifacts=%zu chunks=%llu bytes=%llu\n", done, (unsigned long long)chunks,
           (unsigned long long)bytes);
    return 0;
}

/* `cache rm`: checks every selector against the listing, then deletes. */
static int cache_rm(int argc, char **argv)
{
    prt_err_t err = {0};
    rm_sel_t r = {0};
    farm_settings_t set;
    farm_settings_init(&set);
    prt_cache_t *cache = NULL;
    int code = rm_parse(argc, argv, &set.cache_path, &r, &err);
    if (code == 0 && prt_cache_open(set.cache_path, 0, &cache, &err)) code = 1;
    if (code == 0) code = rm_check(cache, &r, &err) || rm_delete(cache, &r, &err);
    if (code > 0) fprintf(stderr, "prt-coordinator cache rm: %s\n", err.msg);
    prt_cache_close(&cache);
    free(r.kinds);
    free(r.keys);
    free(r.key_hits);
    free(r.chosen.keys);
    free(r.chosen.kinds);
    return code < 0 ? 0 : code;
}

int cmd_cache(int argc, char **argv)
{
    farm_settings_t set;
    farm_plan_t plan = {0};
    prt_err_t err = {0};
    prt_cache_t *cache = NULL;
    key_list_t list = {0};
    bool del = false;
    farm_settings_init(&set);
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    const char *verb = argv[1];
    if (!strcmp(verb, "--help") || !strcmp(verb, "-h")) {
        usage(stdout);
        return 0;
    }
    if (!strcmp(verb, "rm")) return cache_rm(argc, argv);
    if (strcmp(verb, "ls") && strcmp(verb, "verify") && strcmp(verb, "digest")) {
        fprintf(stderr, "prt-coordinator cache: unknown verb '%s' (ls, verify, digest, rm)\n",
                verb);
        return 2;
    }
    int code = parse_cache(verb, argc, argv, &set, &del);
    if (code >= 0) return code;
    code = 1;
    if (prt_cache_open(set.cache_path, del ? 0 : PRT_CACHE_READONLY, &cache, &err)) goto fail;
    if (!strcmp(verb, "ls")) {
        if (prt_cache_list(cache, list_one, NULL)) goto cache_fail;
        code = 0;
        goto done;
    }
    if (gather_keys(&set, cache, &plan, &list, &err)) goto fail;
    code = 0;
    prt_cache_verify_report_t total = {0};
    for (size_t k = 0; k < list.count; k++) {
        int r = report_one(verb, del, cache, list.keys[k], list.kinds[k], &total);
        if (r < 0) goto cache_fail;
        if (r > 0) code = 1;
    }
    if (!strcmp(verb, "verify")) {
        printf("verify: artifacts=%llu good=%llu bad=%llu missing=%llu bytes=%llu\n",
               (unsigned long long)total.artifacts, (unsigned long long)total.good,
               (unsigned long long)total.bad, (unsigned long long)total.missing,
               (unsigned long long)total.bytes);
        if (total.bad) code = 1;
    }
    goto done;
cache_fail:
    code = 1;
    prt_err_set(&err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
fail:
    fprintf(stderr, "prt-coordinator cache %s: %s\n", verb, err.msg);
done:
    free(list.keys);
    free(list.kinds);
    farm_plan_clear(&plan);
    prt_cache_close(&cache);
    return code;
}
