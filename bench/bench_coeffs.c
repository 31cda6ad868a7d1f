/* bench-coeffs: nanoseconds a vertex of prt_coeffs_from_bits on a mesh's real occlusion bits,
 * for each available SIMD path and degree. The bits of the first --vertices vertices are
 * baked once (the default ray caster, one Fibonacci set); then each path runs over them
 * --repeat times. Prints one key=value line per case:
 *   case=coeffs path=avx2 degree=14 vertices=2048 set_bits=… best_ns=… median_ns=…
 * (set_bits: the mean count of visible directions a vertex).
 * usage: bench-coeffs [--mesh data/bunny00.off] [--directions 1000] [--degrees 14,32]
 *                     [--vertices 2048] [--repeat 9] */
#include "accel.h"
#include "coeffs.h"
#include "mesh.h"
#include "occlusion.h"
#include "sampling.h"
#include "simd.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

enum { MAX_REPEAT = 64 };

static void die(const char *what, const prt_err_t *err)
{
    fprintf(stderr, "bench-coeffs: %s: %s\n", what, err->msg);
    exit(1);
}

int main(int argc, char **argv)
{
    const char *path = "data/bunny00.off", *degrees = "14,32";
    long directions = 1000, vertices = 2048;
    int repeat = 9;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--mesh") && i + 1 < argc) path = argv[++i];
        else if (!strcmp(argv[i], "--directions") && i + 1 < argc) directions = atol(argv[++i]);
        else if (!strcmp(argv[i], "--degrees") && i + 1 < argc) degrees = argv[++i];
        else if (!strcmp(argv[i], "--vertices") && i + 1 < argc) vertices = atol(argv[++i]);
        else if (!strcmp(argv[i], "--repeat") && i + 1 < argc) repeat = atoi(argv[++i]);
        else {
            fprintf(stderr, "usage: bench-coeffs [--mesh FILE] [--directions M] [--degrees K,K]"
                            " [--vertices V] [--repeat N]\n");
            return 2;
        }
    }
    if (repeat < 1) repeat = 1;
    if (repeat > MAX_REPEAT) repeat = MAX_REPEAT;
    if (directions < 1 || vertices < 1) {
        fprintf(stderr, "bench-coeffs: --directions and --vertices must be positive\n");
        return 2;
    }
    prt_err_t err = {0};
    prt_mesh_t *m = NULL;
    prt_accel_t *accel = NULL;
    prt_samples_t s = {0};
    if (prt_mesh_load(path, NULL, &m, &err)) die("mesh", &err);
    if (prt_accel_new(prt_accel_default(), m, &accel, &err)) die("ray casting", &err);
    if (prt_samples_make(PRT_PATTERN_FIBONACCI, (size_t)directions, 0, &s, &err)) die("directions", &err);
    size_t V = (size_t)vertices < m->vertex_count ? (size_t)vertices : m->vertex_count;
    size_t words = prt_occlusion_stride(s.count);
    uint64_t *bits = malloc(V * words * sizeof *bits);
    float *out = malloc(V * 1089 * sizeof *out);
    if (!bits || !out) {
        fprintf(stderr, "bench-coeffs: out of memory\n");
        return 1;
    }
    prt_occlusion_job_t job;
    prt_occlusion_job_init(&job, m, accel, s.dirs, s.count);
    job.v1 = V;
    job.threads = 2;
    if (prt_occlusion_bake(&job, bits, NULL, &err)) die("occlusion", &err);
    size_t set = 0;
    for (size_t k = 0; k < V * words; k++) set += (size_t)__builtin_popcountll(bits[k]);
    const prt_simd_t paths[] = {PRT_SIMD_SCALAR, PRT_SIMD_SSE2, PRT_SIMD_AVX2};
    for (const char *d = degrees; *d;) {
        int K = atoi(d);
        prt_coeffs_t *t = prt_coeffs_new(s.dirs, s.weights, s.count, K, &err);
        if (!t) die("table", &err);
        for (int p = 0; p < 3; p++) {
            if (!prt_simd_available(paths[p])) continue;
            double tm[MAX_REPEAT];
            for (int r = 0; r < repeat; r++) {
                double t0 = now_s();
                if (prt_coeffs_from_bits(t, bits, words, V, paths[p], out, &err)) die("coefficients", &err);
                tm[r] = (now_s() - t0) * 1e9 / (double)V;
            }
            qsort(tm, (size_t)repeat, sizeof *tm, cmp_double);
            printf("case=coeffs path=%s degree=%d vertices=%zu set_bits=%.1f best_ns=%.0f median_ns=%.0f\n",
                   prt_simd_name(paths[p]), K, V, (double)set / (double)V, tm[0], tm[repeat / 2]);
            fflush(stdout);
        }
        prt_coeffs_destroy(&t);
        d = strchr(d, ',');
        if (!d) break;
        d++;
    }
    free(bits);
    free(out);
    prt_samples_free(&s);
    prt_accel_destroy(&accel);
    prt_mesh_destroy(&m);
    return 0;
}
