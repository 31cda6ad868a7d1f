/* mesh.h: a triangle mesh as plain arrays: loaded (OFF by our own reader, the rest through an
 * OpenMesh shim that catches every exception), built from arrays, decimated, or generated. Every
 * mesh passes one finishing step and is then valid: at least one triangle, indices in range,
 * finite coordinates, no zero-area triangle, no unused vertex, unit normals, bounds and hash;
 * read-only, shared by threads without locks. Errors are one line naming the file and element
 * (from 0). docs/kernels.md (Meshes) has the steps, formats and generators. */
#ifndef PRT_MESH_H
#define PRT_MESH_H

#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The largest |coordinate| a mesh vertex or a camera point may have. Embree's kernels assume
 * coordinates well inside +-1.8e18 (they assert beyond); 1e15 leaves room for ray ends and
 * box sums. Beyond it the finishing step fails with PRT_ERR_NUMERIC. */
#define PRT_COORD_MAX 1e15

typedef struct prt_mesh {
    size_t vertex_count;         /* number of vertices */
    size_t triangle_count;       /* number of triangles */
    float *positions;            /* 3 * vertex_count: x, y, z of each vertex */
    float *normals;              /* 3 * vertex_count: unit vertex normals (area-weighted unless
                                    a generator documents exact ones) */
    uint32_t *triangles;         /* 3 * triangle_count: vertex indices, counter-clockwise = front */
    float bounds_min[3];         /* axis-aligned bounding box, lower corner */
    float bounds_max[3];         /* axis-aligned bounding box, upper corner */
    uint8_t hash[32];            /* SHA-256 of the canonical geometry (see prt_mesh_hash) */
    size_t dropped_degenerate;   /* zero-area triangles removed by the finishing step (worth a
                                    warning when not 0) */
    size_t welded;               /* vertices merged into an earlier one at the same position
                                    (welding, or the STL reader's own merge) */
    size_t dropped_unreferenced; /* vertices no triangle used, removed (drop_unreferenced) */
    size_t fallback_normals;     /* vertices whose area-weighted normal summed to zero (faces
                                    cancelling out) and took their largest face's normal */
} prt_mesh_t;

/* Options of the loader and of the finishing step. Zero-initialise ({0}) for the defaults. */
typedef struct prt_mesh_load_opts {
    bool weld;              /* merge vertices with identical positions (after conversion to
                               float; -0 equals +0), keeping the first; default false */
    bool drop_unreferenced; /* drop vertices no triangle uses and renumber the rest; default
                               false: such a vertex is an error (it has no normal) */
} prt_mesh_load_opts_t;

/* Frees the mesh and sets *self_p to NULL. Safe on NULL and twice. */
void prt_mesh_destroy(prt_mesh_t **self_p);

/* The finishing step (docs/kernels.md). Takes ownership of positions (3 * vertex_count floats)
 * and triangles (3 * triangle_count), from malloc, either NULL for a count of 0: they become the
 * mesh's or are freed, whatever the outcome. name starts error messages; opts may be NULL.
 * Validates, welds, drops zero-area triangles, refuses or drops unused vertices. PRT_OK and
 * *out, or err set, *out NULL: PRT_ERR_FORMAT (no faces, bad index, unused vertex),
 * PRT_ERR_NUMERIC (not finite, beyond +-PRT_COORD_MAX), PRT_ERR_UNSUPPORTED, PRT_ERR_NOMEM. */
prt_rc_t prt_mesh_adopt_arrays(const char *name, float *positions, size_t vertex_count,
                               uint32_t *triangles, size_t triangle_count,
                               const prt_mesh_load_opts_t *opts, prt_mesh_t **out, prt_err_t *err);

/* As prt_mesh_adopt_arrays (ownership, validation, bounds, hash, errors) for the arrays of a
 * mesh finished elsewhere (a SCENE's), keeping its normals (3 * vertex_count unit floats from
 * malloc, adopted too). Nothing is welded, dropped or renumbered: a zero-area triangle or an
 * unused vertex is PRT_ERR_FORMAT, NULL normals PRT_ERR_ARG. */
prt_rc_t prt_mesh_adopt_with_normals(const char *name, float *positions, float *normals,
                                     size_t vertex_count, uint32_t *triangles,
                                     size_t triangle_count, prt_mesh_t **out, prt_err_t *err);

/* The same as prt_mesh_adopt_arrays on copies of the arrays: the caller keeps its own.
 * Returns PRT_ERR_NOMEM if the copies cannot be made. */
prt_rc_t prt_mesh_from_arrays(const char *name, const float *positions, size_t vertex_count,
                              const uint32_t *triangles, size_t triangle_count,
                              const prt_mesh_load_opts_t *opts, prt_mesh_t **out, prt_err_t *err);

/* The content hash into out: SHA-256 of the little-endian encoding of vertex_count (u64),
 * triangle_count (u64), the positions (3 IEEE-754 binary32 a vertex) and the triangles (3 u32
 * a triangle). Normals and counters are not hashed (normals follow from the geometry).
 * The finishing step stores it in mesh->hash. This function can't fail. */
void prt_mesh_hash(const prt_mesh_t *mesh, uint8_t out[32]);

/* The record of a finished mesh kept beside its arrays (the cache's mesh artifact): counts,
 * bounds, hash and counters, PRT_MESH_RECORD_SIZE little-endian bytes (docs/cache.md, Meshes).
 * This function can't fail. */
#define PRT_MESH_RECORD_SIZE 112
void prt_mesh_record(const prt_mesh_t *mesh, uint8_t out[PRT_MESH_RECORD_SIZE]);

/* A mesh made from a record (len bytes at rec) with its three arrays allocated, unfilled: the
 * caller fills them, then prt_mesh_check_stored. PRT_OK and *out, or *out NULL and
 * PRT_ERR_FORMAT (not a record, counts out of range, arrays of more than max_bytes), NOMEM. */
prt_rc_t prt_mesh_from_record(const char *name, const uint8_t *rec, size_t len,
                              uint64_t max_bytes, prt_mesh_t **out, prt_err_t *err);

/* The finishing step's checks on a mesh read back whole (prt_mesh_from_record): validation, no
 * zero-area triangle or unused vertex, unit normals, the recorded bounds; the recorded hash is
 * kept, not computed again. PRT_OK, or err set and *mesh destroyed (NULL). */
prt_rc_t prt_mesh_check_stored(const char *name, prt_mesh_t **mesh, prt_err_t *err);

/* Loads a mesh file by its extension (case-insensitive): .off, .ply, .obj, .stl, polygons
 * fan-triangulated; then the finishing step with opts (NULL for defaults). Prints nothing.
 * Returns PRT_OK and *out, or leaves *out NULL and fills err (one line naming the file and the
 * element): PRT_ERR_IO (unreadable), PRT_ERR_UNSUPPORTED (extension or variant), PRT_ERR_FORMAT
 * (empty, truncated, malformed, refused by the finishing step), PRT_ERR_NUMERIC (non-finite),
 * PRT_ERR_NOMEM, PRT_ERR_INTERNAL (OpenMesh). docs/kernels.md has the variants and checks. */
prt_rc_t prt_mesh_load(const char *path, const prt_mesh_load_opts_t *opts, prt_mesh_t **out,
                       prt_err_t *err);

/* Reduces in to about target_vertices vertices with OpenMesh's quadric decimater, for quick
 * preview bakes; in is not changed. Non-manifold faces are left out and the result passes
 * through the finishing step with drop_unreferenced; if in has at most target_vertices
 * vertices the result is a copy. Returns PRT_OK and *out, or PRT_ERR_ARG (target_vertices < 4),
 * PRT_ERR_NOMEM, PRT_ERR_INTERNAL (OpenMesh failed), PRT_ERR_FORMAT (nothing valid left); *out
 * stays NULL on failure. */
prt_rc_t prt_mesh_decimate(const prt_mesh_t *in, size_t target_vertices, prt_mesh_t **out,
                           prt_err_t *err);

/* Procedural meshes (mesh_gen.c). Each returns PRT_OK and *out, or PRT_ERR_ARG for a
 * parameter out of range and PRT_ERR_NOMEM; *out stays NULL on failure. */

/* A UV sphere centred at the origin: rings >= 2 bands of latitude, segments >= 3 of
 * longitude, radius > 0. Vertices: the north pole (0, 0, radius) first, then rings - 1
 * circles from north to south, each of `segments` vertices at longitude 2 pi k / segments
 * (k = 0 at +x, counter-clockwise seen from +z), then the south pole: 2 + (rings - 1) *
 * segments vertices, 2 * segments * (rings - 1) triangles, outward facing, closed. The
 * normals are the exact sphere normals (the normalised positions), not area-weighted. */
prt_rc_t prt_mesh_sphere(int rings, int segments, double radius, prt_mesh_t **out, prt_err_t *err);

/* A floor with a square card floating above it, for shadow tests: the floor [-1, 1]^2 at z = 0,
 * floor_cells x floor_cells squares (floor_cells >= 1) of two triangles facing +z, vertex (i, j)
 * at index j * (floor_cells + 1) + i; then the card [-half, half]^2 at z = height (half > 0,
 * height > 0), 4 vertices, two triangles facing -z. Only the card occludes a floor point: from
 * (x, y, 0) along w (w_z > 0) iff |x + w_x height / w_z| <= half and |y + w_y height / w_z| <=
 * half. docs/kernels.md has the positions and counts. */
prt_rc_t prt_mesh_plane_with_occluder(int floor_cells, double half, double height,
                                      prt_mesh_t **out, prt_err_t *err);

/* A torus around the z axis, centred at the origin: major_segments >= 3 steps of phi around z,
 * minor_segments >= 3 of theta around the tube, 0 < minor_radius r < major_radius R. Vertex
 * (i, j), at phi = 2 pi i / major_segments and theta = 2 pi j / minor_segments, has index
 * i * minor_segments + j and position ((R + r cos theta) cos phi, (R + r cos theta) sin phi,
 * r sin theta): major_segments * minor_segments vertices, twice as many triangles, outward,
 * closed; exact normals (cos theta cos phi, cos theta sin phi, sin theta). */
prt_rc_t prt_mesh_torus(int major_segments, int minor_segments, double major_radius,
                        double minor_radius, prt_mesh_t **out, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
