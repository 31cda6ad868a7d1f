/* test_envmap.c: the lat-long environment map: the pixel/direction convention, exact values
 * at pixel centres, bilinear interpolation, the azimuth seam, the poles, luminance, grey
 * maps, ownership, and the real world maps in data/. */
#include "testutil.h"

#include "envmap.h"
#include "sh.h"

#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const double PI = 3.14159265358979323846;

static void dir_of(double t, double p, double d[3])
{
    d[0] = sin(t) * cos(p);
    d[1] = sin(t) * sin(p);
    d[2] = cos(t);
}

/* A W x H RGB image with pixel (x, y) = (z, x, y) of its centre's direction. */
static prt_image_t xyz_image(int W, int H)
{
    prt_image_t img = {W, H, 3, malloc(sizeof(float) * 3 * (size_t)W * H)};
    assert_non_null(img.pixels);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double d[3];
            prt_envmap_latlong_dir(W, H, x + 0.5, y + 0.5, d);
            float *p = img.pixels + 3 * ((size_t)y * W + x);
            p[0] = (float)d[2], p[1] = (float)d[0], p[2] = (float)d[1];
        }
    return img;
}

/* A W x H RGB image with pixel (x, y) = (x, y, x + 100 y): every pixel distinct. */
static prt_image_t index_image(int W, int H)
{
    prt_image_t img = {W, H, 3, malloc(sizeof(float) * 3 * (size_t)W * H)};
    assert_non_null(img.pixels);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            float *p = img.pixels + 3 * ((size_t)y * W + x);
            p[0] = (float)x, p[1] = (float)y, p[2] = (float)(x + 100 * y);
        }
    return img;
}

/* The convention in the header: column 0 starts at p = 0 (+x), row 0 at the top (+z),
 * centres at (x + 0.5, y + 0.5), and the coordinates invert the directions. */
static void test_convention(void **state)
{
    (void)state;
    const int W = 64, H = 32;
    double d[3], u, v;
    prt_envmap_latlong_dir(W, H, 0, 0, d); /* the corner is the north pole */
    assert_true(fabs(d[0]) < 1e-15 && fabs(d[1]) < 1e-15 && d[2] == 1);
    prt_envmap_latlong_dir(W, H, 0, H / 2.0, d); /* the left edge at the equator is -x */
    assert_true(fabs(d[0] + 1) < 1e-15 && fabs(d[1]) < 1e-15 && fabs(d[2]) < 1e-15);
    prt_envmap_latlong_dir(W, H, W / 4.0, H / 2.0, d); /* a quarter of the way is +y */
    assert_true(fabs(d[0]) < 1e-15 && fabs(d[1] - 1) < 1e-15 && fabs(d[2]) < 1e-15);
    prt_envmap_latlong_dir(W, H, W / 2.0, H / 2.0, d); /* the middle is +x */
    assert_true(fabs(d[0] - 1) < 1e-15 && fabs(d[1]) < 1e-15 && fabs(d[2]) < 1e-15);
    prt_envmap_latlong_dir(W, H, 3 * W / 4.0, H / 2.0, d); /* then -y: to the right of +x */
    assert_true(fabs(d[0]) < 1e-15 && fabs(d[1] + 1) < 1e-15 && fabs(d[2]) < 1e-15);
    prt_envmap_latlong_dir(W, H, 5, H, d); /* the bottom edge is the south pole */
    assert_true(fabs(d[2] + 1) < 1e-15);
    /* Centre of pixel (x, y) is at t = pi (y + 0.5)/H, p = pi - 2 pi (x + 0.5)/W. */
    prt_envmap_latlong_dir(W, H, 10.5, 3.5, d);
    double e[3];
    dir_of(PI * 3.5 / H, PI - 2 * PI * 10.5 / W, e);
    for (int i = 0; i < 3; i++) assert_true(fabs(d[i] - e[i]) < 1e-15);

    for (double uu = 0.01; uu < W; uu += 0.37)
        for (double vv = 0.013; vv < H; vv += 0.29) {
            prt_envmap_latlong_dir(W, H, uu, vv, d);
            prt_envmap_latlong_coords(W, H, d, &u, &v);
            assert_true(fabs(u - uu) < 1e-11 && fabs(v - vv) < 1e-11);
        }
    /* Not unit length, zero, non-finite. */
    double far[3] = {0, -7, 0}; /* p = -pi / 2, t = pi / 2 */
    prt_envmap_latlong_coords(W, H, far, &u, &v);
    assert_true(fabs(u - 48) < 1e-12 && fabs(v - 16) < 1e-12);
    double zero[3] = {0, 0, 0}, bad[3] = {NAN, 1, 0};
    prt_envmap_latlong_coords(W, H, zero, &u, &v); /* +z: the pole, at the middle column */
    assert_true(u == W / 2 && v == 0);
    prt_envmap_latlong_coords(W, H, bad, &u, &v);
    assert_true(u == W / 2 && v == 0);
    /* Just past p = -pi (the left edge) wraps into [0, W). */
    double below[3] = {-1, -1e-300, 0};
    prt_envmap_latlong_coords(W, H, below, &u, &v);
    assert_true(u >= 0 && u < W);
}

/* Sampling at every pixel centre returns the stored value bit for bit, and pixel_dir is
 * that centre. */
static void test_exact_at_centres(void **state)
{
    (void)state;
    const int sizes[][2] = {{64, 32}, {7, 3}, {1024, 512}, {1, 1}};
    for (size_t k = 0; k < 4; k++) {
        int W = sizes[k][0], H = sizes[k][1];
        prt_image_t img = xyz_image(W, H);
        float *copy = malloc(sizeof(float) * 3 * (size_t)W * H);
        memcpy(copy, img.pixels, sizeof(float) * 3 * (size_t)W * H);
        prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
        assert_non_null(map);
        assert_null(img.pixels); /* ownership taken */
        assert_int_equal(prt_envmap_width(map), W);
        assert_int_equal(prt_envmap_height(map), H);
        assert_int_equal(prt_envmap_mapping(map), PRT_ENV_LATLONG);
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++) {
                double d[3], e[3];
                prt_envmap_pixel_dir(map, x, y, d);
                prt_envmap_latlong_dir(W, H, x + 0.5, y + 0.5, e);
                assert_memory_equal(d, e, sizeof d);
                float rgb[3];
                prt_envmap_sample(map, d, rgb);
                const float *want = copy + 3 * ((size_t)y * W + x);
                if (rgb[0] != want[0] || rgb[1] != want[1] || rgb[2] != want[2])
                    fail_msg("%d x %d map, pixel (%d, %d): %.9g %.9g %.9g != %.9g %.9g %.9g", W, H,
                             x, y, rgb[0], rgb[1], rgb[2], want[0], want[1], want[2]);
                /* Scaled directions are the same direction. */
                double s[3] = {3 * d[0], 3 * d[1], 3 * d[2]};
                prt_envmap_sample(map, s, rgb);
                assert_true(rgb[0] == want[0] && rgb[1] == want[1] && rgb[2] == want[2]);
            }
        free(copy);
        prt_envmap_destroy(&map);
        assert_null(map);
        prt_envmap_destroy(&map); /* twice is safe */
    }
}

/* Exact even where a tiny value sits next to a huge one (a sun beside a dark sky), where the
 * rounding of the trigonometry alone, times the neighbour's value, exceeds the tiny value's
 * float precision. */
static void test_exact_beside_a_sun(void **state)
{
    (void)state;
    const int W = 1024, H = 512;
    prt_image_t img = {W, H, 1, malloc(sizeof(float) * W * H)};
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++)
            img.pixels[y * W + x] = (x + y) % 2 ? 32000.0f : 1.2345e-4f * (1 + (x % 7));
    float *copy = malloc(sizeof(float) * W * H);
    memcpy(copy, img.pixels, sizeof(float) * W * H);
    prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
    size_t wrong = 0;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double d[3];
            float rgb[3];
            prt_envmap_pixel_dir(map, x, y, d);
            prt_envmap_sample(map, d, rgb);
            wrong += rgb[0] != copy[y * W + x];
        }
    assert_int_equal(wrong, 0);
    prt_envmap_destroy(&map);
    free(copy);
}

static void sample_uv(const prt_envmap_t *map, double u, double v, float rgb[3])
{
    double d[3];
    prt_envmap_latlong_dir(prt_envmap_width(map), prt_envmap_height(map), u, v, d);
    prt_envmap_sample(map, d, rgb);
}

/* Midway between two centres gives their average; at other fractions the bilinear blend
 * of the four neighbours. */
static void test_bilinear(void **state)
{
    (void)state;
    const int W = 16, H = 8;
    prt_image_t img = index_image(W, H);
    prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
    float rgb[3];
    /* Between columns 3 and 4 of row 2 (the centres are at u = 3.5 and 4.5). */
    sample_uv(map, 4.0, 2.5, rgb);
    assert_float_equal(rgb[0], 3.5, 1e-6);
    assert_float_equal(rgb[1], 2.0, 1e-6);
    assert_float_equal(rgb[2], 203.5, 1e-5);
    /* Between rows 2 and 3 of column 5. */
    sample_uv(map, 5.5, 3.0, rgb);
    assert_float_equal(rgb[0], 5.0, 1e-6);
    assert_float_equal(rgb[1], 2.5, 1e-6);
    assert_float_equal(rgb[2], 255.0, 1e-5);
    /* The middle of four centres. */
    sample_uv(map, 8.0, 5.0, rgb);
    assert_float_equal(rgb[0], 7.5, 1e-6);
    assert_float_equal(rgb[1], 4.5, 1e-6);
    /* A general point: fx = 0.25, fy = 0.7 from pixel (2, 1); the image is bilinear in
     * (x, y) itself, so the blend reproduces the coordinates. */
    sample_uv(map, 2.75, 2.2, rgb);
    assert_float_equal(rgb[0], 2.25, 1e-6);
    assert_float_equal(rgb[1], 1.7, 1e-6);
    assert_float_equal(rgb[2], 2.25 + 170.0, 1e-5);
    prt_envmap_destroy(&map);

    /* A smooth function: the bilinear error of z = cos t is below (pi/H)^2 / 8 at any
     * direction. */
    const int W2 = 128, H2 = 64;
    img = xyz_image(W2, H2);
    map = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
    double worst = 0;
    for (int k = 0; k < 5000; k++) {
        double t = PI * (k * 0.6180339887498949 - floor(k * 0.6180339887498949));
        double p = 2 * PI * (k * 0.7548776662466927 - floor(k * 0.7548776662466927));
        double d[3];
        dir_of(t, p, d);
        prt_envmap_sample(map, d, rgb);
        if (t > PI * 0.5 / H2 && t < PI - PI * 0.5 / H2) /* inside the clamped caps */
            worst = fmax(worst, fabs(rgb[0] - d[2]));
    }
    assert_true(worst < (PI / H2) * (PI / H2) / 8 + 1e-6);
    prt_envmap_destroy(&map);
}

/* Across the seam at p = pi (the left and right edges) the columns W-1 and 0 blend; the poles clamp to the first and
 * last rows. */
static void test_seam_and_poles(void **state)
{
    (void)state;
    const int W = 16, H = 8;
    prt_image_t img = index_image(W, H);
    prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
    float rgb[3];
    /* p = pi exactly: halfway between column 15 (u = 15.5) and column 0 (u = 0.5). */
    double d[3];
    dir_of(PI * 4.5 / H, PI, d);
    prt_envmap_sample(map, d, rgb);
    assert_float_equal(rgb[0], 7.5, 1e-6);
    assert_float_equal(rgb[1], 4.0, 1e-6);
    /* Slightly before and after the seam: 3/4 - 1/4 blends, the same from either side. */
    dir_of(PI * 4.5 / H, PI + 2 * PI * 0.25 / W, d); /* u = W - 0.25 */
    prt_envmap_sample(map, d, rgb);
    assert_float_equal(rgb[0], 0.75 * 15 + 0.25 * 0, 1e-5);
    dir_of(PI * 4.5 / H, PI - 2 * PI * 0.25 / W, d); /* u = 0.25 */
    prt_envmap_sample(map, d, rgb);
    assert_float_equal(rgb[0], 0.25 * 15 + 0.75 * 0, 1e-5);
    /* Continuity: just either side of p = pi agree. */
    float a[3], b[3];
    dir_of(1.0, PI - 1e-12, d);
    prt_envmap_sample(map, d, a);
    dir_of(1.0, PI + 1e-12, d);
    prt_envmap_sample(map, d, b);
    for (int c = 0; c < 3; c++) assert_float_equal(a[c], b[c], 1e-6);

    /* Above the centre of row 0 and below that of row H-1 only the row counts. */
    sample_uv(map, 6.5, 0.2, rgb);
    assert_true(rgb[0] == 6 && rgb[1] == 0);
    sample_uv(map, 6.5, H - 0.1, rgb);
    assert_true(rgb[0] == 6 && rgb[1] == H - 1);
    double up[3] = {0, 0, 1}, down[3] = {0, 0, -5};
    prt_envmap_sample(map, up, rgb);
    assert_float_equal(rgb[1], 0, 0);
    prt_envmap_sample(map, down, rgb);
    assert_float_equal(rgb[1], H - 1, 0);
    /* Zero and non-finite directions are +z, and do not crash. */
    double zero[3] = {0, 0, 0}, bad[3] = {INFINITY, NAN, 0};
    prt_envmap_sample(map, zero, rgb);
    assert_float_equal(rgb[1], 0, 0);
    prt_envmap_sample(map, bad, rgb);
    assert_float_equal(rgb[1], 0, 0);
    prt_envmap_destroy(&map);
}

/* prt_envmap_sample_nearest: anywhere inside a pixel's cell (corners included, rotated or
 * not, lat-long and probe) it is that pixel's value, unblended. */
static void test_sample_nearest(void **state)
{
    (void)state;
    const int W = 16, H = 8;
    for (int rot = 0; rot < 2; rot++) {
        prt_image_t img = index_image(W, H);
        prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
        if (rot) prt_envmap_set_rotation(map, 30, -20, 10);
        double R[9];
        prt_envmap_rotation(map, R);
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++)
                for (int k = 0; k < 5; k++) {
                    const double fu[5] = {0.5, 0.02, 0.98, 0.02, 0.98}, fv[5] = {0.5, 0.02, 0.02, 0.98, 0.98};
                    double m[3], d[3];
                    prt_envmap_latlong_dir(W, H, x + fu[k], y + fv[k], m);
                    for (int i = 0; i < 3; i++) d[i] = R[3 * i] * m[0] + R[3 * i + 1] * m[1] + R[3 * i + 2] * m[2];
                    float rgb[3];
                    prt_envmap_sample_nearest(map, d, rgb);
                    if (rgb[0] != x || rgb[1] != y) fail_msg("cell (%d, %d) point %d: %g %g", x, y, k, rgb[0], rgb[1]);
                }
        prt_envmap_destroy(&map);
    }
    const int S = 9;
    prt_image_t img = index_image(S, S);
    prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_PROBE);
    double d[3];
    float rgb[3];
    prt_envmap_probe_dir(S, 4.9, 3.1, d);
    prt_envmap_sample_nearest(map, d, rgb);
    assert_true(rgb[0] == 4 && rgb[1] == 3);
    prt_envmap_destroy(&map);
}

static prt_envmap_t *constant_map(int channels, const float *value)
{
    prt_image_t img = {8, 4, channels, malloc(sizeof(float) * 32 * channels)};
    for (int i = 0; i < 32; i++)
        for (int c = 0; c < channels; c++) img.pixels[i * channels + c] = value[c];
    return prt_envmap_from_image(&img, PRT_ENV_LATLONG);
}

/* Rec. 709 weights, and grey and RGBA maps. */
static void test_luminance_and_channels(void **state)
{
    (void)state;
    const double d[3] = {0.3, -0.4, 0.5};
    const float red[3] = {1, 0, 0}, green[3] = {0, 1, 0}, blue[3] = {0, 0, 1}, mix[3] = {2, 3, 5};
    prt_envmap_t *m = constant_map(3, red);
    assert_float_equal(prt_envmap_luminance(m, d), 0.2126, 1e-12);
    prt_envmap_destroy(&m);
    m = constant_map(3, green);
    assert_float_equal(prt_envmap_luminance(m, d), 0.7152, 1e-12);
    prt_envmap_destroy(&m);
    m = constant_map(3, blue);
    assert_float_equal(prt_envmap_luminance(m, d), 0.0722, 1e-12);
    prt_envmap_destroy(&m);
    m = constant_map(3, mix);
    assert_float_equal(prt_envmap_luminance(m, d), 2 * 0.2126 + 3 * 0.7152 + 5 * 0.0722, 1e-12);
    prt_envmap_destroy(&m);

    const float grey[1] = {0.75f};
    m = constant_map(1, grey);
    float rgb[3];
    prt_envmap_sample(m, d, rgb);
    assert_true(rgb[0] == 0.75f && rgb[1] == 0.75f && rgb[2] == 0.75f);
    assert_float_equal(prt_envmap_luminance(m, d), 0.75, 1e-12); /* the weights sum to 1 */
    prt_envmap_destroy(&m);

    const float rgba[4] = {1, 2, 3, 0.5f};
    m = constant_map(4, rgba);
    prt_envmap_sample(m, d, rgb);
    assert_true(rgb[0] == 1 && rgb[1] == 2 && rgb[2] == 3);
    prt_envmap_destroy(&m);
}

/* from_image refuses what is not an image, and frees it all the same. */
static void test_from_image_refusals(void **state)
{
    (void)state;
    prt_image_t img = {4, 2, 2, malloc(sizeof(float) * 16)};
    assert_null(prt_envmap_from_image(&img, PRT_ENV_LATLONG));
    assert_null(img.pixels);
    img = (prt_image_t){0, 2, 3, malloc(sizeof(float) * 6)};
    assert_null(prt_envmap_from_image(&img, PRT_ENV_LATLONG));
    assert_null(img.pixels);
    img = (prt_image_t){4, 2, 3, malloc(sizeof(float) * 24)};
    assert_null(prt_envmap_from_image(&img, (prt_env_mapping_t)7));
    assert_null(img.pixels);
    img = (prt_image_t){0};
    assert_null(prt_envmap_from_image(&img, PRT_ENV_LATLONG));
    prt_image_free(&img);
}

/* Loading from EXR: a map written from a function of direction samples back exactly at the
 * centres; a Y map is grey; a missing file is PRT_ERR_IO naming it. */
static void test_load(void **state)
{
    (void)state;
    char dir[256];
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    char path[512];
    const int W = 48, H = 24;
    prt_image_t img = xyz_image(W, H);
    float *planes[3];
    for (int c = 0; c < 3; c++) {
        planes[c] = malloc(sizeof(float) * W * H);
        for (int i = 0; i < W * H; i++) planes[c][i] = img.pixels[3 * i + c];
    }
    const char *names[] = {"R", "G", "B"};
    snprintf(path, sizeof path, "%s/xyz.exr", dir);
    prt_err_t err = {0};
    assert_int_equal(prt_exr_write(path, W, H, 3, names, (const float *const *)planes, &err), PRT_OK);
    prt_envmap_t *map = NULL;
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_OK);
    /* The file's negative values (half of z, x, y are) are loaded as 0 and counted. */
    size_t negatives = 0;
    for (int i = 0; i < 3 * W * H; i++) negatives += img.pixels[i] < 0;
    assert_true(negatives > 0);
    assert_int_equal(prt_envmap_clamped_count(map), negatives);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double d[3];
            float rgb[3], want[3];
            prt_envmap_pixel_dir(map, x, y, d);
            prt_envmap_sample(map, d, rgb);
            for (int c = 0; c < 3; c++) want[c] = fmaxf(img.pixels[3 * (y * W + x) + c], 0.0f);
            assert_memory_equal(rgb, want, sizeof rgb);
        }
    prt_envmap_destroy(&map);

    snprintf(path, sizeof path, "%s/y.exr", dir);
    assert_int_equal(prt_exr_write(path, W, H, 1, (const char *[]){"Y"}, (const float *const *)planes, &err), PRT_OK);
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_OK);
    double d[3];
    float rgb[3];
    prt_envmap_pixel_dir(map, 5, 7, d);
    prt_envmap_sample(map, d, rgb);
    assert_true(rgb[0] == fmaxf(planes[0][7 * W + 5], 0.0f) && rgb[1] == rgb[0] && rgb[2] == rgb[0]);
    prt_envmap_destroy(&map);

    snprintf(path, sizeof path, "%s/missing.exr", dir);
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_ERR_IO);
    assert_null(map);
    assert_non_null(strstr(err.msg, path));
    snprintf(path, sizeof path, "%s/xyz.exr", dir);
    assert_int_equal(prt_envmap_load(path, (prt_env_mapping_t)7, &map, &err), PRT_ERR_ARG);
    assert_null(map);

    for (int c = 0; c < 3; c++) free(planes[c]);
    prt_image_free(&img);
    tu_rmtree(dir);
}

/* A real world map: loads, samples the stored pixels at their centres, and its mean
 * luminance over the sphere (equal-area quadrature) is positive and finite. */
static void test_real_map(void **state)
{
    (void)state;
    const char *path = tu_data_path("studio.exr");
    if (!path || access(path, R_OK) != 0) skip();
    prt_image_t img = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_OK);
    prt_envmap_t *map = NULL;
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_OK);
    assert_int_equal(prt_envmap_width(map), img.width);
    assert_int_equal(prt_envmap_height(map), img.height);
    for (int y = 0; y < img.height; y += 7)
        for (int x = 0; x < img.width; x += 13) {
            double d[3];
            float rgb[3];
            prt_envmap_pixel_dir(map, x, y, d);
            prt_envmap_sample(map, d, rgb);
            assert_memory_equal(rgb, img.pixels + 3 * ((size_t)y * img.width + x), sizeof rgb);
        }
    const int n = 200;
    double sum = 0;
    for (int k = 1; k <= n; k++)
        for (int l = 0; l < n; l++) {
            double ct = 1 - (2.0 * k - 1) / n, st = sqrt(1 - ct * ct), p = 2 * PI * l / n;
            double d[3] = {st * cos(p), st * sin(p), ct};
            sum += prt_envmap_luminance(map, d);
        }
    double mean = sum / ((double)n * n);
    print_message("studio.exr: mean luminance over the sphere %.6g\n", mean);
    assert_true(isfinite(mean) && mean > 0);
    prt_envmap_destroy(&map);
    prt_image_free(&img);
}

/* ---- formats by content ---- */

/* The file's first bytes, not its name, choose the reader; other content and empty files
 * are PRT_ERR_FORMAT naming the file. */
static void test_format_dispatch(void **state)
{
    (void)state;
    char dir[256];
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    prt_err_t err = {0};
    prt_env_format_t fmt;
    /* A Radiance file called .exr and a PFM file without an extension. */
    const char *hdr_path = tu_path(dir, "really-hdr.exr");
    const unsigned char hdr[] = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 2\n"
                                "\x80\x40\x20\x81" "\x00\x00\x00\x00";
    tu_write_file(hdr_path, hdr, sizeof hdr - 1);
    assert_int_equal(prt_envmap_sniff(hdr_path, &fmt, &err), PRT_OK);
    assert_int_equal(fmt, PRT_ENV_FORMAT_RGBE);
    prt_envmap_t *map = NULL;
    assert_int_equal(prt_envmap_load(hdr_path, PRT_ENV_LATLONG, &map, &err), PRT_OK);
    assert_int_equal(prt_envmap_width(map), 2);
    assert_int_equal(prt_envmap_height(map), 1);
    float rgb[3];
    double d[3];
    prt_envmap_pixel_dir(map, 0, 0, d);
    prt_envmap_sample(map, d, rgb); /* (128, 64, 32) * 2^(129 - 136) */
    assert_true(rgb[0] == 1.0f && rgb[1] == 0.5f && rgb[2] == 0.25f);
    prt_envmap_destroy(&map);

    const char *pfm_path = tu_path(dir, "noext");
    const unsigned char pfm[] = "Pf\n1 1\n-1.0\n\x00\x00\xc0\x3f"; /* 1.5, little-endian */
    tu_write_file(pfm_path, pfm, sizeof pfm - 1);
    assert_int_equal(prt_envmap_sniff(pfm_path, &fmt, &err), PRT_OK);
    assert_int_equal(fmt, PRT_ENV_FORMAT_PFM);
    assert_int_equal(prt_envmap_load(pfm_path, PRT_ENV_PROBE, &map, &err), PRT_OK);
    prt_envmap_sample(map, d, rgb);
    assert_true(rgb[0] == 1.5f && rgb[1] == 1.5f && rgb[2] == 1.5f);
    prt_envmap_destroy(&map);

    const char *txt = tu_path(dir, "map.hdr");
    tu_write_file(txt, "hello, world\n", 13);
    assert_int_equal(prt_envmap_sniff(txt, &fmt, &err), PRT_OK);
    assert_int_equal(fmt, PRT_ENV_FORMAT_UNKNOWN);
    assert_int_equal(prt_envmap_load(txt, PRT_ENV_LATLONG, &map, &err), PRT_ERR_FORMAT);
    assert_null(map);
    assert_non_null(strstr(err.msg, txt));
    assert_non_null(strstr(err.msg, "not an OpenEXR, Radiance (.hdr) or PFM file"));
    const char *empty = tu_path(dir, "empty.exr");
    tu_write_file(empty, "", 0);
    assert_int_equal(prt_envmap_load(empty, PRT_ENV_LATLONG, &map, &err), PRT_ERR_FORMAT);
    assert_int_equal(prt_envmap_sniff(tu_path(dir, "missing"), &fmt, &err), PRT_ERR_IO);

    /* NaN and inf are refused with the pixel; PFM row 0 in the file is the bottom. */
    const char *nan_path = tu_path(dir, "nan.pfm");
    const unsigned char nanpfm[] = "Pf\n2 2\n-1\n"
                                   "\x00\x00\x80\x3f" "\x00\x00\xc0\x7f"  /* bottom: 1, NaN */
                                   "\x00\x00\x80\x3f" "\x00\x00\x80\x3f"; /* top: 1, 1 */
    tu_write_file(nan_path, nanpfm, sizeof nanpfm - 1);
    assert_int_equal(prt_envmap_load(nan_path, PRT_ENV_LATLONG, &map, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "pixel (1, 1) channel Y is NaN"));
    const char *inf_path = tu_path(dir, "inf.pfm");
    const unsigned char infpfm[] = "PF\n1 1\n1\n" "\x3f\x80\x00\x00" "\x7f\x80\x00\x00"
                                   "\x3f\x80\x00\x00"; /* big-endian 1, inf, 1 */
    tu_write_file(inf_path, infpfm, sizeof infpfm - 1);
    assert_int_equal(prt_envmap_load(inf_path, PRT_ENV_LATLONG, &map, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "pixel (0, 0) channel G is infinite"));
    /* Non-square probe. */
    assert_int_equal(prt_envmap_load(hdr_path, PRT_ENV_PROBE, &map, &err), PRT_ERR_UNSUPPORTED);
    assert_non_null(strstr(err.msg, "square"));
    tu_rmtree(dir);
}

static void test_parse_names(void **state)
{
    (void)state;
    prt_env_mapping_t m = PRT_ENV_LATLONG;
    prt_err_t err = {0};
    assert_int_equal(prt_envmap_parse_mapping("probe", &m, &err), PRT_OK);
    assert_int_equal(m, PRT_ENV_PROBE);
    assert_int_equal(prt_envmap_parse_mapping("latlong", &m, &err), PRT_OK);
    assert_int_equal(m, PRT_ENV_LATLONG);
    assert_int_equal(prt_envmap_parse_mapping("cube", &m, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "latlong or probe"));
    assert_int_equal(prt_envmap_parse_mapping(NULL, &m, &err), PRT_ERR_ARG);
    assert_string_equal(prt_envmap_mapping_name(PRT_ENV_PROBE), "probe");
    assert_string_equal(prt_envmap_mapping_name(PRT_ENV_LATLONG), "latlong");
    assert_string_equal(prt_envmap_mapping_name((prt_env_mapping_t)9), "unknown");

    double r[3] = {7, 7, 7};
    assert_int_equal(prt_envmap_parse_rotation("10,20.5,-30", r, &err), PRT_OK);
    assert_true(r[0] == 10 && r[1] == 20.5 && r[2] == -30);
    assert_int_equal(prt_envmap_parse_rotation(" 90 ", r, &err), PRT_OK);
    assert_true(r[0] == 90 && r[1] == 0 && r[2] == 0);
    assert_int_equal(prt_envmap_parse_rotation("1 , 2", r, &err), PRT_OK);
    assert_true(r[0] == 1 && r[1] == 2 && r[2] == 0);
    const char *bad[] = {"", "a", "1,,2", "1,2,3,4", "1,2,", "nan", "1,inf", "1;2", "1e999"};
    for (size_t k = 0; k < sizeof bad / sizeof *bad; k++) {
        r[0] = r[1] = r[2] = 5;
        assert_int_equal(prt_envmap_parse_rotation(bad[k], r, &err), PRT_ERR_ARG);
        assert_true(r[0] == 5 && r[1] == 5 && r[2] == 5);
        assert_non_null(strstr(err.msg, "bad rotation"));
    }
    assert_int_equal(prt_envmap_parse_rotation(NULL, r, &err), PRT_ERR_ARG);
}

/* ---- the probe mapping ---- */

static void assert_dir(const double d[3], double x, double y, double z, double tol)
{
    if (fabs(d[0] - x) > tol || fabs(d[1] - y) > tol || fabs(d[2] - z) > tol)
        fail_msg("direction (%.17g, %.17g, %.17g), expected (%g, %g, %g)", d[0], d[1], d[2], x,
                 y, z);
}

/* The documented axes: the centre is world +x, halfway up is +z (up), halfway right is -y,
 * halfway left +y, the rim +x's opposite -x; coords invert dir inside the disc. */
static void test_probe_convention(void **state)
{
    (void)state;
    const int S = 64;
    double d[3], u, v;
    prt_envmap_probe_dir(S, S / 2.0, S / 2.0, d);
    assert_dir(d, 1, 0, 0, 0);
    prt_envmap_probe_dir(S, S / 2.0, S / 4.0, d); /* 90 degrees from the centre, upwards */
    assert_dir(d, 0, 0, 1, 1e-15);
    prt_envmap_probe_dir(S, 3 * S / 4.0, S / 2.0, d);
    assert_dir(d, 0, -1, 0, 1e-15);
    prt_envmap_probe_dir(S, S / 4.0, S / 2.0, d);
    assert_dir(d, 0, 1, 0, 1e-15);
    prt_envmap_probe_dir(S, S / 2.0, 3 * S / 4.0, d);
    assert_dir(d, 0, 0, -1, 1e-15);
    prt_envmap_probe_dir(S, S, S / 2.0, d); /* the rim */
    assert_dir(d, -1, 0, 0, 1e-15);
    prt_envmap_probe_dir(S, 0, 0, d); /* a corner, outside: the nearest rim point */
    assert_dir(d, -1, 0, 0, 1e-15);
    /* Debevec's formula directly: probe-frame D = (-world y, world z, world x). */
    const double w[3] = {0.3, -0.5, 0.6};
    prt_envmap_probe_coords(S, w, &u, &v);
    double n = sqrt(0.09 + 0.25 + 0.36), Da = 0.5 / n, Db = 0.6 / n, Dc = 0.3 / n;
    double r = acos(Dc) / (PI * sqrt(Da * Da + Db * Db));
    assert_float_equal(u, (Da * r + 1) * S / 2, 1e-12);
    assert_float_equal(v, (1 - Db * r) * S / 2, 1e-12);
    /* Lat-long's middle column at the equator is the probe's centre. */
    prt_envmap_latlong_dir(2 * S, S, S, S / 2.0, d);
    prt_envmap_probe_coords(S, d, &u, &v);
    assert_float_equal(u, S / 2.0, 1e-12);
    assert_float_equal(v, S / 2.0, 1e-12);
    double minusx[3] = {-1, 0, 0}, zero[3] = {0, 0, 0}, bad[3] = {NAN, 0, 0};
    prt_envmap_probe_coords(S, minusx, &u, &v);
    assert_true(u == S && v == S / 2.0);
    prt_envmap_probe_coords(S, zero, &u, &v); /* +z */
    assert_float_equal(u, S / 2.0, 1e-12);
    assert_float_equal(v, S / 4.0, 1e-12);
    prt_envmap_probe_coords(S, bad, &u, &v);
    assert_float_equal(v, S / 4.0, 1e-12);

    /* Inverse to each other everywhere inside the disc (away from the rim, where the
     * whole circle is one direction). */
    double worst = 0;
    for (double uu = 0.05; uu < S; uu += 0.61)
        for (double vv = 0.07; vv < S; vv += 0.53) {
            double X = 2 * uu / S - 1, Y = 1 - 2 * vv / S;
            if (X * X + Y * Y > 0.995 * 0.995) continue;
            prt_envmap_probe_dir(S, uu, vv, d);
            assert_float_equal(d[0] * d[0] + d[1] * d[1] + d[2] * d[2], 1, 1e-14);
            prt_envmap_probe_coords(S, d, &u, &v);
            worst = fmax(worst, fmax(fabs(u - uu), fabs(v - vv)));
        }
    assert_true(worst < 1e-9);
}

/* A probe map: pixel_dir and coords inverse for every used pixel, sampling exact at their
 * centres, the used pixels are those inside the disc, about pi S^2 / 4 of them. */
static void test_probe_pixels(void **state)
{
    (void)state;
    const int sizes[] = {65, 64, 3, 1};
    for (size_t k = 0; k < 4; k++) {
        const int S = sizes[k];
        prt_image_t img = index_image(S, S);
        float *copy = malloc(sizeof(float) * 3 * (size_t)S * S);
        memcpy(copy, img.pixels, sizeof(float) * 3 * (size_t)S * S);
        prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_PROBE);
        assert_non_null(map);
        assert_int_equal(prt_envmap_mapping(map), PRT_ENV_PROBE);
        size_t used = 0;
        for (int y = 0; y < S; y++)
            for (int x = 0; x < S; x++) {
                double X = (2.0 * x + 1) / S - 1, Y = 1 - (2.0 * y + 1) / S;
                int in = X * X + Y * Y <= 1;
                assert_int_equal(prt_envmap_pixel_used(map, x, y), in);
                if (!in) continue;
                used++;
                double d[3], u, v;
                prt_envmap_pixel_dir(map, x, y, d);
                prt_envmap_probe_coords(S, d, &u, &v);
                if (X * X + Y * Y < 0.99)
                    assert_true(fabs(u - (x + 0.5)) < 1e-9 && fabs(v - (y + 0.5)) < 1e-9);
                float rgb[3];
                prt_envmap_sample(map, d, rgb);
                const float *want = copy + 3 * ((size_t)y * S + x);
                if (rgb[0] != want[0] || rgb[1] != want[1] || rgb[2] != want[2])
                    fail_msg("probe %d, pixel (%d, %d): %g %g != %g %g", S, x, y, rgb[0], rgb[1],
                             want[0], want[1]);
            }
        if (S == 65) assert_true(fabs((double)used - PI * S * S / 4) < 2 * S);
        if (S == 65) { /* the centre pixel of an odd probe is world +x */
            double d[3];
            prt_envmap_pixel_dir(map, 32, 32, d);
            assert_dir(d, 1, 0, 0, 0);
        }
        /* Sampling anywhere uses pixels inside the disc only (the outside ones are set to
         * a huge value, which must never show). */
        free(copy);
        prt_envmap_destroy(&map);
    }
    const int S = 16;
    prt_image_t img = {S, S, 1, malloc(sizeof(float) * S * S)};
    for (int y = 0; y < S; y++)
        for (int x = 0; x < S; x++) {
            double X = (2.0 * x + 1) / S - 1, Y = 1 - (2.0 * y + 1) / S;
            img.pixels[y * S + x] = X * X + Y * Y <= 1 ? 1.0f : 1e30f;
        }
    prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_PROBE);
    for (int k = 0; k < 20000; k++) {
        double t = acos(1 - 2 * (k + 0.5) / 20000), p = k * 2.399963229728653;
        double d[3];
        dir_of(t, p, d);
        float rgb[3];
        prt_envmap_sample(map, d, rgb);
        if (fabsf(rgb[0] - 1) > 1e-6f) fail_msg("direction %d: %g", k, rgb[0]);
    }
    prt_envmap_destroy(&map);
    /* Non-square probe images are refused. */
    img = (prt_image_t){4, 2, 3, malloc(sizeof(float) * 24)};
    assert_null(prt_envmap_from_image(&img, PRT_ENV_PROBE));
    assert_null(img.pixels);
}

/* A smooth function of direction, not symmetric about any axis. */
static double smooth_fn(const double d[3])
{
    return 1.5 + 0.8 * d[0] - 0.5 * d[1] + 0.3 * d[2] + 0.4 * d[0] * d[1] - 0.6 * d[2] * d[2] +
           0.25 * d[0] * d[2];
}

static prt_envmap_t *map_of_fn(prt_env_mapping_t m, int W, int H, double (*f)(const double *))
{
    prt_image_t img = {W, H, 1, malloc(sizeof(float) * (size_t)W * H)};
    assert_non_null(img.pixels);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double d[3];
            if (m == PRT_ENV_PROBE) prt_envmap_probe_dir(W, x + 0.5, y + 0.5, d);
            else prt_envmap_latlong_dir(W, H, x + 0.5, y + 0.5, d);
            img.pixels[(size_t)y * W + x] = (float)f(d);
        }
    prt_envmap_t *map = prt_envmap_from_image(&img, m);
    assert_non_null(map);
    return map;
}

/* A probe and a lat-long map filled from the same function sample alike everywhere. The
 * bilinear error of a smooth f is at most h^2/8 max|f''| (h the pixel pitch in radians:
 * pi/H for the lat-long, 2 pi/S along a probe's radius, more near its rim where the
 * mapping stretches); near the rim the renormalised weights of the probe are first order,
 * h max|f'|. With max|f'| < 2, max|f''| < 4, S = 512 and H = 256: h^2/8 max|f''| < 1e-4
 * inside (the RMS, dominated by the interior) and h max|f'| < 0.025 at the rim (the
 * maximum; 0.0017 is seen). */
static void test_probe_vs_latlong(void **state)
{
    (void)state;
    prt_envmap_t *probe = map_of_fn(PRT_ENV_PROBE, 512, 512, smooth_fn);
    prt_envmap_t *ll = map_of_fn(PRT_ENV_LATLONG, 512, 256, smooth_fn);
    double worst = 0, sum2 = 0;
    const int n = 20000;
    for (int k = 0; k < n; k++) {
        double t = acos(1 - 2 * (k + 0.5) / n), p = k * 2.399963229728653;
        double d[3];
        dir_of(t, p, d);
        float a[3], b[3];
        prt_envmap_sample(probe, d, a);
        prt_envmap_sample(ll, d, b);
        double e = fabs((double)a[0] - b[0]);
        worst = fmax(worst, e);
        sum2 += e * e;
        if (fabs(a[0] - smooth_fn(d)) > 0.03) fail_msg("probe at %d: %g vs %g", k, a[0], smooth_fn(d));
    }
    print_message("probe vs lat-long: max %.3g rms %.3g\n", worst, sqrt(sum2 / n));
    assert_true(worst < 0.025);
    assert_true(sqrt(sum2 / n) < 1e-4);
    prt_envmap_destroy(&probe);
    prt_envmap_destroy(&ll);
}

/* ---- rotation ---- */

static void matvec(const double r[9], const double v[3], double out[3])
{
    for (int i = 0; i < 3; i++) out[i] = r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2];
}

/* The documented convention, exactly at quarter turns: yaw about +z takes +x to +y, pitch
 * about +y takes +z to +x, roll about +x takes +y to +z, and R = Rz(yaw) Ry(pitch) Rx(roll)
 * (roll first). */
static void test_rotation_convention(void **state)
{
    (void)state;
    prt_envmap_t *map = map_of_fn(PRT_ENV_LATLONG, 8, 4, smooth_fn);
    double r[9], out[3];
    const double ex[3] = {1, 0, 0}, ey[3] = {0, 1, 0}, ez[3] = {0, 0, 1};
    prt_envmap_rotation(map, r);
    for (int i = 0; i < 9; i++) assert_true(r[i] == (i % 4 == 0));
    prt_envmap_set_rotation(map, 90, 0, 0);
    prt_envmap_rotation(map, r);
    matvec(r, ex, out);
    assert_dir(out, 0, 1, 0, 0);
    prt_envmap_set_rotation(map, 0, 90, 0);
    prt_envmap_rotation(map, r);
    matvec(r, ez, out);
    assert_dir(out, 1, 0, 0, 0);
    prt_envmap_set_rotation(map, 0, 0, 90);
    prt_envmap_rotation(map, r);
    matvec(r, ey, out);
    assert_dir(out, 0, 0, 1, 0);
    /* Order: Rz(90) Rx(90) e_y = Rz(90) e_z = e_z (the other order gives -e_x). */
    prt_envmap_set_rotation(map, 90, 0, 90);
    prt_envmap_rotation(map, r);
    matvec(r, ey, out);
    assert_dir(out, 0, 0, 1, 0);
    /* Rz(90) Ry(90) e_x = Rz(90) (-e_z) = -e_z; Ry(90) Rz(90) e_x would be e_y. */
    prt_envmap_set_rotation(map, 90, 90, 0);
    prt_envmap_rotation(map, r);
    matvec(r, ex, out);
    assert_dir(out, 0, 0, -1, 0);
    /* -270 and 450 are quarter turns too; 360 is none. */
    prt_envmap_set_rotation(map, -270, 450, 0);
    double r2[9];
    prt_envmap_rotation(map, r2);
    assert_memory_equal(r, r2, sizeof r);
    prt_envmap_set_rotation(map, 360, -720, 0);
    prt_envmap_rotation(map, r);
    for (int i = 0; i < 9; i++) assert_true(r[i] == (i % 4 == 0));
    prt_envmap_destroy(&map);
}

/* A rotated map of f samples as f of the rotated-back direction: sample(d) = f(R^T d), to
 * the bilinear bound h^2/8 max|f''| + float rounding (h = pi/256, max|f''| < 4: 2e-4);
 * pixel_dir is rotated, so sampling there is still exact; and the feature f shows at
 * map direction +x appears at R(+x). */
static void test_rotation_sampling(void **state)
{
    (void)state;
    const int W = 512, H = 256;
    prt_envmap_t *map = map_of_fn(PRT_ENV_LATLONG, W, H, smooth_fn);
    prt_envmap_t *plain = map_of_fn(PRT_ENV_LATLONG, W, H, smooth_fn);
    prt_envmap_set_rotation(map, 30, -20, 75);
    double r[9];
    prt_envmap_rotation(map, r);
    /* R is orthonormal with determinant 1. */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double dot = r[i] * r[j] + r[3 + i] * r[3 + j] + r[6 + i] * r[6 + j];
            assert_float_equal(dot, i == j, 1e-15);
        }
    double det = r[0] * (r[4] * r[8] - r[5] * r[7]) - r[1] * (r[3] * r[8] - r[5] * r[6]) +
                 r[2] * (r[3] * r[7] - r[4] * r[6]);
    assert_float_equal(det, 1, 1e-15);
    double worst = 0;
    for (int k = 0; k < 20000; k++) {
        double t = acos(1 - 2 * (k + 0.5) / 20000), p = k * 2.399963229728653;
        double d[3], back[3];
        dir_of(t, p, d);
        for (int i = 0; i < 3; i++) back[i] = r[i] * d[0] + r[3 + i] * d[1] + r[6 + i] * d[2];
        float a[3], b[3];
        prt_envmap_sample(map, d, a);
        prt_envmap_sample(plain, back, b);
        assert_true(a[0] == b[0] || fabs(a[0] - b[0]) < 1e-6);
        worst = fmax(worst, fabs(a[0] - smooth_fn(back)));
    }
    assert_true(worst < 2e-4);
    for (int y = 0; y < H; y += 17)
        for (int x = 0; x < W; x += 23) {
            double d[3], e[3], re[3];
            float a[3], b[3];
            prt_envmap_pixel_dir(map, x, y, d);
            prt_envmap_pixel_dir(plain, x, y, e);
            matvec(r, e, re);
            assert_dir(d, re[0], re[1], re[2], 1e-15);
            prt_envmap_sample(map, d, a);
            prt_envmap_sample(plain, e, b);
            assert_true(a[0] == b[0]);
        }
    prt_envmap_destroy(&map);
    prt_envmap_destroy(&plain);
}

/* ---- SH projection ---- */

/* Three band-limited functions of degree <= 3 (one a channel), as SH coefficient sets. */
#define BL_DEGREE 3
static void band_coeffs(double c[3][16])
{
    memset(c, 0, sizeof(double) * 48);
    c[0][0] = 2.0, c[0][2] = 0.7, c[0][6] = -0.4;                 /* R: DC, Y_1^0, Y_2^0 */
    c[1][0] = 1.0, c[1][1] = -0.3, c[1][3] = 0.5, c[1][8] = 0.25; /* G: DC, Y_1^-1, Y_1^1, Y_2^2 */
    c[2][0] = 0.5, c[2][4] = 0.3, c[2][10] = -0.2, c[2][15] = 0.15; /* B: Y_2^-2, Y_3^-2, Y_3^3 */
}

/* A map (lat-long W x H or probe W x W) whose pixels are the band-limited functions at
 * their centres (prt_sh_eval). */
static prt_envmap_t *sh_map(prt_env_mapping_t m, int W, int H)
{
    double c[3][16], y[16];
    band_coeffs(c);
    prt_image_t img = {W, H, 3, malloc(sizeof(float) * 3 * (size_t)W * H)};
    assert_non_null(img.pixels);
    for (int yy = 0; yy < H; yy++)
        for (int x = 0; x < W; x++) {
            double d[3];
            if (m == PRT_ENV_PROBE) prt_envmap_probe_dir(W, x + 0.5, yy + 0.5, d);
            else prt_envmap_latlong_dir(W, H, x + 0.5, yy + 0.5, d);
            prt_sh_eval(BL_DEGREE, d, y);
            for (int ch = 0; ch < 3; ch++) {
                double v = 0;
                for (int i = 0; i < 16; i++) v += c[ch][i] * y[i];
                img.pixels[3 * ((size_t)yy * W + x) + ch] = (float)v;
            }
        }
    prt_envmap_t *map = prt_envmap_from_image(&img, m);
    assert_non_null(map);
    return map;
}

/* Largest |coeffs - expected| over the three channels at degree L (expected 0 above
 * BL_DEGREE). */
static double coeff_error(int L, const double *coeffs)
{
    double c[3][16];
    band_coeffs(c);
    const size_t N = prt_sh_count(L);
    double worst = 0;
    for (int ch = 0; ch < 3; ch++)
        for (size_t i = 0; i < N; i++)
            worst = fmax(worst, fabs(coeffs[ch * N + i] - (i < 16 ? c[ch][i] : 0)));
    return worst;
}

/* The map's own pixel grid (lat-long): a quadrature of the pixel values with exact cell
 * areas, a midpoint rule in t, exact in p for the degrees involved (W > 2 L). Its error is
 * second order, c h^2 with h = pi/H and c fixed by the functions (about 0.17 for these;
 * a crude a-priori bound, h^2/24 (l_f + l_Y + 1)^2 ||f|| ||Y|| with ||f|| < 2.5 and degrees
 * <= 3 and <= 5, is 7 h^2), plus the float rounding of the pixels, 1e-7. The test asserts
 * 0.25 h^2 at H = 64 and 128 and that the error falls by 4 (3.5 to 4.5) when H doubles,
 * i.e. that it is the quadrature's and not a bug's. */
static void test_project_pixel_grid(void **state)
{
    (void)state;
    const int L = 5;
    const size_t N = prt_sh_count(L);
    double err_h[2];
    for (int k = 0; k < 2; k++) {
        const int H = 64 << k, W = 2 * H;
        prt_envmap_t *map = sh_map(PRT_ENV_LATLONG, W, H);
        double *coeffs = malloc(3 * N * sizeof *coeffs);
        prt_err_t err = {0};
        prt_samples_t s = {0};
        assert_int_equal(prt_envmap_project_samples(map, L, &s, &err), PRT_OK);
        assert_int_equal(s.count, (size_t)W * H); /* the pixel grid */
        double wsum = 0;
        for (size_t j = 0; j < s.count; j++) wsum += s.weights[j];
        assert_float_equal(wsum, 4 * PI, 1e-12);
        double d[3];
        prt_envmap_pixel_dir(map, 7, 3, d);
        assert_memory_equal(s.dirs + 3 * (3 * (size_t)W + 7), d, sizeof d);
        prt_samples_free(&s);
        assert_int_equal(prt_envmap_project_auto(map, L, coeffs, &err), PRT_OK);
        err_h[k] = coeff_error(L, coeffs);
        double h = PI / H;
        print_message("pixel grid %d x %d, degree %d: max coefficient error %.3g (h^2 = %.3g)\n",
                      W, H, L, err_h[k], h * h);
        assert_true(err_h[k] < 0.25 * h * h + 1e-7);
        free(coeffs);
        prt_envmap_destroy(&map);
    }
    double ratio = err_h[0] / err_h[1];
    assert_true(ratio > 3.5 && ratio < 4.5);
}

/* Through a pattern: the bilinear reconstruction error (h^2/8 max|f''|, max|f''| <=
 * l(l+1) max|f| < 12 * 2.5 at degree 3) integrated against |Y| (||Y||_1 <= sqrt(4 pi))
 * bounds the coefficient error by 3.75 h^2 sqrt(4 pi) < 13.3 h^2; quadrature (Gauss
 * product, exact to degree 2n - 1) and least squares agree. Also the probe (Gauss path of
 * project_auto, h = 2 pi / S along the radius) and errors of the arguments. */
static void test_project_patterns(void **state)
{
    (void)state;
    const int L = 4, H = 128, W = 256;
    const size_t N = prt_sh_count(L);
    double *coeffs = malloc(3 * N * sizeof *coeffs);
    prt_err_t err = {0};
    prt_envmap_t *map = sh_map(PRT_ENV_LATLONG, W, H);
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_gauss_product(32, 64, &s, &err), PRT_OK);
    double h = PI / H;
    assert_int_equal(prt_envmap_project(map, L, &s, PRT_ENV_PROJECT_QUAD, coeffs, &err), PRT_OK);
    double eq = coeff_error(L, coeffs);
    assert_int_equal(prt_envmap_project(map, L, &s, PRT_ENV_PROJECT_LSQ, coeffs, &err), PRT_OK);
    double el = coeff_error(L, coeffs);
    print_message("gauss 32 x 64 on %d x %d: quad %.3g lsq %.3g (bound %.3g)\n", W, H, eq, el,
                  13.3 * h * h);
    assert_true(eq < 13.3 * h * h && el < 13.3 * h * h);

    /* Bad arguments. */
    assert_int_equal(prt_envmap_project(map, -1, &s, PRT_ENV_PROJECT_QUAD, coeffs, &err), PRT_ERR_ARG);
    assert_int_equal(prt_envmap_project(map, L, &s, (prt_env_project_method_t)5, coeffs, &err),
                     PRT_ERR_ARG);
    prt_samples_t empty = {0};
    assert_int_equal(prt_envmap_project(map, L, &empty, PRT_ENV_PROJECT_QUAD, coeffs, &err),
                     PRT_ERR_ARG);
    prt_samples_t few = {10, s.dirs, s.weights};
    assert_int_equal(prt_envmap_project(map, L, &few, PRT_ENV_PROJECT_LSQ, coeffs, &err), PRT_ERR_ARG);
    assert_int_equal(prt_envmap_project_auto(map, PRT_SH_MAX_DEGREE + 1, coeffs, &err), PRT_ERR_ARG);
    prt_samples_free(&s);
    /* A lat-long too small for the degree gets the Gauss product (L + 1 rings at least). */
    prt_envmap_t *small = sh_map(PRT_ENV_LATLONG, 8, 4);
    assert_int_equal(prt_envmap_project_samples(small, L, &s, &err), PRT_OK);
    assert_int_equal(s.count, 2 * (size_t)(L + 1) * (L + 1));
    prt_samples_free(&s);
    prt_envmap_destroy(&small);
    prt_envmap_destroy(&map);

    /* The probe: S = 512, radial pitch 2 pi / S. */
    const int S = 512;
    map = sh_map(PRT_ENV_PROBE, S, S);
    assert_int_equal(prt_envmap_project_samples(map, L, &s, &err), PRT_OK);
    assert_int_equal(s.count, 2 * (size_t)S * S);
    prt_samples_free(&s);
    assert_int_equal(prt_envmap_project_auto(map, L, coeffs, &err), PRT_OK);
    double ep = coeff_error(L, coeffs);
    h = 2 * PI / S;
    print_message("probe %d, auto: %.3g (bound %.3g)\n", S, ep, 13.3 * h * h);
    assert_true(ep < 13.3 * h * h);
    prt_envmap_destroy(&map);
    free(coeffs);
}

/* A rotated map projects to the rotated function: f = Y_1^0 (z) under pitch 90 (z -> x) is
 * Y_1^1; under yaw 90 then, x -> y, Y_1^-1. Grey maps give three equal channels. */
static void test_project_rotated(void **state)
{
    (void)state;
    const int W = 128, H = 64, L = 2;
    const size_t N = prt_sh_count(L);
    const double k1 = sqrt(3 / (4 * PI));
    prt_image_t img = {W, H, 1, malloc(sizeof(float) * W * H)};
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double d[3];
            prt_envmap_latlong_dir(W, H, x + 0.5, y + 0.5, d);
            img.pixels[y * W + x] = (float)(k1 * d[2]);
        }
    prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
    double coeffs[27];
    prt_err_t err = {0};
    const double h = PI / H, tol = 0.25 * h * h; /* as test_project_pixel_grid */
    const struct { double ypr[3]; size_t index; } cases[] = {
        {{0, 0, 0}, 2}, {{0, 90, 0}, 3}, {{90, 90, 0}, 1}, {{0, 0, -90}, 1}, {{37, 0, 0}, 2}};
    double worst = 0;
    for (size_t c = 0; c < sizeof cases / sizeof *cases; c++) {
        prt_envmap_set_rotation(map, cases[c].ypr[0], cases[c].ypr[1], cases[c].ypr[2]);
        assert_int_equal(prt_envmap_project_auto(map, L, coeffs, &err), PRT_OK);
        for (int ch = 0; ch < 3; ch++)
            for (size_t i = 0; i < N; i++) {
                double want = i == cases[c].index ? 1 : 0;
                worst = fmax(worst, fabs(coeffs[ch * N + i] - want));
                if (fabs(coeffs[ch * N + i] - want) > tol)
                    fail_msg("rotation %g,%g,%g: channel %d coefficient %zu = %.9g, want %g",
                             cases[c].ypr[0], cases[c].ypr[1], cases[c].ypr[2], ch, i,
                             coeffs[ch * N + i], want);
                assert_true(coeffs[ch * N + i] == coeffs[i]); /* grey: equal channels */
            }
    }
    print_message("rotated projections: max error %.3g (tolerance %.3g)\n", worst, tol);
    prt_envmap_destroy(&map);
}

/* Relative difference ||a - b|| / ||b|| over n doubles. */
static double rel_diff(size_t n, const double *a, const double *b)
{
    double d2 = 0, n2 = 0;
    for (size_t i = 0; i < n; i++) d2 += (a[i] - b[i]) * (a[i] - b[i]), n2 += b[i] * b[i];
    return sqrt(d2 / n2);
}

/* prt_envmap_project_auto with a rotation (the unrotated pixel grid, then D^l of
 * sh_rotate.h on the coefficients) against the direct route: prt_envmap_project over the
 * turned pixel grid of prt_envmap_project_samples, sampling the map (bilinear, exact at the
 * turned pixel centres). Y_lm(R d) = sum_m' D_mm' Y_lm'(d) holds at every point, so the two
 * are the same quadrature summed in another order: they differ by rounding only, not by a
 * quadrature error. Rounding: sums of W H terms of size ~ |f| 4 pi / (W H) in double, and
 * D's entries to ~1e-14 (test_sh_rotate), so ~1e-14 of the norm (1e-15 to 2e-14 seen on
 * the band-limited map, 6e-15 to 8e-15 on courtyard.exr at degrees 7 and 30); the test
 * asserts 1e-12 of the coefficient vector's norm, 50 times what is seen, on a band-limited
 * map (degrees 5 and 12, four rotations, yaw only among them) and on data/courtyard.exr at
 * degree 7 when PRT_DATA_DIR has it. */
static void check_routes(prt_envmap_t *map, int L, const double ypr[3], const char *what)
{
    const size_t N = prt_sh_count(L);
    double *a = malloc(3 * N * sizeof *a), *b = malloc(3 * N * sizeof *b);
    prt_err_t err = {0};
    prt_samples_t s = {0};
    prt_envmap_set_rotation(map, ypr[0], ypr[1], ypr[2]);
    assert_int_equal(prt_envmap_project_auto(map, L, a, &err), PRT_OK);
    assert_int_equal(prt_envmap_project_samples(map, L, &s, &err), PRT_OK);
    assert_int_equal(s.count, (size_t)prt_envmap_width(map) * prt_envmap_height(map));
    assert_int_equal(prt_envmap_project(map, L, &s, PRT_ENV_PROJECT_QUAD, b, &err), PRT_OK);
    prt_samples_free(&s);
    const double d = rel_diff(3 * N, a, b);
    print_message("%s, degree %d, rotation %g,%g,%g: auto vs direct %.3g relative\n", what, L,
                  ypr[0], ypr[1], ypr[2], d);
    assert_true(d < 1e-12);
    free(a), free(b);
}

static void test_project_rotated_routes(void **state)
{
    (void)state;
    const double rots[][3] = {{0, 0, -90}, {30, 20, 10}, {37, 0, 0}, {-120, 75, 200}};
    prt_envmap_t *map = sh_map(PRT_ENV_LATLONG, 256, 128);
    for (int L = 5; L <= 12; L += 7)
        for (size_t k = 0; k < sizeof rots / sizeof *rots; k++)
            check_routes(map, L, rots[k], "band-limited 256 x 128");
    prt_envmap_destroy(&map);

    const char *path = tu_data_path("courtyard.exr");
    if (!path || access(path, R_OK) != 0) return;
    prt_err_t err = {0};
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_OK);
    for (size_t k = 0; k < 2; k++) check_routes(map, 7, rots[k], "courtyard.exr");
    prt_envmap_destroy(&map);
}

/* A real world map (data/courtyard.exr, 1024 x 512): loads (its DWAB ringing below 0 set
 * to 0 and counted), projects to degree 7 with finite coefficients and a positive DC term
 * in every channel, and the pixel-grid projection agrees with a dense Gauss product
 * sampled bilinearly (two independent routes; 512 rings x 1024: the map is not aliased by
 * either) to 0.1% of the coefficient vector's norm (5e-5 seen). */
static void test_real_projection(void **state)
{
    (void)state;
    const char *path = tu_data_path("courtyard.exr");
    if (!path || access(path, R_OK) != 0) skip();
    prt_envmap_t *map = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_OK);
    const int L = 7;
    const size_t N = prt_sh_count(L);
    double a[3 * 64], b[3 * 64];
    assert_int_equal(prt_envmap_project_auto(map, L, a, &err), PRT_OK);
    for (size_t i = 0; i < 3 * N; i++) assert_true(isfinite(a[i]));
    for (int ch = 0; ch < 3; ch++) assert_true(a[ch * N] > 0);
    prt_samples_t s = {0};
    assert_int_equal(prt_samples_gauss_product(512, 1024, &s, &err), PRT_OK);
    assert_int_equal(prt_envmap_project(map, L, &s, PRT_ENV_PROJECT_QUAD, b, &err), PRT_OK);
    prt_samples_free(&s);
    double d2 = 0, n2 = 0;
    for (size_t i = 0; i < 3 * N; i++) d2 += (a[i] - b[i]) * (a[i] - b[i]), n2 += a[i] * a[i];
    print_message("courtyard.exr: %zu negative values set to 0; DC %.6g %.6g %.6g; pixel grid "
                  "vs Gauss product: %.3g relative\n", prt_envmap_clamped_count(map), a[0],
                  a[N], a[2 * N], sqrt(d2 / n2));
    assert_true(prt_envmap_clamped_count(map) > 0);
    assert_true(sqrt(d2 / n2) < 1e-3);
    prt_envmap_destroy(&map);
}

/* Loads path as a lat-long map with stderr sent to a file; returns the code, the map's
 * clamped count and black flag (the map destroyed here), the first line written to stderr
 * into line. */
static prt_rc_t load_quiet(const char *dir, const char *path, size_t *clamped, int *black,
                           char *line, size_t cap, prt_err_t *err)
{
    const char *log = tu_path(dir, "stderr.txt");
    fflush(stderr);
    int saved = dup(2), fd = open(log, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    assert_true(saved >= 0 && fd >= 0);
    assert_true(dup2(fd, 2) >= 0);
    prt_envmap_t *map = NULL;
    prt_rc_t rc = prt_envmap_load(path, PRT_ENV_LATLONG, &map, err);
    fflush(stderr);
    assert_true(dup2(saved, 2) >= 0);
    close(saved);
    close(fd);
    *clamped = map ? prt_envmap_clamped_count(map) : 0;
    *black = map ? prt_envmap_black(map) : -1;
    prt_envmap_destroy(&map);
    FILE *f = fopen(log, "r");
    assert_non_null(f);
    if (!fgets(line, (int)cap, f)) line[0] = '\0';
    fclose(f);
    return rc;
}

/* Finite values whose sums would overflow float (a PFM of 3e38, the largest Radiance pixel)
 * are refused naming the pixel and the limit; a map that clamping leaves all 0 loads, flagged
 * black, and the library prints nothing (the commands warn: test_sh_error.sh). */
static void test_value_limits(void **state)
{
    (void)state;
    char dir[256], line[512];
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    prt_err_t err = {0};
    size_t clamped;
    int black;
    const char *big = tu_path(dir, "big.pfm");
    const unsigned char bigpfm[] = "Pf\n1 1\n-1\n\xe6\xb1\x61\x7f"; /* 3e38, little-endian */
    tu_write_file(big, bigpfm, sizeof bigpfm - 1);
    assert_int_equal(load_quiet(dir, big, &clamped, &black, line, sizeof line, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, big));
    assert_non_null(strstr(err.msg, "pixel (0, 0) channel Y is 3e+38, above the limit 1e+30"));
    const char *hdr = tu_path(dir, "big.hdr");
    const unsigned char bighdr[] = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 1\n"
                                   "\xff\xff\xff\xff"; /* 255 * 2^119 */
    tu_write_file(hdr, bighdr, sizeof bighdr - 1);
    assert_int_equal(load_quiet(dir, hdr, &clamped, &black, line, sizeof line, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "pixel (0, 0) channel R is 1.69"));
    assert_non_null(strstr(err.msg, "above the limit 1e+30"));
    const char *edge = tu_path(dir, "edge.pfm");
    const unsigned char edgepfm[] = "Pf\n1 1\n-1\n\xca\xf2\xc9\x70"; /* 5e29 */
    tu_write_file(edge, edgepfm, sizeof edgepfm - 1);
    assert_int_equal(load_quiet(dir, edge, &clamped, &black, line, sizeof line, &err), PRT_OK);
    assert_string_equal(line, "");
    assert_int_equal(black, 0);

    const char *neg = tu_path(dir, "negative.pfm");
    const unsigned char negpfm[] = "Pf\n2 1\n-1\n\x00\x00\x80\xbf\x00\x00\x00\x00"; /* -1, 0 */
    tu_write_file(neg, negpfm, sizeof negpfm - 1);
    assert_int_equal(load_quiet(dir, neg, &clamped, &black, line, sizeof line, &err), PRT_OK);
    assert_int_equal(clamped, 1);
    assert_int_equal(black, 1);
    assert_string_equal(line, "");
    tu_rmtree(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_convention),
        cmocka_unit_test(test_exact_at_centres),
        cmocka_unit_test(test_exact_beside_a_sun),
        cmocka_unit_test(test_bilinear),
        cmocka_unit_test(test_seam_and_poles),
        cmocka_unit_test(test_sample_nearest),
        cmocka_unit_test(test_luminance_and_channels),
        cmocka_unit_test(test_from_image_refusals),
        cmocka_unit_test(test_load),
        cmocka_unit_test(test_real_map),
        cmocka_unit_test(test_format_dispatch),
        cmocka_unit_test(test_value_limits),
        cmocka_unit_test(test_parse_names),
        cmocka_unit_test(test_probe_convention),
        cmocka_unit_test(test_probe_pixels),
        cmocka_unit_test(test_probe_vs_latlong),
        cmocka_unit_test(test_rotation_convention),
        cmocka_unit_test(test_rotation_sampling),
        cmocka_unit_test(test_project_pixel_grid),
        cmocka_unit_test(test_project_patterns),
        cmocka_unit_test(test_project_rotated),
        cmocka_unit_test(test_project_rotated_routes),
        cmocka_unit_test(test_real_projection),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
