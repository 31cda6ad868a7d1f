/* rng.c: xoshiro256** seeded by splitmix64 (see rng.h). */
#include "rng.h"

#include <math.h>

static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = prt_mix64(*x);
    *x += 0x9e3779b97f4a7c15ULL;
    return z;
}

static inline uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

void prt_rng_seed(prt_rng_t *r, uint64_t seed)
{
    uint64_t x = seed;
    for (int i = 0; i < 4; i++)
        r->s[i] = splitmix64(&x);
    /* splitmix64 is a bijection of its counter, so four consecutive outputs are never all
     * zero; keep the guard anyway since an all-zero state would stick forever. */
    if (!(r->s[0] | r->s[1] | r->s[2] | r->s[3]))
        r->s[0] = 1;
}

uint64_t prt_rng_next(prt_rng_t *r)
{
    uint64_t *s = r->s;
    uint64_t result = rotl(s[1] * 5, 7) * 9;
    uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

double prt_rng_uniform(prt_rng_t *r)
{
    return (double)(prt_rng_next(r) >> 11) * 0x1p-53;
}

/* A uniform double in (-1, 1), symmetric and a multiple of 2^-52. */
static inline double uniform_pm1(prt_rng_t *r)
{
    return 2.0 * prt_rng_uniform(r) - 1.0;
}

double prt_rng_normal(prt_rng_t *r)
{
    for (;;) {
        double u = uniform_pm1(r), v = uniform_pm1(r);
        double s = u * u + v * v;
        if (s > 0.0 && s < 1.0)
            return u * sqrt(-2.0 * log(s) / s);
    }
}

void prt_rng_sphere(prt_rng_t *r, double dir[3])
{
    for (;;) {
        double u = uniform_pm1(r), v = uniform_pm1(r);
        double s = u * u + v * v;
        if (s < 1.0) {
            double k = 2.0 * sqrt(1.0 - s);
            dir[0] = u * k;
            dir[1] = v * k;
            dir[2] = 1.0 - 2.0 * s;
            return;
        }
    }
}
