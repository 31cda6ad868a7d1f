/* accel_brute.c: the reference backend, for tests: Moller-Trumbore (METHOD.md section 7) in
 * double precision against every triangle, so that it is the most accurate of the three.
 *
 * Triangles are kept as structure-of-arrays in blocks of BLOCK (the arithmetic of a block
 * vectorises), in the order of their mesh index. A block is skipped only when the ray's
 * segment misses the block's bounding box grown by 1e-4 of the model's size on every side (a
 * slab test in double): a triangle in a skipped block cannot be hit, so the answer is that
 * of testing every triangle. Closest-hit ties go to the lowest triangle index. */
#include "accel_impl.h"

#include <stdlib.h>
#include <string.h>

#define BLOCK 32

struct prt_brute {
    size_t count;  /* number of triangles */
    size_t padded; /* count rounded up to BLOCK; padding triangles are degenerate (miss) */
    double *soa;   /* 9 arrays of padded doubles: v0 x y z, e1 x y z, e2 x y z */
    double *box;   /* per block: lower x y z, upper x y z of its grown bounding box */
};

prt_rc_t prt_brute_build(const prt_mesh_t *mesh, prt_brute_t **out, prt_err_t *err)
{
    prt_brute_t *self = calloc(1, sizeof *self);
    if (!self)
        goto nomem;
    self->count = mesh->triangle_count;
    self->padded = (self->count + BLOCK - 1) / BLOCK * BLOCK;
    self->soa = calloc(9 * self->padded, sizeof *self->soa);
    self->box = malloc(6 * (self->padded / BLOCK) * sizeof *self->box);
    if (!self->soa || !self->box)
        goto nomem;
    double size = 0;
    for (size_t k = 0; k < 3 * mesh->triangle_count; k++) {
        const float *p = mesh->positions + 3 * (size_t)mesh->triangles[k];
        for (int i = 0; i < 3; i++)
            size = fmax(size, fabs((double)p[i]));
    }
    const double grow = 1e-4 * size + 1e-30;
    for (size_t b = 0; b < self->padded / BLOCK; b++) {
        double *bx = self->box + 6 * b;
        bx[0] = bx[1] = bx[2] = INFINITY;
        bx[3] = bx[4] = bx[5] = -INFINITY;
        for (size_t k = b * BLOCK; k < (b + 1) * BLOCK && k < self->count; k++) {
            for (int c = 0; c < 3; c++) {
                const float *p = mesh->positions + 3 * (size_t)mesh->triangles[3 * k + c];
                for (int i = 0; i < 3; i++) {
                    bx[i] = fmin(bx[i], (double)p[i] - grow);
                    bx[3 + i] = fmax(bx[3 + i], (double)p[i] + grow);
                }
            }
            const float *a = mesh->positions + 3 * (size_t)mesh->triangles[3 * k];
            const float *p1 = mesh->positions + 3 * (size_t)mesh->triangles[3 * k + 1];
            const float *p2 = mesh->positions + 3 * (size_t)mesh->triangles[3 * k + 2];
            for (int i = 0; i < 3; i++) {
                self->soa[(0 + i) * self->padded + k] = a[i];
                self->soa[(3 + i) * self->padded + k] = (double)p1[i] - a[i];
                self->soa[(6 + i) * self->padded + k] = (double)p2[i] - a[i];
            }
        }
    }
    *out = self;
    return PRT_OK;
nomem:
    prt_brute_free(self);
    return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu triangles", mesh->triangle_count);
}

void prt_brute_free(prt_brute_t *self)
{
    if (!self)
        return;
    free(self->soa);
    free(self->box);
    free(self);
}

/* Does the segment [tnear, tfar] of ray (double) meet block b's grown box? */
static int block_touched(const prt_brute_t *self, size_t b, const double o[3], const double d[3],
                         double tnear, double tfar)
{
    const double *bx = self->box + 6 * b;
    double t0 = tnear, t1 = tfar;
    for (int i = 0; i < 3; i++) {
        if (d[i] == 0.0) {
            if (o[i] < bx[i] || o[i] > bx[3 + i])
                return 0;
            continue;
        }
        double ta = (bx[i] - o[i]) / d[i], tb = (bx[3 + i] - o[i]) / d[i];
        t0 = fmax(t0, fmin(ta, tb));
        t1 = fmin(t1, fmax(ta, tb));
    }
    return t0 <= t1;
}

/* For triangles [b, b + BLOCK): t[k] = the hit distance of triangle b + k, or INFINITY when
 * it is missed; u, v likewise. Branch-free, so it vectorises. */
static void block_hits(const prt_brute_t *self, size_t b, const double o[3], const double d[3],
                       double tnear, double tfar, double *t, double *u, double *v)
{
    const size_t P = self->padded;
    const double *v0x = self->soa + 0 * P + b, *v0y = self->soa + 1 * P + b, *v0z = self->soa + 2 * P + b;
    const double *e1x = self->soa + 3 * P + b, *e1y = self->soa + 4 * P + b, *e1z = self->soa + 5 * P + b;
    const double *e2x = self->soa + 6 * P + b, *e2y = self->soa + 7 * P + b, *e2z = self->soa + 8 * P + b;
    const double ox = o[0], oy = o[1], oz = o[2], dx = d[0], dy = d[1], dz = d[2];
    for (int k = 0; k < BLOCK; k++) {
        double p0 = dy * e2z[k] - dz * e2y[k];
        double p1 = dz * e2x[k] - dx * e2z[k];
        double p2 = dx * e2y[k] - dy * e2x[k];
        double det = p0 * e1x[k] + p1 * e1y[k] + p2 * e1z[k];
        double inv = 1.0 / (det == 0.0 ? 1.0 : det);
        double t0 = ox - v0x[k], t1 = oy - v0y[k], t2 = oz - v0z[k];
        double uu = (p0 * t0 + p1 * t1 + p2 * t2) * inv;
        double q0 = t1 * e1z[k] - t2 * e1y[k];
        double q1 = t2 * e1x[k] - t0 * e1z[k];
        double q2 = t0 * e1y[k] - t1 * e1x[k];
        double vv = (q0 * dx + q1 * dy + q2 * dz) * inv;
        double tt = (q0 * e2x[k] + q1 * e2y[k] + q2 * e2z[k]) * inv;
        int ok = (det != 0.0) & (uu >= 0.0) & (uu <= 1.0) & (vv >= 0.0) & (uu + vv <= 1.0) &
                 (tt >= tnear) & (tt <= tfar);
        t[k] = ok ? tt : INFINITY;
        u[k] = uu;
        v[k] = vv;
    }
}

static void ray_double(const prt_ray_t *ray, double o[3], double d[3])
{
    for (int i = 0; i < 3; i++) {
        o[i] = ray->org[i];
        d[i] = ray->dir[i];
    }
}

void prt_brute_intersect(const prt_brute_t *self, const prt_ray_t *ray, prt_hit_t *hit)
{
    double t[BLOCK], u[BLOCK], v[BLOCK], o[3], d[3];
    ray_double(ray, o, d);
    hit->triangle = PRT_NO_HIT;
    hit->t = ray->tfar;
    hit->u = hit->v = 0.0f;
    double best = ray->tfar;
    int found = 0;
    for (size_t b = 0; b < self->padded; b += BLOCK) {
        if (!block_touched(self, b / BLOCK, o, d, ray->tnear, best))
            continue;
        block_hits(self, b, o, d, ray->tnear, best, t, u, v);
        for (int k = 0; k < BLOCK; k++)
            if (t[k] < best || (!found && t[k] <= best && t[k] != INFINITY)) {
                found = 1;
                best = t[k];
                hit->triangle = (uint32_t)(b + (size_t)k);
                hit->t = (float)t[k];
                hit->u = (float)u[k];
                hit->v = (float)v[k];
            }
    }
}

bool prt_brute_occluded(const prt_brute_t *self, const prt_ray_t *ray)
{
    double t[BLOCK], u[BLOCK], v[BLOCK], o[3], d[3];
    ray_double(ray, o, d);
    for (size_t b = 0; b < self->padded; b += BLOCK) {
        if (!block_touched(self, b / BLOCK, o, d, ray->tnear, ray->tfar))
            continue;
        block_hits(self, b, o, d, ray->tnear, ray->tfar, t, u, v);
        for (int k = 0; k < BLOCK; k++)
            if (t[k] != INFINITY)
                return true;
    }
    return false;
}
