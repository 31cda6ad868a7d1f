/* test_mesh.c: the finishing step (validation, welding, degenerate and unreferenced
 * vertices, normals, bounds, hash; adopting given normals), procedural meshes, the OpenMesh
 * loader on the real meshes and on small files of every format, every kind of bad input, and
 * decimation. */
#include "testutil.h"

#include "camera.h"
#include "mesh_impl.h"
#include "sha256.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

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

/* prt_mesh_adopt_with_normals on malloc'd copies of p (nv vertices), normals n (NULL for
 * none) and t (nt triangles). */
static prt_rc_t adopt_normals(const float *p, const float *n, size_t nv, const uint32_t *t,
                              size_t nt, prt_mesh_t **m, prt_err_t *err)
{
    float *pc = malloc(12 * nv), *nc = n ? malloc(12 * nv) : NULL;
    uint32_t *tc = malloc(12 * nt);
    assert_true(pc && tc && (nc || !n));
    memcpy(pc, p, 12 * nv);
    if (n) memcpy(nc, n, 12 * nv);
    memcpy(tc, t, 12 * nt);
    return prt_mesh_adopt_with_normals("x", pc, nc, nv, tc, nt, m, err);
}

/* Given normals are kept bit for bit, bounds and hash are the finishing step's, and what that
 * step would drop or renumber is refused (the arrays freed all the same). */
static void test_adopt_with_normals(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL, *ref = NULL;
    prt_err_t err = {0};
    float n[18], p[18];
    for (int i = 0; i < 18; i++) n[i] = i % 3 == 2 ? 1.0f : 0.0f; /* all +z, not the tet's */
    assert_int_equal(prt_mesh_from_arrays("x", TET_P, 4, TET_T, 4, NULL, &ref, NULL), PRT_OK);
    assert_int_equal(adopt_normals(TET_P, n, 4, TET_T, 4, &m, &err), PRT_OK);
    assert_memory_equal(m->normals, n, 12 * 4);
    assert_memory_equal(m->positions, TET_P, sizeof TET_P);
    assert_memory_equal(m->triangles, TET_T, sizeof TET_T);
    assert_memory_equal(m->hash, ref->hash, 32);
    assert_memory_equal(m->bounds_min, ref->bounds_min, sizeof m->bounds_min);
    assert_memory_equal(m->bounds_max, ref->bounds_max, sizeof m->bounds_max);
    assert_int_equal(m->dropped_degenerate + m->welded + m->dropped_unreferenced +
                         m->fallback_normals, 0);
    prt_mesh_destroy(&m);
    prt_mesh_destroy(&ref);

    uint32_t t[15];
    memcpy(t, TET_T, sizeof TET_T);
    t[7] = 9;
    assert_int_equal(adopt_normals(TET_P, n, 4, t, 4, &m, &err), PRT_ERR_FORMAT);
    assert_string_equal(err.msg, "x: triangle 2 has vertex index 9 >= 4 vertices");
    memcpy(t, TET_T, sizeof TET_T);
    uint32_t repeated[3] = {2, 2, 3};
    memcpy(t + 12, repeated, sizeof repeated);
    assert_int_equal(adopt_normals(TET_P, n, 4, t, 5, &m, &err), PRT_ERR_FORMAT);
    assert_string_equal(err.msg, "x: triangle 4 has zero area (a mesh with given normals keeps "
                                 "every triangle)");
    memcpy(p, TET_P, sizeof TET_P);
    p[12] = p[13] = p[14] = 5;
    assert_int_equal(adopt_normals(p, n, 5, TET_T, 4, &m, &err), PRT_ERR_FORMAT);
    assert_string_equal(err.msg, "x: vertex 4 is used by no face (a mesh with given normals "
                                 "keeps every vertex)");
    memcpy(p, TET_P, sizeof TET_P); /* a received scene beyond the ray casters' range */
    p[5] = -2e18f;
    assert_int_equal(adopt_normals(p, n, 4, TET_T, 4, &m, &err), PRT_ERR_NUMERIC);
    assert_string_equal(err.msg, "x: vertex 1 has coordinate z = -2e+18, beyond the limit "
                                 "|z| <= 1e+15");
    assert_int_equal(adopt_normals(TET_P, NULL, 4, TET_T, 4, &m, &err), PRT_ERR_ARG);
    assert_string_equal(err.msg, "x: no normals given");
    assert_null(m);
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

/* --- the loader: real meshes ---------------------------------------------------------------- */

/* Loads a data/ mesh; skips nothing: the data is part of the checkout. */
static prt_mesh_t *load_data(const char *name, const prt_mesh_load_opts_t *o)
{
    const char *path = tu_data_path(name);
    assert_non_null(path);
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    prt_rc_t rc = prt_mesh_load(path, o, &m, &err);
    if (rc) fail_msg("%s: %s", name, err.msg);
    check_valid(m);
    return m;
}

static void expect_hash(const prt_mesh_t *m, const char *hex)
{
    char got[65];
    prt_sha256_hex(m->hash, got);
    assert_string_equal(got, hex);
}

static void test_real_meshes(void **state)
{
    (void)state;
    /* Counts as the OFF headers give them: no face of these files is degenerate. */
    prt_mesh_t *m = load_data("bunny00.off", NULL);
    assert_int_equal(m->vertex_count, 37706);
    assert_int_equal(m->triangle_count + m->dropped_degenerate, 75408);
    assert_int_equal(m->dropped_degenerate, 0);
    /* The digest of the documented encoding (checked independently with Python's hashlib). */
    expect_hash(m, "68e85945b34c496026a2ca1819263e761cb19d70c22e8a6a0fb587b149197e42");
    assert_vec(m->bounds_min, -0.498959005, -0.493434012, -0.386489987, 1e-9);
    assert_vec(m->bounds_max, 0.499220014, 0.493766993, 0.386085987, 1e-9);

    /* The same arrays give the same hash; one coordinate one ulp away, another. */
    prt_mesh_t *c = NULL;
    assert_int_equal(prt_mesh_from_arrays("copy", m->positions, m->vertex_count, m->triangles,
                                          m->triangle_count, NULL, &c, NULL),
                     PRT_OK);
    assert_memory_equal(c->hash, m->hash, 32);
    prt_mesh_destroy(&c);
    float *p = malloc(3 * m->vertex_count * sizeof *p);
    assert_non_null(p);
    memcpy(p, m->positions, 3 * m->vertex_count * sizeof *p);
    p[3 * 20000 + 1] = nextafterf(p[3 * 20000 + 1], 1.0f);
    assert_int_equal(prt_mesh_from_arrays("copy", p, m->vertex_count, m->triangles,
                                          m->triangle_count, NULL, &c, NULL),
                     PRT_OK);
    assert_memory_not_equal(c->hash, m->hash, 32);
    prt_mesh_destroy(&c);
    free(p);
    /* Loading twice gives the same bytes. */
    c = load_data("bunny00.off", NULL);
    assert_memory_equal(c->hash, m->hash, 32);
    assert_memory_equal(c->normals, m->normals, 3 * m->vertex_count * sizeof(float));
    prt_mesh_destroy(&c);
    /* Welding finds nothing to merge in the bunny. */
    prt_mesh_load_opts_t o = {.weld = true};
    c = load_data("bunny00.off", &o);
    assert_int_equal(c->welded, 0);
    assert_memory_equal(c->hash, m->hash, 32);
    prt_mesh_destroy(&c);
    prt_mesh_destroy(&m);

    m = load_data("armadillo.off", NULL);
    assert_int_equal(m->vertex_count, 26002);
    assert_int_equal(m->triangle_count + m->dropped_degenerate, 52000);
    expect_hash(m, "c40a2c63a7825ec06c0be078fd5d970a865658893763c84737dd8b4d6001d2b5");
    prt_mesh_destroy(&m);

    m = load_data("ChineseDragon-10kv.off", NULL);
    assert_int_equal(m->vertex_count, 10000);
    assert_int_equal(m->triangle_count + m->dropped_degenerate, 19994);
    expect_hash(m, "08e9b4fed47a3675825fb03920868c1012260923a7568a9029739828e9a89c03");
    prt_mesh_destroy(&m);
}

static void test_decimate(void **state)
{
    (void)state;
    prt_mesh_t *m = load_data("bunny00.off", NULL), *d = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_decimate(m, 5000, &d, &err), PRT_OK);
    check_valid(d);
    assert_true(d->vertex_count >= 4750 && d->vertex_count <= 5250);
    /* A closed-ish surface keeps about twice as many triangles as vertices. */
    assert_true(d->triangle_count > 9000 && d->triangle_count < 10500);
    for (int a = 0; a < 3; a++) {
        assert_true(d->bounds_min[a] >= m->bounds_min[a] - 0.01f);
        assert_true(d->bounds_max[a] <= m->bounds_max[a] + 0.01f);
        assert_true(d->bounds_max[a] - d->bounds_min[a] > 0.95f * (m->bounds_max[a] - m->bounds_min[a]));
    }
    assert_int_equal(m->vertex_count, 37706); /* the input is untouched */
    /* Deterministic. */
    prt_mesh_t *d2 = NULL;
    assert_int_equal(prt_mesh_decimate(m, 5000, &d2, &err), PRT_OK);
    assert_memory_equal(d->hash, d2->hash, 32);
    prt_mesh_destroy(&d2);
    prt_mesh_destroy(&d);
    /* A target above the vertex count is a copy; a tiny target is refused. */
    assert_int_equal(prt_mesh_decimate(m, 100000, &d, &err), PRT_OK);
    assert_memory_equal(d->hash, m->hash, 32);
    prt_mesh_destroy(&d);
    assert_int_equal(prt_mesh_decimate(m, 3, &d, &err), PRT_ERR_ARG);
    assert_null(d);
    prt_mesh_destroy(&m);
}

/* --- the loader: small files of every format ------------------------------------------------- */

/* The unit cube [0, 1]^3, vertex x + 2y + 4z, as six outward quads. Vertex 0 is the first
 * corner of each of its three quads and vertex 7 the third of each of its, so with the fan
 * triangulation each gets both triangles of every face it touches: their area-weighted
 * normals are exactly -(1, 1, 1) / sqrt 3 and (1, 1, 1) / sqrt 3. */
static const float CUBE_P[24] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0,
                                 0, 0, 1, 1, 0, 1, 0, 1, 1, 1, 1, 1};
static const int CUBE_Q[6][4] = {{0, 2, 3, 1}, {0, 1, 5, 4}, {0, 4, 6, 2},
                                 {4, 5, 7, 6}, {2, 6, 7, 3}, {1, 3, 7, 5}};

static char tmp_dir[256];

static const char *tmp_path(const char *name)
{
    static char buf[512];
    snprintf(buf, sizeof buf, "%s/%s", tmp_dir, name);
    return buf;
}

static int setup_tmp(void **state)
{
    (void)state;
    snprintf(tmp_dir, sizeof tmp_dir, "%s", tu_tmpdir());
    return 0;
}

static int teardown_tmp(void **state)
{
    (void)state;
    return tu_rmtree(tmp_dir) == 0 ? 0 : -1;
}

/* Appends printf-formatted text to a growing buffer. */
typedef struct text {
    char buf[8192]; /* contents */
    size_t len;     /* bytes used */
} text_t;

static void add(text_t *t, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(t->buf + t->len, sizeof t->buf - t->len, fmt, ap);
    va_end(ap);
    assert_true(n >= 0 && (size_t)n < sizeof t->buf - t->len);
    t->len += (size_t)n;
}

static void add_bytes(text_t *t, const void *p, size_t n)
{
    assert_true(n <= sizeof t->buf - t->len);
    memcpy(t->buf + t->len, p, n);
    t->len += n;
}

static const char *write_text(const char *name, const text_t *t)
{
    const char *path = tmp_path(name);
    tu_write_file(path, t->buf, t->len);
    return path;
}

static const char *write_str(const char *name, const char *s)
{
    const char *path = tmp_path(name);
    tu_write_file(path, s, strlen(s));
    return path;
}

static void cube_off(text_t *t, int extra_vertices, const char *extra_faces, int n_extra)
{
    add(t, "OFF\n%d %d 0\n", 8 + extra_vertices, 6 + n_extra);
    for (int v = 0; v < 8; v++)
        add(t, "%g %g %g\n", CUBE_P[3 * v], CUBE_P[3 * v + 1], CUBE_P[3 * v + 2]);
    for (int v = 0; v < extra_vertices; v++) add(t, "0.5 0.5 %d\n", 2 + v);
    for (int f = 0; f < 6; f++)
        add(t, "4 %d %d %d %d\n", CUBE_Q[f][0], CUBE_Q[f][1], CUBE_Q[f][2], CUBE_Q[f][3]);
    add(t, "%s", extra_faces);
}

static void ply_header(text_t *t, const char *format, int nv, int nf)
{
    add(t, "ply\nformat %s 1.0\ncomment a unit cube\nelement vertex %d\nproperty float x\n"
           "property float y\nproperty float z\nelement face %d\n"
           "property list uchar int vertex_indices\nend_header\n",
        format, nv, nf);
}

static void put32(text_t *t, uint32_t v, int big)
{
    uint8_t b[4];
    for (int i = 0; i < 4; i++) b[big ? 3 - i : i] = (uint8_t)(v >> (8 * i));
    add_bytes(t, b, 4);
}

static void putf(text_t *t, float f, int big)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    put32(t, u, big);
}

static void cube_ply_binary(text_t *t, int big)
{
    ply_header(t, big ? "binary_big_endian" : "binary_little_endian", 8, 6);
    for (int i = 0; i < 24; i++) putf(t, CUBE_P[i], big);
    for (int f = 0; f < 6; f++) {
        uint8_t four = 4;
        add_bytes(t, &four, 1);
        for (int k = 0; k < 4; k++) put32(t, (uint32_t)CUBE_Q[f][k], big);
    }
}

/* The cube's twelve triangles, fan-split as the loader splits the quads. */
static void cube_triangles(int tris[12][3])
{
    for (int f = 0; f < 6; f++) {
        const int *q = CUBE_Q[f];
        int a[3] = {q[0], q[1], q[2]}, b[3] = {q[0], q[2], q[3]};
        memcpy(tris[2 * f], a, sizeof a);
        memcpy(tris[2 * f + 1], b, sizeof b);
    }
}

static void cube_stl_ascii(text_t *t)
{
    int tr[12][3];
    cube_triangles(tr);
    add(t, "solid cube\n");
    for (int i = 0; i < 12; i++) {
        add(t, "  facet normal 0 0 0\n    outer loop\n");
        for (int k = 0; k < 3; k++) {
            const float *p = &CUBE_P[3 * tr[i][k]];
            add(t, "      vertex %g %g %g\n", p[0], p[1], p[2]);
        }
        add(t, "    endloop\n  endfacet\n");
    }
    add(t, "endsolid cube\n");
}

static void cube_stl_binary(text_t *t)
{
    int tr[12][3];
    cube_triangles(tr);
    char header[80] = "binary cube";
    add_bytes(t, header, 80);
    put32(t, 12, 0);
    for (int i = 0; i < 12; i++) {
        for (int k = 0; k < 3; k++) putf(t, 0, 0);
        for (int k = 0; k < 3; k++)
            for (int a = 0; a < 3; a++) putf(t, CUBE_P[3 * tr[i][k] + a], 0);
        uint8_t attr[2] = {0, 0};
        add_bytes(t, attr, 2);
    }
}

/* Finds the vertex at position p (the STL reader numbers vertices in its own order). */
static size_t find_vertex(const prt_mesh_t *m, const float *p)
{
    for (size_t v = 0; v < m->vertex_count; v++)
        if (memcmp(&m->positions[3 * v], p, 3 * sizeof(float)) == 0) return v;
    fail_msg("no vertex at (%g, %g, %g)", p[0], p[1], p[2]);
    return 0;
}

static void check_cube(const prt_mesh_t *m)
{
    check_valid(m);
    assert_int_equal(m->vertex_count, 8);
    assert_int_equal(m->triangle_count, 12);
    assert_vec(m->bounds_min, 0, 0, 0, 0);
    assert_vec(m->bounds_max, 1, 1, 1, 0);
    double s = 1 / sqrt(3.0);
    assert_vec(&m->normals[3 * find_vertex(m, &CUBE_P[0])], -s, -s, -s, 1e-7);
    assert_vec(&m->normals[3 * find_vertex(m, &CUBE_P[21])], s, s, s, 1e-7);
}

static prt_mesh_t *load_ok(const char *path, const prt_mesh_load_opts_t *o)
{
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    if (prt_mesh_load(path, o, &m, &err)) fail_msg("%s", err.msg);
    return m;
}

static void test_formats(void **state)
{
    (void)state;
    text_t t = {0};
    cube_off(&t, 0, "", 0);
    prt_mesh_t *off = load_ok(write_text("cube.off", &t), NULL);
    check_cube(off);
    /* The file's vertex order and the fan split are kept exactly. */
    assert_memory_equal(off->positions, CUBE_P, sizeof CUBE_P);
    int tr[12][3];
    cube_triangles(tr);
    for (int i = 0; i < 12; i++)
        for (int k = 0; k < 3; k++) assert_int_equal(off->triangles[3 * i + k], tr[i][k]);

    /* PLY ASCII, binary little- and big-endian, OBJ: the same mesh, the same hash. */
    memset(&t, 0, sizeof t);
    ply_header(&t, "ascii", 8, 6);
    for (int v = 0; v < 8; v++)
        add(&t, "%g %g %g\n", CUBE_P[3 * v], CUBE_P[3 * v + 1], CUBE_P[3 * v + 2]);
    for (int f = 0; f < 6; f++)
        add(&t, "4 %d %d %d %d\n", CUBE_Q[f][0], CUBE_Q[f][1], CUBE_Q[f][2], CUBE_Q[f][3]);
    prt_mesh_t *m = load_ok(write_text("cube-ascii.ply", &t), NULL);
    check_cube(m);
    assert_memory_equal(m->hash, off->hash, 32);
    prt_mesh_destroy(&m);

    for (int big = 0; big <= 1; big++) {
        memset(&t, 0, sizeof t);
        cube_ply_binary(&t, big);
        m = load_ok(write_text(big ? "cube-be.ply" : "cube-le.ply", &t), NULL);
        check_cube(m);
        assert_memory_equal(m->hash, off->hash, 32);
        prt_mesh_destroy(&m);
    }

    /* OBJ with comments, the i/t/n corner forms and negative (relative) indices. */
    memset(&t, 0, sizeof t);
    add(&t, "# a unit cube\no cube\n");
    for (int v = 0; v < 8; v++)
        add(&t, "v %g %g %g\n", CUBE_P[3 * v], CUBE_P[3 * v + 1], CUBE_P[3 * v + 2]);
    add(&t, "vt 0 0\nvn 0 0 1\n");
    for (int f = 0; f < 5; f++)
        add(&t, "f %d/1 %d//1 %d/1/1 %d\n", CUBE_Q[f][0] + 1, CUBE_Q[f][1] + 1, CUBE_Q[f][2] + 1,
            CUBE_Q[f][3] + 1);
    add(&t, "f %d %d %d %d\n", CUBE_Q[5][0] - 8, CUBE_Q[5][1] - 8, CUBE_Q[5][2] - 8,
        CUBE_Q[5][3] - 8);
    m = load_ok(write_text("cube.obj", &t), NULL);
    check_cube(m);
    assert_memory_equal(m->hash, off->hash, 32);
    prt_mesh_destroy(&m);

    /* Upper-case extension. */
    memset(&t, 0, sizeof t);
    cube_off(&t, 0, "", 0);
    m = load_ok(write_text("CUBE.OFF", &t), NULL);
    assert_memory_equal(m->hash, off->hash, 32);
    prt_mesh_destroy(&m);
    prt_mesh_destroy(&off);
}

/* STL stores three corners a triangle: 36 for the cube, merged to 8 (28 welded). */
static void test_stl_weld(void **state)
{
    (void)state;
    text_t t = {0};
    cube_stl_ascii(&t);
    const char *path = write_text("cube-ascii.stl", &t);
    prt_mesh_t *m = load_ok(path, NULL);
    check_cube(m);
    assert_int_equal(m->welded, 28);
    prt_mesh_destroy(&m);
    prt_mesh_load_opts_t o = {.weld = true};
    m = load_ok(path, &o);
    check_cube(m);
    assert_int_equal(m->welded, 28);
    prt_mesh_destroy(&m);

    memset(&t, 0, sizeof t);
    cube_stl_binary(&t);
    m = load_ok(write_text("cube-binary.stl", &t), NULL);
    check_cube(m);
    assert_int_equal(m->welded, 28);
    prt_mesh_destroy(&m);
}

/* Welding an OFF whose faces each have their own four vertices. */
static void test_off_weld(void **state)
{
    (void)state;
    text_t t = {0};
    add(&t, "OFF\n24 6 0\n");
    for (int f = 0; f < 6; f++)
        for (int k = 0; k < 4; k++) {
            const float *p = &CUBE_P[3 * CUBE_Q[f][k]];
            add(&t, "%g %g %g\n", p[0], p[1], p[2]);
        }
    for (int f = 0; f < 6; f++) add(&t, "4 %d %d %d %d\n", 4 * f, 4 * f + 1, 4 * f + 2, 4 * f + 3);
    const char *path = write_text("cube-split.off", &t);
    prt_mesh_t *m = load_ok(path, NULL);
    check_valid(m);
    assert_int_equal(m->vertex_count, 24);
    assert_int_equal(m->welded, 0);
    assert_vec(&m->normals[0], 0, 0, -1, 0); /* flat: face z = 0 alone */
    prt_mesh_destroy(&m);
    prt_mesh_load_opts_t o = {.weld = true};
    m = load_ok(path, &o);
    check_cube(m);
    assert_int_equal(m->welded, 16);
    prt_mesh_destroy(&m);
}

/* --- the loader: bad input -------------------------------------------------------------------- */

/* Loading path fails with rc and a message that starts with the path and contains each of
 * the NULL-terminated fragments. */
static void expect_fail(const char *path, const prt_mesh_load_opts_t *o, prt_rc_t rc, ...)
{
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    prt_rc_t got = prt_mesh_load(path, o, &m, &err);
    if (got != rc) fail_msg("%s: rc %d (%s), expected %d", path, got, err.msg, rc);
    assert_null(m);
    assert_int_equal(err.rc, rc);
    assert_int_equal(strncmp(err.msg, path, strlen(path)), 0);
    assert_int_equal(strncmp(err.msg + strlen(path), ": ", 2), 0);
    assert_null(strchr(err.msg, '\n'));
    va_list ap;
    va_start(ap, rc);
    const char *frag;
    while ((frag = va_arg(ap, const char *)) != NULL) assert_contains(err.msg, frag);
    va_end(ap);
}

static void test_bad_files(void **state)
{
    (void)state;
    text_t t = {0};
    char buf[256];

    expect_fail(tmp_path("missing.off"), NULL, PRT_ERR_IO, "cannot open", NULL);
    expect_fail(write_str("cube.xyz", "OFF\n"), NULL, PRT_ERR_UNSUPPORTED, "'.xyz'", NULL);
    expect_fail(write_str("noextension", "OFF\n"), NULL, PRT_ERR_UNSUPPORTED, "no extension",
                NULL);
    static const char *exts[] = {"off", "ply", "obj", "stl"};
    for (int i = 0; i < 4; i++) {
        snprintf(buf, sizeof buf, "empty.%s", exts[i]);
        expect_fail(write_str(buf, ""), NULL, PRT_ERR_FORMAT, "empty file", NULL);
    }

    /* No faces, in every format. */
    expect_fail(write_str("nofaces.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n"), NULL,
                PRT_ERR_FORMAT, "no faces", NULL);
    expect_fail(write_str("nofaces.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"
                                         "property float x\nproperty float y\nproperty float z\n"
                                         "element face 0\nproperty list uchar int vertex_indices\n"
                                         "end_header\n0 0 0\n1 0 0\n0 1 0\n"),
                NULL, PRT_ERR_FORMAT, "no faces", NULL);
    expect_fail(write_str("nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"), NULL, PRT_ERR_FORMAT,
                "no faces", NULL);
    expect_fail(write_str("nofaces.stl", "solid x\nendsolid x\n"), NULL, PRT_ERR_FORMAT,
                "no faces", NULL);

    /* Index out of range. */
    memset(&t, 0, sizeof t);
    cube_off(&t, 0, "3 0 1 8\n", 1);
    expect_fail(write_text("index.off", &t), NULL, PRT_ERR_FORMAT,
                "face 6 has vertex index 8 >= 8 vertices", NULL);
    memset(&t, 0, sizeof t);
    ply_header(&t, "ascii", 3, 1);
    add(&t, "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
    expect_fail(write_text("index.ply", &t), NULL, PRT_ERR_FORMAT,
                "face 0 has vertex index 3 >= 3 vertices", NULL);
    memset(&t, 0, sizeof t);
    ply_header(&t, "binary_little_endian", 3, 1);
    for (int i = 0; i < 9; i++) putf(&t, i == 3 || i == 7 ? 1.0f : 0.0f, 0);
    add_bytes(&t, "\3", 1);
    put32(&t, 0, 0);
    put32(&t, 1, 0);
    put32(&t, 40000, 0);
    expect_fail(write_text("index-binary.ply", &t), NULL, PRT_ERR_FORMAT,
                "face 0 has vertex index 40000 >= 3 vertices", NULL);
    expect_fail(write_str("index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"), NULL,
                PRT_ERR_FORMAT, "face 0 (line 4) has vertex index 4 >= 3 vertices", NULL);
    expect_fail(write_str("index0.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), NULL,
                PRT_ERR_FORMAT, "face 0 (line 4) has vertex index 0", NULL);
    expect_fail(write_str("negative.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"), NULL,
                PRT_ERR_FORMAT, "face 0 has vertex index -1", NULL);

    /* NaN and infinite coordinates, as text and as binary floats. */
    expect_fail(write_str("nan.off", "OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"), NULL,
                PRT_ERR_NUMERIC, "vertex 1 has a non-finite coordinate y = nan", NULL);
    expect_fail(write_str("inf.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 -inf\n3 0 1 2\n"), NULL,
                PRT_ERR_NUMERIC, "vertex 2 has a non-finite coordinate z = -inf", NULL);
    expect_fail(write_str("big.off", "OFF\n3 1 0\n0 0 0\n1e39 0 0\n0 1 0\n3 0 1 2\n"), NULL,
                PRT_ERR_NUMERIC, "vertex 1 has a non-finite coordinate x = 1e39", NULL);
    expect_fail(write_str("nan.obj", "v 0 0 0\nv 1 0 0\nv 0 NaN 0\nf 1 2 3\n"), NULL,
                PRT_ERR_NUMERIC, "vertex 2 has a non-finite coordinate y = NaN", NULL);
    memset(&t, 0, sizeof t);
    ply_header(&t, "binary_little_endian", 3, 1);
    for (int i = 0; i < 9; i++) putf(&t, i == 4 ? INFINITY : i == 3 || i == 7 ? 1.0f : 0.0f, 0);
    add_bytes(&t, "\3", 1);
    for (int i = 0; i < 3; i++) put32(&t, (uint32_t)i, 0);
    expect_fail(write_text("inf.ply", &t), NULL, PRT_ERR_NUMERIC,
                "vertex 1 has a non-finite coordinate y = inf", NULL);
    memset(&t, 0, sizeof t);
    cube_stl_binary(&t);
    float nan = NAN;
    memcpy(t.buf + 84 + 50 * 5 + 12 + 4 * 4, &nan, 4);
    expect_fail(write_text("nan.stl", &t), NULL, PRT_ERR_NUMERIC,
                "facet 5 corner 1 has a non-finite coordinate y = nan", NULL);
    expect_fail(write_str("fourcorners.stl", "solid x\nfacet normal 0 0 0\nouter loop\nvertex 0 0 0\n"
                                             "vertex 1 0 0\nvertex 0 1 0\nvertex 0 0 1\nendloop\n"
                                             "endfacet\nendsolid x\n"),
                NULL, PRT_ERR_FORMAT, "facet 0 has 4 vertices (3 needed)", NULL);
    expect_fail(write_str("word.off", "OFF\n3 1 0\n0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n"), NULL,
                PRT_ERR_FORMAT, "vertex 1: coordinate y 'zero' is not a number", NULL);

    /* Degenerate faces: dropped and counted (one repeated-corner triangle, one quad that
     * splits into two zero-area triangles). */
    memset(&t, 0, sizeof t);
    cube_off(&t, 0, "3 0 0 1\n4 2 2 3 3\n", 2);
    prt_mesh_t *m = load_ok(write_text("degenerate.off", &t), NULL);
    check_cube(m);
    assert_int_equal(m->dropped_degenerate, 3);
    prt_mesh_destroy(&m);
    expect_fail(write_str("alldegenerate.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n"),
                NULL, PRT_ERR_FORMAT, "no faces with non-zero area (1 degenerate dropped)", NULL);
    expect_fail(write_str("twocorners.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n"), NULL,
                PRT_ERR_FORMAT, "face 0 has 2 corners", NULL);

    /* Unreferenced vertices: an error by default, dropped with the option. */
    memset(&t, 0, sizeof t);
    cube_off(&t, 2, "", 0);
    const char *path = write_text("unreferenced.off", &t);
    expect_fail(path, NULL, PRT_ERR_FORMAT, "vertex 8 is used by no face (2 such vertices of 10",
                NULL);
    prt_mesh_load_opts_t o = {.drop_unreferenced = true};
    m = load_ok(path, &o);
    check_cube(m);
    assert_int_equal(m->dropped_unreferenced, 2);
    prt_mesh_destroy(&m);

    /* Truncated binary PLY: cut in the middle of face 4, and in the vertices. */
    memset(&t, 0, sizeof t);
    cube_ply_binary(&t, 0);
    t.len -= 17 + 10;
    expect_fail(write_text("truncated.ply", &t), NULL, PRT_ERR_FORMAT, "truncated binary PLY",
                "face 4 of 6", NULL);
    memset(&t, 0, sizeof t);
    cube_ply_binary(&t, 0);
    t.len -= 6 * 17 + 40;
    expect_fail(write_text("truncated-vertices.ply", &t), NULL, PRT_ERR_FORMAT, "truncated", NULL);
    memset(&t, 0, sizeof t);
    cube_off(&t, 0, "", 0);
    t.len -= 5;
    expect_fail(write_text("truncated.off", &t), NULL, PRT_ERR_FORMAT, "face 5 claims 4 corners",
                NULL);
    expect_fail(write_str("truncated-header.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"),
                NULL, PRT_ERR_FORMAT, "no end_header", NULL);

    /* Absurd header counts are refused before any parsing. */
    expect_fail(write_str("absurd.off", "OFF\n1000000000000 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
                NULL, PRT_ERR_FORMAT, "header says 1000000000000 vertices", NULL);
    expect_fail(write_str("absurd-faces.off", "OFF\n3 4000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
                NULL, PRT_ERR_FORMAT, "4000000000 faces", NULL);
    memset(&t, 0, sizeof t);
    ply_header(&t, "binary_little_endian", 8, 2000000000);
    for (int i = 0; i < 24; i++) putf(&t, CUBE_P[i], 0);
    add_bytes(&t, "\4\0\0\0\0\1\0\0\0\2\0\0\0\3\0\0\0", 17);
    expect_fail(write_text("absurd.ply", &t), NULL, PRT_ERR_FORMAT,
                "header says 2000000000 elements 'face'", NULL);
    expect_fail(write_str("absurd-corners.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4000000000 0 1 2\n"),
                NULL, PRT_ERR_FORMAT, "face 0 claims 4000000000 corners", NULL);
    memset(&t, 0, sizeof t);
    cube_stl_binary(&t);
    t.buf[80] = (char)0xff; /* 12 + 255 triangles claimed: neither binary nor "solid" */
    expect_fail(write_text("absurd.stl", &t), NULL, PRT_ERR_FORMAT, "neither binary STL", NULL);

    /* Not the format it claims. */
    expect_fail(write_str("notoff.off", "ply\n"), NULL, PRT_ERR_FORMAT, "not an OFF file", NULL);
    expect_fail(write_str("notply.ply", "OFF\n"), NULL, PRT_ERR_FORMAT, "not a PLY file", NULL);
    expect_fail(write_str("binary.off", "OFF BINARY\n"), NULL, PRT_ERR_UNSUPPORTED,
                "binary OFF", NULL);
}

/* Inputs OpenMesh or the ray casters cannot take, refused at once with a message naming the
 * line, the value or the limit: coordinates beyond PRT_COORD_MAX, numbers the stream reads
 * cannot parse (hex, nan normals), a PLY version that is not a number, a non-regular file. */
static void test_input_limits(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    float p[12];
    memcpy(p, TET_P, sizeof p);
    p[3] = 2e18f;
    assert_int_equal(prt_mesh_from_arrays("x", p, 4, TET_T, 4, NULL, &m, &err), PRT_ERR_NUMERIC);
    assert_string_equal(err.msg, "x: vertex 1 has coordinate x = 2e+18, beyond the limit "
                                 "|x| <= 1e+15");
    assert_null(m);
    p[3] = -1e15f; /* the float nearest -1e15 is inside the limit */
    assert_int_equal(prt_mesh_from_arrays("x", p, 4, TET_T, 4, NULL, &m, &err), PRT_OK);
    prt_mesh_destroy(&m);
    expect_fail(write_str("far.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 -2e18 0\n3 0 1 2\n"), NULL,
                PRT_ERR_NUMERIC, "vertex 2 has coordinate y = -2e+18, beyond the limit", NULL);

    expect_fail(write_str("hex.off", "OFF\n3 1 0\n0 0 0\n0x1p0 0 0\n0 1 0\n3 0 1 2\n"), NULL,
                PRT_ERR_FORMAT, "line 4: vertex 1: coordinate x '0x1p0' is not a decimal number",
                NULL);
    expect_fail(write_str("nan-normal.off", "NOFF\n3 1 0\n0 0 0 0 nan 1\n1 0 0 0 0 1\n"
                                            "0 1 0 0 0 1\n3 0 1 2\n"),
                NULL, PRT_ERR_NUMERIC, "line 3: vertex 0 has a non-finite normal y = nan", NULL);
    expect_fail(write_str("word-normal.off", "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n"
                                             "0 1 0 0 0 up\n3 0 1 2\n"),
                NULL, PRT_ERR_FORMAT, "line 5: vertex 2: normal z 'up' is not a number", NULL);
    prt_mesh_t *ok = load_ok(write_str("normals.off", "NOFF\n3 1 0\n0 0 0 0 0 1\n"
                                                      "+1. 0 0 0 0 1e0\n0 .1E+1 0 0 0 1\n3 0 1 2\n"),
                             NULL);
    assert_int_equal(ok->vertex_count, 3);
    prt_mesh_destroy(&ok);
    expect_fail(write_str("version.ply", "ply\nformat ascii ply\nelement vertex 3\n"
                                         "property float x\nproperty float y\nproperty float z\n"
                                         "element face 1\nproperty list uchar int vertex_indices\n"
                                         "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
                NULL, PRT_ERR_FORMAT, "header line 2: format version 'ply' is not a number", NULL);

    prt_camera_t cam = {{2e18, 0, 0}, {0, 0, 0}, {0, 1, 0}, 40, 8, 8};
    prt_camera_frame_t frame;
    assert_int_equal(prt_camera_frame(&cam, &frame, &err), PRT_ERR_ARG);
    assert_string_equal(err.msg, "camera: eye or look-at has a coordinate beyond the limit "
                                 "|x| <= 1e+15");
    cam.eye[0] = 1e15;
    assert_int_equal(prt_camera_frame(&cam, &frame, &err), PRT_OK);

    char link[512];
    snprintf(link, sizeof link, "%s", tmp_path("zero.off"));
    assert_int_equal(symlink("/dev/zero", link), 0);
    expect_fail(link, NULL, PRT_ERR_IO, "not a regular file", NULL);
    assert_int_equal(unlink(link), 0);
}

/* Loads path five times: the same code and exactly the message "PATH: want" each time (a
 * value read after OpenMesh's stream failed would differ between loads, builds or runs). */
static void expect_same_fail(const char *path, prt_rc_t rc, const char *want)
{
    char full[PRT_ERRMSG_MAX];
    snprintf(full, sizeof full, "%s: %s", path, want);
    for (int k = 0; k < 5; k++) {
        prt_mesh_t *m = NULL;
        prt_err_t err = {0};
        assert_int_equal(prt_mesh_load(path, NULL, &m, &err), rc);
        assert_null(m);
        assert_string_equal(err.msg, full);
    }
}

/* Files where OpenMesh's readers would take values no byte gave (a failed stream read, a
 * facet read from the lines of another) are refused, the same way every time: an ASCII STL
 * whose 'outer loop' is repeated or missing, ASCII PLY properties the stream cannot read as
 * their type (nan, inf, hex, a fraction for an integer), a NOFF normal that is no number. */
static void test_loader_determinism(void **state)
{
    (void)state;
    static const char facet[] = "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                "vertex 0 1 0\nendloop\nendfacet\n";
    char buf[1024];
    snprintf(buf, sizeof buf, "solid x\n%sfacet normal 0 0 1\nouter loop\nouter loop\n"
             "vertex 0 0 0\nvertex 0 1 0\nvertex 0 0 1\nendloop\nendfacet\nendsolid x\n", facet);
    expect_same_fail(write_str("twoloops.stl", buf), PRT_ERR_FORMAT,
                     "line 11: 'outer loop' where vertex 1 of facet 1 is expected (line 10 "
                     "holds 'outer', which begins one)");
    snprintf(buf, sizeof buf, "solid x\n%sfacet normal 0 0 1\nloop\nvertex 0 0 0\n"
             "vertex 0 1 0\nvertex 0 0 1\nendloop\nendfacet\nendsolid x\n", facet);
    expect_same_fail(write_str("noloop.stl", buf), PRT_ERR_FORMAT,
                     "line 11: a vertex outside any facet's 'outer loop'");
    expect_same_fail(write_str("outername.stl", "solid outer_wall\nfacet normal 0 0 1\n"
                                                "outer loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                                "vertex 0 1 0\nendloop\nendfacet\n"
                                                "endsolid outer_wall\n"),
                     PRT_ERR_FORMAT, "line 2: 'facet normal 0 0 1' where vertex 1 of facet 0 is "
                                     "expected (line 1 holds 'outer', which begins one)");
    snprintf(buf, sizeof buf, "solid x\n%sendsolid outer\n", facet); /* read as a facet */
    expect_same_fail(write_str("cutloop.stl", buf), PRT_ERR_FORMAT,
                     "truncated: the file ends in facet 1 (line 9 holds 'outer', which "
                     "begins one)");
    prt_mesh_t *m = load_ok(write_str("oneloop.stl", "solid x\nfacet normal 0 0 1\n"
                                                     "  OUTER LOOP\r\n vertex 0 0 0\n"
                                                     "vertex 1 0 0\nvertex 0 1 0\nendloop\n"
                                                     "endfacet\nendsolid x\n"),
                            NULL);
    assert_int_equal(m->triangle_count, 1);
    prt_mesh_destroy(&m);

    static const char *const values[][3] = {
        {"float nx", "inf", "vertex 0 has a non-finite property nx = inf"},
        {"float nx", "nan", "vertex 0 has a non-finite property nx = nan"},
        {"double nx", "0x1p0", "vertex 0: property nx '0x1p0' is not a decimal number"},
        {"float nx", "up", "vertex 0: property nx 'up' is not a number"},
        {"uchar red", "1.5", "vertex 0: property red '1.5' is not an integer of its type"},
        {"uchar red", "256", "vertex 0: property red '256' is not an integer of its type"},
        {"int red", "1e3", "vertex 0: property red '1e3' is not an integer of its type"},
    };
    for (size_t i = 0; i < sizeof values / sizeof *values; i++) {
        snprintf(buf, sizeof buf, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                 "property float y\nproperty float z\nproperty %s\nelement face 1\n"
                 "property list uchar int vertex_indices\nend_header\n0 0 0 %s\n1 0 0 0\n"
                 "0 1 0 0\n3 0 1 2\n", values[i][0], values[i][1]);
        char name[32];
        snprintf(name, sizeof name, "value%zu.ply", i);
        expect_same_fail(write_str(name, buf),
                         strstr(values[i][2], "non-finite") ? PRT_ERR_NUMERIC : PRT_ERR_FORMAT,
                         values[i][2]);
    }
    m = load_ok(write_str("values.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"
                                        "property float x\nproperty float y\nproperty float z\n"
                                        "property float nx\nproperty uchar red\n"
                                        "property char s\nelement face 1\n"
                                        "property list uchar int vertex_indices\nend_header\n"
                                        "0 0 0 -.5e-3 255 -128\n1 0 0 1. +0 127\n"
                                        "0 1 0 1e-999 0 0\n3 0 1 2\n"),
                NULL);
    assert_int_equal(m->vertex_count, 3);
    prt_mesh_destroy(&m);

    expect_same_fail(write_str("words.off", "NOFF\n3 1 0\n0 0 0 a b c\n1 0 0 0 0 1\n"
                                            "0 1 0 0 0 1\n3 0 1 2\n"),
                     PRT_ERR_FORMAT, "line 3: vertex 0: normal x 'a' is not a number");
}

/* --- our OFF reader against OpenMesh's ------------------------------------------------------ */

/* Loads path with both OFF paths: the same code and message, and on success the same mesh. */
static void expect_same_readers(const char *path)
{
    prt_mesh_t *a = NULL, *b = NULL;
    prt_err_t ea = {0}, eb = {0};
    prt_rc_t ra = prt_mesh_load_off(path, NULL, &a, &ea);
    prt_rc_t rb = prt_mesh_load_openmesh(path, NULL, &b, &eb);
    if (ra != rb || strcmp(ea.msg, eb.msg) != 0)
        fail_msg("%s: ours %d '%s', OpenMesh's %d '%s'", path, ra, ea.msg, rb, eb.msg);
    if (ra == PRT_OK) {
        check_valid(a);
        assert_int_equal(a->vertex_count, b->vertex_count);
        assert_int_equal(a->triangle_count, b->triangle_count);
        assert_memory_equal(a->positions, b->positions, 12 * a->vertex_count);
        assert_memory_equal(a->triangles, b->triangles, 12 * a->triangle_count);
        assert_memory_equal(a->hash, b->hash, 32);
    }
    prt_mesh_destroy(&a);
    prt_mesh_destroy(&b);
}

/* The real meshes: the same bits through both readers, and prt_mesh_load takes ours. */
static void test_off_reader_real(void **state)
{
    (void)state;
    static const char *const names[] = {"bunny00.off", "armadillo.off", "ChineseDragon-10kv.off"};
    for (size_t i = 0; i < sizeof names / sizeof *names; i++) {
        const char *path = tu_data_path(names[i]);
        assert_non_null(path);
        prt_mesh_t *m = load_data(names[i], NULL); /* through prt_mesh_load */
        prt_mesh_t *o = NULL;
        prt_err_t err = {0};
        assert_int_equal(prt_mesh_load_openmesh(path, NULL, &o, &err), PRT_OK);
        assert_memory_equal(m->hash, o->hash, 32);
        prt_mesh_destroy(&m);
        prt_mesh_destroy(&o);
        expect_same_readers(path);
    }
}

/* Variants and malformed files: the same result from both, token by token. */
static void test_off_reader_cases(void **state)
{
    (void)state;
    static const char *const cases[] = {
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        "OFF\r\n3 1 0\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n",
        "OFF  \n4 1 0\n0 0 0 # x\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
        "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n",
        "COFF\n3 1 0\n0 0 0 1 1 1 1\n1 0 0 1 1 1 1\n0 1 0 1 1 1 1\n3 0 1 2 255 0 0\n",
        "STOFF\n3 1 0\n0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n",
        "OFF\n3 1 0\n.1 1e-3 -2.5E+2\n0.30000001 +1. 3.4028234e38\n1e-45 7 0\n3 2 1 0\n",
        /* Rounded once to float (1.00000012), not through a double (which gives 1). */
        "OFF\n3 1 0\n0 0 0\n1.0000000596046447762 1e-999 0\n0 1 0\n3 0 1 2\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 trailing words\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 3.5e38\n3 0 1 2\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0x1\n3 0 1 2\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 1e\n3 0 1 2\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 -2\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n",
        "OFF\n3 1\n",
        "OFF\nthree 1 0\n",
        "OFF 3 1 0\n",
        "4OFF\n",
        "CNOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2 1 1 1\n",
        "OFFx\n",
        "OF",
        "   \n",
    };
    char name[32];
    for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
        snprintf(name, sizeof name, "case%zu.off", i);
        expect_same_readers(write_str(name, cases[i]));
    }
    /* Bytes the text helpers cannot carry: a NUL in the header line. */
    static const char nul_binary[] = "OFF\0BINARY\n3 1 0\n", nul_blank[] = "OFF\0\n";
    tu_write_file(tmp_path("nul1.off"), nul_binary, sizeof nul_binary - 1);
    expect_same_readers(tmp_path("nul1.off"));
    tu_write_file(tmp_path("nul2.off"), nul_blank, sizeof nul_blank - 1);
    expect_same_readers(tmp_path("nul2.off"));
}

/* Tokens and lines across the reader's 1 MiB blocks: blank lines (OpenMesh's reader is
 * quadratic in a line's length, so the padding is short lines) and a long token put at every
 * few bytes around the first block's end. */
static void pad_lines(char *buf, size_t n)
{
    for (size_t i = 0; i < n; i++) buf[i] = i % 16 == 15 || i + 1 == n ? '\n' : ' ';
}

static void test_off_reader_blocks(void **state)
{
    (void)state;
    const size_t block = 1u << 20;
    char *buf = malloc(block + 4096);
    assert_non_null(buf);
    for (size_t shift = 0; shift < 48; shift += 5) {
        size_t n = (size_t)sprintf(buf, "OFF\n4 2 0\n0 0 0\n1.25 0 0\n");
        size_t pad = block - shift - n - 20;
        pad_lines(buf + n, pad);
        n += pad;
        n += (size_t)sprintf(buf + n, "1 1.0000000000000000000000001 0\n0 1 0 rest of line\n"
                                      "3 0 1 2\n3 0 2 3\n");
        tu_write_file(tmp_path("blocks.off"), buf, n);
        expect_same_readers(tmp_path("blocks.off"));
        /* A word of 200 bytes across the end, read as a coordinate: refused alike. */
        n = (size_t)sprintf(buf, "OFF\n3 1 0\n0 0 0\n1 0 0\n");
        pad_lines(buf + n, block - shift - n - 100);
        n = block - shift - 100;
        memset(buf + n, '7', 200);
        n += 200;
        n += (size_t)sprintf(buf + n, " 1 0\n3 0 1 2\n");
        tu_write_file(tmp_path("longword.off"), buf, n);
        expect_same_readers(tmp_path("longword.off"));
    }
    free(buf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tetrahedron),
        cmocka_unit_test(test_hash),
        cmocka_unit_test(test_arrays_bad),
        cmocka_unit_test(test_arrays_degenerate_unreferenced),
        cmocka_unit_test(test_arrays_weld),
        cmocka_unit_test(test_adopt_with_normals),
        cmocka_unit_test(test_sphere),
        cmocka_unit_test(test_plane_with_occluder),
        cmocka_unit_test(test_torus),
        cmocka_unit_test(test_real_meshes),
        cmocka_unit_test(test_decimate),
        cmocka_unit_test(test_formats),
        cmocka_unit_test(test_stl_weld),
        cmocka_unit_test(test_off_weld),
        cmocka_unit_test(test_bad_files),
        cmocka_unit_test(test_input_limits),
        cmocka_unit_test(test_loader_determinism),
        cmocka_unit_test(test_off_reader_real),
        cmocka_unit_test(test_off_reader_cases),
        cmocka_unit_test(test_off_reader_blocks),
    };
    return cmocka_run_group_tests(tests, setup_tmp, teardown_tmp);
}
