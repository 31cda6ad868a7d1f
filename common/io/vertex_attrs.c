/* vertex_attrs.c: the check the mesh writers share (see vertex_attrs.h). */
#include "vertex_attrs.h"

prt_rc_t prt_attr_mesh_check(const prt_attr_mesh_t *mesh, prt_err_t *err)
{
    if (!mesh || !mesh->positions || !mesh->normals || !mesh->triangles ||
        (mesh->attr_count && !mesh->attrs))
        return prt_err_set(err, PRT_ERR_ARG, "mesh writer: a NULL array");
    if (mesh->vertex_count == 0 || mesh->triangle_count == 0)
        return prt_err_set(err, PRT_ERR_ARG, "mesh writer: %zu vertices and %zu triangles (at "
                           "least one of each)", mesh->vertex_count, mesh->triangle_count);
    if (mesh->vertex_count > UINT32_MAX)
        return prt_err_set(err, PRT_ERR_ARG, "mesh writer: %zu vertices (at most 2^32 - 1)",
                           mesh->vertex_count);
    for (size_t t = 0; t < mesh->triangle_count; t++)
        for (int a = 0; a < 3; a++)
            if (mesh->triangles[3 * t + a] >= mesh->vertex_count)
                return prt_err_set(err, PRT_ERR_ARG, "mesh writer: triangle %zu has vertex %u "
                                   "of %zu", t, mesh->triangles[3 * t + a], mesh->vertex_count);
    for (size_t i = 0; i < mesh->attr_count; i++) {
        const prt_vertex_attr_t *a = &mesh->attrs[i];
        if (!a->prefix || !a->prefix[0] || !a->values || a->width == 0)
            return prt_err_set(err, PRT_ERR_ARG, "mesh writer: attribute %zu has no name, no "
                               "values or width 0", i);
    }
    return PRT_OK;
}
