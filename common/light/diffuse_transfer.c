/* diffuse_transfer.c: t_v = M_v (d . Y(n_v)) (see diffuse_transfer.h). */
#include "diffuse_transfer.h"

#include "parallel.h"
#include "sh.h"
#include "shade.h"
#include "transfer.h"

#include <math.h>
#include <stdlib.h>

#define NMAX ((PRT_MAX_DEGREE + 1) * (PRT_MAX_DEGREE + 1))

struct prt_diffuse_transfer {
    int L;                  /* degree */
    size_t N;               /* (L+1)^2 */
    prt_transfer_t *gaunt;  /* M_v from c_v */
    prt_sh_table_t *table;  /* recurrence table of degree L */
    double diffuse_j[NMAX]; /* shade.h's diffuse factor of each coefficient's degree */
};

prt_diffuse_transfer_t *prt_diffuse_transfer_new(int L, prt_err_t *err)
{
    prt_diffuse_transfer_t *self = NULL;
    prt_shade_ctx_t *shade = NULL;
    if (L < 0 || L > PRT_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG, "diffuse transfer: degree %d outside 0 .. %d", L,
                    PRT_MAX_DEGREE);
        goto fail;
    }
    if (!(self = calloc(1, sizeof *self)) || !(self->table = prt_sh_table_new(L))) {
        prt_err_set(err, PRT_ERR_NOMEM, "diffuse transfer: out of memory at degree %d", L);
        goto fail;
    }
    self->L = L;
    self->N = prt_sh_count(L);
    if (!(self->gaunt = prt_transfer_new(L, err)) || !(shade = prt_shade_ctx_new(L, 1.0, err)))
        goto fail;
    const double *d = prt_shade_ctx_diffuse_factors(shade);
    for (int l = 0; l <= L; l++)
        for (int m = -l; m <= l; m++) self->diffuse_j[prt_sh_index(l, m)] = d[l];
    prt_shade_ctx_destroy(&shade);
    return self;
fail:
    prt_shade_ctx_destroy(&shade);
    prt_diffuse_transfer_destroy(&self);
    return NULL;
}

void prt_diffuse_transfer_destroy(prt_diffuse_transfer_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_transfer_destroy(&(*self_p)->gaunt);
    prt_sh_table_destroy(&(*self_p)->table);
    free(*self_p);
    *self_p = NULL;
}

int prt_diffuse_transfer_degree(const prt_diffuse_transfer_t *self) { return self->L; }

/* One call's arrays and each slot's scratch. */
typedef struct vertex_job {
    const prt_diffuse_transfer_t *self; /* tables */
    const float *coeffs;                /* c_v rows */
    size_t stride;                      /* floats a row of coeffs */
    const float *normals;               /* 3 a vertex */
    float *out;                         /* N a vertex */
    float *scratch;                     /* N (N + 1) / 2 floats a slot: one packed M_v */
} vertex_job_t;

/* The unit normal of prt_shade_point: n / |n|, or +z when that is zero or not finite. */
static void unit_normal(const float *nv, double n[3])
{
    n[0] = nv[0], n[1] = nv[1], n[2] = nv[2];
    double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (len >= 0.0) n[0] /= len, n[1] /= len, n[2] /= len;
    if (!(len >= 0.0) || !(n[0] == n[0] && n[1] == n[1] && n[2] == n[2]))
        n[0] = 0, n[1] = 0, n[2] = 1;
}

static void vertex_range(void *arg, size_t v0, size_t v1, int slot)
{
    const vertex_job_t *job = arg;
    const prt_diffuse_transfer_t *self = job->self;
    size_t N = self->N;
    float *M = job->scratch + (size_t)slot * (N * (N + 1) / 2);
    double n[3], y[NMAX], w[NMAX];
    for (size_t v = v0; v < v1; v++) {
        /* Can't fail: the arguments were checked by the caller. */
        prt_transfer_from_coeffs(self->gaunt, job->coeffs + v * job->stride, job->stride, 1, M,
                                 NULL);
        unit_normal(job->normals + 3 * v, n);
        prt_sh_eval_with(self->table, self->L, n, y);
        for (size_t k = 0; k < N; k++) w[k] = self->diffuse_j[k] * y[k];
        float *t = job->out + v * N;
        for (size_t j = 0; j < N; j++) {
            double s = 0.0;
            /* M_jk for k < j is M_kj, at row k of the packed upper triangle. */
            for (size_t k = 0; k < j; k++) s += (double)M[k * N - k * (k - 1) / 2 + (j - k)] * w[k];
            const float *row = M + j * N - j * (j - 1) / 2 - j;
            for (size_t k = j; k < N; k++) s += (double)row[k] * w[k];
            t[j] = (float)s;
        }
    }
}

prt_rc_t prt_diffuse_transfer_vertices(const prt_diffuse_transfer_t *self, const float *coeffs,
                                       size_t stride, const float *normals, size_t V,
                                       int threads, float *out, prt_err_t *err)
{
    if (!self) return prt_err_set(err, PRT_ERR_ARG, "diffuse transfer: NULL context");
    if (V == 0) return PRT_OK;
    size_t NK = prt_sh_count(2 * self->L), N = self->N;
    if (!coeffs || !normals || !out)
        return prt_err_set(err, PRT_ERR_ARG, "diffuse transfer: NULL array for %zu vertices", V);
    if (stride < NK)
        return prt_err_set(err, PRT_ERR_ARG, "diffuse transfer: stride %zu below the %zu "
                           "coefficients of degree %d", stride, NK, 2 * self->L);
    if (threads < 0)
        return prt_err_set(err, PRT_ERR_ARG, "diffuse transfer: thread count %d is negative",
                           threads);
    int T = prt_parallel_slots(threads, V);
    float *scratch = malloc((size_t)T * (N * (N + 1) / 2) * sizeof *scratch);
    if (!scratch)
        return prt_err_set(err, PRT_ERR_NOMEM, "diffuse transfer: out of memory for %d slots", T);
    vertex_job_t job = {self, coeffs, stride, normals, out, scratch};
    prt_parallel_for(T, V, vertex_range, &job);
    free(scratch);
    return PRT_OK;
}
