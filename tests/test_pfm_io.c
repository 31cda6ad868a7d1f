/* test_pfm_io.c: the PFM reader on files the test writes: RGB and grey, both byte orders,
 * the bottom-to-top row order, header layouts, and every malformed case giving its code and
 * a message that names it. */
#include "testutil.h"

#include "envmap.h"
#include "pfm_io.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Writes a PFM file: header text as given, then the w x h x channels values of top (row 0
 * at the top) stored bottom row first, little-endian when little. */
static void write_pfm(const char *path, const char *header, int w, int h, int channels,
                      const float *top, int little)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    fputs(header, f);
    for (int r = h - 1; r >= 0; r--)
        for (int k = 0; k < w * channels; k++) {
            uint32_t bits;
            memcpy(&bits, top + (size_t)r * w * channels + k, 4);
            unsigned char b[4];
            for (int i = 0; i < 4; i++) b[little ? i : 3 - i] = (unsigned char)(bits >> (8 * i));
            fwrite(b, 1, 4, f);
        }
    fclose(f);
}

/* Values every float pattern: signs, zero, subnormal, huge, fractions, so that a swapped
 * byte or a wrong row shows. */
static float *make_values(size_t n)
{
    float *v = malloc(n * sizeof *v);
    assert_non_null(v);
    const float special[] = {0.0f, -0.0f, 1.0f, -2.5f, 1e-40f, 3.0e38f, 0.1f, 65504.0f};
    for (size_t i = 0; i < n; i++)
        v[i] = i < 8 ? special[i] : (float)(i * 0.731 - 3.7) * (i % 2 ? 1.0f : 1e-3f);
    return v;
}

/* RGB and grey, little- and big-endian, several sizes and header layouts: the image read
 * back equals the one written, bit for bit, row 0 at the top. */
static void test_round_trips(void **state)
{
    (void)state;
    char dir[256];
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    const char *path = tu_path(dir, "rt.pfm");
    prt_err_t err = {0};
    const int sizes[][2] = {{3, 2}, {1, 1}, {17, 5}, {1, 9}, {256, 3}};
    for (int channels = 1; channels <= 3; channels += 2)
        for (int little = 0; little <= 1; little++)
            for (size_t k = 0; k < sizeof sizes / sizeof *sizes; k++) {
                const int w = sizes[k][0], h = sizes[k][1];
                float *v = make_values((size_t)w * h * channels);
                char header[128];
                const char *magic = channels == 3 ? "PF" : "Pf";
                if (k % 2)
                    snprintf(header, sizeof header, "%s\n%d %d\n%s\n", magic, w, h,
                             little ? "-1.0" : "1.0");
                else /* one line, other scales (the magnitude is ignored) */
                    snprintf(header, sizeof header, "%s %d  %d\t%s ", magic, w, h,
                             little ? "-0.003921" : "255");
                write_pfm(path, header, w, h, channels, v, little);
                prt_image_t img = {0};
                assert_int_equal(prt_pfm_read(path, &img, &err), PRT_OK);
                assert_int_equal(img.width, w);
                assert_int_equal(img.height, h);
                assert_int_equal(img.channels, channels);
                assert_memory_equal(img.pixels, v, sizeof(float) * w * h * channels);
                prt_image_free(&img);
                free(v);
            }

    /* The row order, by hand: a 1 x 2 grey file stores the bottom row first. */
    const unsigned char two[] = "Pf\n1 2\n-1.0\n\x00\x00\x00\x40\x00\x00\x80\x3f"; /* 2, then 1 */
    tu_write_file(path, two, sizeof two - 1);
    prt_image_t img = {0};
    assert_int_equal(prt_pfm_read(path, &img, &err), PRT_OK);
    assert_true(img.pixels[0] == 1.0f && img.pixels[1] == 2.0f);
    prt_image_free(&img);
    /* Big-endian by hand: 1.0 is 3f 80 00 00. */
    const unsigned char big[] = "PF\n1 1\n1\n\x3f\x80\x00\x00\x40\x00\x00\x00\xc0\x20\x00\x00";
    tu_write_file(path, big, sizeof big - 1);
    assert_int_equal(prt_pfm_read(path, &img, &err), PRT_OK);
    assert_true(img.pixels[0] == 1.0f && img.pixels[1] == 2.0f && img.pixels[2] == -2.5f);
    prt_image_free(&img);
    /* Through the loader (recognised by content): negative values are set to 0. */
    prt_envmap_t *map = NULL;
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_OK);
    assert_int_equal(prt_envmap_clamped_count(map), 1);
    float rgb[3];
    const double up[3] = {0, 0, 1};
    prt_envmap_sample(map, up, rgb);
    assert_true(rgb[0] == 1.0f && rgb[1] == 2.0f && rgb[2] == 0.0f);
    prt_envmap_destroy(&map);
    /* From a memory stream; bytes after the data are ignored. */
    const char mem[] = "Pf\n1 1\n-1\n\x00\x00\x80\x3f" "extra";
    FILE *f = fmemopen((void *)mem, sizeof mem - 1, "rb");
    assert_int_equal(prt_pfm_read_stream(f, "mem", &img, &err), PRT_OK);
    assert_true(img.pixels[0] == 1.0f);
    prt_image_free(&img);
    fclose(f);
    tu_rmtree(dir);
}

static void expect_bad(const char *dir, const void *bytes, size_t len, prt_rc_t rc, const char *word)
{
    const char *path = tu_path(dir, "bad.pfm");
    tu_write_file(path, bytes, len);
    prt_image_t img = {0};
    prt_err_t err = {0};
    prt_rc_t got = prt_pfm_read(path, &img, &err);
    if (got != rc || !strstr(err.msg, word) || !strstr(err.msg, path))
        fail_msg("expected %s with \"%s\", got %s: %s", prt_rc_name(rc), word, prt_rc_name(got),
                 err.msg);
    assert_null(img.pixels);
    assert_int_equal(img.width, 0);
}

static void expect_bad_str(const char *dir, const char *s, prt_rc_t rc, const char *word)
{
    expect_bad(dir, s, strlen(s), rc, word);
}

static void test_malformed(void **state)
{
    (void)state;
    char dir[256];
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    expect_bad_str(dir, "", PRT_ERR_FORMAT, "not a PFM file");
    expect_bad_str(dir, "P6\n1 1\n255\n\1\2\3", PRT_ERR_FORMAT, "not a PFM file");
    expect_bad_str(dir, "PFX\n1 1\n-1\n", PRT_ERR_FORMAT, "not a PFM file");
    expect_bad_str(dir, "pf\n1 1\n-1\n", PRT_ERR_FORMAT, "not a PFM file");
    expect_bad_str(dir, "PF", PRT_ERR_FORMAT, "not a PFM file");
    expect_bad_str(dir, "PF\n", PRT_ERR_FORMAT, "truncated header");
    expect_bad_str(dir, "PF\n3 2", PRT_ERR_FORMAT, "truncated header");
    expect_bad_str(dir, "PF\n3 2\n-1.0", PRT_ERR_FORMAT, "truncated header");
    expect_bad_str(dir, "PF\n0 2\n-1.0\n", PRT_ERR_FORMAT, "zero width or height");
    expect_bad_str(dir, "PF\n2 0\n-1.0\n", PRT_ERR_FORMAT, "zero width or height");
    expect_bad_str(dir, "PF\n3x 2\n-1.0\n", PRT_ERR_FORMAT, "bad size");
    expect_bad_str(dir, "PF\n-3 2\n-1.0\n", PRT_ERR_FORMAT, "bad size");
    expect_bad_str(dir, "PF\n3 2.5\n-1.0\n", PRT_ERR_FORMAT, "bad size");
    expect_bad_str(dir, "PF\n99999999999999999999999 2\n-1.0\n", PRT_ERR_FORMAT, "bad size");
    expect_bad_str(dir, "PF\n70000 70000\n-1.0\n", PRT_ERR_UNSUPPORTED, "larger than");
    expect_bad_str(dir, "Pf\n30000 30000\n-1.0\n", PRT_ERR_UNSUPPORTED, "larger than");
    expect_bad_str(dir, "PF\n3 2\n0\n", PRT_ERR_FORMAT, "bad scale");
    expect_bad_str(dir, "PF\n3 2\n-0.0\n", PRT_ERR_FORMAT, "bad scale");
    expect_bad_str(dir, "PF\n3 2\nabc\n", PRT_ERR_FORMAT, "bad scale");
    expect_bad_str(dir, "PF\n3 2\nnan\n", PRT_ERR_FORMAT, "bad scale");
    expect_bad_str(dir, "PF\n3 2\n1e999\n", PRT_ERR_FORMAT, "bad scale");
    char longtok[200];
    memset(longtok, '1', sizeof longtok);
    memcpy(longtok, "PF\n", 3);
    longtok[sizeof longtok - 1] = '\n';
    expect_bad(dir, longtok, sizeof longtok, PRT_ERR_FORMAT, "too long");
    /* Truncated data: 5 of 6 grey values. */
    const unsigned char cut[] = "Pf\n3 2\n-1\n\0\0\x80\x3f\0\0\x80\x3f\0\0\x80\x3f\0\0\x80\x3f\0\0\x80\x3f";
    expect_bad(dir, cut, sizeof cut - 1, PRT_ERR_FORMAT, "truncated data (1 of 2 rows)");
    expect_bad_str(dir, "Pf\n3 2\n-1\n", PRT_ERR_FORMAT, "truncated data (0 of 2 rows)");
    /* NaN and inf, named by pixel in the flipped image (file row 0 = bottom = y 1). */
    float v[12] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
    const char *path = tu_path(dir, "nan.pfm");
    v[4] = NAN; /* top row (y 0), pixel 1, channel G */
    write_pfm(path, "PF\n2 2\n-1\n", 2, 2, 3, v, 1);
    prt_image_t img = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_pfm_read(path, &img, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "pixel (1, 0) channel G is NaN"));
    assert_null(img.pixels);
    v[4] = 5;
    v[8] = -INFINITY; /* y 1, pixel 0, channel B */
    write_pfm(path, "PF\n2 2\n1\n", 2, 2, 3, v, 0);
    assert_int_equal(prt_pfm_read(path, &img, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "pixel (0, 1) channel B is infinite"));
    assert_null(img.pixels);
    /* Through the loader: the same code and message. */
    prt_envmap_t *map = NULL;
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "pixel (0, 1) channel B is infinite"));
    assert_null(map);

    assert_int_equal(prt_pfm_read(tu_path(dir, "missing.pfm"), &img, &err), PRT_ERR_IO);
    assert_non_null(strstr(err.msg, "missing.pfm"));
    assert_int_equal(prt_pfm_read(NULL, &img, &err), PRT_ERR_ARG);
    tu_rmtree(dir);
}

/* Every truncation of a valid file is refused cleanly. */
static void test_every_truncation(void **state)
{
    (void)state;
    char dir[256];
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    const char *path = tu_path(dir, "full.pfm");
    float *v = make_values(3 * 4 * 3);
    write_pfm(path, "PF\n4 3\n-1.0\n", 4, 3, 3, v, 1);
    FILE *f = fopen(path, "rb");
    unsigned char data[512];
    size_t len = fread(data, 1, sizeof data, f);
    fclose(f);
    for (size_t n = 0; n < len; n++) {
        tu_write_file(path, data, n);
        prt_image_t img = {0};
        prt_err_t err = {0};
        prt_rc_t rc = prt_pfm_read(path, &img, &err);
        if (rc != PRT_ERR_FORMAT) fail_msg("%zu of %zu bytes: %s %s", n, len, prt_rc_name(rc), err.msg);
        assert_null(img.pixels);
    }
    free(v);
    tu_rmtree(dir);
}

/* Seeded random damage of a valid file, header included: never a crash or a leak. */
static void test_random_damage(void **state)
{
    (void)state;
    char dir[256];
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    const char *path = tu_path(dir, "full.pfm");
    float *v = make_values(3 * 5 * 2);
    write_pfm(path, "PF\n5 2\n-1.0\n", 5, 2, 3, v, 1);
    FILE *f = fopen(path, "rb");
    unsigned char data[512], copy[512];
    size_t len = fread(data, 1, sizeof data, f);
    fclose(f);
    unsigned s = 777;
    int ok = 0;
    for (int trial = 0; trial < 3000; trial++) {
        memcpy(copy, data, len);
        s = s * 1103515245u + 12345u;
        int n = 1 + (int)((s >> 16) % 3);
        for (int k = 0; k < n; k++) {
            s = s * 1103515245u + 12345u;
            size_t at = (s >> 8) % (trial % 2 ? len : 16); /* half the time in the header */
            s = s * 1103515245u + 12345u;
            copy[at] = (unsigned char)(s >> 16);
        }
        FILE *m = fmemopen(copy, len, "rb");
        prt_image_t img = {0};
        prt_err_t err = {0};
        prt_rc_t rc = prt_pfm_read_stream(m, "damaged", &img, &err);
        fclose(m);
        if (rc == PRT_OK) {
            ok++;
            assert_true(img.width >= 1 && img.height >= 1 && img.pixels);
        } else {
            assert_null(img.pixels);
            assert_true(err.msg[0] != '\0');
        }
        prt_image_free(&img);
    }
    print_message("random damage: %d of 3000 still read\n", ok);
    free(v);
    tu_rmtree(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trips),
        cmocka_unit_test(test_malformed),
        cmocka_unit_test(test_every_truncation),
        cmocka_unit_test(test_random_damage),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
