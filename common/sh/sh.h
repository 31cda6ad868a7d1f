/* sh.h: the real spherical-harmonic basis Y_l^m (METHOD.md section 2), orthonormal over the
 * sphere, by the fully normalised Legendre recursion: finite and accurate to a few ulps of
 * max |Y| up to PRT_SH_MAX_DEGREE. Flat index i = l*l + l + m (degree L has N = (L+1)^2), no
 * Condon-Shortley phase: i = 1, 2, 3 are sqrt(3/(4 pi)) (y, z, x). docs/sh.md has the
 * conventions and the recursion. */
#ifndef PRT_SH_H
#define PRT_SH_H

#include <stddef.h>

/* The largest degree the evaluator accepts. */
#define PRT_SH_MAX_DEGREE 2700

/* Number of coefficients of degree L: (L+1)^2. */
static inline size_t prt_sh_count(int L) { return (size_t)(L + 1) * (size_t)(L + 1); }

/* Flat index of (l, m), -l <= m <= l. */
static inline size_t prt_sh_index(int l, int m) { return (size_t)(l * l + l + m); }

/* Degree of flat index i (the l with l*l <= i < (l+1)^2). This function can't fail. */
int prt_sh_degree_of(size_t i);

/* Fills y[0 .. (L+1)^2 - 1] with Y_i(dir). dir need not be unit length: it is normalised;
 * the zero vector is taken as +z. 0 <= L <= PRT_SH_MAX_DEGREE (asserted: a caller's bug).
 * This function can't fail. */
void prt_sh_eval(int L, const double dir[3], double *y);

/* Batch form: row j of y (stride (L+1)^2) gets Y(dirs[3j .. 3j+2]) for j < n.
 * This function can't fail. */
void prt_sh_eval_batch(int L, size_t n, const double *dirs, double *y);

/* Recurrence coefficients a_lm, b_lm for every l, m <= L, computed once so that the hot
 * evaluation does no square roots. Read-only after creation: share it between threads. */
typedef struct prt_sh_table prt_sh_table_t;

/* Creates the table for degrees <= L (0 <= L <= PRT_SH_MAX_DEGREE); NULL when out of memory. */
prt_sh_table_t *prt_sh_table_new(int L);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_sh_table_destroy(prt_sh_table_t **self_p);

/* The largest degree the table serves. This function can't fail. */
int prt_sh_table_degree(const prt_sh_table_t *self);

/* As prt_sh_eval, for L <= prt_sh_table_degree(table) (asserted), with the table's
 * coefficients; gives bit-identical results to prt_sh_eval. This function can't fail. */
void prt_sh_eval_with(const prt_sh_table_t *table, int L, const double dir[3], double *y);

/* Batch form of prt_sh_eval_with: row j of y (stride (L+1)^2) gets Y(dirs[3j .. 3j+2]). */
void prt_sh_eval_batch_with(const prt_sh_table_t *table, int L, size_t n, const double *dirs,
                            double *y);

/* Fills y0[0 .. L] with the zonal functions Y_l^0 at cos t = x (-1 <= x <= 1), i.e.
 * sqrt((2l+1)/(4 pi)) P_l(x). This function can't fail. */
void prt_sh_eval_zonal(int L, double x, double *y0);

#endif
