/* simd.c: the vector paths' names and the processor check (see simd.h). */
#include "simd.h"

#include <stdlib.h>
#include <string.h>

static const char *const SIMD_NAMES[] = {"auto", "scalar", "sse2", "avx2"};
#define SIMD_COUNT 4

const char *prt_simd_name(prt_simd_t simd)
{
    if ((int)simd >= 0 && (int)simd < SIMD_COUNT)
        return SIMD_NAMES[simd];
    return "unknown";
}

prt_rc_t prt_simd_parse(const char *name, prt_simd_t *out, prt_err_t *err)
{
    if (name)
        for (int k = 0; k < SIMD_COUNT; k++)
            if (strcmp(name, SIMD_NAMES[k]) == 0) {
                *out = (prt_simd_t)k;
                return PRT_OK;
            }
    return prt_err_set(err, PRT_ERR_ARG, "unknown SIMD path '%s' (expected auto, scalar, sse2 or avx2)",
                       name ? name : "(null)");
}

/* The one place that knows which paths this build holds: the SSE2 and AVX2 kernels are
 * compiled on x86-64 only, and AVX2 runs only when the processor reports it. */
bool prt_simd_available(prt_simd_t simd)
{
    switch (simd) {
    case PRT_SIMD_AUTO:
    case PRT_SIMD_SCALAR:
        return true;
    case PRT_SIMD_SSE2:
#if defined(__x86_64__)
        return true;
#else
        return false;
#endif
    case PRT_SIMD_AVX2:
#if defined(__x86_64__)
        return __builtin_cpu_supports("avx2") != 0;
#else
        return false;
#endif
    }
    return false;
}

/* The widest path available. This function can't fail. */
static prt_simd_t simd_widest(void)
{
    if (prt_simd_available(PRT_SIMD_AVX2))
        return PRT_SIMD_AVX2;
    if (prt_simd_available(PRT_SIMD_SSE2))
        return PRT_SIMD_SSE2;
    return PRT_SIMD_SCALAR;
}

prt_simd_t prt_simd_resolve(prt_simd_t simd)
{
    if (simd != PRT_SIMD_AUTO)
        return simd;
    const char *env = getenv("PRT_SIMD");
    prt_simd_t named = PRT_SIMD_AUTO;
    if (env && prt_simd_parse(env, &named, NULL) == PRT_OK && named != PRT_SIMD_AUTO &&
        prt_simd_available(named))
        return named;
    return simd_widest();
}
