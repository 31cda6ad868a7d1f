/* occlusion.h: the occlusion kernel (METHOD.md section 5): for each vertex of a range, which
 * directions of the global direction set are visible from it, as a bit-set.
 *
 * For vertex p with unit normal n and direction w_j of the set: bit j is 1 (visible) when
 * w_j . n > 0 and the ray p + eps n + t w_j, t in [0, inf), hits no triangle; it is 0 when
 * the ray hits, and 0 without casting when w_j . n <= 0 (on or below the tangent plane; the
 * dot product is taken in single precision on the directions rounded to float).
 *
 * Layout: vertex v0 + r owns row r of `bits`, prt_occlusion_stride(dir_count) =
 * ceil(dir_count / 64) uint64 words; bit j is bit (j % 64) of word j / 64 (least significant
 * first); bits past dir_count are 0.
 *
 * Deterministic: each vertex's row depends only on the mesh, the accel's geometry, the
 * directions and eps, so the bits are identical whatever the thread count or however the
 * vertices are split into ranges (and jobs). */
#ifndef PRT_OCCLUSION_H
#define PRT_OCCLUSION_H

#include "accel.h"
#include "mesh.h"
#include "prt_error.h"

#include <stddef.h>
#include <stdint.h>

/* One occlusion computation: what to cast and for which vertices. */
typedef struct prt_occlusion_job {
    const prt_mesh_t *mesh;   /* positions and unit normals of the vertices */
    const prt_accel_t *accel; /* built over mesh's triangles */
    const double *dirs;       /* 3 * dir_count unit directions (the global set), or NULL ... */
    const float *dirs_f;      /* ... the same in single precision (used when dirs is NULL) */
    size_t dir_count;         /* number of directions, > 0 */
    float eps;                /* ray offset along the normal, > 0 (world units) */
    size_t v0;                /* first vertex of the range */
    size_t v1;                /* one past the last vertex: v0 <= v1 <= vertex_count */
    int threads;              /* worker threads (the caller's thread is one of them), >= 1 */
} prt_occlusion_job_t;

/* Words per vertex row: ceil(dir_count / 64). This function can't fail. */
size_t prt_occlusion_stride(size_t dir_count);

/* The default ray offset: 1e-4 times the diagonal of the mesh's bounding box (bounds_min,
 * bounds_max). Large enough that a ray never hits the triangles around its own vertex
 * through rounding, small enough to close no real gap of a scanned model.
 * This function can't fail. */
float prt_occlusion_default_eps(const prt_mesh_t *mesh);

/* Fills *job for every vertex of mesh with the defaults: eps from
 * prt_occlusion_default_eps, one thread, double directions. This function can't fail. */
void prt_occlusion_job_init(prt_occlusion_job_t *job, const prt_mesh_t *mesh,
                            const prt_accel_t *accel, const double *dirs, size_t dir_count);

/* Runs job: fills (v1 - v0) rows of `bits` (the layout above) using job->threads pthreads
 * that take chunks of vertices from a shared atomic counter. If rays_cast is not NULL it gets
 * the number of rays cast (directions above the tangent planes). Returns PRT_OK, or
 * PRT_ERR_ARG (missing mesh/accel/directions, dir_count 0, bad range, eps <= 0 or not
 * finite, threads < 1) or PRT_ERR_NOMEM with a message; on failure the content of bits is
 * unspecified. If fewer threads than asked can be started, the others do the work: the
 * result is the same. */
prt_rc_t prt_occlusion_bake(const prt_occlusion_job_t *job, uint64_t *bits,
                            uint64_t *rays_cast, prt_err_t *err);

#endif
