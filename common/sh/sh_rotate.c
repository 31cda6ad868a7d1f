/* sh_rotate.c: real-SH rotation matrices by an exact product quadrature (see sh_rotate.h). */
#include "sh_rotate.h"

#include "sampling.h"
#include "sh.h"

#include <assert.h>
#include <cblas.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Points a chunk (Y at a chunk's points and at their turned directions, one DGEMM a band):
 * at most CHUNK, fewer at high degree so that the two Y blocks stay near WORK doubles. */
enum { CHUNK = 256, MIN_CHUNK = 16, WORK = 1 << 19 };

struct prt_sh_rotation {
    int degree;     /* L: bands 0 .. L */
    size_t *offset; /* L + 2 entries: band l's block starts at blocks + offset[l] */
    double *blocks; /* D^0 .. D^L, each (2l+1)^2 doubles row-major, one after another */
};

/* PRT_OK when r is finite and orthogonal to 1e-9 in every entry of R R^T - I. */
static prt_rc_t check_orthogonal(const double r[9], prt_err_t *err)
{
    if (!r) return prt_err_set(err, PRT_ERR_ARG, "no rotation matrix given");
    for (int i = 0; i < 9; i++)
        if (!isfinite(r[i]))
            return prt_err_set(err, PRT_ERR_ARG, "rotation matrix entry %d is not finite", i);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double s = r[3 * i] * r[3 * j] + r[3 * i + 1] * r[3 * j + 1] +
                       r[3 * i + 2] * r[3 * j + 2];
            if (fabs(s - (i == j)) > 1e-9)
                return prt_err_set(err, PRT_ERR_ARG,
                                   "rotation matrix is not orthogonal: (R R^T)[%d][%d] = %.17g",
                                   i, j, s);
        }
    return PRT_OK;
}

prt_sh_rotation_t *prt_sh_rotation_new(int L, const double r[9], prt_err_t *err)
{
    if (L < 0 || L > PRT_SH_ROTATE_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG, "SH rotation degree %d outside 0 .. %d", L,
                    PRT_SH_ROTATE_MAX_DEGREE);
        return NULL;
    }
    if (check_orthogonal(r, err) != PRT_OK) return NULL;
    const size_t N = prt_sh_count(L);
    prt_sh_rotation_t *self = calloc(1, sizeof *self);
    prt_samples_t s = {0};
    prt_sh_table_t *table = prt_sh_table_new(L);
    const size_t chunk = N * CHUNK <= WORK ? CHUNK : WORK / N < MIN_CHUNK ? MIN_CHUNK : WORK / N;
    double *ya = malloc(2 * chunk * N * sizeof *ya), *yb = ya ? ya + chunk * N : NULL;
    double *turned = malloc(3 * chunk * sizeof *turned);
    if (!self || !table || !ya || !turned) goto nomem;
    self->degree = L;
    self->offset = malloc(((size_t)L + 2) * sizeof *self->offset);
    if (!self->offset) goto nomem;
    self->offset[0] = 0;
    for (int l = 0; l <= L; l++)
        self->offset[l + 1] = self->offset[l] + (size_t)(2 * l + 1) * (size_t)(2 * l + 1);
    self->blocks = calloc(self->offset[L + 1], sizeof *self->blocks);
    if (!self->blocks) goto nomem;

    /* Exact for total degree < min(2 rings, azimuths) = 2L + 1 >= deg(Y_lm Y_lm'(R^T .)). */
    if (prt_samples_gauss_product((size_t)L + 1, 2 * (size_t)L + 1, &s, err) != PRT_OK) goto fail;
    for (size_t j0 = 0; j0 < s.count; j0 += chunk) {
        const size_t c = s.count - j0 < chunk ? s.count - j0 : chunk;
        for (size_t j = 0; j < c; j++) {
            const double *w = s.dirs + 3 * (j0 + j);
            for (int i = 0; i < 3; i++) /* R^T w */
                turned[3 * j + i] = r[i] * w[0] + r[3 + i] * w[1] + r[6 + i] * w[2];
        }
        prt_sh_eval_batch_with(table, L, c, s.dirs + 3 * j0, ya);
        prt_sh_eval_batch_with(table, L, c, turned, yb);
        for (size_t j = 0; j < c; j++) {
            const double wj = s.weights[j0 + j];
            double *row = ya + j * N;
            for (size_t i = 0; i < N; i++) row[i] *= wj;
        }
        for (int l = 0; l <= L; l++) { /* D^l += (W Y_l(w))^T Y_l(R^T w) */
            const int n = 2 * l + 1;
            const size_t first = (size_t)l * (size_t)l;
            cblas_dgemm(CblasRowMajor, CblasTrans, CblasNoTrans, n, n, (int)c, 1.0, ya + first,
                        (int)N, yb + first, (int)N, 1.0, self->blocks + self->offset[l], n);
        }
    }
    prt_samples_free(&s);
    prt_sh_table_destroy(&table);
    free(ya);
    free(turned);
    return self;
nomem:
    prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the SH rotation of degree %d", L);
fail:
    prt_samples_free(&s);
    prt_sh_table_destroy(&table);
    free(ya);
    free(turned);
    prt_sh_rotation_destroy(&self);
    return NULL;
}

void prt_sh_rotation_destroy(prt_sh_rotation_t **self_p)
{
    if (!self_p || !*self_p) return;
    free((*self_p)->offset);
    free((*self_p)->blocks);
    free(*self_p);
    *self_p = NULL;
}

int prt_sh_rotation_degree(const prt_sh_rotation_t *self) { return self->degree; }

const double *prt_sh_rotation_band(const prt_sh_rotation_t *self, int l)
{
    assert(self && l >= 0 && l <= self->degree);
    return self->blocks + self->offset[l];
}

void prt_sh_rotation_apply(const prt_sh_rotation_t *self, int L, const double *in,
                           double *out)
{
    assert(self && in && out && L >= 0 && L <= self->degree);
    double band[2 * PRT_SH_ROTATE_MAX_DEGREE + 1];
    for (int l = 0; l <= L; l++) {
        const int n = 2 * l + 1;
        const size_t first = (size_t)l * (size_t)l;
        const double *d = self->blocks + self->offset[l];
        memcpy(band, in + first, (size_t)n * sizeof *band); /* in may be out */
        for (int m = 0; m < n; m++) {
            double sum = 0;
            for (int k = 0; k < n; k++) sum += d[m * n + k] * band[k];
            out[first + m] = sum;
        }
    }
}
