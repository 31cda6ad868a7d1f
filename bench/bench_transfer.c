/* bench_transfer.c: transfer-matrix figures of both routes of transfer.h.
 *
 *   bench-transfer [--mesh FILE] [--directions 1000] [--order 7] [--vertices V] [--threads T]
 *                  [--repeat 3] [--accel NAME]
 *
 * With a mesh the bits are its real occlusion bits (occlusion.h, Fibonacci directions, the
 * default eps and backend), baked once first (occlusion_seconds=); without one, V (default
 * 37,706, the bunny's count) seeded random hemisphere-like rows: a random normal per vertex,
 * directions below its tangent plane occluded, a fifth of the rest occluded at random.
 * --vertices takes the first V vertices of a mesh.
 *
 * The vertices are cut into jobs of PRT_TRANSFER_BLOCK that T threads take from a shared
 * counter (as the worker's threads do), BLAS on one thread each. Lines, key=value:
 *   bits=mesh|random vertices= directions= visible_fraction= [occlusion_seconds=]
 *   route=sgemm vertices= directions= order= coefficients= packed= threads= seconds=
 *       us_per_vertex= gflops= [same_bytes_one_call=yes|no]   (gflops: 2 V S packed flops
 *       of the dense product; same_bytes_one_call: whether the T-thread result equals one
 *       call over all V vertices on one thread, byte for byte)
 *   route=gaunt ... projection_degree= triples= prepare_ms= seconds= us_per_vertex= gflops=
 *       max_abs_diff_vs_sgemm= rel_frobenius_diff=
 *   check=sgemm_block rows= cols= inner= blas_threads= seconds= gflops=   (one bare
 *       cblas_sgemm of METHOD.md's shape, for the record: with 1 and with T BLAS threads)
 * Timed figures are the best of --repeat runs: the machine may be shared. Nothing here passes
 * or fails. */
#include "accel.h"
#include "gaunt.h"
#include "mesh.h"
#include "occlusion.h"
#include "rng.h"
#include "sampling.h"
#include "transfer.h"

#include <cblas.h>
#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void die(const char *what, const prt_err_t *err)
{
    fprintf(stderr, "bench-transfer: %s%s%s\n", what, err ? ": " : "", err ? err->msg : "");
    exit(1);
}

/* A splitmix64 step: the seeded stream of the random bits. */
static uint64_t next_u64(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

/* The work shared by the threads of one timed run. */
typedef struct run {
    const prt_transfer_t *tr;          /* SGEMM route */
    const prt_transfer_gaunt_t *route; /* Gaunt route, or NULL for the SGEMM route */
    const uint64_t *bits;              /* V rows of `words` words */
    size_t words;                      /* words a row */
    size_t V;                          /* vertices */
    size_t packed;                     /* floats a vertex in out */
    float *out;                        /* V x packed */
    atomic_size_t next;                /* next job's first vertex */
    atomic_int failed;                 /* a call failed */
} run_t;

static void *run_thread(void *arg)
{
    run_t *r = arg;
    for (;;) {
        size_t v0 = atomic_fetch_add(&r->next, PRT_TRANSFER_BLOCK);
        if (v0 >= r->V) break;
        size_t n = r->V - v0 < PRT_TRANSFER_BLOCK ? r->V - v0 : PRT_TRANSFER_BLOCK;
        prt_rc_t rc = r->route
                          ? prt_transfer_from_bits_gaunt(r->route, r->bits + v0 * r->words,
                                                         r->words, n, r->out + v0 * r->packed, NULL)
                          : prt_transfer_from_bits(r->tr, r->bits + v0 * r->words, r->words, n,
                                                   r->out + v0 * r->packed, NULL);
        if (rc != PRT_OK) atomic_store(&r->failed, 1);
    }
    return NULL;
}

/* Best time of `repeat` runs of the route over all vertices on `threads` threads. */
static double time_route(run_t *r, int threads, int repeat)
{
    double best = INFINITY;
    for (int k = 0; k < repeat; k++) {
        atomic_store(&r->next, 0);
        atomic_store(&r->failed, 0);
        pthread_t th[64];
        double t0 = now_s();
        int started = 0;
        for (int i = 1; i < threads; i++)
            if (pthread_create(&th[started], NULL, run_thread, r) == 0) started++;
        run_thread(r);
        for (int i = 0; i < started; i++) pthread_join(th[i], NULL);
        double t = now_s() - t0;
        if (atomic_load(&r->failed)) die("a transfer call failed", NULL);
        if (t < best) best = t;
    }
    return best;
}

/* Sets OpenBLAS's thread count (when it is OpenBLAS); returns the count now in force. */
static int blas_threads(int n)
{
    void *self = dlopen(NULL, RTLD_NOW);
    void *get = self ? dlsym(self, "openblas_get_num_threads") : NULL;
    void *set = self ? dlsym(self, "openblas_set_num_threads") : NULL;
    if (self) dlclose(self);
    if (!get || !set) return 0;
    int (*getf)(void);
    void (*setf)(int);
    memcpy(&getf, &get, sizeof get);
    memcpy(&setf, &set, sizeof set);
    setf(n);
    return getf();
}

/* One bare rows x inner x cols SGEMM with `threads` BLAS threads, best of repeat. */
static void check_sgemm(size_t rows, size_t inner, size_t cols, int threads, int repeat)
{
    float *A = malloc(rows * inner * sizeof *A), *B = malloc(inner * cols * sizeof *B),
          *C = malloc(rows * cols * sizeof *C);
    if (!A || !B || !C) die("out of memory", NULL);
    uint64_t seed = 5;
    for (size_t i = 0; i < rows * inner; i++) A[i] = (float)(next_u64(&seed) & 1);
    for (size_t i = 0; i < inner * cols; i++) B[i] = (float)((next_u64(&seed) >> 40) * 0x1p-24);
    int got = blas_threads(threads);
    double best = INFINITY;
    for (int k = 0; k < repeat + 1; k++) { /* one warm-up */
        double t0 = now_s();
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, (int)rows, (int)cols, (int)inner,
                    1.0f, A, (int)inner, B, (int)cols, 0.0f, C, (int)cols);
        double t = now_s() - t0;
        if (k > 0 && t < best) best = t;
    }
    printf("check=sgemm_block rows=%zu cols=%zu inner=%zu blas_threads=%d seconds=%.4f "
           "gflops=%.1f\n",
           rows, cols, inner, got, best, 2.0 * (double)rows * (double)inner * (double)cols / best / 1e9);
    free(A);
    free(B);
    free(C);
}

int main(int argc, char **argv)
{
    const char *mesh_path = NULL, *accel_name = NULL;
    size_t S = 1000, V = 0;
    int L = 7, threads = 2, repeat = 3;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--mesh") && v) mesh_path = argv[++i];
        else if (!strcmp(a, "--accel") && v) accel_name = argv[++i];
        else if (!strcmp(a, "--directions") && v) S = strtoul(argv[++i], NULL, 10);
        else if (!strcmp(a, "--order") && v) L = atoi(argv[++i]);
        else if (!strcmp(a, "--vertices") && v) V = strtoul(argv[++i], NULL, 10);
        else if (!strcmp(a, "--threads") && v) threads = atoi(argv[++i]);
        else if (!strcmp(a, "--repeat") && v) repeat = atoi(argv[++i]);
        else {
            fprintf(stderr,
                    "usage: bench-transfer [--mesh FILE] [--directions 1000] [--order 7] "
                    "[--vertices V] [--threads T] [--repeat 3] [--accel NAME]\n");
            return 2;
        }
    }
    if (threads < 1 || threads > 64 || repeat < 1 || S == 0) die("bad --threads, --repeat or --directions", NULL);

    prt_err_t err = {0};
    prt_samples_t dirs = {0};
    if (prt_samples_make(PRT_PATTERN_FIBONACCI, S, 0, &dirs, &err) != PRT_OK) die("directions", &err);
    size_t words = prt_occlusion_stride(S);
    uint64_t *bits = NULL;
    double occlusion_s = -1;
    if (mesh_path) {
        prt_mesh_t *mesh = NULL;
        prt_accel_t *accel = NULL;
        if (prt_mesh_load(mesh_path, NULL, &mesh, &err) != PRT_OK) die("mesh", &err);
        prt_rc_t rc = accel_name ? prt_accel_new_by_name(accel_name, mesh, &accel, &err)
                                 : prt_accel_new(prt_accel_default(), mesh, &accel, &err);
        if (rc != PRT_OK) die("accel", &err);
        if (V == 0 || V > mesh->vertex_count) V = mesh->vertex_count;
        bits = malloc(V * words * sizeof *bits);
        if (!bits) die("out of memory", NULL);
        prt_occlusion_job_t job;
        prt_occlusion_job_init(&job, mesh, accel, dirs.dirs, S);
        job.v1 = V;
        job.threads = threads;
        double t0 = now_s();
        if (prt_occlusion_bake(&job, bits, NULL, &err) != PRT_OK) die("occlusion", &err);
        occlusion_s = now_s() - t0;
        prt_accel_destroy(&accel);
        prt_mesh_destroy(&mesh);
    } else {
        if (V == 0) V = 37706;
        bits = calloc(V * words, sizeof *bits);
        if (!bits) die("out of memory", NULL);
        uint64_t seed = 20240611;
        for (size_t v = 0; v < V; v++) {
            double n[3];
            prt_rng_t rng;
            prt_rng_seed(&rng, seed + v);
            prt_rng_sphere(&rng, n);
            for (size_t s = 0; s < S; s++) {
                const double *d = dirs.dirs + 3 * s;
                if (d[0] * n[0] + d[1] * n[1] + d[2] * n[2] > 0 && next_u64(&seed) % 5 != 0)
                    bits[v * words + s / 64] |= (uint64_t)1 << (s % 64);
            }
        }
    }
    size_t ones = 0;
    for (size_t i = 0; i < V * words; i++) ones += (size_t)__builtin_popcountll(bits[i]);
    printf("bits=%s vertices=%zu directions=%zu visible_fraction=%.4f", mesh_path ? "mesh" : "random",
           V, S, (double)ones / ((double)V * (double)S));
    if (occlusion_s >= 0) printf(" occlusion_seconds=%.3f", occlusion_s);
    printf("\n");

    prt_transfer_t *tr = prt_transfer_new(dirs.dirs, dirs.weights, S, L, &err);
    if (!tr) die("transfer", &err);
    size_t N = prt_transfer_size(tr), packed = prt_transfer_packed_count(tr);
    float *Ms = malloc(V * packed * sizeof *Ms), *Mg = malloc(V * packed * sizeof *Mg);
    if (!Ms || !Mg) die("out of memory for the output", NULL);

    run_t r = {.tr = tr, .bits = bits, .words = words, .V = V, .packed = packed, .out = Ms};
    double ts = time_route(&r, threads, repeat);
    double flops_s = 2.0 * (double)V * (double)S * (double)packed;
    printf("route=sgemm vertices=%zu directions=%zu order=%d coefficients=%zu packed=%zu "
           "threads=%d seconds=%.3f us_per_vertex=%.2f gflops=%.1f",
           V, S, L, N, packed, threads, ts, 1e6 * ts / (double)V, flops_s / ts / 1e9);
    if (threads > 1) { /* the same bytes from one thread, in one call of all the vertices */
        if (prt_transfer_from_bits(tr, bits, words, V, Mg, &err) != PRT_OK) die("transfer", &err);
        printf(" same_bytes_one_call=%s", memcmp(Ms, Mg, V * packed * sizeof *Ms) ? "no" : "yes");
    }
    printf("\n");

    double t0 = now_s();
    prt_gaunt_t *g = prt_gaunt_new(2 * L, &err);
    if (!g) die("gaunt", &err);
    prt_transfer_gaunt_t *route = prt_transfer_gaunt_new(tr, g, -1, &err);
    if (!route) die("gaunt route", &err);
    double prep_ms = 1e3 * (now_s() - t0);
    size_t triples = 0; /* entries the route sums: count them the way it stores them */
    {
        int K = prt_transfer_gaunt_degree(route);
        size_t NK = (size_t)(K + 1) * (size_t)(K + 1);
        for (size_t j = 0; j < N; j++)
            for (size_t k = j; k < N; k++)
                for (size_t i = 0; i < NK; i++)
                    if (prt_gaunt_get(g, i, j, k) != 0) triples++;
    }
    r.route = route;
    r.out = Mg;
    double tg = time_route(&r, threads, repeat);
    int K = prt_transfer_gaunt_degree(route);
    double NK = (double)(K + 1) * (double)(K + 1);
    double flops_g = 2.0 * (double)V * ((double)S * NK + (double)triples);
    double maxd = 0, d2 = 0, n2 = 0;
    for (size_t i = 0; i < V * packed; i++) {
        double d = (double)Mg[i] - (double)Ms[i];
        maxd = fmax(maxd, fabs(d));
        d2 += d * d;
        n2 += (double)Ms[i] * (double)Ms[i];
    }
    printf("route=gaunt vertices=%zu directions=%zu order=%d coefficients=%zu packed=%zu "
           "threads=%d projection_degree=%d triples=%zu prepare_ms=%.1f seconds=%.3f "
           "us_per_vertex=%.2f gflops=%.1f max_abs_diff_vs_sgemm=%.3g rel_frobenius_diff=%.3g\n",
           V, S, L, N, packed, threads, K, triples, prep_ms, tg, 1e6 * tg / (double)V,
           flops_g / tg / 1e9, maxd, n2 > 0 ? sqrt(d2 / n2) : 0.0);

    check_sgemm(PRT_TRANSFER_BLOCK, S, packed, 1, repeat);
    if (threads > 1) check_sgemm(PRT_TRANSFER_BLOCK, S, packed, threads, repeat);
    blas_threads(1);

    prt_transfer_gaunt_destroy(&route);
    prt_gaunt_destroy(&g);
    prt_transfer_destroy(&tr);
    prt_samples_free(&dirs);
    free(Ms);
    free(Mg);
    free(bits);
    return 0;
}
