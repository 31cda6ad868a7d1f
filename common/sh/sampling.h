/* sampling.h: sampling patterns on the sphere with quadrature weights (METHOD.md section 3),
 * Gauss-Legendre rules, and hemisphere subsets of a pattern. Every pattern's weights are
 * positive and sum to 4 pi; grids list their points ring by ring from +z towards -z, each ring
 * by azimuth ascending from p = 0 (Monte Carlo cell by cell in that order). docs/sh.md has
 * each pattern's points and weights. */
#ifndef PRT_SAMPLING_H
#define PRT_SAMPLING_H

#include "prt_error.h"

#include <stddef.h>
#include <stdint.h>

/* The sampling patterns, created by name with prt_pattern_parse. */
typedef enum prt_pattern {
    PRT_PATTERN_ELON = 0,     /* "elon": equal-area longitude grid, n^2 points, n = floor(sqrt(M)) */
    PRT_PATTERN_ELAT = 1,     /* "elat": equi-latitude grid, n rings of floor(n sin t)+1 points */
    PRT_PATTERN_UNI = 2,      /* "uni": uniform (t, p) grid, n^2 points */
    PRT_PATTERN_ZP = 3,       /* "zp": Gauss-Legendre zero-point grid, n = floor(sqrt(M/2)) rings of 2n */
    PRT_PATTERN_MC = 4,       /* "mc": one seeded random point in each E-Lon cell, n^2 points */
    PRT_PATTERN_FIBONACCI = 5 /* "fibonacci": golden-angle spiral, exactly M points */
} prt_pattern_t;

/* A pattern: `count` directions with their weights. Owned by the caller; release with
 * prt_samples_free. A zeroed struct ({0}) is a valid empty set. */
typedef struct prt_samples {
    size_t count;     /* number of directions */
    double *dirs;     /* 3 * count doubles: unit vectors x, y, z */
    double *weights;  /* count doubles: quadrature weights, summing to 4 pi */
} prt_samples_t;

/* Sets *out to the pattern called `name` ("elon", "elat", "uni", "zp", "mc", "fibonacci").
 * Returns PRT_OK, or PRT_ERR_ARG with a message listing the valid names when the name is
 * unknown (or NULL); *out is then unchanged. */
prt_rc_t prt_pattern_parse(const char *name, prt_pattern_t *out, prt_err_t *err);

/* Returns the pattern's name as prt_pattern_parse accepts it, or "unknown" for a value
 * outside the enum. This function can't fail. */
const char *prt_pattern_name(prt_pattern_t p);

/* Creates pattern p with about target_M points into *out (overwritten; free a previous set
 * first): n^2 (elon, uni, mc; n = floor(sqrt(M))), n rings of floor(n sin t_k) + 1 (elat),
 * 2 n^2 (zp; n = floor(sqrt(M/2))), exactly M (fibonacci); docs/sh.md has the points and
 * weights. seed is used by mc only (the same points on every machine). Returns PRT_OK;
 * PRT_ERR_ARG (n < 1, or over 2^31 points); PRT_ERR_NOMEM; *out is zeroed on failure. */
prt_rc_t prt_samples_make(prt_pattern_t p, size_t target_M, uint64_t seed, prt_samples_t *out,
                          prt_err_t *err);

/* Frees the arrays of *s and zeroes it; safe on a zeroed struct, on NULL and twice.
 * This function can't fail. */
void prt_samples_free(prt_samples_t *s);

/* Fills x[0..n-1] with the Gauss-Legendre nodes on [-1, 1] (the zeros of P_n, ascending) and
 * w[0..n-1] with their weights, n >= 1, to machine precision and exactly symmetric (an odd
 * rule's middle node is 0): exact for polynomials of degree <= 2n-1. Cost O(n^2). Returns
 * PRT_OK; PRT_ERR_ARG for n = 0; PRT_ERR_NUMERIC if Newton fails to converge or two nodes
 * coincide (not seen; checked up to n = 20,001). */
prt_rc_t prt_gauss_legendre(size_t n, double *x, double *w, prt_err_t *err);

/* Creates the product rule of `rings` Gauss-Legendre nodes in cos t (rings from +z) times
 * `azimuths` azimuths p = 2 pi l / azimuths, weight g_k 2 pi / azimuths: exact for every
 * spherical polynomial (every Y_i Y_j) of degree < min(2 rings, azimuths); Z-P with n rings
 * is (n, 2n). Returns PRT_OK; PRT_ERR_ARG (a count 0, or a product over 2^31); PRT_ERR_NOMEM;
 * PRT_ERR_NUMERIC as prt_gauss_legendre. On failure *out is a zeroed set. */
prt_rc_t prt_samples_gauss_product(size_t rings, size_t azimuths, prt_samples_t *out,
                                   prt_err_t *err);

/* Writes to indices (capacity s->count) the indices j, ascending, of the directions with
 * dot(dir_j, normal) > 0, and returns how many there are. `normal` need not be unit.
 * This function can't fail. */
size_t prt_samples_hemisphere(const prt_samples_t *s, const double normal[3], size_t *indices);

#endif
