/* zonal.c: zonal coefficients in closed form and by Gauss-Legendre, rotation, Funk-Hecke
 * (see zonal.h). */
#include "zonal.h"

#include <assert.h>
#include <math.h>
#include <stdlib.h>

#include "sampling.h"
#include "sh.h"

static const double PI = 3.14159265358979323846;

prt_rc_t prt_zonal_power_cosine(int L, double s, double *g, prt_err_t *err)
{
    if (L < 0) return prt_err_set(err, PRT_ERR_ARG, "zonal power cosine: degree %d < 0", L);
    if (!(s >= 0.0) || isinf(s))
        return prt_err_set(err, PRT_ERR_ARG,
                           "zonal power cosine: exponent %g is not a finite number >= 0", s);
    assert(g);
    /* I_l for l-2 and l-1, walked in two interleaved chains (even and odd l). */
    double i_even = 1.0 / (s + 1.0), i_odd = 1.0 / (s + 2.0);
    for (int l = 0; l <= L; l++) {
        double il;
        if (l == 0) {
            il = i_even;
        } else if (l == 1) {
            il = i_odd;
        } else {
            double lm2 = (double)(l - 2);
            double r = (s - lm2) / (s + lm2 + 3.0);
            if (l % 2 == 0) il = i_even *= r;
            else il = i_odd *= r;
        }
        /* 2 pi sqrt((2l+1)/(4 pi)) = sqrt(pi (2l+1)) */
        g[l] = sqrt(PI * (2.0 * l + 1.0)) * il;
    }
    return PRT_OK;
}

prt_rc_t prt_zonal_quadrature(int L, double (*g)(double x, void *ctx), void *ctx, double lo,
                              double hi, size_t nodes, double *gl, prt_err_t *err)
{
    double *y0 = NULL, *gx = NULL, *gw = NULL;
    prt_rc_t rc = PRT_OK;
    if (L < 0) return prt_err_set(err, PRT_ERR_ARG, "zonal quadrature: degree %d < 0", L);
    if (!(lo >= -1.0 && hi <= 1.0 && lo < hi))
        return prt_err_set(err, PRT_ERR_ARG,
                           "zonal quadrature: interval [%g, %g] is not inside [-1, 1] with "
                           "lo < hi", lo, hi);
    if (nodes == 0 || nodes > PRT_ZONAL_MAX_NODES)
        return prt_err_set(err, PRT_ERR_ARG, "zonal quadrature: %zu nodes (want 1 .. %d)",
                           nodes, PRT_ZONAL_MAX_NODES);
    assert(g && gl);
    y0 = malloc(((size_t)L + 1) * sizeof *y0);
    gx = malloc(nodes * sizeof *gx);
    gw = malloc(nodes * sizeof *gw);
    if (!y0 || !gx || !gw) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "zonal quadrature: out of memory (L = %d)", L);
        goto fail;
    }
    for (int l = 0; l <= L; l++) gl[l] = 0.0;
    double half = 0.5 * (hi - lo), mid = 0.5 * (hi + lo);
    rc = prt_gauss_legendre(nodes, gx, gw, err);
    if (rc) goto fail;
    for (size_t k = 0; k < nodes; k++) { /* ascending nodes */
        double t = gx[k], w = gw[k];
        double x = mid + half * t;
        if (x < lo) x = lo;
        if (x > hi) x = hi;
        double v = g(x, ctx);
        if (!isfinite(v)) {
            rc = prt_err_set(err, PRT_ERR_NUMERIC, "zonal quadrature: g(%.17g) = %g", x, v);
            goto fail;
        }
        prt_sh_eval_zonal(L, x, y0);
        double wv = w * half * v;
        for (int l = 0; l <= L; l++) gl[l] += wv * y0[l];
    }
    for (int l = 0; l <= L; l++) gl[l] *= 2.0 * PI;
fail:
    free(y0);
    free(gx);
    free(gw);
    return rc;
}

void prt_zonal_rotate(int L, const double *g, const double dir[3], double *coeffs)
{
    assert(L >= 0 && L <= PRT_SH_MAX_DEGREE && g && dir && coeffs);
    prt_sh_eval(L, dir, coeffs);
    prt_zonal_convolve(L, coeffs, g, coeffs);
}

void prt_zonal_convolve(int L, const double *F, const double *g, double *out)
{
    assert(L >= 0 && F && g && out);
    for (int l = 0; l <= L; l++) {
        double f = sqrt(4.0 * PI / (2.0 * l + 1.0)) * g[l];
        size_t base = (size_t)l * (size_t)l;
        for (size_t i = base; i < base + 2 * (size_t)l + 1; i++) out[i] = f * F[i];
    }
}

double prt_zonal_funk_hecke(int L, const double *F, const double *g, const double dir[3],
                            double *scratch)
{
    assert(L >= 0 && L <= PRT_SH_MAX_DEGREE && F && g && dir && scratch);
    prt_sh_eval(L, dir, scratch);
    double sum = 0.0;
    for (int l = 0; l <= L; l++) {
        size_t base = (size_t)l * (size_t)l;
        double band = 0.0;
        for (size_t i = base; i < base + 2 * (size_t)l + 1; i++) band += F[i] * scratch[i];
        sum += sqrt(4.0 * PI / (2.0 * l + 1.0)) * g[l] * band;
    }
    return sum;
}
