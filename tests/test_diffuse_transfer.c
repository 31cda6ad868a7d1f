/* test_diffuse_transfer.c: the diffuse transfer vectors t_v against closed forms and against
 * render's own diffuse: an unoccluded vertex (c = sqrt(4 pi) delta_i0, M = I) gives the
 * clamped cosine's zonal projection about its normal, sqrt(4 pi/(2l+1)) g_l Y_l^m(n) (zonal.h);
 * for occluded vertices t_v . e equals prt_shade_point's diffuse at the vertex's light
 * A(e) c_v (transfer.h's relight) and normal; the bytes do not depend on the thread count; a
 * zero normal is +z, as in shade.h; bad arguments. */
#include "testutil.h"

#include "diffuse_transfer.h"
#include "rng.h"
#include "sh.h"
#include "shade.h"
#include "transfer.h"
#include "zonal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* Occlusion coefficients to degree K of a vertex with normal n, from S random directions of
 * weight 4 pi / S: visible above the horizon outside a random blocked cap. */
static void occluded_coeffs(prt_rng_t *r, const double n[3], int K, size_t S, float *c)
{
    size_t NK = prt_sh_count(K);
    double *acc = calloc(NK, sizeof *acc), *y = malloc(NK * sizeof *y), cap[3], x[3];
    assert_non_null(acc);
    assert_non_null(y);
    prt_rng_sphere(r, cap);
    double cos_cap = 0.2 + 0.6 * prt_rng_uniform(r);
    for (size_t s = 0; s < S; s++) {
        prt_rng_sphere(r, x);
        double up = x[0] * n[0] + x[1] * n[1] + x[2] * n[2];
        double in_cap = x[0] * cap[0] + x[1] * cap[1] + x[2] * cap[2];
        if (up <= 0 || in_cap > cos_cap) continue;
        prt_sh_eval(K, x, y);
        for (size_t i = 0; i < NK; i++) acc[i] += 4 * PI / (double)S * y[i];
    }
    for (size_t i = 0; i < NK; i++) c[i] = (float)acc[i];
    free(acc);
    free(y);
}

static void test_unoccluded_is_clamped_cosine(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_rng_t r;
    prt_rng_seed(&r, 14);
    for (int L = 0; L <= 8; L++) {
        prt_diffuse_transfer_t *dt = prt_diffuse_transfer_new(L, &err);
        assert_non_null(dt);
        assert_int_equal(prt_diffuse_transfer_degree(dt), L);
        size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L), V = 16;
        float *c = calloc(V * NK, sizeof *c), *nrm = malloc(V * 3 * sizeof *nrm);
        float *t = malloc(V * N * sizeof *t);
        assert_non_null(c);
        assert_non_null(nrm);
        assert_non_null(t);
        for (size_t v = 0; v < V; v++) {
            double n[3];
            prt_rng_sphere(&r, n);
            c[v * NK] = (float)sqrt(4 * PI); /* o = 1 on the whole sphere: M = I */
            for (int k = 0; k < 3; k++) nrm[3 * v + k] = (float)n[k];
        }
        assert_int_equal(prt_diffuse_transfer_vertices(dt, c, NK, nrm, V, 1, t, &err), PRT_OK);
        double g[PRT_MAX_DEGREE + 1], z[(PRT_MAX_DEGREE + 1) * (PRT_MAX_DEGREE + 1)];
        assert_int_equal(prt_zonal_power_cosine(L, 1.0, g, &err), PRT_OK);
        for (size_t v = 0; v < V; v++) {
            double n[3] = {nrm[3 * v], nrm[3 * v + 1], nrm[3 * v + 2]};
            prt_zonal_rotate(L, g, n, z);
            for (size_t j = 0; j < N; j++) assert_true(fabs(t[v * N + j] - z[j]) <= 2e-6);
            /* t_0 = pi Y_0^0 = sqrt(pi) / 2: a unit sky gives pi (t_0 . sqrt(4 pi)). */
            assert_true(fabs(t[v * N] - sqrt(PI) / 2) <= 1e-6);
        }
        free(c);
        free(nrm);
        free(t);
        prt_diffuse_transfer_destroy(&dt);
        prt_diffuse_transfer_destroy(&dt);
    }
}

/* t_v . e against prt_shade_point at the relit vertex light, for occluded vertices. */
static void test_matches_shade_point(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_rng_t r;
    prt_rng_seed(&r, 7);
    const int Ls[] = {1, 3, 7};
    for (size_t li = 0; li < sizeof Ls / sizeof *Ls; li++) {
        int L = Ls[li];
        size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L), V = 24;
        float *c = malloc(V * NK * sizeof *c), *nrm = malloc(V * 3 * sizeof *nrm);
        float *t = malloc(V * N * sizeof *t), *light = malloc(V * 3 * N * sizeof *light);
        double *env = malloc(3 * N * sizeof *env);
        assert_true(c && nrm && t && light && env);
        for (size_t j = 0; j < 3 * N; j++) env[j] = (j % N == 0 ? 2.0 : 0.0) + prt_rng_uniform(&r) - 0.5;
        for (size_t v = 0; v < V; v++) {
            double n[3];
            prt_rng_sphere(&r, n);
            occluded_coeffs(&r, n, 2 * L, 2000, c + v * NK);
            for (int k = 0; k < 3; k++) nrm[3 * v + k] = (float)n[k];
        }
        prt_diffuse_transfer_t *dt = prt_diffuse_transfer_new(L, &err);
        prt_relight_t *rl = prt_relight_new(L, env, &err);
        prt_shade_ctx_t *ctx = prt_shade_ctx_new(L, 10.0, &err);
        assert_true(dt && rl && ctx);
        assert_int_equal(prt_diffuse_transfer_vertices(dt, c, NK, nrm, V, 2, t, &err), PRT_OK);
        assert_int_equal(prt_relight_vertices(rl, c, NK, V, 1, light, &err), PRT_OK);
        for (size_t v = 0; v < V; v++) {
            double n[3] = {nrm[3 * v], nrm[3 * v + 1], nrm[3 * v + 2]};
            float dif[3], spe[3];
            prt_shade_point(ctx, light + v * 3 * N, n, n, dif, spe);
            for (int ch = 0; ch < 3; ch++) {
                double s = 0, scale = 0;
                for (size_t j = 0; j < N; j++) {
                    s += (double)t[v * N + j] * env[(size_t)ch * N + j];
                    scale += fabs((double)t[v * N + j] * env[(size_t)ch * N + j]);
                }
                assert_true(fabs(s - dif[ch]) <= 1e-5 * scale);
            }
        }
        free(c);
        free(nrm);
        free(t);
        free(light);
        free(env);
        prt_diffuse_transfer_destroy(&dt);
        prt_relight_destroy(&rl);
        prt_shade_ctx_destroy(&ctx);
    }
}

static void test_threads_and_zero_normal(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_rng_t r;
    prt_rng_seed(&r, 3);
    const int L = 4;
    size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L), stride = prt_sh_count(2 * L + 2);
    size_t V = 37;
    float *c = malloc(V * stride * sizeof *c), *nrm = malloc(V * 3 * sizeof *nrm);
    float *t1 = malloc(V * N * sizeof *t1), *t3 = malloc(V * N * sizeof *t3);
    assert_true(c && nrm && t1 && t3);
    for (size_t v = 0; v < V; v++) {
        double n[3];
        prt_rng_sphere(&r, n);
        occluded_coeffs(&r, n, 2 * L + 2, 500, c + v * stride);
        for (int k = 0; k < 3; k++) nrm[3 * v + k] = (float)n[k];
    }
    nrm[0] = nrm[1] = nrm[2] = 0;                  /* vertex 0: zero normal */
    nrm[3] = 0, nrm[4] = 0, nrm[5] = 1;            /* vertex 1: +z, same coefficients */
    memcpy(c + stride, c, NK * sizeof *c);
    prt_diffuse_transfer_t *dt = prt_diffuse_transfer_new(L, &err);
    assert_non_null(dt);
    assert_int_equal(prt_diffuse_transfer_vertices(dt, c, stride, nrm, V, 1, t1, &err), PRT_OK);
    assert_int_equal(prt_diffuse_transfer_vertices(dt, c, stride, nrm, V, 3, t3, &err), PRT_OK);
    assert_memory_equal(t1, t3, V * N * sizeof *t1);
    assert_memory_equal(t1, t1 + N, N * sizeof *t1);
    /* Bad arguments. */
    assert_int_equal(prt_diffuse_transfer_vertices(dt, c, NK - 1, nrm, V, 1, t1, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "stride"));
    assert_int_equal(prt_diffuse_transfer_vertices(dt, NULL, stride, nrm, V, 1, t1, &err), PRT_ERR_ARG);
    assert_int_equal(prt_diffuse_transfer_vertices(dt, c, stride, nrm, V, -1, t1, &err), PRT_ERR_ARG);
    assert_int_equal(prt_diffuse_transfer_vertices(dt, NULL, stride, NULL, 0, 1, NULL, &err), PRT_OK);
    assert_null(prt_diffuse_transfer_new(-1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_diffuse_transfer_new(PRT_MAX_DEGREE + 1, &err));
    prt_diffuse_transfer_destroy(&dt);
    prt_diffuse_transfer_destroy(NULL);
    free(c);
    free(nrm);
    free(t1);
    free(t3);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_unoccluded_is_clamped_cosine),
        cmocka_unit_test(test_matches_shade_point),
        cmocka_unit_test(test_threads_and_zero_normal),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
