/* vertex_attrs.h: a triangle mesh with named per-vertex float attributes, as the mesh writers
 * (gltf_io.h, ply_io.h) take it. Every array is the caller's; nothing is copied or kept. */
#ifndef PRT_VERTEX_ATTRS_H
#define PRT_VERTEX_ATTRS_H

#include "prt_error.h"

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* One attribute of every vertex: width floats a vertex, under names made from a prefix. */
typedef struct prt_vertex_attr {
    const char *prefix;  /* names are prefix + index: "_PRT_T" gives _PRT_T0, _PRT_T1, ... */
    const float *values; /* vertex_count * width floats, vertex-major */
    size_t width;        /* floats a vertex, >= 1 */
} prt_vertex_attr_t;

/* The mesh: positions and unit normals, counter-clockwise triangles, extra attributes. */
typedef struct prt_attr_mesh {
    size_t vertex_count;            /* vertices */
    size_t triangle_count;          /* triangles */
    const float *positions;         /* 3 a vertex: x, y, z */
    const float *normals;           /* 3 a vertex: unit normal */
    const uint32_t *triangles;      /* 3 a triangle: vertex indices */
    const prt_vertex_attr_t *attrs; /* the extra attributes, in file order */
    size_t attr_count;              /* how many */
} prt_attr_mesh_t;

/* Checks mesh before a writer opens its file: arrays present, at least one vertex and one
 * triangle, every index < vertex_count, every attribute of width >= 1 with a prefix and
 * values. PRT_OK, or PRT_ERR_ARG naming the first problem ("triangle 7 has vertex 12 of 10"). */
prt_rc_t prt_attr_mesh_check(const prt_attr_mesh_t *mesh, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
