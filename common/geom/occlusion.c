/* occlusion.c: the occlusion kernel. Threads take chunks of OCC_CHUNK vertices from one
 * atomic counter; for each vertex they gather the directions above its tangent plane and
 * cast them as one fan from the offset origin (prt_accel_occluded_fan). Each thread owns its
 * scratch buffers, allocated once; nothing is locked. */
#include "occlusion.h"

#include "parallel.h"

#include <math.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#define OCC_CHUNK 32

size_t prt_occlusion_stride(size_t dir_count) { return (dir_count + 63) / 64; }

float prt_occlusion_default_eps(const prt_mesh_t *mesh)
{
    double d2 = 0;
    for (int i = 0; i < 3; i++) {
        double e = (double)mesh->bounds_max[i] - (double)mesh->bounds_min[i];
        d2 += e * e;
    }
    return (float)(1e-4 * sqrt(d2));
}

void prt_occlusion_job_init(prt_occlusion_job_t *job, const prt_mesh_t *mesh,
                            const prt_accel_t *accel, const double *dirs, size_t dir_count)
{
    memset(job, 0, sizeof *job);
    job->mesh = mesh;
    job->accel = accel;
    job->dirs = dirs;
    job->dir_count = dir_count;
    job->eps = prt_occlusion_default_eps(mesh);
    job->v0 = 0;
    job->v1 = mesh->vertex_count;
    job->threads = 1;
}

/* What the threads share: read-only inputs, the work counter and the outcome. */
typedef struct occ_shared {
    const prt_occlusion_job_t *job; /* the job */
    const float *dirs;              /* 3 * dir_count float directions */
    const uint32_t *order;          /* the directions in casting order (cast_order) */
    uint64_t *bits;                 /* output rows */
    size_t stride;                  /* words per row */
    atomic_size_t next;             /* next vertex (absolute index) to hand out */
    atomic_uint_fast64_t rays;      /* rays cast, summed at the end of each thread */
    atomic_int failed;              /* set when a thread could not allocate its scratch */
} occ_shared_t;

static void *occ_worker(void *arg);

/* The 30-bit Morton code of a unit direction, 10 bits an axis over [-1, 1]. */
static uint32_t direction_code(const float *d)
{
    uint32_t code = 0;
    uint32_t q[3];
    for (int a = 0; a < 3; a++) {
        float t = (d[a] + 1.0f) * 512.0f;
        q[a] = t <= 0.0f ? 0u : t >= 1023.0f ? 1023u : (uint32_t)t;
    }
    for (int bit = 9; bit >= 0; bit--)
        for (int a = 0; a < 3; a++)
            code = code << 1 | (q[a] >> bit & 1u);
    return code;
}

typedef struct coded {
    uint32_t code, index;
} coded_t;

static int cmp_coded(const void *a, const void *b)
{
    const coded_t *x = a, *y = b;
    if (x->code != y->code) return x->code < y->code ? -1 : 1;
    return (x->index > y->index) - (x->index < y->index);
}

/* The directions in the order they are cast: along a Morton curve, so that the rays of a
 * packet point close together and traverse the same nodes. Each ray's answer goes to its
 * own bit, so the order changes no bit. NULL when out of memory. */
static uint32_t *cast_order(const float *dirs, size_t count)
{
    coded_t *c = malloc(count * sizeof *c);
    uint32_t *order = malloc(count * sizeof *order);
    if (c && order) {
        for (size_t j = 0; j < count; j++)
            c[j] = (coded_t){direction_code(dirs + 3 * j), (uint32_t)j};
        qsort(c, count, sizeof *c, cmp_coded);
        for (size_t j = 0; j < count; j++)
            order[j] = c[j].index;
    } else {
        free(order);
        order = NULL;
    }
    free(c);
    return order;
}

/* One slot of the fan-out (parallel.h): a worker on the shared counter. */
static void occ_slot(void *ctx, size_t begin, size_t end, int slot)
{
    (void)begin, (void)end, (void)slot;
    occ_worker(ctx);
}

static void *occ_worker(void *arg)
{
    occ_shared_t *sh = arg;
    const prt_occlusion_job_t *job = sh->job;
    const size_t count = job->dir_count;
    float *sel = malloc(3 * count * sizeof *sel);
    uint32_t *idx = malloc(count * sizeof *idx);
    uint8_t *occ = malloc(count);
    uint64_t rays = 0;
    if (!sel || !idx || !occ) {
        atomic_store(&sh->failed, 1);
        goto done;
    }
    const float *dirs = sh->dirs;
    const float eps = job->eps;
    for (;;) {
        size_t a = atomic_fetch_add(&sh->next, OCC_CHUNK);
        if (a >= job->v1 || atomic_load_explicit(&sh->failed, memory_order_relaxed))
            break;
        size_t b = a + OCC_CHUNK < job->v1 ? a + OCC_CHUNK : job->v1;
        for (size_t v = a; v < b; v++) {
            size_t u = job->vertices ? job->vertices[v - job->v0] : v;
            const float *p = job->mesh->positions + 3 * u;
            const float *n = job->mesh->normals + 3 * u;
            uint64_t *row = sh->bits + (v - job->v0) * sh->stride;
            memset(row, 0, sh->stride * sizeof *row);
            size_t m = 0;
            for (size_t i = 0; i < count; i++) {
                uint32_t j = sh->order[i];
                const float *w = dirs + 3 * (size_t)j;
                if (w[0] * n[0] + w[1] * n[1] + w[2] * n[2] > 0.0f) {
                    sel[3 * m] = w[0];
                    sel[3 * m + 1] = w[1];
                    sel[3 * m + 2] = w[2];
                    idx[m++] = j;
                }
            }
            float org[3] = {p[0] + eps * n[0], p[1] + eps * n[1], p[2] + eps * n[2]};
            prt_accel_occluded_fan(job->accel, org, 0.0f, INFINITY, sel, m, occ);
            for (size_t k = 0; k < m; k++)
                if (!occ[k])
                    row[idx[k] >> 6] |= (uint64_t)1 << (idx[k] & 63);
            rays += m;
        }
    }
done:
    atomic_fetch_add(&sh->rays, rays);
    free(sel);
    free(idx);
    free(occ);
    return NULL;
}

prt_rc_t prt_occlusion_bake(const prt_occlusion_job_t *job, uint64_t *bits,
                            uint64_t *rays_cast, prt_err_t *err)
{
    prt_rc_t rc = PRT_OK;
    float *dirs_f = NULL;
    if (!job || !job->mesh || !job->accel || (!job->dirs && !job->dirs_f) || !bits)
        return prt_err_set(err, PRT_ERR_ARG, "occlusion: missing mesh, accel, directions or output");
    if (!job->mesh->normals || !job->mesh->positions)
        return prt_err_set(err, PRT_ERR_ARG, "occlusion: the mesh has no positions or normals");
    if (job->dir_count == 0 || job->dir_count > UINT32_MAX)
        return prt_err_set(err, PRT_ERR_ARG, "occlusion: direction count %zu out of range", job->dir_count);
    if (job->v0 > job->v1 || job->v1 > job->mesh->vertex_count)
        return prt_err_set(err, PRT_ERR_ARG, "occlusion: vertex range [%zu, %zu) is not inside [0, %zu)",
                           job->v0, job->v1, job->mesh->vertex_count);
    for (size_t r = 0; job->vertices && r < job->v1 - job->v0; r++)
        if (job->vertices[r] >= job->mesh->vertex_count)
            return prt_err_set(err, PRT_ERR_ARG, "occlusion: listed vertex %u is not inside [0, %zu)",
                               (unsigned)job->vertices[r], job->mesh->vertex_count);
    if (!(job->eps > 0.0f) || !isfinite(job->eps))
        return prt_err_set(err, PRT_ERR_ARG, "occlusion: ray offset eps %g must be positive and finite",
                           (double)job->eps);
    if (job->threads < 1)
        return prt_err_set(err, PRT_ERR_ARG, "occlusion: thread count %d must be at least 1", job->threads);
    const float *dirs = job->dirs_f;
    if (job->dirs) {
        dirs_f = malloc(3 * job->dir_count * sizeof *dirs_f);
        if (!dirs_f)
            return prt_err_set(err, PRT_ERR_NOMEM, "occlusion: out of memory for %zu directions", job->dir_count);
        for (size_t k = 0; k < 3 * job->dir_count; k++)
            dirs_f[k] = (float)job->dirs[k];
        dirs = dirs_f;
    }
    occ_shared_t sh;
    uint32_t *order = cast_order(dirs, job->dir_count);
    if (!order) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "occlusion: out of memory for %zu directions", job->dir_count);
        goto done;
    }
    sh.job = job;
    sh.order = order;
    sh.dirs = dirs;
    sh.bits = bits;
    sh.stride = prt_occlusion_stride(job->dir_count);
    atomic_init(&sh.next, job->v0);
    atomic_init(&sh.rays, 0);
    atomic_init(&sh.failed, 0);
    /* Every slot takes vertices from the shared counter until none is left. */
    int slots = prt_parallel_slots(job->threads, PRT_PARALLEL_MAX_THREADS);
    prt_parallel_for(slots, (size_t)slots, occ_slot, &sh);
    if (atomic_load(&sh.failed)) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "occlusion: out of memory for per-thread buffers");
        goto done;
    }
    if (rays_cast)
        *rays_cast = atomic_load(&sh.rays);
done:
    free(order);
    free(dirs_f);
    return rc;
}
