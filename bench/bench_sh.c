/* bench-sh: SH basis evaluations per second, single thread, at a few degrees.
 * Prints one key=value line per degree and evaluator:
 *   eval=batch|table|plain degree=7 coefficients=64 directions=… seconds=… directions_per_s=… ns_per_coefficient=…
 * usage: bench-sh [--degrees 7,30] [--seconds S] */
#include "sh.h"

#include <math.h>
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

/* Runs the evaluator over a fixed set of directions until at least min_s seconds passed.
 * use_table: 0 plain prt_sh_eval, 1 prt_sh_eval_with, 2 prt_sh_eval_batch_with. */
static void run(int L, int use_table, double min_s)
{
    enum { NDIR = 4096 };
    static double dirs[3 * NDIR];
    for (int j = 0; j < NDIR; j++) { /* a Fibonacci spiral: fixed, covers the sphere */
        double z = 1.0 - (2.0 * j + 1.0) / NDIR, r = sqrt(1 - z * z);
        double p = j * 2.39996322972865332;
        dirs[3 * j] = r * cos(p), dirs[3 * j + 1] = r * sin(p), dirs[3 * j + 2] = z;
    }
    size_t N = prt_sh_count(L);
    enum { BATCH = 64 };
    double *y = malloc(BATCH * N * sizeof *y), sink = 0;
    prt_sh_table_t *tab = use_table ? prt_sh_table_new(L) : NULL;
    if (!y || (use_table && !tab)) {
        fprintf(stderr, "bench-sh: out of memory\n");
        exit(1);
    }
    size_t done = 0;
    double t0 = now_s(), t;
    do {
        if (use_table == 2) {
            for (int j = 0; j < NDIR; j += BATCH) {
                prt_sh_eval_batch_with(tab, L, BATCH, dirs + 3 * j, y);
                sink += y[N - 1];
            }
        } else {
            for (int j = 0; j < NDIR; j++) {
                if (tab) prt_sh_eval_with(tab, L, dirs + 3 * j, y);
                else prt_sh_eval(L, dirs + 3 * j, y);
                sink += y[N - 1];
            }
        }
        done += NDIR;
        t = now_s() - t0;
    } while (t < min_s);
    printf("eval=%s degree=%d coefficients=%zu directions=%zu seconds=%.3f directions_per_s=%.0f "
           "ns_per_coefficient=%.2f checksum=%.6g\n",
           use_table == 2 ? "batch" : tab ? "table" : "plain", L, N, done, t, done / t, 1e9 * t / ((double)done * N), sink);
    prt_sh_table_destroy(&tab);
    free(y);
}

int main(int argc, char **argv)
{
    char degrees[256] = "7,30";
    double min_s = 1.0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--degrees") && i + 1 < argc) {
            snprintf(degrees, sizeof degrees, "%s", argv[++i]);
        } else if (!strcmp(argv[i], "--seconds") && i + 1 < argc) {
            min_s = atof(argv[++i]);
        } else if (!strcmp(argv[i], "--help")) {
            printf("usage: bench-sh [--degrees 7,30] [--seconds S]\n");
            return 0;
        } else {
            fprintf(stderr, "bench-sh: unknown option '%s'\n", argv[i]);
            return 2;
        }
    }
    for (char *tok = strtok(degrees, ","); tok; tok = strtok(NULL, ",")) {
        char *end;
        long L = strtol(tok, &end, 10);
        if (*end || L < 0 || L > PRT_SH_MAX_DEGREE) {
            fprintf(stderr, "bench-sh: bad degree '%s' (0..%d)\n", tok, PRT_SH_MAX_DEGREE);
            return 2;
        }
        run((int)L, 2, min_s);
        run((int)L, 1, min_s);
        run((int)L, 0, min_s);
    }
    return 0;
}
