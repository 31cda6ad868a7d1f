/* test_figures.c: the figures show the project's own numbers: the basis panel's pixels are the
 * sign colour of Y_l^m's closed form at each pixel's direction, the occlusion panel's bits
 * image is the vertex's bits (the nearest direction's bit), both read back from the PNG; the
 * canvas keeps images exactly and the plots put each point where their mapping says. */
#include "testutil.h"

#include "accel.h"
#include "coeffs.h"
#include "envmap.h"
#include "figure.h"
#include "mesh.h"
#include "occlusion.h"
#include "panels.h"
#include "png_io.h"
#include "sampling.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Y_l^m for l <= 3 in closed form (METHOD.md section 2, no Condon-Shortley phase). */
static double ylm_closed(int l, int m, const double d[3])
{
    double x = d[0], y = d[1], z = d[2];
    switch (l * 10 + (m + 3)) {
    case 3: return 0.5 * sqrt(1 / M_PI);
    case 12: return sqrt(3 / (4 * M_PI)) * y;
    case 13: return sqrt(3 / (4 * M_PI)) * z;
    case 14: return sqrt(3 / (4 * M_PI)) * x;
    case 21: return 0.5 * sqrt(15 / M_PI) * x * y;
    case 22: return 0.5 * sqrt(15 / M_PI) * y * z;
    case 23: return 0.25 * sqrt(5 / M_PI) * (3 * z * z - 1);
    case 24: return 0.5 * sqrt(15 / M_PI) * x * z;
    case 25: return 0.25 * sqrt(15 / M_PI) * (x * x - y * y);
    case 30: return 0.25 * sqrt(35 / (2 * M_PI)) * y * (3 * x * x - y * y);
    case 31: return 0.5 * sqrt(105 / M_PI) * x * y * z;
    case 32: return 0.25 * sqrt(21 / (2 * M_PI)) * y * (5 * z * z - 1);
    case 33: return 0.25 * sqrt(7 / M_PI) * (5 * z * z * z - 3 * z);
    case 34: return 0.25 * sqrt(21 / (2 * M_PI)) * x * (5 * z * z - 1);
    case 35: return 0.25 * sqrt(105 / M_PI) * z * (x * x - y * y);
    case 36: return 0.25 * sqrt(35 / (2 * M_PI)) * x * (x * x - 3 * y * y);
    }
    fail_msg("no closed form for l=%d m=%d", l, m);
    return NAN;
}

/* Every pixel of every sphere of the degree-3 basis figure, read from its PNG, is the sign
 * colour of the closed form (within one 8-bit step: rounding), and the background is white. */
static void test_basis_pixels(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir(), *path = tu_path(dir, "basis.png");
    prt_err_t err = {0};
    const int PW = PRT_PANEL_DEFAULT_WIDTH;
    assert_int_equal(prt_panel_basis(3, PW, path, &err), PRT_OK);
    int W, H;
    uint8_t *png = NULL;
    assert_int_equal(prt_png_read_rgb8(path, &W, &H, &png, &err), PRT_OK);
    const int S = prt_panel_sphere_size(PW);
    size_t checked = 0, positive = 0, negative = 0;
    for (int l = 0; l <= 3; l++)
        for (int m = -l; m <= l; m++) {
            int x0, y0;
            double d[3], vmax = 0;
            prt_panel_basis_cell(3, PW, l, m, &x0, &y0);
            assert_true(x0 >= 0 && y0 >= 0 && x0 + S <= W && y0 + S <= H);
            for (int py = 0; py < S; py++)
                for (int px = 0; px < S; px++)
                    if (prt_figure_sphere_dir(S, px, py, d)) vmax = fmax(vmax, fabs(ylm_closed(l, m, d)));
            for (int py = 0; py < S; py++)
                for (int px = 0; px < S; px++) {
                    const uint8_t *got = png + 3 * ((size_t)(y0 + py) * W + (size_t)(x0 + px));
                    uint8_t want[3];
                    if (prt_figure_sphere_dir(S, px, py, d)) {
                        double v = ylm_closed(l, m, d);
                        prt_figure_sign_colour(v, vmax, want);
                        if (fabs(v) > 1e-3 * vmax) *(v > 0 ? &positive : &negative) += 1;
                    } else {
                        memcpy(want, PRT_FIGURE_BACKGROUND, 3);
                    }
                    for (int c = 0; c < 3; c++)
                        if (abs((int)got[c] - (int)want[c]) > 1)
                            fail_msg("Y_%d^%d pixel (%d, %d) channel %d: %d, want %d", l, m, px,
                                     py, c, got[c], want[c]);
                    checked++;
                }
        }
    assert_int_equal(checked, 16u * S * S);
    assert_true(positive > 0 && negative > 0);
    /* The view: the disc's centre is the viewer's direction, azimuth 30, elevation 20 degrees:
     * Y_1^1 = c x is positive there and Y_1^0 = c z at the top of the disc. */
    double d[3];
    assert_true(prt_figure_sphere_dir(S, S / 2, S / 2, d));
    assert_true(fabs(d[2] - sin(20 * M_PI / 180)) < 0.02 && d[0] > 0 && d[1] > 0);
    int x0, y0;
    prt_panel_basis_cell(3, PW, 1, 1, &x0, &y0);
    const uint8_t *centre = png + 3 * ((size_t)(y0 + S / 2) * W + (size_t)(x0 + S / 2));
    assert_true(centre[0] > centre[2]); /* the positive hue */
    prt_panel_basis_cell(3, PW, 1, 0, &x0, &y0);
    const uint8_t *top = png + 3 * ((size_t)(y0 + 4) * W + (size_t)(x0 + S / 2));
    assert_true(top[0] > top[2]);
    free(png);
    tu_rmtree(dir);
}

/* The bits image of prt_panel_bits_image: each pixel is its nearest direction's class. */
static void check_bits_image(const uint8_t *img, int stride_px, int w, const prt_samples_t *dirs,
                             const uint64_t *bits, const float n[3])
{
    const int h = w / 2;
    size_t seen[3] = {0, 0, 0};
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double d[3];
            prt_envmap_latlong_dir(w, h, x + 0.5, y + 0.5, d);
            size_t best = 0;
            double bd = -2;
            for (size_t j = 0; j < dirs->count; j++) {
                const double *q = dirs->dirs + 3 * j;
                double dot = d[0] * q[0] + d[1] * q[1] + d[2] * q[2];
                if (dot > bd) bd = dot, best = j;
            }
            const double *q = dirs->dirs + 3 * best;
            int bit = (int)((bits[best / 64] >> (best % 64)) & 1u);
            int cls = bit ? 0 : q[0] * n[0] + q[1] * n[1] + q[2] * n[2] > 0 ? 1 : 2;
            const uint8_t *want = cls == 0 ? PRT_PANEL_VISIBLE : cls == 1 ? PRT_PANEL_OCCLUDED
                                                                          : PRT_PANEL_BELOW;
            seen[cls]++;
            const uint8_t *got = img + 3 * ((size_t)y * (size_t)stride_px + (size_t)x);
            if (memcmp(got, want, 3))
                fail_msg("bits pixel (%d, %d): direction %zu bit %d, colour %d %d %d", x, y, best,
                         bit, got[0], got[1], got[2]);
        }
    assert_true(seen[0] > 0 && seen[1] > 0 && seen[2] > 0);
}

/* A floor vertex under an occluder: its real bits (the occlusion kernel) and the figure's bits
 * image in the written PNG agree pixel for pixel; the approximation errors fall with the degree. */
static void test_occlusion_bits(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_mesh_t *mesh = NULL;
    prt_accel_t *accel = NULL;
    prt_samples_t s = {0};
    assert_int_equal(prt_mesh_plane_with_occluder(8, 0.5, 0.5, &mesh, &err), PRT_OK);
    assert_int_equal(prt_accel_new(PRT_ACCEL_BRUTE, mesh, &accel, &err), PRT_OK);
    assert_int_equal(prt_samples_make(PRT_PATTERN_FIBONACCI, 600, 1, &s, &err), PRT_OK);
    size_t words = prt_occlusion_stride(s.count), v = 40; /* a floor vertex near the middle */
    uint64_t *bits = calloc(words, sizeof *bits);
    prt_occlusion_job_t job;
    prt_occlusion_job_init(&job, mesh, accel, s.dirs, s.count);
    job.v0 = v, job.v1 = v + 1;
    assert_int_equal(prt_occlusion_bake(&job, bits, NULL, &err), PRT_OK);
    prt_coeffs_t *table = prt_coeffs_new(s.dirs, s.weights, s.count, 8, &err);
    assert_non_null(table);
    float *c = malloc(prt_coeffs_count(table) * sizeof *c);
    assert_int_equal(prt_coeffs_from_bits(table, bits, words, 1, PRT_SIMD_AUTO, c, &err), PRT_OK);
    double relerr[3];
    prt_panel_vertex_t pv = {v, "chosen", bits, mesh->normals + 3 * v, c, relerr};
    const char *dir = tu_tmpdir(), *path = tu_path(dir, "occlusion.png");
    const int degrees[3] = {1, 4, 8};
    assert_int_equal(prt_panel_occlusion(&s, 8, 1, &pv, 3, degrees, 160, path, &err), PRT_OK);
    assert_true(relerr[0] > relerr[1] && relerr[1] > relerr[2] && relerr[2] > 0);
    int W, H, x0, y0;
    uint8_t *png = NULL;
    assert_int_equal(prt_png_read_rgb8(path, &W, &H, &png, &err), PRT_OK);
    prt_panel_occlusion_cell(160, 0, 0, &x0, &y0);
    check_bits_image(png + 3 * ((size_t)y0 * W + (size_t)x0), W, 160, &s, bits, mesh->normals + 3 * v);
    free(png);
    free(c);
    free(bits);
    prt_coeffs_destroy(&table);
    prt_samples_free(&s);
    prt_accel_destroy(&accel);
    prt_mesh_destroy(&mesh);
    tu_rmtree(dir);
}

/* The canvas keeps an image's bytes exactly, and refuses sides out of range. */
static void test_canvas(void **state)
{
    (void)state;
    assert_null(prt_figure_new(0, 10));
    assert_null(prt_figure_new(10, PRT_FIGURE_MAX_SIDE + 1));
    prt_figure_t *fig = prt_figure_new(40, 30);
    assert_non_null(fig);
    uint8_t img[5 * 4 * 3], out[40 * 30 * 3];
    for (size_t i = 0; i < sizeof img; i++) img[i] = (uint8_t)(i * 37 + 11);
    prt_figure_image(fig, 38, 28, 5, 4, img); /* cut at the corner */
    prt_figure_image(fig, 3, 2, 5, 4, img);
    prt_figure_rgb(fig, out);
    for (int y = 0; y < 4; y++)
        assert_memory_equal(out + 3 * ((size_t)(2 + y) * 40 + 3), img + 3 * 5 * y, 15);
    assert_memory_equal(out + 3 * (28 * 40 + 38), img, 6);
    assert_int_equal(out[0], 255);
    prt_figure_destroy(&fig);
    prt_figure_destroy(&fig);
}

/* A log plot: each marker's centre pixel is its series' colour, at the documented mapping
 * (x range the points' own, y the decades around them); no point at all is refused. */
static void test_plot(void **state)
{
    (void)state;
    prt_err_t err = {0};
    const double x[3] = {1, 3, 5}, y0[3] = {1e-1, 2e-2, 1e-3}, y1[3] = {5e-2, 5e-2, 5e-2};
    prt_figure_series_t series[2] = {{"falls", 3, x, y0, false}, {"flat", 3, x, y1, false}};
    prt_figure_plot_t plot = {"title", "x", "y", true, 2, series};
    const int W = 600, H = 400;
    prt_figure_t *fig = prt_figure_new(W, H);
    assert_int_equal(prt_figure_plot(fig, 0, 0, W, H, &plot, &err), PRT_OK);
    uint8_t *rgb = malloc((size_t)W * H * 3);
    prt_figure_rgb(fig, rgb);
    double left = PRT_FIGURE_PLOT_LEFT, right = W - PRT_FIGURE_PLOT_RIGHT;
    double top = PRT_FIGURE_PLOT_TOP, bottom = H - PRT_FIGURE_PLOT_BOTTOM;
    for (int s = 0; s < 2; s++)
        for (int i = 0; i < 3; i++) {
            const double *ys = s ? y1 : y0;
            double px = left + (x[i] - 1) / 4 * (right - left);
            double py = bottom - (log10(ys[i]) + 3) / 2 * (bottom - top); /* 1e-3 .. 1e-1 */
            const uint8_t *got = rgb + 3 * ((size_t)floor(py) * W + (size_t)floor(px));
            if (memcmp(got, PRT_FIGURE_COLOURS[s], 3))
                fail_msg("series %d point %d at (%.1f, %.1f): %d %d %d", s, i, px, py, got[0],
                         got[1], got[2]);
        }
    /* The frame's left edge is dark (its corner holds the first point), the canvas outside
     * it white. */
    const uint8_t *corner = rgb + 3 * ((size_t)(top + 20) * W + (size_t)left);
    if (!(corner[0] < 80 && corner[1] < 80 && corner[2] < 80))
        fail_msg("frame pixel %d %d %d", corner[0], corner[1], corner[2]);
    assert_int_equal(rgb[0], 255);
    const double none[1] = {-1};
    prt_figure_series_t bad = {"none", 1, x, none, false};
    prt_figure_plot_t nothing = {NULL, NULL, NULL, true, 1, &bad};
    assert_int_equal(prt_figure_plot(fig, 0, 0, W, H, &nothing, &err), PRT_ERR_ARG);
    assert_int_equal(prt_figure_plot(fig, 0, 0, 100, 100, &plot, &err), PRT_ERR_ARG);
    free(rgb);
    prt_figure_destroy(&fig);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_canvas),
        cmocka_unit_test(test_plot),
        cmocka_unit_test(test_basis_pixels),
        cmocka_unit_test(test_occlusion_bits),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
