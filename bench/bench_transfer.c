/* bench_transfer.c: figures of transfer.h (M from c, relight) and of the Gaunt tables.
 *
 *   bench-transfer [--mesh FILE] [--directions 1000] [--degrees 7,15] [--vertices V]
 *                  [--sample 500] [--threads 2] [--repeat 3] [--accel NAME]
 *
 * The mesh is FILE, else $PRT_DATA_DIR/bunny00.off when that exists; its bits are its real
 * occlusion bits (occlusion.h, Fibonacci directions, the default eps and backend), baked once
 * (occlusion_seconds=). Without a mesh, V (default 37,706, the bunny's count) seeded random
 * hemisphere-like rows. --vertices takes the first V vertices of a mesh. The coefficients c
 * (degree 2L of the highest order) are projected here by a plain double loop over the set
 * bits (c_i = sum_s w_s Y_i(x_s)); lower orders use the prefix of the same rows (stride).
 * Lines, key=value:
 *   bits=mesh|random vertices= directions= visible_fraction= [occlusion_seconds=]
 *   stage=coeffs degree= seconds=                      (the bench's own projection)
 *   stage=gaunt_pairs L= K= entries= seconds=          (prt_gaunt_new_pairs(L, 2L))
 *   stage=gaunt_full degree= entries= seconds=         (prt_gaunt_new(2L), for comparison)
 *   stage=from_coeffs order= vertices= seconds= us_per_vertex= max_abs_diff_vs_numeric=
 *   stage=relight_new order= seconds=
 *   stage=relight order= vertices= threads= seconds= us_per_vertex= [same_bytes_1t=]
 *       max_rel_diff_vs_apply=                         (on the first --sample vertices)
 * Timed figures are the best of --repeat runs: the machine may be shared. Nothing here passes
 * or fails. */
#include "accel.h"
#include "gaunt.h"
#include "mesh.h"
#include "occlusion.h"
#include "rng.h"
#include "sampling.h"
#include "sh.h"
#include "transfer.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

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

static void *xmalloc(size_t n)
{
    void *p = malloc(n ? n : 1);
    if (!p) die("out of memory", NULL);
    return p;
}

/* A splitmix64 step: the seeded stream of the random bits. */
static uint64_t next_u64(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

/* The bench's projection of one thread's vertex range: c_i = sum over set bits s ascending of
 * T[s][i] = w_s Y_i(x_s), in double, rounded to float. */
typedef struct project_job {
    const double *T;      /* S x NK */
    const uint64_t *bits; /* V rows of words */
    size_t S, NK, words;  /* directions, coefficients, words a row */
    size_t v0, v1;        /* the range */
    float *c;             /* V x NK */
} project_job_t;

static void *project_run(void *arg)
{
    const project_job_t *j = arg;
    double *acc = xmalloc(j->NK * sizeof *acc);
    for (size_t v = j->v0; v < j->v1; v++) {
        const uint64_t *row = j->bits + v * j->words;
        for (size_t i = 0; i < j->NK; i++) acc[i] = 0.0;
        for (size_t s = 0; s < j->S; s++) {
            if (!((row[s / 64] >> (s % 64)) & 1u)) continue;
            const double *t = j->T + s * j->NK;
            for (size_t i = 0; i < j->NK; i++) acc[i] += t[i];
        }
        for (size_t i = 0; i < j->NK; i++) j->c[v * j->NK + i] = (float)acc[i];
    }
    free(acc);
    return NULL;
}

static void project_all(const prt_samples_t *dirs, int K, const uint64_t *bits, size_t words,
                        size_t V, int threads, float *c)
{
    size_t S = dirs->count, NK = prt_sh_count(K);
    double *T = xmalloc(S * NK * sizeof *T);
    for (size_t s = 0; s < S; s++) {
        prt_sh_eval(K, dirs->dirs + 3 * s, T + s * NK);
        for (size_t i = 0; i < NK; i++) T[s * NK + i] *= dirs->weights[s];
    }
    project_job_t jobs[64];
    pthread_t th[64];
    for (int t = 0; t < threads; t++) {
        jobs[t] = (project_job_t){T, bits, S, NK, words, V * (size_t)t / (size_t)threads,
                                  V * (size_t)(t + 1) / (size_t)threads, c};
        if (t > 0 && pthread_create(&th[t], NULL, project_run, &jobs[t])) die("thread", NULL);
    }
    project_run(&jobs[0]);
    for (int t = 1; t < threads; t++) pthread_join(th[t], NULL);
    free(T);
}

/* Entries stored by a Gaunt table (pair, i). */
static size_t gaunt_entries(const prt_gaunt_t *g)
{
    size_t n = 0;
    for (size_t p = 0; p < prt_gaunt_packed_count(g); p++) {
        const uint16_t *idx;
        const double *val;
        n += prt_gaunt_pair_entries(g, p, &idx, &val);
    }
    return n;
}

static void bench_gaunt(int L, int repeat, int full)
{
    prt_err_t err = {0};
    double best = INFINITY;
    size_t entries = 0;
    for (int k = 0; k < repeat; k++) {
        double t0 = now_s();
        prt_gaunt_t *g = prt_gaunt_new_pairs(L, 2 * L, &err);
        double t = now_s() - t0;
        if (!g) die("gaunt pairs", &err);
        entries = gaunt_entries(g);
        prt_gaunt_destroy(&g);
        if (t < best) best = t;
    }
    printf("stage=gaunt_pairs L=%d K=%d entries=%zu seconds=%.4f\n", L, 2 * L, entries, best);
    if (!full) return;
    double t0 = now_s();
    prt_gaunt_t *g = prt_gaunt_new(2 * L, &err);
    double t = now_s() - t0;
    if (!g) die("gaunt full", &err);
    printf("stage=gaunt_full degree=%d entries=%zu seconds=%.4f\n", 2 * L, gaunt_entries(g), t);
    prt_gaunt_destroy(&g);
}

/* One order: M from c on the sample (against the numeric M), relight of all vertices. */
static void bench_order(int L, const prt_samples_t *dirs, const uint64_t *bits, size_t words,
                        size_t V, const float *c, size_t stride, size_t sample, int threads,
                        int repeat)
{
    prt_err_t err = {0};
    size_t N = prt_sh_count(L), P = N * (N + 1) / 2;
    if (sample > V) sample = V;
    prt_transfer_t *tr = prt_transfer_new(L, &err);
    if (!tr) die("transfer", &err);
    float *M = xmalloc(sample * P * sizeof *M);
    double best = INFINITY;
    for (int k = 0; k < repeat; k++) {
        double t0 = now_s();
        if (prt_transfer_from_coeffs(tr, c, stride, sample, M, &err)) die("from_coeffs", &err);
        double t = now_s() - t0;
        if (t < best) best = t;
    }
    size_t check = sample < 8 ? sample : 8;
    double *Mn = xmalloc(check * P * sizeof *Mn), worst = 0;
    if (prt_transfer_numeric(dirs->dirs, dirs->weights, dirs->count, L, bits, words, check, Mn,
                             &err))
        die("numeric", &err);
    for (size_t q = 0; q < check * P; q++) worst = fmax(worst, fabs((double)M[q] - Mn[q]));
    printf("stage=from_coeffs order=%d vertices=%zu seconds=%.4f us_per_vertex=%.2f "
           "max_abs_diff_vs_numeric=%.3g\n",
           L, sample, best, 1e6 * best / (double)sample, worst);
    free(Mn);

    uint64_t seed = 11;
    double *env = xmalloc(3 * N * sizeof *env);
    float *ef = xmalloc(3 * N * sizeof *ef);
    for (size_t q = 0; q < 3 * N; q++) {
        ef[q] = (float)((double)(next_u64(&seed) >> 11) * 0x1p-53 * 2 - 1);
        env[q] = ef[q];
    }
    best = INFINITY;
    prt_relight_t *rl = NULL;
    for (int k = 0; k < repeat; k++) {
        prt_relight_destroy(&rl);
        double t0 = now_s();
        if (!(rl = prt_relight_new(L, env, &err))) die("relight", &err);
        double t = now_s() - t0;
        if (t < best) best = t;
    }
    printf("stage=relight_new order=%d seconds=%.4f\n", L, best);

    float *light = xmalloc(V * 3 * N * sizeof *light), *one = xmalloc(V * 3 * N * sizeof *one);
    float ref[3 * 289];
    for (int T = 1; T <= threads; T++) {
        best = INFINITY;
        for (int k = 0; k < repeat; k++) {
            double t0 = now_s();
            if (prt_relight_vertices(rl, c, stride, V, T, T == 1 ? one : light, &err))
                die("relight vertices", &err);
            double t = now_s() - t0;
            if (t < best) best = t;
        }
        double rel = 0;
        for (size_t v = 0; v < sample; v++)
            for (int ch = 0; ch < 3; ch++) {
                prt_transfer_apply(M + v * P, L, ef + (size_t)ch * N, ref);
                double big = 0, d = 0;
                for (size_t j = 0; j < N; j++) {
                    big = fmax(big, fabs(ref[j]));
                    d = fmax(d, fabs((double)one[(v * 3 + (size_t)ch) * N + j] - ref[j]));
                }
                if (big > 0) rel = fmax(rel, d / big);
            }
        printf("stage=relight order=%d vertices=%zu threads=%d seconds=%.4f us_per_vertex=%.3f",
               L, V, T, best, 1e6 * best / (double)V);
        if (T > 1)
            printf(" same_bytes_1t=%s", memcmp(one, light, V * 3 * N * sizeof *one) ? "no" : "yes");
        printf(" max_rel_diff_vs_apply=%.3g\n", rel);
    }
    prt_relight_destroy(&rl);
    prt_transfer_destroy(&tr);
    free(light);
    free(one);
    free(env);
    free(ef);
    free(M);
}

int main(int argc, char **argv)
{
    const char *mesh_path = NULL, *accel_name = NULL, *orders = "7,15";
    size_t S = 1000, V = 0, sample = 500;
    int threads = 2, repeat = 3;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--mesh") && v) mesh_path = argv[++i];
        else if (!strcmp(a, "--accel") && v) accel_name = argv[++i];
        else if (!strcmp(a, "--directions") && v) S = strtoul(argv[++i], NULL, 10);
        else if ((!strcmp(a, "--degrees") || !strcmp(a, "--orders")) && v) orders = argv[++i];
        else if (!strcmp(a, "--vertices") && v) V = strtoul(argv[++i], NULL, 10);
        else if (!strcmp(a, "--sample") && v) sample = strtoul(argv[++i], NULL, 10);
        else if (!strcmp(a, "--threads") && v) threads = atoi(argv[++i]);
        else if (!strcmp(a, "--repeat") && v) repeat = atoi(argv[++i]);
        else {
            fprintf(stderr, "usage: bench-transfer [--mesh FILE] [--directions 1000] "
                            "[--degrees 7,15] [--vertices V] [--sample 500] [--threads 2] "
                            "[--repeat 3] [--accel NAME]\n");
            return 2;
        }
    }
    if (threads < 1 || threads > 64 || repeat < 1 || S == 0 || sample == 0)
        die("bad --threads, --repeat, --directions or --sample", NULL);
    int L_list[8], nL = 0, Lmax = 0;
    for (const char *p = orders; *p && nL < 8;) {
        char *end;
        long L = strtol(p, &end, 10);
        if (end == p || L < 0 || L > PRT_MAX_DEGREE) die("bad --degrees", NULL);
        L_list[nL++] = (int)L;
        if (L > Lmax) Lmax = (int)L;
        p = *end == ',' ? end + 1 : end;
        if (*end && *end != ',') die("bad --degrees", NULL);
    }

    prt_err_t err = {0};
    prt_samples_t dirs = {0};
    if (prt_samples_make(PRT_PATTERN_FIBONACCI, S, 0, &dirs, &err) != PRT_OK)
        die("directions", &err);
    char data_path[4096];
    const char *dir = getenv("PRT_DATA_DIR");
    if (!mesh_path && dir) {
        snprintf(data_path, sizeof data_path, "%s/bunny00.off", dir);
        if (access(data_path, R_OK) == 0) mesh_path = data_path;
    }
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
        bits = xmalloc(V * words * sizeof *bits);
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
    printf("bits=%s vertices=%zu directions=%zu visible_fraction=%.4f",
           mesh_path ? "mesh" : "random", V, S, (double)ones / ((double)V * (double)S));
    if (occlusion_s >= 0) printf(" occlusion_seconds=%.3f", occlusion_s);
    printf("\n");

    size_t NK = prt_sh_count(2 * Lmax);
    float *c = xmalloc(V * NK * sizeof *c);
    double t0 = now_s();
    project_all(&dirs, 2 * Lmax, bits, words, V, threads, c);
    printf("stage=coeffs degree=%d seconds=%.3f\n", 2 * Lmax, now_s() - t0);

    const int gaunt_L[] = {7, 15, 16};
    for (int k = 0; k < 3; k++) bench_gaunt(gaunt_L[k], repeat, 1);
    for (int k = 0; k < nL; k++)
        bench_order(L_list[k], &dirs, bits, words, V, c, NK, sample, threads, repeat);

    prt_samples_free(&dirs);
    free(c);
    free(bits);
    return 0;
}
