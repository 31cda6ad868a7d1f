/* simd.h: the vector paths a kernel may take, chosen at run time from what the processor
 * has. Every path of a kernel gives the same bytes; the choice changes speed only. */
#ifndef PRT_SIMD_H
#define PRT_SIMD_H

#include "prt_error.h"

#include <stdbool.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum prt_simd {
    PRT_SIMD_AUTO = 0,   /* the best path available (PRT_SIMD in the environment may name one) */
    PRT_SIMD_SCALAR = 1, /* plain C, the baseline build */
    PRT_SIMD_SSE2 = 2,   /* 128-bit vectors (every x86-64) */
    PRT_SIMD_AVX2 = 3    /* 256-bit vectors, when the processor has AVX2 */
} prt_simd_t;

/* The name of a path ("auto", "scalar", "sse2", "avx2"), "unknown" else. Can't fail. */
const char *prt_simd_name(prt_simd_t simd);

/* Parses a name into *out. PRT_OK, or PRT_ERR_ARG naming the value. */
prt_rc_t prt_simd_parse(const char *name, prt_simd_t *out, prt_err_t *err);

/* True when this build and processor can run the path (AUTO and SCALAR always). */
bool prt_simd_available(prt_simd_t simd);

/* The path AUTO stands for: PRT_SIMD from the environment (scalar, sse2 or avx2) when it
 * names an available path, else (unset, unknown or unavailable name) the widest available.
 * Any other value is returned as it is. This function can't fail. */
prt_simd_t prt_simd_resolve(prt_simd_t simd);

#ifdef __cplusplus
}
#endif

#endif
