/* test_shade.c: the shade kernel against closed forms and independent computations:
 * the per-vertex light of an unoccluded vertex through transfer.h's relight (the relight's
 * own tests are in test_transfer.c); the zonal factors (diffuse_0 = pi, specular_0 = 2 pi / (s + 1)); a constant
 * environment (diffuse pi, specular 2 pi / (s + 1) everywhere); Funk-Hecke against a
 * quadrature of E(w) max(0, w . a)^s that is exact for environments of degree <= 2;
 * barycentric interpolation of light and normals; misses, the composite with an environment
 * map and with a background; a traced sphere end to end; bad input. */
#include "testutil.h"

#include "accel.h"
#include "camera.h"
#include "exr_io.h"
#include "envmap.h"
#include "mesh.h"
#include "rng.h"
#include "sampling.h"
#include "sh.h"
#include "shade.h"
#include "trace.h"
#include "transfer.h"
#include "zonal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

static float *random_floats(prt_rng_t *r, size_t n)
{
    float *a = malloc(n * sizeof *a);
    assert_non_null(a);
    for (size_t i = 0; i < n; i++) a[i] = (float)(2 * prt_rng_uniform(r) - 1);
    return a;
}

static void test_ctx_factors(void **state)
{
    (void)state;
    prt_err_t err = {0};
    const double shin[] = {0, 1, 7.5, 30, 200};
    for (size_t k = 0; k < sizeof shin / sizeof *shin; k++) {
        prt_shade_ctx_t *ctx = prt_shade_ctx_new(7, shin[k], &err);
        assert_non_null(ctx);
        assert_int_equal(prt_shade_ctx_degree(ctx), 7);
        assert_true(prt_shade_ctx_shininess(ctx) == shin[k]);
        const double *fd = prt_shade_ctx_diffuse_factors(ctx), *fs = prt_shade_ctx_specular_factors(ctx);
        assert_true(fabs(fd[0] - PI) < 1e-14);
        assert_true(fabs(fs[0] - 2 * PI / (shin[k] + 1)) < 1e-14);
        double gd[8], gs[8];
        assert_int_equal(prt_zonal_power_cosine(7, 1, gd, &err), PRT_OK);
        assert_int_equal(prt_zonal_power_cosine(7, shin[k], gs, &err), PRT_OK);
        for (int l = 0; l <= 7; l++) {
            double f = sqrt(4 * PI / (2 * l + 1));
            assert_true(fabs(fd[l] - f * gd[l]) <= 1e-15 * fabs(f * gd[l]));
            assert_true(fabs(fs[l] - f * gs[l]) <= 1e-15 * fabs(f * gs[l]));
        }
        /* Known values of the clamped cosine: 2 pi / 3 at l = 1, pi / 4 at l = 2, 0 at l = 3. */
        assert_true(fabs(fd[1] - 2 * PI / 3) < 1e-14);
        assert_true(fabs(fd[2] - PI / 4) < 1e-14);
        assert_true(fabs(fd[3]) < 1e-15);
        prt_shade_ctx_destroy(&ctx);
        assert_null(ctx);
        prt_shade_ctx_destroy(&ctx);
    }
    assert_null(prt_shade_ctx_new(-1, 1, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_shade_ctx_new(PRT_MAX_DEGREE + 1, 1, &err));
    assert_null(prt_shade_ctx_new(3, -0.5, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_shade_ctx_new(3, NAN, &err));
    assert_null(prt_shade_ctx_new(3, INFINITY, &err));
    prt_shade_ctx_t *top = prt_shade_ctx_new(PRT_MAX_DEGREE, 10, &err);
    assert_non_null(top);
    prt_shade_ctx_destroy(&top);
}

/* The per-vertex light of an unoccluded vertex through transfer.h's relight: o = 1, so
 * c = (sqrt(4 pi), 0, ...) (NK = (2L+1)^2 coefficients a vertex), M = I and light = e. Fills
 * V vertices' light from the float coefficients e (3 N, channel-major). */
static void unoccluded_light(int L, size_t V, const float *e, int threads, float *light)
{
    size_t N = prt_sh_count(L), NK = prt_sh_count(2 * L);
    float *c = calloc(V * NK, sizeof *c);
    double *env = malloc(3 * N * sizeof *env);
    assert_true(c && env);
    for (size_t v = 0; v < V; v++) c[v * NK] = (float)sqrt(4 * PI);
    for (size_t q = 0; q < 3 * N; q++) env[q] = e[q];
    prt_err_t err = {0};
    prt_relight_t *rl = prt_relight_new(L, env, &err);
    if (!rl) fail_msg("prt_relight_new(%d): %s", L, err.msg);
    assert_int_equal(prt_relight_vertices(rl, c, NK, V, threads, light, &err), PRT_OK);
    prt_relight_destroy(&rl);
    free(c);
    free(env);
}

static void test_vertex_light_identity(void **state)
{
    (void)state;
    prt_rng_t r;
    prt_rng_seed(&r, 1);
    for (int L = 0; L <= PRT_MAX_DEGREE; L += (L < 3 ? 1 : 4)) {
        size_t N = prt_sh_count(L), V = 3;
        float *e = random_floats(&r, 3 * N), *out = malloc(V * 3 * N * sizeof *out);
        assert_non_null(out);
        unoccluded_light(L, V, e, 2, out);
        for (size_t v = 0; v < V; v++)
            for (size_t q = 0; q < 3 * N; q++)
                assert_true(fabs(out[v * 3 * N + q] - e[q]) <= 1e-6);
        free(e), free(out);
    }
}

/* Light of a constant environment per channel: E_c = scale_c, coefficient 0 = scale sqrt(4 pi). */
static void constant_light(size_t N, const float scale[3], float *light)
{
    memset(light, 0, 3 * N * sizeof *light);
    for (int c = 0; c < 3; c++) light[c * N] = (float)(scale[c] * sqrt(4 * PI));
}

static void test_point_constant_env(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_rng_t r;
    prt_rng_seed(&r, 4);
    const double shin[] = {0, 1, 7.5, 30};
    const float scale[3] = {1.0f, 0.5f, 2.0f};
    for (size_t k = 0; k < sizeof shin / sizeof *shin; k++) {
        prt_shade_ctx_t *ctx = prt_shade_ctx_new(7, shin[k], &err);
        assert_non_null(ctx);
        float light[3 * 64];
        constant_light(64, scale, light);
        for (int t = 0; t < 50; t++) {
            double n[3], d[3];
            prt_rng_sphere(&r, n);
            prt_rng_sphere(&r, d);
            n[0] *= 3; /* not unit: normalised by the kernel */
            float dif[3], spe[3];
            prt_shade_point(ctx, light, n, d, dif, spe);
            for (int c = 0; c < 3; c++) {
                double fd = (float)(scale[c] * sqrt(4 * PI)) / sqrt(4 * PI) * PI;
                double fs = (float)(scale[c] * sqrt(4 * PI)) / sqrt(4 * PI) * 2 * PI / (shin[k] + 1);
                assert_true(fabs(dif[c] - fd) <= 1e-6 * fd);
                assert_true(fabs(spe[c] - fs) <= 1e-6 * fs);
            }
        }
        prt_shade_ctx_destroy(&ctx);
    }
}

/* integral E(w) max(0, w . a)^s dw for E = sum_{j < 9} e_j Y_j (degree <= 2) and integer s:
 * in a frame about a, Gauss-Legendre in x = w . a on [0, 1] times equally spaced azimuths.
 * After the azimuth sum (exact for frequencies <= 2 with 8 azimuths) the integrand is a
 * polynomial of degree <= s + 2 in x, which 24 nodes integrate exactly for s <= 40. */
static double hemisphere_quadrature(const double *e, const double a[3], double s)
{
    double x[24], w[24];
    prt_err_t err = {0};
    assert_int_equal(prt_gauss_legendre(24, x, w, &err), PRT_OK);
    double t1[3], t2[3], h[3] = {1, 0, 0};
    if (fabs(a[0]) > 0.6)
        h[0] = 0, h[1] = 1;
    t1[0] = a[1] * h[2] - a[2] * h[1];
    t1[1] = a[2] * h[0] - a[0] * h[2];
    t1[2] = a[0] * h[1] - a[1] * h[0];
    double n1 = sqrt(t1[0] * t1[0] + t1[1] * t1[1] + t1[2] * t1[2]);
    for (int i = 0; i < 3; i++) t1[i] /= n1;
    t2[0] = a[1] * t1[2] - a[2] * t1[1];
    t2[1] = a[2] * t1[0] - a[0] * t1[2];
    t2[2] = a[0] * t1[1] - a[1] * t1[0];
    double sum = 0;
    const int P = 8;
    for (int k = 0; k < 24; k++) {
        double c = 0.5 * (x[k] + 1), st = sqrt(1 - c * c), wk = 0.5 * w[k] * 2 * PI / P;
        for (int p = 0; p < P; p++) {
            double ph = 2 * PI * p / P, dir[3], y[9];
            for (int i = 0; i < 3; i++)
                dir[i] = c * a[i] + st * (cos(ph) * t1[i] + sin(ph) * t2[i]);
            prt_sh_eval(2, dir, y);
            double E = 0;
            for (int j = 0; j < 9; j++) E += e[j] * y[j];
            sum += wk * E * pow(c, s);
        }
    }
    return sum;
}

static void test_point_funk_hecke(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_rng_t r;
    prt_rng_seed(&r, 5);
    const double shin[] = {1, 8, 13};
    const int degrees[] = {2, 7};
    for (size_t di = 0; di < 2; di++)
        for (size_t k = 0; k < sizeof shin / sizeof *shin; k++) {
            int L = degrees[di];
            size_t N = prt_sh_count(L);
            prt_shade_ctx_t *ctx = prt_shade_ctx_new(L, shin[k], &err);
            assert_non_null(ctx);
            float light[3 * 64] = {0};
            double e[3][9], norm1[3] = {0, 0, 0};
            for (int c = 0; c < 3; c++)
                for (int j = 0; j < 9; j++) {
                    light[c * N + j] = (float)(2 * prt_rng_uniform(&r) - 1);
                    e[c][j] = light[c * N + j];
                    norm1[c] += fabs(e[c][j]);
                }
            for (int t = 0; t < 12; t++) {
                double n[3], d[3], rr[3];
                prt_rng_sphere(&r, n);
                prt_rng_sphere(&r, d);
                double dn = 2 * (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]);
                for (int i = 0; i < 3; i++) rr[i] = d[i] - dn * n[i];
                float dif[3], spe[3];
                prt_shade_point(ctx, light, n, d, dif, spe);
                for (int c = 0; c < 3; c++) {
                    double qd = hemisphere_quadrature(e[c], n, 1);
                    double qs = hemisphere_quadrature(e[c], rr, shin[k]);
                    assert_true(fabs(dif[c] - qd) <= 1e-6 * (fabs(qd) + norm1[c]));
                    assert_true(fabs(spe[c] - qs) <= 1e-6 * (fabs(qs) + norm1[c]));
                }
            }
            prt_shade_ctx_destroy(&ctx);
        }
}

/* Fills a tile's planes with a sentinel, to see what a call wrote. */
static void fill_layers(prt_shade_layers_t *l, float value)
{
    size_t n = (size_t)l->width * l->height;
    for (size_t i = 0; i < 3 * n; i++) l->diffuse[i] = l->specular[i] = l->normal[i] = value;
    for (size_t i = 0; i < n; i++) l->coverage[i] = l->depth[i] = value;
}

/* Hits on a sphere's triangles at given barycentrics: interpolation of light and normals. */
static void test_tile_interpolation(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_rng_t r;
    prt_rng_seed(&r, 6);
    prt_mesh_t *m = NULL;
    assert_int_equal(prt_mesh_sphere(5, 7, 1.5, &m, &err), PRT_OK);
    int L = 4;
    size_t N = prt_sh_count(L), V = m->vertex_count;
    float *light = random_floats(&r, V * 3 * N);
    prt_shade_ctx_t *ctx = prt_shade_ctx_new(L, 6, &err);
    assert_non_null(ctx);
    enum { W = 9, H = 4 };
    const double bary[W][2] = {{0, 0}, {1, 0}, {0, 1}, {0.25, 0.25}, {0.5, 0.5},
                               {0.1, 0.7}, {0.6, 0.3}, {1.0 / 3, 1.0 / 3}, {0.05, 0.9}};
    prt_trace_pixel_t px[W * H];
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            prt_trace_pixel_t *p = &px[y * W + x];
            double d[3];
            prt_rng_sphere(&r, d);
            *p = (prt_trace_pixel_t){(uint32_t)(7 * y + 3), (float)bary[x][0], (float)bary[x][1],
                                     2.5f + x, {(float)d[0], (float)d[1], (float)d[2]}};
        }
    prt_shade_layers_t lay;
    assert_int_equal(prt_shade_layers_alloc(&lay, W, H, &err), PRT_OK);
    fill_layers(&lay, 42.0f);
    assert_int_equal(prt_shade_tile(ctx, m, light, px, 1, &lay, &err), PRT_OK);
    for (int i = 0; i < W * H; i++) {
        const prt_trace_pixel_t *p = &px[i];
        const uint32_t *tri = m->triangles + 3 * p->triangle;
        double w[3] = {(1.0 - p->u) - p->v, p->u, p->v}, n[3] = {0, 0, 0}, d[3];
        for (int c = 0; c < 3; c++) d[c] = p->dir[c];
        float interp[3 * 64];
        for (size_t j = 0; j < 3 * N; j++) {
            double s = 0;
            for (int a = 0; a < 3; a++) s += w[a] * light[tri[a] * 3 * N + j];
            interp[j] = (float)s;
        }
        for (int a = 0; a < 3; a++)
            for (int c = 0; c < 3; c++) n[c] += w[a] * m->normals[3 * tri[a] + c];
        double nn = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (int c = 0; c < 3; c++) {
            n[c] /= nn;
            assert_true(fabs(lay.normal[3 * i + c] - n[c]) < 1e-6);
        }
        assert_true(lay.coverage[i] == 1.0f);
        assert_true(lay.depth[i] == p->t);
        /* Interpolating the light and shading once is, by linearity, the same up to rounding. */
        float dif[3], spe[3];
        prt_shade_point(ctx, interp, n, d, dif, spe);
        double mag = 0;
        for (size_t j = 0; j < 3 * N; j++) mag += fabs(interp[j]);
        for (int c = 0; c < 3; c++) {
            assert_true(fabs(lay.diffuse[3 * i + c] - dif[c]) <= 1e-5 * mag);
            assert_true(fabs(lay.specular[3 * i + c] - spe[c]) <= 1e-5 * mag);
        }
        /* At a corner V0 (u = v = 0) the same bits as the point with V0's light and normal. */
        if (p->u == 0 && p->v == 0) {
            double n0[3] = {m->normals[3 * tri[0]], m->normals[3 * tri[0] + 1], m->normals[3 * tri[0] + 2]};
            prt_shade_point(ctx, light + tri[0] * 3 * N, n0, d, dif, spe);
            assert_memory_equal(lay.diffuse + 3 * i, dif, sizeof dif);
            assert_memory_equal(lay.specular + 3 * i, spe, sizeof spe);
        }
    }
    /* Linear along a line across the triangle at a fixed normal: light varying on a flat
     * triangle (every vertex normal the same). */
    prt_mesh_t *flat = NULL;
    const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const uint32_t tris[3] = {0, 1, 2};
    assert_int_equal(prt_mesh_from_arrays("flat", pos, 3, tris, 1, NULL, &flat, &err), PRT_OK);
    float *fl = random_floats(&r, 3 * 3 * N);
    prt_trace_pixel_t line[11];
    for (int k = 0; k <= 10; k++)
        line[k] = (prt_trace_pixel_t){0, 0.1f * k * 0.8f, 0.1f * (10 - k) * 0.2f, 1, {0.2f, 0.3f, -0.932738f}};
    prt_shade_layers_t ll;
    assert_int_equal(prt_shade_layers_alloc(&ll, 11, 1, &err), PRT_OK);
    assert_int_equal(prt_shade_tile(ctx, flat, fl, line, 2, &ll, &err), PRT_OK);
    float corner[3][2][3]; /* per vertex: diffuse and specular at that vertex's own light */
    double dd[3] = {line[0].dir[0], line[0].dir[1], line[0].dir[2]}, nz[3] = {0, 0, 1};
    for (int a = 0; a < 3; a++) prt_shade_point(ctx, fl + a * 3 * N, nz, dd, corner[a][0], corner[a][1]);
    for (int k = 0; k <= 10; k++) {
        double w[3] = {(1.0 - line[k].u) - line[k].v, line[k].u, line[k].v};
        for (int c = 0; c < 3; c++) {
            double ed = 0, es = 0, md = 0;
            for (int a = 0; a < 3; a++) {
                ed += w[a] * corner[a][0][c];
                es += w[a] * corner[a][1][c];
                md += fabs(corner[a][0][c]) + fabs(corner[a][1][c]);
            }
            assert_true(fabs(ll.diffuse[3 * k + c] - ed) <= 1e-6 * md);
            assert_true(fabs(ll.specular[3 * k + c] - es) <= 1e-6 * md);
        }
    }
    prt_shade_layers_free(&ll);
    prt_shade_layers_free(&lay);
    prt_shade_layers_free(&lay);
    free(fl);
    prt_mesh_destroy(&flat);
    free(light);
    prt_shade_ctx_destroy(&ctx);
    prt_mesh_destroy(&m);
}

/* A traced sphere, nothing occluding (identity transfer), constant environment per channel:
 * diffuse pi scale_c and specular 2 pi scale_c / (s + 1) at every hit; misses zero; the same
 * bytes for any thread count; the composite with a background and with a map. */
static void test_sphere_end_to_end(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_mesh_t *m = NULL;
    assert_int_equal(prt_mesh_sphere(24, 48, 1.0, &m, &err), PRT_OK);
    prt_accel_t *acc = NULL;
    assert_int_equal(prt_accel_new(PRT_ACCEL_BRUTE, m, &acc, &err), PRT_OK);
    const unsigned W = 40, H = 30;
    prt_camera_t cam = {{0, -1, 5}, {0, 0, 0}, {0, 1, 0}, 30, W, H};
    prt_tile_t tile = {0, 0, W, H};
    prt_trace_pixel_t *px = malloc(W * H * sizeof *px);
    assert_non_null(px);
    assert_int_equal(prt_trace_tile(&cam, acc, &tile, px, &err), PRT_OK);

    int L = 7;
    size_t N = prt_sh_count(L), V = m->vertex_count;
    float *light = malloc(V * 3 * N * sizeof *light);
    assert_non_null(light);
    const float scale[3] = {1.0f, 0.25f, 3.0f};
    float env[3 * 64];
    constant_light(N, scale, env);
    unoccluded_light(L, V, env, 2, light);

    double s = 12;
    prt_shade_ctx_t *ctx = prt_shade_ctx_new(L, s, &err);
    assert_non_null(ctx);
    prt_shade_layers_t lay, lay2;
    assert_int_equal(prt_shade_layers_alloc(&lay, W, H, &err), PRT_OK);
    assert_int_equal(prt_shade_layers_alloc(&lay2, W, H, &err), PRT_OK);
    assert_int_equal(prt_shade_tile(ctx, m, light, px, 1, &lay, &err), PRT_OK);
    size_t hits = 0;
    for (size_t i = 0; i < (size_t)W * H; i++) {
        if (px[i].triangle == PRT_NO_HIT) {
            assert_true(lay.coverage[i] == 0.0f);
            assert_true(isinf(lay.depth[i]));
            for (int c = 0; c < 3; c++)
                assert_true(lay.diffuse[3 * i + c] == 0 && lay.specular[3 * i + c] == 0 &&
                            lay.normal[3 * i + c] == 0);
            continue;
        }
        hits++;
        assert_true(lay.coverage[i] == 1.0f && lay.depth[i] == px[i].t);
        for (int c = 0; c < 3; c++) {
            double e0 = (float)(scale[c] * sqrt(4 * PI)) / sqrt(4 * PI);
            assert_true(fabs(lay.diffuse[3 * i + c] - PI * e0) <= 1e-6 * PI * e0);
            assert_true(fabs(lay.specular[3 * i + c] - 2 * PI / (s + 1) * e0) <= 1e-6 * 2 * PI / (s + 1) * e0);
        }
        /* The shading normal of a sphere is close to the hit point's direction from the centre. */
        double hp[3], hn = 0, dot = 0;
        for (int c = 0; c < 3; c++) hp[c] = cam.eye[c] + px[i].t * px[i].dir[c], hn += hp[c] * hp[c];
        for (int c = 0; c < 3; c++) dot += lay.normal[3 * i + c] * hp[c] / sqrt(hn);
        assert_true(dot > 0.999);
    }
    assert_true(hits > W * H / 5 && hits < W * H);

    /* Random light: any thread count gives the same bytes. */
    prt_rng_t r;
    prt_rng_seed(&r, 7);
    float *rl = random_floats(&r, V * 3 * N);
    assert_int_equal(prt_shade_tile(ctx, m, rl, px, 1, &lay, &err), PRT_OK);
    const int counts[] = {2, 3, 7, 500};
    for (size_t t = 0; t < sizeof counts / sizeof *counts; t++) {
        fill_layers(&lay2, -7.0f);
        assert_int_equal(prt_shade_tile(ctx, m, rl, px, counts[t], &lay2, &err), PRT_OK);
        size_t n = (size_t)W * H;
        assert_memory_equal(lay.diffuse, lay2.diffuse, 3 * n * sizeof(float));
        assert_memory_equal(lay.specular, lay2.specular, 3 * n * sizeof(float));
        assert_memory_equal(lay.normal, lay2.normal, 3 * n * sizeof(float));
        assert_memory_equal(lay.coverage, lay2.coverage, n * sizeof(float));
        assert_memory_equal(lay.depth, lay2.depth, n * sizeof(float));
    }
    /* A sub-tile (rows 10 .. 19, columns 5 .. 34) gives the bytes of the whole image. */
    {
        prt_shade_layers_t sub;
        const unsigned sw = 30, sh = 10;
        assert_int_equal(prt_shade_layers_alloc(&sub, sw, sh, &err), PRT_OK);
        prt_trace_pixel_t *spx = malloc(sw * sh * sizeof *spx);
        assert_non_null(spx);
        for (unsigned y = 0; y < sh; y++)
            memcpy(spx + y * sw, px + (y + 10) * W + 5, sw * sizeof *spx);
        assert_int_equal(prt_shade_tile(ctx, m, rl, spx, 2, &sub, &err), PRT_OK);
        for (unsigned y = 0; y < sh; y++) {
            assert_memory_equal(sub.diffuse + 3 * y * sw, lay.diffuse + 3 * ((y + 10) * W + 5), 3 * sw * sizeof(float));
            assert_memory_equal(sub.specular + 3 * y * sw, lay.specular + 3 * ((y + 10) * W + 5), 3 * sw * sizeof(float));
        }
        free(spx);
        prt_shade_layers_free(&sub);
    }

    /* Composite with a background. */
    float *rgba = malloc(4 * W * H * sizeof *rgba);
    assert_non_null(rgba);
    prt_composite_t cp = {0.7f, 0.3f, {0.9f, 0.5f, 0.1f}, {0.2f, 0.4f, 0.6f}};
    assert_int_equal(prt_shade_composite(&lay, NULL, NULL, &cp, rgba, &err), PRT_OK);
    for (size_t i = 0; i < (size_t)W * H; i++) {
        bool hit = px[i].triangle != PRT_NO_HIT;
        assert_true(rgba[4 * i + 3] == (hit ? 1.0f : 0.0f));
        for (int c = 0; c < 3; c++) {
            float want = hit ? cp.kd * cp.albedo[c] * lay.diffuse[3 * i + c] + cp.ks * lay.specular[3 * i + c]
                             : cp.background[c];
            assert_true(fabs(rgba[4 * i + c] - want) <= 1e-6f * (1 + fabsf(want)));
        }
    }
    /* Composite with an environment map: a miss shows the map in its direction. */
    prt_image_t img = {8, 4, 3, malloc(8 * 4 * 3 * sizeof(float))};
    assert_non_null(img.pixels);
    for (int i = 0; i < 8 * 4 * 3; i++) img.pixels[i] = 0.1f * (float)(i % 17) + 0.05f;
    prt_envmap_t *map = prt_envmap_from_image(&img, PRT_ENV_LATLONG);
    assert_non_null(map);
    assert_int_equal(prt_shade_composite(&lay, px, map, &cp, rgba, &err), PRT_OK);
    for (size_t i = 0; i < (size_t)W * H; i++) {
        if (px[i].triangle != PRT_NO_HIT)
            continue;
        double d[3] = {px[i].dir[0], px[i].dir[1], px[i].dir[2]};
        float want[3];
        prt_envmap_sample(map, d, want);
        assert_memory_equal(rgba + 4 * i, want, sizeof want);
        assert_true(rgba[4 * i + 3] == 0.0f);
    }
    assert_int_equal(prt_shade_composite(&lay, NULL, map, &cp, rgba, &err), PRT_ERR_ARG);
    assert_int_equal(prt_shade_composite(NULL, px, map, &cp, rgba, &err), PRT_ERR_ARG);
    assert_int_equal(prt_shade_composite(&lay, px, map, NULL, rgba, &err), PRT_ERR_ARG);
    assert_int_equal(prt_shade_composite(&lay, px, map, &cp, NULL, &err), PRT_ERR_ARG);

    prt_envmap_destroy(&map);
    free(rgba);
    free(rl);
    prt_shade_layers_free(&lay);
    prt_shade_layers_free(&lay2);
    prt_shade_ctx_destroy(&ctx);
    free(light), free(px);
    prt_accel_destroy(&acc);
    prt_mesh_destroy(&m);
}

/* Bad pixels are refused before anything is written. */
static void test_tile_bad_input(void **state)
{
    (void)state;
    prt_err_t err = {0};
    prt_mesh_t *m = NULL;
    assert_int_equal(prt_mesh_sphere(3, 4, 1.0, &m, &err), PRT_OK);
    prt_shade_ctx_t *ctx = prt_shade_ctx_new(2, 4, &err);
    assert_non_null(ctx);
    float *light = calloc(m->vertex_count * 3 * 9, sizeof *light);
    assert_non_null(light);
    prt_trace_pixel_t px[4] = {
        {0, 0.2f, 0.2f, 1, {0, 0, -1}},
        {PRT_NO_HIT, 0, 0, INFINITY, {0, 1, 0}},
        {1, 0.1f, 0.3f, 2, {0, 0, -1}},
        {2, 0.1f, 0.3f, 2, {0, 0, -1}},
    };
    prt_shade_layers_t lay;
    assert_int_equal(prt_shade_layers_alloc(&lay, 2, 2, &err), PRT_OK);
    fill_layers(&lay, 42.0f);
    px[3].triangle = (uint32_t)m->triangle_count;
    assert_int_equal(prt_shade_tile(ctx, m, light, px, 1, &lay, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "pixel 3"));
    px[3].triangle = 2;
    px[2].u = NAN;
    assert_int_equal(prt_shade_tile(ctx, m, light, px, 1, &lay, &err), PRT_ERR_ARG);
    px[2].u = 0.1f;
    px[0].dir[1] = INFINITY;
    assert_int_equal(prt_shade_tile(ctx, m, light, px, 1, &lay, &err), PRT_ERR_ARG);
    px[0].dir[1] = 0;
    for (int i = 0; i < 12; i++) assert_true(lay.diffuse[i] == 42.0f && lay.normal[i] == 42.0f);
    for (int i = 0; i < 4; i++) assert_true(lay.coverage[i] == 42.0f && lay.depth[i] == 42.0f);
    assert_int_equal(prt_shade_tile(ctx, m, light, px, -1, &lay, &err), PRT_ERR_ARG);
    assert_int_equal(prt_shade_tile(NULL, m, light, px, 1, &lay, &err), PRT_ERR_ARG);
    assert_int_equal(prt_shade_tile(ctx, NULL, light, px, 1, &lay, &err), PRT_ERR_ARG);
    assert_int_equal(prt_shade_tile(ctx, m, NULL, px, 1, &lay, &err), PRT_ERR_ARG);
    assert_int_equal(prt_shade_tile(ctx, m, light, NULL, 1, &lay, &err), PRT_ERR_ARG);
    float *keep = lay.depth;
    lay.depth = NULL;
    assert_int_equal(prt_shade_tile(ctx, m, light, px, 1, &lay, &err), PRT_ERR_ARG);
    lay.depth = keep;
    assert_int_equal(prt_shade_tile(ctx, m, light, px, 1, &lay, &err), PRT_OK);
    /* Zero light: zero layers at hits, coverage still 1. */
    assert_true(lay.coverage[0] == 1.0f && lay.coverage[1] == 0.0f && lay.diffuse[0] == 0.0f);
    prt_shade_layers_free(&lay);

    prt_shade_layers_t bad;
    assert_int_equal(prt_shade_layers_alloc(&bad, 0, 5, &err), PRT_ERR_ARG);
    assert_null(bad.diffuse);
    assert_int_equal(prt_shade_layers_alloc(&bad, 70000, 70000, &err), PRT_ERR_ARG);
    prt_shade_layers_free(&bad);
    prt_shade_layers_free(NULL);
    free(light);
    prt_shade_ctx_destroy(&ctx);
    prt_mesh_destroy(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ctx_factors),
        cmocka_unit_test(test_vertex_light_identity),
        cmocka_unit_test(test_point_constant_env),
        cmocka_unit_test(test_point_funk_hecke),
        cmocka_unit_test(test_tile_interpolation),
        cmocka_unit_test(test_sphere_end_to_end),
        cmocka_unit_test(test_tile_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
