/* ply_io.h: a triangle mesh with custom float vertex properties as PLY (binary_little_endian
 * 1.0): element vertex with float x y z nx ny nz, then each attribute's floats as properties
 * prefix0, prefix1, ...; element face with "list uchar uint vertex_indices". */
#ifndef PRT_PLY_IO_H
#define PRT_PLY_IO_H

#include "prt_error.h"
#include "vertex_attrs.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Writes mesh to path with the header comment lines comments[0 .. comment_count) (one line
 * each, no newline). Returns PRT_OK; PRT_ERR_ARG (no vertices, an index out of range, a
 * comment with a newline, an attribute of width 0), PRT_ERR_IO or PRT_ERR_NOMEM, path then
 * removed. */
prt_rc_t prt_ply_write(const char *path, const prt_attr_mesh_t *mesh,
                       const char *const *comments, size_t comment_count, prt_err_t *err);

/* Opens path as prt_ply_write would write mesh, into *w, for its attributes' values to come
 * a group of vertices at a time (vertex_attrs.h); the header is written. The same codes; on
 * failure no file is left and w needs no close. */
prt_rc_t prt_ply_open(const char *path, const prt_attr_mesh_t *mesh, const char *const *comments,
                      size_t comment_count, prt_mesh_writer_t *w, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
