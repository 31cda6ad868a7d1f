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

/* The vertex and face records. Returns 0, or -1 on a write error. */
static int body_write(FILE *f, const prt_attr_mesh_t *m)
{
    for (size_t v = 0; v < m->vertex_count; v++) {
        if (fwrite(m->positions + 3 * v, 12, 1, f) != 1 || fwrite(m->normals + 3 * v, 12, 1, f) != 1)
            return -1;
        for (size_t i = 0; i < m->attr_count; i++) {
            const prt_vertex_attr_t *a = &m->attrs[i];
            if (fwrite(a->values + v * a->width, sizeof(float), a->width, f) != a->width) return -1;
        }
    }
    for (size_t t = 0; t < m->triangle_count; t++)
        if (fputc(3, f) == EOF || fwrite(m->triangles + 3 * t, 12, 1, f) != 1) return -1;
    return 0;
}

prt_rc_t prt_ply_write(const char *path, const prt_attr_mesh_t *mesh,
                       const char *const *comments, size_t comment_count, prt_err_t *err)
{
    prt_rc_t rc = prt_attr_mesh_check(mesh, err);
    if (rc) return rc;
    for (size_t i = 0; i < comment_count; i++)
        if (!comments[i] || strpbrk(comments[i], "\r\n"))
            return prt_err_set(err, PRT_ERR_ARG, "%s: PLY comment %zu is NULL or holds a line "
                               "break", path, i);
    FILE *f = fopen(path, "wb");
    if (!f) return prt_err_set(err, PRT_ERR_IO, "%s: cannot write", path);
    header_write(f, mesh, comments, comment_count);
    int bad = ferror(f) || body_write(f, mesh);
    if (fclose(f) != 0 || bad) {
        prt_remove_partial(path);
        return prt_err_set(err, PRT_ERR_IO, "%s: cannot write", path);
    }
    return PRT_OK;
}
