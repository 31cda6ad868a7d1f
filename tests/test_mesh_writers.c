/* test_mesh_writers.c: the export's file writers byte by byte on a literal mesh: the GLB
 * header, chunk lengths and alignment, the BIN chunk's layout (indices, positions, normals,
 * each attribute's VEC4 slices padded with zeros); the PLY header text and records; the .npy
 * header; bad input (an index out of range, a glTF name without '_', a comment with a line
 * break, an unwritable path) refused with no file left. tests/test_export.sh reads real
 * exports with outside readers. */
#include "testutil.h"

#include "gltf_io.h"
#include "npy_io.h"
#include "ply_io.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const float POS[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
static const float NRM[9] = {0, 0, 1, 0, 0, 1, 0, 0, 1};
static const uint32_t TRI[3] = {0, 1, 2};
static const float ATTR[15] = {1, 2, 3, 4, 5, 11, 12, 13, 14, 15, 21, 22, 23, 24, 25};

static unsigned char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    *len = (size_t)ftell(f);
    rewind(f);
    unsigned char *b = malloc(*len + 1);
    assert_non_null(b);
    assert_int_equal(fread(b, 1, *len, f), *len);
    b[*len] = 0;
    fclose(f);
    return b;
}

static uint32_t u32(const unsigned char *p)
{
    uint32_t v;
    memcpy(&v, p, 4);
    return v;
}

static void test_glb_layout(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir(), *path = tu_path(dir, "m.glb");
    prt_vertex_attr_t attr = {"_PRT_X", ATTR, 5};
    prt_attr_mesh_t m = {3, 1, POS, NRM, TRI, &attr, 1};
    prt_err_t err = {0};
    assert_int_equal(prt_gltf_write_glb(path, &m, "{\"k\":1}", &err), PRT_OK);
    size_t len;
    unsigned char *b = slurp(path, &len);
    assert_int_equal(u32(b), 0x46546C67u);
    assert_int_equal(u32(b + 4), 2);
    assert_int_equal(u32(b + 8), len);
    uint32_t jl = u32(b + 12);
    assert_int_equal(jl % 4, 0);
    assert_int_equal(u32(b + 16), 0x4E4F534Au);
    char *json = strndup((const char *)b + 20, jl);
    assert_non_null(strstr(json, "\"_PRT_X0\":3,\"_PRT_X1\":4}"));
    assert_non_null(strstr(json, "\"extras\":{\"k\":1}"));
    assert_non_null(strstr(json, "\"min\":[0,0,0],\"max\":[1,1,0]"));
    const unsigned char *bin = b + 20 + jl;
    size_t bl = 12 + 36 + 36 + 2 * 48;
    assert_int_equal(u32(bin), bl);
    assert_int_equal(u32(bin + 4), 0x004E4942u);
    assert_int_equal(20 + jl + 8 + bl, len);
    const unsigned char *d = bin + 8;
    assert_memory_equal(d, TRI, 12);
    assert_memory_equal(d + 12, POS, 36);
    assert_memory_equal(d + 48, NRM, 36);
    float s0[12], s1[12];
    memcpy(s0, d + 84, sizeof s0);
    memcpy(s1, d + 132, sizeof s1);
    const float w0[12] = {1, 2, 3, 4, 11, 12, 13, 14, 21, 22, 23, 24};
    const float w1[12] = {5, 0, 0, 0, 15, 0, 0, 0, 25, 0, 0, 0};
    assert_memory_equal(s0, w0, sizeof w0);
    assert_memory_equal(s1, w1, sizeof w1);
    free(json);
    free(b);
    tu_rmtree(dir);
}

static void test_ply_layout(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir(), *path = tu_path(dir, "m.ply");
    prt_vertex_attr_t attr = {"q", ATTR, 5};
    prt_attr_mesh_t m = {3, 1, POS, NRM, TRI, &attr, 1};
    const char *comments[1] = {"hello"};
    prt_err_t err = {0};
    assert_int_equal(prt_ply_write(path, &m, comments, 1, &err), PRT_OK);
    size_t len;
    unsigned char *b = slurp(path, &len);
    const char *head = "ply\nformat binary_little_endian 1.0\ncomment hello\nelement vertex 3\n"
                       "property float x\nproperty float y\nproperty float z\n"
                       "property float nx\nproperty float ny\nproperty float nz\n"
                       "property float q0\nproperty float q1\nproperty float q2\n"
                       "property float q3\nproperty float q4\nelement face 1\n"
                       "property list uchar uint vertex_indices\nend_header\n";
    size_t hl = strlen(head);
    assert_true(len == hl + 3 * 11 * 4 + 13);
    assert_memory_equal(b, head, hl);
    float v1[11];
    memcpy(v1, b + hl + 44, sizeof v1);
    const float w1[11] = {1, 0, 0, 0, 0, 1, 11, 12, 13, 14, 15};
    assert_memory_equal(v1, w1, sizeof w1);
    assert_int_equal(b[hl + 132], 3);
    assert_memory_equal(b + hl + 133, TRI, 12);
    free(b);
    tu_rmtree(dir);
}

static void test_npy_header(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir(), *path = tu_path(dir, "a.npy");
    prt_err_t err = {0};
    const float a[6] = {1, 2, 3, 4, 5, 6};
    assert_int_equal(prt_npy_write_f32(path, a, 2, 3, &err), PRT_OK);
    size_t len;
    unsigned char *b = slurp(path, &len);
    size_t hl = (size_t)b[8] | (size_t)b[9] << 8;
    assert_int_equal((10 + hl) % 64, 0);
    assert_int_equal(len, 10 + hl + sizeof a);
    assert_non_null(strstr((const char *)b + 10, "'shape': (2, 3)"));
    assert_memory_equal(b + 10 + hl, a, sizeof a);
    free(b);
    tu_rmtree(dir);
}

/* Both formats written a vertex at a time (then two, then the rest) are the bytes of the
 * whole write; a vertex too many is refused, and a writer closed short leaves no file. */
static void test_writer_groups(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    prt_vertex_attr_t attrs[2] = {{"_PRT_X", ATTR, 5}, {"_PRT_Y", ATTR, 2}};
    prt_attr_mesh_t m = {3, 1, POS, NRM, TRI, attrs, 2};
    const char *comments[1] = {"groups"};
    for (int glb = 0; glb < 2; glb++) {
        const char *whole = tu_path(dir, glb ? "whole.glb" : "whole.ply");
        const char *parts = tu_path(dir, glb ? "parts.glb" : "parts.ply");
        prt_err_t err = {0};
        assert_int_equal(glb ? prt_gltf_write_glb(whole, &m, NULL, &err)
                             : prt_ply_write(whole, &m, comments, 1, &err), PRT_OK);
        prt_mesh_writer_t w;
        assert_int_equal(glb ? prt_gltf_open(parts, &m, NULL, &w, &err)
                             : prt_ply_open(parts, &m, comments, 1, &w, &err), PRT_OK);
        const float *first[2] = {ATTR, ATTR}, *rest[2] = {ATTR + 5, ATTR + 2};
        assert_int_equal(prt_mesh_writer_vertices(&w, 1, first, &err), PRT_OK);
        assert_int_equal(prt_mesh_writer_vertices(&w, 0, rest, &err), PRT_OK);
        assert_int_equal(prt_mesh_writer_vertices(&w, 2, rest, &err), PRT_OK);
        assert_int_equal(prt_mesh_writer_vertices(&w, 1, rest, &err), PRT_ERR_ARG);
        assert_int_equal(prt_mesh_writer_close(&w, PRT_OK, &err), PRT_OK);
        size_t a_len, b_len;
        unsigned char *a = slurp(whole, &a_len), *b = slurp(parts, &b_len);
        assert_int_equal(a_len, b_len);
        assert_memory_equal(a, b, a_len);
        free(a);
        free(b);
        assert_int_equal(glb ? prt_gltf_open(parts, &m, NULL, &w, &err)
                             : prt_ply_open(parts, &m, comments, 1, &w, &err), PRT_OK);
        assert_int_equal(prt_mesh_writer_vertices(&w, 2, first, &err), PRT_OK);
        assert_int_equal(prt_mesh_writer_close(&w, PRT_OK, &err), PRT_ERR_ARG);
        assert_non_null(strstr(err.msg, "2 of 3 vertices written"));
        assert_int_equal(access(parts, F_OK), -1);
        assert_int_equal(prt_mesh_writer_close(&w, PRT_OK, &err), PRT_ERR_IO); /* closed */
    }
}

static void test_bad_input(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir(), *glb = tu_path(dir, "b.glb"), *ply = tu_path(dir, "b.ply");
    prt_err_t err = {0};
    const uint32_t bad_tri[3] = {0, 1, 3};
    prt_vertex_attr_t attr = {"_T", ATTR, 5}, plain = {"T", ATTR, 5}, empty = {"_T", ATTR, 0};
    prt_attr_mesh_t m = {3, 1, POS, NRM, bad_tri, &attr, 1};
    assert_int_equal(prt_gltf_write_glb(glb, &m, NULL, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "triangle 0 has vertex 3 of 3"));
    assert_int_equal(prt_ply_write(ply, &m, NULL, 0, &err), PRT_ERR_ARG);
    m.triangles = TRI;
    m.attrs = &plain;
    assert_int_equal(prt_gltf_write_glb(glb, &m, NULL, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "must start with '_'"));
    m.attrs = &empty;
    assert_int_equal(prt_gltf_write_glb(glb, &m, NULL, &err), PRT_ERR_ARG);
    m.attrs = &attr;
    const char *nl[1] = {"two\nlines"};
    assert_int_equal(prt_ply_write(ply, &m, nl, 1, &err), PRT_ERR_ARG);
    m.triangle_count = 0;
    assert_int_equal(prt_ply_write(ply, &m, NULL, 0, &err), PRT_ERR_ARG);
    m.triangle_count = 1;
    assert_int_equal(access(glb, F_OK), -1);
    assert_int_equal(access(ply, F_OK), -1);
    const char *nodir = tu_path(dir, "no/such/x.glb");
    assert_int_equal(prt_gltf_write_glb(nodir, &m, NULL, &err), PRT_ERR_IO);
    assert_non_null(strstr(err.msg, "cannot write"));
    assert_int_equal(prt_ply_write(tu_path(dir, "no/such/x.ply"), &m, NULL, 0, &err), PRT_ERR_IO);
    assert_int_equal(prt_npy_write_f32(tu_path(dir, "no/such/x.npy"), ATTR, 1, 1, &err),
                     PRT_ERR_IO);
    tu_rmtree(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_glb_layout),
        cmocka_unit_test(test_ply_layout),
        cmocka_unit_test(test_npy_header),
        cmocka_unit_test(test_writer_groups),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
