/* ply_io.c: binary PLY of a mesh with custom properties (see ply_io.h). */
#include "ply_io.h"
#include "partial_file.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "ply_io.c writes the host's floats as binary_little_endian ones"
#endif

/* The header up to end_header. */
static void header_write(FILE *f, const prt_attr_mesh_t *m, const char *const *comments,
                         size_t comment_count)
{
    fprintf(f, "ply\nformat binary_little_endian 1.0\n");
    for (size_t i = 0; i < comment_count; i++) fprintf(f, "comment %s\n", comments[i]);
    fprintf(f, "element vertex %zu\n", m->vertex_count);
    static const char *const base[] = {"x", "y", "z", "nx", "ny", "nz"};
    for (int i = 0; i < 6; i++) fprintf(f, "property float %s\n", base[i]);
    for (size_t i = 0; i < m->attr_count; i++)
        for (size_t k = 0; k < m->attrs[i].width; k++)
            fprintf(f, "property float %s%zu\n", m->attrs[i].prefix, k);
    fprintf(f, "element face %zu\nproperty list uchar uint vertex_indices\nend_header\n",
            m->triangle_count);
}

/* The next n vertex records: position, normal, each attribute's floats. 0, or -1. */
static int ply_put(prt_mesh_writer_t *w, size_t n, const float *const *values)
{
    const prt_attr_mesh_t *m = &w->mesh;
    for (size_t k = 0, v = w->next; k < n; k++, v++) {
        if (fwrite(m->positions + 3 * v, 12, 1, w->f) != 1 ||
            fwrite(m->normals + 3 * v, 12, 1, w->f) != 1)
            return -1;
        for (size_t i = 0; i < m->attr_count; i++) {
            size_t width = m->attrs[i].width;
            if (fwrite(values[i] + k * width, sizeof(float), width, w->f) != width) return -1;
        }
    }
    return 0;
}

/* The face records. 0, or -1 on a write error. */
static int ply_finish(prt_mesh_writer_t *w)
{
    for (size_t t = 0; t < w->mesh.triangle_count; t++)
        if (fputc(3, w->f) == EOF || fwrite(w->mesh.triangles + 3 * t, 12, 1, w->f) != 1)
            return -1;
    return 0;
}

prt_rc_t prt_ply_open(const char *path, const prt_attr_mesh_t *mesh, const char *const *comments,
                      size_t comment_count, prt_mesh_writer_t *w, prt_err_t *err)
{
    memset(w, 0, sizeof *w);
    w->path = path;
    prt_rc_t rc = prt_attr_mesh_check_shape(mesh, err);
    if (rc) return rc;
    for (size_t i = 0; i < comment_count; i++)
        if (!comments[i] || strpbrk(comments[i], "\r\n"))
            return prt_err_set(err, PRT_ERR_ARG, "%s: PLY comment %zu is NULL or holds a line "
                               "break", path, i);
    w->mesh = *mesh;
    w->put = ply_put;
    w->finish = ply_finish;
    if (!(w->f = fopen(path, "wb"))) return prt_err_set(err, PRT_ERR_IO, "%s: cannot write", path);
    header_write(w->f, mesh, comments, comment_count);
    if (ferror(w->f)) return prt_mesh_writer_close(w, prt_err_set(err, PRT_ERR_IO, "%s: cannot "
                                                                  "write", path), err);
    return PRT_OK;
}

prt_rc_t prt_ply_write(const char *path, const prt_attr_mesh_t *mesh,
                       const char *const *comments, size_t comment_count, prt_err_t *err)
{
    prt_rc_t rc = prt_attr_mesh_check(mesh, err);
    if (rc) return rc;
    prt_mesh_writer_t w;
    if ((rc = prt_ply_open(path, mesh, comments, comment_count, &w, err))) return rc;
    const float **values = prt_attr_values(mesh);
    rc = values ? prt_mesh_writer_vertices(&w, mesh->vertex_count, values, err)
                : prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
    free(values);
    return prt_mesh_writer_close(&w, rc, err);
}
