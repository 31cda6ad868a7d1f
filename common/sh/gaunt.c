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

/* The polar side of a table being built: the factors at the nodes and the weighted product
 * of the two factors in hand. */
typedef struct polar {
    size_t nq;     /* Gauss-Legendre nodes */
    double *wq;    /* nq: their weights */
    double *theta; /* Theta_l^m at the nodes, polar_factors' layout */
    double *w2;    /* nq: wq times the two factors of the pair in hand (polar_pair) */
} polar_t;

/* Allocates p's weights and scratch for nq nodes (theta is polar_factors' to fill). Returns
 * 0, or -1 when out of memory (free p with polar_free either way). */
static int polar_alloc(polar_t *p, size_t nq)
{
    p->nq = nq;
    p->wq = malloc(nq * sizeof *p->wq);
    p->w2 = malloc(nq * sizeof *p->w2);
    return (p->wq && p->w2) ? 0 : -1;
}

static void polar_free(polar_t *p)
{
    free(p->theta);
    free(p->wq);
    free(p->w2);
}

/* The row of Theta_l^am (am = |m|) at the nodes. */
static inline const double *polar_row(const polar_t *p, int l, int am)
{
    return p->theta + ((size_t)l * (size_t)(l + 1) / 2 + (size_t)am) * p->nq;
}

/* Takes the pair of factors (la, ma), (lb, mb) in hand: w2[q] = wq[q] Theta_a(x_q) Theta_b(x_q). */
static void polar_pair(polar_t *p, int la, int ma, int lb, int mb)
{
    const double *ta = polar_row(p, la, abs(ma)), *tb = polar_row(p, lb, abs(mb));
    for (size_t q = 0; q < p->nq; q++) p->w2[q] = p->wq[q] * ta[q] * tb[q];
}

/* G of the pair in hand and the third factor of degree l and order magnitude am, az being
 * the three orders' azimuthal integral: az times the polar sum over the nodes, in node
 * order; 0 when its magnitude is below PRT_GAUNT_ZERO. */
static double polar_value(const polar_t *p, double az, int l, int am)
{
    const double *tc = polar_row(p, l, am);
    double pol = 0.0;
    for (size_t q = 0; q < p->nq; q++) pol += p->w2[q] * tc[q];
    double v = az * pol;
    return (fabs(v) < PRT_GAUNT_ZERO) ? 0.0 : v;
}

/* The orders m3 the selection rules leave a third factor beside orders m1, m2
 * (|m3| = ||m1| - |m2|| or |m1| + |m2|, negative when exactly one of m1, m2 is), ascending,
 * into m3; returns how many (1 or 2). */
static int third_orders(int m1, int m2, int m3[2])
{
    int lo = abs(abs(m1) - abs(m2)), hi = abs(m1) + abs(m2), n = 0;
    if (((m1 < 0) + (m2 < 0)) != 1) {
        m3[n++] = lo;
        if (hi != lo) m3[n++] = hi;
    } else {
        if (hi != lo) m3[n++] = -hi;
        if (lo != 0) m3[n++] = -lo;
    }
    return n;
}

/* A table with its sizes set and nothing stored, for pairs of degree <= L and a third index
 * of degree <= K; NULL when out of memory. */
static prt_gaunt_t *table_alloc(int L, int K)
{
    prt_gaunt_t *self = calloc(1, sizeof *self);
    if (!self) return NULL;
    size_t N = prt_sh_count(L);
    self->degree = L;
    self->n = N;
    self->third_degree = K;
    self->nk = prt_sh_count(K);
    self->pairs = N * (N + 1) / 2;
    return self;
}

/* Makes the float copy of the stored values. Returns 0, or -1 when out of memory. */
static int float_copy(prt_gaunt_t *self)
{
    size_t ne = self->entries ? self->entries : 1;
    self->valf = malloc(ne * sizeof *self->valf);
    if (!self->valf) return -1;
    for (size_t e = 0; e < self->entries; e++) self->valf[e] = (float)self->val[e];
    return 0;
}

/* The non-zero triples a <= b <= c of prt_gaunt_new while they are found. */
typedef struct triple_list {
    triple_t *t; /* the triples, in the order found */
    size_t n;    /* how many */
    size_t cap;  /* room */
} triple_list_t;

/* Appends (a, b, c, v) to list. Returns 0, or -1 when out of memory. */
static int triple_push(triple_list_t *list, size_t a, size_t b, size_t c, double v)
{
    if (list->n == list->cap) {
        size_t nc = list->cap ? 2 * list->cap : 1024;
        triple_t *nt = realloc(list->t, nc * sizeof *nt);
        if (!nt) return -1;
        list->t = nt;
        list->cap = nc;
    }
    list->t[list->n++] = (triple_t){(uint32_t)a, (uint32_t)b, (uint32_t)c, v};
    return 0;
}

/* Appends to list the non-zero triples (a, b, c), b <= c, degree <= L, whose first two
 * factors a = (l1, m1) <= b = (l2, m2) are the pair in hand (polar_pair). Returns 0, or -1
 * when out of memory. */
static int collect_thirds(const polar_t *p, int L, int l1, int m1, int l2, int m2,
                          triple_list_t *list)
{
    size_t a = prt_sh_index(l1, m1), b = prt_sh_index(l2, m2);
    int m3s[2], n3 = third_orders(m1, m2, m3s);
    int lo = l2; /* c >= b needs l3 >= l2, and l2 >= l2 - l1 */
    if ((l1 + l2 + lo) % 2) lo++;
    int hi = (l1 + l2 < L) ? l1 + l2 : L;
    for (int l3 = lo; l3 <= hi; l3 += 2)
        for (int t = 0; t < n3; t++) {
            int m3 = m3s[t];
            if (abs(m3) > l3) continue;
            size_t c = prt_sh_index(l3, m3);
            if (c < b) continue;
            double az = azimuth_integral(m1, m2, m3);
            if (az == 0.0) continue;
            double v = polar_value(p, az, l3, abs(m3));
            if (v == 0.0) continue;
            if (triple_push(list, a, b, c, v)) return -1;
        }
    return 0;
}

/* The candidates a <= b <= c of degree <= L that pass the selection rules, integrated: the
 * non-zero ones into list. Returns 0, or -1 when out of memory. */
static int collect_triples(polar_t *p, int L, triple_list_t *list)
{
    for (int l1 = 0; l1 <= L; l1++)
        for (int m1 = -l1; m1 <= l1; m1++) {
            size_t a = prt_sh_index(l1, m1);
            for (int l2 = l1; l2 <= L; l2++)
                for (int m2 = -l2; m2 <= l2; m2++) {
                    if (prt_sh_index(l2, m2) < a) continue;
                    polar_pair(p, l1, m1, l2, m2);
                    if (collect_thirds(p, L, l1, m1, l2, m2, list)) return -1;
                }
        }
    return 0;
}

/* Stores entry (i, v) at the cursor of pair (j, k) and moves the cursor on. */
static inline void bucket_put(prt_gaunt_t *self, size_t *cur, size_t j, size_t k, size_t i,
                              double v)
{
    size_t e = cur[pair_index(self->n, j, k)]++;
    self->idx[e] = (uint16_t)i, self->val[e] = v;
}

/* Sorts each pair's short list by i (insertion sort). This function can't fail. */
static void sort_pairs(prt_gaunt_t *self)
{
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
}

/* Expands each triple of list into its distinct (pair, i) entries of self, bucketed by pair,
 * each pair's entries by i ascending. Returns 0, or -1 when out of memory. */
static int bucket_triples(prt_gaunt_t *self, const triple_list_t *list)
{
    const size_t N = self->n;
    self->pair_start = calloc(self->pairs + 1, sizeof *self->pair_start);
    if (!self->pair_start) return -1;
    for (size_t t = 0; t < list->n; t++) {
        size_t a = list->t[t].a, b = list->t[t].b, c = list->t[t].c;
        self->pair_start[pair_index(N, a, b) + 1]++;             /* i = c */
        if (b != c) self->pair_start[pair_index(N, a, c) + 1]++; /* i = b */
        if (a != b) self->pair_start[pair_index(N, b, c) + 1]++; /* i = a */
    }
    for (size_t p = 0; p < self->pairs; p++) self->pair_start[p + 1] += self->pair_start[p];
    self->entries = self->pair_start[self->pairs];
    size_t ne = self->entries ? self->entries : 1;
    self->idx = malloc(ne * sizeof *self->idx);
    self->val = malloc(ne * sizeof *self->val);
    if (!self->idx || !self->val) return -1;
    /* Fill with a moving cursor per pair (pair_start shifted by one, restored after). */
    size_t *cur = self->pair_start;
    for (size_t t = 0; t < list->n; t++) {
        size_t a = list->t[t].a, b = list->t[t].b, c = list->t[t].c;
        double v = list->t[t].v;
        bucket_put(self, cur, a, b, c, v);
        if (b != c) bucket_put(self, cur, a, c, b, v);
        if (a != b) bucket_put(self, cur, b, c, a, v);
    }
    for (size_t p = self->pairs; p > 0; p--) cur[p] = cur[p - 1];
    cur[0] = 0;
    sort_pairs(self);
    return 0;
}

prt_gaunt_t *prt_gaunt_new(int L, prt_err_t *err)
{
    prt_gaunt_t *self = NULL;
    polar_t pol = {0};
    triple_list_t trip = {0};

    if (L < 0 || L > PRT_GAUNT_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG, "gaunt: degree %d is outside 0 .. %d", L,
                    PRT_GAUNT_MAX_DEGREE);
        return NULL;
    }
    if (!(self = table_alloc(L, L))) goto nomem;
    size_t nq = (size_t)(3 * L + 2) / 2; /* 2 nq - 1 >= 3L */
    if (polar_alloc(&pol, nq)) goto nomem;
    if (!(pol.theta = polar_factors(L, nq, pol.wq, err))) goto fail;
    if (collect_triples(&pol, L, &trip)) goto nomem;
    self->count = trip.n;
    if (bucket_triples(self, &trip) || float_copy(self)) goto nomem;
    goto done;

nomem:
    prt_err_set(err, PRT_ERR_NOMEM, "gaunt: out of memory building degree %d", L);
fail:
    prt_gaunt_destroy(&self);
done:
    polar_free(&pol);
    free(trip.t);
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

/* Appends to self the entries of pair (j, k), the pair in hand (polar_pair): every non-zero
 * G(i, j, k), i of degree <= K, by degree ascending and within a degree by order ascending
 * (so i ascends); counts the triples with i >= k. Returns 0, or -1 when out of memory. */
static int pair_thirds(prt_gaunt_t *self, size_t *cap, const polar_t *p, size_t j, size_t k)
{
    const int K = self->third_degree;
    int lj = prt_sh_degree_of(j), mj = (int)j - lj * lj - lj;
    int lk = prt_sh_degree_of(k), mk = (int)k - lk * lk - lk;
    int mis[2], ni = third_orders(mj, mk, mis);
    int hi = (lj + lk < K) ? lj + lk : K;
    for (int li = abs(lj - lk); li <= hi; li += 2)
        for (int t = 0; t < ni; t++) {
            int mi = mis[t];
            if (abs(mi) > li) continue;
            double az = azimuth_integral(mi, mj, mk);
            if (az == 0.0) continue;
            double v = polar_value(p, az, li, abs(mi));
            if (v == 0.0) continue;
            size_t i = prt_sh_index(li, mi);
            if (i >= k) self->count++; /* the unordered triple, counted once */
            if (push_entry(self, cap, i, v)) return -1;
        }
    return 0;
}

prt_gaunt_t *prt_gaunt_new_pairs(int L, int K, prt_err_t *err)
{
    prt_gaunt_t *self = NULL;
    polar_t pol = {0};
    size_t cap = 0;

    if (L < 0 || K < L || K > 2 * L || K > PRT_GAUNT_MAX_DEGREE) {
        prt_err_set(err, PRT_ERR_ARG,
                    "gaunt: pair degree %d and third degree %d are not 0 <= L <= K <= "
                    "min(2L, %d)",
                    L, K, PRT_GAUNT_MAX_DEGREE);
        return NULL;
    }
    if (!(self = table_alloc(L, K))) goto nomem;
    /* Polar factors for degrees <= K at nq nodes, exact for the polynomial degree
     * lj + lk + li <= 2L + K. */
    size_t nq = (size_t)(2 * L + K + 2) / 2;
    self->pair_start = calloc(self->pairs + 1, sizeof *self->pair_start);
    if (polar_alloc(&pol, nq) || !self->pair_start) goto nomem;
    if (!(pol.theta = polar_factors(K, nq, pol.wq, err))) goto fail;

    /* Pair by pair in packed order. */
    size_t p = 0;
    for (size_t j = 0; j < self->n; j++)
        for (size_t k = j; k < self->n; k++, p++) {
            int lj = prt_sh_degree_of(j), lk = prt_sh_degree_of(k);
            self->pair_start[p] = self->entries;
            polar_pair(&pol, lj, (int)j - lj * lj - lj, lk, (int)k - lk * lk - lk);
            if (pair_thirds(self, &cap, &pol, j, k)) goto nomem;
        }
    self->pair_start[self->pairs] = self->entries;
    if (float_copy(self)) goto nomem;
    goto done;

nomem:
    prt_err_set(err, PRT_ERR_NOMEM, "gaunt: out of memory building pairs of degree %d to %d", L,
                K);
fail:
    prt_gaunt_destroy(&self);
done:
    polar_free(&pol);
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
