/* test_groundtruth.c: `prt-coordinator reference` and `compare` end to end, with the real
 * coordinator and a local pool of real workers: a lone sphere under a constant environment,
 * where the reference's diffuse layer must be pi E and its specular layer (where the Phong
 * lobe about the mirror direction lies above the horizon) 2 pi E / (s + 1); the same bytes
 * through 1 and 2 workers; the second identical command reads everything back from the cache;
 * the SH render of the same scene compares to it within a percent; bad options refused. */
#include "testutil.h"

#include "envmap.h"
#include "exr_io.h"
#include "mesh.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>

static const double PI = 3.14159265358979323846;
static char g_dir[256], g_bin[4096];
static const float E[3] = {1.0f, 0.5f, 0.25f};
static const char *const NAMES[14] = {"R", "G", "B", "A", "diffuse.R", "diffuse.G", "diffuse.B",
                                      "specular.R", "specular.G", "specular.B", "depth.Z",
                                      "normal.X", "normal.Y", "normal.Z"};
#define COMMON "--mesh sphere.off --env const.exr --width 48 --height 48 --eye 0,0,4 " \
               "--at 0,0,0 --fov 35 --shininess 5 --quiet"

static int run(const char *args, const char *tag)
{
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "cd '%s' && TMPDIR='%s' '%s' %s >'%s.out' 2>'%s.err'", g_dir,
             g_dir, g_bin, args, tag, tag);
    int st = system(cmd);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}

static const char *last_line(const char *tag)
{
    static char buf[65536];
    char name[64];
    snprintf(name, sizeof name, "%s.out", tag);
    FILE *f = fopen(tu_path(g_dir, name), "r");
    buf[0] = '\0';
    if (!f) return buf;
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = '\0';
    while (n && buf[n - 1] == '\n') buf[--n] = '\0';
    char *s = strrchr(buf, '\n');
    return s ? s + 1 : buf;
}

static void run_ok(const char *args, const char *tag)
{
    int rc = run(args, tag);
    if (rc != 0) fail_msg("prt-coordinator %s exited %d (see %s/%s.err)", args, rc, g_dir, tag);
}

static void read_all(const char *name, prt_image_t *img)
{
    prt_err_t err = {0};
    memset(img, 0, sizeof *img);
    if (prt_exr_read_channels(tu_path(g_dir, name), 14, NAMES, img, &err)) fail_msg("%s", err.msg);
}

static void test_reference_sphere(void **state)
{
    (void)state;
    run_ok("reference " COMMON " --spp 64 --workers 2 --cache ref.db --out ref.exr", "ref");
    const char *last = last_line("ref");
    assert_non_null(strstr(last, "reference: width=48 height=48 spp=64 sampler=sobol stages_reused=none"));
    prt_image_t img;
    read_all("ref.exr", &img);
    double sum_d[3] = {0}, sum_s[3] = {0};
    int n_d = 0, n_s = 0;
    for (int i = 0; i < img.width * img.height; i++) {
        const float *p = img.pixels + 14 * (size_t)i;
        if (p[3] < 0.5f) {
            for (int c = 0; c < 3; c++) assert_true(p[4 + c] == 0 && p[7 + c] == 0);
            continue;
        }
        for (int c = 0; c < 3; c++) {
            /* Each pixel within 25% (64 samples); the means much closer below. */
            assert_true(fabs(p[4 + c] - PI * E[c]) < 0.25 * PI * E[c]);
            sum_d[c] += p[4 + c];
        }
        n_d++;
        if (p[13] > 0.97f) { /* facing the eye: the lobe about r = n is above the horizon */
            for (int c = 0; c < 3; c++) sum_s[c] += p[7 + c];
            n_s++;
        }
    }
    assert_true(n_d > 500 && n_s > 20);
    for (int c = 0; c < 3; c++) {
        double md = sum_d[c] / n_d / (PI * E[c]), ms = sum_s[c] / n_s / (2 * PI * E[c] / 6);
        print_message("channel %d: diffuse mean / pi E = %.5f, specular mean / closed form = %.5f\n",
                      c, md, ms);
        assert_true(fabs(md - 1) < 0.01);
        assert_true(fabs(ms - 1) < 0.03);
    }

    /* One worker, another cache: the same bytes. */
    run_ok("reference " COMMON " --spp 64 --workers 1 --cache ref1.db --out ref1.exr", "ref1");
    prt_image_t one;
    read_all("ref1.exr", &one);
    assert_memory_equal(one.pixels, img.pixels, sizeof(float) * 14 * (size_t)img.width * img.height);
    prt_image_free(&one);

    /* The same command again: everything from the cache. */
    run_ok("reference " COMMON " --spp 64 --workers 2 --cache ref.db --out ref2.exr", "ref2");
    assert_non_null(strstr(last_line("ref2"), "stages_reused=trace,reference"));
    read_all("ref2.exr", &one);
    assert_memory_equal(one.pixels, img.pixels, sizeof(float) * 14 * (size_t)img.width * img.height);
    prt_image_free(&one);
    prt_image_free(&img);

    /* The reference's own noise: two references of other seeds differ by sqrt(2) times it. */
    run_ok("reference " COMMON " --spp 64 --seed 2 --workers 2 --cache ref.db --out refb.exr", "refb");
    run_ok("compare refb.exr ref.exr --layer diffuse", "noise");
    double noise2 = -1, relerr = -1;
    assert_int_equal(sscanf(last_line("noise"), "compare: relerr=%lf", &noise2), 1);
    double noise = noise2 / sqrt(2.0);
    print_message("reference noise (diffuse, 64 spp): %.4f\n", noise);
    assert_true(noise > 0.005 && noise < 0.1);

    /* The SH render of the same scene against it: a convex sphere, a constant sky, so the SH
     * image is right to its truncation (well under a percent at order 4) and the two agree to
     * the reference's own noise level. */
    run_ok("render " COMMON " --order 4 --directions 2000 --workers 2 --cache ref.db --out sh.exr",
           "sh");
    run_ok("compare sh.exr ref.exr --layer diffuse", "cmp");
    const char *cl = last_line("cmp");
    assert_int_equal(sscanf(cl, "compare: relerr=%lf", &relerr), 1);
    print_message("render vs reference, diffuse: %s\n", cl);
    assert_true(relerr >= 0 && relerr < 1.25 * noise + 0.005);
}

static void test_reference_bad_input(void **state)
{
    (void)state;
    assert_int_equal(run("reference " COMMON " --spp 0 --cache bad.db --out bad.exr", "bad1"), 2);
    assert_int_equal(run("reference " COMMON " --seed x --cache bad.db --out bad.exr", "bad2"), 2);
    assert_int_equal(run("reference --mesh sphere.off --env missing.exr --out bad.exr "
                         "--cache bad.db --quiet", "bad3"), 1);
    struct stat st;
    assert_true(stat(tu_path(g_dir, "bad.exr"), &st) != 0);
}

static int setup(void **state)
{
    (void)state;
    const char *bin = tu_bin_path("prt-coordinator");
    if (!bin) return -1;
    snprintf(g_bin, sizeof g_bin, "%s", bin);
    snprintf(g_dir, sizeof g_dir, "%s", tu_tmpdir());
    prt_mesh_t *m = NULL;
    if (prt_mesh_sphere(24, 48, 1.0, &m, NULL)) return -1;
    FILE *f = fopen(tu_path(g_dir, "sphere.off"), "w");
    if (!f) return -1;
    fprintf(f, "OFF\n%zu %zu 0\n", m->vertex_count, m->triangle_count);
    for (size_t v = 0; v < m->vertex_count; v++)
        fprintf(f, "%.9g %.9g %.9g\n", m->positions[3 * v], m->positions[3 * v + 1],
                m->positions[3 * v + 2]);
    for (size_t t = 0; t < m->triangle_count; t++)
        fprintf(f, "3 %u %u %u\n", m->triangles[3 * t], m->triangles[3 * t + 1],
                m->triangles[3 * t + 2]);
    fclose(f);
    prt_mesh_destroy(&m);
    enum { W = 64, H = 32 };
    static float planes[3][W * H];
    for (int c = 0; c < 3; c++)
        for (int i = 0; i < W * H; i++) planes[c][i] = E[c];
    const char *names[3] = {"R", "G", "B"};
    const float *pl[3] = {planes[0], planes[1], planes[2]};
    return prt_exr_write(tu_path(g_dir, "const.exr"), W, H, 3, names, pl, NULL) ? -1 : 0;
}

static int teardown(void **state)
{
    (void)state;
    if (!getenv("PRT_KEEP_TMP")) tu_rmtree(g_dir);
    return 0;
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_reference_sphere),
        cmocka_unit_test(test_reference_bad_input),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
