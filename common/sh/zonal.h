/* zonal.h: zonal harmonics of axially symmetric functions g(w . d), their rotation to an
 * axis d and the Funk-Hecke convolution with SH expansions (METHOD.md section 4).
 *
 * A function g(x) of x = w . d on [-1, 1] has the zonal coefficients
 *     g_l = 2 pi integral_{-1}^{1} g(x) Y_l^0(x) dx,   l = 0 .. L,
 * where Y_l^0(x) = sqrt((2l+1)/(4 pi)) P_l(x) (sh.h). Rotated to the axis d, g(w . d) has the
 * SH coefficients sqrt(4 pi/(2l+1)) g_l Y_l^m(d), and for F = sum F_lm Y_l^m
 *     integral F(w) g(w . d) dw = sum_lm F_lm sqrt(4 pi/(2l+1)) g_l Y_l^m(d).
 * Diffuse shading uses g(x) = max(0, x) about the normal, Phong shading max(0, x)^s about the
 * reflected direction. Index and basis conventions are those of sh.h. */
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
 * (s = 1 is the clamped cosine of diffuse shading, s = 0 the hemisphere indicator).
 *
 * Method: with I_l = integral_0^1 x^s P_l(x) dx, I_0 = 1/(s+1), I_1 = 1/(s+2) and
 * I_{l+2} = I_l (s - l)/(s + l + 3); g_l = 2 pi sqrt((2l+1)/(4 pi)) I_l. No factorials and no
 * sums of terms of opposite sign, so it neither overflows nor cancels for any L and any finite
 * s (L = 100, s = 1000 and L = 2700, s = 1e6 are fine). Accuracy: each g_l equals the exact
 * value for the given double s within a relative error of (3 l + 8) units of 2^-52 (the one
 * subtraction, s - l, is exact where it is small), as long as |g_l| > 1e-290; smaller values
 * (for s near l they fall to about 2^-l) lose relative precision to underflow but stay within
 * 1e-300 absolute. For integer s the coefficients with l > s and l - s even are exactly 0.
 *
 * Returns PRT_OK; PRT_ERR_ARG (with a message) when L < 0 or s is negative, NaN or infinite,
 * and then g is left untouched. */
prt_rc_t prt_zonal_power_cosine(int L, double s, double *g, prt_err_t *err);

/* Fills gl[0 .. L] with the zonal coefficients of g by Gauss-Legendre quadrature with `nodes`
 * nodes on [lo, hi], -1 <= lo < hi <= 1; g is taken as 0 outside [lo, hi]. Exact (up to
 * rounding) when g is a polynomial of degree d on [lo, hi] and 2 nodes - 1 >= d + L; for a
 * g that is merely smooth on [lo, hi] the error falls fast with nodes. g(x, ctx) is called
 * once per node, in increasing x.
 *
 * Returns PRT_OK; PRT_ERR_ARG when L < 0, the interval is not as above, or nodes is 0 or
 * above PRT_ZONAL_MAX_NODES; PRT_ERR_NUMERIC when g returned NaN or infinity; PRT_ERR_NOMEM
 * when out of memory. On failure gl is unspecified. */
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
