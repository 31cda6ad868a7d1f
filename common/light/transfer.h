/* transfer.h: what follows from a vertex's occlusion coefficients c_v (coeffs.h, K = 2L,
 * METHOD.md section 6): its transfer matrix M_v and the light of many vertices under one
 * environment, L_v = M_v e = A(e) c_v. N = (L+1)^2, NK = (2L+1)^2; a transfer matrix is its
 * packed upper triangle, N (N + 1) / 2 floats in docs/sh.md's order. Fixed-order sums, no BLAS:
 * the bytes do not depend on block, thread count or processor. Objects are read-only after
 * creation: share them between threads without locks. */
#ifndef PRT_TRANSFER_H
#define PRT_TRANSFER_H

#include "degree.h"
#include "prt_error.h"

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- M from c (the Gaunt route) ------------------------------------------------------- */

typedef struct prt_transfer prt_transfer_t;

/* The Gaunt coefficients G(i,j,k), j <= k < N, i < NK, of degree L (0 ..
 * PRT_MAX_DEGREE). Returns it, or NULL with err set (PRT_ERR_ARG, PRT_ERR_NOMEM). */
prt_transfer_t *prt_transfer_new(int L, prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_transfer_destroy(prt_transfer_t **self_p);

/* The degree L and the packed size N (N + 1) / 2. These functions can't fail. */
int prt_transfer_degree(const prt_transfer_t *self);
size_t prt_transfer_packed_count(const prt_transfer_t *self);

/* M_v = sum_i c_v,i G(i,j,k) for V vertices: row v of c at coeffs + v * stride (stride >= NK
 * floats: the prefix of a higher degree's row is used), row v of out packed floats (rows
 * contiguous); each M_jk a double sum over i ascending, rounded once.
 * Returns PRT_OK, or PRT_ERR_ARG (NULL array with V > 0, stride < NK). */
prt_rc_t prt_transfer_from_coeffs(const prt_transfer_t *self, const float *coeffs,
                                  size_t stride, size_t V, float *out, prt_err_t *err);

/* The numeric route (METHOD.md section 6), the reference the Gaunt route is tested against:
 * M_jk = sum_s w_s o(x_s) Y_j(x_s) Y_k(x_s) in double, for V rows of bits (occlusion.h's
 * layout, words_per_vertex words each), out V x N (N + 1) / 2 doubles. Slow: for tests.
 * Returns PRT_OK, PRT_ERR_ARG (NULL array, S = 0, L out of range, too few words) or
 * PRT_ERR_NOMEM. */
prt_rc_t prt_transfer_numeric(const double *dirs, const double *weights, size_t S, int L,
                              const uint64_t *bits, size_t words_per_vertex, size_t V,
                              double *out, prt_err_t *err);

/* out = M e: out_j = sum_k M_jk e_k, j < N, M packed, sums in double, rounded once; out
 * must not overlap e; 0 <= L <= PRT_MAX_DEGREE (asserted). Can't fail. */
void prt_transfer_apply(const float *M_packed, int L, const float *e, float *out);

/* ---- relight: L_v = A(e) c_v ---------------------------------------------------------- */

typedef struct prt_relight prt_relight_t;

/* A(e) of one environment at degree L: for each channel c, A_c[j][i] = sum_k G(i,j,k) e_c,k
 * (j < N, i < NK; a double sum over k ascending, stored as float), from env (3 * N doubles,
 * channel-major: env[c * N + k]). Row j is kept only for the i it can reach, degree
 * <= deg(j) + L (beyond, G is 0). Built once per map.
 * Returns it, or NULL with err set: PRT_ERR_ARG (L out of range, NULL env, a value not
 * finite), PRT_ERR_NOMEM. */
prt_relight_t *prt_relight_new(int L, const double *env, prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_relight_destroy(prt_relight_t **self_p);

/* The degree L. This function can't fail. */
int prt_relight_degree(const prt_relight_t *self);

/* The incoming light of V vertices: light[(v * 3 + c) * N + j] = sum_i A_c[j][i] c_v,i (the
 * layout of shade.h), with row v of c at coeffs + v * stride (stride >= NK floats), a float
 * sum over the kept i ascending for every output, no FMA. threads: 0 or 1 the calling thread,
 * else up to that many (at most 64) on contiguous vertex ranges (same bytes for any count).
 * Returns PRT_OK, or PRT_ERR_ARG (NULL array with V > 0, stride < NK, threads < 0). */
prt_rc_t prt_relight_vertices(const prt_relight_t *self, const float *coeffs, size_t stride,
                              size_t V, int threads, float *light, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
