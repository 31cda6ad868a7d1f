/* rng.h: a small seeded pseudo-random generator (xoshiro256** seeded by splitmix64) whose
 * integer stream is the same on every machine and compiler. The state is a plain struct: copy
 * it to fork a stream, keep one per thread (it is not shared-safe). prt_rng_next,
 * prt_rng_uniform and prt_rng_sphere give the same bits on every conforming platform;
 * prt_rng_normal also calls log(). docs/kernels.md has why. */
#ifndef PRT_RNG_H
#define PRT_RNG_H

#include <stdint.h>

/* Generator state: four 64-bit words, never all zero after prt_rng_seed. */
typedef struct prt_rng {
    uint64_t s[4]; /* xoshiro256** state */
} prt_rng_t;

/* Seeds r from any 64-bit value (0 included) by running splitmix64 four times.
 * This function can't fail. */
void prt_rng_seed(prt_rng_t *r, uint64_t seed);

/* Returns the next 64 uniformly distributed bits. This function can't fail. */
uint64_t prt_rng_next(prt_rng_t *r);

/* Returns a uniform double in [0, 1) with 53 random bits (a multiple of 2^-53).
 * This function can't fail. */
double prt_rng_uniform(prt_rng_t *r);

/* Returns a standard normal deviate (mean 0, variance 1) by Marsaglia's polar method; one
 * deviate a call (the pair's second value is discarded so the state stays four words).
 * This function can't fail. */
double prt_rng_normal(prt_rng_t *r);

/* Fills dir with a unit vector uniformly distributed over the sphere (Marsaglia 1972:
 * a point uniform in the unit disc lifted by Archimedes' map). This function can't fail. */
void prt_rng_sphere(prt_rng_t *r, double dir[3]);

/* A stateless hash of 64 bits to 64: splitmix64's step, (z + golden gamma) finalised. For
 * random numbers keyed by an index (a pixel, a sample) in any order. Can't fail. */
static inline uint64_t prt_mix64(uint64_t z)
{
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

/* The top 53 bits of h as a double in [0, 1). This function can't fail. */
static inline double prt_u01(uint64_t h) { return (double)(h >> 11) * (1.0 / 9007199254740992.0); }

#endif
