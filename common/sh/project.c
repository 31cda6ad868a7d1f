/* project.c: SH projection, reconstruction, the relative-error test and pattern dominance
 * (see project.h). */
#include "project.h"

#include "parallel.h"

#include "rng.h"

#include <assert.h>
#include <cblas.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The directions of every pass are split into PARTS fixed ranges; each range sums on its own
 * and the ranges are added in order, so results do not depend on the thread count. */
#define PARTS 8
/* At most this many threads; one when the work (directions x coefficients) is small. */
#define MAX_THREADS 2
#define THREAD_WORK_MIN ((size_t)1 << 20)
/* The largest matrix (bytes) the least-squares and dominance routes will build. */
#define MATRIX_BYTES_MAX ((size_t)2 << 30)
/* Test directions whose basis rows are evaluated together (prt_sh_eval_batch_with). */
#define RELERR_BLOCK 4
/* Rows of Y evaluated a block (least squares, dominance). */
#define ROW_BLOCK 256

/* ---- parts and threads ---- */

/* Runs fn(ctx, part, thread) for part = 0..PARTS-1; thread t (0 = the caller) runs parts
 * t, t + nthreads, ... in order, and `thread` indexes its scratch. */
typedef void (*part_fn_t)(void *ctx, size_t part, size_t thread);

typedef struct runner {
    part_fn_t fn;     /* the work of one part */
    void *ctx;        /* its context */
    size_t nthreads;  /* threads sharing the parts */
} runner_t;

/* One slot of the fan-out (parallel.h): parts slot, slot + nthreads, ... in order. */
static void runner_slot(void *arg, size_t begin, size_t end, int slot)
{
    (void)begin, (void)end;
    runner_t *r = arg;
    for (size_t p = (size_t)slot; p < PARTS; p += r->nthreads) r->fn(r->ctx, p, (size_t)slot);
}

static size_t threads_for(size_t work) { return work >= THREAD_WORK_MIN ? MAX_THREADS : 1; }

static void run_parts(part_fn_t fn, void *ctx, size_t nthreads)
{
    runner_t r = {fn, ctx, nthreads};
    prt_parallel_for((int)nthreads, nthreads, runner_slot, &r);
}

static inline size_t part_begin(size_t total, size_t p) { return total * p / PARTS; }

/* ---- small kernels ---- */

/* sum a[i] b[i] with four independent accumulators (fixed order: deterministic). */
static double dot(const double *a, const double *b, size_t n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    size_t i = 0;
    for (; i + 4 <= n; i += 4) {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
        s2 += a[i + 2] * b[i + 2];
        s3 += a[i + 3] * b[i + 3];
    }
    for (; i < n; i++) s0 += a[i] * b[i];
    return (s0 + s1) + (s2 + s3);
}

static prt_rc_t check_degree(int L, prt_err_t *err)
{
    if (L < 0 || L > PRT_SH_MAX_DEGREE)
        return prt_err_set(err, PRT_ERR_ARG, "SH degree %d is outside 0 .. %d", L,
                           PRT_SH_MAX_DEGREE);
    return PRT_OK;
}

static prt_rc_t check_values(const double *values, size_t count, prt_err_t *err)
{
    for (size_t j = 0; j < count; j++)
        if (!isfinite(values[j]))
            return prt_err_set(err, PRT_ERR_NUMERIC, "function value %zu is %g", j, values[j]);
    return PRT_OK;
}

/* ---- quadrature ---- */

/* Patterns made of rings (every grid: consecutive points with the same cos t) are projected
 * ring by ring: with Q_lm = Y_l^m at the ring's azimuth 0 (m >= 0),
 *   sum_j w_j f_j Y_l^m(x_j)  = Q_lm sum_j w_j f_j cos(m p_j),
 *   sum_j w_j f_j Y_l^-m(x_j) = Q_lm sum_j w_j f_j sin(m p_j),
 * so a ring of K points costs K (L+1) + (L+1)^2 instead of K (L+1)^2. A point that is not
 * part of a ring is a ring of one, which is the direct sum. */

/* True when d is a unit vector to rounding, so that cos t = d[2] exactly enough to share. */
static inline int is_unit(const double *d)
{
    return fabs(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0) <= 1e-15;
}

typedef struct quad_job {
    const prt_sh_table_t *table; /* basis table of degree >= L */
    int L;                       /* projection degree */
    size_t N;                    /* (L+1)^2 */
    const prt_samples_t *s;      /* the pattern */
    const double *values;        /* f at the pattern's directions */
    double *acc;                 /* PARTS x N partial coefficient sums */
    double *scratch;             /* MAX_THREADS x (N + 2 (L+1)): Q, then C and S */
} quad_job_t;

static void quad_part(void *ctx, size_t p, size_t t)
{
    quad_job_t *job = ctx;
    const int L = job->L;
    const size_t N = job->N, M = job->s->count;
    const double *dirs = job->s->dirs;
    double *acc = job->acc + p * N;
    double *q = job->scratch + t * (N + 2 * ((size_t)L + 1));
    double *C = q + N, *S = C + L + 1;
    size_t end = part_begin(M, p + 1);
    for (size_t j = part_begin(M, p); j < end;) {
        /* The ring j .. r-1: consecutive unit vectors with the same cos t. */
        const double z = dirs[3 * j + 2];
        size_t r = j + 1;
        if (is_unit(dirs + 3 * j))
            while (r < end && dirs[3 * r + 2] == z && is_unit(dirs + 3 * r)) r++;
        int any = 0;
        for (int m = 0; m <= L; m++) C[m] = S[m] = 0.0;
        for (size_t k = j; k < r; k++) {
            double wf = job->s->weights[k] * job->values[k];
            if (wf == 0.0) continue;
            any = 1;
            const double *d = dirs + 3 * k;
            double rho = sqrt(d[0] * d[0] + d[1] * d[1]);
            double cp = rho > 0.0 ? d[0] / rho : 1.0, sp = rho > 0.0 ? d[1] / rho : 0.0;
            double cm = 1.0, sm = 0.0; /* cos(m p), sin(m p) by angle addition, as sh.c does */
            for (int m = 0; m <= L; m++) {
                C[m] += wf * cm;
                S[m] += wf * sm;
                double c = cm * cp - sm * sp;
                sm = sm * cp + cm * sp;
                cm = c;
            }
        }
        if (any) {
            const double *d = dirs + 3 * j;
            const double at0[3] = {sqrt(d[0] * d[0] + d[1] * d[1]), 0.0, z};
            prt_sh_eval_with(job->table, L, at0, q);
            for (int l = 0; l <= L; l++) {
                size_t base = (size_t)l * (size_t)l + (size_t)l;
                acc[base] += q[base] * C[0];
                for (int m = 1; m <= l; m++) {
                    acc[base + (size_t)m] += q[base + (size_t)m] * C[m];
                    acc[base - (size_t)m] += q[base + (size_t)m] * S[m];
                }
            }
        }
        j = r;
    }
}

prt_rc_t prt_project_quad(int L, const prt_samples_t *s, const double *values, double *coeffs,
                          prt_err_t *err)
{
    prt_rc_t rc;
    if ((rc = check_degree(L, err))) return rc;
    if (!s || s->count == 0) return prt_err_set(err, PRT_ERR_ARG, "projection from an empty pattern");
    if ((rc = check_values(values, s->count, err))) return rc;
    size_t N = prt_sh_count(L);
    quad_job_t job = {.L = L, .N = N, .s = s, .values = values};
    prt_sh_table_t *table = prt_sh_table_new(L);
    job.table = table;
    job.acc = calloc(PARTS * N, sizeof *job.acc);
    job.scratch = malloc(MAX_THREADS * (N + 2 * ((size_t)L + 1)) * sizeof *job.scratch);
    if (!job.table || !job.acc || !job.scratch) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory projecting at degree %d", L);
        goto fail;
    }
    run_parts(quad_part, &job, threads_for(s->count * N));
    for (size_t i = 0; i < N; i++) {
        double c = 0.0;
        for (size_t p = 0; p < PARTS; p++) c += job.acc[p * N + i];
        coeffs[i] = c;
    }
    rc = PRT_OK;
fail:
    prt_sh_table_destroy(&table);
    free(job.acc);
    free(job.scratch);
    return rc;
}

/* ---- rows of Y ---- */

typedef struct rows_job {
    const prt_sh_table_t *table; /* basis table of degree >= L */
    int L;                       /* degree */
    size_t N;                    /* (L+1)^2 */
    const double *dirs;          /* 3 x rows directions */
    size_t rows;                 /* number of directions */
    double *out;                 /* rows x N, row-major */
} rows_job_t;

static void rows_part(void *ctx, size_t p, size_t t)
{
    (void)t;
    rows_job_t *job = ctx;
    for (size_t j = part_begin(job->rows, p); j < part_begin(job->rows, p + 1); j++)
        prt_sh_eval_with(job->table, job->L, job->dirs + 3 * j, job->out + j * job->N);
}

/* Fills out (rows x N row-major) with Y at the directions, in parallel. */
static void eval_rows(const prt_sh_table_t *table, int L, const double *dirs, size_t rows,
                      double *out)
{
    rows_job_t job = {table, L, prt_sh_count(L), dirs, rows, out};
    run_parts(rows_part, &job, threads_for(rows * job.N));
}

/* ---- least squares ---- */

prt_rc_t prt_project_lsq(int L, const prt_samples_t *s, const double *values, double *coeffs,
                         prt_err_t *err)
{
    prt_rc_t rc;
    if ((rc = check_degree(L, err))) return rc;
    size_t N = prt_sh_count(L), M = s ? s->count : 0;
    if (M < N)
        return prt_err_set(err, PRT_ERR_ARG,
                           "M too small for degree: %zu directions < %zu coefficients of degree %d",
                           M, N, L);
    if (N > MATRIX_BYTES_MAX / sizeof(double) / M)
        return prt_err_set(err, PRT_ERR_ARG,
                           "least squares at degree %d on %zu directions needs a %zu x %zu matrix "
                           "(%.1f GiB, at most 2)",
                           L, M, M, N, (double)M * (double)N * sizeof(double) / (1 << 30));
    if (M > (size_t)INT32_MAX)
        return prt_err_set(err, PRT_ERR_ARG, "least squares on %zu directions: too many", M);
    if ((rc = check_values(values, M, err))) return rc;

    prt_sh_table_t *table = prt_sh_table_new(L);
    double *A = malloc(M * N * sizeof *A);       /* Y, column-major M x N for LAPACK */
    double *block = malloc(ROW_BLOCK * N * sizeof *block);
    double *b = malloc(M * sizeof *b);
    if (!table || !A || !block || !b) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for a %zu x %zu least-squares matrix",
                         M, N);
        goto fail;
    }
    /* Rows in blocks, transposed into column-major storage. */
    for (size_t j0 = 0; j0 < M; j0 += ROW_BLOCK) {
        size_t nb = M - j0 < ROW_BLOCK ? M - j0 : ROW_BLOCK;
        eval_rows(table, L, s->dirs + 3 * j0, nb, block);
        for (size_t i = 0; i < N; i++)
            for (size_t r = 0; r < nb; r++) A[i * M + j0 + r] = block[r * N + i];
    }
    memcpy(b, values, M * sizeof *b);
    lapack_int info = LAPACKE_dgels(LAPACK_COL_MAJOR, 'N', (lapack_int)M, (lapack_int)N, 1, A,
                                    (lapack_int)M, b, (lapack_int)M);
    if (info == LAPACK_WORK_MEMORY_ERROR || info == LAPACK_TRANSPOSE_MEMORY_ERROR) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory in the least-squares solve (%zu x %zu)",
                         M, N);
        goto fail;
    }
    if (info < 0) {
        rc = prt_err_set(err, PRT_ERR_INTERNAL, "LAPACKE_dgels rejected argument %d", (int)-info);
        goto fail;
    }
    if (info > 0) {
        rc = prt_err_set(err, PRT_ERR_NUMERIC,
                         "least squares at degree %d on %zu directions: Y is rank deficient "
                         "(R(%d,%d) = 0)",
                         L, M, (int)info, (int)info);
        goto fail;
    }
    double rmax = 0.0;
    for (size_t i = 0; i < N; i++) rmax = fmax(rmax, fabs(A[i * M + i]));
    for (size_t i = 0; i < N; i++)
        if (!(fabs(A[i * M + i]) > 1e-10 * rmax)) {
            int l = prt_sh_degree_of(i);
            rc = prt_err_set(err, PRT_ERR_NUMERIC,
                             "least squares at degree %d on %zu directions: Y is numerically rank "
                             "deficient at Y_%d^%d (|R_ii| = %.3g, max %.3g)",
                             L, M, l, (int)i - l * l - l, fabs(A[i * M + i]), rmax);
            goto fail;
        }
    memcpy(coeffs, b, N * sizeof *coeffs);
    rc = PRT_OK;
fail:
    prt_sh_table_destroy(&table);
    free(A);
    free(block);
    free(b);
    return rc;
}

/* ---- reconstruction ---- */

double prt_sh_reconstruct(int L, const double *coeffs, const double dir[3], double *scratch)
{
    prt_sh_eval(L, dir, scratch);
    return dot(coeffs, scratch, prt_sh_count(L));
}

double prt_sh_reconstruct_with(const prt_sh_table_t *table, int L, const double *coeffs,
                               const double dir[3], double *scratch)
{
    prt_sh_eval_with(table, L, dir, scratch);
    return dot(coeffs, scratch, prt_sh_count(L));
}

/* ---- the error test ---- */

struct prt_errtest {
    size_t count;   /* number of test directions */
    double *dirs;   /* 3 * count: the seeded uniform directions */
    double *values; /* count: f at dirs */
    double norm2;   /* sum of values^2 */
};

typedef struct evalmany_job {
    prt_sphfun_t f;     /* the function */
    void *ctx;          /* its context */
    size_t n;           /* directions */
    const double *dirs; /* 3n */
    double *out;        /* n values */
} evalmany_job_t;

static void evalmany_part(void *ctx, size_t p, size_t t)
{
    (void)t;
    evalmany_job_t *job = ctx;
    for (size_t j = part_begin(job->n, p), e = part_begin(job->n, p + 1); j < e; j++)
        job->out[j] = job->f(job->dirs + 3 * j, job->ctx);
}

prt_rc_t prt_sphfun_eval_many(prt_sphfun_t f, void *ctx, unsigned flags, size_t n,
                              const double *dirs, double *out, prt_err_t *err)
{
    assert(f);
    evalmany_job_t job = {f, ctx, n, dirs, out};
    run_parts(evalmany_part, &job, (flags & PRT_SPHFUN_REENTRANT) && n > 1 ? MAX_THREADS : 1);
    for (size_t j = 0; j < n; j++)
        if (!isfinite(out[j]))
            return prt_err_set(err, PRT_ERR_NUMERIC, "f(%.17g, %.17g, %.17g) = %g at direction %zu",
                               dirs[3 * j], dirs[3 * j + 1], dirs[3 * j + 2], out[j], j);
    return PRT_OK;
}

prt_errtest_t *prt_errtest_new(size_t count, uint64_t seed, prt_sphfun_t f, void *ctx,
                               prt_err_t *err)
{
    return prt_errtest_new_ex(count, seed, f, ctx, 0, err);
}

prt_errtest_t *prt_errtest_new_ex(size_t count, uint64_t seed, prt_sphfun_t f, void *ctx,
                                  unsigned flags, prt_err_t *err)
{
    assert(f);
    if (count == 0 || count > ((size_t)1 << 31)) {
        prt_err_set(err, PRT_ERR_ARG, "error test of %zu directions: need 1 .. 2^31", count);
        return NULL;
    }
    prt_errtest_t *self = calloc(1, sizeof *self);
    if (self) {
        self->dirs = malloc(3 * count * sizeof *self->dirs);
        self->values = malloc(count * sizeof *self->values);
    }
    if (!self || !self->dirs || !self->values) {
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory for an error test of %zu directions", count);
        goto fail;
    }
    self->count = count;
    prt_rng_t rng;
    prt_rng_seed(&rng, seed);
    for (size_t j = 0; j < count; j++) prt_rng_sphere(&rng, self->dirs + 3 * j);
    if (prt_sphfun_eval_many(f, ctx, flags, count, self->dirs, self->values, err)) goto fail;
    for (size_t j = 0; j < count; j++) self->norm2 += self->values[j] * self->values[j];
    return self;
fail:
    prt_errtest_destroy(&self);
    return NULL;
}

void prt_errtest_destroy(prt_errtest_t **self_p)
{
    if (!self_p || !*self_p) return;
    free((*self_p)->dirs);
    free((*self_p)->values);
    free(*self_p);
    *self_p = NULL;
}

size_t prt_errtest_count(const prt_errtest_t *self) { return self->count; }
const double *prt_errtest_dirs(const prt_errtest_t *self) { return self->dirs; }
const double *prt_errtest_values(const prt_errtest_t *self) { return self->values; }
double prt_errtest_norm(const prt_errtest_t *self) { return sqrt(self->norm2 / (double)self->count); }

typedef struct relerr_job {
    const prt_errtest_t *test;   /* directions and values */
    const prt_sh_table_t *table; /* basis table of degree Lmax */
    int Lmax;                    /* the largest degree of the sets */
    size_t Nmax;                 /* (Lmax+1)^2 */
    size_t nsets;                /* coefficient sets */
    const int *degrees;          /* their degrees */
    const double *const *coeffs; /* their coefficients */
    double *acc;                 /* PARTS x nsets partial sums of squared residuals */
    double *y;                   /* MAX_THREADS x Nmax basis scratch */
} relerr_job_t;

static void relerr_part(void *ctx, size_t p, size_t t)
{
    relerr_job_t *job = ctx;
    const prt_errtest_t *test = job->test;
    double *acc = job->acc + p * job->nsets, *y = job->y + t * RELERR_BLOCK * job->Nmax;
    size_t end = part_begin(test->count, p + 1);
    for (size_t j0 = part_begin(test->count, p); j0 < end; j0 += RELERR_BLOCK) {
        size_t rows = end - j0 < RELERR_BLOCK ? end - j0 : RELERR_BLOCK;
        prt_sh_eval_batch_with(job->table, job->Lmax, rows, test->dirs + 3 * j0, y);
        for (size_t r = 0; r < rows; r++)
            for (size_t k = 0; k < job->nsets; k++) {
                double e = test->values[j0 + r] -
                           dot(job->coeffs[k], y + r * job->Nmax, prt_sh_count(job->degrees[k]));
                acc[k] += e * e;
            }
    }
}

prt_rc_t prt_errtest_relerr(const prt_errtest_t *self, size_t nsets, const int *degrees,
                            const double *const *coeffs, double *relerr, prt_err_t *err)
{
    assert(self);
    if (nsets == 0) return PRT_OK;
    prt_rc_t rc;
    int Lmax = 0;
    for (size_t k = 0; k < nsets; k++) {
        if ((rc = check_degree(degrees[k], err))) return rc;
        assert(coeffs[k]);
        if (degrees[k] > Lmax) Lmax = degrees[k];
    }
    if (!(self->norm2 > 0.0))
        return prt_err_set(err, PRT_ERR_NUMERIC,
                           "relative error of a function that is 0 at all %zu test directions",
                           self->count);
    relerr_job_t job = {.test = self, .Lmax = Lmax, .Nmax = prt_sh_count(Lmax), .nsets = nsets,
                        .degrees = degrees, .coeffs = coeffs};
    prt_sh_table_t *table = prt_sh_table_new(Lmax);
    job.table = table;
    job.acc = calloc(PARTS * nsets, sizeof *job.acc);
    job.y = malloc(MAX_THREADS * RELERR_BLOCK * job.Nmax * sizeof *job.y);
    if (!job.table || !job.acc || !job.y) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the error test at degree %d", Lmax);
        goto fail;
    }
    run_parts(relerr_part, &job, threads_for(self->count * job.Nmax));
    for (size_t k = 0; k < nsets; k++) {
        double e2 = 0.0;
        for (size_t p = 0; p < PARTS; p++) e2 += job.acc[p * nsets + k];
        relerr[k] = sqrt(e2 / self->norm2);
    }
    rc = PRT_OK;
fail:
    prt_sh_table_destroy(&table);
    free(job.acc);
    free(job.y);
    return rc;
}

/* ---- dominance ---- */

prt_rc_t prt_dominance(int L, const prt_samples_t *s, double *dmax, prt_err_t *err)
{
    prt_rc_t rc;
    if ((rc = check_degree(L, err))) return rc;
    if (!s || s->count == 0) return prt_err_set(err, PRT_ERR_ARG, "dominance of an empty pattern");
    size_t N = prt_sh_count(L), M = s->count;
    if (N > MATRIX_BYTES_MAX / sizeof(double) / N)
        return prt_err_set(err, PRT_ERR_ARG,
                           "dominance at degree %d needs a %zu x %zu matrix (over 2 GiB)", L, N, N);
    for (size_t j = 0; j < M; j++)
        if (!(s->weights[j] >= 0.0))
            return prt_err_set(err, PRT_ERR_ARG, "dominance: weight %zu is %g (must be >= 0)", j,
                               s->weights[j]);
    prt_sh_table_t *table = prt_sh_table_new(L);
    double *D = calloc(N * N, sizeof *D);
    double *block = malloc(ROW_BLOCK * N * sizeof *block);
    if (!table || !D || !block) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the %zu x %zu dominance matrix", N,
                         N);
        goto fail;
    }
    /* D += (sqrt(W) Y_b)^T (sqrt(W) Y_b) block by block, upper triangle (row-major). */
    for (size_t j0 = 0; j0 < M; j0 += ROW_BLOCK) {
        size_t nb = M - j0 < ROW_BLOCK ? M - j0 : ROW_BLOCK;
        eval_rows(table, L, s->dirs + 3 * j0, nb, block);
        for (size_t r = 0; r < nb; r++) {
            double sw = sqrt(s->weights[j0 + r]);
            double *row = block + r * N;
            for (size_t i = 0; i < N; i++) row[i] *= sw;
        }
        cblas_dsyrk(CblasRowMajor, CblasUpper, CblasTrans, (int)N, (int)nb, 1.0, block, (int)N,
                    1.0, D, (int)N);
    }
    /* Column sums of |D| from the upper triangle, row by row: D(i,j) counts for column j
     * and, off the diagonal, for column i. The block is reused for the sums. */
    double *colsum = block;
    memset(colsum, 0, N * sizeof *colsum);
    for (size_t i = 0; i < N; i++) {
        const double *row = D + i * N;
        double rs = 0.0;
        for (size_t j = i + 1; j < N; j++) {
            double a = fabs(row[j]);
            colsum[j] += a;
            rs += a;
        }
        colsum[i] += rs + fabs(row[i]);
    }
    double worst = 0.0;
    for (size_t j = 0; j < N; j++) {
        double djj = fabs(D[j * N + j]);
        double d = djj > 0.0 ? colsum[j] / djj - 1.0 : INFINITY;
        if (d > worst) worst = d;
    }
    *dmax = worst;
    rc = PRT_OK;
fail:
    prt_sh_table_destroy(&table);
    free(D);
    free(block);
    return rc;
}
