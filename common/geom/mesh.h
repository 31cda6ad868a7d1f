/* mesh.h: a triangle mesh as plain arrays: loaded through OpenMesh (mesh_openmesh.cpp, a thin
 * C++ shim whose every exception is caught at this C boundary), built from arrays
 * (mesh.c), reduced with OpenMesh's decimater, or generated procedurally for tests
 * (mesh_gen.c).
 *
 * Every mesh, loaded, generated or received, passes through one finishing step
 * (prt_mesh_adopt_arrays, or prt_mesh_adopt_with_normals for one received whole) and is then
 * valid: at least one triangle, every index < vertex_count, finite coordinates,
 * no zero-area triangle, every vertex used by a triangle, unit vertex normals, a bounding box
 * and a content hash. Kernels may rely on all of that. A finished mesh is read-only and may
 * be shared by threads without locks.
 *
 * Error messages are one line that starts with the name of the file (or the generator) and
 * names the element: "bunny.off: face 17 has vertex index 40000 >= 37706 vertices". Vertex,
 * face and triangle numbers in messages count from 0. */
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

/* The finishing step. Takes ownership of positions (3 * vertex_count floats) and triangles
 * (3 * triangle_count indices), both from malloc (either may be NULL when its count is 0):
 * they become the mesh's arrays or are freed, whatever the outcome. name (a file name, or a
 * generator's name) starts every error message. In order:
 *  - validates: at least one triangle (PRT_ERR_FORMAT "no faces"), every coordinate finite
 *    and within +-PRT_COORD_MAX (PRT_ERR_NUMERIC naming vertex and axis), every index <
 *    vertex_count (PRT_ERR_FORMAT naming triangle and index), vertex_count <= UINT32_MAX
 *    (PRT_ERR_UNSUPPORTED);
 *  - welds identical positions when opts->weld (count in welded);
 *  - drops triangles of zero area, repeated corners included (count in dropped_degenerate);
 *    if none is left, PRT_ERR_FORMAT "no faces with non-zero area";
 *  - finds vertices no triangle uses: PRT_ERR_FORMAT naming the first and the count, unless
 *    opts->drop_unreferenced, which removes them and renumbers (count in
 *    dropped_unreferenced);
 *  - computes unit area-weighted vertex normals, bounding box and hash (-0 coordinates are
 *    stored as +0 so that the hash sees one zero).
 * opts may be NULL for the defaults. On success returns PRT_OK and *out; on failure returns
 * the code, fills err and leaves *out NULL. */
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

/* Loads a mesh file, format chosen by the extension (case-insensitive): .off, .ply (ASCII or
 * binary, either byte order), .obj, .stl (ASCII or binary). Polygons are fan-triangulated
 * (exact for convex polygons). The STL reader itself always merges corners at identical
 * positions (an STL file stores each triangle's corners separately); those merges are counted
 * in welded. Then the finishing step, with opts (NULL for defaults).
 * Headers are checked before parsing: an element count that the file's size cannot hold is
 * PRT_ERR_FORMAT, so an absurd header cannot exhaust memory. Nothing is printed.
 * Returns PRT_OK and *out, or: PRT_ERR_IO (missing or unreadable file), PRT_ERR_UNSUPPORTED
 * (unknown extension, or a variant not handled, e.g. binary OFF), PRT_ERR_FORMAT (empty,
 * truncated or malformed file, no faces, bad index, unreferenced vertex), PRT_ERR_NUMERIC
 * (NaN or infinite coordinate), PRT_ERR_NOMEM, PRT_ERR_INTERNAL (OpenMesh failed in another
 * way); err gets one line naming the file and the element; *out stays NULL. */
prt_rc_t prt_mesh_load(const char *path, const prt_mesh_load_opts_t *opts, prt_mesh_t **out,
                       prt_err_t *err);

/* Reduces in to about target_vertices vertices with OpenMesh's decimater (quadric error
 * module, collapses ordered by error), for quick preview bakes. in is not changed. Faces
 * OpenMesh's half-edge structure cannot take (non-manifold) are left out, and the result
 * passes through the finishing step with drop_unreferenced. If in already has at most
 * target_vertices vertices the result is a copy. Returns PRT_OK and *out, or PRT_ERR_ARG
 * (target_vertices < 4), PRT_ERR_NOMEM, PRT_ERR_INTERNAL (OpenMesh failed), PRT_ERR_FORMAT
 * (nothing valid left); *out stays NULL on failure. */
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

/* A floor with a square card floating above it, for shadow tests.
 * Floor: the square [-1, 1] x [-1, 1] in the plane z = 0, a grid of floor_cells x floor_cells
 * squares (floor_cells >= 1), each split into two triangles, facing +z. Floor vertex (i, j),
 * 0 <= i, j <= floor_cells, has index j * (floor_cells + 1) + i and position
 * (-1 + 2 i / floor_cells, -1 + 2 j / floor_cells, 0).
 * Card: the square [-half, half] x [-half, half] in the plane z = height (half > 0,
 * height > 0), two triangles facing -z (towards the floor); its 4 vertices follow the floor's:
 * (-half, -half), (half, -half), (half, half), (-half, half).
 * Counts: (floor_cells + 1)^2 + 4 vertices, 2 floor_cells^2 + 2 triangles. Normals: +z on the
 * floor, -z on the card.
 * Shadow: the ray from floor point (x, y, 0) in direction w (w_z > 0) meets the card iff
 * |x + w_x height / w_z| <= half and |y + w_y height / w_z| <= half (open card: nothing else
 * in the scene occludes; the floor never occludes a floor point). */
prt_rc_t prt_mesh_plane_with_occluder(int floor_cells, double half, double height,
                                      prt_mesh_t **out, prt_err_t *err);

/* A torus around the z axis, centred at the origin: major_segments >= 3 steps of angle phi
 * around z, minor_segments >= 3 steps of angle theta around the tube, 0 < minor_radius <
 * major_radius. Vertex (i, j), phi = 2 pi i / major_segments, theta = 2 pi j / minor_segments,
 * has index i * minor_segments + j and position
 * ((R + r cos theta) cos phi, (R + r cos theta) sin phi, r sin theta).
 * Counts: major_segments * minor_segments vertices, twice as many triangles, outward facing,
 * closed. The normals are exact: (cos theta cos phi, cos theta sin phi, sin theta). */
prt_rc_t prt_mesh_torus(int major_segments, int minor_segments, double major_radius,
                        double minor_radius, prt_mesh_t **out, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
