/* bench-envmap: seconds of prt_envmap_project_auto on a map, for a few rotations and
 * degrees, against the direct route (the rotated pixel grid of prt_envmap_project_samples
 * through prt_envmap_project), and of prt_sh_rotation_new alone. Best and median of
 * --repeat runs (wall clock). Prints one key=value line per case:
 *   case=auto|direct|rotation degree=7 rotation=30,20,10 best_s=… median_s=… rel_diff=…
 * rel_diff (on the auto lines) is ||auto - direct|| / ||direct|| over all coefficients.
 * usage: bench-envmap [--map data/courtyard.exr] [--degrees 7,30]
 *                     [--rotations "0,0,0;0,0,-90;30,20,10"] [--repeat 5] [--no-direct] */
#include "envmap.h"
#include "sh.h"
#include "sh_rotate.h"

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

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

enum { MAX_REPEAT = 64 };

static void report(const char *name, int L, const double ypr[3], double *t, int n, double diff)
{
    qsort(t, (size_t)n, sizeof *t, cmp_double);
    printf("case=%s degree=%d rotation=%g,%g,%g best_s=%.4g median_s=%.4g", name, L, ypr[0],
           ypr[1], ypr[2], t[0], t[n / 2]);
    if (diff >= 0) printf(" rel_diff=%.3g", diff);
    printf("\n");
    fflush(stdout);
}

static void die(const char *what, const prt_err_t *err)
{
    fprintf(stderr, "bench-envmap: %s: %s\n", what, err->msg);
    exit(1);
}

int main(int argc, char **argv)
{
    const char *path = "data/courtyard.exr", *degrees = "7,30";
    const char *rotations = "0,0,0;0,0,-90;30,20,10";
    int repeat = 5, direct = 1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--map") && i + 1 < argc) path = argv[++i];
        else if (!strcmp(argv[i], "--degrees") && i + 1 < argc) degrees = argv[++i];
        else if (!strcmp(argv[i], "--rotations") && i + 1 < argc) rotations = argv[++i];
        else if (!strcmp(argv[i], "--repeat") && i + 1 < argc) repeat = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--no-direct")) direct = 0;
        else {
            fprintf(stderr, "usage: bench-envmap [--map FILE] [--degrees 7,30] "
                            "[--rotations \"y,p,r;...\"] [--repeat N] [--no-direct]\n");
            return 2;
        }
    }
    if (repeat < 1) repeat = 1;
    if (repeat > MAX_REPEAT) repeat = MAX_REPEAT;
    prt_err_t err = {0};
    prt_envmap_t *map = NULL;
    if (prt_envmap_load(path, PRT_ENV_LATLONG, &map, &err) != PRT_OK) die(path, &err);
    printf("map=%s width=%d height=%d repeat=%d\n", path, prt_envmap_width(map),
           prt_envmap_height(map), repeat);

    char *rot_list = strdup(rotations);
    for (char *rs = strtok(rot_list, ";"); rs; rs = strtok(NULL, ";")) {
        double ypr[3];
        if (prt_envmap_parse_rotation(rs, ypr, &err) != PRT_OK) die("--rotations", &err);
        prt_envmap_set_rotation(map, ypr[0], ypr[1], ypr[2]);
        double r[9];
        prt_envmap_rotation(map, r);
        for (const char *ds = degrees; *ds;) {
            char *end;
            const int L = (int)strtol(ds, &end, 10);
            if (end == ds) break;
            ds = *end == ',' ? end + 1 : end;
            const size_t N = prt_sh_count(L);
            double *a = malloc(3 * N * sizeof *a), *b = malloc(3 * N * sizeof *b);
            double t[MAX_REPEAT];
            for (int k = 0; k < repeat; k++) {
                double t0 = now_s();
                if (prt_envmap_project_auto(map, L, a, &err) != PRT_OK) die("auto", &err);
                t[k] = now_s() - t0;
            }
            double diff = -1;
            if (direct) {
                double td[MAX_REPEAT];
                for (int k = 0; k < repeat; k++) {
                    double t0 = now_s();
                    prt_samples_t s = {0};
                    if (prt_envmap_project_samples(map, L, &s, &err) != PRT_OK ||
                        prt_envmap_project(map, L, &s, PRT_ENV_PROJECT_QUAD, b, &err) != PRT_OK)
                        die("direct", &err);
                    prt_samples_free(&s);
                    td[k] = now_s() - t0;
                }
                double d2 = 0, n2 = 0;
                for (size_t i = 0; i < 3 * N; i++)
                    d2 += (a[i] - b[i]) * (a[i] - b[i]), n2 += b[i] * b[i];
                diff = sqrt(d2 / n2);
                report("direct", L, ypr, td, repeat, -1);
            }
            report("auto", L, ypr, t, repeat, diff);
            if (L <= PRT_SH_ROTATE_MAX_DEGREE) {
                for (int k = 0; k < repeat; k++) {
                    double t0 = now_s();
                    prt_sh_rotation_t *d = prt_sh_rotation_new(L, r, &err);
                    if (!d) die("rotation", &err);
                    prt_sh_rotation_destroy(&d);
                    t[k] = now_s() - t0;
                }
                report("rotation", L, ypr, t, repeat, -1);
            }
            free(a), free(b);
        }
    }
    free(rot_list);
    prt_envmap_destroy(&map);
    return 0;
}
