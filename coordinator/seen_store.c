/* seen_store.c: the coefficients of the vertices an image sees, as a cache artifact. */
#include "seen_store.h"

#include "farm.h"
#include "sha256.h"

#include <stdio.h>
#include <string.h>

bool seen_store_pays(size_t count, size_t chunks)
{
    return count > 0 && chunks * FARM_CHUNK_VERTICES >= SEEN_STORE_RATIO * count;
}

void seen_store_key(const uint8_t coeff_key[PRT_CACHE_KEY_SIZE], int K, const uint32_t *only,
                    size_t count, uint8_t key[PRT_CACHE_KEY_SIZE])
{
    prt_sha256_t sha;
    uint8_t rows[PRT_SHA256_DIGEST_SIZE], le[4 * 256];
    prt_sha256_init(&sha);
    for (size_t i = 0; i < count;) {
        size_t n = 0;
        for (; i < count && n < sizeof le; i++, n += 4)
            for (int b = 0; b < 4; b++) le[n + b] = (uint8_t)(only[i] >> 8 * b);
        prt_sha256_update(&sha, le, n);
    }
    prt_sha256_final(&sha, rows);
    prt_cache_key_t k;
    prt_cache_key_init(&k);
    prt_cache_key_add_str(&k, "prtfarm seen");
    prt_cache_key_add_u64(&k, 1);
    prt_cache_key_add_bytes(&k, coeff_key, PRT_CACHE_KEY_SIZE);
    prt_cache_key_add_u64(&k, (uint64_t)K);
    prt_cache_key_add_u64(&k, SEEN_STORE_ROWS);
    prt_cache_key_add_bytes(&k, rows, sizeof rows);
    prt_cache_key_final(&k, key, NULL);
}

static void stop(seen_store_t *s, const char *what)
{
    fprintf(stderr, "prt-coordinator %s: the seen vertices' coefficients are not kept (%s: %s)\n",
            s->name, what, prt_cache_errmsg(s->cache));
    prt_cache_close(&s->cache);
}

void seen_store_begin(seen_store_t *s, const char *name, const char *path,
                      const uint8_t key[PRT_CACHE_KEY_SIZE], size_t count, size_t stride, int K)
{
    prt_err_t err = {0};
    s->cache = NULL;
    s->stride = stride;
    s->name = name;
    memcpy(s->key, key, PRT_CACHE_KEY_SIZE);
    if (prt_cache_open(path, 0, &s->cache, &err)) {
        fprintf(stderr, "prt-coordinator %s: the seen vertices' coefficients are not kept (%s)\n",
                name, err.msg);
        return;
    }
    char settings[128];
    snprintf(settings, sizeof settings, "coefficients of degree %d of the %zu vertices an image "
             "sees", K, count);
    uint64_t chunks = (count + SEEN_STORE_ROWS - 1) / SEEN_STORE_ROWS;
    if (prt_cache_artifact_put(s->cache, key, "seen", settings, chunks, NULL))
        stop(s, "declaring it");
}

void seen_store_put(seen_store_t *s, size_t row0, size_t n, const float *rows)
{
    enum { MAX = 64 };
    prt_cache_chunk_t c[MAX];
    size_t k = 0;
    for (size_t r = 0; s->cache && r < n; r += SEEN_STORE_ROWS) {
        size_t m = n - r < SEEN_STORE_ROWS ? n - r : SEEN_STORE_ROWS;
        c[k++] = (prt_cache_chunk_t){(row0 + r) / SEEN_STORE_ROWS, rows + r * s->stride,
                                     m * s->stride * sizeof(float)};
        if (k == MAX || r + m == n) {
            prt_cache_batch_t b = {s->key, c, k};
            if (prt_cache_put_batch(s->cache, &b, 1, NULL)) stop(s, "storing it");
            k = 0;
        }
    }
}

void seen_store_end(seen_store_t *s) { prt_cache_close(&s->cache); }
