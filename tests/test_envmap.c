/* test_envmap.c: the lat-long environment map: the pixel/direction convention, exact values
 * at pixel centres, bilinear interpolation, the azimuth seam, the poles, luminance, grey
 * maps, ownership, and the real world maps in data/. */
#include "testutil.h"

#include "envmap.h"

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
    prt_envmap_latlong_dir(W, H, 0, H / 2.0, d); /* the left edge at the equator is +x */
    assert_true(fabs(d[0] - 1) < 1e-15 && fabs(d[1]) < 1e-15 && fabs(d[2]) < 1e-15);
    prt_envmap_latlong_dir(W, H, W / 4.0, H / 2.0, d); /* a quarter turn on is +y */
    assert_true(fabs(d[0]) < 1e-15 && fabs(d[1] - 1) < 1e-15 && fabs(d[2]) < 1e-15);
    prt_envmap_latlong_dir(W, H, 5, H, d); /* the bottom edge is the south pole */
    assert_true(fabs(d[2] + 1) < 1e-15);
    /* Centre of pixel (x, y) is at t = pi (y + 0.5)/H, p = 2 pi (x + 0.5)/W. */
    prt_envmap_latlong_dir(W, H, 10.5, 3.5, d);
    double e[3];
    dir_of(PI * 3.5 / H, 2 * PI * 10.5 / W, e);
    for (int i = 0; i < 3; i++) assert_true(fabs(d[i] - e[i]) < 1e-15);

    for (double uu = 0.01; uu < W; uu += 0.37)
        for (double vv = 0.013; vv < H; vv += 0.29) {
            prt_envmap_latlong_dir(W, H, uu, vv, d);
            prt_envmap_latlong_coords(W, H, d, &u, &v);
            assert_true(fabs(u - uu) < 1e-11 && fabs(v - vv) < 1e-11);
        }
    /* Not unit length, zero, non-finite. */
    double far[3] = {0, -7, 0}; /* p = 3 pi / 2, t = pi / 2 */
    prt_envmap_latlong_coords(W, H, far, &u, &v);
    assert_true(fabs(u - 48) < 1e-12 && fabs(v - 16) < 1e-12);
    double zero[3] = {0, 0, 0}, bad[3] = {NAN, 1, 0};
    prt_envmap_latlong_coords(W, H, zero, &u, &v);
    assert_true(u == 0 && v == 0);
    prt_envmap_latlong_coords(W, H, bad, &u, &v);
    assert_true(u == 0 && v == 0);
    /* Just below p = 2 pi wraps into [0, W). */
    double below[3] = {1, -1e-300, 0};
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

/* Across the seam at p = 0 the columns W-1 and 0 blend; the poles clamp to the first and
 * last rows. */
static void test_seam_and_poles(void **state)
{
    (void)state;
    const int W = 16, H = 8;
    prt_image_t img = index_image(W, H);
    prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
    float rgb[3];
    /* p = 0 exactly: halfway between column 15 (u = 15.5) and column 0 (u = 0.5). */
    double d[3];
    dir_of(PI * 4.5 / H, 0, d);
    prt_envmap_sample(map, d, rgb);
    assert_float_equal(rgb[0], 7.5, 1e-6);
    assert_float_equal(rgb[1], 4.0, 1e-6);
    /* Slightly before and after the seam: 3/4 - 1/4 blends, the same from either side. */
    dir_of(PI * 4.5 / H, -2 * PI * 0.25 / W, d); /* u = W - 0.25 */
    prt_envmap_sample(map, d, rgb);
    assert_float_equal(rgb[0], 0.75 * 15 + 0.25 * 0, 1e-5);
    dir_of(PI * 4.5 / H, 2 * PI * 0.25 / W, d); /* u = 0.25 */
    prt_envmap_sample(map, d, rgb);
    assert_float_equal(rgb[0], 0.25 * 15 + 0.75 * 0, 1e-5);
    /* Continuity: just either side of p = 0 agree. */
    float a[3], b[3];
    dir_of(1.0, -1e-12, d);
    prt_envmap_sample(map, d, a);
    dir_of(1.0, 1e-12, d);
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
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double d[3];
            float rgb[3];
            prt_envmap_pixel_dir(map, x, y, d);
            prt_envmap_sample(map, d, rgb);
            assert_memory_equal(rgb, img.pixels + 3 * (y * W + x), sizeof rgb);
        }
    prt_envmap_destroy(&map);

    snprintf(path, sizeof path, "%s/y.exr", dir);
    assert_int_equal(prt_exr_write(path, W, H, 1, (const char *[]){"Y"}, (const float *const *)planes, &err), PRT_OK);
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_OK);
    double d[3];
    float rgb[3];
    prt_envmap_pixel_dir(map, 5, 7, d);
    prt_envmap_sample(map, d, rgb);
    assert_true(rgb[0] == planes[0][7 * W + 5] && rgb[1] == rgb[0] && rgb[2] == rgb[0]);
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_convention),
        cmocka_unit_test(test_exact_at_centres),
        cmocka_unit_test(test_exact_beside_a_sun),
        cmocka_unit_test(test_bilinear),
        cmocka_unit_test(test_seam_and_poles),
        cmocka_unit_test(test_luminance_and_channels),
        cmocka_unit_test(test_from_image_refusals),
        cmocka_unit_test(test_load),
        cmocka_unit_test(test_real_map),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
