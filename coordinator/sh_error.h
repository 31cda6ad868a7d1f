/* sh_error.h: the exact SH projection of an environment map and its relative error, as the
 * sh-error study computes them (its 'optimum' row for --function env:FILE), for the commands
 * that show the same numbers (figures). METHOD.md section 3. */
#ifndef PRT_SH_ERROR_H
#define PRT_SH_ERROR_H

#include "envmap.h"
#include "prt_error.h"

#include <stddef.h>

/* The coefficients c ((L+1)^2 doubles) of the map's channel (0 1 2: R G B; -1: luminance) at
 * degree L by a dense Gauss-Legendre product rule. Returns PRT_OK or the projection's code. */
prt_rc_t sh_error_env_coeffs(const prt_envmap_t *env, int L, int channel, double *c,
                             prt_err_t *err);

/* relerr[k]: the relative L2 error of the luminance's exact projection at degrees[k], at
 * sh-error's seeded test directions: the numbers its 'optimum' row prints. Returns PRT_OK,
 * or the projection's / the test's code (PRT_ERR_NUMERIC: a map all 0). */
prt_rc_t sh_error_env_relerr(const prt_envmap_t *env, size_t n, const int *degrees,
                             double *relerr, prt_err_t *err);

#endif
