/* sh_rotate.h: rotation of SH coefficients, band by band, by real-SH rotation matrices
 * computed numerically (and exactly, up to rounding) from the basis of sh.h.
 *
 * For an orthogonal 3 x 3 matrix R (row-major, world = R * local) and a function E with SH
 * coefficients e (METHOD.md section 2: flat index i = l*l + l + m, no Condon-Shortley
 * phase), the turned function E'(w) = E(R^T w) has, band by band, the coefficients
 *
 *     e'_lm = sum_{m'} D^l_{m m'}(R) e_lm',   D^l_{m m'} = integral Y_lm(w) Y_lm'(R^T w) dw,
 *
 * and bands do not mix (each band is invariant under rotations). Equivalently
 * Y_lm(R v) = sum_m' D^l_{m m'} Y_lm'(v) at every v, so D also carries a quadrature over
 * turned directions R v_j back to the unturned ones. D^l is orthogonal, D(I) = I and
 * D(R1 R2) = D(R1) D(R2). About z (R = Rz(a), +x towards +y) the closed form is
 * D_{m m} = D_{-m -m} = cos(m a), D_{-m m} = sin(m a), D_{m -m} = -sin(m a) for m > 0
 * (Y_l^m ~ cos(m p), Y_l^-m ~ sin(m p)); degree 1 is R itself in the order (y, z, x).
 *
 * D^l is computed by a quadrature exact for the products Y_lm(w) Y_lm'(R^T w) (spherical
 * polynomials of degree <= 2L): the Gauss-Legendre product rule with L + 1 rings and 2L + 1
 * azimuths (prt_samples_gauss_product), (L+1)(2L+1) points; Y is evaluated at each point w
 * and at R^T w, and each band's block accumulated by one DGEMM a chunk of points. Cost
 * O(L^5): 2 (L+1)(2L+1) sum_l (2l+1)^2 ~ (16/3) L^5 flops, ~25 GFLOP/s on 2 cores. Measured
 * (Release, 2-core machine, bench-envmap): 0.03 ms at L = 7, 8-11 ms at L = 30,
 * 0.24-0.34 s at L = 64, 7-8 s at L = 128. Memory: the blocks, sum (2l+1)^2 ~ (4/3) L^3
 * doubles, plus 2 x 256 x (L+1)^2 doubles of work (fewer points a chunk above L = 31,
 * about 2^19 doubles). Entries are accurate to a few 1e-15 (the tests see D D^T = I to
 * 2e-14 at L = 40 and D(I) = I to 7e-15 at L = 30).
 *
 * A rotation object is read-only after creation: share it between threads without locks. */
#ifndef PRT_SH_ROTATE_H
#define PRT_SH_ROTATE_H

#include "prt_error.h"

#include <stddef.h>

/* The largest degree prt_sh_rotation_new accepts: the cost grows as L^5 (7-8 s at L = 128;
 * above that, turning the directions of a quadrature is the cheaper way). */
#define PRT_SH_ROTATE_MAX_DEGREE 128

typedef struct prt_sh_rotation prt_sh_rotation_t;

/* Creates the rotation matrices D^0 .. D^L of the orthogonal matrix r (row-major; a
 * reflection, det -1, is accepted too: the formula holds for any orthogonal matrix).
 * Returns the object, or NULL with err set: PRT_ERR_ARG when L is outside
 * 0 .. PRT_SH_ROTATE_MAX_DEGREE, r is NULL, has a non-finite entry or is not orthogonal
 * (|R R^T - I| > 1e-9 in some entry); PRT_ERR_NOMEM; PRT_ERR_NUMERIC when the Gauss-Legendre
 * rule fails (prt_gauss_legendre; not seen). */
prt_sh_rotation_t *prt_sh_rotation_new(int L, const double r[9], prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_sh_rotation_destroy(prt_sh_rotation_t **self_p);

/* The largest degree the object serves. This function can't fail. */
int prt_sh_rotation_degree(const prt_sh_rotation_t *self);

/* The block D^l (0 <= l <= degree, asserted), (2l+1) x (2l+1) doubles, row-major, row
 * m + l and column m' + l holding D^l_{m m'}; owned by the object. This function can't
 * fail. */
const double *prt_sh_rotation_band(const prt_sh_rotation_t *self, int l);

/* out = D in for the (L+1)^2 coefficients of degree L <= prt_sh_rotation_degree(self)
 * (asserted): the coefficients of the turned function E(R^T w). in and out may be the same
 * array (not otherwise overlapping). This function can't fail. */
void prt_sh_rotation_apply(const prt_sh_rotation_t *self, int L, const double *in,
                           double *out);

#endif
