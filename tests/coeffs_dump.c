/* coeffs-dump: the table and the coefficients of an ISA test input (coeffs_isa.h) for every
 * available path, written to OUT. Built twice (baseline x86-64, and Haswell with AVX2 and
 * FMA open to the compiler) from the kernel's own sources: the two outputs must be the same
 * bytes. Exits 1 when a path's coefficients differ from the scalar path's.
 * usage: coeffs-dump IN OUT */
#include "coeffs.h"
#include "coeffs_isa.h"
#include "simd.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Reads n items of size bytes into a fresh array, or NULL. */
static void *read_array(FILE *f, size_t size, uint64_t n)
{
    if (n > SIZE_MAX / size / 2)
        return NULL;
    void *p = malloc(n * size + 1);
    if (p && fread(p, size, n, f) != n) {
        free(p);
        return NULL;
    }
    return p;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: coeffs-dump IN OUT\n");
        return 2;
    }
    const int degrees[COEFFS_ISA_DEGREE_COUNT] = COEFFS_ISA_DEGREES;
    const prt_simd_t paths[] = {PRT_SIMD_SCALAR, PRT_SIMD_SSE2, PRT_SIMD_AVX2};
    prt_err_t err = {0};
    FILE *in = NULL, *out = NULL;
    double *dirs = NULL, *weights = NULL;
    uint64_t *bits = NULL;
    float *c = NULL, *base = NULL;
    prt_coeffs_t *t = NULL;
    int status = 1;
    char magic[8];
    uint64_t S = 0, words = 0, V = 0;
    in = fopen(argv[1], "rb");
    if (!in || fread(magic, 1, 8, in) != 8 || memcmp(magic, COEFFS_ISA_MAGIC, 8) != 0 ||
        fread(&S, sizeof S, 1, in) != 1 || fread(&words, sizeof words, 1, in) != 1 ||
        fread(&V, sizeof V, 1, in) != 1 || S == 0 || S > ((uint64_t)1 << 31) ||
        words != (S + 63) / 64 || V == 0 || V > ((uint64_t)1 << 24) ||
        !(dirs = read_array(in, sizeof *dirs, 3 * S)) ||
        !(weights = read_array(in, sizeof *weights, S)) ||
        !(bits = read_array(in, sizeof *bits, V * words))) {
        fprintf(stderr, "coeffs-dump: %s: not a readable ISA test input\n", argv[1]);
        goto fail;
    }
    out = fopen(argv[2], "wb");
    if (!out) {
        fprintf(stderr, "coeffs-dump: cannot write %s\n", argv[2]);
        goto fail;
    }
    for (int d = 0; d < COEFFS_ISA_DEGREE_COUNT; d++) {
        t = prt_coeffs_new(dirs, weights, (size_t)S, degrees[d], &err);
        if (!t) {
            fprintf(stderr, "coeffs-dump: %s\n", err.msg);
            goto fail;
        }
        size_t N = prt_coeffs_count(t), stride = prt_coeffs_table_stride(t);
        for (uint64_t s = 0; s < S; s++)
            if (fwrite(prt_coeffs_table(t) + s * stride, sizeof(double), N, out) != N) {
                fprintf(stderr, "coeffs-dump: cannot write %s\n", argv[2]);
                goto fail;
            }
        free(c);
        free(base);
        c = malloc(V * N * sizeof *c);
        base = malloc(V * N * sizeof *base);
        if (!c || !base) {
            fprintf(stderr, "coeffs-dump: out of memory\n");
            goto fail;
        }
        for (int p = 0; p < 3; p++) {
            if (!prt_simd_available(paths[p]))
                continue;
            if (prt_coeffs_from_bits(t, bits, (size_t)words, (size_t)V, paths[p], c, &err)) {
                fprintf(stderr, "coeffs-dump: %s\n", err.msg);
                goto fail;
            }
            if (p == 0)
                memcpy(base, c, V * N * sizeof *c);
            else if (memcmp(base, c, V * N * sizeof *c) != 0) {
                fprintf(stderr, "coeffs-dump: degree %d: path %s differs from scalar\n", degrees[d],
                        prt_simd_name(paths[p]));
                goto fail;
            }
            if (fwrite(c, sizeof *c, V * N, out) != V * N) {
                fprintf(stderr, "coeffs-dump: cannot write %s\n", argv[2]);
                goto fail;
            }
            printf("coeffs-dump: degree %d, path %s, %llu vertices\n", degrees[d],
                   prt_simd_name(paths[p]), (unsigned long long)V);
        }
        prt_coeffs_destroy(&t);
    }
    if (fclose(out) != 0) {
        out = NULL;
        fprintf(stderr, "coeffs-dump: cannot write %s\n", argv[2]);
        goto fail;
    }
    out = NULL;
    status = 0;
fail:
    if (in) fclose(in);
    if (out) fclose(out);
    prt_coeffs_destroy(&t);
    free(dirs);
    free(weights);
    free(bits);
    free(c);
    free(base);
    return status;
}
