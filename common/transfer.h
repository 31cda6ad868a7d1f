/* transfer.h: transfer matrices M_v from occlusion bits (METHOD.md section 6), for a block of
 * vertices at once, by one SGEMM against a fixed per-direction product matrix or by the
 * Gaunt (triple-product) coefficients; and the product M e used in shading.
 *
 * For vertex v with occlusion o_v over the global direction set (x_s, w_s), s < S:
 *     M_jk = sum_s w_s o_v(x_s) Y_j(x_s) Y_k(x_s),   0 <= j <= k < N = (L+1)^2,
 * symmetric, stored as its packed upper triangle row-major (for j = 0 .. N-1, for
 * k = j .. N-1; M_jk at j N - j (j - 1) / 2 + (k - j)), N (N + 1) / 2 floats a vertex, the
 * order of gaunt.h.
 *
 * SGEMM route (the default): P[s][jk] = w_s Y_j(x_s) Y_k(x_s) is computed once per direction
 * set and degree (in double, rounded to float); for a block of vertices with 0/1 matrix O
 * (rows = vertices, columns = directions) all their matrices are T = O P, one cblas_sgemm a
 * block of PRT_TRANSFER_BLOCK vertices.
 *
 * Gaunt route: c_i = sum_s w_s o(x_s) Y_i(x_s) for i < (K+1)^2 (one SGEMM of O with the
 * S x (K+1)^2 matrix of w_s Y_i(x_s)), then M_jk = sum_i c_i G(i,j,k). Because
 * Y_j Y_k = sum_{i < (2L+1)^2} G(i,j,k) Y_i exactly (a product of two harmonics of degree
 * <= L has degree <= 2L), the projection degree K = 2L (the default) gives the same M as the
 * SGEMM route up to float rounding, for any bits and any direction set; K < 2L truncates o
 * (K = L is the classic "o with as many coefficients as the light" form).
 *
 * Determinism: a vertex's matrix is the same bytes whatever V, whatever block or offset it
 * is computed in and however many threads call these functions at once. Two things in
 * OpenBLAS (0.3.21 here) would break that, both seen in tests: its multi-threaded SGEMM splits
 * the work by its thread count and sums in an order that depends on it (1 and 2 threads
 * differ in the last bits), and it has separate small-matrix kernels, chosen by the shape,
 * that sum in another order (a 1-row product differs from the same row in a 512-row one).
 * So every SGEMM call has one fixed shape, PRT_TRANSFER_BLOCK rows (a short block is padded
 * with zero rows, and costs as much as a full one: give whole blocks where you can), and BLAS
 * runs on the calling thread only: prt_transfer_from_bits and prt_transfer_from_bits_gaunt
 * set OpenBLAS to one thread, process-wide (openblas_set_num_threads(1), looked up at run
 * time; nothing is done under another BLAS). A caller that wants several cores calls them
 * from several threads on separate vertex ranges. tests/test_transfer.c checks the bytes.
 * Bit-identity holds for one build of the BLAS on one kind of CPU: OpenBLAS picks its kernels
 * (and their blocking of the sums) by CPU model, so a machine of another model may differ in
 * the last bits.
 *
 * A context is read-only after creation and may be shared by threads without locks. */
#ifndef PRT_TRANSFER_H
#define PRT_TRANSFER_H

#include "gaunt.h"
#include "prt_error.h"

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The largest degree L accepted: N = 289 coefficients, 41,905 packed values a vertex, and a
 * Gaunt route of the default degree 2L = PRT_GAUNT_MAX_DEGREE. */
#define PRT_TRANSFER_MAX_DEGREE 16

/* Vertices per SGEMM call (the 0/1 block of float is PRT_TRANSFER_BLOCK x S). */
#define PRT_TRANSFER_BLOCK 512

/* The largest matrix P (or S x (K+1)^2 matrix of the Gaunt route) accepted, in bytes. */
#define PRT_TRANSFER_MAX_BYTES ((size_t)1 << 31)

typedef struct prt_transfer prt_transfer_t;

/* Builds the context for the direction set (dirs: 3 * S unit vectors, weights: S quadrature
 * weights, as prt_samples_t holds them; both copied) and degree L: the S x N(N+1)/2 float
 * matrix P. Cost O(S N^2): 1000 directions at L = 7 take a few milliseconds (8.3 MB).
 * Returns the context, or NULL with err set: PRT_ERR_ARG for S = 0 or above 2^31, NULL
 * dirs or weights, L outside 0 .. PRT_TRANSFER_MAX_DEGREE, or P over
 * PRT_TRANSFER_MAX_BYTES; PRT_ERR_NUMERIC for a direction or weight that is not finite
 * (the message names it); PRT_ERR_NOMEM. */
prt_transfer_t *prt_transfer_new(const double *dirs, const double *weights, size_t S, int L,
                                 prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_transfer_destroy(prt_transfer_t **self_p);

/* The degree L, the number of coefficients N = (L+1)^2, the packed size N (N + 1) / 2 (floats
 * a vertex in the output), and the number of directions S. These functions can't fail. */
int prt_transfer_degree(const prt_transfer_t *self);
size_t prt_transfer_size(const prt_transfer_t *self);
size_t prt_transfer_packed_count(const prt_transfer_t *self);
size_t prt_transfer_directions(const prt_transfer_t *self);

/* The transfer matrices of V vertices by the SGEMM route. Row r of bits (words_per_vertex
 * uint64 words, the layout of occlusion.h: direction s is bit s % 64 of word s / 64; bits
 * past S are ignored) gives row r of out (prt_transfer_packed_count floats, rows
 * contiguous). Works in blocks of PRT_TRANSFER_BLOCK vertices, one SGEMM each (scratch:
 * PRT_TRANSFER_BLOCK * S floats, and PRT_TRANSFER_BLOCK * packed floats when V is not a
 * multiple of the block). Sets OpenBLAS to one thread (see the top of this file). V = 0 is a
 * no-op.
 * Returns PRT_OK; PRT_ERR_ARG when bits or out is NULL with V > 0, or words_per_vertex <
 * ceil(S / 64) (the message gives both); PRT_ERR_NOMEM. On failure out is unspecified. */
prt_rc_t prt_transfer_from_bits(const prt_transfer_t *self, const uint64_t *bits,
                                size_t words_per_vertex, size_t V, float *out, prt_err_t *err);

/* The Gaunt route, prepared once per context and projection degree: read-only, shareable. */
typedef struct prt_transfer_gaunt prt_transfer_gaunt_t;

/* Prepares the Gaunt route for transfer's direction set and degree L, projecting o to degree
 * o_degree (K above; a negative value means the default 2L): the S x (K+1)^2 float matrix of
 * w_s Y_i(x_s) and, for each packed pair (j, k), its non-zero G(i,j,k), i < (K+1)^2, taken
 * from gaunt (a table of degree >= max(L, K), e.g. prt_gaunt_new(2 L)) and stored in float.
 * transfer and gaunt may be destroyed afterwards. Takes milliseconds at L = 7.
 * Returns the route, or NULL with err set: PRT_ERR_ARG when transfer or gaunt is NULL,
 * o_degree > 2L (higher components of o never reach M) or the table's degree is below
 * max(L, K) (the message gives the degrees), or the matrix would exceed
 * PRT_TRANSFER_MAX_BYTES; PRT_ERR_NOMEM. */
prt_transfer_gaunt_t *prt_transfer_gaunt_new(const prt_transfer_t *transfer,
                                             const prt_gaunt_t *gaunt, int o_degree,
                                             prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_transfer_gaunt_destroy(prt_transfer_gaunt_t **self_p);

/* The projection degree K of o. This function can't fail. */
int prt_transfer_gaunt_degree(const prt_transfer_gaunt_t *self);

/* The transfer matrices of V vertices by the Gaunt route: the same input and output layout,
 * block size and BLAS threading as prt_transfer_from_bits (the bits must cover the S
 * directions of the context the route was made from). With the default degree the result
 * equals prt_transfer_from_bits' to float rounding (the bunny at L = 7, 1000 directions:
 * at most 4e-6 absolute, 1e-6 relative in the Frobenius norm; |M_jk| <= 1);
 * each M_jk is a float sum over i ascending, the same bytes in any block or lane.
 * Returns PRT_OK; PRT_ERR_ARG when bits or out is NULL with V > 0, or words_per_vertex is
 * too small; PRT_ERR_NOMEM. On failure out is unspecified. */
prt_rc_t prt_transfer_from_bits_gaunt(const prt_transfer_gaunt_t *self, const uint64_t *bits,
                                      size_t words_per_vertex, size_t V, float *out,
                                      prt_err_t *err);

/* The coefficients of the incoming light, out = M e: out_j = sum_k M_jk e_k for j < N =
 * (L+1)^2, with M given by its packed upper triangle (N (N + 1) / 2 floats) and e N floats;
 * sums in double, rounded once. out must not overlap e. 0 <= L <= PRT_TRANSFER_MAX_DEGREE
 * (asserted). This function can't fail. */
void prt_transfer_apply(const float *M_packed, int L, const float *e, float *out);

#ifdef __cplusplus
}
#endif

#endif
