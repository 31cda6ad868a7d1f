/* test_png.c: PNG round trips, damaged PNG files, and the sRGB tone map's known values. */
#include "testutil.h"

#include "png_io.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <signal.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>


/* The CRC-32 of PNG chunks (ISO 3309, reflected polynomial 0xedb88320). */
static uint32_t crc32(const unsigned char *b, size_t n)
{
    uint32_t c = 0xffffffffu;
    for (size_t i = 0; i < n; i++) {
        c ^= b[i];
        for (int k = 0; k < 8; k++) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1)));
    }
    return c ^ 0xffffffffu;
}

static void assert_msg_names(const prt_err_t *err, const char *path)
{
    if (!strstr(err->msg, path)) fail_msg("message '%s' does not name %s", err->msg, path);
}

/* Every byte of an odd-sized image comes back. */
static void test_roundtrip(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    const int sizes[][2] = {{1, 1}, {37, 23}, {256, 3}};
    uint32_t s = 7;
    for (size_t k = 0; k < 3; k++) {
        int W = sizes[k][0], H = sizes[k][1];
        uint8_t *rgb = malloc((size_t)W * H * 3);
        for (int i = 0; i < W * H * 3; i++) {
            s = s * 1664525u + 1013904223u;
            rgb[i] = (uint8_t)(s >> 24);
        }
        const char *path = tu_path(dir, "rt.png");
        prt_err_t err = {0};
        assert_int_equal(prt_png_write_rgb8(path, W, H, rgb, &err), PRT_OK);
        int w = 0, h = 0;
        uint8_t *back = NULL;
        assert_int_equal(prt_png_read_rgb8(path, &w, &h, &back, &err), PRT_OK);
        assert_int_equal(w, W);
        assert_int_equal(h, H);
        assert_memory_equal(back, rgb, (size_t)W * H * 3);
        free(back);
        free(rgb);
    }
    tu_rmtree(dir);
}

static prt_rc_t read_bad(const char *path)
{
    prt_err_t err = {0};
    int w = -1, h = -1;
    uint8_t *rgb = (uint8_t *)&w;
    prt_rc_t rc = prt_png_read_rgb8(path, &w, &h, &rgb, &err);
    if (rc == PRT_OK) {
        free(rgb);
        return rc;
    }
    assert_msg_names(&err, path);
    assert_null(rgb);
    assert_int_equal(w, 0);
    assert_int_equal(h, 0);
    return rc;
}

static void test_bad_files(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    assert_int_equal(read_bad(tu_path(dir, "missing.png")), PRT_ERR_IO);

    const char *path = tu_path(dir, "empty.png");
    tu_write_file(path, "", 0);
    assert_int_equal(read_bad(path), PRT_ERR_FORMAT);

    path = tu_path(dir, "text.png");
    tu_write_file(path, "hello, world\n", 13);
    assert_int_equal(read_bad(path), PRT_ERR_FORMAT);

    /* A real PNG truncated at several lengths, and with bytes flipped. */
    enum { W = 40, H = 30 };
    uint8_t rgb[W * H * 3];
    for (int i = 0; i < W * H * 3; i++) rgb[i] = (uint8_t)(i * 7);
    const char *good = tu_path(dir, "good.png");
    assert_int_equal(prt_png_write_rgb8(good, W, H, rgb, NULL), PRT_OK);
    FILE *f = fopen(good, "rb");
    assert_non_null(f);
    unsigned char bytes[1 << 16];
    size_t len = fread(bytes, 1, sizeof bytes, f);
    fclose(f);
    assert_true(len > 100 && len < sizeof bytes);
    const size_t cuts[] = {4, 8, 16, 33, 50, len / 2, len - 13, len - 1};
    for (size_t k = 0; k < sizeof cuts / sizeof cuts[0]; k++) {
        path = tu_path(dir, "cut.png");
        tu_write_file(path, bytes, cuts[k]);
        prt_rc_t rc = read_bad(path);
        /* Cut inside IEND's CRC (len - 1) or right after the image data (len - 13, only IEND
         * missing) libpng may still deliver the whole image. */
        if (cuts[k] < len - 13 && rc != PRT_ERR_FORMAT)
            fail_msg("cut at %zu of %zu: rc %d", cuts[k], len, (int)rc);
    }
    for (size_t k = 8; k < len; k += 11) {
        bytes[k] ^= 0x24;
        path = tu_path(dir, "flip.png");
        tu_write_file(path, bytes, len);
        prt_rc_t rc = read_bad(path);
        assert_true(rc == PRT_OK || rc == PRT_ERR_FORMAT || rc == PRT_ERR_UNSUPPORTED);
        bytes[k] ^= 0x24;
    }

    /* A header claiming 100000 x 100000 pixels (with a correct CRC): refused before
     * allocating. */
    bytes[16] = 0, bytes[17] = 0x01, bytes[18] = 0x86, bytes[19] = 0xa0; /* width */
    bytes[20] = 0, bytes[21] = 0x01, bytes[22] = 0x86, bytes[23] = 0xa0; /* height */
    uint32_t crc = crc32(bytes + 12, 17);                                  /* "IHDR" + 13 bytes */
    for (int i = 0; i < 4; i++) bytes[29 + i] = (uint8_t)(crc >> (24 - 8 * i));
    path = tu_path(dir, "huge.png");
    tu_write_file(path, bytes, len);
    assert_int_equal(read_bad(path), PRT_ERR_UNSUPPORTED);
    tu_rmtree(dir);
}

static void test_write_errors(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    uint8_t rgb[12] = {0};
    prt_err_t err = {0};
    const char *path = tu_path(dir, "no/such/dir.png");
    assert_int_equal(prt_png_write_rgb8(path, 2, 2, rgb, &err), PRT_ERR_IO);
    assert_msg_names(&err, path);
    path = tu_path(dir, "bad.png");
    assert_int_equal(prt_png_write_rgb8(path, 0, 2, rgb, &err), PRT_ERR_ARG);
    assert_int_equal(prt_png_write_rgb8(path, 2, PRT_PNG_MAX_SIDE + 1, rgb, &err), PRT_ERR_ARG);
    struct stat st;
    assert_int_not_equal(stat(path, &st), 0);
    tu_rmtree(dir);
}

/* A write that fails part way (the file size limit reached) is PRT_ERR_IO naming the file
 * and the cause, and leaves no partial file behind. */
static void test_write_fails_midway(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    enum { W = 512, H = 512 };
    uint8_t *rgb = malloc((size_t)W * H * 3);
    assert_non_null(rgb);
    uint32_t s = 11;
    for (size_t i = 0; i < (size_t)W * H * 3; i++) {
        s = s * 1664525u + 1013904223u;
        rgb[i] = (uint8_t)(s >> 24); /* noise: compresses to about its own size */
    }
    const char *path = tu_path(dir, "limited.png");
    struct rlimit old, small;
    assert_int_equal(getrlimit(RLIMIT_FSIZE, &old), 0);
    small = old;
    small.rlim_cur = 16384;
    void (*old_handler)(int) = signal(SIGXFSZ, SIG_IGN); /* writes fail with EFBIG instead */
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &small), 0);
    prt_err_t err = {0};
    prt_rc_t rc = prt_png_write_rgb8(path, W, H, rgb, &err);
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &old), 0);
    signal(SIGXFSZ, old_handler);
    assert_int_equal(rc, PRT_ERR_IO);
    assert_msg_names(&err, path);
    if (!strstr(err.msg, strerror(EFBIG))) fail_msg("message '%s' does not give the cause", err.msg);
    struct stat st;
    assert_int_not_equal(stat(path, &st), 0);
    free(rgb);
    tu_rmtree(dir);
}

static uint8_t tone1(float v, double ev)
{
    float rgb[3] = {v, v, v};
    uint8_t out[3];
    prt_tonemap_srgb8(rgb, 1, ev, out);
    assert_int_equal(out[0], out[1]);
    assert_int_equal(out[0], out[2]);
    return out[0];
}

/* Known values: 0 -> 0, 1 -> 255, linear 0.5 -> sRGB 0.7354 -> 188; clamping; NaN -> 0;
 * EV +1 doubles, EV -1 halves; the linear toe; monotone over all 8-bit codes. */
static void test_tonemap(void **state)
{
    (void)state;
    assert_int_equal(tone1(0.0f, 0), 0);
    assert_int_equal(tone1(1.0f, 0), 255);
    assert_int_equal(tone1(0.5f, 0), 188);
    assert_int_equal(tone1(0.25f, 1), 188);
    assert_int_equal(tone1(1.0f, -1), 188);
    assert_int_equal(tone1(0.5f, 1), 255);
    assert_int_equal(tone1(7.0f, 0), 255);
    assert_int_equal(tone1(-3.0f, 0), 0);
    assert_int_equal(tone1(NAN, 0), 0);
    assert_int_equal(tone1(INFINITY, 0), 255);
    /* The linear segment: 12.92 * 0.002 * 255 = 6.59 -> 7; 0.18 (mid grey) -> 117.78 -> 118. */
    assert_int_equal(tone1(0.002f, 0), 7);
    assert_int_equal(tone1(0.18f, 0), 118);

    /* The channels stay apart, and every code is reached by its own linear value. */
    float rgb[3] = {1.0f, 0.5f, 0.0f};
    uint8_t out[3];
    prt_tonemap_srgb8(rgb, 1, 0, out);
    assert_int_equal(out[0], 255);
    assert_int_equal(out[1], 188);
    assert_int_equal(out[2], 0);
    for (int c = 0; c < 256; c++) {
        double s = c / 255.0;
        double lin = s <= 0.04045 ? s / 12.92 : pow((s + 0.055) / 1.055, 2.4);
        assert_int_equal(tone1((float)lin, 0), c);
    }
}

/* The formula the tone map must agree with, value by value. */
static uint8_t srgb8_formula(double v)
{
    if (!(v > 0)) v = 0;
    else if (v > 1) v = 1;
    double s = v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
    return (uint8_t)(s * 255.0 + 0.5);
}

/* The look-up route gives the formula's code for every float of [0, 1] at a stride, for the
 * floats next to each code's boundary, and with exposure. */
static void test_tonemap_matches_formula(void **state)
{
    (void)state;
    enum { N = 3 * 100000 };
    static float rgb[N];
    static uint8_t out[N];
    uint32_t one;
    float f1 = 1.0f;
    memcpy(&one, &f1, 4);
    for (size_t i = 0; i < N; i++) {
        uint32_t bits = (uint32_t)((uint64_t)one * i / (N - 1));
        memcpy(&rgb[i], &bits, 4);
    }
    prt_tonemap_srgb8(rgb, N / 3, 0, out);
    for (size_t i = 0; i < N; i++) assert_int_equal(out[i], srgb8_formula(rgb[i]));
    /* Around each boundary: the floats either side of where the code steps. */
    size_t n = 0;
    for (uint32_t bits = 0; bits <= one && n + 3 <= N; bits += 1u << 12) {
        float v;
        memcpy(&v, &bits, 4);
        if (srgb8_formula(v) != srgb8_formula(nextafterf(v, 2.0f))) {
            rgb[n++] = v;
            rgb[n++] = nextafterf(v, 2.0f);
            rgb[n++] = nextafterf(v, -1.0f);
        }
    }
    while (n % 3) rgb[n++] = 0.5f;
    prt_tonemap_srgb8(rgb, n / 3, 0, out);
    for (size_t i = 0; i < n; i++) assert_int_equal(out[i], srgb8_formula(rgb[i]));
    for (size_t i = 0; i < N; i++) rgb[i] = (float)i / (float)N * 40.0f - 1.0f;
    prt_tonemap_srgb8(rgb, N / 3, -3.5, out);
    for (size_t i = 0; i < N; i++)
        assert_int_equal(out[i], srgb8_formula((double)rgb[i] * exp2(-3.5)));
}

/* The automatic exposure against its closed form: a flat grey, two greys (their geometric
 * mean), pixels without coverage and NaN skipped or taken as black, none covered. */
static void test_tonemap_auto_ev(void **state)
{
    (void)state;
    enum { P = 64 };
    float rgb[3 * P], cov[P];
    for (size_t i = 0; i < P; i++) {
        for (int c = 0; c < 3; c++) rgb[3 * i + (size_t)c] = (float)(0.72 - PRT_TONEMAP_DELTA);
        cov[i] = 1.0f;
    }
    /* mean ln(0.72) gives log2(0.18 / 0.72) = -2 exactly. */
    assert_true(prt_tonemap_auto_ev(rgb, 3, cov, P) == -2.0);
    assert_true(prt_tonemap_auto_ev(rgb, 3, NULL, P) == -2.0);
    for (size_t i = 0; i < P; i += 2) {
        rgb[3 * i] = 1e30f; /* uncovered: not counted, whatever its value */
        cov[i] = 0.0f;
    }
    assert_true(prt_tonemap_auto_ev(rgb, 3, cov, P) == -2.0);
    /* Half 0.045 - DELTA, half 2.88 - DELTA (covered): geometric mean 0.36, EV -1. */
    for (size_t i = 0; i < P; i++) {
        float v = (float)((i % 2 ? 0.045 : 2.88) - PRT_TONEMAP_DELTA);
        for (int c = 0; c < 3; c++) rgb[3 * i + (size_t)c] = v;
        cov[i] = 1.0f;
    }
    assert_true(prt_tonemap_auto_ev(rgb, 3, cov, P) == -1.0);
    /* NaN and negatives are black: log2(0.18 / DELTA), rounded. */
    for (size_t i = 0; i < 3 * P; i++) rgb[i] = i % 2 ? NAN : -1.0f;
    assert_true(prt_tonemap_auto_ev(rgb, 3, cov, P) ==
                round(100 * log2(0.18 / PRT_TONEMAP_DELTA)) / 100);
    for (size_t i = 0; i < P; i++) cov[i] = 0.0f;
    assert_true(prt_tonemap_auto_ev(rgb, 3, cov, P) == 0.0);
    assert_true(prt_tonemap_auto_ev(rgb, 3, NULL, 0) == 0.0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_roundtrip),
        cmocka_unit_test(test_bad_files),
        cmocka_unit_test(test_write_errors),
        cmocka_unit_test(test_write_fails_midway),
        cmocka_unit_test(test_tonemap),
        cmocka_unit_test(test_tonemap_matches_formula),
        cmocka_unit_test(test_tonemap_auto_ev),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
