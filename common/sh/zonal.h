/* zonal.h: zonal harmonics of axially symmetric functions g(w . d) (METHOD.md section 4):
 * their coefficients g_l = 2 pi integral_{-1}^{1} g(x) Y_l^0(x) dx, their rotation to an axis
 * d, sqrt(4 pi/(2l+1)) g_l Y_l^m(d), and the Funk-Hecke convolution with SH expansions.
 * Index and basis conventions are those of sh.h; docs/sh.md has the formulas. */
#ifndef PRT_ZONAL_H
#define PRT_ZONAL_H

#include <stddef.h>

#include "prt_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The most Gauss-Legendre nodes prt_zonal_quadrature accepts (its cost grows as nodes^2). */
#define PRT_ZONAL_MAX_NODES 20000

/* Fills g[0 .. L] with the zonal coefficients of max(0, x)^s for a real shininess s >= 0
 * (s = 1 the clamped cosine of diffuse shading, s = 0 the hemisphere), by a recurrence that
 * neither overflows nor cancels: each g_l within (3 l + 8) ulps of the exact value while
 * |g_l| > 1e-290 (docs/sh.md). For integer s, g_l with l > s and l - s even is exactly 0.
 * Returns PRT_OK, or PRT_ERR_ARG (L < 0; s negative, NaN or infinite) with g untouched. */
prt_rc_t prt_zonal_power_cosine(int L, double s, double *g, prt_err_t *err);

/* Fills gl[0 .. L] with the zonal coefficients of g (0 outside [lo, hi], -1 <= lo < hi <= 1)
 * by Gauss-Legendre with `nodes` nodes on [lo, hi]: exact up to rounding for g a polynomial
 * of degree d there when 2 nodes - 1 >= d + L. g(x, ctx) is called once a node, x ascending.
 * Returns PRT_OK; PRT_ERR_ARG (L < 0, a bad interval, nodes 0 or above PRT_ZONAL_MAX_NODES);
 * PRT_ERR_NUMERIC (g returned NaN or infinity); PRT_ERR_NOMEM; gl is then unspecified. */
prt_rc_t prt_zonal_quadrature(int L, double (*g)(double x, void *ctx), void *ctx, double lo,
                              double hi, size_t nodes, double *gl, prt_err_t *err);

/* Fills coeffs[0 .. (L+1)^2 - 1] with the SH coefficients of g(w . d), d = dir (normalised;
 * the zero vector is +z): coeffs_lm = sqrt(4 pi/(2l+1)) g_l Y_l^m(d), from g[0 .. L].
 * 0 <= L <= PRT_SH_MAX_DEGREE (asserted). This function can't fail. */
void prt_zonal_rotate(int L, const double *g, const double dir[3], double *coeffs);

/* Funk-Hecke on coefficients: out_lm = sqrt(4 pi/(2l+1)) g_l F_lm for the (L+1)^2
 * coefficients F, i.e. the coefficients of d -> integral F(w) g(w . d) dw. out may equal F.
 * This function can't fail. */
void prt_zonal_convolve(int L, const double *F, const double *g, double *out);

/* Returns integral F(w) g(w . d) dw = sum_lm F_lm sqrt(4 pi/(2l+1)) g_l Y_l^m(d) for d = dir
 * (normalised; zero is +z), with F of (L+1)^2 coefficients and g[0 .. L]. scratch holds
 * (L+1)^2 doubles and is overwritten. 0 <= L <= PRT_SH_MAX_DEGREE (asserted).
 * This function can't fail. */
double prt_zonal_funk_hecke(int L, const double *F, const double *g, const double dir[3],
                            double *scratch);

#ifdef __cplusplus
}
#endif

#endif
