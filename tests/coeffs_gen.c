/* coeffs-gen: writes the input of the ISA build test (coeffs_isa.h): a mesh's real
 * occlusion bits for every 16th vertex, over a Fibonacci set, with the set's directions and
 * weights. usage: coeffs-gen MESH OUT [DIRECTIONS (default 1000)] */
#include "accel.h"
#include "coeffs_isa.h"
#include "mesh.h"
#include "occlusion.h"
#include "sampling.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Every how many vertices one is baked. */
#define VERTEX_STEP 16

int main(int argc, char **argv)
{
    if (argc < 3 || argc > 4) {
        fprintf(stderr, "usage: coeffs-gen MESH OUT [DIRECTIONS]\n");
        return 2;
    }
    long M = argc == 4 ? atol(argv[3]) : 1000;
    prt_err_t err = {0};
    prt_mesh_t *m = NULL;
    prt_accel_t *accel = NULL;
    prt_samples_t s = {0};
    uint64_t *bits = NULL;
    FILE *f = NULL;
    int status = 1;
    if (M < 1) {
        fprintf(stderr, "coeffs-gen: bad direction count '%s'\n", argv[3]);
        goto fail;
    }
    if (prt_mesh_load(argv[1], NULL, &m, &err) ||
        prt_accel_new(prt_accel_default(), m, &accel, &err) ||
        prt_samples_make(PRT_PATTERN_FIBONACCI, (size_t)M, 0, &s, &err)) {
        fprintf(stderr, "coeffs-gen: %s\n", err.msg);
        goto fail;
    }
    uint64_t S = s.count, words = prt_occlusion_stride(s.count);
    uint64_t V = (m->vertex_count + VERTEX_STEP - 1) / VERTEX_STEP;
    bits = malloc(V * words * sizeof *bits);
    if (!bits) {
        fprintf(stderr, "coeffs-gen: out of memory\n");
        goto fail;
    }
    prt_occlusion_job_t job;
    prt_occlusion_job_init(&job, m, accel, s.dirs, s.count);
    for (uint64_t r = 0; r < V; r++) {
        job.v0 = r * VERTEX_STEP;
        job.v1 = job.v0 + 1;
        if (prt_occlusion_bake(&job, bits + r * words, NULL, &err)) {
            fprintf(stderr, "coeffs-gen: %s\n", err.msg);
            goto fail;
        }
    }
    f = fopen(argv[2], "wb");
    if (!f || fwrite(COEFFS_ISA_MAGIC, 1, 8, f) != 8 || fwrite(&S, sizeof S, 1, f) != 1 ||
        fwrite(&words, sizeof words, 1, f) != 1 || fwrite(&V, sizeof V, 1, f) != 1 ||
        fwrite(s.dirs, sizeof *s.dirs, 3 * S, f) != 3 * S ||
        fwrite(s.weights, sizeof *s.weights, S, f) != S ||
        fwrite(bits, sizeof *bits, V * words, f) != V * words) {
        fprintf(stderr, "coeffs-gen: cannot write %s\n", argv[2]);
        goto fail;
    }
    if (fclose(f) != 0) {
        f = NULL;
        fprintf(stderr, "coeffs-gen: cannot write %s\n", argv[2]);
        goto fail;
    }
    f = NULL;
    printf("coeffs-gen: %llu directions, %llu vertices of %s\n", (unsigned long long)S,
           (unsigned long long)V, argv[1]);
    status = 0;
fail:
    if (f) fclose(f);
    free(bits);
    prt_samples_free(&s);
    prt_accel_destroy(&accel);
    prt_mesh_destroy(&m);
    return status;
}
