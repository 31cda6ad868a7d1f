/* sampling.c: sampling patterns, Gauss-Legendre rules and hemisphere subsets (see sampling.h). */
#include "sampling.h"

#include "rng.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846

/* The largest point count a pattern may have. */
#define MAX_POINTS ((size_t)1 << 31)

static const char *const PATTERN_NAMES[] = {"elon", "elat", "uni", "zp", "mc", "fibonacci"};
#define PATTERN_COUNT (sizeof PATTERN_NAMES / sizeof PATTERN_NAMES[0])

prt_rc_t prt_pattern_parse(const char *name, prt_pattern_t *out, prt_err_t *err)
{
    for (size_t i = 0; name && i < PATTERN_COUNT; i++)
        if (strcmp(name, PATTERN_NAMES[i]) == 0) {
            *out = (prt_pattern_t)i;
            return PRT_OK;
        }
    return prt_err_set(err, PRT_ERR_ARG,
                       "unknown sampling pattern '%s' (valid: elon, elat, uni, zp, mc, fibonacci)",
                       name ? name : "(null)");
}

const char *prt_pattern_name(prt_pattern_t p)
{
    if ((unsigned)p < PATTERN_COUNT) return PATTERN_NAMES[p];
    return "unknown";
}

/* floor(sqrt(x)) for any size_t, exact. */
static size_t isqrt(size_t x)
{
    size_t r = (size_t)sqrt((double)x);
    while (r > 0 && r * r > x)
        r--;
    while ((r + 1) * (r + 1) <= x)
        r++;
    return r;
}

/* Allocates count directions and weights into a zeroed *s. */
static prt_rc_t samples_alloc(size_t count, prt_samples_t *s, prt_err_t *err)
{
    memset(s, 0, sizeof *s);
    if (count == 0 || count > MAX_POINTS)
        return prt_err_set(err, PRT_ERR_ARG, "pattern of %zu points: need 1 .. %zu", count,
                           MAX_POINTS);
    s->dirs = malloc(3 * count * sizeof *s->dirs);
    s->weights = malloc(count * sizeof *s->weights);
    if (!s->dirs || !s->weights) {
        prt_samples_free(s);
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for a pattern of %zu points", count);
    }
    s->count = count;
    return PRT_OK;
}

void prt_samples_free(prt_samples_t *s)
{
    if (!s) return;
    free(s->dirs);
    free(s->weights);
    memset(s, 0, sizeof *s);
}

/* Writes the direction with cos t = ct, sin t = st, azimuth p to d. */
static inline void put_dir(double *d, double ct, double st, double p)
{
    d[0] = st * cos(p);
    d[1] = st * sin(p);
    d[2] = ct;
}

/* A ring of m equally spaced azimuths 2 pi l / m, l = 0..m-1, at (ct, st), weight w each;
 * writes at point index *j and advances it. */
static void put_ring(prt_samples_t *s, size_t *j, double ct, double st, size_t m, double w)
{
    for (size_t l = 0; l < m; l++, (*j)++) {
        put_dir(s->dirs + 3 * *j, ct, st, 2.0 * PI * (double)l / (double)m);
        s->weights[*j] = w;
    }
}

static prt_rc_t make_elon(size_t n, prt_samples_t *out, prt_err_t *err)
{
    prt_rc_t rc = samples_alloc(n * n, out, err);
    if (rc) return rc;
    size_t j = 0;
    double w = 4.0 * PI / ((double)n * (double)n);
    for (size_t k = 1; k <= n; k++) {
        double z = 1.0 - (2.0 * (double)k - 1.0) / (double)n;
        put_ring(out, &j, z, sqrt((1.0 - z) * (1.0 + z)), n, w);
    }
    return PRT_OK;
}

/* Ring k (1-based) of the equi-latitude and uniform grids: t_k = pi (k - 1/2)/n; the cell
 * of a point in a ring of m is the band t_k +- pi/2n split in m, of area
 * 2 pi (cos(t_k - h) - cos(t_k + h)) / m = 4 pi sin t_k sin h / m, h = pi/2n. */
static inline double ring_theta(size_t k, size_t n) { return PI * ((double)k - 0.5) / (double)n; }

static prt_rc_t make_elat(size_t n, prt_samples_t *out, prt_err_t *err)
{
    size_t count = 0;
    for (size_t k = 1; k <= n; k++)
        count += (size_t)floor((double)n * sin(ring_theta(k, n))) + 1;
    prt_rc_t rc = samples_alloc(count, out, err);
    if (rc) return rc;
    double sh = sin(PI / (2.0 * (double)n));
    size_t j = 0;
    for (size_t k = 1; k <= n; k++) {
        double t = ring_theta(k, n), st = sin(t);
        size_t m = (size_t)floor((double)n * st) + 1;
        put_ring(out, &j, cos(t), st, m, 4.0 * PI * st * sh / (double)m);
    }
    return PRT_OK;
}

static prt_rc_t make_uni(size_t n, prt_samples_t *out, prt_err_t *err)
{
    prt_rc_t rc = samples_alloc(n * n, out, err);
    if (rc) return rc;
    double sh = sin(PI / (2.0 * (double)n));
    size_t j = 0;
    for (size_t k = 1; k <= n; k++) {
        double t = ring_theta(k, n), st = sin(t);
        put_ring(out, &j, cos(t), st, n, 4.0 * PI * st * sh / (double)n);
    }
    return PRT_OK;
}

static prt_rc_t make_mc(size_t n, uint64_t seed, prt_samples_t *out, prt_err_t *err)
{
    prt_rc_t rc = samples_alloc(n * n, out, err);
    if (rc) return rc;
    prt_rng_t rng;
    prt_rng_seed(&rng, seed);
    double w = 4.0 * PI / ((double)n * (double)n);
    size_t j = 0;
    for (size_t k = 0; k < n; k++)
        for (size_t l = 0; l < n; l++, j++) {
            /* Uniform in z and p is uniform in area (Archimedes). */
            double u = prt_rng_uniform(&rng), v = prt_rng_uniform(&rng);
            double z = 1.0 - 2.0 * ((double)k + u) / (double)n;
            put_dir(out->dirs + 3 * j, z, sqrt((1.0 - z) * (1.0 + z)),
                    2.0 * PI * ((double)l + v) / (double)n);
            out->weights[j] = w;
        }
    return PRT_OK;
}

static prt_rc_t make_fibonacci(size_t M, prt_samples_t *out, prt_err_t *err)
{
    prt_rc_t rc = samples_alloc(M, out, err);
    if (rc) return rc;
    /* The golden angle pi (3 - sqrt 5) as a fraction of a turn: 2 - phi. */
    const double turn = 0.38196601125010515180;
    double w = 4.0 * PI / (double)M;
    for (size_t k = 0; k < M; k++) {
        double z = 1.0 - (2.0 * (double)k + 1.0) / (double)M;
        double f = (double)k * turn;
        f -= floor(f);
        put_dir(out->dirs + 3 * k, z, sqrt((1.0 - z) * (1.0 + z)), 2.0 * PI * f);
        out->weights[k] = w;
    }
    return PRT_OK;
}

prt_rc_t prt_samples_make(prt_pattern_t p, size_t target_M, uint64_t seed, prt_samples_t *out,
                          prt_err_t *err)
{
    memset(out, 0, sizeof *out);
    if (target_M > MAX_POINTS)
        return prt_err_set(err, PRT_ERR_ARG, "M = %zu is too large (at most %zu points)", target_M,
                           MAX_POINTS);
    size_t n = (p == PRT_PATTERN_ZP) ? isqrt(target_M / 2)
             : (p == PRT_PATTERN_FIBONACCI) ? target_M : isqrt(target_M);
    if (n < 1)
        return prt_err_set(err, PRT_ERR_ARG, "M = %zu is too small for the %s pattern (need M >= %d)",
                           target_M, prt_pattern_name(p), p == PRT_PATTERN_ZP ? 2 : 1);
    switch (p) {
    case PRT_PATTERN_ELON: return make_elon(n, out, err);
    case PRT_PATTERN_ELAT: return make_elat(n, out, err);
    case PRT_PATTERN_UNI: return make_uni(n, out, err);
    case PRT_PATTERN_ZP: return prt_samples_gauss_product(n, 2 * n, out, err);
    case PRT_PATTERN_MC: return make_mc(n, seed, out, err);
    case PRT_PATTERN_FIBONACCI: return make_fibonacci(n, out, err);
    }
    return prt_err_set(err, PRT_ERR_ARG, "unknown sampling pattern %d", (int)p);
}

/* P_n(x) and P_{n-1}(x) by the three-term recurrence (stable for |x| <= 1). */
static void legendre_pair(size_t n, double x, double *pn, double *pn1)
{
    double p0 = 1.0, p1 = x;
    if (n == 0) {
        *pn = 1.0, *pn1 = 0.0;
        return;
    }
    for (size_t j = 2; j <= n; j++) {
        double jj = (double)j;
        double p2 = ((2.0 * jj - 1.0) * x * p1 - (jj - 1.0) * p0) / jj;
        p0 = p1;
        p1 = p2;
    }
    *pn = p1;
    *pn1 = p0;
}

/* P_n'(x) from P_n, P_{n-1}: n (x P_n - P_{n-1}) / (x^2 - 1), |x| < 1. */
static inline double legendre_deriv(size_t n, double x, double pn, double pn1)
{
    return (double)n * (x * pn - pn1) / ((x - 1.0) * (x + 1.0));
}

prt_rc_t prt_gauss_legendre(size_t n, double *x, double *w, prt_err_t *err)
{
    if (n == 0) return prt_err_set(err, PRT_ERR_ARG, "Gauss-Legendre rule of 0 nodes");
    double dn = (double)n;
    /* Root k = 1..ceil(n/2) counted from +1 (the largest); mirrored to the negative half. */
    for (size_t k = 1; 2 * k <= n + 1; k++) {
        double xk, pn, pn1;
        if (2 * k == n + 1) {
            xk = 0.0; /* the middle root of an odd rule */
            legendre_pair(n, xk, &pn, &pn1);
        } else {
            /* Tricomi's asymptotic guess. */
            xk = (1.0 - 1.0 / (8.0 * dn * dn) + 1.0 / (8.0 * dn * dn * dn)) *
                 cos(PI * (4.0 * (double)k - 1.0) / (4.0 * dn + 2.0));
            int it, converged = 0;
            for (it = 0; it < 100; it++) {
                legendre_pair(n, xk, &pn, &pn1);
                double dx = pn / legendre_deriv(n, xk, pn, pn1);
                xk -= dx;
                if (!isfinite(xk) || xk <= -1.0 || xk >= 1.0) break;
                if (converged) break; /* one more step after the step fell to rounding */
                if (fabs(dx) <= 4.0 * DBL_EPSILON) converged = 1;
            }
            if (!converged || !isfinite(xk) || xk <= 0.0 || xk >= 1.0)
                return prt_err_set(err, PRT_ERR_NUMERIC,
                                   "Gauss-Legendre n = %zu: Newton did not converge at root %zu",
                                   n, k);
            legendre_pair(n, xk, &pn, &pn1);
        }
        double dp = legendre_deriv(n, xk, pn, pn1);
        double wk = 2.0 / ((1.0 - xk) * (1.0 + xk) * dp * dp);
        x[k - 1] = -xk;
        w[k - 1] = wk;
        x[n - k] = xk; /* last, so an odd rule's middle node is +0 */
        w[n - k] = wk;
    }
    for (size_t i = 1; i < n; i++)
        if (!(x[i - 1] < x[i]))
            return prt_err_set(err, PRT_ERR_NUMERIC,
                               "Gauss-Legendre n = %zu: nodes %zu and %zu coincide", n, i - 1, i);
    return PRT_OK;
}

prt_rc_t prt_samples_gauss_product(size_t rings, size_t azimuths, prt_samples_t *out,
                                   prt_err_t *err)
{
    memset(out, 0, sizeof *out);
    if (rings == 0 || azimuths == 0 || azimuths > MAX_POINTS / rings)
        return prt_err_set(err, PRT_ERR_ARG,
                           "Gauss product rule of %zu rings x %zu azimuths: need 1 .. %zu points",
                           rings, azimuths, MAX_POINTS);
    prt_rc_t rc;
    double *x = malloc(rings * sizeof *x), *g = malloc(rings * sizeof *g);
    if (!x || !g) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu Gauss-Legendre nodes", rings);
        goto fail;
    }
    if ((rc = prt_gauss_legendre(rings, x, g, err))) goto fail;
    if ((rc = samples_alloc(rings * azimuths, out, err))) goto fail;
    size_t j = 0;
    for (size_t r = 0; r < rings; r++) {
        double z = x[rings - 1 - r]; /* from +z down */
        put_ring(out, &j, z, sqrt((1.0 - z) * (1.0 + z)), azimuths,
                 g[rings - 1 - r] * 2.0 * PI / (double)azimuths);
    }
    free(x);
    free(g);
    return PRT_OK;
fail:
    free(x);
    free(g);
    prt_samples_free(out);
    return rc;
}

size_t prt_samples_hemisphere(const prt_samples_t *s, const double normal[3], size_t *indices)
{
    size_t c = 0;
    for (size_t j = 0; j < s->count; j++) {
        const double *d = s->dirs + 3 * j;
        if (d[0] * normal[0] + d[1] * normal[1] + d[2] * normal[2] > 0.0)
            indices[c++] = j;
    }
    return c;
}
