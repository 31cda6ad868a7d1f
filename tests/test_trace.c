/* test_trace.c: the pinhole camera and the trace kernel against closed forms: a camera on the
 * +z axis looking at a unit sphere (centre pixel at the exact distance, every pixel's hit
 * distance against the analytic sphere, corners missing with their directions kept), tiles
 * against the whole image, the backends against each other, and automatic framing. */
#include "testutil.h"

#include "accel.h"
#include "camera.h"
#include "mesh.h"
#include "trace.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* The direction through image point (px, py) of a camera at (0, 0, z) looking down -z with
 * up +y, written out from the definition: right is +x, row 0 at the top. */
static void expected_dir(double fov_deg, unsigned w, unsigned h, double px, double py, double d[3])
{
    double th = tan(0.5 * fov_deg * PI / 180), aspect = (double)w / h;
    double x = (2 * px / w - 1) * th * aspect, y = (1 - 2 * py / h) * th;
    double n = sqrt(x * x + y * y + 1);
    d[0] = x / n;
    d[1] = y / n;
    d[2] = -1 / n;
}

static void test_sphere_image(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_sphere(64, 128, 1.0, &m, &err), PRT_OK);
    const unsigned W = 65, H = 49;
    const double fov = 30, ez = 5;
    prt_camera_t cam = {{0, 0, ez}, {0, 0, 0}, {0, 1, 0}, fov, W, H};
    prt_trace_pixel_t *img = malloc(W * H * sizeof *img), *tile_buf = malloc(W * H * sizeof *tile_buf);
    assert_true(img && tile_buf);
    for (int k = 0; k < 3; k++) {
        if (!prt_accel_kind_available((prt_accel_kind_t)k))
            continue;
        prt_accel_t *a = NULL;
        assert_int_equal(prt_accel_new((prt_accel_kind_t)k, m, &a, &err), PRT_OK);
        prt_tile_t all = {0, 0, W, H};
        assert_int_equal(prt_trace_tile(&cam, a, &all, img, &err), PRT_OK);

        /* Centre pixel (32, 24): straight down the axis onto the north pole at distance 4. */
        const prt_trace_pixel_t *c = img + 24 * W + 32;
        assert_int_not_equal(c->triangle, PRT_NO_HIT);
        assert_true(fabs(c->t - (ez - 1)) < 1e-5);
        assert_true(fabs(c->dir[2] + 1) < 1e-6);

        /* Every pixel: direction as defined; hit iff the ray meets the sphere (away from its
         * silhouette), at the analytic distance up to the mesh's faceting (inscribed, so at
         * most 1 - cos(pi / 64) inside). */
        size_t hits = 0;
        for (unsigned y = 0; y < H; y++)
            for (unsigned x = 0; x < W; x++) {
                const prt_trace_pixel_t *p = img + y * W + x;
                double d[3];
                expected_dir(fov, W, H, x + 0.5, y + 0.5, d);
                for (int i = 0; i < 3; i++)
                    assert_true(fabs(p->dir[i] - d[i]) < 1e-6);
                /* Rays in the planes x = 0, y = 0, x = +-y meet the UV sphere exactly on its
                 * meridian edges (longitudes 2 pi k / 128 include every multiple of 45
                 * degrees), where a triangle test that is not watertight (Embree's default)
                 * may miss both triangles; those pixels are checked by the tests of edges in
                 * test_accel, not here. */
                int ax = abs(2 * (int)x + 1 - (int)W), ay = abs((int)H - 2 * (int)y - 1);
                if (ax == 0 || ay == 0 || ax == ay)
                    continue;
                /* |o + t d|^2 = 1 with o = (0, 0, ez): t^2 + 2 ez d_z t + ez^2 - 1 = 0. */
                double b = ez * d[2], disc = b * b - (ez * ez - 1);
                if (disc < -0.02) {
                    assert_int_equal(p->triangle, PRT_NO_HIT);
                    assert_true(isinf(p->t));
                    assert_true(p->u == 0 && p->v == 0);
                } else if (disc > 0.02) {
                    double t = -b - sqrt(disc);
                    assert_int_not_equal(p->triangle, PRT_NO_HIT);
                    if (!(p->t >= t - 1e-5 && p->t <= t + 2e-2))
                        fail_msg("%s: pixel (%u, %u): t %.7g, sphere %.7g", prt_accel_kind_name((prt_accel_kind_t)k), x, y, p->t, t);
                    assert_true(p->u >= 0 && p->v >= 0 && p->u + p->v <= 1);
                    hits++;
                }
            }
        assert_true(hits > W * H / 8);
        /* The corners miss and keep their directions. */
        const unsigned cx[4] = {0, W - 1, 0, W - 1}, cy[4] = {0, 0, H - 1, H - 1};
        for (int i = 0; i < 4; i++) {
            const prt_trace_pixel_t *p = img + cy[i] * W + cx[i];
            assert_int_equal(p->triangle, PRT_NO_HIT);
            assert_true((p->dir[0] < 0) == (cx[i] == 0) && (p->dir[1] > 0) == (cy[i] == 0));
        }

        /* A tile gives the same pixels as the whole image. */
        prt_tile_t t = {7, 5, 30, 20};
        assert_int_equal(prt_trace_tile(&cam, a, &t, tile_buf, &err), PRT_OK);
        for (unsigned y = 0; y < t.h; y++)
            assert_memory_equal(tile_buf + y * t.w, img + (t.y0 + y) * W + t.x0, t.w * sizeof *img);

        /* Tiles outside the image, or empty, are refused. */
        prt_tile_t bad[3] = {{60, 0, 6, 1}, {0, 49, 1, 1}, {0, 0, 0, 3}};
        for (int i = 0; i < 3; i++)
            assert_int_equal(prt_trace_tile(&cam, a, &bad[i], tile_buf, &err), PRT_ERR_ARG);
        prt_accel_destroy(&a);
    }
    free(img);
    free(tile_buf);
    prt_mesh_destroy(&m);
}

static void test_camera_checks(void **state)
{
    (void)state;
    prt_camera_frame_t f;
    prt_err_t err = {0};
    prt_camera_t ok = {{0, 0, 5}, {0, 0, 0}, {0, 1, 0}, 40, 10, 10};
    assert_int_equal(prt_camera_frame(&ok, &f, &err), PRT_OK);
    prt_camera_t c = ok;
    c.fov_y_deg = 180;
    assert_int_equal(prt_camera_frame(&c, &f, &err), PRT_ERR_ARG);
    c = ok;
    c.width = 0;
    assert_int_equal(prt_camera_frame(&c, &f, &err), PRT_ERR_ARG);
    c = ok;
    c.look_at[2] = 5;
    assert_int_equal(prt_camera_frame(&c, &f, &err), PRT_ERR_ARG);
    c = ok;
    c.up[1] = 0;
    c.up[2] = 1; /* parallel to the view */
    assert_int_equal(prt_camera_frame(&c, &f, &err), PRT_ERR_ARG);
    c = ok;
    c.eye[0] = NAN;
    assert_int_equal(prt_camera_frame(&c, &f, &err), PRT_ERR_ARG);
}

/* Auto-framing: every point of the bounding sphere projects inside the image, and the sphere
 * touches the border of the narrower field of view. */
static void test_auto_framing(void **state)
{
    (void)state;
    const float lo[3] = {-0.2f, 0.1f, -0.3f}, hi[3] = {0.4f, 0.5f, 0.1f};
    double c[3], r2 = 0;
    for (int i = 0; i < 3; i++) {
        c[i] = 0.5 * ((double)lo[i] + hi[i]);
        r2 += 0.25 * ((double)hi[i] - lo[i]) * ((double)hi[i] - lo[i]);
    }
    double R = sqrt(r2);
    const unsigned sizes[3][2] = {{160, 90}, {90, 160}, {64, 64}};
    const double views[2][3] = {{0, 0, 1}, {1, 2, -0.5}};
    for (int s = 0; s < 3; s++)
        for (int v = 0; v < 2; v++) {
            prt_camera_t cam;
            prt_err_t err = {0};
            assert_int_equal(prt_camera_auto(lo, hi, 35.0, sizes[s][0], sizes[s][1], views[v], NULL, &cam, &err), PRT_OK);
            prt_camera_frame_t f;
            assert_int_equal(prt_camera_frame(&cam, &f, &err), PRT_OK);
            for (int i = 0; i < 3; i++)
                assert_true(fabs(cam.look_at[i] - c[i]) < 1e-12);
            /* Camera basis from the frame: forward = corner + (W/2) dx + (H/2) dy. */
            double fw[3], rt[3], up[3], fl = 0, rl = 0, ul = 0;
            for (int i = 0; i < 3; i++) {
                fw[i] = f.corner[i] + 0.5 * sizes[s][0] * f.dx[i] + 0.5 * sizes[s][1] * f.dy[i];
                rt[i] = f.dx[i];
                up[i] = -f.dy[i];
                fl += fw[i] * fw[i];
                rl += rt[i] * rt[i];
                ul += up[i] * up[i];
            }
            double th = tan(35.0 * PI / 360), aspect = (double)sizes[s][0] / sizes[s][1];
            double max_x = 0, max_y = 0;
            /* Points on the sphere's silhouette are the extreme ones; sample the whole sphere. */
            for (int a = 0; a <= 60; a++)
                for (int b = 0; b < 120; b++) {
                    double t = PI * a / 60, p = 2 * PI * b / 120, q[3], e[3];
                    double dir[3] = {sin(t) * cos(p), sin(t) * sin(p), cos(t)};
                    double z = 0, x = 0, y = 0;
                    for (int i = 0; i < 3; i++) {
                        q[i] = c[i] + R * dir[i];
                        e[i] = q[i] - cam.eye[i];
                        z += e[i] * fw[i] / sqrt(fl);
                        x += e[i] * rt[i] / sqrt(rl);
                        y += e[i] * up[i] / sqrt(ul);
                    }
                    assert_true(z > 0);
                    double nx = fabs(x / z) / (th * aspect), ny = fabs(y / z) / th;
                    assert_true(nx <= 1 + 1e-9 && ny <= 1 + 1e-9);
                    max_x = fmax(max_x, nx);
                    max_y = fmax(max_y, ny);
                }
            /* Tight in the narrower direction (sampling reaches within a few parts in 1e3). */
            assert_true(fmax(max_x, max_y) > 0.99);
        }
    prt_camera_t cam;
    prt_err_t err = {0};
    const float flat[3] = {1, 1, 1};
    assert_int_equal(prt_camera_auto(flat, flat, 35, 10, 10, NULL, NULL, &cam, &err), PRT_ERR_ARG);
    assert_int_equal(prt_camera_auto(hi, lo, 35, 10, 10, NULL, NULL, &cam, &err), PRT_ERR_ARG);
    assert_int_equal(prt_camera_auto(lo, hi, 0, 10, 10, NULL, NULL, &cam, &err), PRT_ERR_ARG);
    /* Up parallel to the view: another axis is taken, the camera is still valid. */
    const double yview[3] = {0, 1, 0};
    assert_int_equal(prt_camera_auto(lo, hi, 35, 10, 10, yview, NULL, &cam, &err), PRT_OK);
    prt_camera_frame_t f;
    assert_int_equal(prt_camera_frame(&cam, &f, &err), PRT_OK);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sphere_image),
        cmocka_unit_test(test_camera_checks),
        cmocka_unit_test(test_auto_framing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
