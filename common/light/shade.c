/* shade.c: the shade kernel (see shade.h): tile shading and composite. */
#include "shade.h"

#include "parallel.h"

#include "sh.h"
#include "zonal.h"

#include <math.h>
#include <pthread.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

#define NMAX ((PRT_MAX_DEGREE + 1) * (PRT_MAX_DEGREE + 1))

/* Hits shaded together: their 2 * BATCH directions (normals, then reflections) go through one
 * batch evaluation of the basis. */
#define BATCH 32

/* Pixels of a tile are shaded in blocks of this many rows and columns. */
#define BLOCK_ROWS 8
#define BLOCK_COLS 32

/* The AVX2 build of the shading sums (GCC or Clang on x86-64). */
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define SHADE_HAVE_AVX2 1
#else
#define SHADE_HAVE_AVX2 0
#endif

struct prt_shade_ctx {
    int L;                   /* degree */
    size_t N;                /* (L+1)^2 */
    double shininess;        /* Phong exponent s */
    double diffuse_l[PRT_MAX_DEGREE + 1];  /* sqrt(4 pi/(2l+1)) g_l of max(0, x) */
    double specular_l[PRT_MAX_DEGREE + 1]; /* sqrt(4 pi/(2l+1)) g_l of max(0, x)^s */
    double diffuse_j[NMAX];  /* diffuse_l expanded to one factor per coefficient */
    double specular_j[NMAX]; /* specular_l expanded likewise */
    prt_sh_table_t *table;   /* recurrence table of degree L */
    bool avx2;               /* the processor has AVX2: use the AVX2 builds */
};

#if defined(__GNUC__) || defined(__clang__)
/* The GCC/Clang vector extension is available for the shading sums. */
#define SHADE_HAVE_V8 1
#else
#define SHADE_HAVE_V8 0
#endif

/* ---- context ----------------------------------------------------------------------------- */

prt_shade_ctx_t *prt_shade_ctx_new(int L, double shininess, prt_err_t *err)
{
    prt_shade_ctx_t *self = NULL;
    if (L < 0 || L > PRT_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG, "shade: degree %d outside 0 .. %d", L, PRT_MAX_DEGREE);
        goto fail;
    }
    if (!isfinite(shininess) || shininess < 0) {
        prt_err_set(err, PRT_ERR_ARG, "shade: shininess %g is not a finite value >= 0", shininess);
        goto fail;
    }
    if (!(self = calloc(1, sizeof *self)) || !(self->table = prt_sh_table_new(L))) {
        prt_err_set(err, PRT_ERR_NOMEM, "shade: out of memory for a context of degree %d", L);
        goto fail;
    }
    self->L = L;
    self->N = prt_sh_count(L);
    self->shininess = shininess;
#if SHADE_HAVE_AVX2
    self->avx2 = __builtin_cpu_supports("avx2");
#endif
    double gd[PRT_MAX_DEGREE + 1], gs[PRT_MAX_DEGREE + 1];
    if (prt_zonal_power_cosine(L, 1.0, gd, err) != PRT_OK ||
        prt_zonal_power_cosine(L, shininess, gs, err) != PRT_OK)
        goto fail;
    const double four_pi = 12.566370614359172954;
    for (int l = 0; l <= L; l++) {
        double f = sqrt(four_pi / (2.0 * l + 1.0));
        self->diffuse_l[l] = f * gd[l];
        self->specular_l[l] = f * gs[l];
        for (int m = -l; m <= l; m++) {
            self->diffuse_j[prt_sh_index(l, m)] = self->diffuse_l[l];
            self->specular_j[prt_sh_index(l, m)] = self->specular_l[l];
        }
    }
    return self;
fail:
    prt_shade_ctx_destroy(&self);
    return NULL;
}

void prt_shade_ctx_destroy(prt_shade_ctx_t **self_p)
{
    if (!self_p || !*self_p)
        return;
    prt_sh_table_destroy(&(*self_p)->table);
    free(*self_p);
    *self_p = NULL;
}

int prt_shade_ctx_degree(const prt_shade_ctx_t *self) { return self->L; }
double prt_shade_ctx_shininess(const prt_shade_ctx_t *self) { return self->shininess; }
const double *prt_shade_ctx_diffuse_factors(const prt_shade_ctx_t *self) { return self->diffuse_l; }
const double *prt_shade_ctx_specular_factors(const prt_shade_ctx_t *self) { return self->specular_l; }

/* ---- shading ----------------------------------------------------------------------------- */

/* Normalises v in place; returns false (v unchanged) when its length is below tiny. */
static bool normalise(double v[3], double tiny)
{
    double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(n >= tiny))
        return false;
    v[0] /= n;
    v[1] /= n;
    v[2] /= n;
    return true;
}

/* r = d - 2 (d . n) n. */
static void reflect(const double d[3], const double n[3], double r[3])
{
    double dn = 2.0 * (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]);
    for (int i = 0; i < 3; i++) r[i] = d[i] - dn * n[i];
}

/* The two layers at a point from its corners' light l_a (3 N floats each) and weights w:
 * L = (w0 l0 + w1 l1) + w2 l2 in double, then for each channel
 *     diffuse_c = sum_j L_cj diffuse_j Y_j(n),  specular_c = sum_j L_cj specular_j Y_j(r),
 * with yn = Y(n), yr = Y(r); each sum in four partial sums by j mod 4, combined as
 * (s0 + s2) + (s1 + s3). */
static inline __attribute__((always_inline)) void
shade_sums_body(const prt_shade_ctx_t *self, const float *l0, const float *l1, const float *l2,
                const double w[3], const double *yn, const double *yr, double dif[3],
                double spe[3])
{
    size_t N = self->N;
    double wd[NMAX], ws[NMAX];
    for (size_t j = 0; j < N; j++) {
        wd[j] = self->diffuse_j[j] * yn[j];
        ws[j] = self->specular_j[j] * yr[j];
    }
    for (int c = 0; c < 3; c++) {
        const float *a = l0 + (size_t)c * N, *b = l1 + (size_t)c * N, *d = l2 + (size_t)c * N;
        double sd[4] = {0, 0, 0, 0}, ss[4] = {0, 0, 0, 0};
        size_t j = 0;
#if SHADE_HAVE_V8
        typedef double v4d_t __attribute__((vector_size(32)));
        typedef float v4f_t __attribute__((vector_size(16)));
        v4d_t vd = {0, 0, 0, 0}, vs = {0, 0, 0, 0};
        for (; j + 4 <= N; j += 4) {
            v4f_t fa, fb, fc;
            v4d_t ud, us;
            memcpy(&fa, a + j, sizeof fa);
            memcpy(&fb, b + j, sizeof fb);
            memcpy(&fc, d + j, sizeof fc);
            memcpy(&ud, wd + j, sizeof ud);
            memcpy(&us, ws + j, sizeof us);
            v4d_t L = (w[0] * __builtin_convertvector(fa, v4d_t) +
                       w[1] * __builtin_convertvector(fb, v4d_t)) +
                      w[2] * __builtin_convertvector(fc, v4d_t);
            vd += L * ud;
            vs += L * us;
        }
        memcpy(sd, &vd, sizeof sd);
        memcpy(ss, &vs, sizeof ss);
#endif
        for (; j + 4 <= N; j += 4)
            for (int i = 0; i < 4; i++) {
                double L = (w[0] * (double)a[j + i] + w[1] * (double)b[j + i]) +
                           w[2] * (double)d[j + i];
                sd[i] += L * wd[j + i];
                ss[i] += L * ws[j + i];
            }
        for (int i = 0; j < N; j++, i++) {
            double L = (w[0] * (double)a[j] + w[1] * (double)b[j]) + w[2] * (double)d[j];
            sd[i] += L * wd[j];
            ss[i] += L * ws[j];
        }
        dif[c] = (sd[0] + sd[2]) + (sd[1] + sd[3]);
        spe[c] = (ss[0] + ss[2]) + (ss[1] + ss[3]);
    }
}

#define SHADE_SUMS(NAME, ATTR)                                                                \
    ATTR static void shade_sums_##NAME(const prt_shade_ctx_t *self, const float *l0,           \
                                       const float *l1, const float *l2, const double w[3],    \
                                       const double *yn, const double *yr, double dif[3],      \
                                       double spe[3])                                          \
    {                                                                                          \
        shade_sums_body(self, l0, l1, l2, w, yn, yr, dif, spe);                                \
    }

SHADE_SUMS(base, )
#if SHADE_HAVE_AVX2
SHADE_SUMS(avx2, __attribute__((target("avx2"))))
#endif

/* shade_sums_body through the AVX2 build when the processor has it (same operations, same
 * bits). */
static void shade_sums(const prt_shade_ctx_t *self, const float *l0, const float *l1,
                       const float *l2, const double w[3], const double *yn, const double *yr,
                       double dif[3], double spe[3])
{
#if SHADE_HAVE_AVX2
    if (self->avx2) {
        shade_sums_avx2(self, l0, l1, l2, w, yn, yr, dif, spe);
        return;
    }
#endif
    shade_sums_base(self, l0, l1, l2, w, yn, yr, dif, spe);
}

/* The shading frame of a point: unit normal n (zero: +z) and reflection r of unit d. */
static void point_frame(const double normal[3], const double dir[3], double n[3], double r[3])
{
    double d[3] = {dir[0], dir[1], dir[2]};
    n[0] = normal[0], n[1] = normal[1], n[2] = normal[2];
    if (!normalise(n, 0.0) || !(n[0] == n[0] && n[1] == n[1] && n[2] == n[2]))
        n[0] = 0, n[1] = 0, n[2] = 1;
    normalise(d, 0.0);
    reflect(d, n, r);
}

void prt_shade_point(const prt_shade_ctx_t *self, const float *light, const double normal[3],
                     const double dir[3], float diffuse[3], float specular[3])
{
    double n[3], r[3], yn[NMAX], yr[NMAX], dd[3], ds[3];
    const double w[3] = {1.0, 0.0, 0.0};
    point_frame(normal, dir, n, r);
    prt_sh_eval_with(self->table, self->L, n, yn);
    prt_sh_eval_with(self->table, self->L, r, yr);
    shade_sums(self, light, light, light, w, yn, yr, dd, ds);
    for (int c = 0; c < 3; c++) {
        diffuse[c] = (float)dd[c];
        specular[c] = (float)ds[c];
    }
}

/* The shared data of one prt_shade_tile call. */
typedef struct tile_job {
    const prt_shade_ctx_t *ctx;     /* settings */
    const prt_mesh_t *mesh;         /* geometry */
    const float *light;             /* per-vertex light */
    const prt_trace_pixel_t *pixels; /* the tile's trace pixels */
    prt_shade_layers_t *out;        /* the layers */
    double *scratch;                /* per slot: 2 BATCH 3 directions + 2 BATCH N basis values */
    size_t scratch_stride;          /* doubles a slot */
} tile_job_t;

/* One hit waiting in a batch. */
typedef struct pending {
    size_t i;        /* pixel index */
    double w[3];     /* barycentric weights of V0, V1, V2 */
    uint32_t vtx[3]; /* the triangle's vertices */
} pending_t;

/* Shades the batched hits: normals in dirs[0 .. n), reflections in dirs[BATCH .. BATCH + n). */
static void flush(const tile_job_t *job, const pending_t *pend, size_t n, double *dirs, double *y)
{
    const prt_shade_ctx_t *ctx = job->ctx;
    size_t N = ctx->N;
    prt_sh_eval_batch_with(ctx->table, ctx->L, n, dirs, y);
    prt_sh_eval_batch_with(ctx->table, ctx->L, n, dirs + 3 * BATCH, y + BATCH * N);
    for (size_t h = 0; h < n; h++) {
        double dif[3], spe[3];
        const float *l = job->light;
        shade_sums(ctx, l + (size_t)pend[h].vtx[0] * 3 * N, l + (size_t)pend[h].vtx[1] * 3 * N,
                   l + (size_t)pend[h].vtx[2] * 3 * N, pend[h].w, y + h * N,
                   y + (BATCH + h) * N, dif, spe);
        size_t i = pend[h].i;
        for (int c = 0; c < 3; c++) {
            job->out->diffuse[3 * i + c] = (float)dif[c];
            job->out->specular[3 * i + c] = (float)spe[c];
            job->out->normal[3 * i + c] = (float)dirs[3 * h + c];
        }
    }
}

/* Writes pixel i's layers if it is a miss, or queues it in pend[n] (flushing a full batch);
 * returns the new number of queued hits. */
static size_t visit(const tile_job_t *job, size_t i, pending_t *pend, size_t n, double *dirs,
                    double *y)
{
    const prt_mesh_t *mesh = job->mesh;
    prt_shade_layers_t *out = job->out;
    const prt_trace_pixel_t *px = &job->pixels[i];
    if (px->triangle == PRT_NO_HIT) {
        for (int c = 0; c < 3; c++)
            out->diffuse[3 * i + c] = out->specular[3 * i + c] = out->normal[3 * i + c] = 0.0f;
        out->coverage[i] = 0.0f;
        out->depth[i] = INFINITY;
        return n;
    }
    out->coverage[i] = 1.0f;
    out->depth[i] = px->t;
    pending_t *p = &pend[n];
    const uint32_t *tri = mesh->triangles + 3 * (size_t)px->triangle;
    p->i = i;
    p->w[1] = px->u;
    p->w[2] = px->v;
    p->w[0] = (1.0 - p->w[1]) - p->w[2];
    double *nrm = dirs + 3 * n, *r = dirs + 3 * (BATCH + n);
    nrm[0] = nrm[1] = nrm[2] = 0.0;
    for (int a = 0; a < 3; a++) {
        p->vtx[a] = tri[a];
        /* The light is read when the batch is full: fetch it now. */
        const char *la = (const char *)(job->light + (size_t)tri[a] * 3 * job->ctx->N);
        for (size_t b = 0; b < 3 * job->ctx->N * sizeof(float); b += 64)
            __builtin_prefetch(la + b);
        const float *vn = mesh->normals + 3 * (size_t)tri[a];
        for (int c = 0; c < 3; c++) nrm[c] += p->w[a] * vn[c];
    }
    if (!normalise(nrm, 1e-12)) {
        const float *v0 = mesh->positions + 3 * (size_t)tri[0];
        const float *v1 = mesh->positions + 3 * (size_t)tri[1];
        const float *v2 = mesh->positions + 3 * (size_t)tri[2];
        double e1[3], e2[3];
        for (int c = 0; c < 3; c++) {
            e1[c] = (double)v1[c] - v0[c];
            e2[c] = (double)v2[c] - v0[c];
        }
        nrm[0] = e1[1] * e2[2] - e1[2] * e2[1];
        nrm[1] = e1[2] * e2[0] - e1[0] * e2[2];
        nrm[2] = e1[0] * e2[1] - e1[1] * e2[0];
        if (!normalise(nrm, 0.0))
            nrm[0] = 0, nrm[1] = 0, nrm[2] = 1;
    }
    double d[3] = {px->dir[0], px->dir[1], px->dir[2]};
    normalise(d, 0.0);
    reflect(d, nrm, r);
    if (++n == BATCH) {
        flush(job, pend, n, dirs, y);
        n = 0;
    }
    return n;
}

static void tile_rows(void *arg, size_t row0, size_t row1, int slot)
{
    const tile_job_t *job = arg;
    double *dirs = job->scratch + (size_t)slot * job->scratch_stride, *y = dirs + 6 * BATCH;
    pending_t pend[BATCH];
    size_t n = 0, w = job->out->width;
    /* Blocks of BLOCK_ROWS x BLOCK_COLS pixels, so that neighbouring hits reuse the light of
     * the same vertices from the cache (each pixel's values do not depend on the order). */
    for (size_t by = row0; by < row1; by += BLOCK_ROWS) {
        size_t ey = by + BLOCK_ROWS < row1 ? by + BLOCK_ROWS : row1;
        for (size_t bx = 0; bx < w; bx += BLOCK_COLS) {
            size_t ex = bx + BLOCK_COLS < w ? bx + BLOCK_COLS : w;
            for (size_t row = by; row < ey; row++)
                for (size_t col = bx; col < ex; col++)
                    n = visit(job, row * w + col, pend, n, dirs, y);
        }
    }
    if (n)
        flush(job, pend, n, dirs, y);
}

prt_rc_t prt_shade_tile(const prt_shade_ctx_t *self, const prt_mesh_t *mesh, const float *light,
                        const prt_trace_pixel_t *pixels, int threads, prt_shade_layers_t *out,
                        prt_err_t *err)
{
    if (!self || !mesh || !light || !pixels || !out)
        return prt_err_set(err, PRT_ERR_ARG,
                           "shade: tile needs a context, mesh, light, pixels and layers");
    if (!out->diffuse || !out->specular || !out->coverage || !out->depth || !out->normal)
        return prt_err_set(err, PRT_ERR_ARG, "shade: a plane of the layers is NULL");
    if (out->width == 0 || out->height == 0)
        return prt_err_set(err, PRT_ERR_ARG, "shade: empty tile %ux%u", out->width, out->height);
    if (threads < 0)
        return prt_err_set(err, PRT_ERR_ARG, "shade: thread count %d is negative", threads);
    size_t count = (size_t)out->width * out->height;
    for (size_t i = 0; i < count; i++) {
        const prt_trace_pixel_t *px = &pixels[i];
        if (px->triangle == PRT_NO_HIT)
            continue;
        if (px->triangle >= mesh->triangle_count)
            return prt_err_set(err, PRT_ERR_ARG,
                               "shade: pixel %zu (%zu, %zu) hits triangle %u >= %zu triangles", i,
                               i % out->width, i / out->width, px->triangle, mesh->triangle_count);
        if (!isfinite(px->u) || !isfinite(px->v) || !isfinite(px->t) || !isfinite(px->dir[0]) ||
            !isfinite(px->dir[1]) || !isfinite(px->dir[2]))
            return prt_err_set(err, PRT_ERR_ARG,
                               "shade: pixel %zu (%zu, %zu) is a hit with a non-finite value", i,
                               i % out->width, i / out->width);
    }
    int T = prt_parallel_slots(threads, out->height);
    size_t stride = 6 * BATCH + 2 * BATCH * self->N;
    double *scratch = malloc((size_t)T * stride * sizeof *scratch);
    if (!scratch)
        return prt_err_set(err, PRT_ERR_NOMEM, "shade: out of memory for %d threads' scratch", T);
    tile_job_t job = {self, mesh, light, pixels, out, scratch, stride};
    prt_parallel_for(T, out->height, tile_rows, &job);
    free(scratch);
    return PRT_OK;
}

/* ---- layers and composite ---------------------------------------------------------------- */

prt_rc_t prt_shade_layers_alloc(prt_shade_layers_t *out, uint32_t width, uint32_t height,
                                prt_err_t *err)
{
    memset(out, 0, sizeof *out);
    size_t count = (size_t)width * height;
    if (count == 0 || count > ((size_t)1 << 31))
        return prt_err_set(err, PRT_ERR_ARG, "shade: layers of %ux%u pixels (1 .. 2^31 allowed)",
                           width, height);
    out->width = width;
    out->height = height;
    if (!(out->diffuse = malloc(3 * count * sizeof(float))) ||
        !(out->specular = malloc(3 * count * sizeof(float))) ||
        !(out->coverage = malloc(count * sizeof(float))) ||
        !(out->depth = malloc(count * sizeof(float))) ||
        !(out->normal = malloc(3 * count * sizeof(float)))) {
        prt_shade_layers_free(out);
        return prt_err_set(err, PRT_ERR_NOMEM, "shade: out of memory for layers of %ux%u pixels",
                           width, height);
    }
    return PRT_OK;
}

void prt_shade_layers_free(prt_shade_layers_t *layers)
{
    if (!layers)
        return;
    free(layers->diffuse);
    free(layers->specular);
    free(layers->coverage);
    free(layers->depth);
    free(layers->normal);
    memset(layers, 0, sizeof *layers);
}

prt_rc_t prt_shade_composite(const prt_shade_layers_t *layers, const prt_trace_pixel_t *pixels,
                             const prt_envmap_t *env, const prt_composite_t *params, float *rgba,
                             prt_err_t *err)
{
    if (!layers || !params || !rgba || !layers->diffuse || !layers->specular || !layers->coverage)
        return prt_err_set(err, PRT_ERR_ARG, "shade: composite needs layers (diffuse, specular, "
                                             "coverage), params and an output");
    if (env && !pixels)
        return prt_err_set(err, PRT_ERR_ARG,
                           "shade: composite with an environment needs the trace pixels");
    if (layers->width == 0 || layers->height == 0)
        return prt_err_set(err, PRT_ERR_ARG, "shade: empty tile %ux%u", layers->width,
                           layers->height);
    size_t count = (size_t)layers->width * layers->height;
    for (size_t i = 0; i < count; i++) {
        float *o = rgba + 4 * i, a = layers->coverage[i];
        if (a > 0.5f) {
            for (int c = 0; c < 3; c++)
                o[c] = params->kd * params->albedo[c] * layers->diffuse[3 * i + c] +
                       params->ks * layers->specular[3 * i + c];
        } else if (env) {
            double d[3] = {pixels[i].dir[0], pixels[i].dir[1], pixels[i].dir[2]};
            prt_envmap_sample(env, d, o);
        } else {
            for (int c = 0; c < 3; c++) o[c] = params->background[c];
        }
        o[3] = a;
    }
    return PRT_OK;
}
