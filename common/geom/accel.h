/* accel.h: ray casting against a triangle mesh behind one interface, backends by name:
 * "embree" (Embree 3), "grid" (the method's voxel grid, METHOD.md section 7), "brute" (tests).
 * Build, then commit: prt_accel_new builds from its own copy of the geometry; then every query
 * may run from any number of threads at once. A ray is org + t dir, t in [tnear, tfar] (ends
 * included, t in units of |dir|); the hit is (1-u-v) V0 + u V1 + v V2; triangles are
 * two-sided. docs/kernels.md has the precision and watertightness of each backend. */
#ifndef PRT_ACCEL_H
#define PRT_ACCEL_H

#include "mesh.h"
#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* The "no hit" sentinel of prt_hit_t.triangle. */
#define PRT_NO_HIT UINT32_MAX

/* The backends, with explicit values (they appear in settings and cache keys). */
typedef enum prt_accel_kind {
    PRT_ACCEL_EMBREE = 0, /* Embree 3 BVH (only when built with HAVE_EMBREE) */
    PRT_ACCEL_GRID = 1,   /* the method's hierarchical voxel grid */
    PRT_ACCEL_BRUTE = 2   /* every triangle against every ray: the test reference */
} prt_accel_kind_t;

/* A ray: hot data, 32 bytes, 16-byte aligned. */
typedef struct prt_ray {
    _Alignas(16) float org[3]; /* origin */
    float tnear;               /* start of the segment, >= 0 */
    float dir[3];              /* direction, not necessarily unit length, not zero */
    float tfar;                /* end of the segment; INFINITY for an unbounded ray */
} prt_ray_t;

/* The closest hit of a ray: 16 bytes, 16-byte aligned. */
typedef struct prt_hit {
    _Alignas(16) uint32_t triangle; /* index of the hit triangle, PRT_NO_HIT on a miss */
    float t;                        /* ray parameter of the hit; the ray's tfar on a miss */
    float u;                        /* barycentric weight of V1 (0 on a miss) */
    float v;                        /* barycentric weight of V2 (0 on a miss) */
} prt_hit_t;

typedef struct prt_accel prt_accel_t;

/* Parses a backend name ("embree", "grid", "brute") into *kind. Returns PRT_OK, or
 * PRT_ERR_ARG with a message naming the bad value (and *kind untouched). A name is accepted
 * even when that backend is not built in: prt_accel_new reports that. */
prt_rc_t prt_accel_kind_parse(const char *name, prt_accel_kind_t *kind, prt_err_t *err);

/* Returns the static name of kind ("embree", "grid", "brute", or "unknown").
 * This function can't fail. */
const char *prt_accel_kind_name(prt_accel_kind_t kind);

/* Returns true when kind can be created in this build (embree only with HAVE_EMBREE).
 * This function can't fail. */
bool prt_accel_kind_available(prt_accel_kind_t kind);

/* The default backend: PRT_ACCEL_EMBREE when built with HAVE_EMBREE, else PRT_ACCEL_GRID.
 * This function can't fail. */
prt_accel_kind_t prt_accel_default(void);

/* Builds and commits an accel of the given kind over mesh (which must hold at least one
 * triangle with indices < vertex_count, as a loaded or generated mesh does). On success
 * returns PRT_OK and sets *out; on failure returns PRT_ERR_UNSUPPORTED (embree asked for but
 * not built in), PRT_ERR_ARG (empty mesh, index out of range, unknown kind), PRT_ERR_NOMEM,
 * or PRT_ERR_INTERNAL (Embree reported an error: its message is in err), and *out is NULL. */
prt_rc_t prt_accel_new(prt_accel_kind_t kind, const prt_mesh_t *mesh, prt_accel_t **out,
                       prt_err_t *err);

/* prt_accel_new with the backend given by name (see prt_accel_kind_parse). Same returns. */
prt_rc_t prt_accel_new_by_name(const char *name, const prt_mesh_t *mesh, prt_accel_t **out,
                               prt_err_t *err);

/* Frees the accel and sets *self_p to NULL. Safe on NULL and when called twice. */
void prt_accel_destroy(prt_accel_t **self_p);

/* The backend of self. This function can't fail. */
prt_accel_kind_t prt_accel_kind(const prt_accel_t *self);

/* The axis-aligned bounds of the geometry. This function can't fail. */
void prt_accel_bounds(const prt_accel_t *self, float lo[3], float hi[3]);

/* Closest hit of ray in [tnear, tfar]: fills *hit (triangle = PRT_NO_HIT, t = tfar on a
 * miss). This function can't fail. */
void prt_accel_intersect(const prt_accel_t *self, const prt_ray_t *ray, prt_hit_t *hit);

/* Any-hit query: returns true when some triangle is hit in [tnear, tfar].
 * This function can't fail. */
bool prt_accel_occluded(const prt_accel_t *self, const prt_ray_t *ray);

/* Batch closest hit: hits[k] for rays[k], k < n (what prt_accel_intersect gives, ray by
 * ray; Embree casts them in packets). This function can't fail. */
void prt_accel_intersect_batch(const prt_accel_t *self, const prt_ray_t *rays, size_t n,
                               prt_hit_t *hits);

/* Batch any-hit for n rays from one origin, as an occlusion bake casts them: ray k is
 * org + t dirs[3k .. 3k+2], t in [tnear, tfar]. Sets occluded[k] to 1 when ray k hits a
 * triangle, else 0, and returns the number of occluded rays. The result for each ray is the
 * same as prt_accel_occluded on that ray. This function can't fail. */
size_t prt_accel_occluded_fan(const prt_accel_t *self, const float org[3], float tnear,
                              float tfar, const float *dirs, size_t n, uint8_t *occluded);

#endif
