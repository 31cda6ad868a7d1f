/* vertex_attrs.h: a triangle mesh with named per-vertex float attributes, as the mesh writers
 * (gltf_io.h, ply_io.h) take it. Every array is the caller's; nothing is copied or kept. */
#ifndef PRT_VERTEX_ATTRS_H
#define PRT_VERTEX_ATTRS_H

#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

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

/* As prt_attr_mesh_check, but the attributes' values are not looked at (a writer's open:
 * they come later, prt_mesh_writer_vertices). */
prt_rc_t prt_attr_mesh_check_shape(const prt_attr_mesh_t *mesh, prt_err_t *err);

/* A mesh file being written with its attributes' values a group of vertices at a time, so
 * that they are never held whole: opened by a format (prt_gltf_open, prt_ply_open), fed
 * every vertex in order, closed. Plain data of the formats' own; use through the calls. */
typedef struct prt_mesh_writer prt_mesh_writer_t;
struct prt_mesh_writer {
    FILE *f;               /* the file */
    const char *path;      /* its name (the caller's), removed when the writing fails */
    prt_attr_mesh_t mesh;  /* its shape: the caller's arrays (attrs too), which must outlive
                              the writer; attrs' values unused */
    size_t next;           /* vertices written so far */
    long attr_offset;      /* GLB: where the attributes' slices start in the file */
    int (*put)(prt_mesh_writer_t *w, size_t n, const float *const *values); /* -1: error */
    int (*finish)(prt_mesh_writer_t *w);                                    /* -1: error */
};

/* The attributes' values of mesh as one array, for a whole mesh's prt_mesh_writer_vertices
 * (malloc'd: free it). NULL when out of memory. */
const float **prt_attr_values(const prt_attr_mesh_t *mesh);

/* Writes the next n vertices' attributes: values[i] holds n x attrs[i].width floats,
 * vertex-major. PRT_OK; PRT_ERR_ARG past the last vertex; PRT_ERR_IO (the file is then
 * removed and w closed: call prt_mesh_writer_close all the same). */
prt_rc_t prt_mesh_writer_vertices(prt_mesh_writer_t *w, size_t n, const float *const *values,
                                  prt_err_t *err);

/* Finishes and closes the file when rc is PRT_OK and every vertex was written (else
 * PRT_ERR_ARG), or removes it. Returns the final code (rc when it was not PRT_OK). Safe on a
 * writer already closed by a failure. */
prt_rc_t prt_mesh_writer_close(prt_mesh_writer_t *w, prt_rc_t rc, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
