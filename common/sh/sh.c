/* sh.c: real spherical harmonics by the fully normalised recursion (see sh.h). */
#include "sh.h"

#include <assert.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

/* Seeds below SCALE_LOW are multiplied by 2^SCALE_EXP so that they do not underflow;
 * the scale is removed again once the l-walk grows back above SCALE_HIGH. */
#define SCALE_EXP 600
#define SCALE_LOW 0x1p-400
#define SCALE_HIGH 0x1p+200

int prt_sh_degree_of(size_t i)
{
    int l = (int)sqrt((double)i);
    while ((size_t)(l + 1) * (size_t)(l + 1) <= i)
        l++;
    while ((size_t)l * (size_t)l > i)
        l--;
    return l;
}

/* Recurrence coefficients a_lm, b_lm of METHOD.md section 2 for one l, m. */
static inline void coeffs_ab(int l, int m, double *a, double *b)
{
    double ll = (double)l * l, mm = (double)m * m, l1 = (double)(l - 1);
    *a = sqrt((4.0 * ll - 1.0) / (ll - mm));
    *b = sqrt((l1 * l1 - mm) / (4.0 * l1 * l1 - 1.0));
}

struct prt_sh_table {
    int degree;    /* largest degree served */
    double *ab;    /* for m = 0..degree, l = m+2..degree: a_lm, b_lm pairs, m-major */
    size_t *start; /* start[m]: offset in ab (in pairs) of l = m+2 for this m */
};

prt_sh_table_t *prt_sh_table_new(int L)
{
    assert(L >= 0 && L <= PRT_SH_MAX_DEGREE);
    prt_sh_table_t *self = calloc(1, sizeof *self);
    if (!self) return NULL;
    self->degree = L;
    self->start = malloc(((size_t)L + 1) * sizeof *self->start);
    size_t pairs = 0;
    for (int m = 0; m <= L; m++) pairs += (L - m - 1 > 0) ? (size_t)(L - m - 1) : 0;
    self->ab = malloc((pairs ? pairs : 1) * 2 * sizeof *self->ab);
    if (!self->start || !self->ab) {
        prt_sh_table_destroy(&self);
        return NULL;
    }
    size_t k = 0;
    for (int m = 0; m <= L; m++) {
        self->start[m] = k;
        for (int l = m + 2; l <= L; l++, k++)
            coeffs_ab(l, m, &self->ab[2 * k], &self->ab[2 * k + 1]);
    }
    return self;
}

void prt_sh_table_destroy(prt_sh_table_t **self_p)
{
    if (!self_p || !*self_p) return;
    free((*self_p)->ab);
    free((*self_p)->start);
    free(*self_p);
    *self_p = NULL;
}

int prt_sh_table_degree(const prt_sh_table_t *self) { return self->degree; }

/* The angles of one direction as eval_core derives them. */
static inline void angles(const double dir[3], double *ct, double *st, double *cp, double *sp)
{
    double x = dir[0], yy = dir[1], z = dir[2];
    double r = sqrt(x * x + yy * yy + z * z);
    if (r == 0.0 || !isfinite(r)) {
        *ct = 1.0, *st = 0.0, *cp = 1.0, *sp = 0.0;
        return;
    }
    x /= r, yy /= r, z /= r;
    double rho = sqrt(x * x + yy * yy);
    *ct = z;
    *st = rho;
    if (rho > 0.0) {
        *cp = x / rho;
        *sp = yy / rho;
    } else {
        *cp = 1.0, *sp = 0.0;
    }
}

/* The evaluator; with a table the a, b come from it, else they are computed in place. */
static void eval_core(const prt_sh_table_t *table, int L, const double dir[3], double *y)
{
    double ct, st, cp, sp;
    angles(dir, &ct, &st, &cp, &sp);

    const double sqrt2 = 1.41421356237309504880;
    double pmm = 0.28209479177387814347; /* sqrt(1/(4 pi)) = Pbar_0^0 */
    int scale = 0;                        /* true Pbar_m^m = pmm * 2^(-SCALE_EXP*scale) */
    double cm = 1.0, sm = 0.0;            /* cos(m p), sin(m p) */

    for (int m = 0; m <= L; m++) {
        if (m > 0) {
            pmm *= sqrt((2.0 * m + 1.0) / (2.0 * m)) * st;
            if (pmm != 0.0 && fabs(pmm) < SCALE_LOW) {
                pmm = ldexp(pmm, SCALE_EXP);
                scale++;
            }
            double c = cm * cp - sm * sp;
            sm = sm * cp + cm * sp;
            cm = c;
        }
        if (pmm == 0.0) {
            /* At a pole every m > 0 function is exactly 0. */
            for (int m2 = m; m2 <= L; m2++)
                for (int l = m2; l <= L; l++) {
                    size_t base = (size_t)l * (size_t)l + (size_t)l;
                    y[base + (size_t)m2] = 0.0;
                    y[base - (size_t)m2] = 0.0;
                }
            break;
        }
        double fc = (m == 0) ? 1.0 : sqrt2 * cm;
        double fs = sqrt2 * sm;
        /* Walk l = m .. L. The values carry the seed's scale ls; once they have grown back
         * above SCALE_HIGH the scale is removed step by step, so the recursion never
         * leaves double range and the output is exact up to rounding. */
        int ls = scale;
        double p2 = 0.0, p1 = pmm; /* Pbar_{l-2}^m, Pbar_{l-1}^m (scaled by 2^(SCALE_EXP*ls)) */
        for (int l = m; l <= L; l++) {
            double p;
            if (l == m) {
                p = pmm;
            } else if (l == m + 1) {
                p = sqrt(2.0 * m + 3.0) * ct * pmm;
            } else {
                double a, b;
                if (table) {
                    const double *ab = table->ab + 2 * (table->start[m] + (size_t)(l - m - 2));
                    a = ab[0];
                    b = ab[1];
                } else {
                    coeffs_ab(l, m, &a, &b);
                }
                p = a * (ct * p1 - b * p2);
            }
            if (ls > 0 && fabs(p) > SCALE_HIGH) {
                p = ldexp(p, -SCALE_EXP);
                p1 = ldexp(p1, -SCALE_EXP);
                ls--;
            }
            if (l > m) {
                p2 = p1;
                p1 = p;
            }
            double v = ls ? ldexp(p, -SCALE_EXP * ls) : p;
            size_t base = (size_t)l * (size_t)l + (size_t)l;
            if (m == 0) {
                y[base] = v;
            } else {
                y[base + (size_t)m] = v * fc;
                y[base - (size_t)m] = v * fs;
            }
        }
    }
}

void prt_sh_eval(int L, const double dir[3], double *y)
{
    assert(L >= 0 && L <= PRT_SH_MAX_DEGREE);
    eval_core(NULL, L, dir, y);
}

void prt_sh_eval_with(const prt_sh_table_t *table, int L, const double dir[3], double *y)
{
    assert(table && L >= 0 && L <= table->degree);
    eval_core(table, L, dir, y);
}

void prt_sh_eval_batch(int L, size_t n, const double *dirs, double *y)
{
    size_t N = prt_sh_count(L);
    for (size_t j = 0; j < n; j++)
        prt_sh_eval(L, dirs + 3 * j, y + j * N);
}

/* Four directions at once, for when none of them needs the seed scaling (every sin t at
 * least `st_min`, so Pbar_m^m stays above SCALE_LOW up to m = L). The four recursions are
 * independent chains the processor overlaps; the arithmetic is eval_core's, in the same
 * order, so the values are bit-identical to it. */
#define LANES 4
static void eval_lanes(const prt_sh_table_t *table, int L, const double ct[LANES],
                       const double st[LANES], const double cp[LANES], const double sp[LANES],
                       double *const y[LANES])
{
    const double sqrt2 = 1.41421356237309504880;
    double pmm[LANES], cm[LANES], sm[LANES];
    for (int k = 0; k < LANES; k++) pmm[k] = 0.28209479177387814347, cm[k] = 1.0, sm[k] = 0.0;
    for (int m = 0; m <= L; m++) {
        double fc[LANES], fs[LANES], p1[LANES], p2[LANES];
        if (m > 0) {
            double f = sqrt((2.0 * m + 1.0) / (2.0 * m));
            for (int k = 0; k < LANES; k++) {
                pmm[k] *= f * st[k];
                double c = cm[k] * cp[k] - sm[k] * sp[k];
                sm[k] = sm[k] * cp[k] + cm[k] * sp[k];
                cm[k] = c;
            }
        }
        for (int k = 0; k < LANES; k++) {
            fc[k] = (m == 0) ? 1.0 : sqrt2 * cm[k];
            fs[k] = sqrt2 * sm[k];
            p2[k] = 0.0;
            p1[k] = pmm[k];
        }
        const double *ab = table->ab + 2 * table->start[m];
        for (int l = m; l <= L; l++) {
            double p[LANES];
            if (l == m) {
                for (int k = 0; k < LANES; k++) p[k] = pmm[k];
            } else if (l == m + 1) {
                double c = sqrt(2.0 * m + 3.0);
                for (int k = 0; k < LANES; k++) p[k] = c * ct[k] * pmm[k];
            } else {
                double a = ab[0], b = ab[1];
                ab += 2;
                for (int k = 0; k < LANES; k++) p[k] = a * (ct[k] * p1[k] - b * p2[k]);
            }
            if (l > m)
                for (int k = 0; k < LANES; k++) p2[k] = p1[k], p1[k] = p[k];
            size_t base = (size_t)l * (size_t)l + (size_t)l;
            if (m == 0) {
                for (int k = 0; k < LANES; k++) y[k][base] = p[k];
            } else {
                for (int k = 0; k < LANES; k++) {
                    y[k][base + (size_t)m] = p[k] * fc[k];
                    y[k][base - (size_t)m] = p[k] * fs[k];
                }
            }
        }
    }
}

void prt_sh_eval_batch_with(const prt_sh_table_t *table, int L, size_t n, const double *dirs,
                            double *y)
{
    assert(table && L >= 0 && L <= table->degree);
    size_t N = prt_sh_count(L);
    /* Pbar_m^m >= sqrt(1/(4 pi)) sin^m t, so sin t >= 2^(-390/L) keeps every seed above
     * SCALE_LOW = 2^-400 (with margin) and the lanes need no scaling. */
    double st_min = L > 0 ? exp2(-390.0 / L) : 0.0;
    size_t j = 0;
    for (; j + LANES <= n; j += LANES) {
        double ct[LANES], st[LANES], cp[LANES], sp[LANES], *rows[LANES];
        int plain = 1;
        for (int k = 0; k < LANES; k++) {
            angles(dirs + 3 * (j + k), &ct[k], &st[k], &cp[k], &sp[k]);
            rows[k] = y + (j + k) * N;
            plain &= st[k] >= st_min && st[k] > 0.0;
        }
        if (plain) {
            eval_lanes(table, L, ct, st, cp, sp, rows);
        } else {
            for (int k = 0; k < LANES; k++) eval_core(table, L, dirs + 3 * (j + k), rows[k]);
        }
    }
    for (; j < n; j++) eval_core(table, L, dirs + 3 * j, y + j * N);
}

void prt_sh_eval_zonal(int L, double x, double *y0)
{
    assert(L >= 0 && L <= PRT_SH_MAX_DEGREE);
    if (x > 1.0) x = 1.0;
    if (x < -1.0) x = -1.0;
    double p2 = 0.0, p1 = 0.28209479177387814347;
    y0[0] = p1;
    for (int l = 1; l <= L; l++) {
        double p;
        if (l == 1) {
            p = sqrt(3.0) * x * p1;
        } else {
            double a, b;
            coeffs_ab(l, 0, &a, &b);
            p = a * (x * p1 - b * p2);
        }
        p2 = p1;
        p1 = p;
        y0[l] = p;
    }
}
