/* sh_rotate.h: rotation of SH coefficients band by band, e'_lm = sum_m' D^l_{m m'}(R) e_lm':
 * the coefficients of the turned function E(R^T w), for an orthogonal 3 x 3 matrix R
 * (row-major, world = R * local). D^l_{m m'} = integral Y_lm(w) Y_lm'(R^T w) dw is computed
 * by a quadrature exact for it, in O(L^5). docs/sh.md has its properties, closed forms, cost
 * and accuracy. A rotation object is read-only after creation: share it without locks. */
#ifndef PRT_SH_ROTATE_H
#define PRT_SH_ROTATE_H

#include "prt_error.h"

#include <stddef.h>

/* The largest degree prt_sh_rotation_new accepts: the cost grows as L^5, and above it turning
 * the directions of a quadrature is the cheaper way (docs/envmap.md has the figures). */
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
