/* mesh.c: the mesh's lifecycle and the finishing step every mesh passes through (validation,
 * welding, degenerate and unreferenced removal, normals, bounds, content hash). */
#include "mesh.h"

#include "sha256.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DROPPED UINT32_MAX /* remap value of a vertex that is removed */

void prt_mesh_destroy(prt_mesh_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_mesh_t *self = *self_p;
    free(self->positions);
    free(self->normals);
    free(self->triangles);
    free(self);
    *self_p = NULL;
}

static void put_u64(uint8_t *b, uint64_t v)
{
    for (int i = 0; i < 8; i++) b[i] = (uint8_t)(v >> (8 * i));
}

static void put_u32(uint8_t *b, uint32_t v)
{
    for (int i = 0; i < 4; i++) b[i] = (uint8_t)(v >> (8 * i));
}

void prt_mesh_hash(const prt_mesh_t *mesh, uint8_t out[32])
{
    prt_sha256_t ctx;
    uint8_t buf[4096];
    size_t used = 0;
    prt_sha256_init(&ctx);
    put_u64(buf, mesh->vertex_count);
    put_u64(buf + 8, mesh->triangle_count);
    prt_sha256_update(&ctx, buf, 16);
    /* Encode through a buffer so the digest does not depend on the host's byte order. */
    for (size_t i = 0; i < 3 * mesh->vertex_count; i++) {
        uint32_t bits;
        memcpy(&bits, &mesh->positions[i], 4);
        put_u32(buf + used, bits);
        used += 4;
        if (used == sizeof buf) {
            prt_sha256_update(&ctx, buf, used);
            used = 0;
        }
    }
    for (size_t i = 0; i < 3 * mesh->triangle_count; i++) {
        put_u32(buf + used, mesh->triangles[i]);
        used += 4;
        if (used == sizeof buf) {
            prt_sha256_update(&ctx, buf, used);
            used = 0;
        }
    }
    prt_sha256_update(&ctx, buf, used);
    prt_sha256_final(&ctx, out);
}

/* A vertex position and its index, sorted to find identical positions. */
typedef struct weld_key {
    float p[3];   /* position, -0 already turned into +0 */
    uint32_t idx; /* original vertex index */
} weld_key_t;

static int weld_cmp(const void *a, const void *b)
{
    const weld_key_t *x = a, *y = b;
    for (int k = 0; k < 3; k++) {
        if (x->p[k] < y->p[k]) return -1;
        if (x->p[k] > y->p[k]) return 1;
    }
    return (x->idx > y->idx) - (x->idx < y->idx);
}

static double tri_cross(const float *pos, const uint32_t *t, double c[3])
{
    const float *a = &pos[3 * t[0]], *b = &pos[3 * t[1]], *d = &pos[3 * t[2]];
    double e1[3] = {(double)b[0] - a[0], (double)b[1] - a[1], (double)b[2] - a[2]};
    double e2[3] = {(double)d[0] - a[0], (double)d[1] - a[1], (double)d[2] - a[2]};
    c[0] = e1[1] * e2[2] - e1[2] * e2[1];
    c[1] = e1[2] * e2[0] - e1[0] * e2[2];
    c[2] = e1[0] * e2[1] - e1[1] * e2[0];
    return c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
}

prt_rc_t prt_mesh_adopt_arrays(const char *name, float *positions, size_t vertex_count,
                               uint32_t *triangles, size_t triangle_count,
                               const prt_mesh_load_opts_t *opts, prt_mesh_t **out, prt_err_t *err)
{
    static const prt_mesh_load_opts_t defaults = {0};
    prt_rc_t rc = PRT_OK;
    prt_mesh_t *m = NULL;
    uint32_t *map = NULL;
    weld_key_t *keys = NULL;
    double *acc = NULL, *best = NULL;
    if (!opts) opts = &defaults;
    if (!name) name = "mesh";
    *out = NULL;

    m = calloc(1, sizeof *m);
    if (!m) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for the mesh", name);
        goto fail;
    }
    m->positions = positions;
    m->triangles = triangles;
    positions = NULL;
    triangles = NULL;
    m->vertex_count = vertex_count;
    m->triangle_count = triangle_count;

    /* Validation. */
    if (triangle_count == 0) {
        rc = prt_err_set(err, PRT_ERR_FORMAT, "%s: no faces (%zu vertices, 0 triangles)", name,
                         vertex_count);
        goto fail;
    }
    if (vertex_count > UINT32_MAX || triangle_count > SIZE_MAX / (3 * sizeof(uint32_t))) {
        rc = prt_err_set(err, PRT_ERR_UNSUPPORTED, "%s: %zu vertices, %zu triangles: too many",
                         name, vertex_count, triangle_count);
        goto fail;
    }
    for (size_t v = 0; v < vertex_count; v++) {
        for (int k = 0; k < 3; k++) {
            float *c = &m->positions[3 * v + k];
            if (!isfinite(*c)) {
                rc = prt_err_set(err, PRT_ERR_NUMERIC,
                                 "%s: vertex %zu has a non-finite coordinate %c = %g", name, v,
                                 "xyz"[k], (double)*c);
                goto fail;
            }
            *c += 0.0f; /* -0 becomes +0 */
        }
    }
    for (size_t t = 0; t < triangle_count; t++) {
        for (int k = 0; k < 3; k++) {
            uint32_t i = m->triangles[3 * t + k];
            if (i >= vertex_count) {
                rc = prt_err_set(err, PRT_ERR_FORMAT,
                                 "%s: triangle %zu has vertex index %lu >= %zu vertices", name, t,
                                 (unsigned long)i, vertex_count);
                goto fail;
            }
        }
    }

    map = malloc(vertex_count * sizeof *map);
    if (!map) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for %zu vertices", name,
                         vertex_count);
        goto fail;
    }

    /* Welding: every vertex maps to the first vertex at its position. */
    if (opts->weld && vertex_count > 1) {
        keys = malloc(vertex_count * sizeof *keys);
        if (!keys) {
            rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory welding %zu vertices", name,
                             vertex_count);
            goto fail;
        }
        for (size_t v = 0; v < vertex_count; v++) {
            memcpy(keys[v].p, &m->positions[3 * v], sizeof keys[v].p);
            keys[v].idx = (uint32_t)v;
        }
        qsort(keys, vertex_count, sizeof *keys, weld_cmp);
        uint32_t *first = map; /* first[v]: the lowest index at v's position */
        size_t run = 0;
        for (size_t s = 0; s < vertex_count; s++) {
            if (s > 0 && memcmp(keys[s].p, keys[run].p, sizeof keys[s].p) != 0) run = s;
            first[keys[s].idx] = keys[run].idx;
        }
        /* Renumber: a vertex that is its own first keeps a slot. */
        size_t kept = 0, merged = 0;
        for (size_t v = 0; v < vertex_count; v++) {
            if (first[v] == v) {
                first[v] = (uint32_t)kept;
                memmove(&m->positions[3 * kept], &m->positions[3 * v], 3 * sizeof(float));
                kept++;
            } else {
                first[v] = first[first[v]]; /* first[v] < v: already renumbered */
                merged++;
            }
        }
        for (size_t i = 0; i < 3 * triangle_count; i++) m->triangles[i] = first[m->triangles[i]];
        m->vertex_count = vertex_count = kept;
        m->welded = merged;
        free(keys);
        keys = NULL;
    }

    /* Zero-area triangles (repeated corners included). */
    {
        size_t kept = 0;
        for (size_t t = 0; t < triangle_count; t++) {
            double c[3];
            if (tri_cross(m->positions, &m->triangles[3 * t], c) > 0.0) {
                memmove(&m->triangles[3 * kept], &m->triangles[3 * t], 3 * sizeof(uint32_t));
                kept++;
            }
        }
        m->dropped_degenerate = triangle_count - kept;
        m->triangle_count = triangle_count = kept;
        if (kept == 0) {
            rc = prt_err_set(err, PRT_ERR_FORMAT,
                             "%s: no faces with non-zero area (%zu degenerate dropped)", name,
                             m->dropped_degenerate);
            goto fail;
        }
    }

    /* Unreferenced vertices. */
    {
        memset(map, 0, vertex_count * sizeof *map);
        for (size_t i = 0; i < 3 * triangle_count; i++) map[m->triangles[i]] = 1;
        size_t unused = 0, first_unused = 0;
        for (size_t v = 0; v < vertex_count; v++) {
            if (!map[v]) {
                if (unused == 0) first_unused = v;
                unused++;
            }
        }
        if (unused && !opts->drop_unreferenced) {
            rc = prt_err_set(err, PRT_ERR_FORMAT,
                             "%s: vertex %zu is used by no face (%zu such vertices of %zu; they "
                             "have no normal)",
                             name, first_unused, unused, vertex_count);
            goto fail;
        }
        if (unused) {
            size_t kept = 0;
            for (size_t v = 0; v < vertex_count; v++) {
                if (map[v]) {
                    map[v] = (uint32_t)kept;
                    memmove(&m->positions[3 * kept], &m->positions[3 * v], 3 * sizeof(float));
                    kept++;
                } else {
                    map[v] = DROPPED;
                }
            }
            for (size_t i = 0; i < 3 * triangle_count; i++) m->triangles[i] = map[m->triangles[i]];
            m->dropped_unreferenced = unused;
            m->vertex_count = vertex_count = kept;
        }
    }
    free(map);
    map = NULL;

    /* Shrink the arrays to their final sizes (a failed shrink keeps the larger block). */
    {
        float *p = realloc(m->positions, 3 * vertex_count * sizeof(float));
        if (p) m->positions = p;
        uint32_t *t = realloc(m->triangles, 3 * triangle_count * sizeof(uint32_t));
        if (t) m->triangles = t;
    }

    /* Area-weighted normals: the cross product of a triangle's edges is its normal scaled by
     * twice its area. */
    m->normals = malloc(3 * vertex_count * sizeof(float));
    acc = calloc(3 * vertex_count, sizeof *acc);
    if (!m->normals || !acc) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for %zu normals", name,
                         vertex_count);
        goto fail;
    }
    for (size_t t = 0; t < triangle_count; t++) {
        double c[3];
        const uint32_t *tri = &m->triangles[3 * t];
        tri_cross(m->positions, tri, c);
        for (int k = 0; k < 3; k++)
            for (int a = 0; a < 3; a++) acc[3 * tri[k] + a] += c[a];
    }
    for (size_t v = 0; v < vertex_count; v++) {
        double *n = &acc[3 * v];
        double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (len > 0.0 && isfinite(len)) {
            for (int a = 0; a < 3; a++) m->normals[3 * v + a] = (float)(n[a] / len);
        } else {
            if (!best) {
                best = calloc(vertex_count, sizeof *best);
                if (!best) {
                    rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for normals", name);
                    goto fail;
                }
            }
            best[v] = -1.0; /* marks a vertex in need of its largest face's normal */
            m->fallback_normals++;
        }
    }
    if (best) {
        for (size_t t = 0; t < triangle_count; t++) {
            double c[3];
            const uint32_t *tri = &m->triangles[3 * t];
            double a2 = tri_cross(m->positions, tri, c), len = sqrt(a2);
            for (int k = 0; k < 3; k++) {
                size_t v = tri[k];
                if (best[v] < 0.0 || (best[v] > 0.0 && a2 > best[v])) {
                    best[v] = a2;
                    for (int a = 0; a < 3; a++) m->normals[3 * v + a] = (float)(c[a] / len);
                }
            }
        }
    }

    /* Bounds and hash. */
    for (int a = 0; a < 3; a++) m->bounds_min[a] = m->bounds_max[a] = m->positions[a];
    for (size_t v = 1; v < vertex_count; v++) {
        for (int a = 0; a < 3; a++) {
            float c = m->positions[3 * v + a];
            if (c < m->bounds_min[a]) m->bounds_min[a] = c;
            if (c > m->bounds_max[a]) m->bounds_max[a] = c;
        }
    }
    prt_mesh_hash(m, m->hash);

    free(acc);
    free(best);
    *out = m;
    return PRT_OK;

fail:
    free(positions);
    free(triangles);
    free(map);
    free(keys);
    free(acc);
    free(best);
    prt_mesh_destroy(&m);
    return rc;
}

prt_rc_t prt_mesh_from_arrays(const char *name, const float *positions, size_t vertex_count,
                              const uint32_t *triangles, size_t triangle_count,
                              const prt_mesh_load_opts_t *opts, prt_mesh_t **out, prt_err_t *err)
{
    float *p = NULL;
    uint32_t *t = NULL;
    *out = NULL;
    if (!name) name = "mesh";
    if (vertex_count > SIZE_MAX / (3 * sizeof(float)) ||
        triangle_count > SIZE_MAX / (3 * sizeof(uint32_t)))
        return prt_err_set(err, PRT_ERR_UNSUPPORTED, "%s: %zu vertices, %zu triangles: too many",
                           name, vertex_count, triangle_count);
    if (vertex_count) {
        p = malloc(3 * vertex_count * sizeof *p);
        if (!p) goto nomem;
        memcpy(p, positions, 3 * vertex_count * sizeof *p);
    }
    if (triangle_count) {
        t = malloc(3 * triangle_count * sizeof *t);
        if (!t) goto nomem;
        memcpy(t, triangles, 3 * triangle_count * sizeof *t);
    }
    return prt_mesh_adopt_arrays(name, p, vertex_count, t, triangle_count, opts, out, err);
nomem:
    free(p);
    free(t);
    return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory copying %zu vertices", name,
                       vertex_count);
}
