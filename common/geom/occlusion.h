/* occlusion.h: the occlusion kernel (METHOD.md section 5): for each vertex of a range, which
 * directions w_j of the global set are visible from it, as a bit-set: bit j is 1 when
 * w_j . n > 0 and the ray p + eps n + t w_j hits nothing. A row is ceil(dir_count / 64) uint64
 * words, bit j in bit j % 64 of word j / 64, bits past dir_count 0. The bits do not depend on
 * the thread count or the split into ranges. docs/kernels.md has the details. */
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
    size_t v0;                /* first vertex of the range ... */
    size_t v1;                /* ... one past the last: v0 <= v1 <= vertex_count */
    const uint32_t *vertices; /* NULL: row r is vertex v0 + r; else row r is vertex
                                 vertices[r] (v1 - v0 of them, each < vertex_count, any
                                 order), and v0, v1 only count the rows */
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

/* Runs job: fills its v1 - v0 rows of bits (the layout above) on job->threads threads (the
 * same bits if fewer can start); *rays_cast, when not NULL, gets the rays cast. A vertex's row
 * is the same whichever job holds it. Returns PRT_OK, or PRT_ERR_ARG (missing mesh, accel or
 * directions, dir_count 0, a bad range or listed vertex, eps not finite and > 0, threads < 1)
 * or PRT_ERR_NOMEM, with a message; bits are then unspecified. */
prt_rc_t prt_occlusion_bake(const prt_occlusion_job_t *job, uint64_t *bits,
                            uint64_t *rays_cast, prt_err_t *err);

#endif
