/* test_envsample.c: importance sampling of environment maps (envsample.h): the pdf integrates
 * to 1 over the sphere, draws follow the pdf (histogram against the pdf's cell masses),
 * draw and pdf agree at drawn points, a rotated map turns the draws, a black map is uniform,
 * a zero-luminance pixel is never drawn; lat-long and probe maps. */
#include "testutil.h"

#include "envsample.h"
#include "rng.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* A bumpy positive test function with a bright spot and a black cap (t < 0.3). */
static double field(const double w[3], int c)
{
    if (w[2] > cos(0.3)) return 0;
    double spot = exp(20 * (w[0] * 0.6 + w[1] * 0.64 + w[2] * 0.48 - 1));
    return 0.2 + 0.1 * c + 0.5 * (w[0] + 1) * (w[1] * w[1]) + 5 * spot;
}

static prt_envmap_t *make_map(prt_env_mapping_t mapping, int W, int H)
{
    prt_image_t img = {W, H, 3, calloc((size_t)W * H * 3, sizeof(float))};
    assert_non_null(img.pixels);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double w[3];
            if (mapping == PRT_ENV_LATLONG) prt_envmap_latlong_dir(W, H, x + 0.5, y + 0.5, w);
            else prt_envmap_probe_dir(W, x + 0.5, y + 0.5, w);
            for (int c = 0; c < 3; c++) img.pixels[((size_t)y * W + x) * 3 + c] = (float)field(w, c);
        }
    prt_envmap_t *env = prt_envmap_from_image(&img, mapping);
    assert_non_null(env);
    return env;
}

/* Integral of the pdf over the sphere by a fine (theta, phi) midpoint rule. */
static double pdf_integral(const prt_envsample_t *es, int nt, int np)
{
    double sum = 0;
    for (int i = 0; i < nt; i++) {
        double za = 1 - 2.0 * i / nt, zb = 1 - 2.0 * (i + 1) / nt, z = 0.5 * (za + zb);
        double s = sqrt(1 - z * z);
        for (int j = 0; j < np; j++) {
            double p = 2 * PI * (j + 0.5) / np, w[3] = {s * cos(p), s * sin(p), z};
            sum += prt_envsample_pdf(es, w);
        }
    }
    return sum * 4 * PI / ((double)nt * np);
}

static void check_integral(prt_env_mapping_t mapping, int W, int H)
{
    prt_err_t err = {0};
    prt_envmap_t *env = make_map(mapping, W, H);
    prt_envsample_t *es = prt_envsample_new(env, &err);
    assert_non_null(es);
    double I = pdf_integral(es, 2000, 4000);
    print_message("%s %dx%d: integral of pdf = %.6f\n", prt_envmap_mapping_name(mapping), W, H, I);
    assert_true(fabs(I - 1) < 2e-3);
    /* Rotated: still 1. */
    prt_envmap_set_rotation(env, 30, 20, -50);
    prt_envsample_destroy(&es);
    es = prt_envsample_new(env, &err);
    assert_non_null(es);
    I = pdf_integral(es, 2000, 4000);
    assert_true(fabs(I - 1) < 2e-3);
    prt_envsample_destroy(&es);
    prt_envsample_destroy(&es); /* safe twice */
    prt_envmap_destroy(&env);
}

static void test_pdf_integrates_to_one(void **state)
{
    (void)state;
    check_integral(PRT_ENV_LATLONG, 64, 32);
    check_integral(PRT_ENV_PROBE, 48, 48);
}

/* Draws n directions; checks draw/pdf consistency and that every drawn pdf is positive and
 * finite, then bins them on a coarse (z, phi) grid and compares with the pdf's mass per bin
 * (computed by quadrature): a chi-square statistic within a generous bound. */
typedef void (*draw_fn)(const prt_envsample_t *, double, double, double[3], double *);

static void check_draws_by(prt_envmap_t *env, draw_fn draw)
{
    prt_err_t err = {0};
    prt_envsample_t *es = prt_envsample_new(env, &err);
    assert_non_null(es);
    enum { NZ = 12, NP = 24, N = 200000 };
    static double count[NZ][NP], mass[NZ][NP];
    memset(count, 0, sizeof count);
    memset(mass, 0, sizeof mass);
    prt_rng_t rng;
    prt_rng_seed(&rng, 12345);
    size_t mismatch = 0;
    for (int k = 0; k < N; k++) {
        double u1 = prt_rng_uniform(&rng), u2 = prt_rng_uniform(&rng), w[3], pdf, w2[3], pdf2;
        draw(es, u1, u2, w, &pdf);
        draw(es, u1, u2, w2, &pdf2);
        assert_memory_equal(w, w2, sizeof w); /* deterministic */
        assert_true(pdf == pdf2);
        assert_true(pdf > 0 && isfinite(pdf));
        assert_true(fabs(w[0] * w[0] + w[1] * w[1] + w[2] * w[2] - 1) < 1e-12);
        double q = prt_envsample_pdf(es, w);
        if (!(fabs(q - pdf) <= 1e-9 * pdf)) mismatch++;
        int iz = (int)((1 - w[2]) / 2 * NZ);
        double p = atan2(w[1], w[0]);
        if (p < 0) p += 2 * PI;
        int ip = (int)(p / (2 * PI) * NP);
        iz = iz < 0 ? 0 : iz >= NZ ? NZ - 1 : iz;
        ip = ip < 0 ? 0 : ip >= NP ? NP - 1 : ip;
        count[iz][ip]++;
    }
    /* Draws on a cell boundary may land in the neighbour to rounding: a few at most. */
    print_message("draw/pdf mismatches: %zu of %d\n", mismatch, N);
    assert_true(mismatch <= N / 10000);
    const int sub = 60;
    for (int iz = 0; iz < NZ; iz++)
        for (int ip = 0; ip < NP; ip++) {
            double s = 0;
            for (int a = 0; a < sub; a++)
                for (int b = 0; b < sub; b++) {
                    double z = 1 - 2.0 * (iz + (a + 0.5) / sub) / NZ;
                    double p = 2 * PI * (ip + (b + 0.5) / sub) / NP, r = sqrt(1 - z * z);
                    double w[3] = {r * cos(p), r * sin(p), z};
                    s += prt_envsample_pdf(es, w);
                }
            mass[iz][ip] = s * (4 * PI / (NZ * NP)) / (sub * sub);
        }
    double chi2 = 0;
    int dof = 0;
    for (int iz = 0; iz < NZ; iz++)
        for (int ip = 0; ip < NP; ip++) {
            double e = mass[iz][ip] * N;
            if (e < 5) {
                assert_true(count[iz][ip] <= 5 + 5 * e + 10); /* no mass, (almost) no draws */
                continue;
            }
            chi2 += (count[iz][ip] - e) * (count[iz][ip] - e) / e;
            dof++;
        }
    print_message("chi-square %.1f over %d bins\n", chi2, dof);
    /* Mean dof, sd sqrt(2 dof); the quadrature of the masses adds a little. */
    assert_true(chi2 < dof + 6 * sqrt(2.0 * dof)); /* seeded: a fixed value */
    prt_envsample_destroy(&es);
}

/* Both draws (the alias table's and the inversion's) follow the pdf. */
static void check_draws(prt_envmap_t *env)
{
    check_draws_by(env, prt_envsample_draw);
    check_draws_by(env, prt_envsample_draw_inverse);
}

static void test_draws_follow_pdf(void **state)
{
    (void)state;
    prt_envmap_t *env = make_map(PRT_ENV_LATLONG, 64, 32);
    check_draws(env);
    prt_envmap_set_rotation(env, 40, -25, 70);
    check_draws(env);
    prt_envmap_destroy(&env);
    env = make_map(PRT_ENV_PROBE, 48, 48);
    check_draws(env);
    prt_envmap_set_rotation(env, 10, 80, 0);
    check_draws(env);
    prt_envmap_destroy(&env);
}

/* A map with a single lit pixel: every draw (both) lies in its cell; rotated, in the turned
 * cell. */
static void test_rotation_turns_draws(void **state)
{
    (void)state;
    const int W = 32, H = 16, px = 5, py = 4;
    prt_image_t img = {W, H, 1, calloc((size_t)W * H, sizeof(float))};
    assert_non_null(img.pixels);
    img.pixels[py * W + px] = 3.0f;
    prt_envmap_t *env = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
    assert_non_null(env);
    prt_envmap_set_rotation(env, 35, 50, -20);
    double R[9];
    prt_envmap_rotation(env, R);
    prt_err_t err = {0};
    prt_envsample_t *es = prt_envsample_new(env, &err);
    assert_non_null(es);
    const double sa = (2 * PI / W) * (cos(PI * py / H) - cos(PI * (py + 1) / H));
    prt_rng_t rng;
    prt_rng_seed(&rng, 5);
    for (int k = 0; k < 4000; k++) { /* the alias draw, then the inversion */
        double w[3], pdf, l[3], u, v, u1 = prt_rng_uniform(&rng), u2 = prt_rng_uniform(&rng);
        (k & 1 ? prt_envsample_draw_inverse : prt_envsample_draw)(es, u1, u2, w, &pdf);
        for (int i = 0; i < 3; i++) l[i] = R[i] * w[0] + R[3 + i] * w[1] + R[6 + i] * w[2];
        prt_envmap_latlong_coords(W, H, l, &u, &v);
        assert_true(u >= px - 1e-9 && u <= px + 1 + 1e-9);
        assert_true(v >= py - 1e-9 && v <= py + 1 + 1e-9);
        assert_true(fabs(pdf * sa - 1) < 1e-6); /* the density is kept as a float */
    }
    /* Far from the pixel the pdf is 0. */
    double c[3];
    prt_envmap_pixel_dir(env, px, py, c);
    double far[3] = {-c[0], -c[1], -c[2]};
    assert_true(prt_envsample_pdf(es, far) == 0.0);
    assert_true(fabs(prt_envsample_pdf(es, c) * sa - 1) < 1e-6);
    prt_envsample_destroy(&es);
    prt_envmap_destroy(&env);
}

/* prt_envsample_lookup is prt_envsample_pdf and prt_envmap_sample_nearest, bit for bit, for
 * both mappings, turned or not, on random directions, the axes, the poles and odd inputs. */
static void check_lookup(prt_envmap_t *env)
{
    prt_err_t err = {0};
    prt_envsample_t *es = prt_envsample_new(env, &err);
    assert_non_null(es);
    prt_rng_t rng;
    prt_rng_seed(&rng, 17);
    const double fixed[9][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0},   {0, -1, 0}, {0, 0, 1},
                                {0, 0, -1}, {0, 0, 0}, {NAN, 0, 1}, {3, -4, 12}};
    for (int k = 0; k < 20009; k++) {
        double w[3];
        if (k < 9) {
            memcpy(w, fixed[k], sizeof w);
        } else {
            double z = 2 * prt_rng_uniform(&rng) - 1, p = 2 * PI * prt_rng_uniform(&rng);
            w[0] = sqrt(1 - z * z) * cos(p), w[1] = sqrt(1 - z * z) * sin(p), w[2] = z;
        }
        float got[3], want[3];
        double pdf = prt_envsample_lookup(es, w, got);
        prt_envmap_sample_nearest(env, w, want);
        assert_memory_equal(got, want, sizeof got);
        double want_pdf = prt_envsample_pdf(es, w);
        assert_memory_equal(&pdf, &want_pdf, sizeof pdf);
    }
    prt_envsample_destroy(&es);
}

static void test_lookup_is_pdf_and_nearest(void **state)
{
    (void)state;
    for (int m = 0; m < 2; m++) {
        prt_envmap_t *env = make_map(m ? PRT_ENV_PROBE : PRT_ENV_LATLONG, 64, m ? 64 : 32);
        check_lookup(env);
        prt_envmap_set_rotation(env, 30, 20, -50);
        check_lookup(env);
        prt_envmap_destroy(&env);
    }
}

static void test_black_map_is_uniform(void **state)
{
    (void)state;
    prt_image_t img = {16, 16, 3, calloc(16 * 16 * 3, sizeof(float))};
    assert_non_null(img.pixels);
    img.pixels[7] = -1.0f; /* negative luminance counts as black */
    prt_envmap_t *env = prt_envmap_from_image(&img, PRT_ENV_PROBE);
    assert_non_null(env);
    prt_err_t err = {0};
    prt_envsample_t *es = prt_envsample_new(env, &err);
    assert_non_null(es);
    prt_rng_t rng;
    prt_rng_seed(&rng, 9);
    double mean[3] = {0, 0, 0};
    const int n = 20000;
    for (int k = 0; k < n; k++) {
        double w[3], pdf;
        prt_envsample_draw(es, prt_rng_uniform(&rng), prt_rng_uniform(&rng), w, &pdf);
        assert_true(pdf == 1 / (4 * PI));
        for (int i = 0; i < 3; i++) mean[i] += w[i] / n;
    }
    for (int i = 0; i < 3; i++) assert_true(fabs(mean[i]) < 4 * sqrt(1.0 / 3 / n));
    const double odd[3] = {0, 0, 0}, nan3[3] = {NAN, 0, 1};
    assert_true(prt_envsample_pdf(es, odd) == 1 / (4 * PI));
    assert_true(prt_envsample_pdf(es, nan3) == 1 / (4 * PI));
    prt_envsample_destroy(&es);
    prt_envmap_destroy(&env);
}

static void test_bad_inputs(void **state)
{
    (void)state;
    prt_err_t err = {0};
    assert_null(prt_envsample_new(NULL, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    prt_envsample_destroy(NULL);
    /* Out-of-range uniforms are clamped, not trusted. */
    prt_envmap_t *env = make_map(PRT_ENV_LATLONG, 16, 8);
    prt_envsample_t *es = prt_envsample_new(env, &err);
    assert_non_null(es);
    assert_ptr_equal(prt_envsample_envmap(es), env);
    double w[3], pdf;
    prt_envsample_draw(es, 1.0, 1.0, w, &pdf);
    assert_true(pdf > 0 && isfinite(pdf));
    prt_envsample_draw(es, NAN, -1, w, &pdf);
    assert_true(pdf > 0 && isfinite(pdf));
    prt_envsample_draw_inverse(es, 1.0, 1.0, w, &pdf);
    assert_true(pdf > 0 && isfinite(pdf));
    prt_envsample_draw_inverse(es, NAN, -1, w, &pdf);
    assert_true(pdf > 0 && isfinite(pdf));
    prt_envsample_destroy(&es);
    prt_envmap_destroy(&env);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pdf_integrates_to_one), cmocka_unit_test(test_draws_follow_pdf),
        cmocka_unit_test(test_rotation_turns_draws), cmocka_unit_test(test_black_map_is_uniform),
        cmocka_unit_test(test_lookup_is_pdf_and_nearest), cmocka_unit_test(test_bad_inputs),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
