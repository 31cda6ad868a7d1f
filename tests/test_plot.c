/* test_plot.c: the line-plot renderer: PNG size and content, data at the pixels of the
 * documented axis mapping, text in its bands, log-y ticks at decades, gaps and bad input. */
#include "testutil.h"

#include "plot.h"
#include "png_io.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { W = 640, H = 400 };
static const int X0 = PRT_PLOT_MARGIN_LEFT, X1 = W - 1 - PRT_PLOT_MARGIN_RIGHT;
static const int Y0 = PRT_PLOT_MARGIN_TOP, Y1 = H - 1 - PRT_PLOT_MARGIN_BOTTOM;

/* plot.h's mapping, written out again. */
static long map_x(double x, double lo, double hi)
{
    return (long)floor(X0 + (x - lo) / (hi - lo) * (X1 - X0) + 0.5);
}

static long map_y(double y, double lo, double hi, int logy)
{
    if (logy) {
        y = log10(y);
        lo = log10(lo);
        hi = log10(hi);
    }
    return (long)floor(Y1 - (y - lo) / (hi - lo) * (Y1 - Y0) + 0.5);
}

static const uint8_t *px(const uint8_t *rgb, long x, long y)
{
    assert_true(x >= 0 && x < W && y >= 0 && y < H);
    return rgb + ((size_t)y * W + (size_t)x) * 3;
}

static int is(const uint8_t *p, const uint8_t c[3]) { return p[0] == c[0] && p[1] == c[1] && p[2] == c[2]; }

static const uint8_t BLACK[3] = {0, 0, 0}, WHITE[3] = {255, 255, 255}, GRID[3] = {225, 225, 225};

static void assert_colour(const uint8_t *rgb, long x, long y, const uint8_t c[3], const char *what)
{
    const uint8_t *p = px(rgb, x, y);
    if (!is(p, c))
        fail_msg("%s: pixel (%ld, %ld) is %d,%d,%d, expected %d,%d,%d", what, x, y, p[0], p[1],
                 p[2], c[0], c[1], c[2]);
}

/* Pixels of colour c in the rectangle [xa, xb] x [ya, yb]. */
static long count(const uint8_t *rgb, long xa, long ya, long xb, long yb, const uint8_t c[3])
{
    long n = 0;
    for (long y = ya; y <= yb; y++)
        for (long x = xa; x <= xb; x++) n += is(px(rgb, x, y), c);
    return n;
}

/* Two series on linear axes: auto x = [0, 10], y = [0, 50] (step 10). The PNG has the plot's
 * size and holds what prt_plot_render draws; each marker's centre pixel has its series'
 * colour at the mapped position; lines join the points. */
static void test_linear(void **state)
{
    (void)state;
    const double x[6] = {0, 2, 4, 6, 8, 10}, y0[6] = {10, 30, 20, 50, 40, 0};
    const double y1[4] = {5, 15, 25, 45}, x1[4] = {1, 3, 5, 7};
    prt_plot_t *p = prt_plot_new(W, H);
    assert_non_null(p);
    prt_plot_title(p, "Relative error vs degree");
    prt_plot_xlabel(p, "SH degree");
    prt_plot_ylabel(p, "error");
    prt_err_t err = {0};
    assert_int_equal(prt_plot_series(p, "diffuse", 6, x, y0, &err), PRT_OK);
    assert_int_equal(prt_plot_series(p, "specular", 4, x1, y1, &err), PRT_OK);

    uint8_t *rgb = malloc(W * H * 3);
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_OK);
    const char *dir = tu_tmpdir(), *path = tu_path(dir, "plot.png");
    assert_int_equal(prt_plot_write_png(p, path, &err), PRT_OK);
    int w = 0, h = 0;
    uint8_t *back = NULL;
    assert_int_equal(prt_png_read_rgb8(path, &w, &h, &back, &err), PRT_OK);
    assert_int_equal(w, W);
    assert_int_equal(h, H);
    assert_memory_equal(back, rgb, (size_t)W * H * 3);
    free(back);
    tu_rmtree(dir);

    for (int i = 0; i < 5; i++) /* (10, 0) is the corner, under nothing else either */
        assert_colour(rgb, map_x(x[i], 0, 10), map_y(y0[i], 0, 50, 0), PRT_PLOT_COLOURS[0], "diffuse");
    assert_colour(rgb, X1, Y1, PRT_PLOT_COLOURS[0], "diffuse at the corner");
    for (int i = 0; i < 4; i++)
        assert_colour(rgb, map_x(x1[i], 0, 10), map_y(y1[i], 0, 50, 0), PRT_PLOT_COLOURS[1], "specular");
    /* The pixel 1 px left of the point (1, 5) is the marker's (a square in series 1). */
    assert_colour(rgb, map_x(1, 0, 10) - 1, map_y(5, 0, 50, 0), PRT_PLOT_COLOURS[1], "square");
    /* Half-way from (0, 10) to (2, 30) the line passes within a pixel. */
    long mx = map_x(1, 0, 10), my = map_y(20, 0, 50, 0);
    assert_true(count(rgb, mx - 1, my - 1, mx + 1, my + 1, PRT_PLOT_COLOURS[0]) > 0);
    /* The frame, a grid line at y = 30 away from the data, white elsewhere. */
    assert_colour(rgb, X0, (Y0 + Y1) / 2, BLACK, "left frame");
    assert_colour(rgb, (X0 + X1) / 2, Y0, BLACK, "top frame");
    assert_colour(rgb, X1 - 2, map_y(30, 0, 50, 0), GRID, "grid line y = 30");
    assert_colour(rgb, X1 - 2, map_y(35, 0, 50, 0), WHITE, "between grid lines");
    /* Major ticks below the x axis at x = 0, 2, ..., 10 (step 2). */
    for (int k = 0; k <= 10; k += 2) assert_colour(rgb, map_x(k, 0, 10), Y1 + 5, BLACK, "x tick");
    assert_colour(rgb, map_x(1, 0, 10), Y1 + 5, WHITE, "no x tick at 1");

    /* Text: the title band holds black glyph pixels over the plot area, the x title's band
     * and the y title's columns too; the legend box holds both series' colours. */
    long title_px = count(rgb, X0, PRT_PLOT_TITLE_TOP, X1, PRT_PLOT_TITLE_TOP + 13, BLACK);
    assert_true(title_px > 100);
    assert_true(count(rgb, X0, Y1 + 28, X1, Y1 + 34, BLACK) > 30);
    assert_true(count(rgb, 8, Y0, 14, Y1, BLACK) > 20);
    assert_true(count(rgb, X1 - 120, Y0 + 8, X1 - 8, Y0 + 40, PRT_PLOT_COLOURS[1]) > 20);

    /* Without a title the band is white. */
    prt_plot_title(p, NULL);
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_OK);
    assert_int_equal(count(rgb, X0, PRT_PLOT_TITLE_TOP, X1, PRT_PLOT_TITLE_TOP + 13, BLACK), 0);
    /* A fixed x range moves the points. */
    assert_int_equal(prt_plot_xrange(p, 0, 20, &err), PRT_OK);
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_OK);
    assert_colour(rgb, map_x(4, 0, 20), map_y(20, 0, 50, 0), PRT_PLOT_COLOURS[0], "x range 0..20");
    free(rgb);
    prt_plot_destroy(&p);
    assert_null(p);
    prt_plot_destroy(&p);
}

/* Log y over 1e-4 .. 1: major ticks (6 px) at each decade, minor (3 px) at 2..9 times,
 * grid lines at the decades. */
static void test_logy(void **state)
{
    (void)state;
    const double x[5] = {0, 1, 2, 3, 4}, y[5] = {1e-4, 1e-3, 2e-2, 1e-1, 1};
    prt_plot_t *p = prt_plot_new(W, H);
    prt_plot_logy(p, true);
    prt_err_t err = {0};
    assert_int_equal(prt_plot_series(p, NULL, 5, x, y, &err), PRT_OK);
    uint8_t *rgb = malloc(W * H * 3);
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_OK);
    for (int i = 0; i < 5; i++)
        assert_colour(rgb, map_x(x[i], 0, 4), map_y(y[i], 1e-4, 1, 1), PRT_PLOT_COLOURS[0], "log point");
    for (int d = -4; d <= 0; d++) {
        long py = map_y(pow(10, d), 1e-4, 1, 1);
        assert_colour(rgb, X0 - 5, py, BLACK, "major tick");
        assert_colour(rgb, X0 - 6, py, BLACK, "major tick end");
        if (d > -4 && d < 0) assert_colour(rgb, X1 - 3, py, GRID, "decade grid line");
    }
    long py5 = map_y(5e-3, 1e-4, 1, 1), py3 = map_y(3e-2, 1e-4, 1, 1);
    assert_colour(rgb, X0 - 2, py5, BLACK, "minor tick 5e-3");
    assert_colour(rgb, X0 - 5, py5, WHITE, "minor tick is short");
    assert_colour(rgb, X0 - 3, py3, BLACK, "minor tick 3e-2");
    assert_colour(rgb, X1 - 3, py5, WHITE, "no grid at a minor tick");
    long pymid = map_y(pow(10, -2.5), 1e-4, 1, 1); /* between 3e-3 and 4e-3: no tick */
    assert_colour(rgb, X0 - 2, pymid, WHITE, "no tick mid-decade");

    /* Non-positive y on the log axis: those points are gaps, the range from the rest
     * (1e-2 .. 1e-1: decades -2 .. -1). */
    prt_plot_t *q = prt_plot_new(W, H);
    prt_plot_logy(q, true);
    const double yq[4] = {-1, 0, 1e-2, 1e-1};
    assert_int_equal(prt_plot_series(q, "s", 4, x, yq, &err), PRT_OK);
    assert_int_equal(prt_plot_render(q, rgb, &err), PRT_OK);
    assert_colour(rgb, map_x(2, 2, 3), Y1, PRT_PLOT_COLOURS[0], "1e-2 at the bottom left");
    assert_colour(rgb, X0 + 20, Y1 - 20, WHITE, "nothing towards x = 0");
    /* A fixed y range with lo <= 0 is refused at drawing time, not before. */
    assert_int_equal(prt_plot_yrange(q, 0, 1, &err), PRT_OK);
    assert_int_equal(prt_plot_render(q, rgb, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "lo > 0"));
    prt_plot_logy(q, false);
    assert_int_equal(prt_plot_render(q, rgb, &err), PRT_OK);
    /* Nothing positive at all. */
    prt_plot_t *z = prt_plot_new(W, H);
    prt_plot_logy(z, true);
    const double yz[2] = {0, -3};
    assert_int_equal(prt_plot_series(z, "zero", 2, x, yz, &err), PRT_OK);
    memset(rgb, 7, W * H * 3);
    assert_int_equal(prt_plot_render(z, rgb, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "y > 0"));
    assert_int_equal(rgb[0], 7); /* left as it was */
    prt_plot_destroy(&z);
    prt_plot_destroy(&q);
    prt_plot_destroy(&p);
    free(rgb);
}

/* NaN and infinite values are gaps: no marker, no line to or from them. */
static void test_gaps(void **state)
{
    (void)state;
    const double x[4] = {0, 1.3, 2.6, 3}, y[4] = {1, NAN, 3.6, 4};
    prt_plot_t *p = prt_plot_new(W, H);
    prt_err_t err = {0};
    assert_int_equal(prt_plot_series(p, NULL, 4, x, y, &err), PRT_OK);
    uint8_t *rgb = malloc(W * H * 3);
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_OK);
    /* y range: [1, 4] at step 0.5; x range [0, 3]. */
    assert_colour(rgb, map_x(0, 0, 3), map_y(1, 1, 4, 0), PRT_PLOT_COLOURS[0], "first point");
    assert_colour(rgb, map_x(2.6, 0, 3), map_y(3.6, 1, 4, 0), PRT_PLOT_COLOURS[0], "third point");
    long gx = map_x(1.3, 0, 3), gy = map_y(2.3, 1, 4, 0); /* on the segment 0-2 if it were drawn */
    assert_int_equal(count(rgb, gx - 2, gy - 2, gx + 2, gy + 2, PRT_PLOT_COLOURS[0]), 0);
    /* An infinite x is a gap too, and does not stretch the range. */
    const double xi[2] = {INFINITY, 0.5}, yi[2] = {2, 2};
    assert_int_equal(prt_plot_series(p, NULL, 2, xi, yi, &err), PRT_OK);
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_OK);
    assert_colour(rgb, map_x(0.5, 0, 3), map_y(2, 1, 4, 0), PRT_PLOT_COLOURS[1], "finite point");
    prt_plot_destroy(&p);

    /* All NaN: nothing to draw. */
    const double nan2[2] = {NAN, NAN};
    p = prt_plot_new(W, H);
    assert_int_equal(prt_plot_series(p, "nan", 2, x, nan2, &err), PRT_OK);
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "no point"));
    prt_plot_destroy(&p);
    free(rgb);
}

static void test_bad_input(void **state)
{
    (void)state;
    assert_null(prt_plot_new(PRT_PLOT_MIN_WIDTH - 1, H));
    assert_null(prt_plot_new(W, PRT_PLOT_MIN_HEIGHT - 1));
    assert_null(prt_plot_new(PRT_PLOT_MAX_SIDE + 1, H));
    prt_plot_t *p = prt_plot_new(PRT_PLOT_MIN_WIDTH, PRT_PLOT_MIN_HEIGHT);
    assert_non_null(p);
    prt_err_t err = {0};
    const double x[1] = {1}, y[1] = {1};
    assert_int_equal(prt_plot_series(p, "empty", 0, x, y, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "empty"));
    uint8_t *rgb = malloc(PRT_PLOT_MIN_WIDTH * PRT_PLOT_MIN_HEIGHT * 3);
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_ERR_ARG); /* no series */
    for (int k = 0; k < PRT_PLOT_MAX_SERIES; k++)
        assert_int_equal(prt_plot_series(p, NULL, 1, x, y, &err), PRT_OK); /* no legend over it */
    assert_int_equal(prt_plot_series(p, "one too many", 1, x, y, &err), PRT_ERR_ARG);
    assert_int_equal(prt_plot_xrange(p, 1, 1, &err), PRT_ERR_ARG);
    assert_int_equal(prt_plot_xrange(p, 0, NAN, &err), PRT_ERR_ARG);
    assert_int_equal(prt_plot_yrange(p, 2, 1, &err), PRT_ERR_ARG);
    /* One point: the zero-width ranges become [v - 1, v + 1]: the point in the middle. */
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_OK);
    int x0 = PRT_PLOT_MARGIN_LEFT, x1 = PRT_PLOT_MIN_WIDTH - 1 - PRT_PLOT_MARGIN_RIGHT;
    int y0 = PRT_PLOT_MARGIN_TOP, y1 = PRT_PLOT_MIN_HEIGHT - 1 - PRT_PLOT_MARGIN_BOTTOM;
    long cx = (long)floor(x0 + 0.5 * (x1 - x0) + 0.5), cy = (long)floor(y1 - 0.5 * (y1 - y0) + 0.5);
    const uint8_t *c = rgb + ((size_t)cy * PRT_PLOT_MIN_WIDTH + (size_t)cx) * 3;
    /* the last series' marker (a star) is drawn last */
    assert_memory_equal(c, PRT_PLOT_COLOURS[PRT_PLOT_MAX_SERIES - 1], 3);
    /* Long and odd text is cut and drawn, not refused. */
    char long_title[400];
    memset(long_title, 'W', sizeof long_title - 1);
    long_title[sizeof long_title - 1] = '\0';
    long_title[3] = '\t';
    prt_plot_title(p, long_title);
    assert_int_equal(prt_plot_render(p, rgb, &err), PRT_OK);
    assert_int_equal(prt_plot_write_png(p, "/nonexistent-dir/plot.png", &err), PRT_ERR_IO);
    assert_non_null(strstr(err.msg, "/nonexistent-dir/plot.png"));
    free(rgb);
    prt_plot_destroy(&p);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_linear),
        cmocka_unit_test(test_logy),
        cmocka_unit_test(test_gaps),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
