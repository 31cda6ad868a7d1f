/* accel_brute.c: every ray against every triangle (Moller-Trumbore), the reference the
 * other backends are tested against. Triangles are kept as structure-of-arrays in blocks so
 * that the per-block arithmetic vectorises; the result is the same as prt_mt_hit per
 * triangle, closest hit ties going to the lowest triangle index. */
#include "accel_impl.h"

#include <stdlib.h>
#include <string.h>

#define BLOCK 64

struct prt_brute {
    size_t count;  /* number of triangles */
    size_t padded; /* count rounded up to BLOCK; padding triangles are degenerate (miss) */
    float *soa;    /* 9 arrays of padded floats: v0 x y z, e1 x y z, e2 x y z */
};

prt_rc_t prt_brute_build(const prt_mesh_t *mesh, prt_brute_t **out, prt_err_t *err)
{
    prt_brute_t *self = calloc(1, sizeof *self);
    if (!self)
        goto nomem;
    self->count = mesh->triangle_count;
    self->padded = (self->count + BLOCK - 1) / BLOCK * BLOCK;
    self->soa = calloc(9 * self->padded, sizeof(float));
    if (!self->soa)
        goto nomem;
    for (size_t k = 0; k < self->count; k++) {
        prt_tri_t tri;
        prt_tri_prepare(mesh, k, &tri);
        for (int i = 0; i < 3; i++) {
            self->soa[(0 + i) * self->padded + k] = tri.v0[i];
            self->soa[(3 + i) * self->padded + k] = tri.e1[i];
            self->soa[(6 + i) * self->padded + k] = tri.e2[i];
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
    free(self);
}

/* For triangles [b, b + BLOCK): t[k] = the hit distance of triangle b + k, or INFINITY when
 * it is missed; u, v likewise. Branch-free, so it vectorises. */
static void block_hits(const prt_brute_t *self, size_t b, const prt_ray_t *ray, float *t,
                       float *u, float *v)
{
    const size_t P = self->padded;
    const float *v0x = self->soa + 0 * P + b, *v0y = self->soa + 1 * P + b, *v0z = self->soa + 2 * P + b;
    const float *e1x = self->soa + 3 * P + b, *e1y = self->soa + 4 * P + b, *e1z = self->soa + 5 * P + b;
    const float *e2x = self->soa + 6 * P + b, *e2y = self->soa + 7 * P + b, *e2z = self->soa + 8 * P + b;
    const float ox = ray->org[0], oy = ray->org[1], oz = ray->org[2];
    const float dx = ray->dir[0], dy = ray->dir[1], dz = ray->dir[2];
    const float tnear = ray->tnear, tfar = ray->tfar;
    for (int k = 0; k < BLOCK; k++) {
        float p0 = dy * e2z[k] - dz * e2y[k];
        float p1 = dz * e2x[k] - dx * e2z[k];
        float p2 = dx * e2y[k] - dy * e2x[k];
        float det = p0 * e1x[k] + p1 * e1y[k] + p2 * e1z[k];
        float inv = 1.0f / (det == 0.0f ? 1.0f : det);
        float t0 = ox - v0x[k], t1 = oy - v0y[k], t2 = oz - v0z[k];
        float uu = (p0 * t0 + p1 * t1 + p2 * t2) * inv;
        float q0 = t1 * e1z[k] - t2 * e1y[k];
        float q1 = t2 * e1x[k] - t0 * e1z[k];
        float q2 = t0 * e1y[k] - t1 * e1x[k];
        float vv = (q0 * dx + q1 * dy + q2 * dz) * inv;
        float tt = (q0 * e2x[k] + q1 * e2y[k] + q2 * e2z[k]) * inv;
        int ok = (det != 0.0f) & (uu >= 0.0f) & (uu <= 1.0f) & (vv >= 0.0f) &
                 (uu + vv <= 1.0f) & (tt >= tnear) & (tt <= tfar);
        t[k] = ok ? tt : INFINITY;
        u[k] = uu;
        v[k] = vv;
    }
}

void prt_brute_intersect(const prt_brute_t *self, const prt_ray_t *ray, prt_hit_t *hit)
{
    float t[BLOCK], u[BLOCK], v[BLOCK];
    hit->triangle = PRT_NO_HIT;
    hit->t = ray->tfar;
    hit->u = hit->v = 0.0f;
    float best = INFINITY;
    for (size_t b = 0; b < self->padded; b += BLOCK) {
        block_hits(self, b, ray, t, u, v);
        for (int k = 0; k < BLOCK; k++)
            if (t[k] < best) {
                best = t[k];
                hit->triangle = (uint32_t)(b + (size_t)k);
                hit->t = t[k];
                hit->u = u[k];
                hit->v = v[k];
            }
    }
}

bool prt_brute_occluded(const prt_brute_t *self, const prt_ray_t *ray)
{
    float t[BLOCK], u[BLOCK], v[BLOCK];
    for (size_t b = 0; b < self->padded; b += BLOCK) {
        block_hits(self, b, ray, t, u, v);
        for (int k = 0; k < BLOCK; k++)
            if (t[k] != INFINITY)
                return true;
    }
    return false;
}
