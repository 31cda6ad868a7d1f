/* vertex_light.c: the vertex light of the image commands, chunk by chunk from the cache, and
 * the part of a mesh an image sees. */
#include "vertex_light.h"
#include "vertex_coeffs.h"
#include "seen_store.h"

#include "accel.h"
#include "sh.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Chunks of coefficients relit at once, on the render's threads. */
#define LIGHT_GROUP_CHUNKS 64

static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return (x > y) - (x < y);
}

/* Sorts a[0 .. n) and drops repeats; returns how many are left. */
static size_t sort_unique(uint32_t *a, size_t n)
{
    if (n == 0) return 0;
    qsort(a, n, sizeof *a, cmp_u32);
    size_t k = 1;
    for (size_t i = 1; i < n; i++)
        if (a[i] != a[k - 1]) a[k++] = a[i];
    return k;
}

/* The position of x in the ascending a[0 .. n), which holds it. */
static uint32_t rank_of(const uint32_t *a, size_t n, uint32_t x)
{
    size_t lo = 0, hi = n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (a[mid] < x) lo = mid + 1;
        else hi = mid;
    }
    return (uint32_t)lo;
}

/* The hit triangles of the pixels, ascending, once each, into *tris (*count of them). */
static prt_rc_t hit_triangles(const prt_mesh_t *mesh, const prt_trace_pixel_t *pixels, size_t P,
                              uint32_t **tris, size_t *count, prt_err_t *err)
{
    size_t n = 0;
    *tris = malloc((P ? P : 1) * sizeof **tris);
    if (!*tris) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu pixels", P);
    for (size_t i = 0; i < P; i++) {
        uint32_t t = pixels[i].triangle;
        if (t == PRT_NO_HIT) continue;
        if (t >= mesh->triangle_count)
            return prt_err_set(err, PRT_ERR_ARG, "shade: pixel %zu hits triangle %u of a mesh "
                               "of %zu", i, t, mesh->triangle_count);
        (*tris)[n++] = t;
    }
    *count = sort_unique(*tris, n);
    return PRT_OK;
}

prt_rc_t image_visible_make(const prt_mesh_t *mesh, prt_trace_pixel_t *pixels, size_t P,
                            image_visible_t *out, prt_err_t *err)
{
    memset(out, 0, sizeof *out);
    uint32_t *tris = NULL;
    size_t T = 0, V = 0;
    prt_mesh_t *m = &out->mesh;
    prt_rc_t rc = hit_triangles(mesh, pixels, P, &tris, &T, err);
    if (rc) goto fail;
    out->vertices = malloc((T ? 3 * T : 1) * sizeof *out->vertices);
    m->triangles = malloc((T ? 3 * T : 1) * sizeof *m->triangles);
    if (!out->vertices || !m->triangles) goto nomem;
    for (size_t k = 0; k < T; k++)
        memcpy(out->vertices + 3 * k, mesh->triangles + 3 * (size_t)tris[k], 3 * sizeof(uint32_t));
    V = sort_unique(out->vertices, 3 * T);
    m->positions = malloc((V ? V : 1) * 3 * sizeof *m->positions);
    m->normals = malloc((V ? V : 1) * 3 * sizeof *m->normals);
    if (!m->positions || !m->normals) goto nomem;
    for (size_t v = 0; v < V; v++) {
        memcpy(m->positions + 3 * v, mesh->positions + 3 * (size_t)out->vertices[v], 3 * sizeof(float));
        memcpy(m->normals + 3 * v, mesh->normals + 3 * (size_t)out->vertices[v], 3 * sizeof(float));
    }
    for (size_t k = 0; k < 3 * T; k++)
        m->triangles[k] = rank_of(out->vertices, V, mesh->triangles[3 * (size_t)tris[k / 3] + k % 3]);
    for (size_t i = 0; i < P; i++)
        if (pixels[i].triangle != PRT_NO_HIT) pixels[i].triangle = rank_of(tris, T, pixels[i].triangle);
    m->vertex_count = V;
    m->triangle_count = T;
    memcpy(m->bounds_min, mesh->bounds_min, sizeof m->bounds_min);
    memcpy(m->bounds_max, mesh->bounds_max, sizeof m->bounds_max);
    memcpy(m->hash, mesh->hash, sizeof m->hash);
    free(tris);
    return PRT_OK;
nomem:
    rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the %zu triangles the image hits", T);
fail:
    free(tris);
    image_visible_free(out);
    return rc;
}

void image_visible_free(image_visible_t *v)
{
    if (!v) return;
    free(v->mesh.positions);
    free(v->mesh.normals);
    free(v->mesh.triangles);
    free(v->vertices);
    memset(v, 0, sizeof *v);
}

/* The coefficients as the cache reads them: the rows wanted gathered into groups of
 * LIGHT_GROUP_CHUNKS chunks, each group relit on the threads, so that the coefficients are
 * never held whole. */
typedef struct light_walk {
    const prt_relight_t *relight; /* A(e) */
    int threads;                  /* relight threads */
    size_t N, V;                  /* light coefficients, vertices */
    const uint32_t *only;         /* the vertices wanted, ascending (NULL: all) */
    size_t only_count;            /* how many */
    size_t next;                  /* the next of them to take */
    float *group;                 /* LIGHT_GROUP_CHUNKS chunks of coefficients */
    size_t stride;                /* floats a stored vertex (0 until the first chunk) */
    size_t group_v0;              /* the row of the group's first vertex */
    size_t group_n;               /* vertices in it so far */
    float *light;                 /* the rows' light, filled (with fn: one group's) */
    seen_store_t *store;          /* keeps the rows of only as they are read, or NULL */
    image_light_fn *fn;           /* takes each group's light, or NULL */
    void *ctx;                    /* fn's */
    prt_err_t *err;               /* why a group was refused */
} light_walk_t;

static prt_rc_t light_flush(light_walk_t *w)
{
    if (w->group_n == 0) return PRT_OK;
    if (w->store) seen_store_put(w->store, w->group_v0, w->group_n, w->group);
    float *light = w->fn ? w->light : w->light + w->group_v0 * 3 * w->N;
    prt_rc_t rc = prt_relight_vertices(w->relight, w->group, w->stride, w->group_n, w->threads,
                                       light, w->err);
    if (!rc && w->fn) rc = w->fn(w->ctx, w->group_v0, w->group_n, light);
    w->group_v0 += w->group_n;
    w->group_n = 0;
    return rc;
}

static prt_rc_t light_chunk(void *ctx, uint64_t v0, size_t n, const float *c, size_t stride)
{
    light_walk_t *w = ctx;
    const size_t room = LIGHT_GROUP_CHUNKS * FARM_CHUNK_VERTICES;
    prt_rc_t rc = PRT_OK;
    if (!w->group) {
        w->stride = stride;
        w->group = malloc(room * stride * sizeof(float));
        if (!w->group) return prt_err_set(w->err, PRT_ERR_NOMEM, "out of memory");
    }
    if (!w->only) {
        memcpy(w->group + w->group_n * stride, c, n * stride * sizeof(float));
        w->group_n += n;
        if (w->group_n == room) rc = light_flush(w);
    }
    for (; w->only && !rc && w->next < w->only_count && w->only[w->next] < v0 + n; w->next++) {
        memcpy(w->group + w->group_n++ * stride, c + (w->only[w->next] - v0) * stride,
               stride * sizeof(float));
        if (w->group_n == room) rc = light_flush(w);
    }
    if (!rc && v0 + n == w->V) rc = light_flush(w);
    return rc;
}

/* One chunk of a seen artifact (seen_store.h) to light_chunk, its rows numbered from 0. */
static prt_rc_t seen_chunk(void *ctx, uint64_t index, const void *data, size_t length)
{
    light_walk_t *w = ctx;
    size_t n = length / (w->stride * sizeof(float));
    if (n == 0 || n * w->stride * sizeof(float) != length)
        return prt_err_set(w->err, PRT_ERR_CACHE, "seen chunk %llu has %zu bytes",
                           (unsigned long long)index, length);
    return light_chunk(w, index * SEEN_STORE_ROWS, n, data, w->stride);
}

/* The light of w->only from the seen artifact key (complete) of stride floats a row. A
 * chunk that does not read leaves w as it was and returns PRT_ERR_CACHE. */
static prt_rc_t seen_walk(prt_cache_t *cache, const uint8_t *key, size_t stride,
                          light_walk_t *w)
{
    light_walk_t seen = *w;
    seen.only = NULL;
    seen.V = w->only_count;
    seen.stride = stride;
    size_t chunk = SEEN_STORE_ROWS * stride * sizeof(float);
    float *buf = malloc(chunk);
    prt_rc_t rc = !buf ? prt_err_set(w->err, PRT_ERR_NOMEM, "out of memory")
                       : prt_cache_read_each(cache, key, buf, chunk,
                                             w->only_count * stride * sizeof(float), seen_chunk,
                                             &seen);
    if (rc == PRT_ERR_CACHE && !w->err->rc)
        prt_err_set(w->err, rc, "%s", prt_cache_errmsg(cache));
    free(buf);
    free(seen.group);
    return rc;
}

/* The light of w->only (set up but for the relight's fields) from the chunks that hold
 * them, or from their seen artifact when keeping one pays and keep is given: read when
 * complete, else written as the chunks are read. */
static prt_rc_t light_only(prt_cache_t *cache, const farm_plan_t *plan, int L, image_keep_t *keep,
                           light_walk_t *w, prt_err_t *err)
{
    uint64_t *chunks = malloc((w->only_count ? w->only_count : 1) * sizeof *chunks);
    size_t count = 0;
    if (!chunks) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    for (size_t i = 0; i < w->only_count; i++) {
        uint64_t c = w->only[i] / FARM_CHUNK_VERTICES;
        if (count == 0 || chunks[count - 1] != c) chunks[count++] = c;
    }
    int K = -1;
    uint8_t ckey[PRT_CACHE_KEY_SIZE], skey[PRT_CACHE_KEY_SIZE];
    seen_store_t store = {0};
    bool complete = false;
    prt_rc_t rc = PRT_OK;
    if (keep && seen_store_pays(w->only_count, count))
        rc = farm_find_coeffs(plan, cache, L, &K, ckey, err);
    if (!rc && K >= 0) {
        seen_store_key(ckey, K, w->only, w->only_count, skey);
        if (prt_cache_complete(cache, skey, &complete)) complete = false;
        if (complete && (rc = seen_walk(cache, skey, prt_sh_count(K), w)) != PRT_ERR_CACHE) {
            keep->read = !rc;
            goto done;
        }
        if (complete) {
            fprintf(stderr, "prt-coordinator render: the seen vertices' coefficients: %s; "
                    "reading them from the mesh's chunks\n", err->msg);
            prt_err_clear(err);
            rc = PRT_OK;
        }
        seen_store_begin(&store, "render", keep->cache_path, skey, w->only_count,
                         prt_sh_count(K), K);
        if (store.cache) w->store = &store;
    }
    if (!rc) rc = farm_coeffs_walk_some(cache, plan, L, chunks, count, light_chunk, w, err);
    if (!rc) rc = light_flush(w); /* the last chunk read may not be the mesh's last */
    if (!rc && store.cache) keep->kept = true;
done:
    seen_store_end(&store);
    w->store = NULL;
    free(chunks);
    return rc;
}

/* Walks the coefficients into w (set up but for the relight's fields). */
static prt_rc_t light_walk(prt_cache_t *cache, const farm_plan_t *plan,
                           const prt_relight_t *relight, int threads, image_keep_t *keep,
                           light_walk_t *w, prt_err_t *err)
{
    w->relight = relight;
    w->threads = threads;
    w->N = prt_sh_count(prt_relight_degree(relight));
    w->V = plan->mesh->vertex_count;
    w->err = err;
    const int L = prt_relight_degree(relight);
    prt_rc_t rc = w->only ? light_only(cache, plan, L, keep, w, err)
                          : farm_coeffs_walk(cache, plan, L, light_chunk, w, err);
    free(w->group);
    return rc;
}

prt_rc_t image_vertex_light(prt_cache_t *cache, const farm_plan_t *plan,
                            const prt_relight_t *relight, int threads, const uint32_t *only,
                            size_t count, image_keep_t *keep, float *light, prt_err_t *err)
{
    light_walk_t w = {0};
    w.only = only;
    w.only_count = only ? count : 0;
    w.light = light;
    return light_walk(cache, plan, relight, threads, keep, &w, err);
}

prt_rc_t image_vertex_light_each(prt_cache_t *cache, const farm_plan_t *plan,
                                 const prt_relight_t *relight, int threads, image_light_fn *fn,
                                 void *ctx, prt_err_t *err)
{
    size_t N = prt_sh_count(prt_relight_degree(relight));
    light_walk_t w = {0};
    w.fn = fn;
    w.ctx = ctx;
    w.light = malloc(LIGHT_GROUP_CHUNKS * FARM_CHUNK_VERTICES * 3 * N * sizeof(float));
    if (!w.light) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    prt_rc_t rc = light_walk(cache, plan, relight, threads, NULL, &w, err);
    free(w.light);
    return rc;
}
