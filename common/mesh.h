/* mesh.h: a triangle mesh as plain arrays, loaded and validated through OpenMesh (mesh.cpp,
 * a thin C++ shim whose every exception is caught at this C boundary), plus procedural
 * meshes for tests (mesh_gen.c).
 *
 * After a successful load or generation the mesh is valid: at least one triangle, every
 * index < vertex_count, finite coordinates, no zero-area triangle, every vertex used by a
 * triangle, unit area-weighted vertex normals. Kernels may rely on all of that. */
#ifndef PRT_MESH_H
#define PRT_MESH_H

#include "prt_error.h"

#include <stddef.h>
#include <stdint.h>

typedef struct prt_mesh {
    size_t vertex_count;   /* number of vertices */
    size_t triangle_count; /* number of triangles */
    float *positions;      /* 3 * vertex_count: x, y, z of each vertex */
    float *normals;        /* 3 * vertex_count: unit area-weighted vertex normals */
    uint32_t *triangles;   /* 3 * triangle_count: vertex indices, counter-clockwise = front */
    float bounds_min[3];   /* axis-aligned bounding box, lower corner */
    float bounds_max[3];   /* axis-aligned bounding box, upper corner */
    uint8_t hash[32];      /* SHA-256 of the canonical geometry (positions, triangles) */
} prt_mesh_t;

#endif
