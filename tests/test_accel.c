/* test_accel.c: the ray-casting backends on hand-made cases with exact answers, and the three
 * backends against each other on 100,000 seeded random rays against the Stanford bunny.
 *
 * On the bunny every ray where the backends' answers differ is classified with a
 * double-precision oracle (every triangle's Moller-Trumbore in double, the hit point's signed
 * distance to the triangle's edges in world units): a difference is explained when the ray
 * passes within TOL of an edge (edge), of a range end (range), meets two triangles at the same
 * distance within TOL (tie), or grazes a triangle (|cos| < 1e-6, tangent). TOL is 1e-6 of the
 * bounding-box diagonal. Any other difference fails the test. */
#include "testutil.h"

#include "accel.h"
#include "mesh.h"
#include "rng.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NKINDS 3

static int available(prt_accel_kind_t k) { return prt_accel_kind_available(k); }

/* ---- hand-made cases ---- */

static prt_mesh_t *one_triangle(void)
{
    const float p[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const uint32_t t[3] = {0, 1, 2};
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_from_arrays("triangle", p, 3, t, 1, NULL, &m, &err), PRT_OK);
    return m;
}

static prt_ray_t ray_of(float ox, float oy, float oz, float dx, float dy, float dz, float tnear, float tfar)
{
    prt_ray_t r = {{ox, oy, oz}, tnear, {dx, dy, dz}, tfar};
    return r;
}

static void test_names(void **state)
{
    (void)state;
    prt_accel_kind_t k = PRT_ACCEL_BRUTE;
    prt_err_t err = {0};
    assert_int_equal(prt_accel_kind_parse("embree", &k, &err), PRT_OK);
    assert_int_equal(k, PRT_ACCEL_EMBREE);
    assert_int_equal(prt_accel_kind_parse("grid", &k, &err), PRT_OK);
    assert_int_equal(k, PRT_ACCEL_GRID);
    assert_int_equal(prt_accel_kind_parse("brute", &k, &err), PRT_OK);
    assert_int_equal(k, PRT_ACCEL_BRUTE);
    assert_int_equal(prt_accel_kind_parse("bvh", &k, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "bvh"));
    assert_int_equal(k, PRT_ACCEL_BRUTE);
    assert_int_equal(prt_accel_kind_parse(NULL, &k, &err), PRT_ERR_ARG);
    assert_string_equal(prt_accel_kind_name(PRT_ACCEL_GRID), "grid");
    assert_string_equal(prt_accel_kind_name((prt_accel_kind_t)7), "unknown");
    prt_accel_kind_t d = prt_accel_default();
    assert_true(d == (available(PRT_ACCEL_EMBREE) ? PRT_ACCEL_EMBREE : PRT_ACCEL_GRID));

    prt_mesh_t *m = one_triangle();
    prt_accel_t *a = NULL;
    assert_int_equal(prt_accel_new_by_name("octree", m, &a, &err), PRT_ERR_ARG);
    assert_null(a);
    if (!available(PRT_ACCEL_EMBREE)) {
        assert_int_equal(prt_accel_new(PRT_ACCEL_EMBREE, m, &a, &err), PRT_ERR_UNSUPPORTED);
        assert_null(a);
    }
    prt_mesh_t empty = {0};
    assert_int_equal(prt_accel_new(PRT_ACCEL_GRID, &empty, &a, &err), PRT_ERR_ARG);
    assert_null(a);
    prt_accel_destroy(&a);
    prt_mesh_destroy(&m);
}

static void test_single_triangle(void **state)
{
    (void)state;
    prt_mesh_t *m = one_triangle();
    for (int k = 0; k < NKINDS; k++) {
        if (!available((prt_accel_kind_t)k))
            continue;
        prt_accel_t *a = NULL;
        prt_err_t err = {0};
        assert_int_equal(prt_accel_new((prt_accel_kind_t)k, m, &a, &err), PRT_OK);
        assert_int_equal(prt_accel_kind(a), k);
        float lo[3], hi[3];
        prt_accel_bounds(a, lo, hi);
        assert_true(lo[0] == 0 && lo[1] == 0 && lo[2] == 0 && hi[0] == 1 && hi[1] == 1 && hi[2] == 0);
        prt_hit_t h;

        /* Straight down onto (0.25, 0.5): t = 2, u = 0.25, v = 0.5 (exact in binary). */
        prt_ray_t r = ray_of(0.25f, 0.5f, 2.0f, 0, 0, -1, 0, INFINITY);
        prt_accel_intersect(a, &r, &h);
        assert_int_equal(h.triangle, 0);
        assert_true(fabsf(h.t - 2.0f) <= 1e-6f && fabsf(h.u - 0.25f) <= 1e-6f && fabsf(h.v - 0.5f) <= 1e-6f);
        assert_true(prt_accel_occluded(a, &r));
        /* From below (two-sided), direction not unit: t in units of |dir|. */
        r = ray_of(0.5f, 0.25f, -1.0f, 0, 0, 4, 0, INFINITY);
        prt_accel_intersect(a, &r, &h);
        assert_int_equal(h.triangle, 0);
        assert_true(fabsf(h.t - 0.25f) <= 1e-6f && fabsf(h.u - 0.5f) <= 1e-6f && fabsf(h.v - 0.25f) <= 1e-6f);
        /* Pointing away. */
        r = ray_of(0.25f, 0.25f, 1.0f, 0, 0, 1, 0, INFINITY);
        prt_accel_intersect(a, &r, &h);
        assert_int_equal(h.triangle, PRT_NO_HIT);
        assert_true(isinf(h.t));
        assert_false(prt_accel_occluded(a, &r));
        /* Outside the triangle (u + v = 1.5), and beside it (u < 0). */
        r = ray_of(0.75f, 0.75f, 1.0f, 0, 0, -1, 0, INFINITY);
        prt_accel_intersect(a, &r, &h);
        assert_int_equal(h.triangle, PRT_NO_HIT);
        assert_false(prt_accel_occluded(a, &r));
        r = ray_of(-0.25f, 0.5f, 1.0f, 0, 0, -1, 0, INFINITY);
        assert_false(prt_accel_occluded(a, &r));
        /* tfar limits: the plane is at t = 1. */
        r = ray_of(0.25f, 0.25f, 1.0f, 0, 0, -1, 0, 0.5f);
        prt_accel_intersect(a, &r, &h);
        assert_int_equal(h.triangle, PRT_NO_HIT);
        assert_true(h.t == 0.5f);
        assert_false(prt_accel_occluded(a, &r));
        r.tfar = 1.5f;
        assert_true(prt_accel_occluded(a, &r));
        /* tnear limits too. */
        r = ray_of(0.25f, 0.25f, 1.0f, 0, 0, -1, 1.5f, INFINITY);
        assert_false(prt_accel_occluded(a, &r));
        /* Parallel to the plane, in it and above it. */
        r = ray_of(-1.0f, 0.25f, 0.5f, 1, 0, 0, 0, INFINITY);
        assert_false(prt_accel_occluded(a, &r));
        /* Oblique: from (0, 0, 1) towards (0.2, 0.3, 0): t = 1 with dir (0.2, 0.3, -1). */
        r = ray_of(0.0f, 0.0f, 1.0f, 0.2f, 0.3f, -1.0f, 0, INFINITY);
        prt_accel_intersect(a, &r, &h);
        assert_int_equal(h.triangle, 0);
        assert_true(fabsf(h.t - 1.0f) <= 1e-6f && fabsf(h.u - 0.2f) <= 1e-6f && fabsf(h.v - 0.3f) <= 1e-6f);

        /* Batch forms agree with the single queries. */
        prt_ray_t rays[40];
        prt_hit_t hits[40];
        float dirs[3 * 40];
        uint8_t occ[40];
        const float org[3] = {0.3f, 0.3f, 0.5f};
        size_t expect_occ = 0;
        for (int i = 0; i < 40; i++) {
            double ang = 2 * 3.14159265358979 * i / 40.0;
            double rad = i % 4 == 1 ? 0.8 : 0.2, z = sqrt(1 - rad * rad);
            dirs[3 * i] = (float)(rad * cos(ang));
            dirs[3 * i + 1] = (float)(rad * sin(ang));
            dirs[3 * i + 2] = (float)(i % 3 == 0 ? z : -z);
            rays[i] = ray_of(org[0], org[1], org[2], dirs[3 * i], dirs[3 * i + 1], dirs[3 * i + 2], 0, INFINITY);
            expect_occ += prt_accel_occluded(a, rays + i);
        }
        prt_accel_intersect_batch(a, rays, 40, hits);
        for (int i = 0; i < 40; i++) {
            prt_accel_intersect(a, rays + i, &h);
            assert_int_equal(hits[i].triangle, h.triangle);
            assert_true(hits[i].t == h.t || (fabsf(hits[i].t - h.t) <= 1e-6f));
        }
        assert_int_equal(prt_accel_occluded_fan(a, org, 0, INFINITY, dirs, 40, occ), expect_occ);
        for (int i = 0; i < 40; i++)
            assert_int_equal(occ[i], prt_accel_occluded(a, rays + i));
        assert_true(expect_occ > 0 && expect_occ < 40);
        prt_accel_destroy(&a);
        prt_accel_destroy(&a);
        assert_null(a);
    }
    prt_mesh_destroy(&m);
}

/* ---- the bunny: 100,000 random rays ---- */

enum { WHY_TIE, WHY_EDGE, WHY_RANGE, WHY_TANGENT, WHY_UNEXPLAINED, WHY_COUNT };
static const char *const WHY_NAMES[WHY_COUNT] = {"tie", "edge", "range", "tangent", "unexplained"};

/* Double-precision Moller-Trumbore for triangle k, without range tests. Returns 0 when the
 * ray is parallel to the plane; else sets t, the hit point's signed distance to the nearest
 * edge line (negative outside) and |cos| between ray and plane normal. */
static int oracle_tri(const prt_mesh_t *m, size_t k, const prt_ray_t *r, double *t, double *edge, double *cosine)
{
    const float *A = m->positions + 3 * (size_t)m->triangles[3 * k];
    const float *B = m->positions + 3 * (size_t)m->triangles[3 * k + 1];
    const float *C = m->positions + 3 * (size_t)m->triangles[3 * k + 2];
    double e1[3], e2[3], e3[3], T[3], d[3], P[3], Q[3], n[3];
    for (int i = 0; i < 3; i++) {
        e1[i] = (double)B[i] - A[i];
        e2[i] = (double)C[i] - A[i];
        e3[i] = (double)C[i] - B[i];
        T[i] = (double)r->org[i] - A[i];
        d[i] = r->dir[i];
    }
    P[0] = d[1] * e2[2] - d[2] * e2[1]; P[1] = d[2] * e2[0] - d[0] * e2[2]; P[2] = d[0] * e2[1] - d[1] * e2[0];
    Q[0] = T[1] * e1[2] - T[2] * e1[1]; Q[1] = T[2] * e1[0] - T[0] * e1[2]; Q[2] = T[0] * e1[1] - T[1] * e1[0];
    n[0] = e1[1] * e2[2] - e1[2] * e2[1]; n[1] = e1[2] * e2[0] - e1[0] * e2[2]; n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double det = P[0] * e1[0] + P[1] * e1[1] + P[2] * e1[2];
    if (det == 0)
        return 0;
    double u = (P[0] * T[0] + P[1] * T[1] + P[2] * T[2]) / det;
    double v = (Q[0] * d[0] + Q[1] * d[1] + Q[2] * d[2]) / det;
    *t = (Q[0] * e2[0] + Q[1] * e2[1] + Q[2] * e2[2]) / det;
    double area2 = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double l1 = sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
    double l2 = sqrt(e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]);
    double l3 = sqrt(e3[0] * e3[0] + e3[1] * e3[1] + e3[2] * e3[2]);
    double du = u * area2 / l2, dv = v * area2 / l1, dw = (1 - u - v) * area2 / l3;
    *edge = fmin(du, fmin(dv, dw));
    double dl = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    *cosine = fabs(d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) / (dl * area2);
    return 1;
}

/* What the oracle says of a ray: the closest clear hit and the borderline triangles. */
typedef struct oracle {
    double t_clear;    /* closest hit clear of every tolerance, INFINITY if none */
    size_t clear;      /* number of clear hits */
    size_t border;     /* triangles hit within the tolerances but not clearly */
    int border_why;    /* why the first borderline one is borderline */
} oracle_t;

static void oracle_ray(const prt_mesh_t *m, const prt_ray_t *r, double tol, oracle_t *o)
{
    o->t_clear = INFINITY;
    o->clear = o->border = 0;
    o->border_why = WHY_UNEXPLAINED;
    for (size_t k = 0; k < m->triangle_count; k++) {
        double t, edge, cosine;
        if (!oracle_tri(m, k, r, &t, &edge, &cosine)) {
            continue;
        }
        double tn = r->tnear, tf = r->tfar;
        int in_loose = edge >= -tol && t >= tn - tol && t <= tf + tol;
        if (!in_loose && !(cosine < 1e-6 && edge >= -1e3 * tol))
            continue;
        int clear = edge > tol && t > tn + tol && t < tf - tol && cosine >= 1e-6;
        if (clear) {
            o->clear++;
            if (t < o->t_clear)
                o->t_clear = t;
        } else {
            if (o->border == 0)
                o->border_why = cosine < 1e-6 ? WHY_TANGENT : edge <= tol ? WHY_EDGE : WHY_RANGE;
            o->border++;
        }
    }
}

/* Is answer tri (PRT_NO_HIT for none) a legitimate closest hit per the oracle? */
static int closest_ok(const prt_mesh_t *m, const prt_ray_t *r, const oracle_t *o, uint32_t tri, double tol)
{
    if (tri == PRT_NO_HIT)
        return o->clear == 0;
    double t, edge, cosine;
    if (!oracle_tri(m, tri, r, &t, &edge, &cosine))
        return 0;
    int loose = (edge >= -tol && t >= r->tnear - tol && t <= r->tfar + tol) || cosine < 1e-6;
    return loose && t <= o->t_clear + tol;
}

static void test_bunny_agreement(void **state)
{
    (void)state;
    const char *path = tu_data_path("bunny00.off");
    assert_non_null(path);
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_load(path, NULL, &m, &err), PRT_OK);
    prt_accel_t *acc[NKINDS] = {NULL, NULL, NULL};
    for (int k = 0; k < NKINDS; k++)
        if (available((prt_accel_kind_t)k))
            assert_int_equal(prt_accel_new((prt_accel_kind_t)k, m, &acc[k], &err), PRT_OK);

    double c[3], diag2 = 0;
    for (int i = 0; i < 3; i++) {
        c[i] = 0.5 * ((double)m->bounds_min[i] + m->bounds_max[i]);
        diag2 += ((double)m->bounds_max[i] - m->bounds_min[i]) * ((double)m->bounds_max[i] - m->bounds_min[i]);
    }
    double diag = sqrt(diag2), tol = 1e-6 * diag;

    enum { N = 100000 };
    prt_rng_t rng;
    prt_rng_seed(&rng, 12345);
    size_t diff_hit[WHY_COUNT] = {0}, diff_occ[WHY_COUNT] = {0}, hits = 0, occluded = 0, t_off = 0;
    for (int n = 0; n < N; n++) {
        prt_ray_t r;
        double dir[3];
        if (n % 2 == 0) {
            /* From a sphere around the model towards a random point of its box. */
            prt_rng_sphere(&rng, dir);
            double target[3], d[3], len = 0;
            for (int i = 0; i < 3; i++) {
                r.org[i] = (float)(c[i] + diag * dir[i]);
                target[i] = m->bounds_min[i] + prt_rng_uniform(&rng) * ((double)m->bounds_max[i] - m->bounds_min[i]);
                d[i] = target[i] - r.org[i];
                len += d[i] * d[i];
            }
            for (int i = 0; i < 3; i++)
                r.dir[i] = (float)(d[i] / sqrt(len));
            r.tnear = 0;
            r.tfar = INFINITY;
        } else {
            /* From inside the box, any direction, a segment of random length. */
            prt_rng_sphere(&rng, dir);
            for (int i = 0; i < 3; i++) {
                r.org[i] = (float)(m->bounds_min[i] + prt_rng_uniform(&rng) * ((double)m->bounds_max[i] - m->bounds_min[i]));
                r.dir[i] = (float)dir[i];
            }
            r.tnear = 0;
            r.tfar = (float)(prt_rng_uniform(&rng) * 0.5 * diag);
        }
        prt_hit_t h[NKINDS];
        int occ[NKINDS], same_hit = 1, same_occ = 1, first = -1;
        for (int k = 0; k < NKINDS; k++) {
            if (!acc[k])
                continue;
            prt_accel_intersect(acc[k], &r, &h[k]);
            occ[k] = prt_accel_occluded(acc[k], &r);
            if (first < 0) {
                first = k;
                continue;
            }
            same_hit &= h[k].triangle == h[first].triangle;
            same_occ &= occ[k] == occ[first];
            if (h[k].triangle == h[first].triangle && h[k].triangle != PRT_NO_HIT &&
                fabsf(h[k].t - h[first].t) > 1e-5f * (h[k].t + (float)diag))
                t_off++;
        }
        hits += h[first].triangle != PRT_NO_HIT;
        occluded += occ[first];
        if (same_hit && same_occ)
            continue;
        oracle_t o;
        oracle_ray(m, &r, tol, &o);
        if (!same_hit) {
            int ok = 1;
            for (int k = 0; k < NKINDS; k++)
                if (acc[k])
                    ok &= closest_ok(m, &r, &o, h[k].triangle, tol);
            int why = !ok ? WHY_UNEXPLAINED : o.border ? o.border_why : WHY_TIE;
            diff_hit[why]++;
            if (why == WHY_UNEXPLAINED && diff_hit[why] <= 20)
                print_message("closest hit differs, unexplained: ray %d org (%.9g %.9g %.9g) dir (%.9g %.9g %.9g) "
                              "tfar %.9g: embree %u grid %u brute %u\n", n, r.org[0], r.org[1], r.org[2],
                              r.dir[0], r.dir[1], r.dir[2], r.tfar, acc[0] ? h[0].triangle : 0, h[1].triangle, h[2].triangle);
        }
        if (!same_occ) {
            int ok = 1;
            for (int k = 0; k < NKINDS; k++)
                if (acc[k])
                    ok &= occ[k] ? (o.clear + o.border > 0) : (o.clear == 0);
            int why = !ok ? WHY_UNEXPLAINED : o.border ? o.border_why : WHY_UNEXPLAINED;
            diff_occ[why]++;
            if (why == WHY_UNEXPLAINED && diff_occ[why] <= 20)
                print_message("occlusion differs, unexplained: ray %d org (%.9g %.9g %.9g) dir (%.9g %.9g %.9g) tfar %.9g\n",
                              n, r.org[0], r.org[1], r.org[2], r.dir[0], r.dir[1], r.dir[2], r.tfar);
        }
    }
    size_t nh = 0, no = 0;
    for (int w = 0; w < WHY_COUNT; w++) {
        nh += diff_hit[w];
        no += diff_occ[w];
    }
    print_message("bunny, %d rays (%zu hit, %zu occluded), backends %s: closest hit differs on %zu rays "
                  "(tie %zu, edge %zu, range %zu, tangent %zu, unexplained %zu); occlusion differs on %zu rays "
                  "(tie %zu, edge %zu, range %zu, tangent %zu, unexplained %zu); same triangle, t off by > 1e-5: %zu\n",
                  N, hits, occluded, acc[0] ? "embree grid brute" : "grid brute", nh, diff_hit[WHY_TIE],
                  diff_hit[WHY_EDGE], diff_hit[WHY_RANGE], diff_hit[WHY_TANGENT], diff_hit[WHY_UNEXPLAINED], no,
                  diff_occ[WHY_TIE], diff_occ[WHY_EDGE], diff_occ[WHY_RANGE], diff_occ[WHY_TANGENT],
                  diff_occ[WHY_UNEXPLAINED], t_off);
    (void)WHY_NAMES;
    assert_int_equal(diff_hit[WHY_UNEXPLAINED], 0);
    assert_int_equal(diff_occ[WHY_UNEXPLAINED], 0);
    assert_int_equal(t_off, 0);
    assert_true(hits > N / 4 && occluded >= hits);
    for (int k = 0; k < NKINDS; k++)
        prt_accel_destroy(&acc[k]);
    prt_mesh_destroy(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_names),
        cmocka_unit_test(test_single_triangle),
        cmocka_unit_test(test_bunny_agreement),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
