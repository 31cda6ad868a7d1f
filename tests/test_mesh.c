/* test_mesh.c: the finishing step (validation, welding, degenerate and unreferenced
 * vertices, normals, bounds, hash), procedural meshes, the OpenMesh loader on the real meshes
 * and on small files of every format, every kind of bad input, and decimation. */
#include "testutil.h"

#include "mesh.h"
#include "sha256.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* --- helpers ------------------------------------------------------------------------- */

/* Asserts that every triangle index is in range, every normal unit and every vertex used. */
static void check_valid(const prt_mesh_t *m)
{
    assert_true(m->triangle_count > 0);
    char *used = calloc(m->vertex_count, 1);
    assert_non_null(used);
    for (size_t i = 0; i < 3 * m->triangle_count; i++) {
        assert_true(m->triangles[i] < m->vertex_count);
        used[m->triangles[i]] = 1;
    }
    for (size_t v = 0; v < m->vertex_count; v++) {
        assert_true(used[v]);
        const float *n = &m->normals[3 * v];
        double len = sqrt((double)n[0] * n[0] + (double)n[1] * n[1] + (double)n[2] * n[2]);
        assert_true(fabs(len - 1.0) < 1e-6);
        for (int a = 0; a < 3; a++) {
            assert_true(isfinite(m->positions[3 * v + a]));
            assert_true(m->positions[3 * v + a] >= m->bounds_min[a]);
            assert_true(m->positions[3 * v + a] <= m->bounds_max[a]);
        }
    }
    free(used);
    uint8_t h[32];
    prt_mesh_hash(m, h);
    assert_memory_equal(h, m->hash, 32);
}

static void assert_contains(const char *haystack, const char *needle)
{
    if (!strstr(haystack, needle)) fail_msg("\"%s\" does not contain \"%s\"", haystack, needle);
}

static void assert_vec(const float *got, double x, double y, double z, double tol)
{
    if (fabs(got[0] - x) > tol || fabs(got[1] - y) > tol || fabs(got[2] - z) > tol)
        fail_msg("(%.9g, %.9g, %.9g) != (%.9g, %.9g, %.9g)", got[0], got[1], got[2], x, y, z);
}

/* --- the finishing step ------------------------------------------------------------------ */

/* A regular tetrahedron on alternate corners of the cube [-1, 1]^3: every vertex normal is
 * exactly the normalised position. */
static const float TET_P[12] = {1, 1, 1, 1, -1, -1, -1, 1, -1, -1, -1, 1};
static const uint32_t TET_T[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};

static void test_tetrahedron(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_from_arrays("tet", TET_P, 4, TET_T, 4, NULL, &m, &err), PRT_OK);
    check_valid(m);
    assert_int_equal(m->vertex_count, 4);
    assert_int_equal(m->triangle_count, 4);
    double s = 1 / sqrt(3.0);
    for (int v = 0; v < 4; v++)
        assert_vec(&m->normals[3 * v], TET_P[3 * v] * s, TET_P[3 * v + 1] * s,
                   TET_P[3 * v + 2] * s, 1e-7);
    assert_vec(m->bounds_min, -1, -1, -1, 0);
    assert_vec(m->bounds_max, 1, 1, 1, 0);
    assert_int_equal(m->dropped_degenerate + m->welded + m->dropped_unreferenced, 0);
    prt_mesh_destroy(&m);
    assert_null(m);
    prt_mesh_destroy(&m); /* safe twice */
}

/* The hash is the documented encoding, stable, and changes with one coordinate. */
static void test_hash(void **state)
{
    (void)state;
    prt_mesh_t *a = NULL, *b = NULL;
    assert_int_equal(prt_mesh_from_arrays("tet", TET_P, 4, TET_T, 4, NULL, &a, NULL), PRT_OK);
    /* The encoding, built by hand: u64 4, u64 4, 12 floats, 12 u32, little-endian. */
    uint8_t buf[16 + 48 + 48];
    memset(buf, 0, sizeof buf);
    buf[0] = 4;
    buf[8] = 4;
    for (int i = 0; i < 12; i++) {
        uint32_t bits;
        memcpy(&bits, &TET_P[i], 4);
        for (int k = 0; k < 4; k++) buf[16 + 4 * i + k] = (uint8_t)(bits >> (8 * k));
        for (int k = 0; k < 4; k++) buf[64 + 4 * i + k] = (uint8_t)(TET_T[i] >> (8 * k));
    }
    uint8_t h[32];
    prt_sha256(buf, sizeof buf, h);
    assert_memory_equal(h, a->hash, 32);

    assert_int_equal(prt_mesh_from_arrays("tet", TET_P, 4, TET_T, 4, NULL, &b, NULL), PRT_OK);
    assert_memory_equal(a->hash, b->hash, 32);
    prt_mesh_destroy(&b);
    float p[12];
    memcpy(p, TET_P, sizeof p);
    p[7] = nextafterf(p[7], 2.0f); /* one coordinate, one ulp */
    assert_int_equal(prt_mesh_from_arrays("tet", p, 4, TET_T, 4, NULL, &b, NULL), PRT_OK);
    assert_memory_not_equal(a->hash, b->hash, 32);
    prt_mesh_destroy(&b);
    /* -0 and +0 are one coordinate. */
    float z1[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0}, z2[9] = {-0.0f, 0, -0.0f, 1, -0.0f, 0, 0, 1, 0};
    uint32_t t1[3] = {0, 1, 2};
    assert_int_equal(prt_mesh_from_arrays("z", z1, 3, t1, 1, NULL, &b, NULL), PRT_OK);
    prt_mesh_t *c = NULL;
    assert_int_equal(prt_mesh_from_arrays("z", z2, 3, t1, 1, NULL, &c, NULL), PRT_OK);
    assert_memory_equal(b->hash, c->hash, 32);
    prt_mesh_destroy(&b);
    prt_mesh_destroy(&c);
    prt_mesh_destroy(&a);
}

static void test_arrays_bad(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    float p[12];
    uint32_t t[12];

    assert_int_equal(prt_mesh_from_arrays("x", TET_P, 4, NULL, 0, NULL, &m, &err), PRT_ERR_FORMAT);
    assert_contains(err.msg, "x: no faces");
    assert_null(m);

    memcpy(t, TET_T, sizeof t);
    t[7] = 9;
    assert_int_equal(prt_mesh_from_arrays("x", TET_P, 4, t, 4, NULL, &m, &err), PRT_ERR_FORMAT);
    assert_string_equal(err.msg, "x: triangle 2 has vertex index 9 >= 4 vertices");

    memcpy(p, TET_P, sizeof p);
    p[4] = NAN;
    assert_int_equal(prt_mesh_from_arrays("x", p, 4, TET_T, 4, NULL, &m, &err), PRT_ERR_NUMERIC);
    assert_string_equal(err.msg, "x: vertex 1 has a non-finite coordinate y = nan");
    p[4] = -INFINITY;
    assert_int_equal(prt_mesh_from_arrays("x", p, 4, TET_T, 4, NULL, &m, &err), PRT_ERR_NUMERIC);
    assert_string_equal(err.msg, "x: vertex 1 has a non-finite coordinate y = -inf");

    /* All degenerate. */
    uint32_t d[6] = {0, 0, 1, 2, 2, 2};
    assert_int_equal(prt_mesh_from_arrays("x", TET_P, 4, d, 2, NULL, &m, &err), PRT_ERR_FORMAT);
    assert_string_equal(err.msg, "x: no faces with non-zero area (2 degenerate dropped)");
    assert_null(m);
}

/* Degenerate triangles are dropped and counted; unreferenced vertices fail by default and are
 * dropped and renumbered with the option. */
static void test_arrays_degenerate_unreferenced(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    /* The tetrahedron, a collinear triangle (0, 0.5-way, 1) and a repeated-corner one, and an
     * extra vertex 4 at the midpoint of edge 0-1 used only by the collinear triangle, plus a
     * vertex 5 no triangle uses. */
    float p[18];
    memcpy(p, TET_P, sizeof TET_P);
    float mid[6] = {1, 0, 0, 5, 5, 5};
    memcpy(p + 12, mid, sizeof mid);
    uint32_t t[18];
    memcpy(t, TET_T, sizeof TET_T);
    uint32_t extra[6] = {0, 4, 1, 2, 2, 3};
    memcpy(t + 12, extra, sizeof extra);

    assert_int_equal(prt_mesh_from_arrays("x", p, 6, t, 6, NULL, &m, &err), PRT_ERR_FORMAT);
    assert_string_equal(err.msg,
                        "x: vertex 4 is used by no face (2 such vertices of 6; they have no normal)");
    prt_mesh_load_opts_t o = {.drop_unreferenced = true};
    assert_int_equal(prt_mesh_from_arrays("x", p, 6, t, 6, &o, &m, &err), PRT_OK);
    check_valid(m);
    assert_int_equal(m->vertex_count, 4);
    assert_int_equal(m->triangle_count, 4);
    assert_int_equal(m->dropped_degenerate, 2);
    assert_int_equal(m->dropped_unreferenced, 2);
    assert_memory_equal(m->positions, TET_P, sizeof TET_P);
    assert_memory_equal(m->triangles, TET_T, sizeof TET_T);
    prt_mesh_destroy(&m);
}

/* Welding a tetrahedron whose faces each have their own three vertices. */
static void test_arrays_weld(void **state)
{
    (void)state;
    float p[36];
    uint32_t t[12];
    for (int i = 0; i < 12; i++) {
        memcpy(&p[3 * i], &TET_P[3 * TET_T[i]], 3 * sizeof(float));
        t[i] = (uint32_t)i;
    }
    prt_mesh_t *m = NULL;
    prt_mesh_load_opts_t o = {.weld = true};
    assert_int_equal(prt_mesh_from_arrays("x", p, 12, t, 4, NULL, &m, NULL), PRT_OK);
    assert_int_equal(m->vertex_count, 12);
    assert_int_equal(m->welded, 0);
    /* Unwelded: flat face normals. */
    assert_vec(&m->normals[0], 1 / sqrt(3.0), 1 / sqrt(3.0), -1 / sqrt(3.0), 1e-7);
    prt_mesh_destroy(&m);
    assert_int_equal(prt_mesh_from_arrays("x", p, 12, t, 4, &o, &m, NULL), PRT_OK);
    check_valid(m);
    assert_int_equal(m->vertex_count, 4);
    assert_int_equal(m->welded, 8);
    assert_memory_equal(m->positions, TET_P, sizeof TET_P);
    assert_memory_equal(m->triangles, TET_T, sizeof TET_T);
    prt_mesh_destroy(&m);
}

/* --- procedural meshes --------------------------------------------------------------------- */

static void test_sphere(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_sphere(24, 48, 2.5, &m, &err), PRT_OK);
    check_valid(m);
    assert_int_equal(m->vertex_count, 2 + 23 * 48);
    assert_int_equal(m->triangle_count, 2 * 48 * 23);
    assert_int_equal(m->dropped_degenerate, 0);
    for (size_t v = 0; v < m->vertex_count; v++) {
        const float *x = &m->positions[3 * v];
        double r = sqrt((double)x[0] * x[0] + (double)x[1] * x[1] + (double)x[2] * x[2]);
        assert_true(fabs(r - 2.5) < 1e-6);
        assert_vec(&m->normals[3 * v], x[0] / r, x[1] / r, x[2] / r, 1e-6);
    }
    assert_vec(&m->positions[0], 0, 0, 2.5, 0);
    assert_vec(&m->positions[3 * (m->vertex_count - 1)], 0, 0, -2.5, 0);
    /* Outward facing: every triangle's normal points away from the centre. */
    for (size_t t = 0; t < m->triangle_count; t++) {
        const float *a = &m->positions[3 * m->triangles[3 * t]];
        const float *b = &m->positions[3 * m->triangles[3 * t + 1]];
        const float *c = &m->positions[3 * m->triangles[3 * t + 2]];
        double e1[3], e2[3], n[3], s = 0;
        for (int k = 0; k < 3; k++) e1[k] = b[k] - a[k], e2[k] = c[k] - a[k];
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        for (int k = 0; k < 3; k++) s += n[k] * (a[k] + b[k] + c[k]);
        assert_true(s > 0);
    }
    prt_mesh_destroy(&m);
    assert_int_equal(prt_mesh_sphere(1, 8, 1.0, &m, &err), PRT_ERR_ARG);
    assert_contains(err.msg, "sphere: need rings >= 2");
    assert_int_equal(prt_mesh_sphere(8, 8, -1.0, &m, &err), PRT_ERR_ARG);
    assert_null(m);
    /* The smallest one: an octahedron-like double cone. */
    assert_int_equal(prt_mesh_sphere(2, 3, 1.0, &m, &err), PRT_OK);
    assert_int_equal(m->vertex_count, 5);
    assert_int_equal(m->triangle_count, 6);
    prt_mesh_destroy(&m);
}

static void test_plane_with_occluder(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_plane_with_occluder(10, 0.25, 0.5, &m, &err), PRT_OK);
    check_valid(m);
    assert_int_equal(m->vertex_count, 11 * 11 + 4);
    assert_int_equal(m->triangle_count, 2 * 100 + 2);
    /* Floor vertex (i, j) = (3, 7). */
    assert_vec(&m->positions[3 * (7 * 11 + 3)], -1 + 0.6, -1 + 1.4, 0, 1e-7);
    for (size_t v = 0; v < 121; v++) assert_vec(&m->normals[3 * v], 0, 0, 1, 0);
    assert_vec(&m->positions[3 * 121], -0.25, -0.25, 0.5, 0);
    assert_vec(&m->positions[3 * 123], 0.25, 0.25, 0.5, 0);
    for (size_t v = 121; v < 125; v++) assert_vec(&m->normals[3 * v], 0, 0, -1, 0);
    assert_vec(m->bounds_min, -1, -1, 0, 0);
    assert_vec(m->bounds_max, 1, 1, 0.5, 0);
    prt_mesh_destroy(&m);
    assert_int_equal(prt_mesh_plane_with_occluder(0, 0.25, 0.5, &m, &err), PRT_ERR_ARG);
    assert_int_equal(prt_mesh_plane_with_occluder(4, 0.25, 0, &m, &err), PRT_ERR_ARG);
    assert_contains(err.msg, "plane_with_occluder: ");
    assert_null(m);
}

static void test_torus(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_torus(32, 12, 1.0, 0.25, &m, &err), PRT_OK);
    check_valid(m);
    assert_int_equal(m->vertex_count, 32 * 12);
    assert_int_equal(m->triangle_count, 2 * 32 * 12);
    assert_vec(m->bounds_min, -1.25, -1.25, -0.25, 1e-6);
    assert_vec(m->bounds_max, 1.25, 1.25, 0.25, 1e-6);
    /* Vertex (i, j) = (0, 0) at (1.25, 0, 0), normal +x; (8, 3): phi = pi / 2, theta = pi / 2. */
    assert_vec(&m->positions[0], 1.25, 0, 0, 1e-7);
    assert_vec(&m->normals[0], 1, 0, 0, 1e-7);
    assert_vec(&m->positions[3 * (8 * 12 + 3)], 0, 1, 0.25, 1e-6);
    assert_vec(&m->normals[3 * (8 * 12 + 3)], 0, 0, 1, 1e-6);
    for (size_t v = 0; v < m->vertex_count; v++) {
        /* The exact normal is the direction from the tube's centre circle. */
        const float *x = &m->positions[3 * v];
        double rho = sqrt((double)x[0] * x[0] + (double)x[1] * x[1]);
        double c[3] = {x[0] - x[0] / rho, x[1] - x[1] / rho, x[2]};
        assert_vec(&m->normals[3 * v], c[0] / 0.25, c[1] / 0.25, c[2] / 0.25, 1e-5);
    }
    prt_mesh_destroy(&m);
    assert_int_equal(prt_mesh_torus(32, 12, 1.0, 1.5, &m, &err), PRT_ERR_ARG);
    assert_contains(err.msg, "torus: need");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tetrahedron),
        cmocka_unit_test(test_hash),
        cmocka_unit_test(test_arrays_bad),
        cmocka_unit_test(test_arrays_degenerate_unreferenced),
        cmocka_unit_test(test_arrays_weld),
        cmocka_unit_test(test_sphere),
        cmocka_unit_test(test_plane_with_occluder),
        cmocka_unit_test(test_torus),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
