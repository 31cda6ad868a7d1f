/* diffuse_transfer.h: the diffuse transfer vector of a vertex, t_v = M_v (d . Y(n_v)) with
 * d_j the diffuse factors of shade.h and M_v symmetric (transfer.h): t_v . e_c equals the
 * diffuse layer of prt_shade_point at the vertex (light M_v e_c, normal n_v), the clamped
 * cosine and the self-shadowing folded in. The vectors a shader dots with a map's SH
 * coefficients (docs/export.md). Fixed-order double sums, no BLAS. Read-only after creation:
 * share it between threads without locks. */
#ifndef PRT_DIFFUSE_TRANSFER_H
#define PRT_DIFFUSE_TRANSFER_H

#include "degree.h"
#include "prt_error.h"

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct prt_diffuse_transfer prt_diffuse_transfer_t;

/* The Gaunt table, diffuse factors and SH table of degree L (0 .. PRT_MAX_DEGREE). Returns
 * it, or NULL with err set (PRT_ERR_ARG, PRT_ERR_NOMEM). */
prt_diffuse_transfer_t *prt_diffuse_transfer_new(int L, prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_diffuse_transfer_destroy(prt_diffuse_transfer_t **self_p);

/* The degree L. This function can't fail. */
int prt_diffuse_transfer_degree(const prt_diffuse_transfer_t *self);

/* t_v of V vertices into out (V x N floats, N = (L+1)^2): c_v at coeffs + v * stride (stride
 * >= (2L+1)^2: a higher degree's row serves), n_v at normals + 3 v, normalised as
 * prt_shade_point does (zero or not finite: +z). M_v as prt_transfer_from_coeffs rounds it,
 * then t_vj = sum_k M_v,jk d_k Y_k(n_v), k ascending in double, rounded once. threads as
 * parallel.h (same bytes for any count). PRT_OK, PRT_ERR_ARG (NULL array with V > 0, stride
 * too small, threads < 0) or PRT_ERR_NOMEM. */
prt_rc_t prt_diffuse_transfer_vertices(const prt_diffuse_transfer_t *self, const float *coeffs,
                                       size_t stride, const float *normals, size_t V,
                                       int threads, float *out, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
