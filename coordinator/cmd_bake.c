/* cmd_bake.c: `prt-coordinator bake`: parses the options, plans the bake (farm.h), runs it
 * through the farm (runtime.h) and prints its summary line. */
#include "commands.h"
#include "clock.h"
#include "farm.h"
#include "runtime.h"

#include <stdio.h>
#include <string.h>
#include <time.h>

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator bake --mesh FILE [options]\n"
            "\n"
            "Bakes the occlusion bits of every vertex of FILE and their SH coefficients to\n"
            "degree 2L (from which the transfer matrices of every degree up to L follow)\n"
            "through workers, into the cache. What the cache holds already is not computed\n"
            "again; coefficients of a higher degree come from cached bits without casting a ray.\n"
            "\n"
            "%s"
            "\n"
            "The last line printed is always\n"
            "  bake: vertices=V rays=R jobs=J reused_jobs=U workers=W seconds=S mrays_per_s=M \\\n"
            "        verified_jobs=C mismatches=X quarantined=Q unverified_jobs=N\n"
            "(C results confirmed by a second worker, X checks that found two results\n"
            "different, Q workers quarantined for wrong results, N drawn for a check that no\n"
            "other worker could make: --verify-fraction)\n",
            bake_opts_usage());
}


int cmd_bake(int argc, char **argv)
{
    bake_opts_t o;
    prt_err_t err = {0};
    bake_opts_init(&o);
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        int r = bake_opts_option(&o, argc, argv, &i, &err);
        if (r == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
        if (r <= 0) {
            fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
            return 2;
        }
    }
    if (bake_opts_finish(&o, &err)) {
        fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
        return 2;
    }
    farm_plan_t plan = {0};
    bake_report_t rep = {0};
    int code = 1;
    double t0 = prt_clock_s();
    if (farm_plan_make(&o.set, &plan, &err) == PRT_OK) {
        code = bake_run("bake", &o, &plan, true, NULL, NULL, &rep, &err);
        if (code && err.rc == PRT_ERR_ARG) code = 2;
        if (code) fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
        double s = prt_clock_s() - t0;
        printf("bake: vertices=%zu rays=%llu jobs=%zu reused_jobs=%zu workers=%zu seconds=%.3f "
               "mrays_per_s=%.2f verified_jobs=%llu mismatches=%llu quarantined=%zu "
               "unverified_jobs=%llu\n",
               plan.mesh->vertex_count, (unsigned long long)rep.rays, rep.jobs, rep.reused_jobs,
               rep.workers, s, s > 0 ? (double)rep.rays / s / 1e6 : 0.0,
               (unsigned long long)rep.verified_jobs, (unsigned long long)rep.mismatches,
               rep.quarantined, (unsigned long long)rep.unverified);
        fflush(stdout);
    } else {
        fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
    }
    farm_plan_clear(&plan);
    return code;
}

