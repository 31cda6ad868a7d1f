/* project.h: projection of spherical functions onto the SH basis (quadrature and least
 * squares, METHOD.md section 3), reconstruction, the relative-error test and the diagonal
 * dominance of a sampling pattern. Results do not depend on the thread count or the machine:
 * partial sums over a fixed split of the directions are added in a fixed order. */
#ifndef PRT_PROJECT_H
#define PRT_PROJECT_H

#include "prt_error.h"
#include "sampling.h"
#include "sh.h"

#include <stddef.h>
#include <stdint.h>

/* A real function on the sphere: returns f(dir) for a unit vector dir; ctx is the caller's. */
typedef double (*prt_sphfun_t)(const double dir[3], void *ctx);

/* Quadrature projection: coeffs[i] = sum_j w_j values[j] Y_i(x_j), i < (L+1)^2, values[j] =
 * f(x_j) at the s->count directions of s; streams over them in O((L+1)^2) memory, the rings
 * of a grid sharing one Legendre evaluation (docs/sh.md). Returns PRT_OK; PRT_ERR_ARG (L
 * outside 0 .. PRT_SH_MAX_DEGREE, s empty); PRT_ERR_NUMERIC (a value NaN or infinite);
 * PRT_ERR_NOMEM. On failure coeffs is unspecified. */
prt_rc_t prt_project_quad(int L, const prt_samples_t *s, const double *values, double *coeffs,
                          prt_err_t *err);

/* Least-squares projection: coeffs ((L+1)^2 doubles) minimising ||Y a - f||, Y[j][i] =
 * Y_i(x_j), by QR (LAPACKE_dgels); the weights of s are unused. Returns PRT_OK; PRT_ERR_ARG (L
 * out of range, s->count < (L+1)^2: "M too small for degree", an M x N matrix over 2 GiB);
 * PRT_ERR_NUMERIC (a value not finite, or Y rank deficient: a diagonal element of R below
 * 1e-10 times the largest); PRT_ERR_NOMEM; PRT_ERR_INTERNAL (LAPACK refused an argument). On
 * failure coeffs is unspecified. */
prt_rc_t prt_project_lsq(int L, const prt_samples_t *s, const double *values, double *coeffs,
                         prt_err_t *err);

/* Returns f*(dir) = sum_{i < (L+1)^2} coeffs[i] Y_i(dir), using scratch ((L+1)^2 doubles)
 * for the basis values. 0 <= L <= PRT_SH_MAX_DEGREE (asserted). This function can't fail. */
double prt_sh_reconstruct(int L, const double *coeffs, const double dir[3], double *scratch);

/* As prt_sh_reconstruct with a table (L <= prt_sh_table_degree(table), asserted), for loops
 * over many directions. This function can't fail. */
double prt_sh_reconstruct_with(const prt_sh_table_t *table, int L, const double *coeffs,
                               const double dir[3], double *scratch);

/* A flag of prt_sphfun_eval_many / prt_errtest_new_ex: f may run on several threads at once. */
#define PRT_SPHFUN_REENTRANT 1u

/* Evaluates out[j] = f(dirs + 3j, ctx) for j < n; with PRT_SPHFUN_REENTRANT in flags on up
 * to two threads (the values do not depend on the split), else on the calling thread in
 * order. Returns PRT_OK, or PRT_ERR_NUMERIC when f returns NaN or infinity (the message gives
 * the first such index and direction). */
prt_rc_t prt_sphfun_eval_many(prt_sphfun_t f, void *ctx, unsigned flags, size_t n,
                              const double *dirs, double *out, prt_err_t *err);

/* The relative-error test of METHOD.md: `count` seeded uniformly random test directions
 * (never a pattern's own points), f evaluated there once. Read-only after creation. */
typedef struct prt_errtest prt_errtest_t;

/* Draws `count` directions with prt_rng_sphere from `seed` (the same directions on every
 * machine), evaluates f(dir, ctx) at each, in order, from the calling thread only, and keeps
 * the values and their norm. The usual call is count = 100000 with a fixed seed.
 * Returns the object, or NULL with err set: PRT_ERR_ARG for count = 0 or more than 2^31;
 * PRT_ERR_NUMERIC when f returns NaN or infinity (the message gives the direction);
 * PRT_ERR_NOMEM. */
prt_errtest_t *prt_errtest_new(size_t count, uint64_t seed, prt_sphfun_t f, void *ctx,
                               prt_err_t *err);

/* As prt_errtest_new; with PRT_SPHFUN_REENTRANT in flags f is evaluated on up to two threads
 * (same values, same object). */
prt_errtest_t *prt_errtest_new_ex(size_t count, uint64_t seed, prt_sphfun_t f, void *ctx,
                                  unsigned flags, prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_errtest_destroy(prt_errtest_t **self_p);

/* The number of test directions. This function can't fail. */
size_t prt_errtest_count(const prt_errtest_t *self);

/* The test directions (3 * count doubles) and f's values there (count doubles), owned by the
 * object. These functions can't fail. */
const double *prt_errtest_dirs(const prt_errtest_t *self);
const double *prt_errtest_values(const prt_errtest_t *self);

/* The RMS of f over the test directions, sqrt(sum f^2 / count), an estimate of
 * ||f|| / sqrt(4 pi). This function can't fail. */
double prt_errtest_norm(const prt_errtest_t *self);

/* For k < nsets: relerr[k] = ||f - f*_k|| / ||f|| over the test directions, where f*_k is
 * the reconstruction of coeffs[k] ((degrees[k]+1)^2 doubles) at degree degrees[k]. One pass
 * over the directions: Y is evaluated once at the largest degree and reused by every set.
 * Returns PRT_OK (nsets = 0 is a no-op); PRT_ERR_ARG when a degree is outside
 * 0 .. PRT_SH_MAX_DEGREE; PRT_ERR_NUMERIC when f is zero at every test direction (no
 * relative error exists); PRT_ERR_NOMEM. On failure relerr is unspecified. */
prt_rc_t prt_errtest_relerr(const prt_errtest_t *self, size_t nsets, const int *degrees,
                            const double *const *coeffs, double *relerr, prt_err_t *err);

/* Diagonal dominance of pattern s at degree L: D = Y^T W Y (N x N, N = (L+1)^2, by DSYRK
 * over streamed row blocks), d(j) = sum_i |D(i,j)| / |D(j,j)| - 1, *dmax = max_j d(j).
 * 0 means quadrature and least squares agree exactly; a basis function that vanishes at
 * every point gives +infinity. Needs N^2 doubles (at most 2 GiB: L <= 127).
 * Returns PRT_OK; PRT_ERR_ARG when L is out of range, s is empty, a weight is negative or
 * D would exceed 2 GiB; PRT_ERR_NOMEM. */
prt_rc_t prt_dominance(int L, const prt_samples_t *s, double *dmax, prt_err_t *err);

#endif
