/* gltf_io.c: binary glTF 2.0 of a mesh with custom attributes (see gltf_io.h). */
#include "gltf_io.h"
#include "partial_file.h"

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "gltf_io.c writes the host's floats as glTF's little-endian ones"
#endif

#define GLB_MAGIC 0x46546C67u /* "glTF" */
#define GLB_JSON 0x4E4F534Au  /* "JSON" */
#define GLB_BIN 0x004E4942u   /* "BIN\0" */

/* VEC4 slices of an attribute of width w. */
static size_t slices(size_t w) { return (w + 3) / 4; }

/* One bufferView of len bytes at offset, and its target. */
static void json_view(FILE *f, size_t *offset, size_t len, unsigned target, int *first)
{
    fprintf(f, "%s{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":%zu,\"target\":%u}",
            *first ? "" : ",", *offset, len, target);
    *offset += len;
    *first = 0;
}

/* The POSITION accessor's bounds, as the exact float values. */
static void json_bounds(FILE *f, const prt_attr_mesh_t *m)
{
    float lo[3], hi[3];
    for (int c = 0; c < 3; c++) lo[c] = hi[c] = m->positions[c];
    for (size_t v = 1; v < m->vertex_count; v++)
        for (int c = 0; c < 3; c++) {
            float x = m->positions[3 * v + (size_t)c];
            lo[c] = x < lo[c] ? x : lo[c];
            hi[c] = x > hi[c] ? x : hi[c];
        }
    fprintf(f, ",\"min\":[%.17g,%.17g,%.17g],\"max\":[%.17g,%.17g,%.17g]", (double)lo[0],
            (double)lo[1], (double)lo[2], (double)hi[0], (double)hi[1], (double)hi[2]);
}

/* The JSON chunk's text: asset, scene, node, mesh (its attributes and extras), accessors
 * (indices, POSITION, NORMAL, then each attribute's slices), bufferViews in the same order,
 * and the one buffer of bin_len bytes. */
static void json_write(FILE *f, const prt_attr_mesh_t *m, const char *extras, size_t bin_len)
{
    size_t V = m->vertex_count, acc = 3;
    fprintf(f, "{\"asset\":{\"version\":\"2.0\",\"generator\":\"prtfarm %s\"},"
            "\"scene\":0,\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
            "\"meshes\":[{\"primitives\":[{\"mode\":4,\"indices\":0,\"attributes\":{"
            "\"POSITION\":1,\"NORMAL\":2", PRT_VERSION);
    for (size_t i = 0; i < m->attr_count; i++)
        for (size_t s = 0; s < slices(m->attrs[i].width); s++)
            fprintf(f, ",\"%s%zu\":%zu", m->attrs[i].prefix, s, acc++);
    fprintf(f, "}}]%s%s}],\"accessors\":[", extras ? ",\"extras\":" : "", extras ? extras : "");
    fprintf(f, "{\"bufferView\":0,\"componentType\":5125,\"count\":%zu,\"type\":\"SCALAR\"}",
            3 * m->triangle_count);
    fprintf(f, ",{\"bufferView\":1,\"componentType\":5126,\"count\":%zu,\"type\":\"VEC3\"", V);
    json_bounds(f, m);
    fprintf(f, "},{\"bufferView\":2,\"componentType\":5126,\"count\":%zu,\"type\":\"VEC3\"}", V);
    for (size_t a = 3; a < acc; a++)
        fprintf(f, ",{\"bufferView\":%zu,\"componentType\":5126,\"count\":%zu,\"type\":\"VEC4\"}",
                a, V);
    fprintf(f, "],\"bufferViews\":[");
    size_t offset = 0;
    int first = 1;
    json_view(f, &offset, 12 * m->triangle_count, 34963, &first);
    json_view(f, &offset, 12 * V, 34962, &first);
    json_view(f, &offset, 12 * V, 34962, &first);
    for (size_t a = 3; a < acc; a++) json_view(f, &offset, 16 * V, 34962, &first);
    fprintf(f, "],\"buffers\":[{\"byteLength\":%zu}]}", bin_len);
}

/* The next n vertices of each attribute slice, four floats a vertex (zeros past the
 * attribute's width), each at its place in the BIN chunk. 0, or -1 on a write error. */
static int glb_put(prt_mesh_writer_t *w, size_t n, const float *const *values)
{
    const prt_attr_mesh_t *m = &w->mesh;
    long slice = 0;
    for (size_t i = 0; i < m->attr_count; i++) {
        const prt_vertex_attr_t *a = &m->attrs[i];
        for (size_t s = 0; s < slices(a->width); s++, slice++) {
            long at = w->attr_offset + (slice * (long)m->vertex_count + (long)w->next) * 16;
            if (fseek(w->f, at, SEEK_SET) != 0) return -1;
            for (size_t v = 0; v < n; v++) {
                float q[4] = {0, 0, 0, 0};
                for (size_t k = 4 * s; k < 4 * s + 4 && k < a->width; k++)
                    q[k - 4 * s] = values[i][v * a->width + k];
                if (fwrite(q, sizeof q, 1, w->f) != 1) return -1;
            }
        }
    }
    return 0;
}

static int glb_finish(prt_mesh_writer_t *w)
{
    (void)w; /* every byte is in place */
    return 0;
}

/* A GLB chunk header (length, type), little-endian. */
static int chunk_header(FILE *f, uint32_t len, uint32_t type)
{
    uint32_t h[2] = {len, type};
    return fwrite(h, sizeof h, 1, f) == 1 ? 0 : -1;
}

prt_rc_t prt_gltf_open(const char *path, const prt_attr_mesh_t *mesh, const char *extras_json,
                       prt_mesh_writer_t *w, prt_err_t *err)
{
    memset(w, 0, sizeof *w);
    w->path = path;
    prt_rc_t rc = prt_attr_mesh_check_shape(mesh, err);
    if (rc) return rc;
    for (size_t i = 0; i < mesh->attr_count; i++)
        if (mesh->attrs[i].prefix[0] != '_')
            return prt_err_set(err, PRT_ERR_ARG, "%s: glTF custom attribute '%s' must start "
                               "with '_'", path, mesh->attrs[i].prefix);
    size_t V = mesh->vertex_count, bin = 12 * mesh->triangle_count + 24 * V;
    for (size_t i = 0; i < mesh->attr_count; i++) bin += 16 * V * slices(mesh->attrs[i].width);
    char *json = NULL;
    size_t json_len = 0;
    FILE *mem = open_memstream(&json, &json_len);
    if (!mem) return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
    json_write(mem, mesh, extras_json, bin);
    if (fclose(mem) != 0 || !json) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for the JSON chunk", path);
        goto done;
    }
    size_t json_pad = (4 - json_len % 4) % 4, total = 12 + 8 + json_len + json_pad + 8 + bin;
    if (total > UINT32_MAX || total > LONG_MAX) {
        rc = prt_err_set(err, PRT_ERR_UNSUPPORTED, "%s: %zu bytes, over the 4 GiB of a .glb",
                         path, total);
        goto done;
    }
    w->mesh = *mesh;
    w->put = glb_put;
    w->finish = glb_finish;
    w->attr_offset = (long)(total - (bin - 12 * mesh->triangle_count - 24 * V));
    uint32_t head[3] = {GLB_MAGIC, 2, (uint32_t)total};
    if (!(w->f = fopen(path, "wb"))) {
        rc = prt_err_set(err, PRT_ERR_IO, "%s: cannot write", path);
        goto done;
    }
    if (fwrite(head, sizeof head, 1, w->f) != 1 ||
        chunk_header(w->f, (uint32_t)(json_len + json_pad), GLB_JSON) ||
        fwrite(json, 1, json_len, w->f) != json_len ||
        fwrite("   ", 1, json_pad, w->f) != json_pad || chunk_header(w->f, (uint32_t)bin, GLB_BIN) ||
        fwrite(mesh->triangles, 12, mesh->triangle_count, w->f) != mesh->triangle_count ||
        fwrite(mesh->positions, 12, V, w->f) != V || fwrite(mesh->normals, 12, V, w->f) != V)
        rc = prt_mesh_writer_close(w, prt_err_set(err, PRT_ERR_IO, "%s: cannot write", path), err);
done:
    free(json);
    return rc;
}

prt_rc_t prt_gltf_write_glb(const char *path, const prt_attr_mesh_t *mesh,
                            const char *extras_json, prt_err_t *err)
{
    prt_rc_t rc = prt_attr_mesh_check(mesh, err);
    if (rc) return rc;
    prt_mesh_writer_t w;
    if ((rc = prt_gltf_open(path, mesh, extras_json, &w, err))) return rc;
    const float **values = prt_attr_values(mesh);
    rc = values ? prt_mesh_writer_vertices(&w, mesh->vertex_count, values, err)
                : prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
    free(values);
    return prt_mesh_writer_close(&w, rc, err);
}
