/* gaunt.h: the real Gaunt (triple-product) coefficients G(i,j,k) = integral Y_i Y_j Y_k dw
 * in sh.h's basis, and the transfer matrices M_jk = sum_i c_i G(i,j,k) of occlusion
 * coefficients c (METHOD.md section 6), symmetric in j, k. G is computed once per degree,
 * exactly up to rounding (about 1e-14 absolute), and kept sparse. A table is read-only after
 * creation: share it between threads without locks. docs/sh.md has the method and storage. */
#ifndef PRT_GAUNT_H
#define PRT_GAUNT_H

#include <stddef.h>
#include <stdint.h>

#include "prt_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The largest degree prt_gaunt_new accepts. Size grows about as L^5: at this limit 2.9
 * million triples take 125 MB (about 190 MB while building; docs/sh.md has other sizes). */
#define PRT_GAUNT_MAX_DEGREE 32

/* The number of coefficients (PRT_GAUNT_MAX_DEGREE + 1)^2 at the largest degree. */
#define PRT_GAUNT_MAX_COUNT ((PRT_GAUNT_MAX_DEGREE + 1) * (PRT_GAUNT_MAX_DEGREE + 1))

/* Magnitudes below this are exact zeros and are not stored. */
#define PRT_GAUNT_ZERO 1e-14

typedef struct prt_gaunt prt_gaunt_t;

/* Computes the Gaunt coefficients for degrees <= L, 0 <= L <= PRT_GAUNT_MAX_DEGREE.
 * Returns the table, or NULL with err set: PRT_ERR_ARG when L is out of range,
 * PRT_ERR_NOMEM when out of memory. */
prt_gaunt_t *prt_gaunt_new(int L, prt_err_t *err);

/* The mixed table of a relight or Gaunt transfer route: for every pair j <= k < N = (L+1)^2
 * (degree <= L) all non-zero G(i,j,k) with i < NK = (K+1)^2, L <= K <= 2L,
 * K <= PRT_GAUNT_MAX_DEGREE, computed per pair by the same exact rule (Gauss-Legendre exact
 * for degree 2L + K). Valid queries: prt_gaunt_get with two indices < N and one < NK, and
 * every function below with c of NK coefficients. prt_gaunt_new(L) is the case K = L.
 * Returns the table, or NULL with err set: PRT_ERR_ARG (L or K out of range), PRT_ERR_NOMEM. */
prt_gaunt_t *prt_gaunt_new_pairs(int L, int K, prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_gaunt_destroy(prt_gaunt_t **self_p);

/* The degree L of the table. This function can't fail. */
int prt_gaunt_degree(const prt_gaunt_t *self);

/* The number of coefficients N = (L+1)^2. This function can't fail. */
size_t prt_gaunt_size(const prt_gaunt_t *self);

/* The degree K of the third index (L for prt_gaunt_new) and its count NK = (K+1)^2.
 * These functions can't fail. */
int prt_gaunt_third_degree(const prt_gaunt_t *self);
size_t prt_gaunt_third_size(const prt_gaunt_t *self);

/* The stored entries of packed pair p (< prt_gaunt_packed_count): sets *idx and *val to its
 * indices i (ascending, < NK) and values G(i,j,k), owned by the table; returns their count.
 * This function can't fail. */
size_t prt_gaunt_pair_entries(const prt_gaunt_t *self, size_t p, const uint16_t **idx,
                              const double **val);

/* The number of stored non-zero coefficients, each unordered triple {i, j, k} counted
 * once. This function can't fail. */
size_t prt_gaunt_count(const prt_gaunt_t *self);

/* Returns G(i, j, k) (any order of the indices; 0 for a zero coefficient); two indices < N,
 * all < NK (asserted). Binary search: O(log) time. This function can't fail. */
double prt_gaunt_get(const prt_gaunt_t *self, size_t i, size_t j, size_t k);

/* The length N (N + 1) / 2 of a packed transfer matrix. This function can't fail. */
size_t prt_gaunt_packed_count(const prt_gaunt_t *self);

/* Fills M_packed with M_jk = sum_i c_i G(i,j,k) for j <= k, packed upper triangle row-major
 * (for j = 0 .. N-1, for k = j .. N-1), from the NK coefficients c; M_jk is at
 * j N - j (j - 1) / 2 + (k - j). One pass over the stored entries.
 * This function can't fail. */
void prt_gaunt_transfer(const prt_gaunt_t *self, const double *c, double *M_packed);

/* As prt_gaunt_transfer in single precision (coefficients stored as float, sums in float);
 * agrees with the double form to about 1e-6 of the largest |M_jk|. This function can't fail. */
void prt_gaunt_transfer_f(const prt_gaunt_t *self, const float *c, float *M_packed);

/* The float transfer matrices of n vertices at once, for the bake: row v of c (NK floats,
 * rows contiguous) gives row v of M_packed (N (N + 1) / 2 floats, rows contiguous), equal to
 * prt_gaunt_transfer_f's result for that row (bit for bit where the compiler does not
 * contract multiply-adds, as in this project's ISO C build). Uses about 35 KB of stack.
 * This function can't fail. */
void prt_gaunt_transfer_batch_f(const prt_gaunt_t *self, size_t n, const float *c,
                                float *M_packed);

#ifdef __cplusplus
}
#endif

#endif
