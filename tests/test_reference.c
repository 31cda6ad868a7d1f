/* test_reference.c: the reference renderer (reference.h) against closed forms: a lone sphere
 * under a constant environment (diffuse pi E, specular 2 pi E / (s + 1)) and under a
 * low-degree SH environment (Funk-Hecke), the 1/sqrt(spp) convergence, the bits across
 * tiles and thread counts, and refused inputs; each sampler (independent numbers and the
 * Owen-scrambled Sobol nets) against the closed forms, its rate and its bits. */
#include "testutil.h"

#include "camera.h"
#include "occlusion.h"
#include "reference.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

#define IMG 48 /* image size of the scenes (pixels) */

typedef struct scene {
    prt_mesh_t *mesh;
    prt_accel_t *accel;
    prt_envmap_t *env;
    prt_envsample_t *sampler;
    prt_trace_pixel_t *pixels; /* IMG x IMG */
    prt_tile_t tile;           /* the whole image */
    float eps;
} scene_t;

typedef double (*env_fn)(const double w[3], int c);

static double env_const(const double w[3], int c)
{
    (void)w;
    return 0.5 + 0.25 * c; /* E = (0.5, 0.75, 1.0) */
}

/* A positive degree-2 environment: a + b . w + q (w_z^2 - 1/3), per channel. */
static const double SH_A[3] = {1.0, 1.2, 0.9};
static const double SH_B[3][3] = {{0.3, -0.2, 0.4}, {-0.1, 0.35, 0.2}, {0.25, 0.1, -0.3}};
static const double SH_Q[3] = {0.3, -0.2, 0.25};

static double env_sh(const double w[3], int c)
{
    return SH_A[c] + SH_B[c][0] * w[0] + SH_B[c][1] * w[1] + SH_B[c][2] * w[2] +
           SH_Q[c] * (w[2] * w[2] - 1.0 / 3);
}

/* Funk-Hecke: integral of env_sh times max(0, w . n). */
static double diffuse_sh(const double n[3], int c)
{
    return PI * SH_A[c] + 2 * PI / 3 * (SH_B[c][0] * n[0] + SH_B[c][1] * n[1] + SH_B[c][2] * n[2]) +
           PI / 4 * SH_Q[c] * (n[2] * n[2] - 1.0 / 3);
}

static prt_envmap_t *make_env(env_fn f, int W, int H)
{
    prt_image_t img = {W, H, 3, malloc((size_t)W * H * 3 * sizeof(float))};
    assert_non_null(img.pixels);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double w[3];
            prt_envmap_latlong_dir(W, H, x + 0.5, y + 0.5, w);
            for (int c = 0; c < 3; c++) img.pixels[((size_t)y * W + x) * 3 + c] = (float)f(w, c);
        }
    prt_envmap_t *env = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
    assert_non_null(env);
    return env;
}

static void scene_make(scene_t *s, env_fn f)
{
    prt_err_t err = {0};
    memset(s, 0, sizeof *s);
    assert_int_equal(prt_mesh_sphere(48, 96, 1.0, &s->mesh, &err), PRT_OK);
    assert_int_equal(prt_accel_new(prt_accel_default(), s->mesh, &s->accel, &err), PRT_OK);
    s->env = make_env(f, 256, 128);
    s->sampler = prt_envsample_new(s->env, &err);
    assert_non_null(s->sampler);
    prt_camera_t cam;
    const double view[3] = {1, 0.4, 0.3}, up[3] = {0, 0, 1};
    assert_int_equal(prt_camera_auto(s->mesh->bounds_min, s->mesh->bounds_max, 40, IMG, IMG,
                                     view, up, &cam, &err),
                     PRT_OK);
    s->tile = (prt_tile_t){0, 0, IMG, IMG};
    s->pixels = malloc(IMG * IMG * sizeof *s->pixels);
    assert_non_null(s->pixels);
    assert_int_equal(prt_trace_tile(&cam, s->accel, &s->tile, s->pixels, &err), PRT_OK);
    s->eps = prt_occlusion_default_eps(s->mesh);
}

static void scene_free(scene_t *s)
{
    free(s->pixels);
    prt_envsample_destroy(&s->sampler);
    prt_envmap_destroy(&s->env);
    prt_accel_destroy(&s->accel);
    prt_mesh_destroy(&s->mesh);
}

static prt_reference_params_t params_of(const scene_t *s, uint32_t spp, double shin, uint64_t seed)
{
    prt_reference_params_t p = {spp, shin, s->eps, seed, IMG, PRT_REFERENCE_RANDOM};
    return p;
}

static float *render(const scene_t *s, const prt_reference_params_t *p, int threads)
{
    float *out = malloc(IMG * IMG * 6 * sizeof *out);
    assert_non_null(out);
    prt_err_t err = {0};
    assert_int_equal(prt_reference_tile(s->mesh, s->accel, s->env, s->sampler, p, &s->tile,
                                        s->pixels, threads, out, &err),
                     PRT_OK);
    return out;
}

/* The shading normal and the mirror direction's n . r of pixel i (as the kernel does). */
static void pixel_geom(const scene_t *s, size_t i, double n[3], double *rn)
{
    const prt_trace_pixel_t *px = s->pixels + i;
    const uint32_t *t = s->mesh->triangles + 3 * (size_t)px->triangle;
    double b[3] = {1.0 - px->u - px->v, px->u, px->v};
    n[0] = n[1] = n[2] = 0;
    for (int k = 0; k < 3; k++)
        for (int j = 0; j < 3; j++) n[j] += b[k] * s->mesh->normals[3 * t[k] + j];
    double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int j = 0; j < 3; j++) n[j] /= l;
    *rn = -(px->dir[0] * n[0] + px->dir[1] * n[1] + px->dir[2] * n[2]);
}

/* Statistics of (estimate - exact) over a set of pixels: mean within k_se standard errors (plus
 * a small bias allowance for the faceted sphere and the bilinear map), every pixel within 6
 * standard deviations. */
typedef struct stats {
    double sum, sum2, maxabs;
    size_t n;
} stats_t;

static void stats_add(stats_t *st, double e)
{
    st->sum += e, st->sum2 += e * e, st->n++;
    if (fabs(e) > st->maxabs) st->maxabs = fabs(e);
}

static void stats_check(const stats_t *st, double k_se, double bias_tol, const char *what)
{
    assert_true(st->n > 100);
    double mean = st->sum / st->n;
    double var = st->sum2 / st->n - mean * mean;
    double sd = sqrt(var > 0 ? var : 0), se = sd / sqrt((double)st->n);
    print_message("%s: n=%zu mean=%.3g sd=%.3g se=%.3g max=%.3g\n", what, st->n, mean, sd, se,
                  st->maxabs);
    assert_true(fabs(mean) < k_se * se + bias_tol);
    assert_true(st->maxabs < 6 * sd + bias_tol);
}

/* The sphere under a constant sky with sampler: the mean relative error within k_se of its
 * own measured standard errors plus bias_tol (the faceting's allowance). */
static void constant_env(prt_reference_sampler_t sampler, double k_se, double bias_tol)
{
    scene_t s;
    scene_make(&s, env_const);
    const double shin = 32;
    prt_reference_params_t p = params_of(&s, 64, shin, 7);
    p.sampler = sampler;
    float *out = render(&s, &p, 2);
    stats_t sd[3] = {{0}}, ss[3] = {{0}};
    size_t hits = 0;
    for (size_t i = 0; i < IMG * IMG; i++) {
        if (s.pixels[i].triangle == PRT_NO_HIT) {
            for (int c = 0; c < 6; c++) assert_true(out[6 * i + c] == 0.0f);
            continue;
        }
        hits++;
        double n[3], rn;
        pixel_geom(&s, i, n, &rn);
        for (int c = 0; c < 3; c++) {
            double E = env_const(n, c);
            stats_add(&sd[c], out[6 * i + c] / (PI * E) - 1);
            /* The lobe clipped by the horizon matters only at grazing mirror directions. */
            if (rn > 0.7) stats_add(&ss[c], out[6 * i + 3 + c] / (2 * PI * E / (shin + 1)) - 1);
        }
    }
    assert_true(hits > IMG * IMG / 5);
    for (int c = 0; c < 3; c++) {
        stats_check(&sd[c], k_se, bias_tol, "diffuse/(pi E) - 1");
        stats_check(&ss[c], k_se, bias_tol, "specular/(2 pi E/(s+1)) - 1");
    }
    free(out);
    scene_free(&s);
}

static void test_constant_env(void **state)
{
    (void)state;
    constant_env(PRT_REFERENCE_RANDOM, 4, 2e-3);
}

static void test_constant_env_sobol(void **state)
{
    (void)state;
    /* Five times less noise: within 3 of its (smaller) standard errors, no allowance. */
    constant_env(PRT_REFERENCE_OWEN_SOBOL, 3, 0);
}

/* The sphere under a degree-2 SH sky with sampler, as constant_env. */
static void sh_env(prt_reference_sampler_t sampler, double k_se, double bias_tol)
{
    scene_t s;
    scene_make(&s, env_sh);
    prt_reference_params_t p = params_of(&s, 64, 8, 11);
    p.sampler = sampler;
    float *out = render(&s, &p, 3);
    stats_t sd[3] = {{0}};
    for (size_t i = 0; i < IMG * IMG; i++) {
        if (s.pixels[i].triangle == PRT_NO_HIT) continue;
        double n[3], rn;
        pixel_geom(&s, i, n, &rn);
        for (int c = 0; c < 3; c++) stats_add(&sd[c], out[6 * i + c] / diffuse_sh(n, c) - 1);
    }
    for (int c = 0; c < 3; c++) stats_check(&sd[c], k_se, bias_tol, "diffuse/funk-hecke - 1");
    free(out);
    scene_free(&s);
}

static void test_sh_env(void **state)
{
    (void)state;
    sh_env(PRT_REFERENCE_RANDOM, 4, 2e-3);
}

static void test_sh_env_sobol(void **state)
{
    (void)state;
    sh_env(PRT_REFERENCE_OWEN_SOBOL, 3, 0);
}

/* RMS difference of the two renders over hit pixels, all six layers. */
static double rms_diff(const scene_t *s, const float *a, const float *b)
{
    double sum = 0;
    size_t n = 0;
    for (size_t i = 0; i < IMG * IMG; i++) {
        if (s->pixels[i].triangle == PRT_NO_HIT) continue;
        for (int c = 0; c < 6; c++) {
            double d = (double)a[6 * i + c] - b[6 * i + c];
            sum += d * d, n++;
        }
    }
    return sqrt(sum / n);
}

static void test_convergence(void **state)
{
    (void)state;
    scene_t s;
    scene_make(&s, env_sh);
    prt_reference_params_t p4 = params_of(&s, 4, 8, 1), p16 = params_of(&s, 16, 8, 2),
                           pref = params_of(&s, 256, 8, 3);
    float *a = render(&s, &p4, 2), *b = render(&s, &p16, 2), *ref = render(&s, &pref, 2);
    double e4 = rms_diff(&s, a, ref), e16 = rms_diff(&s, b, ref);
    /* Expected sqrt((1/4 + 1/256) / (1/16 + 1/256)) = 1.955. */
    double ratio = e4 / e16;
    print_message("rms error spp 4: %.4g, spp 16: %.4g, ratio %.3f (expect ~1.96)\n", e4, e16,
                  ratio);
    assert_true(ratio > 1.6 && ratio < 2.4);
    free(a);
    free(b);
    free(ref);
    scene_free(&s);
}

/* The bits of sampler's images for 1 and 5 threads and 7 x 5 tiles, and another seed's. */
static void determinism(prt_reference_sampler_t sampler)
{
    scene_t s;
    scene_make(&s, env_sh);
    prt_reference_params_t p = params_of(&s, 8, 16, 99);
    p.sampler = sampler;
    float *one = render(&s, &p, 1), *many = render(&s, &p, 5);
    assert_memory_equal(one, many, IMG * IMG * 6 * sizeof(float));
    /* Tiles of 7 x 5 (ragged at the edges): the same bits. */
    prt_err_t err = {0};
    float buf[7 * 5 * 6];
    prt_trace_pixel_t tp[7 * 5];
    for (uint32_t y0 = 0; y0 < IMG; y0 += 5)
        for (uint32_t x0 = 0; x0 < IMG; x0 += 7) {
            prt_tile_t t = {x0, y0, x0 + 7 <= IMG ? 7 : IMG - x0, y0 + 5 <= IMG ? 5 : IMG - y0};
            for (uint32_t y = 0; y < t.h; y++)
                for (uint32_t x = 0; x < t.w; x++)
                    tp[y * t.w + x] = s.pixels[(y0 + y) * IMG + x0 + x];
            assert_int_equal(prt_reference_tile(s.mesh, s.accel, s.env, s.sampler, &p, &t, tp,
                                                (int)(x0 % 3) + 1, buf, &err),
                             PRT_OK);
            for (uint32_t y = 0; y < t.h; y++)
                assert_memory_equal(buf + 6 * y * t.w, one + 6 * ((y0 + y) * IMG + x0),
                                    6 * t.w * sizeof(float));
        }
    /* Another seed gives other values. */
    prt_reference_params_t q = p;
    q.seed = 100;
    float *other = render(&s, &q, 2);
    assert_true(memcmp(one, other, IMG * IMG * 6 * sizeof(float)) != 0);
    free(one);
    free(many);
    free(other);
    scene_free(&s);
}

static void test_determinism(void **state)
{
    (void)state;
    determinism(PRT_REFERENCE_RANDOM);
}

static void test_determinism_sobol(void **state)
{
    (void)state;
    determinism(PRT_REFERENCE_OWEN_SOBOL);
}

/* The nets' error falls at least at the Monte Carlo rate: from spp 4 to 16 the rms error
 * against a 1024-spp reference of the same sampler shrinks by at least the factor the
 * independent sampler's does (sqrt((1/4 + 1/1024) / (1/16 + 1/1024)) = 1.985 less the 0.35
 * the test above allows it); printed beside the independent sampler's distance at 1024. */
static void test_convergence_sobol(void **state)
{
    (void)state;
    scene_t s;
    scene_make(&s, env_sh);
    prt_reference_params_t p4 = params_of(&s, 4, 8, 1), p16 = params_of(&s, 16, 8, 2),
                           pref = params_of(&s, 1024, 8, 3), prand = params_of(&s, 1024, 8, 4);
    p4.sampler = p16.sampler = pref.sampler = PRT_REFERENCE_OWEN_SOBOL;
    float *a = render(&s, &p4, 2), *b = render(&s, &p16, 2), *ref = render(&s, &pref, 2),
          *rnd = render(&s, &prand, 2);
    double e4 = rms_diff(&s, a, ref), e16 = rms_diff(&s, b, ref), er = rms_diff(&s, rnd, ref);
    double ratio = e4 / e16;
    print_message("sobol rms error spp 4: %.4g, spp 16: %.4g, ratio %.3f (Monte Carlo 1.985); "
                  "random 1024 vs sobol 1024: %.4g\n", e4, e16, ratio, er);
    assert_true(ratio > 1.985 - 0.35);
    free(a);
    free(b);
    free(ref);
    free(rnd);
    scene_free(&s);
}

static void test_bad_inputs(void **state)
{
    (void)state;
    scene_t s;
    scene_make(&s, env_const);
    prt_err_t err = {0};
    float out[6 * 4];
    const float canary = 12345.0f;
    for (int i = 0; i < 24; i++) out[i] = canary;
    prt_tile_t t = {23, 23, 2, 2}; /* on the sphere */
    prt_trace_pixel_t tp[4];
    for (int i = 0; i < 4; i++) {
        tp[i] = s.pixels[(23 + i / 2) * IMG + 23 + i % 2];
        assert_true(tp[i].triangle != PRT_NO_HIT);
    }
    prt_reference_params_t p = params_of(&s, 4, 8, 1);
#define REFUSED(...)                                                                            \
    do {                                                                                        \
        err = (prt_err_t){0};                                                                   \
        assert_int_equal(prt_reference_tile(__VA_ARGS__, out, &err), PRT_ERR_ARG);              \
        assert_true(err.msg[0] != '\0');                                                        \
    } while (0)
    REFUSED(NULL, s.accel, s.env, s.sampler, &p, &t, tp, 1);
    REFUSED(s.mesh, NULL, s.env, s.sampler, &p, &t, tp, 1);
    REFUSED(s.mesh, s.accel, NULL, s.sampler, &p, &t, tp, 1);
    REFUSED(s.mesh, s.accel, s.env, NULL, &p, &t, tp, 1);
    REFUSED(s.mesh, s.accel, s.env, s.sampler, NULL, &t, tp, 1);
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &p, NULL, tp, 1);
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &p, &t, NULL, 1);
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &p, &t, tp, 0);
    prt_reference_params_t q = p;
    q.spp = 0;
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &q, &t, tp, 1);
    q.spp = PRT_REFERENCE_MAX_SPP + 1;
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &q, &t, tp, 1);
    q = p, q.sampler = (prt_reference_sampler_t)2;
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &q, &t, tp, 1);
    q = p, q.shininess = -1;
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &q, &t, tp, 1);
    q = p, q.shininess = NAN;
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &q, &t, tp, 1);
    q = p, q.eps = INFINITY;
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &q, &t, tp, 1);
    q = p, q.width = 24; /* the tile reaches column 25 */
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &q, &t, tp, 1);
    prt_tile_t empty = {0, 0, 0, 2};
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &p, &empty, tp, 1);
    /* A sampler of another map. */
    prt_envmap_t *other = make_env(env_const, 8, 4);
    prt_envsample_t *os = prt_envsample_new(other, &err);
    assert_non_null(os);
    REFUSED(s.mesh, s.accel, s.env, os, &p, &t, tp, 1);
    prt_envsample_destroy(&os);
    prt_envmap_destroy(&other);
    /* Bad pixels: a triangle the mesh lacks, non-finite values. */
    prt_trace_pixel_t bad[4];
    memcpy(bad, tp, sizeof bad);
    bad[3].triangle = (uint32_t)s.mesh->triangle_count;
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &p, &t, bad, 1);
    assert_non_null(strstr(err.msg, "triangle"));
    memcpy(bad, tp, sizeof bad);
    bad[2].u = NAN;
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &p, &t, bad, 1);
    memcpy(bad, tp, sizeof bad);
    bad[1].dir[2] = INFINITY;
    REFUSED(s.mesh, s.accel, s.env, s.sampler, &p, &t, bad, 1);
    for (int i = 0; i < 24; i++) assert_true(out[i] == canary);
    /* A miss is 0 with no check of its other fields. */
    memcpy(bad, tp, sizeof bad);
    bad[0].triangle = PRT_NO_HIT;
    bad[0].u = NAN;
    err = (prt_err_t){0};
    assert_int_equal(prt_reference_tile(s.mesh, s.accel, s.env, s.sampler, &p, &t, bad, 1, out,
                                        &err),
                     PRT_OK);
    for (int c = 0; c < 6; c++) assert_true(out[c] == 0.0f);
    scene_free(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_constant_env), cmocka_unit_test(test_sh_env),
        cmocka_unit_test(test_convergence), cmocka_unit_test(test_determinism),
        cmocka_unit_test(test_bad_inputs), cmocka_unit_test(test_constant_env_sobol),
        cmocka_unit_test(test_sh_env_sobol), cmocka_unit_test(test_determinism_sobol),
        cmocka_unit_test(test_convergence_sobol),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
