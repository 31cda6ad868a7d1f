/* cmd_bake.c: `prt-coordinator bake`: parses the options, plans the bake (farm.h) or the
 * batch of a manifest (manifest.h), runs it through the farm (runtime.h) and prints its
 * summary lines. */
#include "commands.h"
#include "cli.h"
#include "clock.h"
#include "farm.h"
#include "manifest.h"
#include "runtime.h"

#include <stdio.h>
#include <string.h>
#include <time.h>

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator bake --mesh FILE [options]\n"
            "       prt-coordinator bake --manifest FILE [options]\n"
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
            "        verified_jobs=C mismatches=X quarantined=Q unverified_jobs=N order_window=O\n"
            "(C results confirmed by a second worker, X checks that found two results\n"
            "different, Q workers quarantined for wrong results, N drawn for a check that no\n"
            "other worker could make: --verify-fraction; O the vertices of a window whose rays\n"
            "were cast in spatial order, 0 for the mesh's order: --order-window)\n"
            "\n"
            "--manifest FILE bakes a batch through one farm and one cache, the largest mesh\n"
            "first: one asset a line, mesh=PATH (relative to FILE's folder) and any of\n"
            "directions= pattern= degree= accel= job-vertices= order-window= lease-seconds=\n"
            "verify-fraction= over the options above; # starts a comment. Each asset prints its bake: line\n"
            "(with asset=I mesh=PATH at the end), and the last line is\n"
            "  batch: assets=N baked=B vertices=V jobs=J reused_jobs=U rays=R workers=W seconds=S\n",
            bake_opts_usage());
}

/* The bake: line of plan's run (rep), s seconds; asset > 0 adds asset= and mesh=. */
static void print_bake(const farm_plan_t *plan, const bake_report_t *rep, double s, size_t asset,
                       const char *mesh)
{
    printf("bake: vertices=%zu rays=%llu jobs=%zu reused_jobs=%zu workers=%zu seconds=%.3f "
           "mrays_per_s=%.2f verified_jobs=%llu mismatches=%llu quarantined=%zu "
           "unverified_jobs=%llu order_window=%llu",
           plan->mesh->vertex_count, (unsigned long long)rep->rays, rep->jobs, rep->reused_jobs,
           rep->workers, s, s > 0 ? (double)rep->rays / s / 1e6 : 0.0,
           (unsigned long long)rep->verified_jobs, (unsigned long long)rep->mismatches,
           rep->quarantined, (unsigned long long)rep->unverified,
           (unsigned long long)rep->order_window);
    if (asset) printf(" asset=%zu mesh=%s", asset, mesh);
    printf("\n");
    fflush(stdout);
}

/* What a batch did, for its batch: line. */
typedef struct batch_totals {
    size_t baked;      /* assets baked to the end */
    uint64_t vertices; /* vertices of the assets run */
    size_t jobs;       /* their jobs */
    size_t reused;     /* of which found in the cache */
    uint64_t rays;     /* rays cast */
    size_t workers;    /* most workers alive at once */
} batch_totals_t;

/* The batch's assets through one session, in their order, into *t; stops at the first that
 * fails (returns its exit code). */
static int bake_assets(const bake_opts_t *o, manifest_t *m, bake_session_t *s, batch_totals_t *t)
{
    int code = 0;
    for (size_t i = 0; i < m->count && !code; i++) {
        manifest_asset_t *a = &m->assets[i];
        const char *mesh = a->o.set.mesh_path;
        if (!o->quiet)
            fprintf(stderr, "prt-coordinator bake: asset %zu of %zu: %s (%zu vertices, line %u)\n",
                    i + 1, m->count, mesh, a->plan.mesh->vertex_count, a->line);
        bake_session_asset(s, i + 1, m->count, mesh);
        bake_report_t rep = {0};
        prt_err_t err = {0};
        double t0 = prt_clock_s();
        if (bake_session_run(s, &a->o, &a->plan, &rep, &err)) {
            fprintf(stderr, "prt-coordinator bake: %s: %s\n", mesh, err.msg);
            code = err.rc == PRT_ERR_ARG ? 2 : 1;
        }
        print_bake(&a->plan, &rep, prt_clock_s() - t0, i + 1, mesh);
        t->baked += !code;
        t->vertices += a->plan.mesh->vertex_count;
        t->jobs += rep.jobs;
        t->reused += rep.reused_jobs;
        t->rays += rep.rays;
        t->workers = rep.workers > t->workers ? rep.workers : t->workers;
    }
    return code;
}

/* bake --manifest: every line checked and planned, then the batch through one farm. */
static int bake_manifest(const bake_opts_t *o)
{
    manifest_t m;
    prt_err_t err = {0};
    double t0 = prt_clock_s();
    if (manifest_load(o->manifest, o, &m, &err)) {
        fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
        return 2;
    }
    uint64_t part_max = 0;
    for (size_t i = 0; i < m.count; i++) {
        uint64_t part = bake_part_max(&m.assets[i].o, &m.assets[i].plan);
        part_max = part > part_max ? part : part_max;
    }
    bake_session_t *s = bake_session_new(o, part_max, &err);
    if (!s) {
        fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
        manifest_clear(&m);
        return 1;
    }
    batch_totals_t t = {0};
    int code = bake_assets(o, &m, s, &t);
    bake_session_destroy(&s); /* the workers stopped: the batch's time includes it */
    printf("batch: assets=%zu baked=%zu vertices=%llu jobs=%zu reused_jobs=%zu rays=%llu "
           "workers=%zu seconds=%.3f\n", m.count, t.baked, (unsigned long long)t.vertices, t.jobs,
           t.reused, (unsigned long long)t.rays, t.workers, prt_clock_s() - t0);
    fflush(stdout);
    manifest_clear(&m);
    return code;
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
        int r = strcmp(argv[i], "--manifest") ? bake_opts_option(&o, argc, argv, &i, &err)
                : (o.manifest = cli_value(argc, argv, &i, &err)) ? 1 : -1;
        if (r == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
        if (r <= 0) {
            fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
            return 2;
        }
    }
    if (o.manifest && o.set.mesh_path)
        prt_err_set(&err, PRT_ERR_ARG, "--mesh and --manifest: give one of them");
    if (err.rc || bake_opts_finish(&o, &err)) {
        fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
        return 2;
    }
    if (o.manifest) return bake_manifest(&o);
    farm_plan_t plan = {0};
    bake_report_t rep = {0};
    int code = 1;
    double t0 = prt_clock_s();
    if (farm_plan_make(&o.set, &plan, &err) == PRT_OK) {
        code = bake_run("bake", &o, &plan, true, NULL, NULL, &rep, &err);
        if (code && err.rc == PRT_ERR_ARG) code = 2;
        if (code) fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
        print_bake(&plan, &rep, prt_clock_s() - t0, 0, NULL);
    } else {
        fprintf(stderr, "prt-coordinator bake: %s\n", err.msg);
    }
    farm_plan_clear(&plan);
    return code;
}

