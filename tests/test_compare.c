/* test_compare.c: `prt-coordinator compare` end to end (the real program on EXR files written
 * here): identical files, a known perturbation against the closed forms, the coverage mask,
 * --layer, the heatmap PNG, and every error. */
#include "testutil.h"

#include "exr_io.h"
#include "png_io.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The channels of a render, in this order in an image_t. */
enum { CH = 10, MAXP = 64 };
static const char *const NAMES[CH] = {"R", "G", "B", "A", "diffuse.R", "diffuse.G", "diffuse.B",
                                      "specular.R", "specular.G", "specular.B"};
enum { ALL = (1 << CH) - 1, NO_A = ALL & ~(1 << 3) };

typedef struct image {
    int w, h;
    float ch[CH][MAXP]; /* plane of each channel, pixel y*w + x */
} image_t;

/* An image with every value v and A = 1. */
static void image_fill(image_t *im, int w, int h, float v)
{
    assert_true(w * h <= MAXP);
    im->w = w;
    im->h = h;
    for (int c = 0; c < CH; c++)
        for (int i = 0; i < w * h; i++) im->ch[c][i] = c == 3 ? 1.0f : v;
}

/* Writes the channels whose bit is set in mask. */
static void image_write(const image_t *im, const char *path, unsigned mask)
{
    const char *names[CH];
    const float *planes[CH];
    size_t n = 0;
    for (int c = 0; c < CH; c++)
        if (mask >> c & 1) {
            names[n] = NAMES[c];
            planes[n++] = im->ch[c];
        }
    prt_err_t err = {0};
    if (prt_exr_write(path, im->w, im->h, n, names, planes, &err)) fail_msg("%s", err.msg);
}

static char out[16384];

/* Runs compare with the arguments; returns the exit status, output in out. */
static int run_compare(const char *args)
{
    static char cmd[16384];
    snprintf(cmd, sizeof cmd, "'%s' compare %s", tu_bin_path("prt-coordinator"), args);
    return tu_run(cmd, out, sizeof out);
}

/* The last line of out (without its newline) in a static buffer. */
static const char *last_line(void)
{
    static char line[1024];
    size_t n = strlen(out);
    while (n && out[n - 1] == '\n') n--;
    size_t b = n;
    while (b && out[b - 1] != '\n') b--;
    snprintf(line, sizeof line, "%.*s", (int)(n - b), out + b);
    return line;
}

static void parse(double *relerr, double *psnr, double *maxabs)
{
    const char *l = last_line();
    if (sscanf(l, "compare: relerr=%lf psnr=%lf maxabs=%lf", relerr, psnr, maxabs) != 3)
        fail_msg("last line '%s'", l);
}

static size_t pixels_compared(void)
{
    const char *p = strstr(out, "pixels=");
    if (!p) fail_msg("no pixels= in '%s'", out);
    return (size_t)strtoul(p + 7, NULL, 10);
}

static void assert_close(double got, double want, const char *what)
{
    if (!(fabs(got - want) <= 1e-7 * fabs(want) + 1e-12))
        fail_msg("%s: %.12g, expected %.12g\n%s", what, got, want, out);
}

static char args[4096];
static const char *two(const char *a, const char *b, const char *more)
{
    snprintf(args, sizeof args, "'%s' '%s' %s", a, b, more ? more : "");
    return args;
}

static void test_identical(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    image_t im;
    image_fill(&im, 5, 3, 0.25f);
    for (int i = 0; i < 15; i++) im.ch[0][i] = 0.1f * (float)i;
    const char *a = tu_path(dir, "a.exr"), *b = tu_path(dir, "b.exr");
    image_write(&im, a, ALL);
    image_write(&im, b, ALL);
    for (int k = 0; k < 3; k++) {
        static const char *const layer[] = {"", "--layer diffuse", "--layer specular --mask all"};
        assert_int_equal(run_compare(two(a, b, layer[k])), 0);
        assert_string_equal(last_line(), "compare: relerr=0 psnr=inf maxabs=0");
        assert_int_equal(pixels_compared(), 15);
    }
    tu_rmtree(dir);
}

/* B's beauty values b_i = (i % 7 + 1) / 8, one value of A off by 0.25: relerr = 0.25 / ||b||,
 * maxabs = 0.25, psnr = 10 log10(peak^2 * 3P / 0.25^2) with peak = max b = 7/8. */
static void test_perturbation(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    image_t ib, ia;
    image_fill(&ib, 4, 4, 0.5f);
    double sum_b2 = 0;
    for (int c = 0; c < 3; c++)
        for (int i = 0; i < 16; i++) {
            ib.ch[c][i] = (float)((c * 16 + i) % 7 + 1) / 8.0f;
            sum_b2 += (double)ib.ch[c][i] * ib.ch[c][i];
        }
    ia = ib;
    ia.ch[1][5] += 0.25f;
    ia.ch[2][9] -= 0.125f;
    const char *a = tu_path(dir, "a.exr"), *b = tu_path(dir, "b.exr");
    image_write(&ia, a, ALL);
    image_write(&ib, b, ALL);
    assert_int_equal(run_compare(two(a, b, NULL)), 0);
    double relerr, psnr, maxabs, d2 = 0.25 * 0.25 + 0.125 * 0.125;
    parse(&relerr, &psnr, &maxabs);
    assert_close(relerr, sqrt(d2) / sqrt(sum_b2), "relerr");
    assert_close(maxabs, 0.25, "maxabs");
    assert_close(psnr, 10 * log10(0.875 * 0.875 / (d2 / 48)), "psnr");
    assert_int_equal(pixels_compared(), 16);
    /* Swapped, the reference is the other file. */
    double sum_a2 = 0, peak_a = 0;
    for (int c = 0; c < 3; c++)
        for (int i = 0; i < 16; i++) {
            sum_a2 += (double)ia.ch[c][i] * ia.ch[c][i];
            if (ia.ch[c][i] > peak_a) peak_a = ia.ch[c][i];
        }
    assert_int_equal(run_compare(two(b, a, NULL)), 0);
    parse(&relerr, &psnr, &maxabs);
    assert_close(relerr, sqrt(d2) / sqrt(sum_a2), "relerr swapped");
    assert_close(psnr, 10 * log10(peak_a * peak_a / (d2 / 48)), "psnr swapped");
    tu_rmtree(dir);
}

/* Pixels count when A > 0.5 in both files; a file without A covers everything. */
static void test_mask(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    image_t ia, ib;
    image_fill(&ib, 4, 2, 1.0f);
    ia = ib;
    ia.ch[3][0] = 0.0f;  /* not covered in A: a big error here does not count */
    ia.ch[0][0] = 100.0f;
    ib.ch[3][1] = 0.5f;  /* 0.5 is not covered: neither does this one */
    ia.ch[1][1] = -50.0f;
    ia.ch[3][2] = 0.51f; /* covered in both: error 0.5 in R */
    ia.ch[0][2] = 1.5f;
    const char *a = tu_path(dir, "a.exr"), *b = tu_path(dir, "b.exr");
    const char *bn = tu_path(dir, "b_noalpha.exr");
    image_write(&ia, a, ALL);
    image_write(&ib, b, ALL);
    image_write(&ib, bn, NO_A);
    double relerr, psnr, maxabs;

    assert_int_equal(run_compare(two(a, b, NULL)), 0);
    parse(&relerr, &psnr, &maxabs);
    assert_int_equal(pixels_compared(), 6);
    assert_close(maxabs, 0.5, "maxabs, coverage");
    assert_close(relerr, 0.5 / sqrt(18.0), "relerr, coverage");

    /* B without A: A.exr's coverage alone (pixel 1 counts now). */
    assert_int_equal(run_compare(two(a, bn, NULL)), 0);
    parse(&relerr, &psnr, &maxabs);
    assert_int_equal(pixels_compared(), 7);
    assert_close(maxabs, 51, "maxabs, B without A");
    assert_close(relerr, sqrt(0.25 + 51.0 * 51.0) / sqrt(21.0), "relerr, B without A");

    /* --mask all: every pixel. */
    assert_int_equal(run_compare(two(a, b, "--mask all")), 0);
    parse(&relerr, &psnr, &maxabs);
    assert_int_equal(pixels_compared(), 8);
    assert_close(maxabs, 99, "maxabs, all");
    assert_close(relerr, sqrt(99.0 * 99 + 51.0 * 51 + 0.25) / sqrt(24.0), "relerr, all");
    assert_int_equal(run_compare(two(a, b, "--mask coverage")), 0);
    assert_int_equal(pixels_compared(), 6);
    tu_rmtree(dir);
}

/* --layer picks R,G,B, diffuse.* or specular.*: a difference in one layer only shows there. */
static void test_layer(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    image_t ia, ib;
    image_fill(&ib, 3, 3, 2.0f);
    ia = ib;
    ia.ch[5][4] = 3.0f;  /* diffuse.G: +1 */
    ia.ch[9][0] = 1.75f; /* specular.B: -0.25 */
    const char *a = tu_path(dir, "a.exr"), *b = tu_path(dir, "b.exr");
    image_write(&ia, a, ALL);
    image_write(&ib, b, ALL);
    double relerr, psnr, maxabs;
    assert_int_equal(run_compare(two(a, b, "--layer beauty")), 0);
    assert_string_equal(last_line(), "compare: relerr=0 psnr=inf maxabs=0");
    assert_int_equal(run_compare(two(a, b, "--layer diffuse")), 0);
    parse(&relerr, &psnr, &maxabs);
    assert_close(maxabs, 1, "diffuse maxabs");
    assert_close(relerr, 1 / sqrt(27 * 4.0), "diffuse relerr");
    assert_close(psnr, 10 * log10(4 / (1 / 27.0)), "diffuse psnr");
    assert_int_equal(run_compare(two(a, b, "--layer specular")), 0);
    parse(&relerr, &psnr, &maxabs);
    assert_close(maxabs, 0.25, "specular maxabs");
    assert_close(relerr, 0.25 / sqrt(27 * 4.0), "specular relerr");
    tu_rmtree(dir);
}

/* The heatmap: the image's size, black where not compared, viridis 0 where the error is 0 and
 * viridis 1 where it is largest. */
static void test_heatmap(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    image_t ia, ib;
    image_fill(&ib, 6, 4, 1.0f);
    ia = ib;
    ia.ch[3][0] = 0.0f;  /* (0, 0) not covered */
    ib.ch[3][23] = 0.0f; /* (5, 3) not covered */
    ia.ch[1][7] = 2.0f;  /* (1, 1): the largest error */
    ia.ch[0][13] = 1.5f; /* (1, 2): 0.2126 * 0.5 of it */
    const char *a = tu_path(dir, "a.exr"), *b = tu_path(dir, "b.exr");
    const char *png = tu_path(dir, "heat.png");
    image_write(&ia, a, ALL);
    image_write(&ib, b, ALL);
    char more[600];
    snprintf(more, sizeof more, "--heatmap '%s'", png);
    assert_int_equal(run_compare(two(a, b, more)), 0);
    assert_non_null(strstr(out, "heatmap="));
    int w = 0, h = 0;
    uint8_t *rgb = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_png_read_rgb8(png, &w, &h, &rgb, &err), PRT_OK);
    assert_int_equal(w, 6);
    assert_int_equal(h, 4);
    const uint8_t black[3] = {0, 0, 0}, v0[3] = {68, 1, 84}, v1[3] = {253, 231, 37};
    assert_memory_equal(rgb + 3 * 0, black, 3);
    assert_memory_equal(rgb + 3 * 23, black, 3);
    assert_memory_equal(rgb + 3 * 7, v1, 3);
    for (int i = 1; i < 23; i++) {
        if (i == 7 || i == 13) continue;
        assert_memory_equal(rgb + 3 * i, v0, 3);
    }
    /* t = 0.2126 * 0.5 / 0.7152 = 0.14863: 8t = 1.189, between stops 1 (72,40,120) and 2
     * (62,73,137), 0.189 of the way: (70.1, 46.2, 123.2) rounded. */
    const uint8_t mid[3] = {70, 46, 123};
    assert_memory_equal(rgb + 3 * 13, mid, 3);
    free(rgb);

    /* Identical files: every compared pixel viridis 0. */
    assert_int_equal(run_compare(two(b, b, more)), 0);
    assert_int_equal(prt_png_read_rgb8(png, &w, &h, &rgb, &err), PRT_OK);
    assert_memory_equal(rgb + 3 * 23, black, 3);
    assert_memory_equal(rgb + 3 * 7, v0, 3);
    free(rgb);
    tu_rmtree(dir);
}

/* One line on stderr naming the problem; 1 for the files, 2 for the command line. */
static void expect_error(int want_rc, const char *args_, const char *pattern)
{
    int rc = run_compare(args_);
    size_t n = strlen(out), lines = 0;
    for (size_t i = 0; i < n; i++) lines += out[i] == '\n';
    if (rc != want_rc || lines != 1 || !strstr(out, pattern))
        fail_msg("compare %s: rc=%d (want %d), output '%s' (want one line with '%s')", args_, rc,
                 want_rc, out, pattern);
}

static void test_errors(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    image_t im, small;
    image_fill(&im, 4, 4, 1.0f);
    image_fill(&small, 4, 3, 1.0f);
    const char *a = tu_path(dir, "a.exr"), *s = tu_path(dir, "small.exr");
    const char *nodiff = tu_path(dir, "nodiff.exr"), *text = tu_path(dir, "text.exr");
    const char *uncov = tu_path(dir, "uncovered.exr"), *missing = tu_path(dir, "missing.exr");
    image_write(&im, a, ALL);
    image_write(&small, s, ALL);
    image_write(&im, nodiff, ALL & ~(1 << 5) & ~(1 << 6)); /* no diffuse.G, diffuse.B */
    for (int i = 0; i < 16; i++) im.ch[3][i] = 0;
    image_write(&im, uncov, ALL);
    tu_write_file(text, "not an image\n", 13);

    expect_error(1, two(a, s, NULL), "sizes differ");
    expect_error(1, two(a, nodiff, "--layer diffuse"), "diffuse.G, diffuse.B");
    expect_error(1, two(nodiff, a, "--layer diffuse --mask all"), "nodiff.exr: no channel diffuse.G, diffuse.B");
    expect_error(1, two(a, text, NULL), "text.exr");
    expect_error(1, two(missing, a, NULL), "missing.exr");
    expect_error(1, two(a, uncov, NULL), "--mask all");
    assert_int_equal(run_compare(two(a, uncov, "--mask all")), 0);
    assert_int_equal(run_compare(two(a, nodiff, NULL)), 0); /* beauty needs no diffuse */
    expect_error(2, two(a, a, "--layer normal"), "--layer: 'normal'");
    expect_error(2, two(a, a, "--mask some"), "--mask: 'some'");
    expect_error(2, two(a, a, "--bogus"), "unknown option '--bogus'");
    expect_error(2, two(a, a, "--heatmap"), "needs a value");
    expect_error(2, two(a, a, "c.exr"), "one file too many");
    snprintf(args, sizeof args, "'%s'", a);
    expect_error(2, args, "needs two files");
    assert_int_equal(run_compare("--help"), 0);
    assert_non_null(strstr(out, "compare: relerr=E psnr=P maxabs=M"));
    tu_rmtree(dir);
}

int main(void)
{
    if (!tu_bin_path("prt-coordinator")) {
        fprintf(stderr, "PRT_BIN_DIR is not set\n");
        return 1;
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_identical),  cmocka_unit_test(test_perturbation),
        cmocka_unit_test(test_mask),       cmocka_unit_test(test_layer),
        cmocka_unit_test(test_heatmap),    cmocka_unit_test(test_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
