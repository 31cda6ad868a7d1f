/* gltf_io.h: a triangle mesh with custom float vertex attributes as binary glTF 2.0 (.glb):
 * one scene, one node, one mesh of one indexed triangle primitive (POSITION, NORMAL, and each
 * attribute cut into VEC4 float accessors named prefix0, prefix1, ..., the last padded with
 * zeros), one buffer in the GLB's BIN chunk, little-endian. docs/export.md shows the layout. */
#ifndef PRT_GLTF_IO_H
#define PRT_GLTF_IO_H

#include "prt_error.h"
#include "vertex_attrs.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Writes mesh to path; extras_json (a JSON value's text, or NULL) becomes the mesh's
 * "extras", written as given. Returns PRT_OK; PRT_ERR_ARG (no vertices or triangles, an
 * index out of range, an attribute of width 0 or a custom name not starting with '_'),
 * PRT_ERR_UNSUPPORTED (over 4 GiB), PRT_ERR_IO or PRT_ERR_NOMEM, path then removed. */
prt_rc_t prt_gltf_write_glb(const char *path, const prt_attr_mesh_t *mesh,
                            const char *extras_json, prt_err_t *err);

/* Opens path as prt_gltf_write_glb would write mesh, into *w, for its attributes' values to
 * come a group of vertices at a time (vertex_attrs.h); all but the attributes is written. The
 * same codes; on failure no file is left and w needs no close. */
prt_rc_t prt_gltf_open(const char *path, const prt_attr_mesh_t *mesh, const char *extras_json,
                       prt_mesh_writer_t *w, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
