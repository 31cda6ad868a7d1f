/* test_rgbe_io.c: the Radiance RGBE reader on files the test builds byte by byte: flat and
 * new-style run-length scanlines (and both in one file), both row orders, the header's
 * variants, and every malformed case giving its code and a message that names it. */
#include "testutil.h"

#include "envmap.h"
#include "rgbe_io.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A growing byte buffer for building files. */
typedef struct buf {
    unsigned char *data;
    size_t len, cap;
} buf_t;

static void put(buf_t *b, const void *p, size_t n)
{
    if (b->len + n > b->cap) {
        b->cap = 2 * (b->len + n) + 64;
        b->data = realloc(b->data, b->cap);
        assert_non_null(b->data);
    }
    memcpy(b->data + b->len, p, n);
    b->len += n;
}

static void put_str(buf_t *b, const char *s) { put(b, s, strlen(s)); }

static void put_byte(buf_t *b, int v)
{
    unsigned char c = (unsigned char)v;
    put(b, &c, 1);
}

/* The standard header and resolution line "-Y h +X w". */
static void put_header(buf_t *b, int w, int h)
{
    char res[64];
    snprintf(res, sizeof res, "-Y %d +X %d\n", h, w);
    put_str(b, "#?RADIANCE\n# made by test_rgbe_io\nFORMAT=32-bit_rle_rgbe\n\n");
    put_str(b, res);
}

/* One component (w bytes, stride 4 in px) run-length encoded: runs of 3 or more equal
 * bytes (up to 127) as c > 128, the rest as literals of up to 128. */
static void put_rle_component(buf_t *b, const unsigned char *px, int w)
{
    int x = 0;
    while (x < w) {
        int run = 1;
        while (x + run < w && run < 127 && px[4 * (x + run)] == px[4 * x]) run++;
        if (run >= 3) {
            put_byte(b, 128 + run);
            put_byte(b, px[4 * x]);
            x += run;
            continue;
        }
        int lit = 0; /* literals up to the next run of 3 */
        while (x + lit < w && lit < 128) {
            if (x + lit + 2 < w && px[4 * (x + lit)] == px[4 * (x + lit + 1)] &&
                px[4 * (x + lit)] == px[4 * (x + lit + 2)])
                break;
            lit++;
        }
        put_byte(b, lit);
        for (int k = 0; k < lit; k++) put_byte(b, px[4 * (x + k)]);
        x += lit;
    }
}

/* Scanline of w RGBE pixels (4 w bytes) in the new run-length encoding. */
static void put_rle_scanline(buf_t *b, const unsigned char *px, int w)
{
    put_byte(b, 2), put_byte(b, 2), put_byte(b, w >> 8), put_byte(b, w & 255);
    for (int c = 0; c < 4; c++) put_rle_component(b, px + c, w);
}

/* The closed form: (m + 0) * 2^(e - 136), 0 for e = 0. */
static float decode(const unsigned char *p, int c)
{
    return p[3] == 0 ? 0.0f : (float)ldexp((double)p[c], p[3] - 136);
}

/* w x h pixels with runs (constant stretches) and noise, normalised as an encoder makes
 * them (the largest mantissa >= 128), some zero pixels, exponents over the whole range. */
static unsigned char *make_pixels(int w, int h, unsigned seed)
{
    unsigned char *px = malloc(4 * (size_t)w * h);
    assert_non_null(px);
    unsigned s = seed;
    for (int i = 0; i < w * h; i++) {
        s = s * 1103515245u + 12345u;
        unsigned r = s >> 8;
        unsigned char *p = px + 4 * i;
        if ((i / 13) % 3 == 0 && i > 0) { /* a stretch equal to the previous pixel */
            memcpy(p, p - 4, 4);
            continue;
        }
        p[0] = (unsigned char)(128 + (r & 127));
        p[1] = (unsigned char)(r >> 7);
        p[2] = (unsigned char)(r >> 15);
        p[3] = (unsigned char)(1 + (r >> 3) % 255);
        if (i % 17 == 5) memset(p, 0, 4); /* black */
        if (p[1] == 1 && p[2] == 1) p[1] = 3;  /* never 1, 1, 1 (old-style runs) */
    }
    return px;
}

static void assert_image(const prt_image_t *img, const unsigned char *px, int w, int h, int flip)
{
    assert_int_equal(img->width, w);
    assert_int_equal(img->height, h);
    assert_int_equal(img->channels, 3);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            const unsigned char *p = px + 4 * ((size_t)(flip ? h - 1 - y : y) * w + x);
            const float *v = img->pixels + 3 * ((size_t)y * w + x);
            for (int c = 0; c < 3; c++)
                if (v[c] != decode(p, c))
                    fail_msg("pixel (%d, %d) channel %d: %.9g, want %.9g", x, y, c, v[c],
                             decode(p, c));
        }
}

static const char *write_buf(const char *dir, const char *name, const buf_t *b)
{
    const char *path = tu_path(dir, name);
    tu_write_file(path, b->data, b->len);
    return path;
}

/* Flat scanlines (w < 8 must be flat; w = 40 flat too) and run-length ones (w = 37 and
 * 300, with runs longer than 127), and a file mixing both, read back exactly. */
static void test_round_trips(void **state)
{
    (void)state;
    char dir[256];
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    prt_err_t err = {0};
    const int sizes[][3] = {/* w, h, rle */ {5, 3, 0}, {40, 6, 0}, {1, 1, 0}, {37, 5, 1},
                            {300, 4, 1}, {8, 2, 1}, {32767, 1, 1}};
    for (size_t k = 0; k < sizeof sizes / sizeof *sizes; k++) {
        const int w = sizes[k][0], h = sizes[k][1], rle = sizes[k][2];
        unsigned char *px = make_pixels(w, h, 7 + (unsigned)k);
        if (w == 300) memset(px, 0x80, 4 * 200); /* a run of 200 in every component */
        buf_t b = {0};
        put_header(&b, w, h);
        for (int y = 0; y < h; y++) {
            if (rle) put_rle_scanline(&b, px + 4 * (size_t)y * w, w);
            else put(&b, px + 4 * (size_t)y * w, 4 * (size_t)w);
        }
        const char *path = write_buf(dir, "rt.hdr", &b);
        prt_image_t img = {0};
        assert_int_equal(prt_rgbe_read(path, &img, &err), PRT_OK);
        assert_image(&img, px, w, h, 0);
        prt_image_free(&img);
        free(b.data);
        free(px);
    }

    /* Mixed: even scanlines run-length, odd ones flat; "#?RGBE", no FORMAT line, other
     * header lines ignored (EXPOSURE does not scale the values), trailing bytes ignored. */
    const int w = 24, h = 5;
    unsigned char *px = make_pixels(w, h, 99);
    buf_t b = {0};
    put_str(&b, "#?RGBE\nEXPOSURE=2.0\nPRIMARIES=0.640 0.330 0.290 0.600 0.150 0.060 0.333 0.333\n\n");
    put_str(&b, "-Y 5 +X 24\n");
    for (int y = 0; y < h; y++) {
        if (y % 2 == 0) put_rle_scanline(&b, px + 4 * (size_t)y * w, w);
        else put(&b, px + 4 * (size_t)y * w, 4 * (size_t)w);
    }
    put_str(&b, "junk");
    const char *path = write_buf(dir, "mixed.hdr", &b);
    prt_image_t img = {0};
    assert_int_equal(prt_rgbe_read(path, &img, &err), PRT_OK);
    assert_image(&img, px, w, h, 0);
    prt_image_free(&img);
    free(b.data);

    /* "+Y H +X W": the first scanline stored is the bottom row. */
    b = (buf_t){0};
    put_str(&b, "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n+Y 5 +X 24\n");
    for (int y = 0; y < h; y++) put_rle_scanline(&b, px + 4 * (size_t)y * w, w);
    path = write_buf(dir, "flipped.hdr", &b);
    assert_int_equal(prt_rgbe_read(path, &img, &err), PRT_OK);
    assert_image(&img, px, w, h, 1);
    prt_image_free(&img);
    free(b.data);
    free(px);

    /* Known values: 1.0 = 128 * 2^-7, 0.5, 0.25; e = 0 is black whatever the mantissas;
     * the largest value 255 * 2^119 is finite. The envmap loader refuses it (above
     * PRT_ENV_VALUE_MAX: rendered, it overflowed float into NaN pixels). */
    b = (buf_t){0};
    put_header(&b, 3, 1);
    const unsigned char known[] = {128, 64, 32, 129, 200, 200, 200, 0, 255, 255, 255, 255};
    put(&b, known, sizeof known);
    path = write_buf(dir, "known.pic", &b);
    assert_int_equal(prt_rgbe_read(path, &img, &err), PRT_OK);
    const float want[9] = {1.0f, 0.5f, 0.25f, 0, 0, 0, (float)ldexp(255, 119),
                           (float)ldexp(255, 119), (float)ldexp(255, 119)};
    assert_memory_equal(img.pixels, want, sizeof want);
    assert_true(isfinite(img.pixels[6]));
    prt_image_free(&img);
    prt_envmap_t *map = NULL;
    assert_int_equal(prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err), PRT_ERR_NUMERIC);
    assert_null(map);
    assert_non_null(strstr(err.msg, "pixel (2, 0) channel R is "));
    assert_non_null(strstr(err.msg, "above the limit 1e+30"));
    free(b.data);

    /* From a memory stream. */
    const char mem[] = "#?RADIANCE\n\n-Y 1 +X 1\n\x80\x80\x80\x81";
    FILE *f = fmemopen((void *)mem, sizeof mem - 1, "rb");
    assert_non_null(f);
    assert_int_equal(prt_rgbe_read_stream(f, "mem", &img, &err), PRT_OK);
    assert_true(img.pixels[0] == 1.0f && img.pixels[2] == 1.0f);
    prt_image_free(&img);
    fclose(f);
    tu_rmtree(dir);
}

/* Reads bytes (len) from a file and expects code rc with a message holding `word` and the
 * file's path; the image stays zeroed. */
static void expect_bad(const char *dir, const void *bytes, size_t len, prt_rc_t rc, const char *word)
{
    const char *path = tu_path(dir, "bad.hdr");
    tu_write_file(path, bytes, len);
    prt_image_t img = {0};
    prt_err_t err = {0};
    prt_rc_t got = prt_rgbe_read(path, &img, &err);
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
    const char *ok_head = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n";
    char s[512];

    expect_bad_str(dir, "", PRT_ERR_FORMAT, "not a Radiance RGBE file");
    expect_bad_str(dir, "P6\n3 2\n255\n", PRT_ERR_FORMAT, "not a Radiance RGBE file");
    expect_bad_str(dir, "#?PICTURE\n\n-Y 1 +X 1\n\x80\x80\x80\x80", PRT_ERR_FORMAT,
                   "not a Radiance RGBE file");
    expect_bad_str(dir, "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n", PRT_ERR_FORMAT, "truncated header");
    expect_bad_str(dir, "#?RADIANCE\nFORMAT=32-bit_rle_rgbe", PRT_ERR_FORMAT, "truncated header");
    expect_bad_str(dir, "#?RADIANCE\n\n", PRT_ERR_FORMAT, "no resolution line");
    expect_bad_str(dir, "#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 1 +X 1\n", PRT_ERR_UNSUPPORTED,
                   "XYZE");
    expect_bad_str(dir, "#?RADIANCE\nFORMAT=rgb\n\n-Y 1 +X 1\n", PRT_ERR_FORMAT, "unknown FORMAT");
    /* Resolution lines. */
    const char *bad_res[] = {"Y 2 X 3\n", "-Y 2 +X\n", "-Y two +X 3\n", "-Y 2 +Y 3\n",
                             "-Y 2 +X 3 junk\n", "-Y -2 +X 3\n", "-Z 2 +X 3\n", "\n"};
    for (size_t k = 0; k < sizeof bad_res / sizeof *bad_res; k++) {
        snprintf(s, sizeof s, "%s%s", ok_head, bad_res[k]);
        expect_bad_str(dir, s, PRT_ERR_FORMAT, "resolution line");
    }
    snprintf(s, sizeof s, "%s-Y 0 +X 3\n", ok_head);
    expect_bad_str(dir, s, PRT_ERR_FORMAT, "zero width or height");
    snprintf(s, sizeof s, "%s-Y 2 +X 0\n", ok_head);
    expect_bad_str(dir, s, PRT_ERR_FORMAT, "zero width or height");
    snprintf(s, sizeof s, "%s-Y 99999999999999999999999 +X 3\n", ok_head);
    expect_bad_str(dir, s, PRT_ERR_FORMAT, "bad size");
    snprintf(s, sizeof s, "%s-Y 70000 +X 70000\n", ok_head); /* refused before allocating */
    expect_bad_str(dir, s, PRT_ERR_UNSUPPORTED, "larger than");
    snprintf(s, sizeof s, "%s-Y 30000 +X 30000\n", ok_head); /* each side fine, 9e8 pixels not */
    expect_bad_str(dir, s, PRT_ERR_UNSUPPORTED, "larger than");
    const char *orient[] = {"+X 3 -Y 2\n", "-Y 2 -X 3\n", "+Y 2 -X 3\n", "-X 3 +Y 2\n"};
    for (size_t k = 0; k < 4; k++) {
        snprintf(s, sizeof s, "%s%s", ok_head, orient[k]);
        expect_bad_str(dir, s, PRT_ERR_UNSUPPORTED, "orientation");
    }
    char longline[5000];
    memset(longline, 'a', sizeof longline);
    memcpy(longline, "#?RADIANCE\n", 11);
    longline[sizeof longline - 1] = '\n';
    expect_bad(dir, longline, sizeof longline, PRT_ERR_FORMAT, "header line longer");

    /* Truncated pixel data: flat, and run-length in the middle of a run. */
    buf_t b = {0};
    put_str(&b, ok_head);
    put_str(&b, "-Y 2 +X 3\n");
    const unsigned char flat[] = {128, 128, 128, 128, 128, 128, 128, 128, 128, 128, 128, 128,
                                  128, 128, 128, 128};
    put(&b, flat, sizeof flat); /* 4 of 6 pixels */
    expect_bad(dir, b.data, b.len, PRT_ERR_FORMAT, "truncated at scanline 1");
    b.len = 0;
    put_str(&b, ok_head);
    put_str(&b, "-Y 1 +X 10\n");
    const unsigned char rle_trunc[] = {2, 2, 0, 10, 138, 128, 138, 128, 5, 1, 2};
    put(&b, rle_trunc, sizeof rle_trunc);
    expect_bad(dir, b.data, b.len, PRT_ERR_FORMAT, "truncated at scanline 0");
    b.len = 0;
    put_str(&b, ok_head);
    put_str(&b, "-Y 1 +X 10\n");
    put(&b, rle_trunc, 4); /* the marker only */
    expect_bad(dir, b.data, b.len, PRT_ERR_FORMAT, "truncated at scanline 0");
    /* A run past the end of the scanline, a literal past it, a zero count. */
    const unsigned char overrun[] = {2, 2, 0, 10, 139, 128};
    const unsigned char lit_over[] = {2, 2, 0, 10, 5, 1, 2, 3, 4, 5, 6, 1, 2, 3, 4, 5, 6};
    const unsigned char zero[] = {2, 2, 0, 10, 0, 128};
    const unsigned char wrong_w[] = {2, 2, 0, 11, 139, 128};
    const struct { const unsigned char *p; size_t n; const char *word; } rle_bad[] = {
        {overrun, sizeof overrun, "a run of 11 overruns"},
        {lit_over, sizeof lit_over, "literal bytes overrun"},
        {zero, sizeof zero, "a run of length 0"},
        {wrong_w, sizeof wrong_w, "gives width 11, expected 10"}};
    for (size_t k = 0; k < 4; k++) {
        b.len = 0;
        put_str(&b, ok_head);
        put_str(&b, "-Y 1 +X 10\n");
        put(&b, rle_bad[k].p, rle_bad[k].n);
        expect_bad(dir, b.data, b.len, PRT_ERR_FORMAT, rle_bad[k].word);
    }
    /* Old-style run-length encoding: a 1, 1, 1, n pixel. */
    b.len = 0;
    put_str(&b, ok_head);
    put_str(&b, "-Y 1 +X 3\n");
    const unsigned char old[] = {128, 128, 128, 128, 1, 1, 1, 1, 128, 128, 128, 128};
    put(&b, old, sizeof old);
    expect_bad(dir, b.data, b.len, PRT_ERR_UNSUPPORTED, "old-style run-length");
    free(b.data);

    /* A missing file, and a missing file through the envmap loader. */
    prt_image_t img = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_rgbe_read(tu_path(dir, "missing.hdr"), &img, &err), PRT_ERR_IO);
    assert_non_null(strstr(err.msg, "missing.hdr"));
    assert_int_equal(prt_rgbe_read(NULL, &img, &err), PRT_ERR_ARG);
    tu_rmtree(dir);
}

/* Every truncation of a valid run-length file is refused cleanly (code, no crash, no leak
 * under ASan), never read as an image. */
static void test_every_truncation(void **state)
{
    (void)state;
    char dir[256];
    snprintf(dir, sizeof dir, "%s", tu_tmpdir());
    const int w = 19, h = 3;
    unsigned char *px = make_pixels(w, h, 5);
    buf_t b = {0};
    put_header(&b, w, h);
    for (int y = 0; y < h; y++) put_rle_scanline(&b, px + 4 * (size_t)y * w, w);
    for (size_t n = 0; n < b.len; n++) {
        FILE *f = fmemopen(b.data, n ? n : 1, "rb");
        assert_non_null(f);
        if (n == 0) fgetc(f); /* an empty stream */
        prt_image_t img = {0};
        prt_err_t err = {0};
        prt_rc_t rc = prt_rgbe_read_stream(f, "cut", &img, &err);
        fclose(f);
        if (rc != PRT_ERR_FORMAT) fail_msg("%zu of %zu bytes: %s %s", n, b.len, prt_rc_name(rc), err.msg);
        assert_null(img.pixels);
    }
    free(b.data);
    free(px);
    tu_rmtree(dir);
}

/* Seeded random damage (one to four bytes changed) of a valid file: any code may come
 * back, but never a crash, a leak or an out-of-bounds access (ASan), and a failure leaves
 * the image zeroed. */
static void test_random_damage(void **state)
{
    (void)state;
    const int w = 23, h = 4;
    unsigned char *px = make_pixels(w, h, 11);
    buf_t b = {0};
    put_header(&b, w, h);
    for (int y = 0; y < h; y++) put_rle_scanline(&b, px + 4 * (size_t)y * w, w);
    unsigned char *copy = malloc(b.len);
    unsigned s = 12345;
    int ok = 0;
    for (int trial = 0; trial < 3000; trial++) {
        memcpy(copy, b.data, b.len);
        s = s * 1103515245u + 12345u;
        int n = 1 + (int)((s >> 16) % 4);
        for (int k = 0; k < n; k++) {
            s = s * 1103515245u + 12345u;
            size_t at = (s >> 8) % b.len;
            s = s * 1103515245u + 12345u;
            copy[at] = (unsigned char)(s >> 16);
        }
        FILE *f = fmemopen(copy, b.len, "rb");
        assert_non_null(f);
        prt_image_t img = {0};
        prt_err_t err = {0};
        prt_rc_t rc = prt_rgbe_read_stream(f, "damaged", &img, &err);
        fclose(f);
        if (rc == PRT_OK) {
            ok++;
            assert_true(img.width >= 1 && img.height >= 1 && img.pixels);
            for (size_t i = 0; i < 3 * (size_t)img.width * img.height; i++)
                assert_true(isfinite(img.pixels[i]) && img.pixels[i] >= 0);
        } else {
            assert_null(img.pixels);
            assert_true(err.msg[0] != '\0');
        }
        prt_image_free(&img);
    }
    print_message("random damage: %d of 3000 still read\n", ok);
    free(copy);
    free(b.data);
    free(px);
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
