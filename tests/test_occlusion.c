/* test_occlusion.c: the occlusion kernel against geometry with known answers (a convex
 * sphere: exactly the hemisphere; a floor under a square card: the card's shadow computed in
 * closed form), its bit layout, its argument checks, and its determinism over thread counts
 * and range splits. */
#include "testutil.h"

#include "accel.h"
#include "mesh.h"
#include "occlusion.h"
#include "sampling.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define NKINDS 3

static int bit(const uint64_t *row, size_t j) { return (int)((row[j >> 6] >> (j & 63)) & 1); }

static prt_samples_t fibonacci(size_t n)
{
    prt_samples_t s = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, n, 0, &s, &err), PRT_OK);
    assert_int_equal(s.count, n);
    return s;
}

/* The float dot product the kernel uses to decide "above the tangent plane". */
static int above(const double *w, const float *n)
{
    float x = (float)w[0], y = (float)w[1], z = (float)w[2];
    return x * n[0] + y * n[1] + z * n[2] > 0.0f;
}

/* A convex mesh inscribed in a sphere lies in the half-space below each vertex's tangent
 * plane, so from p + eps n every direction above that plane is visible. */
static void test_sphere_is_the_hemisphere(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_sphere(24, 48, 1.0, &m, &err), PRT_OK);
    prt_samples_t s = fibonacci(1000);
    size_t stride = prt_occlusion_stride(s.count);
    assert_int_equal(stride, 16);
    uint64_t *bits = malloc(m->vertex_count * stride * sizeof *bits);
    assert_non_null(bits);
    for (int k = 0; k < NKINDS; k++) {
        if (!prt_accel_kind_available((prt_accel_kind_t)k))
            continue;
        prt_accel_t *a = NULL;
        assert_int_equal(prt_accel_new((prt_accel_kind_t)k, m, &a, &err), PRT_OK);
        prt_occlusion_job_t job;
        prt_occlusion_job_init(&job, m, a, s.dirs, s.count);
        job.threads = 2;
        uint64_t rays = 0, expect_rays = 0;
        memset(bits, 0xa5, m->vertex_count * stride * sizeof *bits);
        assert_int_equal(prt_occlusion_bake(&job, bits, &rays, &err), PRT_OK);
        size_t near_tangent = 0;
        for (size_t v = 0; v < m->vertex_count; v++) {
            const uint64_t *row = bits + v * stride;
            const float *n = m->normals + 3 * v;
            for (size_t j = 0; j < s.count; j++) {
                const double *w = s.dirs + 3 * j;
                double dot = w[0] * n[0] + w[1] * n[1] + w[2] * n[2];
                expect_rays += above(w, n);
                if (fabs(dot) < 1e-6) {
                    near_tangent++;
                    continue;
                }
                if (bit(row, j) != (dot > 0))
                    fail_msg("%s: vertex %zu direction %zu (dot %.3g): bit %d", prt_accel_kind_name((prt_accel_kind_t)k),
                             v, j, dot, bit(row, j));
            }
            for (size_t j = s.count; j < 64 * stride; j++)
                assert_int_equal(bit(row, j), 0);
        }
        assert_int_equal(rays, expect_rays);
        print_message("sphere, %s: %zu vertices x %zu directions, %llu rays, %zu within 1e-6 of the tangent plane\n",
                      prt_accel_kind_name((prt_accel_kind_t)k), m->vertex_count, s.count,
                      (unsigned long long)rays, near_tangent);
        prt_accel_destroy(&a);
    }
    free(bits);
    prt_samples_free(&s);
    prt_mesh_destroy(&m);
}

/* The floor [-1, 1]^2 at z = 0 under the card [-half, half]^2 at z = height (mesh.h): from
 * the origin (x, y, eps) the ray w meets the card iff |x + w_x (height - eps) / w_z| <= half
 * and likewise for y; nothing else occludes a floor point. */
static void test_plane_with_occluder(void **state)
{
    (void)state;
    const int cells = 10;
    const double half = 0.35, height = 0.5;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_plane_with_occluder(cells, half, height, &m, &err), PRT_OK);
    prt_samples_t s = fibonacci(1000);
    size_t stride = prt_occlusion_stride(s.count), floor_vertices = (size_t)(cells + 1) * (cells + 1);
    uint64_t *bits = malloc(floor_vertices * stride * sizeof *bits);
    assert_non_null(bits);
    for (int k = 0; k < NKINDS; k++) {
        if (!prt_accel_kind_available((prt_accel_kind_t)k))
            continue;
        prt_accel_t *a = NULL;
        assert_int_equal(prt_accel_new((prt_accel_kind_t)k, m, &a, &err), PRT_OK);
        prt_occlusion_job_t job;
        prt_occlusion_job_init(&job, m, a, s.dirs, s.count);
        job.v1 = floor_vertices;
        job.threads = 2;
        const double eps = job.eps, h = height - eps;
        assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_OK);
        size_t blocked = 0, borderline = 0, under_card_blocked = 0;
        for (size_t v = 0; v < floor_vertices; v++) {
            const float *p = m->positions + 3 * v;
            const uint64_t *row = bits + v * stride;
            for (size_t j = 0; j < s.count; j++) {
                const double *w = s.dirs + 3 * j;
                if (!(w[2] > 1e-6)) {
                    if (w[2] < -1e-6)
                        assert_int_equal(bit(row, j), 0);
                    continue;
                }
                double X = p[0] + w[0] * h / w[2], Y = p[1] + w[1] * h / w[2];
                double margin = fmin(fabs(fabs(X) - half), fabs(fabs(Y) - half));
                /* Also skip rays through the card's diagonal, where its two triangles meet. */
                if (margin < 1e-5 || (fabs(X - Y) < 1e-5 && fabs(X) <= half + 1e-5)) {
                    borderline++;
                    continue;
                }
                int expect_visible = !(fabs(X) <= half && fabs(Y) <= half);
                if (bit(row, j) != expect_visible)
                    fail_msg("%s: floor vertex %zu (%g, %g) direction %zu (%g %g %g): bit %d, expected %d",
                             prt_accel_kind_name((prt_accel_kind_t)k), v, p[0], p[1], j, w[0], w[1], w[2],
                             bit(row, j), expect_visible);
                blocked += !expect_visible;
                if (fabs(p[0]) < half && fabs(p[1]) < half)
                    under_card_blocked += !expect_visible;
            }
        }
        assert_true(under_card_blocked > 0 && blocked > under_card_blocked);
        print_message("floor and card, %s: %zu floor vertices, %zu blocked directions as computed, %zu borderline skipped\n",
                      prt_accel_kind_name((prt_accel_kind_t)k), floor_vertices, blocked, borderline);
        prt_accel_destroy(&a);
    }
    free(bits);
    prt_samples_free(&s);
    prt_mesh_destroy(&m);
}

/* Same bits for 1 or 2 threads, for ranges split anywhere, and from float directions. */
static void test_deterministic(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_torus(40, 20, 1.0, 0.45, &m, &err), PRT_OK);
    prt_samples_t s = fibonacci(777);
    size_t stride = prt_occlusion_stride(s.count), n = m->vertex_count, bytes = n * stride * sizeof(uint64_t);
    uint64_t *one = malloc(bytes), *two = malloc(bytes), *split = malloc(bytes);
    float *dirs_f = malloc(3 * s.count * sizeof *dirs_f);
    assert_true(one && two && split && dirs_f);
    for (size_t k = 0; k < 3 * s.count; k++)
        dirs_f[k] = (float)s.dirs[k];
    for (int k = 0; k < NKINDS; k++) {
        if (!prt_accel_kind_available((prt_accel_kind_t)k) || k == PRT_ACCEL_BRUTE)
            continue;
        prt_accel_t *a = NULL;
        assert_int_equal(prt_accel_new((prt_accel_kind_t)k, m, &a, &err), PRT_OK);
        prt_occlusion_job_t job;
        prt_occlusion_job_init(&job, m, a, s.dirs, s.count);
        uint64_t rays1 = 0, rays2 = 0, rays_split = 0, r;
        assert_int_equal(prt_occlusion_bake(&job, one, &rays1, &err), PRT_OK);
        job.threads = 2;
        assert_int_equal(prt_occlusion_bake(&job, two, &rays2, &err), PRT_OK);
        assert_memory_equal(one, two, bytes);
        assert_int_equal(rays1, rays2);
        /* Ranges of odd sizes, each with its own thread count; float directions. */
        const size_t cuts[] = {0, 1, 37, 38, 500, n - 3, n};
        job.dirs = NULL;
        job.dirs_f = dirs_f;
        for (size_t c = 0; c + 1 < sizeof cuts / sizeof cuts[0]; c++) {
            job.v0 = cuts[c];
            job.v1 = cuts[c + 1];
            job.threads = 1 + (int)(c % 3);
            assert_int_equal(prt_occlusion_bake(&job, split + cuts[c] * stride, &r, &err), PRT_OK);
            rays_split += r;
        }
        assert_memory_equal(one, split, bytes);
        assert_int_equal(rays1, rays_split);
        /* A list of vertices in another order (and one twice): each row is its vertex's. */
        size_t L = n / 3 + 1;
        uint32_t *list = malloc(L * sizeof *list);
        uint64_t *rows = malloc(L * stride * sizeof *rows);
        assert_true(list && rows);
        for (size_t i = 0; i < L; i++) list[i] = (uint32_t)((i * 7919 + 5) % n);
        list[L - 1] = list[0];
        job.v0 = 0;
        job.v1 = L;
        job.vertices = list;
        job.threads = 2;
        assert_int_equal(prt_occlusion_bake(&job, rows, &r, &err), PRT_OK);
        for (size_t i = 0; i < L; i++)
            assert_memory_equal(rows + i * stride, one + list[i] * stride, stride * sizeof *rows);
        list[1] = (uint32_t)n; /* a vertex past the mesh */
        assert_int_equal(prt_occlusion_bake(&job, rows, &r, &err), PRT_ERR_ARG);
        assert_non_null(strstr(err.msg, "listed vertex"));
        job.vertices = NULL;
        free(list);
        free(rows);
        /* The torus shadows itself: some above-tangent directions are blocked. */
        uint64_t visible = 0;
        for (size_t w = 0; w < n * stride; w++)
            visible += (uint64_t)__builtin_popcountll(one[w]);
        assert_true(visible < rays1 && visible > rays1 / 2);
        prt_accel_destroy(&a);
    }
    free(one);
    free(two);
    free(split);
    free(dirs_f);
    prt_samples_free(&s);
    prt_mesh_destroy(&m);
}

static void test_arguments_and_defaults(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_sphere(4, 8, 2.0, &m, &err), PRT_OK);
    /* 1e-4 of the box diagonal: the box is [-2, 2]^3 up to the mesh's own extent. */
    double d2 = 0;
    for (int i = 0; i < 3; i++)
        d2 += ((double)m->bounds_max[i] - m->bounds_min[i]) * ((double)m->bounds_max[i] - m->bounds_min[i]);
    assert_true(fabs(prt_occlusion_default_eps(m) - 1e-4 * sqrt(d2)) <= 1e-9);
    assert_int_equal(prt_occlusion_stride(1), 1);
    assert_int_equal(prt_occlusion_stride(64), 1);
    assert_int_equal(prt_occlusion_stride(65), 2);
    prt_accel_t *a = NULL;
    assert_int_equal(prt_accel_new(PRT_ACCEL_BRUTE, m, &a, &err), PRT_OK);
    prt_samples_t s = fibonacci(100);
    uint64_t bits[2 * 64];
    prt_occlusion_job_t job;
    prt_occlusion_job_init(&job, m, a, s.dirs, s.count);
    assert_int_equal(job.v1, m->vertex_count);
    assert_int_equal(job.threads, 1);
    job.v1 = m->vertex_count + 1;
    assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_ERR_ARG);
    job.v1 = 2;
    job.v0 = 3;
    assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_ERR_ARG);
    job.v0 = 0;
    job.eps = 0;
    assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_ERR_ARG);
    job.eps = NAN;
    assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_ERR_ARG);
    job.eps = prt_occlusion_default_eps(m);
    job.threads = 0;
    assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_ERR_ARG);
    job.threads = 1;
    job.dir_count = 0;
    assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_ERR_ARG);
    job.dir_count = s.count;
    job.dirs = NULL;
    assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_ERR_ARG);
    job.dirs = s.dirs;
    job.v0 = job.v1 = 1; /* an empty range is fine and writes nothing */
    uint64_t rays = 99;
    assert_int_equal(prt_occlusion_bake(&job, bits, &rays, &err), PRT_OK);
    assert_int_equal(rays, 0);
    prt_samples_free(&s);
    prt_accel_destroy(&a);
    prt_mesh_destroy(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sphere_is_the_hemisphere),
        cmocka_unit_test(test_plane_with_occluder),
        cmocka_unit_test(test_deterministic),
        cmocka_unit_test(test_arguments_and_defaults),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
