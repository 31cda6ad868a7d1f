/* mesh.c: the mesh's lifecycle and the finishing step every mesh passes through (validation,
 * welding, degenerate and unreferenced removal, normals, bounds, content hash). */
#include "mesh.h"

#include "sha256.h"

#include <sys/mman.h>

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

/* The finishing step at work: the mesh being made (it owns the arrays from the first step on)
 * and the name and message of a failure. Each step returns PRT_OK, or fills err and returns
 * the code; finish_end then keeps or destroys the mesh. */
typedef struct finish {
    const char *name; /* starts every message */
    prt_mesh_t *m;    /* the mesh being finished */
    uint32_t *map;    /* per vertex: scratch of welding and of the unreferenced check */
    prt_err_t *err;   /* the failure's message */
} finish_t;

/* Makes the mesh and gives it the arrays; frees them if it cannot. */
static prt_rc_t finish_begin(finish_t *f, const char *name, float *positions, float *normals,
                             size_t vertex_count, uint32_t *triangles, size_t triangle_count,
                             prt_err_t *err)
{
    *f = (finish_t){name ? name : "mesh", NULL, NULL, err};
    f->m = calloc(1, sizeof *f->m);
    if (!f->m) {
        free(positions);
        free(normals);
        free(triangles);
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for the mesh", f->name);
    }
    f->m->positions = positions;
    f->m->normals = normals;
    f->m->triangles = triangles;
    f->m->vertex_count = vertex_count;
    f->m->triangle_count = triangle_count;
    return PRT_OK;
}

/* Validation: a face, counts in range, finite coordinates within PRT_COORD_MAX (-0 made +0),
 * indices in range; then the per-vertex scratch. */
static prt_rc_t validate(finish_t *f)
{
    prt_mesh_t *m = f->m;
    const size_t nv = m->vertex_count, nt = m->triangle_count;
    if (nt == 0)
        return prt_err_set(f->err, PRT_ERR_FORMAT, "%s: no faces (%zu vertices, 0 triangles)",
                           f->name, nv);
    if (nv > UINT32_MAX || nt > SIZE_MAX / (3 * sizeof(uint32_t)))
        return prt_err_set(f->err, PRT_ERR_UNSUPPORTED, "%s: %zu vertices, %zu triangles: too many",
                           f->name, nv, nt);
    for (size_t v = 0; v < nv; v++) {
        for (int k = 0; k < 3; k++) {
            float *c = &m->positions[3 * v + k];
            if (!isfinite(*c))
                return prt_err_set(f->err, PRT_ERR_NUMERIC,
                                   "%s: vertex %zu has a non-finite coordinate %c = %g", f->name,
                                   v, "xyz"[k], (double)*c);
            if (fabsf(*c) > PRT_COORD_MAX)
                return prt_err_set(f->err, PRT_ERR_NUMERIC,
                                   "%s: vertex %zu has coordinate %c = %g, beyond the limit "
                                   "|%c| <= %g", f->name, v, "xyz"[k], (double)*c, "xyz"[k],
                                   PRT_COORD_MAX);
            *c += 0.0f; /* -0 becomes +0 */
        }
    }
    for (size_t t = 0; t < nt; t++) {
        for (int k = 0; k < 3; k++) {
            uint32_t i = m->triangles[3 * t + k];
            if (i >= nv)
                return prt_err_set(f->err, PRT_ERR_FORMAT,
                                   "%s: triangle %zu has vertex index %lu >= %zu vertices",
                                   f->name, t, (unsigned long)i, nv);
        }
    }
    f->map = malloc(nv * sizeof *f->map);
    if (!f->map)
        return prt_err_set(f->err, PRT_ERR_NOMEM, "%s: out of memory for %zu vertices", f->name,
                           nv);
    return PRT_OK;
}

/* Welding: every vertex maps to the first vertex at its position; the others are removed. */
static prt_rc_t weld(finish_t *f)
{
    prt_mesh_t *m = f->m;
    const size_t nv = m->vertex_count;
    if (nv <= 1) return PRT_OK;
    weld_key_t *keys = malloc(nv * sizeof *keys);
    if (!keys)
        return prt_err_set(f->err, PRT_ERR_NOMEM, "%s: out of memory welding %zu vertices",
                           f->name, nv);
    for (size_t v = 0; v < nv; v++) {
        memcpy(keys[v].p, &m->positions[3 * v], sizeof keys[v].p);
        keys[v].idx = (uint32_t)v;
    }
    qsort(keys, nv, sizeof *keys, weld_cmp);
    uint32_t *first = f->map; /* first[v]: the lowest index at v's position */
    size_t run = 0;
    for (size_t s = 0; s < nv; s++) {
        if (s > 0 && memcmp(keys[s].p, keys[run].p, sizeof keys[s].p) != 0) run = s;
        first[keys[s].idx] = keys[run].idx;
    }
    free(keys);
    /* Renumber: a vertex that is its own first keeps a slot. */
    size_t kept = 0, merged = 0;
    for (size_t v = 0; v < nv; v++) {
        if (first[v] == v) {
            first[v] = (uint32_t)kept;
            memmove(&m->positions[3 * kept], &m->positions[3 * v], 3 * sizeof(float));
            kept++;
        } else {
            first[v] = first[first[v]]; /* first[v] < v: already renumbered */
            merged++;
        }
    }
    for (size_t i = 0; i < 3 * m->triangle_count; i++) m->triangles[i] = first[m->triangles[i]];
    m->vertex_count = kept;
    m->welded = merged;
    return PRT_OK;
}

/* Drops the zero-area triangles (repeated corners included); none left is an error. */
static prt_rc_t drop_degenerate(finish_t *f)
{
    prt_mesh_t *m = f->m;
    size_t kept = 0;
    for (size_t t = 0; t < m->triangle_count; t++) {
        double c[3];
        if (tri_cross(m->positions, &m->triangles[3 * t], c) > 0.0) {
            memmove(&m->triangles[3 * kept], &m->triangles[3 * t], 3 * sizeof(uint32_t));
            kept++;
        }
    }
    m->dropped_degenerate = m->triangle_count - kept;
    m->triangle_count = kept;
    if (kept == 0)
        return prt_err_set(f->err, PRT_ERR_FORMAT,
                           "%s: no faces with non-zero area (%zu degenerate dropped)", f->name,
                           m->dropped_degenerate);
    return PRT_OK;
}

/* Marks in f->map the vertices a triangle uses (1, else 0). Returns how many are unused and
 * the first of them in *first. This function can't fail. */
static size_t find_unreferenced(finish_t *f, size_t *first)
{
    const prt_mesh_t *m = f->m;
    size_t unused = 0;
    *first = 0;
    memset(f->map, 0, m->vertex_count * sizeof *f->map);
    for (size_t i = 0; i < 3 * m->triangle_count; i++) f->map[m->triangles[i]] = 1;
    for (size_t v = 0; v < m->vertex_count; v++) {
        if (!f->map[v]) {
            if (unused == 0) *first = v;
            unused++;
        }
    }
    return unused;
}

/* Unreferenced vertices: an error, or with drop set removed and the rest renumbered. */
static prt_rc_t drop_unreferenced(finish_t *f, bool drop)
{
    prt_mesh_t *m = f->m;
    size_t first_unused, unused = find_unreferenced(f, &first_unused);
    if (unused && !drop)
        return prt_err_set(f->err, PRT_ERR_FORMAT,
                           "%s: vertex %zu is used by no face (%zu such vertices of %zu; they "
                           "have no normal)",
                           f->name, first_unused, unused, m->vertex_count);
    if (!unused) return PRT_OK;
    uint32_t *map = f->map;
    size_t kept = 0;
    for (size_t v = 0; v < m->vertex_count; v++) {
        if (map[v]) {
            map[v] = (uint32_t)kept;
            memmove(&m->positions[3 * kept], &m->positions[3 * v], 3 * sizeof(float));
            kept++;
        } else {
            map[v] = DROPPED;
        }
    }
    for (size_t i = 0; i < 3 * m->triangle_count; i++) m->triangles[i] = map[m->triangles[i]];
    m->dropped_unreferenced = unused;
    m->vertex_count = kept;
    return PRT_OK;
}

/* Shrinks the arrays to their final sizes (a failed shrink keeps the larger block). This
 * function can't fail. */
static void shrink(prt_mesh_t *m)
{
    float *p = realloc(m->positions, 3 * m->vertex_count * sizeof(float));
    if (p) m->positions = p;
    uint32_t *t = realloc(m->triangles, 3 * m->triangle_count * sizeof(uint32_t));
    if (t) m->triangles = t;
}

/* The normal of each vertex marked best[v] < 0: that of its largest face (the first of the
 * largest on a tie). This function can't fail. */
static void largest_face_normals(prt_mesh_t *m, double *best)
{
    for (size_t t = 0; t < m->triangle_count; t++) {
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

/* Area-weighted normals: the cross product of a triangle's edges is its normal scaled by
 * twice its area. A vertex whose sum is zero takes its largest face's normal. */
static prt_rc_t area_weighted_normals(finish_t *f)
{
    prt_mesh_t *m = f->m;
    prt_rc_t rc = PRT_OK;
    double *best = NULL, *acc = calloc(3 * m->vertex_count, sizeof *acc);
    m->normals = malloc(3 * m->vertex_count * sizeof(float));
    if (!m->normals || !acc) {
        rc = prt_err_set(f->err, PRT_ERR_NOMEM, "%s: out of memory for %zu normals", f->name,
                         m->vertex_count);
        goto done;
    }
    for (size_t t = 0; t < m->triangle_count; t++) {
        double c[3];
        const uint32_t *tri = &m->triangles[3 * t];
        tri_cross(m->positions, tri, c);
        for (int k = 0; k < 3; k++)
            for (int a = 0; a < 3; a++) acc[3 * tri[k] + a] += c[a];
    }
    for (size_t v = 0; v < m->vertex_count; v++) {
        double *n = &acc[3 * v];
        double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (len > 0.0 && isfinite(len)) {
            for (int a = 0; a < 3; a++) m->normals[3 * v + a] = (float)(n[a] / len);
            continue;
        }
        if (!best && !(best = calloc(m->vertex_count, sizeof *best))) {
            rc = prt_err_set(f->err, PRT_ERR_NOMEM, "%s: out of memory for normals", f->name);
            goto done;
        }
        best[v] = -1.0; /* marks a vertex in need of its largest face's normal */
        m->fallback_normals++;
    }
    if (best) largest_face_normals(m, best);
done:
    free(acc);
    free(best);
    return rc;
}

/* With given normals, which cannot follow a renumbering: a zero-area triangle or an unused
 * vertex (what the other steps drop) is an error. */
static prt_rc_t refuse_renumbering(finish_t *f)
{
    const prt_mesh_t *m = f->m;
    for (size_t t = 0; t < m->triangle_count; t++) {
        double c[3];
        if (!(tri_cross(m->positions, &m->triangles[3 * t], c) > 0.0))
            return prt_err_set(f->err, PRT_ERR_FORMAT, "%s: triangle %zu has zero area (a mesh "
                               "with given normals keeps every triangle)", f->name, t);
    }
    size_t first_unused;
    if (find_unreferenced(f, &first_unused))
        return prt_err_set(f->err, PRT_ERR_FORMAT, "%s: vertex %zu is used by no face (a mesh "
                           "with given normals keeps every vertex)", f->name, first_unused);
    return PRT_OK;
}

/* The last step, whatever came before: on success (rc PRT_OK) the bounds and the hash, and
 * *out; on failure the mesh and its arrays are freed. Returns rc. */
static prt_rc_t finish_end(finish_t *f, prt_rc_t rc, prt_mesh_t **out)
{
    prt_mesh_t *m = f->m;
    free(f->map);
    f->map = NULL;
    if (rc != PRT_OK) {
        prt_mesh_destroy(&f->m);
        return rc;
    }
    for (int a = 0; a < 3; a++) m->bounds_min[a] = m->bounds_max[a] = m->positions[a];
    for (size_t v = 1; v < m->vertex_count; v++) {
        for (int a = 0; a < 3; a++) {
            float c = m->positions[3 * v + a];
            if (c < m->bounds_min[a]) m->bounds_min[a] = c;
            if (c > m->bounds_max[a]) m->bounds_max[a] = c;
        }
    }
    prt_mesh_hash(m, m->hash);
    *out = m;
    return PRT_OK;
}

prt_rc_t prt_mesh_adopt_arrays(const char *name, float *positions, size_t vertex_count,
                               uint32_t *triangles, size_t triangle_count,
                               const prt_mesh_load_opts_t *opts, prt_mesh_t **out, prt_err_t *err)
{
    static const prt_mesh_load_opts_t defaults = {0};
    finish_t f;
    if (!opts) opts = &defaults;
    *out = NULL;
    prt_rc_t rc = finish_begin(&f, name, positions, NULL, vertex_count, triangles,
                               triangle_count, err);
    if (rc != PRT_OK) return rc;
    rc = validate(&f);
    if (rc == PRT_OK && opts->weld) rc = weld(&f);
    if (rc == PRT_OK) rc = drop_degenerate(&f);
    if (rc == PRT_OK) rc = drop_unreferenced(&f, opts->drop_unreferenced);
    if (rc == PRT_OK) {
        free(f.map);
        f.map = NULL;
        shrink(f.m);
        rc = area_weighted_normals(&f);
    }
    return finish_end(&f, rc, out);
}

prt_rc_t prt_mesh_adopt_with_normals(const char *name, float *positions, float *normals,
                                     size_t vertex_count, uint32_t *triangles,
                                     size_t triangle_count, prt_mesh_t **out, prt_err_t *err)
{
    finish_t f;
    *out = NULL;
    prt_rc_t rc = finish_begin(&f, name, positions, normals, vertex_count, triangles,
                               triangle_count, err);
    if (rc != PRT_OK) return rc;
    if (!normals) rc = prt_err_set(err, PRT_ERR_ARG, "%s: no normals given", f.name);
    if (rc == PRT_OK) rc = validate(&f);
    if (rc == PRT_OK) rc = refuse_renumbering(&f);
    return finish_end(&f, rc, out);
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

/* ---------------------------------------------------------------------------------------
 * The record of a stored mesh. */

static const char record_magic[8] = {'p', 'r', 't', 'm', 'e', 's', 'h', '1'};

static uint64_t get_u64(const uint8_t *b)
{
    uint64_t v = 0;
    for (int i = 0; i < 8; i++) v |= (uint64_t)b[i] << (8 * i);
    return v;
}

static float get_f32(const uint8_t *b)
{
    uint32_t bits = 0;
    for (int i = 0; i < 4; i++) bits |= (uint32_t)b[i] << (8 * i);
    float f;
    memcpy(&f, &bits, 4);
    return f;
}

void prt_mesh_record(const prt_mesh_t *mesh, uint8_t out[PRT_MESH_RECORD_SIZE])
{
    memcpy(out, record_magic, 8);
    put_u64(out + 8, mesh->vertex_count);
    put_u64(out + 16, mesh->triangle_count);
    for (int a = 0; a < 3; a++) {
        uint32_t lo, hi;
        memcpy(&lo, &mesh->bounds_min[a], 4);
        memcpy(&hi, &mesh->bounds_max[a], 4);
        put_u32(out + 24 + 4 * a, lo);
        put_u32(out + 36 + 4 * a, hi);
    }
    memcpy(out + 48, mesh->hash, 32);
    put_u64(out + 80, mesh->dropped_degenerate);
    put_u64(out + 88, mesh->welded);
    put_u64(out + 96, mesh->dropped_unreferenced);
    put_u64(out + 104, mesh->fallback_normals);
}

#define HUGE_BYTES (2u << 20) /* a huge page, where the system has them */

/* An array of bytes to be read into whole: from 4 MiB on, aligned to a huge page and marked
 * for them, so that filling it takes a page fault per 2 MiB instead of per 4 KiB (docs/cache.md,
 * Meshes); freed by free(). NULL when out of memory. */
static void *alloc_filled(size_t bytes)
{
#ifdef MADV_HUGEPAGE
    void *p = NULL;
    if (bytes >= 2 * HUGE_BYTES) {
        size_t rounded = (bytes + HUGE_BYTES - 1) / HUGE_BYTES * HUGE_BYTES;
        if (posix_memalign(&p, HUGE_BYTES, rounded) != 0) return NULL;
        madvise(p, rounded, MADV_HUGEPAGE); /* advice only: its failure changes nothing */
        return p;
    }
#endif
    return malloc(bytes);
}

prt_rc_t prt_mesh_from_record(const char *name, const uint8_t *rec, size_t len,
                              uint64_t max_bytes, prt_mesh_t **out, prt_err_t *err)
{
    *out = NULL;
    if (!name) name = "mesh";
    if (len != PRT_MESH_RECORD_SIZE || memcmp(rec, record_magic, 8) != 0)
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: not a mesh record (%zu bytes)", name, len);
    uint64_t nv = get_u64(rec + 8), nt = get_u64(rec + 16);
    /* A finished mesh uses every vertex: nv <= 3 nt. */
    if (nt == 0 || nv == 0 || nv > UINT32_MAX || nt > max_bytes / 12 || nv > 3 * nt ||
        24 * nv + 12 * nt > max_bytes)
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: a mesh record of %llu vertices and %llu "
                           "triangles does not fit", name, (unsigned long long)nv,
                           (unsigned long long)nt);
    prt_mesh_t *m = calloc(1, sizeof *m);
    if (!m) return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for the mesh", name);
    m->vertex_count = (size_t)nv;
    m->triangle_count = (size_t)nt;
    m->positions = alloc_filled(12 * m->vertex_count);
    m->normals = alloc_filled(12 * m->vertex_count);
    m->triangles = alloc_filled(12 * m->triangle_count);
    if (!m->positions || !m->normals || !m->triangles) {
        prt_mesh_destroy(&m);
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for %llu vertices", name,
                           (unsigned long long)nv);
    }
    for (int a = 0; a < 3; a++) {
        m->bounds_min[a] = get_f32(rec + 24 + 4 * a);
        m->bounds_max[a] = get_f32(rec + 36 + 4 * a);
    }
    memcpy(m->hash, rec + 48, 32);
    m->dropped_degenerate = (size_t)get_u64(rec + 80);
    m->welded = (size_t)get_u64(rec + 88);
    m->dropped_unreferenced = (size_t)get_u64(rec + 96);
    m->fallback_normals = (size_t)get_u64(rec + 104);
    *out = m;
    return PRT_OK;
}

/* Unit normals and the recorded bounds, of a mesh read back. */
static prt_rc_t check_normals_bounds(finish_t *f)
{
    const prt_mesh_t *m = f->m;
    float lo[3], hi[3];
    for (int a = 0; a < 3; a++) lo[a] = hi[a] = m->positions[a];
    for (size_t v = 0; v < m->vertex_count; v++) {
        const float *n = &m->normals[3 * v], *p = &m->positions[3 * v];
        double len2 = (double)n[0] * n[0] + (double)n[1] * n[1] + (double)n[2] * n[2];
        if (!(fabs(len2 - 1.0) < 1e-4))
            return prt_err_set(f->err, PRT_ERR_FORMAT, "%s: vertex %zu has a normal of length "
                               "%g", f->name, v, sqrt(len2));
        for (int a = 0; a < 3; a++) {
            if (p[a] < lo[a]) lo[a] = p[a];
            if (p[a] > hi[a]) hi[a] = p[a];
        }
    }
    if (memcmp(lo, m->bounds_min, sizeof lo) != 0 || memcmp(hi, m->bounds_max, sizeof hi) != 0)
        return prt_err_set(f->err, PRT_ERR_FORMAT, "%s: the recorded bounds are not the "
                           "positions' bounds", f->name);
    return PRT_OK;
}

prt_rc_t prt_mesh_check_stored(const char *name, prt_mesh_t **mesh, prt_err_t *err)
{
    finish_t f = {name ? name : "mesh", *mesh, NULL, err};
    prt_rc_t rc = validate(&f);
    if (rc == PRT_OK) rc = refuse_renumbering(&f);
    if (rc == PRT_OK) rc = check_normals_bounds(&f);
    free(f.map);
    if (rc != PRT_OK) prt_mesh_destroy(mesh);
    return rc;
}
