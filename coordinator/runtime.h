/* runtime.h: the farm runtime behind `bake`, `render`, `reference` and `study`: the local
 * pool, sockets, scheduler, result intake, cache writes, status server and progress, over the
 * jobs of a plan (vertex ranges: occlusion bits and coefficients) and of an image (trace and
 * reference bands). The commands parse the same farm options with bake_opts_option. */
#ifndef PRT_RUNTIME_H
#define PRT_RUNTIME_H

#include "farm.h"
#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define BAKE_MAX_BINDS 8 /* most --bind endpoints */
#define BAKE_ORDER_WINDOW 65536 /* --order-window's default: vertices of the mesh's order whose
                                   rays are cast in spatial order (vertex_order.h) */

/* The command line of a farm run, beyond the settings of the result. */
typedef struct bake_opts {
    farm_settings_t set;         /* what the result depends on */
    long job_vertices;           /* --job-vertices */
    long order_window;           /* --order-window: 0 (the mesh's order) or a multiple of 64 */
    long workers;                /* --workers (-1: one per core) */
    long threads;                /* --worker-threads: threads of each local worker */
    double lease_s;              /* --lease-seconds */
    const char *binds[BAKE_MAX_BINDS]; /* --bind endpoints */
    int bind_count;              /* how many */
    bool insecure;               /* --insecure */
    bool quiet;                  /* --quiet */
    bool verify;                 /* --verify: check present chunks' checksums first */
    double verify_fraction;      /* --verify-fraction: share of jobs computed twice */
    const char *curve_secret;    /* --curve-secret FILE: this coordinator's key pair */
    const char *curve_allow;     /* --curve-allow DIR: public keys of the admitted workers */
    const char *status;          /* --status ENDPOINT: answer `prt-coordinator status` there */
    const char *manifest;        /* bake --manifest FILE: the meshes come from there */
    bool check_on_read;          /* set by bake_run_read: the reuse check lists the complete
                                    coefficients' chunks without reading them */
} bake_opts_t;

/* Fills *o with the defaults. This function can't fail. */
void bake_opts_init(bake_opts_t *o);

/* If argv[*i] is a farm or settings option, consumes it and its value (advancing *i) and
 * returns 1; 0 if it is not one; -1 with err set for a bad or missing value. */
int bake_opts_option(bake_opts_t *o, int argc, char **argv, int *i, prt_err_t *err);

/* Checks the options together once all are parsed (--mesh or a manifest given, --workers 0 with --bind,
 * CURVE pairs, TCP beyond loopback) and resolves --workers -1. PRT_OK or PRT_ERR_ARG. */
prt_rc_t bake_opts_finish(bake_opts_t *o, prt_err_t *err);

/* The usage lines of the farm options (the settings' included). Can't fail. */
const char *bake_opts_usage(void);

/* What a run did. */
typedef struct bake_report {
    size_t jobs;          /* occlusion + transfer jobs */
    size_t reused_jobs;   /* of which found complete in the cache */
    size_t trace_jobs;    /* trace bands (0 without a trace) */
    size_t trace_reused;  /* of which found complete in the cache */
    size_t ref_jobs;      /* reference bands (0 without a reference) */
    size_t ref_reused;    /* of which found complete in the cache */
    uint64_t rays;        /* rays of the results accepted (both kinds) */
    size_t workers;       /* most workers alive at once */
    double seconds;       /* wall time of the run */
    uint64_t verified_jobs; /* results confirmed by a second worker */
    uint64_t mismatches;  /* checks that found two results different */
    uint64_t unverified;  /* drawn for a check no other worker could make */
    size_t quarantined;   /* workers quarantined for wrong results */
    uint64_t order_window; /* the vertex jobs' cast order: windows of this many vertices
                              (vertex_order.h), 0 for the mesh's order */
} bake_report_t;

/* Runs the plan's bake (when bake), trace's bands (trace not NULL) and ref's bands (ref not
 * NULL; its ENVMAP follows the SCENE) through the farm until the cache holds them all,
 * starting the local pool and sockets only if something is missing. name prefixes messages
 * ("bake", "render", "reference"); progress goes to a terminal's stderr unless o->quiet.
 * Returns 0, or 1 with err set (interrupted, workers failing, cache failure); *rep is filled
 * either way. */
int bake_run(const char *name, const bake_opts_t *o, const farm_plan_t *plan, bool bake,
             const farm_trace_t *trace, const farm_reference_t *ref, bake_report_t *rep,
             prt_err_t *err);

/* A farm kept from one run to the next (bake --manifest): the local pool, the sockets and
 * the workers registered stay between the plans run through it, and each run sends its
 * SCENE to every worker connected (docs/operations.md, "Batches"). */
typedef struct bake_session bake_session_t;

/* Reads what a bake_run_read made (the command's own reading of the coefficients, each chunk
 * verified as it is read); PRT_ERR_CACHE says a chunk did not read. */
typedef prt_rc_t (bake_read_fn)(void *ctx, prt_err_t *err);

/* bake_run with bake, then read(ctx), for the commands that read the coefficients next
 * (render, export, view): as read verifies every chunk it takes, the reuse check only lists
 * the chunks of complete coefficients (unless o->verify). When read fails with PRT_ERR_CACHE
 * (a chunk corrupt), the run is made again with every chunk checked, which computes the
 * corrupt ones again, and read runs once more. Returns read's code, or bake_run's failure. */
prt_rc_t bake_run_read(const char *name, const bake_opts_t *o, const farm_plan_t *plan,
                       const farm_trace_t *trace, bake_report_t *rep, bake_read_fn *read,
                       void *ctx, prt_err_t *err);

/* A session for runs with o's farm options (o must outlive it); part_max: bytes of the
 * largest result part of any plan it will run (the sockets' frame limit). Nothing starts
 * until a run needs workers. Returns NULL on an allocation failure, err set. */
bake_session_t *bake_session_new(const bake_opts_t *o, uint64_t part_max, prt_err_t *err);

/* The largest result part of a bake of plan with o's job size, in bytes. Can't fail. */
uint64_t bake_part_max(const bake_opts_t *o, const farm_plan_t *plan);

/* Names the asset the next run bakes, asset (from 1) of assets, for progress and status
 * (label is copied). This function can't fail. */
void bake_session_asset(bake_session_t *self, size_t asset, size_t assets, const char *label);

/* bake_run of plan's bake through the session's farm, with o's settings (its farm options
 * those of the session's). Returns 0, or 1 with err set; *rep is filled either way. */
int bake_session_run(bake_session_t *self, const bake_opts_t *o, const farm_plan_t *plan,
                     bake_report_t *rep, prt_err_t *err);

/* Stops the local workers, closes the sockets, frees the session and sets *self_p to NULL.
 * Safe on NULL and twice. This function can't fail. */
void bake_session_destroy(bake_session_t **self_p);

#endif
