/* vertex_coeffs.c: the plan's occlusion coefficients, chunk by chunk from the cache. */
#include "vertex_coeffs.h"

#include "sh.h"

#include <stdlib.h>
#include <string.h>

typedef struct walk {
    farm_coeffs_fn *fn;
    void *ctx;
    size_t stride; /* floats a stored vertex, (K+1)^2 */
    size_t V;      /* vertices */
    uint64_t seen; /* chunks taken */
    prt_err_t *err;
} walk_t;

/* Chunk index's bytes to fn, checked against its vertices. */
static prt_rc_t walk_take(walk_t *w, uint64_t index, const void *data, size_t length)
{
    size_t v0 = (size_t)index * FARM_CHUNK_VERTICES;
    size_t n = v0 < w->V ? (w->V - v0 < FARM_CHUNK_VERTICES ? w->V - v0 : FARM_CHUNK_VERTICES) : 0;
    if (n == 0 || length != n * w->stride * sizeof(float))
        return prt_err_set(w->err, PRT_ERR_CACHE, "coefficient chunk %llu has %zu bytes, expected "
                           "%zu", (unsigned long long)index, length, n * w->stride * sizeof(float));
    return w->fn(w->ctx, v0, n, data, w->stride);
}

static prt_rc_t walk_chunk(void *ctx, uint64_t index, const void *data, size_t length)
{
    walk_t *w = ctx;
    if (index != w->seen)
        return prt_err_set(w->err, PRT_ERR_CACHE, "coefficient chunk %llu is missing",
                           (unsigned long long)w->seen);
    w->seen++;
    return walk_take(w, index, data, length);
}

/* The key and walk of the coefficients at the lowest complete degree >= 2L. */
static prt_rc_t walk_find(prt_cache_t *cache, const farm_plan_t *plan, int L, farm_coeffs_fn *fn,
                          void *ctx, uint8_t key[PRT_CACHE_KEY_SIZE], walk_t *w, prt_err_t *err)
{
    int K;
    prt_rc_t rc = farm_find_coeffs(plan, cache, L, &K, key, err);
    if (rc) return rc;
    if (K < 0)
        return prt_err_set(err, PRT_ERR_CACHE, "the cache holds no complete occlusion "
                           "coefficients for degree %d of this mesh (bake it first)", L);
    *w = (walk_t){fn, ctx, prt_sh_count(K), plan->mesh->vertex_count, 0, err};
    return PRT_OK;
}

prt_rc_t farm_coeffs_walk_some(prt_cache_t *cache, const farm_plan_t *plan, int L,
                               const uint64_t *chunks, size_t count, farm_coeffs_fn *fn,
                               void *ctx, prt_err_t *err)
{
    uint8_t key[PRT_CACHE_KEY_SIZE];
    walk_t w = {0};
    prt_rc_t rc = walk_find(cache, plan, L, fn, ctx, key, &w, err);
    for (size_t i = 0; !rc && i < count; i++) {
        void *data = NULL;
        size_t length = 0;
        rc = prt_cache_get(cache, key, chunks[i], &data, &length, NULL);
        if (rc) prt_err_set(err, rc, "reading the occlusion coefficients: %s",
                            prt_cache_errmsg(cache));
        else rc = walk_take(&w, chunks[i], data, length);
        free(data);
    }
    return rc;
}

prt_rc_t farm_coeffs_walk(prt_cache_t *cache, const farm_plan_t *plan, int L, farm_coeffs_fn *fn,
                          void *ctx, prt_err_t *err)
{
    uint8_t key[PRT_CACHE_KEY_SIZE];
    walk_t w = {0};
    prt_rc_t rc = walk_find(cache, plan, L, fn, ctx, key, &w, err);
    if (rc) return rc;
    size_t chunk_bytes = FARM_CHUNK_VERTICES * w.stride * sizeof(float);
    float *chunk = malloc(chunk_bytes);
    if (!chunk) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    rc = prt_cache_read_each(cache, key, chunk, chunk_bytes, w.V * w.stride * sizeof(float),
                             walk_chunk, &w);
    if (rc && !err->rc)
        prt_err_set(err, rc, "reading the occlusion coefficients: %s", prt_cache_errmsg(cache));
    if (!rc && w.seen != plan->chunk_count)
        rc = prt_err_set(err, PRT_ERR_CACHE, "the cache lacks %llu of %llu coefficient chunks",
                         (unsigned long long)(plan->chunk_count - w.seen),
                         (unsigned long long)plan->chunk_count);
    free(chunk);
    return rc;
}

typedef struct gather {
    float *out;
    size_t NK; /* floats kept a vertex, (2L+1)^2 */
} gather_t;

static prt_rc_t gather_rows(void *ctx, uint64_t v0, size_t n, const float *c, size_t stride)
{
    gather_t *g = ctx;
    for (size_t i = 0; i < n; i++)
        memcpy(g->out + (v0 + i) * g->NK, c + i * stride, g->NK * sizeof(float));
    return PRT_OK;
}

prt_rc_t farm_coeffs_read(prt_cache_t *cache, const farm_plan_t *plan, int L, float **out,
                          prt_err_t *err)
{
    *out = NULL;
    if (L < 0 || L > PRT_MAX_DEGREE)
        return prt_err_set(err, PRT_ERR_ARG, "degree %d out of range 0..%d", L, PRT_MAX_DEGREE);
    gather_t g = {NULL, prt_sh_count(2 * L)};
    size_t V = plan->mesh->vertex_count;
    if (!(g.out = malloc((V ? V : 1) * g.NK * sizeof(float))))
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu vertices' coefficients", V);
    prt_rc_t rc = farm_coeffs_walk(cache, plan, L, gather_rows, &g, err);
    if (rc) {
        free(g.out);
        return rc;
    }
    *out = g.out;
    return PRT_OK;
}
