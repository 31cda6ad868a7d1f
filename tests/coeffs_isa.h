/* coeffs_isa.h: the input file of the ISA build test (coeffs_gen.c writes it, coeffs_dump.c
 * reads it), in host byte order:
 *     magic "PRTCIN01" (8 bytes), S, words, V (uint64 each),
 *     dirs (3 S doubles), weights (S doubles), bits (V * words uint64, occlusion.h's rows).
 * The output of coeffs_dump.c, for each degree of COEFFS_ISA_DEGREES in turn: the table
 * (S rows of (K+1)^2 doubles, the padding left out), then the coefficients of every
 * available path in the order scalar, sse2, avx2 (V rows of (K+1)^2 floats each). */
#ifndef PRT_COEFFS_ISA_H
#define PRT_COEFFS_ISA_H

#define COEFFS_ISA_MAGIC "PRTCIN01"

/* The degrees dumped: the default bake's (2L for L = 7), and the largest. */
#define COEFFS_ISA_DEGREES {4, 14, 32}
#define COEFFS_ISA_DEGREE_COUNT 3

#endif
