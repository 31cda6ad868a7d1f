/* vertex_attrs.c: the check and the group-at-a-time writing the mesh writers share (see
 * vertex_attrs.h). */
#include "vertex_attrs.h"

#include "partial_file.h"

#include <stdlib.h>

static prt_rc_t check(const prt_attr_mesh_t *mesh, bool values, prt_err_t *err)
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
        if (!a->prefix || !a->prefix[0] || (values && !a->values) || a->width == 0)
            return prt_err_set(err, PRT_ERR_ARG, "mesh writer: attribute %zu has no name, no "
                               "values or width 0", i);
    }
    return PRT_OK;
}

prt_rc_t prt_attr_mesh_check(const prt_attr_mesh_t *mesh, prt_err_t *err)
{
    return check(mesh, true, err);
}

prt_rc_t prt_attr_mesh_check_shape(const prt_attr_mesh_t *mesh, prt_err_t *err)
{
    return check(mesh, false, err);
}

const float **prt_attr_values(const prt_attr_mesh_t *mesh)
{
    const float **v = malloc((mesh->attr_count ? mesh->attr_count : 1) * sizeof *v);
    for (size_t i = 0; v && i < mesh->attr_count; i++) v[i] = mesh->attrs[i].values;
    return v;
}

/* Closes w's file and, unless keep, removes it. Returns 0, or -1 when the close failed. */
static int end_file(prt_mesh_writer_t *w, bool keep)
{
    if (!w->f) return 0;
    int bad = fclose(w->f) != 0;
    w->f = NULL;
    if (bad || !keep) prt_remove_partial(w->path);
    return bad ? -1 : 0;
}

prt_rc_t prt_mesh_writer_vertices(prt_mesh_writer_t *w, size_t n, const float *const *values,
                                  prt_err_t *err)
{
    if (!w->f) return prt_err_set(err, PRT_ERR_IO, "%s: cannot write", w->path);
    if (n > w->mesh.vertex_count - w->next)
        return prt_err_set(err, PRT_ERR_ARG, "%s: %zu vertices past the %zu of the mesh", w->path,
                           n - (w->mesh.vertex_count - w->next), w->mesh.vertex_count);
    if (n && w->put(w, n, values) != 0) {
        end_file(w, false);
        return prt_err_set(err, PRT_ERR_IO, "%s: cannot write", w->path);
    }
    w->next += n;
    return PRT_OK;
}

prt_rc_t prt_mesh_writer_close(prt_mesh_writer_t *w, prt_rc_t rc, prt_err_t *err)
{
    if (!rc && !w->f) rc = prt_err_set(err, PRT_ERR_IO, "%s: cannot write", w->path);
    if (!rc && w->next != w->mesh.vertex_count)
        rc = prt_err_set(err, PRT_ERR_ARG, "%s: %zu of %zu vertices written", w->path, w->next,
                         w->mesh.vertex_count);
    if (!rc && (w->finish(w) != 0 || end_file(w, true) != 0))
        rc = prt_err_set(err, PRT_ERR_IO, "%s: cannot write", w->path);
    end_file(w, false);
    return rc;
}
