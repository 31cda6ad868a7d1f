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
 * How far to climb from an empty finest cube is read from a table built with the levels (one
 * byte a finest cube), not found level by level at each step.
 * The finest cubes' lists are also stored as blocks of eight triangles (structure of arrays)
 * tested with the same Moller-Trumbore arithmetic eight lanes at a time (AVX2, when the
 * processor has it) or four (any other processor); both give the same bits. Queries allocate
 * nothing. */
#include "accel_impl.h"

#include <stdlib.h>
#include <string.h>

#define GRID_MAX_LEVELS 8
#define GRID_TARGET_PER_CUBE 16.0

/* Vectors of single precision (GCC/Clang vector extension). v4f is SSE on x86-64 and NEON
 * on ARM; v8f is one AVX register where the AVX2 path is compiled in, else two v4f. */
typedef float v4f __attribute__((vector_size(16)));
typedef int32_t v4i __attribute__((vector_size(16)));
typedef float v8f __attribute__((vector_size(32)));
typedef int32_t v8i __attribute__((vector_size(32)));

#define GRID_LANES 8 /* triangles a block */

/* The AVX2 build of the queries (GCC or Clang on x86-64). */
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define GRID_HAVE_AVX2 1
#else
#define GRID_HAVE_AVX2 0
#endif

/* Eight triangles of a finest cube, structure-of-arrays, for an eight-lane Moller-Trumbore
 * test (or two four-lane ones). Unused lanes hold a zero triangle (P.E1 = 0: never hit) and id
 * UINT32_MAX; a block's used lanes come first. */
typedef struct grid_block {
    _Alignas(32) float v0[3][GRID_LANES]; /* V0, per axis */
    float e1[3][GRID_LANES];              /* E1 = V1 - V0, per axis */
    float e2[3][GRID_LANES];              /* E2 = V2 - V0, per axis */
    uint32_t id[GRID_LANES];              /* sorted triangle number of each lane */
} grid_block_t;

/* One level: occupancy, rank and the lists of its non-empty cubes. */
typedef struct grid_level {
    uint64_t *occupied; /* one bit a cube, Morton order: 1 when the cube lists a triangle */
    uint32_t *rank;     /* per word of occupied: number of set bits in the words before it */
    uint32_t *first;    /* per non-empty cube (by rank), + 1: offset of its list in items */
    uint32_t *items;    /* triangle numbers (sorted order) of each non-empty cube in turn */
    size_t words;       /* words of occupied and rank */
    uint32_t *bfirst;   /* finest level only: per non-empty cube (+ 1), its first block */
    grid_block_t *blocks; /* finest level only: each cube's list again, eight triangles a block */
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
    uint8_t *climb;                       /* per finest cube (Morton order): 0 when it lists a
                                           * triangle, else 1 + the number of levels above it
                                           * that are empty too */
    uint32_t spread[256];                 /* spread_bits(i): a coordinate's share of a Morton number */
    int avx2;                             /* 1: queries run the AVX2 build (see GRID_QUERIES) */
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
static inline int clamp_int(int v, int lo, int hi) { return v < lo ? lo : v > hi ? hi : v; }

/* floorf(x) as an int, for |x| < 2^31, without a library call. */
static inline int floor_int(float x)
{
    int q = (int)x;
    return q - (x < (float)q);
}

/* Set bits of x (portable: no popcount instruction is assumed). */
static inline uint32_t popcount64(uint64_t x)
{
    x = x - ((x >> 1) & 0x5555555555555555ull);
    x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
    x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
    return (uint32_t)((x * 0x0101010101010101ull) >> 56);
}

/* The sign bits of m's lanes, lane j in bit j. */
static inline int lane_mask(v4i m)
{
#if defined(__SSE__)
    return __builtin_ia32_movmskps((v4f)m);
#else
    return (m[0] & 1) | (m[1] & 2) | (m[2] & 4) | (m[3] & 8);
#endif
}

/* Four floats from p (no alignment assumed). */
static inline v4f load4(const float *p)
{
    v4f x;
    memcpy(&x, p, sizeof x);
    return x;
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
    free(self->climb);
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

/* Copies the finest level's lists into eight-lane blocks. Returns PRT_OK or PRT_ERR_NOMEM. */
static prt_rc_t build_blocks(prt_grid_t *g, prt_err_t *err)
{
    grid_level_t *lv = g->level + g->levels - 1;
    size_t nonempty = lv->rank[lv->words - 1] + (size_t)__builtin_popcountll(lv->occupied[lv->words - 1]);
    size_t nblocks = 0;
    for (size_t r = 0; r < nonempty; r++)
        nblocks += (lv->first[r + 1] - lv->first[r] + GRID_LANES - 1) / GRID_LANES;
    lv->bfirst = malloc((nonempty + 1) * sizeof *lv->bfirst);
    lv->blocks = aligned_alloc(32, (nblocks ? nblocks : 1) * sizeof *lv->blocks);
    if (!lv->bfirst || !lv->blocks || nblocks > UINT32_MAX)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu grid blocks", nblocks);
    memset(lv->blocks, 0, (nblocks ? nblocks : 1) * sizeof *lv->blocks);
    size_t b = 0;
    for (size_t r = 0; r < nonempty; r++) {
        lv->bfirst[r] = (uint32_t)b;
        for (uint32_t s = lv->first[r], e = lv->first[r + 1]; s < e; s += GRID_LANES, b++) {
            grid_block_t *blk = lv->blocks + b;
            for (uint32_t j = 0; j < GRID_LANES; j++) {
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

/* Fills g->climb from the levels' occupancy. Returns PRT_OK or PRT_ERR_NOMEM. */
static prt_rc_t build_climb(prt_grid_t *g, prt_err_t *err)
{
    const int top = g->levels - 1;
    size_t cells = (size_t)g->res * g->res * g->res;
    g->climb = malloc(cells);
    if (!g->climb)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu grid cubes", cells);
    for (size_t c = 0; c < cells; c++) {
        if (level_has(g->level + top, (uint32_t)c)) {
            g->climb[c] = 0;
            continue;
        }
        int shift = 0;
        while (shift < top && !level_has(g->level + top - shift - 1, (uint32_t)(c >> (3 * (shift + 1)))))
            shift++;
        g->climb[c] = (uint8_t)(shift + 1);
    }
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

/* The level-0 cube and the bounding sphere of the mesh's triangles. This function can't
 * fail. */
static void grid_frame(prt_grid_t *g, const prt_mesh_t *mesh)
{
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
}

/* The prepared triangles in Morton order of their centroids (keys: scratch of tri_count).
 * This function can't fail. */
static void sort_triangles(prt_grid_t *g, const prt_mesh_t *mesh, tri_key_t *keys)
{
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
}

/* Levels until the finest one's mean list is short enough (or GRID_MAX_LEVELS). Returns
 * PRT_OK or PRT_ERR_NOMEM. */
static prt_rc_t build_levels(prt_grid_t *g, prt_err_t *err)
{
    for (int l = 0; l < GRID_MAX_LEVELS; l++) {
        double mean = 0.0;
        prt_rc_t rc = build_level(g, l, &mean, err);
        if (rc != PRT_OK)
            return rc;
        g->levels = l + 1;
        if (mean <= GRID_TARGET_PER_CUBE)
            break;
    }
    g->res = 1 << (g->levels - 1);
    g->inv_cell = (float)g->res / g->size;
    return PRT_OK;
}

prt_rc_t prt_grid_build(const prt_mesh_t *mesh, prt_grid_t **out, prt_err_t *err)
{
    tri_key_t *keys = NULL;
    prt_grid_t *g = calloc(1, sizeof *g);
    if (!g || !(g->tris = malloc(mesh->triangle_count * sizeof *g->tris)) ||
        !(g->ids = malloc(mesh->triangle_count * sizeof *g->ids)) ||
        !(keys = malloc(mesh->triangle_count * sizeof *keys))) {
        prt_grid_free(g);
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu triangles",
                           mesh->triangle_count);
    }
    g->tri_count = mesh->triangle_count;
#if GRID_HAVE_AVX2
    g->avx2 = __builtin_cpu_supports("avx2");
#endif
    for (uint32_t i = 0; i < 256; i++)
        g->spread[i] = spread_bits(i);
    grid_frame(g, mesh);
    sort_triangles(g, mesh, keys);
    free(keys);
    prt_rc_t rc = build_levels(g, err);
    if (rc == PRT_OK)
        rc = build_blocks(g, err);
    if (rc == PRT_OK)
        rc = build_climb(g, err);
    if (rc != PRT_OK) {
        prt_grid_free(g);
        return rc;
    }
    *out = g;
    return PRT_OK;
}

/* Moller-Trumbore (METHOD.md section 7) on lanes [first, first + 4) of blk, for the ray
 * oc + t d, t in [tn, tb]: the bits of the returned mask (bit j for lane first + j) are the
 * hits, with their t, u, v in t_out, u_out, v_out. The same operations in the same order as
 * mt_lanes8. This function can't fail. */
static inline __attribute__((always_inline)) int
mt_lanes4(const grid_block_t *blk, int first, const float oc[3], const float d[3], float tn,
          float tb, float t_out[4], float u_out[4], float v_out[4])
{
#define GRID_LOAD4(field, axis) load4(&blk->field[axis][first])
    const v4f zero = {0}, one = zero + 1.0f;
    const v4f D0 = d[0] - zero, D1 = d[1] - zero, D2 = d[2] - zero;
    const v4f e10 = GRID_LOAD4(e1, 0), e11 = GRID_LOAD4(e1, 1), e12 = GRID_LOAD4(e1, 2);
    const v4f e20 = GRID_LOAD4(e2, 0), e21 = GRID_LOAD4(e2, 1), e22 = GRID_LOAD4(e2, 2);
    v4f p0 = D1 * e22 - D2 * e21;
    v4f p1 = D2 * e20 - D0 * e22;
    v4f p2 = D0 * e21 - D1 * e20;
    v4f det = p0 * e10 + p1 * e11 + p2 * e12;
    v4i ok = det != zero;
    v4f inv = one / det;
    v4f t0v = oc[0] - GRID_LOAD4(v0, 0), t1v = oc[1] - GRID_LOAD4(v0, 1), t2v = oc[2] - GRID_LOAD4(v0, 2);
    v4f u = (p0 * t0v + p1 * t1v + p2 * t2v) * inv;
    v4f q0 = t1v * e12 - t2v * e11;
    v4f q1 = t2v * e10 - t0v * e12;
    v4f q2 = t0v * e11 - t1v * e10;
    v4f v = (q0 * D0 + q1 * D1 + q2 * D2) * inv;
    v4f t = (q0 * e20 + q1 * e21 + q2 * e22) * inv;
    ok &= (u >= zero) & (u <= one) & (v >= zero) & (u + v <= one) & (t >= tn) & (t <= tb);
#undef GRID_LOAD4
    memcpy(t_out, &t, sizeof t);
    memcpy(u_out, &u, sizeof u);
    memcpy(v_out, &v, sizeof v);
    return lane_mask(ok);
}

/* mt_lanes4 on all eight lanes of blk at once (one AVX register in the AVX2 build). */
static inline __attribute__((always_inline)) int
mt_lanes8(const grid_block_t *blk, const float oc[3], const float d[3], float tn, float tb,
          float t_out[8], float u_out[8], float v_out[8])
{
    const v8f zero = {0}, one = zero + 1.0f;
    const v8f D0 = d[0] - zero, D1 = d[1] - zero, D2 = d[2] - zero;
    v8f e10, e11, e12, e20, e21, e22, v00, v01, v02;
    memcpy(&e10, blk->e1[0], sizeof e10);
    memcpy(&e11, blk->e1[1], sizeof e11);
    memcpy(&e12, blk->e1[2], sizeof e12);
    memcpy(&e20, blk->e2[0], sizeof e20);
    memcpy(&e21, blk->e2[1], sizeof e21);
    memcpy(&e22, blk->e2[2], sizeof e22);
    memcpy(&v00, blk->v0[0], sizeof v00);
    memcpy(&v01, blk->v0[1], sizeof v01);
    memcpy(&v02, blk->v0[2], sizeof v02);
    v8f p0 = D1 * e22 - D2 * e21;
    v8f p1 = D2 * e20 - D0 * e22;
    v8f p2 = D0 * e21 - D1 * e20;
    v8f det = p0 * e10 + p1 * e11 + p2 * e12;
    v8i ok = det != zero;
    v8f inv = one / det;
    v8f t0v = oc[0] - v00, t1v = oc[1] - v01, t2v = oc[2] - v02;
    v8f u = (p0 * t0v + p1 * t1v + p2 * t2v) * inv;
    v8f q0 = t1v * e12 - t2v * e11;
    v8f q1 = t2v * e10 - t0v * e12;
    v8f q2 = t0v * e11 - t1v * e10;
    v8f v = (q0 * D0 + q1 * D1 + q2 * D2) * inv;
    v8f t = (q0 * e20 + q1 * e21 + q2 * e22) * inv;
    ok &= (u >= zero) & (u <= one) & (v >= zero) & (u + v <= one) & (t >= tn) & (t <= tb);
    memcpy(t_out, &t, sizeof t);
    memcpy(u_out, &u, sizeof u);
    memcpy(v_out, &v, sizeof v);
    v4i lo, hi;
    memcpy(&lo, &ok, sizeof lo);
    memcpy(&hi, (const char *)&ok + sizeof lo, sizeof hi);
    return lane_mask(lo) | lane_mask(hi) << 4;
}

/* A ray on its walk through the grid. */
typedef struct grid_walk {
    float o[3];        /* origin, world units */
    float d[3];        /* direction, world units */
    float pc[3];       /* origin in finest-cube units */
    float dc[3];       /* direction in finest-cube units */
    float inv[3];      /* 1 / dc (0 where dc is 0) */
    float pe[3];       /* pc, or -infinity where dc is 0 (so that face is never the exit) */
    float ie[3];       /* inv, or +infinity where dc is 0 */
    float tnear;       /* start of the segment */
    float t1;          /* end of the walk: sphere exit, cube exit or tfar, the nearest */
    float tentry;      /* where the ray enters the current cube */
    float best;        /* closest hit so far (tfar while there is none) */
    int x, y, z;       /* the current finest cube */
    int up0, up1, up2; /* 1 on an axis along which the ray goes up */
    int found;         /* closest hit only: 1 once best is a hit */
} grid_walk_t;

/* What a step of the walk found. */
enum { WALK_ON = 0, WALK_HIT = 1, WALK_OUT = 2 };

/* Starts the walk of ray o + t d, t in [tnear, tfar], where it enters the model's bounding
 * sphere (clipped to the level-0 cube). Returns false when the ray misses both. */
static inline __attribute__((always_inline)) bool
walk_start(const prt_grid_t *g, const float o[3], const float d[3], float tnear, float tfar,
           grid_walk_t *w)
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
    const int res = g->res;
    const float fres = (float)res;
    for (int i = 0; i < 3; i++) {
        w->o[i] = o[i];
        w->d[i] = d[i];
        w->pc[i] = (o[i] - g->lo[i]) * g->inv_cell;
        w->dc[i] = d[i] * g->inv_cell;
        if (w->dc[i] != 0.0f) {
            w->inv[i] = 1.0f / w->dc[i];
            float ta = (0.0f - w->pc[i]) * w->inv[i], tb = (fres - w->pc[i]) * w->inv[i];
            t0 = maxf(t0, minf(ta, tb));
            t1 = minf(t1, maxf(ta, tb));
        } else {
            w->inv[i] = 0.0f;
            if (!(w->pc[i] >= 0.0f && w->pc[i] <= fres))
                return false;
        }
    }
    if (!(t0 <= t1))
        return false;
    w->x = clamp_int(floor_int(w->pc[0] + t0 * w->dc[0]), 0, res - 1);
    w->y = clamp_int(floor_int(w->pc[1] + t0 * w->dc[1]), 0, res - 1);
    w->z = clamp_int(floor_int(w->pc[2] + t0 * w->dc[2]), 0, res - 1);
    w->up0 = w->dc[0] > 0.0f;
    w->up1 = w->dc[1] > 0.0f;
    w->up2 = w->dc[2] > 0.0f;
    for (int i = 0; i < 3; i++) {
        w->pe[i] = w->dc[i] == 0.0f ? -INFINITY : w->pc[i];
        w->ie[i] = w->dc[i] == 0.0f ? INFINITY : w->inv[i];
    }
    w->tnear = tnear;
    w->t1 = t1;
    w->tentry = t0;
    w->best = tfar;
    w->found = 0;
    return true;
}

/* Tests the triangles of the current finest cube (code: its Morton number) from the cube's
 * entry point. With any set, returns WALK_HIT at the first hit in [tnear, tfar]; else keeps
 * the closest hit in w->best and *hit and returns WALK_ON. */
static inline __attribute__((always_inline)) int
walk_test_cube(const prt_grid_t *g, grid_walk_t *w, uint32_t code, int wide, int any,
               prt_hit_t *hit)
{
    const grid_level_t *fine = g->level + g->levels - 1;
    uint64_t word = fine->occupied[code >> 6];
    uint32_t r = fine->rank[code >> 6] + popcount64(word & (((uint64_t)1 << (code & 63)) - 1));
    /* Re-origin at the cube's entry point: Moller-Trumbore's error grows with the distance
     * from the origin to the triangle, so the test runs from a point at most a cube away; the
     * shift itself is one rounding of the origin. */
    const float tc = w->tentry;
    const float *d = w->d;
    const float oc[3] = {w->o[0] + tc * d[0], w->o[1] + tc * d[1], w->o[2] + tc * d[2]};
    const float tn_local = w->tnear - tc;
    for (uint32_t bi = fine->bfirst[r], be = fine->bfirst[r + 1]; bi < be; bi++) {
        const grid_block_t *blk = fine->blocks + bi;
        float t[GRID_LANES], u[GRID_LANES], v[GRID_LANES];
        int mask;
        if (wide) {
            mask = mt_lanes8(blk, oc, d, tn_local, w->best - tc, t, u, v);
        } else {
            mask = mt_lanes4(blk, 0, oc, d, tn_local, w->best - tc, t, u, v);
            if (blk->id[4] != UINT32_MAX)
                mask |= mt_lanes4(blk, 4, oc, d, tn_local, w->best - tc, t + 4, u + 4, v + 4) << 4;
        }
        if (!mask)
            continue;
        if (any)
            return WALK_HIT;
        for (int j = 0; j < GRID_LANES; j++)
            if ((mask >> j & 1) && tc + t[j] <= w->best) {
                w->found = 1;
                w->best = tc + t[j];
                hit->triangle = g->ids[blk->id[j]];
                hit->t = w->best;
                hit->u = u[j];
                hit->v = v[j];
            }
    }
    return WALK_ON;
}

/* Leaves the current cube, the finest one or the empty cube `shift` levels above it, through
 * its exit point. Returns WALK_HIT when the closest hit so far comes before that exit,
 * WALK_OUT when the ray leaves the sphere, the cube or its segment, else WALK_ON with w at
 * the next finest cube. */
static inline __attribute__((always_inline)) int
walk_exit(const prt_grid_t *g, grid_walk_t *w, int shift)
{
    const int res = g->res;
    int x = w->x, y = w->y, z = w->z;
    /* Exit point of the current cube (edge n, lower corner b), in finest-cube units:
     * the nearest of the three faces the ray heads for (the lowest axis on a tie). */
    const int n = 1 << shift;
    const int bx = x >> shift << shift, by = y >> shift << shift, bz = z >> shift << shift;
    const float tx = ((float)(bx + (w->up0 << shift)) - w->pe[0]) * w->ie[0];
    const float ty = ((float)(by + (w->up1 << shift)) - w->pe[1]) * w->ie[1];
    const float tz = ((float)(bz + (w->up2 << shift)) - w->pe[2]) * w->ie[2];
    float texit = tx;
    int axis = 0;
    if (ty < texit) {
        texit = ty;
        axis = 1;
    }
    if (tz < texit) {
        texit = tz;
        axis = 2;
    }
    if (w->found && w->best <= texit)
        return WALK_HIT;
    if (!(texit < w->t1))
        return WALK_OUT;
    w->tentry = texit > w->tentry ? texit : w->tentry;
    /* The next cube: one on along the exit axis; along the others, the finest cube of
     * the exit point inside the cube just left (unchanged when that cube was a finest one). */
    if (shift > 0) {
        x = clamp_int(floor_int(w->pc[0] + texit * w->dc[0]), bx, bx + n - 1);
        y = clamp_int(floor_int(w->pc[1] + texit * w->dc[1]), by, by + n - 1);
        z = clamp_int(floor_int(w->pc[2] + texit * w->dc[2]), bz, bz + n - 1);
    }
    if (axis == 0)
        x = w->up0 ? bx + n : bx - 1;
    else if (axis == 1)
        y = w->up1 ? by + n : by - 1;
    else
        z = w->up2 ? bz + n : bz - 1;
    if ((unsigned)x >= (unsigned)res || (unsigned)y >= (unsigned)res || (unsigned)z >= (unsigned)res)
        return WALK_OUT;
    w->x = x;
    w->y = y;
    w->z = z;
    return WALK_ON;
}

/* One step of the walk: tests the current finest cube's triangles when it holds some (else
 * climbs while the enclosing cube is empty too), then moves on to the next cube through the
 * exit point. With any set, returns WALK_HIT at the first hit in [tnear, tfar]; else keeps
 * the closest hit in w->best and *hit and returns WALK_HIT once no later cube can hold a
 * closer one. Returns WALK_OUT when the ray leaves the sphere, the cube or its segment, and
 * WALK_ON otherwise. */
static inline __attribute__((always_inline)) int
walk_step(const prt_grid_t *g, grid_walk_t *w, int wide, int any, prt_hit_t *hit)
{
    uint32_t code = morton(g, w->x, w->y, w->z);
    int shift = g->climb[code];
    if (shift == 0) {
        if (walk_test_cube(g, w, code, wide, any, hit) == WALK_HIT)
            return WALK_HIT;
    } else {
        shift--; /* the cube and the shift - 1 levels above it are empty */
    }
    return walk_exit(g, w, shift);
}

/* One ray from start to end, the blocks tested eight lanes at a time when wide is set (else
 * four). With any set, returns true at the first hit in [tnear, tfar]; else fills *hit with
 * the closest hit and returns whether there is one. */
static inline __attribute__((always_inline)) bool
grid_trace(const prt_grid_t *g, const float o[3], const float d[3], float tnear, float tfar,
           int wide, int any, prt_hit_t *hit)
{
    grid_walk_t w;
    if (!walk_start(g, o, d, tnear, tfar, &w))
        return false;
    int st;
    while ((st = walk_step(g, &w, wide, any, hit)) == WALK_ON)
        ;
    return any ? st == WALK_HIT : w.found;
}

/* The queries, compiled once for the baseline instruction set and, on x86-64, once more for
 * AVX2 (eight lanes in one register), chosen at build time by what the processor supports.
 * Both run the same operations in the same order without fused multiply-adds (FMA is not
 * enabled), so they give the same results bit for bit. */
#define GRID_QUERIES(SUFFIX, ATTR, WIDE)                                                      \
    ATTR static bool trace_##SUFFIX(const prt_grid_t *g, const float o[3], const float d[3], \
                                    float tnear, float tfar, int any, prt_hit_t *hit)        \
    {                                                                                         \
        return grid_trace(g, o, d, tnear, tfar, WIDE, any, hit);                              \
    }                                                                                         \
    ATTR static size_t fan_##SUFFIX(const prt_grid_t *g, const float org[3], float tnear,    \
                                    float tfar, const float *dirs, size_t n,                 \
                                    uint8_t *occluded)                                       \
    {                                                                                         \
        size_t hits = 0;                                                                      \
        for (size_t k = 0; k < n; k++) {                                                      \
            occluded[k] = grid_trace(g, org, dirs + 3 * k, tnear, tfar, WIDE, 1, NULL);       \
            hits += occluded[k];                                                              \
        }                                                                                     \
        return hits;                                                                          \
    }

GRID_QUERIES(base, , 0)
#if GRID_HAVE_AVX2
GRID_QUERIES(avx2, __attribute__((target("avx2"))), 1)
#endif

static bool trace(const prt_grid_t *g, const float o[3], const float d[3], float tnear,
                  float tfar, int any, prt_hit_t *hit)
{
#if GRID_HAVE_AVX2
    if (g->avx2)
        return trace_avx2(g, o, d, tnear, tfar, any, hit);
#endif
    return trace_base(g, o, d, tnear, tfar, any, hit);
}

void prt_grid_intersect(const prt_grid_t *self, const prt_ray_t *ray, prt_hit_t *hit)
{
    hit->triangle = PRT_NO_HIT;
    hit->t = ray->tfar;
    hit->u = hit->v = 0.0f;
    if (!trace(self, ray->org, ray->dir, ray->tnear, ray->tfar, 0, hit)) {
        hit->triangle = PRT_NO_HIT;
        hit->t = ray->tfar;
        hit->u = hit->v = 0.0f;
    }
}

bool prt_grid_occluded(const prt_grid_t *self, const prt_ray_t *ray)
{
    return trace(self, ray->org, ray->dir, ray->tnear, ray->tfar, 1, NULL);
}

size_t prt_grid_occluded_fan(const prt_grid_t *self, const float org[3], float tnear,
                             float tfar, const float *dirs, size_t n, uint8_t *occluded)
{
#if GRID_HAVE_AVX2
    if (self->avx2)
        return fan_avx2(self, org, tnear, tfar, dirs, n, occluded);
#endif
    return fan_base(self, org, tnear, tfar, dirs, n, occluded);
}
