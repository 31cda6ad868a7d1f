/* vertex_order.h: an order in which to cast the vertices' rays so that consecutive vertices
 * lie close together, and each window of the mesh's own order is whole before the next one
 * starts: the vertices [w W, (w + 1) W) of window w, sorted by the Morton code of their
 * position in the mesh's bounding box. Rays of neighbouring vertices then walk the same parts
 * of the acceleration structure while they are in the processor's caches; a window bounds
 * what must wait for a stored chunk of the mesh's order to be complete. The order changes no
 * result (a vertex's row does not depend on its job: occlusion.h), only the speed.
 * docs/kernels.md (Vertex order) has the figures. */
#ifndef PRT_VERTEX_ORDER_H
#define PRT_VERTEX_ORDER_H

#include "mesh.h"
#include "prt_error.h"

#include <stdint.h>

/* Fills order (mesh->vertex_count entries) with every vertex once: window after window of
 * window vertices (the last one shorter), inside each the vertices by increasing Morton code
 * (21 bits an axis), then index. The same order on every machine. Returns PRT_OK, or
 * PRT_ERR_ARG (window 0, a mesh of more than 2^32 vertices) or PRT_ERR_NOMEM with err set. */
prt_rc_t prt_vertex_order(const prt_mesh_t *mesh, uint32_t window, uint32_t *order,
                          prt_err_t *err);

/* The 63-bit Morton code of a point's cell in a grid of 2^21 cells an axis over the box
 * [lo, hi]: x in bits 0, 3, 6..., y in 1, 4, 7..., z in 2, 5, 8.... A point outside
 * the box is clamped to it. This function can't fail. */
uint64_t prt_morton3(const float p[3], const float lo[3], const float hi[3]);

#endif
