/* test_exr.c: EXR reading and writing: bit-exact round trips of float layers, every layout
 * the reader must handle (pixel types, scan lines and tiles, every compression, data window
 * offsets, Y and RGBA), the real DWAB world maps in data/, concurrent reads, and damaged
 * files (missing, empty, random, truncated, header only, NaN, absurd sizes). */
#include "testutil.h"

#include "exr_io.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *MAPS[] = {"city", "courtyard", "forest", "interior",
                             "night", "studio", "sunrise", "sunset"};
#define NMAPS (sizeof MAPS / sizeof MAPS[0])

static uint64_t rng_state;
static uint32_t rng(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (uint32_t)(rng_state >> 16);
}

/* A finite float with random bits (denormals, -0 and huge values included). */
static float random_float(void)
{
    for (;;) {
        uint32_t b = rng();
        float f;
        memcpy(&f, &b, sizeof f);
        if (isfinite(f)) return f;
    }
}


static unsigned char *read_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *b = malloc((size_t)n + 1);
    assert_non_null(b);
    assert_int_equal(fread(b, 1, (size_t)n, f), (size_t)n);
    fclose(f);
    *len = (size_t)n;
    return b;
}

/* Offset just past the (single-part) header: attributes name\0 type\0 size value, ended by
 * an empty name. */
static size_t header_end(const unsigned char *b, size_t len)
{
    size_t i = 8;
    for (;;) {
        assert_true(i < len);
        if (b[i] == 0) return i + 1;
        while (b[i]) i++;
        i++;
        while (b[i]) i++;
        i++;
        uint32_t size = b[i] | b[i + 1] << 8 | b[i + 2] << 16 | (uint32_t)b[i + 3] << 24;
        i += 4 + size;
    }
}

/* Offset of the 16 bytes of the dataWindow attribute's value. */
static size_t data_window_at(const unsigned char *b, size_t len)
{
    static const char key[] = "dataWindow\0box2i\0";
    for (size_t i = 8; i + sizeof key + 4 < len; i++)
        if (memcmp(b + i, key, sizeof key - 1) == 0) return i + sizeof key - 1 + 4;
    fail_msg("no dataWindow attribute");
    return 0;
}

static void put_i32(unsigned char *b, int32_t v)
{
    uint32_t u = (uint32_t)v;
    b[0] = u & 255; b[1] = u >> 8 & 255; b[2] = u >> 16 & 255; b[3] = u >> 24;
}

static void assert_msg_names(const prt_err_t *err, const char *path)
{
    if (!strstr(err->msg, path)) fail_msg("message '%s' does not name %s", err->msg, path);
    assert_null(strchr(err->msg, '\n'));
}

/* Float layers, scan lines, ZIP: every value back bit for bit, by prt_exr_read (R, G, B)
 * and by name through prt_exr_read_channels. */
static void test_float_layers_roundtrip(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    const int W = 37, H = 23;
    const char *names[] = {"R", "G", "B", "diffuse.R", "diffuse.G", "diffuse.B", "depth.Z"};
    enum { NC = 7 };
    float *planes[NC];
    rng_state = 0x9E3779B97F4A7C15ull;
    for (int k = 0; k < NC; k++) {
        planes[k] = malloc(sizeof(float) * W * H);
        for (int i = 0; i < W * H; i++) planes[k][i] = random_float();
    }
    planes[0][0] = -0.0f;
    planes[1][1] = 1e-45f;       /* smallest denormal */
    planes[2][2] = 3.4028235e38f; /* FLT_MAX */
    const char *path = tu_path(dir, "layers.exr");
    prt_err_t err = {0};
    assert_int_equal(prt_exr_write(path, W, H, NC, names, (const float *const *)planes, &err), PRT_OK);

    prt_image_t img = {0};
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_OK);
    assert_int_equal(img.width, W);
    assert_int_equal(img.height, H);
    assert_int_equal(img.channels, 3);
    for (int i = 0; i < W * H; i++)
        for (int c = 0; c < 3; c++)
            assert_memory_equal(&img.pixels[i * 3 + c], &planes[c][i], sizeof(float));
    prt_image_free(&img);
    prt_image_free(&img); /* twice is safe */

    const char *pick[] = {"depth.Z", "diffuse.B", "R", "diffuse.G"};
    const int from[] = {6, 5, 0, 4};
    assert_int_equal(prt_exr_read_channels(path, 4, pick, &img, &err), PRT_OK);
    assert_int_equal(img.channels, 4);
    for (int i = 0; i < W * H; i++)
        for (int c = 0; c < 4; c++)
            assert_memory_equal(&img.pixels[i * 4 + c], &planes[from[c]][i], sizeof(float));
    prt_image_free(&img);

    const char *missing[] = {"R", "specular.R"};
    assert_int_equal(prt_exr_read_channels(path, 2, missing, &img, &err), PRT_ERR_UNSUPPORTED);
    assert_msg_names(&err, path);
    assert_non_null(strstr(err.msg, "specular.R"));
    assert_null(img.pixels);
    for (int k = 0; k < NC; k++) free(planes[k]);
    tu_rmtree(dir);
}

static const prt_exr_compression_t COMPRESSIONS[] = {
    PRT_EXR_NONE, PRT_EXR_RLE, PRT_EXR_ZIPS, PRT_EXR_ZIP, PRT_EXR_PIZ,
    PRT_EXR_PXR24, PRT_EXR_B44, PRT_EXR_B44A, PRT_EXR_DWAA, PRT_EXR_DWAB};
static const char *COMPRESSION_NAMES[] = {"none", "rle", "zips", "zip", "piz",
                                          "pxr24", "b44", "b44a", "dwaa", "dwab"};

/* Whether a compression can change values of this pixel type. */
static int lossy(prt_exr_compression_t c, prt_exr_pixel_t t)
{
    switch (c) {
    case PRT_EXR_PXR24: return t == PRT_EXR_PIXEL_FLOAT;
    case PRT_EXR_B44: case PRT_EXR_B44A: return t == PRT_EXR_PIXEL_HALF;
    case PRT_EXR_DWAA: case PRT_EXR_DWAB: return t != PRT_EXR_PIXEL_UINT;
    default: return 0;
    }
}

/* Every pixel type x scan lines / two tile shapes x every compression, with a data window
 * that does not start at (0, 0) and a size that is no multiple of any block. The values
 * (integers 0..63, exact in half, float and uint) come back exactly from every lossless
 * combination; lossy ones stay finite and close. */
static void test_every_layout(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    const int W = 37, H = 23;
    const char *names[] = {"R", "G", "B"};
    float *planes[3];
    for (int c = 0; c < 3; c++) {
        planes[c] = malloc(sizeof(float) * W * H);
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++)
                planes[c][y * W + x] = (float)((x + 2 * y + 21 * c) % 64);
    }
    const prt_exr_pixel_t types[] = {PRT_EXR_PIXEL_FLOAT, PRT_EXR_PIXEL_HALF, PRT_EXR_PIXEL_UINT};
    const int tiles[][2] = {{0, 0}, {16, 16}, {7, 5}};
    double worst_lossy = 0, worst_mean = 0;
    for (size_t t = 0; t < 3; t++)
        for (size_t l = 0; l < 3; l++)
            for (size_t c = 0; c < sizeof COMPRESSIONS / sizeof COMPRESSIONS[0]; c++) {
                prt_exr_write_opts_t o = {0};
                o.pixel_type = types[t];
                o.compression = COMPRESSIONS[c];
                o.tile_width = tiles[l][0];
                o.tile_height = tiles[l][1];
                o.origin_x = -3;
                o.origin_y = 5;
                char name[64];
                snprintf(name, sizeof name, "t%zu-l%zu-%s.exr", t, l, COMPRESSION_NAMES[c]);
                const char *path = tu_path(dir, name);
                prt_err_t err = {0};
                prt_rc_t rc = prt_exr_write_ex(path, W, H, 3, names, (const float *const *)planes, &o, &err);
                if (rc != PRT_OK) fail_msg("%s: write: %s", name, err.msg);
                prt_image_t img = {0};
                rc = prt_exr_read(path, &img, &err);
                if (rc != PRT_OK) fail_msg("%s: read: %s", name, err.msg);
                assert_int_equal(img.width, W);
                assert_int_equal(img.height, H);
                assert_int_equal(img.channels, 3);
                double max_err = 0, sum_err = 0;
                for (int i = 0; i < W * H; i++)
                    for (int k = 0; k < 3; k++) {
                        double e = fabs(img.pixels[i * 3 + k] - planes[k][i]);
                        max_err = fmax(max_err, e);
                        sum_err += e;
                    }
                if (lossy(COMPRESSIONS[c], types[t])) {
                    /* B44 on this saw-tooth pattern (a jump of 63 every 32 pixels) errs by
                     * up to 8 at the jumps; everything else by about 1. */
                    double mean_err = sum_err / (3.0 * W * H);
                    worst_lossy = fmax(worst_lossy, max_err);
                    worst_mean = fmax(worst_mean, mean_err);
                    if (max_err > 12.0 || mean_err > 1.0)
                        fail_msg("%s: lossy error max %g mean %g", name, max_err, mean_err);
                } else if (max_err != 0) {
                    fail_msg("%s: lossless error %g", name, max_err);
                }
                prt_image_free(&img);
            }
    print_message("lossy layouts on values 0..63: worst max error %g, worst mean error %g\n",
                  worst_lossy, worst_mean);
    for (int c = 0; c < 3; c++) free(planes[c]);
    tu_rmtree(dir);
}

/* A luminance-only file reads as one channel; R, G, B, A as four; files without usable
 * channels are PRT_ERR_UNSUPPORTED with the channels they have in the message. */
static void test_channel_sets(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    const int W = 5, H = 3;
    float a[15], b[15], c[15], d[15];
    for (int i = 0; i < 15; i++) a[i] = i * 0.5f, b[i] = i + 100.0f, c[i] = -i, d[i] = 0.25f;
    const float *pl[] = {a, b, c, d};
    prt_err_t err = {0};
    prt_image_t img = {0};

    const char *y_name[] = {"Y"};
    prt_exr_write_opts_t half = {.pixel_type = PRT_EXR_PIXEL_HALF, .compression = PRT_EXR_PIZ};
    const char *path = tu_path(dir, "y.exr");
    assert_int_equal(prt_exr_write_ex(path, W, H, 1, y_name, pl, &half, &err), PRT_OK);
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_OK);
    assert_int_equal(img.channels, 1);
    for (int i = 0; i < 15; i++) assert_true(img.pixels[i] == a[i]);
    prt_image_free(&img);

    /* A and B before R and G: the order in the file does not matter. */
    const char *rgba[] = {"A", "B", "G", "R"};
    path = tu_path(dir, "rgba.exr");
    assert_int_equal(prt_exr_write(path, W, H, 4, rgba, pl, &err), PRT_OK);
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_OK);
    assert_int_equal(img.channels, 4);
    for (int i = 0; i < 15; i++) {
        assert_true(img.pixels[4 * i + 0] == d[i]);
        assert_true(img.pixels[4 * i + 1] == c[i]);
        assert_true(img.pixels[4 * i + 2] == b[i]);
        assert_true(img.pixels[4 * i + 3] == a[i]);
    }
    prt_image_free(&img);

    const char *layered[] = {"diffuse.R", "diffuse.G", "diffuse.B"};
    path = tu_path(dir, "layered.exr");
    assert_int_equal(prt_exr_write(path, W, H, 3, layered, pl, &err), PRT_OK);
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_ERR_UNSUPPORTED);
    assert_msg_names(&err, path);
    assert_non_null(strstr(err.msg, "diffuse.R"));
    assert_null(img.pixels);

    const char *rg[] = {"R", "G"};
    path = tu_path(dir, "rg.exr");
    assert_int_equal(prt_exr_write(path, W, H, 2, rg, pl, &err), PRT_OK);
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_ERR_UNSUPPORTED);
    assert_msg_names(&err, path);

    const char *yc[] = {"Y", "RY", "BY"};
    path = tu_path(dir, "yc.exr");
    assert_int_equal(prt_exr_write(path, W, H, 3, yc, pl, &err), PRT_OK);
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_ERR_UNSUPPORTED);
    assert_msg_names(&err, path);
    tu_rmtree(dir);
}

/* A NaN or an infinity is PRT_ERR_NUMERIC naming the pixel and the channel. */
static void test_non_finite(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    const int W = 9, H = 8;
    float r[72] = {0}, g[72] = {0}, b[72] = {0};
    const float *pl[] = {r, g, b};
    const char *names[] = {"R", "G", "B"};
    prt_err_t err = {0};
    prt_image_t img = {0};

    g[7 * W + 5] = NAN;
    const char *path = tu_path(dir, "nan.exr");
    assert_int_equal(prt_exr_write(path, W, H, 3, names, pl, &err), PRT_OK);
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_ERR_NUMERIC);
    assert_msg_names(&err, path);
    assert_non_null(strstr(err.msg, "NaN"));
    assert_non_null(strstr(err.msg, "x=5 y=7 channel G"));
    assert_null(img.pixels);

    g[7 * W + 5] = 0;
    b[2 * W + 8] = -INFINITY;
    path = tu_path(dir, "inf.exr");
    assert_int_equal(prt_exr_write(path, W, H, 3, names, pl, &err), PRT_OK);
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "x=8 y=2 channel B"));

    /* 1e6 overflows half to inf. */
    b[2 * W + 8] = 0;
    r[0] = 1e6f;
    prt_exr_write_opts_t half = {.pixel_type = PRT_EXR_PIXEL_HALF};
    path = tu_path(dir, "half-inf.exr");
    assert_int_equal(prt_exr_write_ex(path, W, H, 3, names, pl, &half, &err), PRT_OK);
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_ERR_NUMERIC);
    assert_non_null(strstr(err.msg, "x=0 y=0 channel R"));
    tu_rmtree(dir);
}

/* Writes a small valid RGB file and returns its bytes. */
static unsigned char *small_file(const char *path, size_t *len, prt_exr_write_opts_t *o)
{
    const int W = 40, H = 40;
    float *pl[3];
    for (int c = 0; c < 3; c++) {
        pl[c] = malloc(sizeof(float) * W * H);
        for (int i = 0; i < W * H; i++) pl[c][i] = (float)sin(i * 0.01 + c);
    }
    const char *names[] = {"R", "G", "B"};
    prt_err_t err = {0};
    assert_int_equal(prt_exr_write_ex(path, W, H, 3, names, (const float *const *)pl, o, &err), PRT_OK);
    for (int c = 0; c < 3; c++) free(pl[c]);
    return read_all(path, len);
}

/* Reads a damaged file: the code must be one of the expected, the message must name the
 * file, and the image stays empty. */
static prt_rc_t read_bad(const char *path)
{
    prt_err_t err = {0};
    prt_image_t img = {0};
    prt_rc_t rc = prt_exr_read(path, &img, &err);
    if (rc == PRT_OK) {
        prt_image_free(&img);
        return rc;
    }
    assert_int_equal(err.rc, rc);
    assert_msg_names(&err, path);
    assert_null(img.pixels);
    return rc;
}

static void test_bad_files(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    prt_err_t err = {0};
    prt_image_t img = {0};

    const char *path = tu_path(dir, "missing.exr");
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_ERR_IO);
    assert_msg_names(&err, path);
    assert_int_equal(read_bad(dir), PRT_ERR_IO); /* a directory */

    path = tu_path(dir, "empty.exr");
    tu_write_file(path, "", 0);
    assert_int_equal(read_bad(path), PRT_ERR_FORMAT);

    rng_state = 12345;
    unsigned char junk[4096];
    for (size_t i = 0; i < sizeof junk; i++) junk[i] = (unsigned char)rng();
    path = tu_path(dir, "random.exr");
    tu_write_file(path, junk, sizeof junk);
    assert_int_equal(read_bad(path), PRT_ERR_FORMAT);
    /* Valid magic number and version, then garbage. */
    const unsigned char head[8] = {0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0};
    for (int trial = 0; trial < 50; trial++) {
        for (size_t i = 0; i < sizeof junk; i++) junk[i] = (unsigned char)rng();
        memcpy(junk, head, 8);
        tu_write_file(path, junk, sizeof junk);
        prt_rc_t rc = read_bad(path);
        assert_true(rc == PRT_ERR_FORMAT || rc == PRT_ERR_UNSUPPORTED);
    }

    /* A real file, scan lines and tiled, truncated at several lengths, the header alone
     * among them. */
    prt_exr_write_opts_t layouts[] = {{0}, {.compression = PRT_EXR_PIZ, .tile_width = 16, .tile_height = 16},
                                      {.compression = PRT_EXR_NONE}};
    for (size_t l = 0; l < 3; l++) {
        size_t len;
        unsigned char *b = small_file(tu_path(dir, "good.exr"), &len, &layouts[l]);
        size_t hend = header_end(b, len);
        const size_t cuts[] = {1, 4, 7, 8, 20, hend - 1, hend, hend + 4, hend + 8, len / 2,
                               len - 100, len - 1};
        for (size_t k = 0; k < sizeof cuts / sizeof cuts[0]; k++) {
            path = tu_path(dir, "cut.exr");
            tu_write_file(path, b, cuts[k]);
            prt_rc_t rc = read_bad(path);
            if (rc != PRT_ERR_FORMAT)
                fail_msg("layout %zu cut at %zu of %zu: rc %d", l, cuts[k], len, (int)rc);
        }
        /* Bytes flipped anywhere: any code, no crash, the file named. */
        for (size_t k = 8; k < len; k += 37) {
            unsigned char save = b[k];
            b[k] ^= 0x5a;
            path = tu_path(dir, "flip.exr");
            tu_write_file(path, b, len);
            (void)read_bad(path);
            b[k] = save;
        }
        free(b);
    }
    tu_rmtree(dir);
}

/* A header claiming an enormous image is refused before anything is allocated; an
 * inverted data window is malformed. */
static void test_absurd_sizes(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    size_t len;
    unsigned char *b = small_file(tu_path(dir, "good.exr"), &len, NULL);
    size_t at = data_window_at(b, len);
    const int32_t windows[][4] = {{0, 0, 1 << 30, 39},          /* 2^30 wide */
                                  {0, 0, 39, 2000000000},        /* 2e9 rows */
                                  {-2000000000, 0, 2000000000, 1}, /* wider than int */
                                  {0, 0, 30000, 30000}};         /* too many pixels */
    for (size_t k = 0; k < 4; k++) {
        for (int i = 0; i < 4; i++) put_i32(b + at + 4 * i, windows[k][i]);
        const char *path = tu_path(dir, "huge.exr");
        tu_write_file(path, b, len);
        prt_rc_t rc = read_bad(path);
        if (rc != PRT_ERR_UNSUPPORTED) fail_msg("window %zu: rc %d", k, (int)rc);
    }
    /* A size within the limits whose offset table cannot fit in the file: refused before
     * OpenEXR allocates the table (here 2048 x 256 tiles in a 20 kB file). */
    prt_exr_write_opts_t tiled = {.tile_width = 16, .tile_height = 16};
    size_t tlen;
    unsigned char *t = small_file(tu_path(dir, "tiled.exr"), &tlen, &tiled);
    size_t tat = data_window_at(t, tlen);
    const int32_t big[4] = {0, 0, 32767, 4095};
    for (int i = 0; i < 4; i++) put_i32(t + tat + 4 * i, big[i]);
    const char *tpath = tu_path(dir, "many-tiles.exr");
    tu_write_file(tpath, t, tlen);
    prt_err_t err = {0};
    prt_image_t img = {0};
    assert_int_equal(prt_exr_read(tpath, &img, &err), PRT_ERR_FORMAT);
    assert_non_null(strstr(err.msg, "chunks"));
    free(t);

    const int32_t inverted[4] = {10, 0, 5, 39};
    for (int i = 0; i < 4; i++) put_i32(b + at + 4 * i, inverted[i]);
    const char *path = tu_path(dir, "inverted.exr");
    tu_write_file(path, b, len);
    assert_int_equal(read_bad(path), PRT_ERR_FORMAT);
    free(b);
    tu_rmtree(dir);
}

/* A size field that differs from the bytes OpenEXR reads for the value (a box2i of 17
 * bytes; a channel list running past its 19 bytes, found by tests/fuzz_exr.c, after which
 * OpenEXR took a 1.6 GB attribute from the pixels) is refused before OpenEXR reads it. */
static void test_attribute_sizes(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    size_t len;
    unsigned char *b = small_file(tu_path(dir, "good.exr"), &len, NULL);
    put_i32(b + data_window_at(b, len) - 4, 17);
    const char *path = tu_path(dir, "box-17.exr");
    tu_write_file(path, b, len);
    prt_err_t err = {0};
    prt_image_t img = {0};
    assert_int_equal(prt_exr_read(path, &img, &err), PRT_ERR_FORMAT);
    assert_non_null(strstr(err.msg, "attribute 'dataWindow' of type box2i has 17 bytes"));
    assert_msg_names(&err, path);
    free(b);

    char fuzzed[4096];
    snprintf(fuzzed, sizeof fuzzed, "%s/tests/fuzz-corpus/exr/regress-chlist-size.exr",
             getenv("PRT_SOURCE_DIR"));
    assert_int_equal(prt_exr_read(fuzzed, &img, &err), PRT_ERR_FORMAT);
    assert_non_null(strstr(err.msg, "attribute 'channels' of type chlist has 19 bytes"));
    assert_null(img.pixels);
    tu_rmtree(dir);
}

static void test_write_errors(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    float p[4] = {1, 2, 3, 4};
    const float *pl[] = {p, p};
    const float *nopl[] = {p, NULL};
    const char *names[] = {"R", "G"};
    const char *twice[] = {"R", "R"};
    const char *empty[] = {"R", ""};
    prt_err_t err = {0};

    const char *path = tu_path(dir, "no/such/dir.exr");
    assert_int_equal(prt_exr_write(path, 2, 2, 2, names, pl, &err), PRT_ERR_IO);
    assert_msg_names(&err, path);

    path = tu_path(dir, "bad.exr");
    assert_int_equal(prt_exr_write(path, 0, 2, 2, names, pl, &err), PRT_ERR_ARG);
    assert_int_equal(prt_exr_write(path, 2, 2, 0, names, pl, &err), PRT_ERR_ARG);
    assert_int_equal(prt_exr_write(path, 2, 2, 2, twice, pl, &err), PRT_ERR_ARG);
    assert_int_equal(prt_exr_write(path, 2, 2, 2, empty, pl, &err), PRT_ERR_ARG);
    assert_int_equal(prt_exr_write(path, 2, 2, 2, names, nopl, &err), PRT_ERR_ARG);
    prt_exr_write_opts_t o = {.tile_width = 8};
    assert_int_equal(prt_exr_write_ex(path, 2, 2, 2, names, pl, &o, &err), PRT_ERR_ARG);
    o = (prt_exr_write_opts_t){.compression = (prt_exr_compression_t)99};
    assert_int_equal(prt_exr_write_ex(path, 2, 2, 2, names, pl, &o, &err), PRT_ERR_ARG);
    assert_msg_names(&err, path);
    struct stat st;
    assert_int_not_equal(stat(path, &st), 0); /* nothing left behind */

    /* A file that cannot grow: writes fail (EFBIG) partway, the partial file is removed. */
    struct rlimit lim, small = {4096, 4096};
    assert_int_equal(getrlimit(RLIMIT_FSIZE, &lim), 0);
    small.rlim_max = lim.rlim_max;
    void (*old)(int) = signal(SIGXFSZ, SIG_IGN);
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &small), 0);
    enum { BW = 64, BH = 64 };
    float *big = calloc(BW * BH, sizeof(float));
    const float *bigpl[] = {big, big};
    prt_exr_write_opts_t raw = {.compression = PRT_EXR_NONE};
    path = tu_path(dir, "too-big.exr");
    prt_rc_t rc = prt_exr_write_ex(path, BW, BH, 2, names, bigpl, &raw, &err);
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &lim), 0);
    signal(SIGXFSZ, old);
    assert_int_equal(rc, PRT_ERR_IO);
    assert_msg_names(&err, path);
    assert_int_not_equal(stat(path, &st), 0);
    free(big);
    tu_rmtree(dir);
}

/* Every world map in data/ (DWAB, float RGB): a lat-long image with finite values. */
static void test_real_maps(void **state)
{
    (void)state;
    const char *probe = tu_data_path("city.exr");
    if (!probe || access(probe, R_OK) != 0) skip();
    for (size_t m = 0; m < NMAPS; m++) {
        char name[64];
        snprintf(name, sizeof name, "%s.exr", MAPS[m]);
        const char *path = tu_data_path(name);
        prt_err_t err = {0};
        prt_image_t img = {0};
        prt_rc_t rc = prt_exr_read(path, &img, &err);
        if (rc != PRT_OK) fail_msg("%s", err.msg);
        assert_true(img.width > 0 && img.height > 0);
        assert_int_equal(img.width, 2 * img.height);
        assert_int_equal(img.channels, 3);
        double sum = 0, lo = INFINITY, hi = -INFINITY;
        size_t n = (size_t)img.width * img.height * 3;
        for (size_t i = 0; i < n; i++) {
            assert_true(isfinite(img.pixels[i]));
            sum += img.pixels[i];
            lo = fmin(lo, img.pixels[i]);
            hi = fmax(hi, img.pixels[i]);
        }
        assert_true(sum > 0);
        print_message("%-10s %d x %d, mean %.4g, min %.4g, max %.4g\n", MAPS[m], img.width,
                      img.height, sum / (double)n, lo, hi);
        prt_image_free(&img);
    }
}

/* A real DWAB map truncated at several lengths, and its header alone. */
static void test_real_map_truncated(void **state)
{
    (void)state;
    const char *src = tu_data_path("studio.exr");
    if (!src || access(src, R_OK) != 0) skip();
    size_t len;
    unsigned char *b = read_all(src, &len);
    size_t hend = header_end(b, len);
    const char *dir = tu_tmpdir();
    const size_t cuts[] = {hend, hend + 8, hend + 200, len / 3, len / 2, len - 1};
    for (size_t k = 0; k < sizeof cuts / sizeof cuts[0]; k++) {
        const char *path = tu_path(dir, "studio-cut.exr");
        tu_write_file(path, b, cuts[k]);
        prt_rc_t rc = read_bad(path);
        if (rc != PRT_ERR_FORMAT) fail_msg("cut at %zu of %zu: rc %d", cuts[k], len, (int)rc);
    }
    free(b);
    tu_rmtree(dir);
}

/* Reads from several threads at once give the same bits as one after another. */
typedef struct read_job {
    const char *path;   /* the file */
    prt_image_t image;  /* what the thread read */
    prt_rc_t rc;        /* the result */
} read_job_t;

static void *read_thread(void *arg)
{
    read_job_t *job = arg;
    job->rc = prt_exr_read(job->path, &job->image, NULL);
    return NULL;
}

static void test_concurrent_reads(void **state)
{
    (void)state;
    const char *probe = tu_data_path("city.exr");
    if (!probe || access(probe, R_OK) != 0) skip();
    static char paths[NMAPS][4096];
    read_job_t jobs[2 * NMAPS];
    pthread_t th[2 * NMAPS];
    for (size_t m = 0; m < NMAPS; m++) {
        char name[64];
        snprintf(name, sizeof name, "%s.exr", MAPS[m]);
        snprintf(paths[m], sizeof paths[m], "%s", tu_data_path(name));
    }
    for (size_t j = 0; j < 2 * NMAPS; j++) {
        jobs[j] = (read_job_t){.path = paths[j % NMAPS]};
        assert_int_equal(pthread_create(&th[j], NULL, read_thread, &jobs[j]), 0);
    }
    for (size_t j = 0; j < 2 * NMAPS; j++) pthread_join(th[j], NULL);
    for (size_t m = 0; m < NMAPS; m++) {
        prt_image_t ref = {0};
        assert_int_equal(prt_exr_read(paths[m], &ref, NULL), PRT_OK);
        size_t n = (size_t)ref.width * ref.height * ref.channels * sizeof(float);
        for (size_t j = m; j < 2 * NMAPS; j += NMAPS) {
            assert_int_equal(jobs[j].rc, PRT_OK);
            assert_int_equal(jobs[j].image.width, ref.width);
            assert_memory_equal(jobs[j].image.pixels, ref.pixels, n);
            prt_image_free(&jobs[j].image);
        }
        prt_image_free(&ref);
    }
}

/* prt_exr_write_strided: interleaved RGB, an RGBA block and a plain plane written where they
 * lie read back bit for bit, as float and as half (converted through the stride too); a
 * stride of 0 is refused. */
static void test_strided_write(void **state)
{
    (void)state;
    const char *dir = tu_tmpdir();
    const int W = 19, H = 11;
    enum { NC = 8 };
    float *rgb = malloc(sizeof(float) * 3 * W * H), *rgba = malloc(sizeof(float) * 4 * W * H),
          *z = malloc(sizeof(float) * W * H);
    rng_state = 0x1234567ull;
    for (int i = 0; i < 3 * W * H; i++) rgb[i] = random_float();
    for (int i = 0; i < 4 * W * H; i++) rgba[i] = random_float();
    for (int i = 0; i < W * H; i++) z[i] = random_float();
    const char *names[NC] = {"R", "G", "B", "A", "diffuse.R", "diffuse.G", "diffuse.B", "depth.Z"};
    const float *planes[NC] = {rgba, rgba + 1, rgba + 2, rgba + 3, rgb, rgb + 1, rgb + 2, z};
    const size_t strides[NC] = {4, 4, 4, 4, 3, 3, 3, 1};
    for (int half = 0; half < 2; half++) {
        if (half) { /* values half can hold: random bits would overflow to inf */
            for (int i = 0; i < 3 * W * H; i++) rgb[i] = (float)(i % 997) / 64.0f;
            for (int i = 0; i < 4 * W * H; i++) rgba[i] = (float)(i % 991) / 32.0f;
            for (int i = 0; i < W * H; i++) z[i] = (float)i / 8.0f;
        }
        const char *path = tu_path(dir, half ? "strided-half.exr" : "strided.exr");
        prt_exr_write_opts_t o = {0};
        o.pixel_type = half ? PRT_EXR_PIXEL_HALF : PRT_EXR_PIXEL_FLOAT;
        prt_err_t err = {0};
        assert_int_equal(prt_exr_write_strided(path, W, H, NC, names, planes, strides, &o, &err),
                         PRT_OK);
        prt_image_t img = {0};
        assert_int_equal(prt_exr_read_channels(path, NC, names, &img, &err), PRT_OK);
        for (int i = 0; i < W * H; i++)
            for (int k = 0; k < NC; k++) {
                float want = planes[k][(size_t)i * strides[k]];
                if (half) assert_float_equal(img.pixels[i * NC + k], want, fabsf(want) * 1e-3f + 1e-7f);
                else assert_memory_equal(&img.pixels[i * NC + k], &want, sizeof want);
            }
        prt_image_free(&img);
    }
    size_t bad[NC] = {4, 4, 4, 4, 3, 3, 0, 1};
    prt_err_t err = {0};
    assert_int_equal(prt_exr_write_strided(tu_path(dir, "bad.exr"), W, H, NC, names, planes, bad,
                                           NULL, &err), PRT_ERR_ARG);
    free(rgb);
    free(rgba);
    free(z);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_float_layers_roundtrip),
        cmocka_unit_test(test_strided_write),
        cmocka_unit_test(test_every_layout),
        cmocka_unit_test(test_channel_sets),
        cmocka_unit_test(test_non_finite),
        cmocka_unit_test(test_bad_files),
        cmocka_unit_test(test_absurd_sizes),
        cmocka_unit_test(test_attribute_sizes),
        cmocka_unit_test(test_write_errors),
        cmocka_unit_test(test_real_maps),
        cmocka_unit_test(test_real_map_truncated),
        cmocka_unit_test(test_concurrent_reads),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
