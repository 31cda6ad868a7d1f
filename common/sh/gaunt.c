/* gaunt.c: real Gaunt coefficients by an exact separated product rule, stored by (j, k) pair
 * for the transfer-matrix pass (see gaunt.h). */
#include "gaunt.h"

#include <assert.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "sampling.h"
#include "sh.h"

static const double PI = 3.14159265358979323846;

struct prt_gaunt {
    int degree;         /* L: pairs (j, k) of degree <= L */
    size_t n;           /* N = (L+1)^2 coefficients */
    int third_degree;   /* K: the third index i has degree <= K (L for prt_gaunt_new) */
    size_t nk;          /* NK = (K+1)^2 */
    size_t pairs;       /* N (N+1) / 2 pairs (j, k), j <= k, in packed order */
    size_t count;       /* non-zero unordered triples {i, j, k} */
    size_t entries;     /* stored (pair, i) entries: each triple appears for each distinct pair */
    size_t *pair_start; /* pairs + 1 offsets: pair p's entries are pair_start[p] .. [p+1]-1 */
    uint16_t *idx;      /* entries: the index i, increasing within a pair */
    double *val;        /* entries: G(i, j, k) */
    float *valf;        /* entries: G(i, j, k) rounded to float, for prt_gaunt_transfer_f */
};

/* One non-zero triple a <= b <= c while the table is built. */
typedef struct triple {
    uint32_t a, b, c; /* flat indices, a <= b <= c */
    double v;         /* G(a, b, c) */
} triple_t;

/* integral_0^{2 pi} Phi_m1 Phi_m2 Phi_m3 dp with Phi_m = cos(m p) (m >= 0), sin(|m| p)
 * (m < 0). An odd number of sines gives an odd function: 0. */
static double azimuth_integral(int m1, int m2, int m3)
{
    int sines = (m1 < 0) + (m2 < 0) + (m3 < 0);
    int a = abs(m1), b = abs(m2), c = abs(m3);
    /* integral cos(u p) cos(v p) dp = pi (d(u - v) + d(u + v)) for integers u, v */
    int dmm = (a - b - c == 0), dmp = (a - b + c == 0), dpm = (a + b - c == 0),
        dpp = (a + b + c == 0);
    if (sines == 0) return 0.5 * PI * (dmm + dmp + dpm + dpp);
    if (sines == 2) {
        /* Order so that the cosine is the third factor; the formula is symmetric in a, b. */
        if (m1 >= 0) a = abs(m3), c = abs(m1);
        else if (m2 >= 0) b = abs(m3), c = abs(m2);
        dmm = (a - b - c == 0), dmp = (a - b + c == 0), dpm = (a + b - c == 0),
        dpp = (a + b + c == 0);
        return 0.5 * PI * (dmm + dmp - dpm - dpp);
    }
    return 0.0;
}

/* Packed offset of pair (j, k), j <= k < n. */
static inline size_t pair_index(size_t n, size_t j, size_t k)
{
    return j * n - j * (j - 1) / 2 + (k - j);
}

/* The polar factors Theta_l^m(x_q), l <= L, m >= 0, at the nq Gauss-Legendre nodes x_q,
 * weight-free, layout theta[(l (l+1)/2 + m) * nq + q]; the weights go to wq (nq doubles).
 * Returns the malloc'd table, or NULL with err set (PRT_ERR_NOMEM, or the nodes' failure). */
static double *polar_factors(int L, size_t nq, double *wq, prt_err_t *err)
{
    size_t nlm = (size_t)(L + 1) * (size_t)(L + 2) / 2;
    double *theta = malloc(nlm * nq * sizeof *theta), *xq = malloc(nq * sizeof *xq);
    double *ynode = malloc(prt_sh_count(L) * sizeof *ynode);
    if (!theta || !xq || !ynode) {
        prt_err_set(err, PRT_ERR_NOMEM, "gaunt: out of memory building degree %d", L);
        goto fail;
    }
    if (prt_gauss_legendre(nq, xq, wq, err)) goto fail;
    for (size_t q = 0; q < nq; q++) {
        double x = xq[q];
        double dir[3] = {sqrt((1.0 - x) * (1.0 + x)), 0.0, x};
        prt_sh_eval(L, dir, ynode); /* at azimuth 0: Y_l^m = Theta_l^m for m >= 0 */
        for (int l = 0; l <= L; l++)
            for (int m = 0; m <= l; m++)
                theta[((size_t)l * (size_t)(l + 1) / 2 + (size_t)m) * nq + q] =
                    ynode[prt_sh_index(l, m)];
    }
    free(xq);
    free(ynode);
    return theta;
fail:
    free(theta);
    free(xq);
    free(ynode);
    return NULL;
}

prt_gaunt_t *prt_gaunt_new(int L, prt_err_t *err)
{
    prt_gaunt_t *self = NULL;
    double *theta = NULL, *wab = NULL, *wq = NULL;
    triple_t *trip = NULL;
    size_t ntrip = 0, captrip = 0;

    if (L < 0 || L > PRT_GAUNT_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG, "gaunt: degree %d is outside 0 .. %d", L,
                    PRT_GAUNT_MAX_DEGREE);
        return NULL;
    }
    self = calloc(1, sizeof *self);
    if (!self) goto nomem;
    size_t N = prt_sh_count(L);
    self->degree = L;
    self->n = N;
    self->third_degree = L;
    self->nk = N;
    self->pairs = N * (N + 1) / 2;

    /* Polar factors at the Gauss-Legendre nodes (polar_factors). */
    size_t nq = (size_t)(3 * L + 2) / 2; /* 2 nq - 1 >= 3L */
    wq = malloc(nq * sizeof *wq);
    wab = malloc(nq * sizeof *wab);
    if (!wq || !wab) goto nomem;
    if (!(theta = polar_factors(L, nq, wq, err))) goto fail;

    /* The candidates a <= b <= c that pass the selection rules, integrated. */
    for (int l1 = 0; l1 <= L; l1++)
        for (int m1 = -l1; m1 <= l1; m1++) {
            size_t a = prt_sh_index(l1, m1);
            const double *ta = theta + ((size_t)l1 * (size_t)(l1 + 1) / 2 + (size_t)abs(m1)) * nq;
            for (int l2 = l1; l2 <= L; l2++)
                for (int m2 = -l2; m2 <= l2; m2++) {
                    size_t b = prt_sh_index(l2, m2);
                    if (b < a) continue;
                    const double *tb =
                        theta + ((size_t)l2 * (size_t)(l2 + 1) / 2 + (size_t)abs(m2)) * nq;
                    for (size_t q = 0; q < nq; q++) wab[q] = wq[q] * ta[q] * tb[q];
                    int s3 = ((m1 < 0) + (m2 < 0)) == 1 ? -1 : 1; /* sign of m3 */
                    int mag[2] = {abs(abs(m1) - abs(m2)), abs(m1) + abs(m2)};
                    int nmag = (mag[0] == mag[1]) ? 1 : 2;
                    int lo = l2; /* c >= b needs l3 >= l2, and l2 >= l2 - l1 */
                    if ((l1 + l2 + lo) % 2) lo++;
                    int hi = (l1 + l2 < L) ? l1 + l2 : L;
                    for (int l3 = lo; l3 <= hi; l3 += 2)
                        for (int t = 0; t < nmag; t++) {
                            int m3 = s3 * mag[t];
                            if (mag[t] > l3 || (s3 < 0 && mag[t] == 0)) continue;
                            size_t c = prt_sh_index(l3, m3);
                            if (c < b) continue;
                            double az = azimuth_integral(m1, m2, m3);
                            if (az == 0.0) continue;
                            const double *tc =
                                theta + ((size_t)l3 * (size_t)(l3 + 1) / 2 + (size_t)mag[t]) * nq;
                            double pol = 0.0;
                            for (size_t q = 0; q < nq; q++) pol += wab[q] * tc[q];
                            double v = az * pol;
                            if (fabs(v) < PRT_GAUNT_ZERO) continue;
                            if (ntrip == captrip) {
                                size_t nc = captrip ? 2 * captrip : 1024;
                                triple_t *nt = realloc(trip, nc * sizeof *nt);
                                if (!nt) goto nomem;
                                trip = nt;
                                captrip = nc;
                            }
                            trip[ntrip++] = (triple_t){(uint32_t)a, (uint32_t)b, (uint32_t)c, v};
                        }
                }
        }
    self->count = ntrip;

    /* Expand each triple into its distinct (pair, i) entries, bucketed by pair. */
    self->pair_start = calloc(self->pairs + 1, sizeof *self->pair_start);
    if (!self->pair_start) goto nomem;
    for (size_t t = 0; t < ntrip; t++) {
        size_t a = trip[t].a, b = trip[t].b, c = trip[t].c;
        self->pair_start[pair_index(N, a, b) + 1]++;       /* i = c */
        if (b != c) self->pair_start[pair_index(N, a, c) + 1]++; /* i = b */
        if (a != b) self->pair_start[pair_index(N, b, c) + 1]++; /* i = a */
    }
    for (size_t p = 0; p < self->pairs; p++) self->pair_start[p + 1] += self->pair_start[p];
    self->entries = self->pair_start[self->pairs];
    size_t ne = self->entries ? self->entries : 1;
    self->idx = malloc(ne * sizeof *self->idx);
    self->val = malloc(ne * sizeof *self->val);
    self->valf = malloc(ne * sizeof *self->valf);
    if (!self->idx || !self->val || !self->valf) goto nomem;
    {
        /* Fill with a moving cursor per pair (pair_start shifted by one, restored after). */
        size_t *cur = self->pair_start;
        for (size_t t = 0; t < ntrip; t++) {
            size_t a = trip[t].a, b = trip[t].b, c = trip[t].c;
            size_t e;
            e = cur[pair_index(N, a, b)]++;
            self->idx[e] = (uint16_t)c, self->val[e] = trip[t].v;
            if (b != c) {
                e = cur[pair_index(N, a, c)]++;
                self->idx[e] = (uint16_t)b, self->val[e] = trip[t].v;
            }
            if (a != b) {
                e = cur[pair_index(N, b, c)]++;
                self->idx[e] = (uint16_t)a, self->val[e] = trip[t].v;
            }
        }
        for (size_t p = self->pairs; p > 0; p--) cur[p] = cur[p - 1];
        cur[0] = 0;
    }
    /* Sort each pair's short list by i (insertion sort) and make the float copy. */
    for (size_t p = 0; p < self->pairs; p++) {
        size_t s = self->pair_start[p], e = self->pair_start[p + 1];
        for (size_t u = s + 1; u < e; u++) {
            uint16_t ki = self->idx[u];
            double kv = self->val[u];
            size_t w = u;
            while (w > s && self->idx[w - 1] > ki) {
                self->idx[w] = self->idx[w - 1];
                self->val[w] = self->val[w - 1];
                w--;
            }
            self->idx[w] = ki;
            self->val[w] = kv;
        }
    }
    for (size_t e = 0; e < self->entries; e++) self->valf[e] = (float)self->val[e];
    goto done;

nomem:
    prt_err_set(err, PRT_ERR_NOMEM, "gaunt: out of memory building degree %d", L);
fail:
    prt_gaunt_destroy(&self);
done:
    free(theta);
    free(wq);
    free(wab);
    free(trip);
    return self;
}

/* Appends entry (i, v) to self's idx / val arrays (capacity *cap, doubled as needed).
 * Returns 0, or -1 when out of memory. */
static int push_entry(prt_gaunt_t *self, size_t *cap, size_t i, double v)
{
    if (self->entries == *cap) {
        size_t nc = *cap ? 2 * *cap : 4096;
        uint16_t *ni = realloc(self->idx, nc * sizeof *ni);
        if (!ni) return -1;
        self->idx = ni;
        double *nv = realloc(self->val, nc * sizeof *nv);
        if (!nv) return -1;
        self->val = nv;
        *cap = nc;
    }
    self->idx[self->entries] = (uint16_t)i;
    self->val[self->entries] = v;
    self->entries++;
    return 0;
}

prt_gaunt_t *prt_gaunt_new_pairs(int L, int K, prt_err_t *err)
{
    prt_gaunt_t *self = NULL;
    double *theta = NULL, *wjk = NULL, *wq = NULL;
    size_t cap = 0;

    if (L < 0 || K < L || K > 2 * L || K > PRT_GAUNT_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG,
                    "gaunt: pair degree %d and third degree %d are not 0 <= L <= K <= "
                    "min(2L, %d)",
                    L, K, PRT_GAUNT_MAX_DEGREE);
        return NULL;
    }
    self = calloc(1, sizeof *self);
    if (!self) goto nomem;
    size_t N = prt_sh_count(L), NK = prt_sh_count(K);
    self->degree = L;
    self->n = N;
    self->third_degree = K;
    self->nk = NK;
    self->pairs = N * (N + 1) / 2;

    /* Polar factors Theta_l^m(x_q), l <= K, m >= 0, at nq Gauss-Legendre nodes, exact for
     * the polynomial degree lj + lk + li <= 2L + K; layout as in prt_gaunt_new. */
    size_t nq = (size_t)(2 * L + K + 2) / 2;
    wq = malloc(nq * sizeof *wq);
    wjk = malloc(nq * sizeof *wjk);
    self->pair_start = calloc(self->pairs + 1, sizeof *self->pair_start);
    if (!wq || !wjk || !self->pair_start) goto nomem;
    if (!(theta = polar_factors(K, nq, wq, err))) goto fail;

    /* Pair by pair in packed order; for each, the candidates i that pass the selection rules,
     * by degree ascending and within a degree by m ascending (so i ascends). */
    size_t p = 0;
    for (size_t j = 0; j < N; j++) {
        int lj = prt_sh_degree_of(j), mj = (int)j - lj * lj - lj;
        const double *tj = theta + ((size_t)lj * (size_t)(lj + 1) / 2 + (size_t)abs(mj)) * nq;
        for (size_t k = j; k < N; k++, p++) {
            int lk = prt_sh_degree_of(k), mk = (int)k - lk * lk - lk;
            const double *tk =
                theta + ((size_t)lk * (size_t)(lk + 1) / 2 + (size_t)abs(mk)) * nq;
            self->pair_start[p] = self->entries;
            for (size_t q = 0; q < nq; q++) wjk[q] = wq[q] * tj[q] * tk[q];
            int si = ((mj < 0) + (mk < 0)) == 1 ? -1 : 1; /* sign of m_i */
            int mag[2] = {abs(abs(mj) - abs(mk)), abs(mj) + abs(mk)};
            if (si < 0) { /* m = -mag: ascending m is descending mag */
                int t = mag[0];
                mag[0] = mag[1], mag[1] = t;
            }
            int nmag = (mag[0] == mag[1]) ? 1 : 2;
            int hi = (lj + lk < K) ? lj + lk : K;
            for (int li = abs(lj - lk); li <= hi; li += 2)
                for (int t = 0; t < nmag; t++) {
                    int mi = si * mag[t];
                    if (mag[t] > li || (si < 0 && mag[t] == 0)) continue;
                    double az = azimuth_integral(mi, mj, mk);
                    if (az == 0.0) continue;
                    const double *ti =
                        theta + ((size_t)li * (size_t)(li + 1) / 2 + (size_t)mag[t]) * nq;
                    double pol = 0.0;
                    for (size_t q = 0; q < nq; q++) pol += wjk[q] * ti[q];
                    double v = az * pol;
                    if (fabs(v) < PRT_GAUNT_ZERO) continue;
                    size_t i = prt_sh_index(li, mi);
                    if (i >= k) self->count++; /* the unordered triple, counted once */
                    if (push_entry(self, &cap, i, v)) goto nomem;
                }
        }
    }
    self->pair_start[self->pairs] = self->entries;
    size_t ne = self->entries ? self->entries : 1;
    self->valf = malloc(ne * sizeof *self->valf);
    if (!self->valf) goto nomem;
    for (size_t e = 0; e < self->entries; e++) self->valf[e] = (float)self->val[e];
    goto done;

nomem:
    prt_err_set(err, PRT_ERR_NOMEM, "gaunt: out of memory building pairs of degree %d to %d", L,
                K);
fail:
    prt_gaunt_destroy(&self);
done:
    free(theta);
    free(wq);
    free(wjk);
    return self;
}

void prt_gaunt_destroy(prt_gaunt_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_gaunt_t *self = *self_p;
    free(self->pair_start);
    free(self->idx);
    free(self->val);
    free(self->valf);
    free(self);
    *self_p = NULL;
}

int prt_gaunt_degree(const prt_gaunt_t *self) { return self->degree; }

int prt_gaunt_third_degree(const prt_gaunt_t *self) { return self->third_degree; }

size_t prt_gaunt_third_size(const prt_gaunt_t *self) { return self->nk; }

size_t prt_gaunt_pair_entries(const prt_gaunt_t *self, size_t p, const uint16_t **idx,
                              const double **val)
{
    assert(self && p < self->pairs && idx && val);
    *idx = self->idx + self->pair_start[p];
    *val = self->val + self->pair_start[p];
    return self->pair_start[p + 1] - self->pair_start[p];
}

size_t prt_gaunt_size(const prt_gaunt_t *self) { return self->n; }

size_t prt_gaunt_count(const prt_gaunt_t *self) { return self->count; }

size_t prt_gaunt_packed_count(const prt_gaunt_t *self) { return self->pairs; }

double prt_gaunt_get(const prt_gaunt_t *self, size_t i, size_t j, size_t k)
{
    assert(self);
    size_t t;
    if (i > j) t = i, i = j, j = t;
    if (j > k) t = j, j = k, k = t;
    if (i > j) t = i, i = j, j = t;
    assert(j < self->n && k < self->nk);
    /* Entries of pair (i, j) list the third index k. */
    size_t p = pair_index(self->n, i, j);
    size_t lo = self->pair_start[p], hi = self->pair_start[p + 1];
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (self->idx[mid] < k) lo = mid + 1;
        else hi = mid;
    }
    return (lo < self->pair_start[p + 1] && self->idx[lo] == k) ? self->val[lo] : 0.0;
}

void prt_gaunt_transfer(const prt_gaunt_t *self, const double *c, double *M_packed)
{
    assert(self && c && M_packed);
    const size_t *ps = self->pair_start;
    const uint16_t *idx = self->idx;
    const double *val = self->val;
    /* A pair holds few entries (3.2 on average at L = 7, 4.5 at L = 10): one plain sum. */
    for (size_t p = 0; p < self->pairs; p++) {
        double s = 0.0;
        for (size_t e = ps[p]; e < ps[p + 1]; e++) s += c[idx[e]] * val[e];
        M_packed[p] = s;
    }
}

void prt_gaunt_transfer_f(const prt_gaunt_t *self, const float *c, float *M_packed)
{
    assert(self && c && M_packed);
    const size_t *ps = self->pair_start;
    const uint16_t *idx = self->idx;
    const float *val = self->valf;
    for (size_t p = 0; p < self->pairs; p++) {
        float s = 0.0f;
        for (size_t e = ps[p]; e < ps[p + 1]; e++) s += c[idx[e]] * val[e];
        M_packed[p] = s;
    }
}

/* Vertices per block in prt_gaunt_transfer_batch_f: the lanes of the inner loop. */
#define BATCH 8

void prt_gaunt_transfer_batch_f(const prt_gaunt_t *self, size_t n, const float *c,
                                float *M_packed)
{
    assert(self && (n == 0 || (c && M_packed)));
    /* c of one block, transposed: ct[i * BATCH + v] = coefficient i of vertex v0 + v */
    float ct[PRT_GAUNT_MAX_COUNT * BATCH];
    const size_t NK = self->nk, P = self->pairs;
    const size_t *ps = self->pair_start;
    const uint16_t *idx = self->idx;
    const float *val = self->valf;
    for (size_t v0 = 0; v0 < n; v0 += BATCH) {
        size_t nv = (n - v0 < BATCH) ? n - v0 : BATCH;
        for (size_t i = 0; i < NK; i++)
            for (size_t v = 0; v < BATCH; v++)
                ct[i * BATCH + v] = (v < nv) ? c[(v0 + v) * NK + i] : 0.0f;
        float *out = M_packed + v0 * P;
        for (size_t p = 0; p < P; p++) {
            /* the same sum, in the same order, as prt_gaunt_transfer_f, lane by lane */
            float s[BATCH] = {0};
            for (size_t e = ps[p]; e < ps[p + 1]; e++) {
                const float *ce = ct + (size_t)idx[e] * BATCH;
                float w = val[e];
                for (size_t v = 0; v < BATCH; v++) s[v] += ce[v] * w;
            }
            for (size_t v = 0; v < nv; v++) out[v * P + p] = s[v];
        }
    }
}
