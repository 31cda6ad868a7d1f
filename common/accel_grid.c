/* accel_grid.c: the method's hierarchical voxel grid (METHOD.md section 7).
 *
 * Structure. A bounding cube of the model is split in levels: level l has 2^l cubes along
 * each axis, so each cube of level l holds eight cubes of level l+1. Every triangle is listed
 * in every cube of every level that its bounding box touches (the box padded by 1e-5 of the
 * cube's edge, so rounding at a cube face never loses a triangle).
 *
 * Storage, compact and cache-friendly: cubes are numbered in Morton (Z-order) so that the
 * eight children of a cube are consecutive and its parent is its number shifted right by 3.
 * Each level is an occupancy bit-set (one bit a cube: 256 KiB at 128^3), a rank table (set
 * bits before each 64-bit word) and, for the non-empty cubes only, offsets into one array of
 * triangle numbers: cube c's list is items[first[r] .. first[r+1]) with r the rank of c.
 * Triangles are stored once, prepared for Moller-Trumbore, sorted by the Morton number of
 * their centroid so that the triangles of a cube sit together in memory.
 *
 * Number of levels, chosen from the model: levels are added until the mean number of
 * triangles in a non-empty cube of the finest level is at most GRID_TARGET_PER_CUBE, or
 * GRID_MAX_LEVELS is reached (a finest level of 128^3 cubes).
 *
 * Traversal. A ray starts where it enters the model's bounding sphere (clipped to the cube
 * and to its own segment). At its current point it looks at the finest cube there: when that
 * cube is empty it climbs to the enclosing bigger cube as long as that one is empty too; when
 * the cube holds triangles it tests them. On no hit (or, for the closest hit, no hit before
 * the cube's exit) it steps to the cube's exit point and goes on, until it leaves the sphere,
 * the cube or its segment. The step is made on integer cube coordinates (the exit axis moves
 * one cube on, the others are clamped to the cube just left), so a ray always progresses.
 * The finest cubes' lists are also stored as blocks of four triangles (structure of arrays)
 * tested four at a time with the same Moller-Trumbore arithmetic. Queries allocate nothing. */
#include "accel_impl.h"

#include <stdlib.h>
#include <string.h>

#define GRID_MAX_LEVELS 8
#define GRID_TARGET_PER_CUBE 16.0

/* Four lanes of single precision (GCC/Clang vector extension: SSE on x86-64, NEON on ARM). */
typedef float v4f __attribute__((vector_size(16)));
typedef int32_t v4i __attribute__((vector_size(16)));

/* Four triangles of a finest cube, structure-of-arrays, for a four-lane Moller-Trumbore
 * test. Unused lanes hold a zero triangle (P.E1 = 0: never hit) and id UINT32_MAX. */
typedef struct grid_block {
    v4f v0[3];     /* V0, per axis */
    v4f e1[3];     /* E1 = V1 - V0, per axis */
    v4f e2[3];     /* E2 = V2 - V0, per axis */
    uint32_t id[4]; /* sorted triangle number of each lane */
} grid_block_t;

/* One level: occupancy, rank and the lists of its non-empty cubes. */
typedef struct grid_level {
    uint64_t *occupied; /* one bit a cube, Morton order: 1 when the cube lists a triangle */
    uint32_t *rank;     /* per word of occupied: number of set bits in the words before it */
    uint32_t *first;    /* per non-empty cube (by rank), + 1: offset of its list in items */
    uint32_t *items;    /* triangle numbers (sorted order) of each non-empty cube in turn */
    size_t words;       /* words of occupied and rank */
    uint32_t *bfirst;   /* finest level only: per non-empty cube (+ 1), its first block */
    grid_block_t *blocks; /* finest level only: each cube's list again, four triangles a block */
} grid_level_t;

struct prt_grid {
    size_t tri_count;                     /* number of triangles */
    prt_tri_t *tris;                      /* prepared triangles, in sorted (Morton) order */
    uint32_t *ids;                        /* mesh index of each sorted triangle */
    int levels;                           /* number of levels; level levels-1 is the finest */
    int res;                              /* cubes along an axis at the finest level: 2^(levels-1) */
    float lo[3];                          /* lower corner of the level-0 cube */
    float size;                           /* edge of the level-0 cube */
    float inv_cell;                       /* res / size: world units to finest-cube units */
    float center[3];                      /* centre of the model's bounding sphere */
    float radius;                         /* radius of the bounding sphere */
    grid_level_t level[GRID_MAX_LEVELS];  /* the levels, 0 = the whole cube */
    uint32_t spread[256];                 /* spread_bits(i): a coordinate's share of a Morton number */
};

/* The bits of i (i < 256) moved to every third bit, for Morton numbers. */
static uint32_t spread_bits(uint32_t i)
{
    uint32_t s = 0;
    for (int b = 0; b < 8; b++)
        s |= ((i >> b) & 1u) << (3 * b);
    return s;
}

static inline uint32_t morton(const prt_grid_t *g, int x, int y, int z)
{
    return g->spread[x] | g->spread[y] << 1 | g->spread[z] << 2;
}

static inline float minf(float a, float b) { return a < b ? a : b; }
static inline float maxf(float a, float b) { return a > b ? a : b; }

/* Set bits of x (portable: no popcount instruction is assumed). */
static inline uint32_t popcount64(uint64_t x)
{
    x = x - ((x >> 1) & 0x5555555555555555ull);
    x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
    x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
    return (uint32_t)((x * 0x0101010101010101ull) >> 56);
}

/* Non-zero when some lane of m is set. */
static inline int any_lane(v4i m)
{
#if defined(__SSE__)
    return __builtin_ia32_movmskps((v4f)m);
#else
    return m[0] | m[1] | m[2] | m[3];
#endif
}

static inline int level_has(const grid_level_t *lv, uint32_t code)
{
    return (int)(lv->occupied[code >> 6] >> (code & 63)) & 1;
}

void prt_grid_free(prt_grid_t *self)
{
    if (!self)
        return;
    for (int l = 0; l < GRID_MAX_LEVELS; l++) {
        free(self->level[l].occupied);
        free(self->level[l].rank);
        free(self->level[l].first);
        free(self->level[l].items);
        free(self->level[l].bfirst);
        free(self->level[l].blocks);
    }
    free(self->tris);
    free(self->ids);
    free(self);
}

/* The inclusive range of level-l cube coordinates (2^l a side) that triangle k's padded box
 * touches. */
static void tri_cube_range(const prt_grid_t *g, size_t k, int r, int i0[3], int i1[3])
{
    const prt_tri_t *t = g->tris + k;
    float pad = 1e-5f * g->size, scale = (float)r / g->size;
    for (int i = 0; i < 3; i++) {
        float a = t->v0[i], b = t->v0[i] + t->e1[i], c = t->v0[i] + t->e2[i];
        float mn = minf(a, minf(b, c)) - pad, mx = maxf(a, maxf(b, c)) + pad;
        int lo = (int)floorf((mn - g->lo[i]) * scale), hi = (int)floorf((mx - g->lo[i]) * scale);
        i0[i] = lo < 0 ? 0 : lo > r - 1 ? r - 1 : lo;
        i1[i] = hi < 0 ? 0 : hi > r - 1 ? r - 1 : hi;
    }
}

/* Builds level l into g->level[l]. Returns PRT_OK or PRT_ERR_NOMEM; sets *mean to the mean
 * number of triangles in a non-empty cube. */
static prt_rc_t build_level(prt_grid_t *g, int l, double *mean, prt_err_t *err)
{
    grid_level_t *lv = g->level + l;
    int r = 1 << l;
    size_t cells = (size_t)r * r * r, total = 0, nonempty = 0;
    lv->words = (cells + 63) / 64;
    uint32_t *count = calloc(cells, sizeof *count);
    lv->occupied = calloc(lv->words, sizeof *lv->occupied);
    lv->rank = malloc(lv->words * sizeof *lv->rank);
    if (!count || !lv->occupied || !lv->rank)
        goto nomem;
    int i0[3], i1[3];
    for (size_t k = 0; k < g->tri_count; k++) {
        tri_cube_range(g, k, r, i0, i1);
        for (int z = i0[2]; z <= i1[2]; z++)
            for (int y = i0[1]; y <= i1[1]; y++)
                for (int x = i0[0]; x <= i1[0]; x++)
                    count[morton(g, x, y, z)]++;
    }
    for (size_t c = 0; c < cells; c++)
        if (count[c]) {
            lv->occupied[c >> 6] |= (uint64_t)1 << (c & 63);
            nonempty++;
            total += count[c];
        }
    if (total > UINT32_MAX)
        goto nomem;
    lv->first = malloc((nonempty + 1) * sizeof *lv->first);
    lv->items = malloc((total ? total : 1) * sizeof *lv->items);
    if (!lv->first || !lv->items)
        goto nomem;
    /* Ranks and list offsets; count[c] becomes the fill cursor of cube c. */
    uint32_t seen = 0, offset = 0;
    for (size_t w = 0; w < lv->words; w++) {
        lv->rank[w] = seen;
        seen += (uint32_t)__builtin_popcountll(lv->occupied[w]);
    }
    seen = 0;
    for (size_t c = 0; c < cells; c++)
        if (count[c]) {
            lv->first[seen++] = offset;
            uint32_t n = count[c];
            count[c] = offset;
            offset += n;
        }
    lv->first[seen] = offset;
    for (size_t k = 0; k < g->tri_count; k++) {
        tri_cube_range(g, k, r, i0, i1);
        for (int z = i0[2]; z <= i1[2]; z++)
            for (int y = i0[1]; y <= i1[1]; y++)
                for (int x = i0[0]; x <= i1[0]; x++)
                    lv->items[count[morton(g, x, y, z)]++] = (uint32_t)k;
    }
    free(count);
    *mean = nonempty ? (double)total / (double)nonempty : 0.0;
    return PRT_OK;
nomem:
    free(count);
    return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for grid level %d", l);
}

/* Copies the finest level's lists into four-lane blocks. Returns PRT_OK or PRT_ERR_NOMEM. */
static prt_rc_t build_blocks(prt_grid_t *g, prt_err_t *err)
{
    grid_level_t *lv = g->level + g->levels - 1;
    size_t nonempty = lv->rank[lv->words - 1] + (size_t)__builtin_popcountll(lv->occupied[lv->words - 1]);
    size_t nblocks = 0;
    for (size_t r = 0; r < nonempty; r++)
        nblocks += (lv->first[r + 1] - lv->first[r] + 3) / 4;
    lv->bfirst = malloc((nonempty + 1) * sizeof *lv->bfirst);
    lv->blocks = aligned_alloc(16, (nblocks ? nblocks : 1) * sizeof *lv->blocks);
    if (!lv->bfirst || !lv->blocks || nblocks > UINT32_MAX)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu grid blocks", nblocks);
    memset(lv->blocks, 0, (nblocks ? nblocks : 1) * sizeof *lv->blocks);
    size_t b = 0;
    for (size_t r = 0; r < nonempty; r++) {
        lv->bfirst[r] = (uint32_t)b;
        for (uint32_t s = lv->first[r], e = lv->first[r + 1]; s < e; s += 4, b++) {
            grid_block_t *blk = lv->blocks + b;
            for (uint32_t j = 0; j < 4; j++) {
                blk->id[j] = UINT32_MAX;
                if (s + j >= e)
                    continue;
                uint32_t k = lv->items[s + j];
                const prt_tri_t *t = g->tris + k;
                blk->id[j] = k;
                for (int i = 0; i < 3; i++) {
                    blk->v0[i][j] = t->v0[i];
                    blk->e1[i][j] = t->e1[i];
                    blk->e2[i][j] = t->e2[i];
                }
            }
        }
    }
    lv->bfirst[nonempty] = (uint32_t)b;
    return PRT_OK;
}

/* Sort key of a triangle: Morton number of its centroid on a 256^3 grid, and its index. */
typedef struct tri_key {
    uint32_t code; /* Morton number of the centroid */
    uint32_t id;   /* mesh index */
} tri_key_t;

static int key_cmp(const void *a, const void *b)
{
    const tri_key_t *x = a, *y = b;
    if (x->code != y->code)
        return x->code < y->code ? -1 : 1;
    return x->id < y->id ? -1 : x->id > y->id;
}

prt_rc_t prt_grid_build(const prt_mesh_t *mesh, prt_grid_t **out, prt_err_t *err)
{
    prt_rc_t rc = PRT_OK;
    tri_key_t *keys = NULL;
    prt_grid_t *g = calloc(1, sizeof *g);
    if (!g || !(g->tris = malloc(mesh->triangle_count * sizeof *g->tris)) ||
        !(g->ids = malloc(mesh->triangle_count * sizeof *g->ids)) ||
        !(keys = malloc(mesh->triangle_count * sizeof *keys))) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu triangles", mesh->triangle_count);
        goto fail;
    }
    g->tri_count = mesh->triangle_count;
    for (uint32_t i = 0; i < 256; i++)
        g->spread[i] = spread_bits(i);
    float bmin[3] = {INFINITY, INFINITY, INFINITY}, bmax[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t k = 0; k < g->tri_count; k++) {
        prt_tri_t t;
        prt_tri_prepare(mesh, k, &t);
        for (int i = 0; i < 3; i++) {
            float a = t.v0[i], b = a + t.e1[i], c = a + t.e2[i];
            bmin[i] = minf(bmin[i], minf(a, minf(b, c)));
            bmax[i] = maxf(bmax[i], maxf(a, maxf(b, c)));
        }
    }
    float extent = 0.0f, half_diag2 = 0.0f;
    for (int i = 0; i < 3; i++) {
        extent = maxf(extent, bmax[i] - bmin[i]);
        g->center[i] = 0.5f * (bmin[i] + bmax[i]);
        half_diag2 += 0.25f * (bmax[i] - bmin[i]) * (bmax[i] - bmin[i]);
    }
    /* A cube a little larger than the box (and never of zero size), centred on it. */
    float mag = maxf(maxf(fabsf(g->center[0]), fabsf(g->center[1])), fabsf(g->center[2]));
    g->size = extent * 1.001f + 1e-6f * mag + 1e-30f;
    for (int i = 0; i < 3; i++)
        g->lo[i] = g->center[i] - 0.5f * g->size;
    g->radius = sqrtf(half_diag2) * 1.001f + 1e-6f * g->size;

    /* Triangles in Morton order of their centroids. */
    for (size_t k = 0; k < g->tri_count; k++) {
        prt_tri_t t;
        prt_tri_prepare(mesh, k, &t);
        int q[3];
        for (int i = 0; i < 3; i++) {
            float c = t.v0[i] + (t.e1[i] + t.e2[i]) / 3.0f;
            int v = (int)((c - g->lo[i]) / g->size * 256.0f);
            q[i] = v < 0 ? 0 : v > 255 ? 255 : v;
        }
        keys[k].code = morton(g, q[0], q[1], q[2]);
        keys[k].id = (uint32_t)k;
    }
    qsort(keys, g->tri_count, sizeof *keys, key_cmp);
    for (size_t k = 0; k < g->tri_count; k++) {
        g->ids[k] = keys[k].id;
        prt_tri_prepare(mesh, keys[k].id, g->tris + k);
    }

    for (int l = 0; l < GRID_MAX_LEVELS; l++) {
        double mean = 0.0;
        rc = build_level(g, l, &mean, err);
        if (rc != PRT_OK)
            goto fail;
        g->levels = l + 1;
        if (mean <= GRID_TARGET_PER_CUBE)
            break;
    }
    g->res = 1 << (g->levels - 1);
    g->inv_cell = (float)g->res / g->size;
    rc = build_blocks(g, err);
    if (rc != PRT_OK)
        goto fail;
    free(keys);
    *out = g;
    return PRT_OK;
fail:
    free(keys);
    prt_grid_free(g);
    return rc;
}

/* The traversal shared by both queries. With any set, returns true at the first hit in
 * [tnear, tfar]; else fills *hit with the closest hit and returns whether there is one. */
static inline bool grid_trace(const prt_grid_t *g, const float o[3], const float d[3],
                              float tnear, float tfar, int any, prt_hit_t *hit)
{
    /* Enter the bounding sphere. */
    float oc0 = o[0] - g->center[0], oc1 = o[1] - g->center[1], oc2 = o[2] - g->center[2];
    float a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    float b = oc0 * d[0] + oc1 * d[1] + oc2 * d[2];
    float c = oc0 * oc0 + oc1 * oc1 + oc2 * oc2 - g->radius * g->radius;
    float disc = b * b - a * c;
    if (!(disc >= 0.0f) || !(a > 0.0f))
        return false;
    float sq = sqrtf(disc);
    float t0 = maxf(tnear, (-b - sq) / a), t1 = minf(tfar, (-b + sq) / a);

    /* Position and direction in finest-cube units; clip to the level-0 cube. */
    const int res = g->res, top = g->levels - 1;
    const float fres = (float)res;
    float pc[3], dc[3], inv[3];
    for (int i = 0; i < 3; i++) {
        pc[i] = (o[i] - g->lo[i]) * g->inv_cell;
        dc[i] = d[i] * g->inv_cell;
        if (dc[i] != 0.0f) {
            inv[i] = 1.0f / dc[i];
            float ta = (0.0f - pc[i]) * inv[i], tb = (fres - pc[i]) * inv[i];
            t0 = maxf(t0, minf(ta, tb));
            t1 = minf(t1, maxf(ta, tb));
        } else {
            inv[i] = 0.0f;
            if (!(pc[i] >= 0.0f && pc[i] <= fres))
                return false;
        }
    }
    if (!(t0 <= t1))
        return false;

    int ix[3];
    for (int i = 0; i < 3; i++) {
        int q = (int)floorf(pc[i] + t0 * dc[i]);
        ix[i] = q < 0 ? 0 : q > res - 1 ? res - 1 : q;
    }
    const grid_level_t *fine = g->level + top;
    const v4f D0 = {d[0], d[0], d[0], d[0]}, D1 = {d[1], d[1], d[1], d[1]}, D2 = {d[2], d[2], d[2], d[2]};
    const v4f zero = {0, 0, 0, 0}, one = {1, 1, 1, 1};
    float tentry = t0; /* where the ray enters the current cube */
    bool found = false;
    float best = tfar;
    for (;;) {
        uint32_t code = morton(g, ix[0], ix[1], ix[2]);
        uint64_t word = fine->occupied[code >> 6];
        int shift = 0;
        if ((word >> (code & 63)) & 1) {
            uint32_t r = fine->rank[code >> 6] +
                         popcount64(word & (((uint64_t)1 << (code & 63)) - 1));
            /* Re-origin at the cube's entry point: Moller-Trumbore's error grows with the
             * distance from the origin to the triangle, so the test runs from a point at most
             * a cube away; the shift itself is one rounding of the origin. */
            const float tc = tentry;
            const float oc[3] = {o[0] + tc * d[0], o[1] + tc * d[1], o[2] + tc * d[2]};
            const v4f O0 = {oc[0], oc[0], oc[0], oc[0]}, O1 = {oc[1], oc[1], oc[1], oc[1]};
            const v4f O2 = {oc[2], oc[2], oc[2], oc[2]};
            const float tn_local = tnear - tc;
            const v4f TN = {tn_local, tn_local, tn_local, tn_local};
            for (uint32_t bi = fine->bfirst[r], be = fine->bfirst[r + 1]; bi < be; bi++) {
                const grid_block_t *blk = fine->blocks + bi;
                v4f p0 = D1 * blk->e2[2] - D2 * blk->e2[1];
                v4f p1 = D2 * blk->e2[0] - D0 * blk->e2[2];
                v4f p2 = D0 * blk->e2[1] - D1 * blk->e2[0];
                v4f det = p0 * blk->e1[0] + p1 * blk->e1[1] + p2 * blk->e1[2];
                v4i ok = det != zero;
                v4f inv = one / det;
                v4f t0v = O0 - blk->v0[0], t1v = O1 - blk->v0[1], t2v = O2 - blk->v0[2];
                v4f u = (p0 * t0v + p1 * t1v + p2 * t2v) * inv;
                v4f q0 = t1v * blk->e1[2] - t2v * blk->e1[1];
                v4f q1 = t2v * blk->e1[0] - t0v * blk->e1[2];
                v4f q2 = t0v * blk->e1[1] - t1v * blk->e1[0];
                v4f v = (q0 * D0 + q1 * D1 + q2 * D2) * inv;
                v4f t = (q0 * blk->e2[0] + q1 * blk->e2[1] + q2 * blk->e2[2]) * inv;
                const float best_local = best - tc;
                v4f bestv = {best_local, best_local, best_local, best_local};
                ok &= (u >= zero) & (u <= one) & (v >= zero) & (u + v <= one) & (t >= TN) & (t <= bestv);
                if (!any_lane(ok))
                    continue;
                if (any)
                    return true;
                for (int j = 0; j < 4; j++)
                    if (ok[j] && tc + t[j] <= best) {
                        found = true;
                        best = tc + t[j];
                        hit->triangle = g->ids[blk->id[j]];
                        hit->t = best;
                        hit->u = u[j];
                        hit->v = v[j];
                    }
            }
        } else {
            /* Climb while the enclosing cube is empty too. */
            while (shift < top && !level_has(g->level + top - shift - 1, code >> (3 * (shift + 1))))
                shift++;
        }
        /* Exit point of the current cube, in finest-cube coordinates. */
        int n = 1 << shift, base[3];
        float texit = INFINITY;
        int axis = 0;
        for (int i = 0; i < 3; i++) {
            base[i] = (ix[i] >> shift) << shift;
            if (dc[i] != 0.0f) {
                float bound = (float)(dc[i] > 0.0f ? base[i] + n : base[i]);
                float ta = (bound - pc[i]) * inv[i];
                if (ta < texit) {
                    texit = ta;
                    axis = i;
                }
            }
        }
        if (found && best <= texit)
            return true;
        if (!(texit < t1))
            break;
        tentry = texit > tentry ? texit : tentry;
        for (int i = 0; i < 3; i++) {
            if (i == axis) {
                ix[i] = dc[i] > 0.0f ? base[i] + n : base[i] - 1;
            } else if (shift > 0) {
                int q = (int)floorf(pc[i] + texit * dc[i]);
                int lo = base[i], hi = base[i] + n - 1;
                ix[i] = q < lo ? lo : q > hi ? hi : q;
            }
        }
        if (ix[axis] < 0 || ix[axis] >= res)
            break;
    }
    return found;
}

void prt_grid_intersect(const prt_grid_t *self, const prt_ray_t *ray, prt_hit_t *hit)
{
    hit->triangle = PRT_NO_HIT;
    hit->t = ray->tfar;
    hit->u = hit->v = 0.0f;
    if (!grid_trace(self, ray->org, ray->dir, ray->tnear, ray->tfar, 0, hit)) {
        hit->triangle = PRT_NO_HIT;
        hit->t = ray->tfar;
        hit->u = hit->v = 0.0f;
    }
}

bool prt_grid_occluded(const prt_grid_t *self, const prt_ray_t *ray)
{
    return grid_trace(self, ray->org, ray->dir, ray->tnear, ray->tfar, 1, NULL);
}

size_t prt_grid_occluded_fan(const prt_grid_t *self, const float org[3], float tnear,
                             float tfar, const float *dirs, size_t n, uint8_t *occluded)
{
    size_t hits = 0;
    for (size_t k = 0; k < n; k++) {
        occluded[k] = grid_trace(self, org, dirs + 3 * k, tnear, tfar, 1, NULL);
        hits += occluded[k];
    }
    return hits;
}
