/* accel_impl.h: private to the accel backends (accel.c, accel_brute.c, accel_grid.c,
 * accel_embree.c): the accel record, each backend's entry points, and the shared
 * Moller-Trumbore test. Not part of the public interface: include accel.h instead. */
#ifndef PRT_ACCEL_IMPL_H
#define PRT_ACCEL_IMPL_H

#include "accel.h"

#include <math.h>

/* The accel record: a tag and the backend's own state. */
struct prt_accel {
    prt_accel_kind_t kind; /* which backend owns impl */
    float lo[3];           /* geometry bounds, lower corner */
    float hi[3];           /* geometry bounds, upper corner */
    void *impl;            /* prt_brute_t, prt_grid_t or prt_embree_t */
};

/* A triangle prepared for the Moller-Trumbore test: first vertex and two edges. */
typedef struct prt_tri {
    float v0[3]; /* V0 */
    float e1[3]; /* E1 = V1 - V0 */
    float e2[3]; /* E2 = V2 - V0 */
} prt_tri_t;

/* Fills tri with the prepared form of mesh triangle k. This function can't fail. */
static inline void prt_tri_prepare(const prt_mesh_t *mesh, size_t k, prt_tri_t *tri)
{
    const float *a = mesh->positions + 3 * (size_t)mesh->triangles[3 * k];
    const float *b = mesh->positions + 3 * (size_t)mesh->triangles[3 * k + 1];
    const float *c = mesh->positions + 3 * (size_t)mesh->triangles[3 * k + 2];
    for (int i = 0; i < 3; i++) {
        tri->v0[i] = a[i];
        tri->e1[i] = b[i] - a[i];
        tri->e2[i] = c[i] - a[i];
    }
}

/* Moller-Trumbore (METHOD.md section 7): E1 = V1-V0, E2 = V2-V0, T = O-V0, P = D x E2,
 * Q = T x E1, (t, u, v) = (Q.E2, P.T, Q.D) / (P.E1). Returns true for a hit with u, v,
 * 1-u-v in [0, 1] and t in [tnear, tfar], and then sets *t, *u, *v. A ray parallel to the
 * plane (P.E1 = 0) and any NaN miss. Two-sided. This function can't fail. */
static inline bool prt_mt_hit(const prt_tri_t *tri, const float o[3], const float d[3],
                              float tnear, float tfar, float *t_out, float *u_out,
                              float *v_out)
{
    const float *e1 = tri->e1, *e2 = tri->e2;
    float p0 = d[1] * e2[2] - d[2] * e2[1];
    float p1 = d[2] * e2[0] - d[0] * e2[2];
    float p2 = d[0] * e2[1] - d[1] * e2[0];
    float det = p0 * e1[0] + p1 * e1[1] + p2 * e1[2];
    if (det == 0.0f)
        return false;
    float inv = 1.0f / det;
    float t0 = o[0] - tri->v0[0], t1 = o[1] - tri->v0[1], t2 = o[2] - tri->v0[2];
    float u = (p0 * t0 + p1 * t1 + p2 * t2) * inv;
    if (!(u >= 0.0f && u <= 1.0f))
        return false;
    float q0 = t1 * e1[2] - t2 * e1[1];
    float q1 = t2 * e1[0] - t0 * e1[2];
    float q2 = t0 * e1[1] - t1 * e1[0];
    float v = (q0 * d[0] + q1 * d[1] + q2 * d[2]) * inv;
    if (!(v >= 0.0f && u + v <= 1.0f))
        return false;
    float t = (q0 * e2[0] + q1 * e2[1] + q2 * e2[2]) * inv;
    if (!(t >= tnear && t <= tfar))
        return false;
    *t_out = t;
    *u_out = u;
    *v_out = v;
    return true;
}

/* Checks that mesh is usable by a backend (non-NULL, at least one triangle, indices in
 * range, positions present). Returns PRT_OK or PRT_ERR_ARG with a message. */
prt_rc_t prt_accel_check_mesh(const prt_mesh_t *mesh, prt_err_t *err);

/* Brute force (accel_brute.c). build returns PRT_OK or PRT_ERR_NOMEM. */
typedef struct prt_brute prt_brute_t;
prt_rc_t prt_brute_build(const prt_mesh_t *mesh, prt_brute_t **out, prt_err_t *err);
void prt_brute_free(prt_brute_t *self);
void prt_brute_intersect(const prt_brute_t *self, const prt_ray_t *ray, prt_hit_t *hit);
bool prt_brute_occluded(const prt_brute_t *self, const prt_ray_t *ray);

/* The hierarchical voxel grid (accel_grid.c). build returns PRT_OK or PRT_ERR_NOMEM. */
typedef struct prt_grid prt_grid_t;
prt_rc_t prt_grid_build(const prt_mesh_t *mesh, prt_grid_t **out, prt_err_t *err);
void prt_grid_free(prt_grid_t *self);
void prt_grid_intersect(const prt_grid_t *self, const prt_ray_t *ray, prt_hit_t *hit);
bool prt_grid_occluded(const prt_grid_t *self, const prt_ray_t *ray);
size_t prt_grid_occluded_fan(const prt_grid_t *self, const float org[3], float tnear,
                             float tfar, const float *dirs, size_t n, uint8_t *occluded);

/* Embree 3 (accel_embree.c). Without HAVE_EMBREE, build returns PRT_ERR_UNSUPPORTED and
 * the query functions are never reached. build returns PRT_OK, PRT_ERR_NOMEM or
 * PRT_ERR_INTERNAL (Embree's own message in err). */
typedef struct prt_embree prt_embree_t;
prt_rc_t prt_embree_build(const prt_mesh_t *mesh, prt_embree_t **out, prt_err_t *err);
void prt_embree_free(prt_embree_t *self);
void prt_embree_intersect(const prt_embree_t *self, const prt_ray_t *ray, prt_hit_t *hit);
bool prt_embree_occluded(const prt_embree_t *self, const prt_ray_t *ray);
void prt_embree_intersect_batch(const prt_embree_t *self, const prt_ray_t *rays, size_t n,
                                prt_hit_t *hits);
size_t prt_embree_occluded_fan(const prt_embree_t *self, const float org[3], float tnear,
                               float tfar, const float *dirs, size_t n, uint8_t *occluded);

#endif
