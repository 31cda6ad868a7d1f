/* cmd_cache.c: `cache ls|verify|digest`: what the cache holds, whether every chunk is sound,
 * and the SHA-256 of an artifact's bytes in vertex order (so two bakes compare exactly). */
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
            "\n"
            "ls lists the artifacts. verify reads every chunk and checks its checksum (--delete\n"
            "removes the bad ones, so the next bake computes them again). digest prints, for\n"
            "each artifact, the SHA-256 of its bytes in vertex order: occlusion bits, their SH\n"
            "coefficients (\"transfer\"); equal digests mean identical results, whatever the\n"
            "job size, worker count or processor. With bake settings (--mesh FILE ...) verify\n"
            "and digest look only at that bake's artifacts; without, at every artifact.\n"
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

int cmd_cache(int argc, char **argv)
{
    farm_settings_t set;
    farm_plan_t plan = {0};
    prt_err_t err = {0};
    prt_cache_t *cache = NULL;
    key_list_t list = {0};
    bool del = false;
    int code = 2;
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
    if (strcmp(verb, "ls") && strcmp(verb, "verify") && strcmp(verb, "digest")) {
        fprintf(stderr, "prt-coordinator cache: unknown verb '%s' (ls, verify, digest)\n", verb);
        return 2;
    }
    for (int i = 2; i < argc; i++) {
        int r = farm_settings_option(&set, argc, argv, &i, &err);
        if (r < 0) goto fail;
        if (r > 0) continue;
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(argv[i], "--delete") && !strcmp(verb, "verify")) {
            del = true;
        } else {
            prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
            goto fail;
        }
    }
    code = 1;
    if (prt_cache_open(set.cache_path, del ? 0 : PRT_CACHE_READONLY, &cache, &err)) goto fail;
    if (!strcmp(verb, "ls")) {
        if (prt_cache_list(cache, list_one, NULL)) goto cache_fail;
        code = 0;
        goto done;
    }
    if (set.mesh_path) {
        if (farm_plan_make(&set, &plan, &err)) goto fail;
        list.keys = malloc(2 * sizeof *list.keys);
        list.kinds = malloc(2 * sizeof *list.kinds);
        if (!list.keys || !list.kinds) {
            prt_err_set(&err, PRT_ERR_NOMEM, "out of memory");
            goto fail;
        }
        memcpy(list.keys[0], plan.occlusion_key, PRT_CACHE_KEY_SIZE);
        memcpy(list.keys[1], plan.transfer_key, PRT_CACHE_KEY_SIZE);
        snprintf(list.kinds[0], sizeof list.kinds[0], "occlusion");
        snprintf(list.kinds[1], sizeof list.kinds[1], "transfer");
        list.count = list.cap = 2;
    } else {
        if (prt_cache_list(cache, collect, &list)) goto cache_fail;
        if (list.nomem) {
            prt_err_set(&err, PRT_ERR_NOMEM, "out of memory");
            goto fail;
        }
    }
    code = 0;
    prt_cache_verify_report_t total = {0};
    for (size_t k = 0; k < list.count; k++) {
        char hex[65];
        prt_sha256_hex(list.keys[k], hex);
        prt_cache_artifact_t info;
        bool found = false;
        if (prt_cache_artifact_get(cache, list.keys[k], &info, &found)) goto cache_fail;
        if (!found) {
            printf("%-10s %s absent\n", list.kinds[k], hex);
            code = 1;
            continue;
        }
        if (!strcmp(verb, "digest")) {
            char dhex[65];
            uint8_t digest[PRT_SHA256_DIGEST_SIZE];
            if (prt_cache_digest(cache, list.keys[k], digest, dhex)) {
                printf("%-10s %s %s\n", list.kinds[k], hex, prt_cache_errmsg(cache));
                code = 1;
            } else {
                printf("%-10s %s %s\n", list.kinds[k], hex, dhex);
            }
        } else {
            prt_cache_verify_report_t r = {0};
            if (prt_cache_verify(cache, list.keys[k], del ? PRT_CACHE_VERIFY_DELETE : 0, report_bad,
                                 NULL, &r))
                goto cache_fail;
            printf("%-10s %s good=%llu bad=%llu missing=%llu%s\n", list.kinds[k], hex,
                   (unsigned long long)r.good, (unsigned long long)r.bad,
                   (unsigned long long)r.missing, del && r.deleted ? " (bad chunks deleted)" : "");
            total.artifacts++;
            total.good += r.good;
            total.bad += r.bad;
            total.missing += r.missing;
            total.bytes += r.bytes;
        }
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
