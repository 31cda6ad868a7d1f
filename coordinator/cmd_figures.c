/* cmd_figures.c: `prt-coordinator figures`: the method's figures as PNG (panels.h): the SH
 * basis, a vertex's occlusion beside its SH approximations, the map beside its SH
 * approximations with sh-error's numbers. The study panel is `study --figure`. docs/figures.md. */
#include "cli.h"
#include "commands.h"
#include "farm.h"
#include "sh_error.h"

#include "accel.h"
#include "cache.h"
#include "coeffs.h"
#include "envmap.h"
#include "occlusion.h"
#include "panels.h"
#include "sh.h"

#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define FIG_MAX_VERTICES 4    /* --vertex given at most this often */
#define FIG_CANDIDATES 400    /* vertices looked at to choose an exposed and a half-occluded one */

/* The command line. */
typedef struct figures_opts {
    farm_settings_t set;             /* --mesh and the bake's settings */
    const char *env_path;            /* --env FILE */
    const char *out_dir;             /* --out DIR */
    bool basis, occlusion, env;      /* --only (default: all three) */
    size_t nvert;                    /* --vertex given */
    uint64_t vertex[FIG_MAX_VERTICES]; /* ... its values */
    size_t ndeg;                     /* --degrees: the map's */
    int degrees[PRT_PANEL_MAX];      /* ... its values */
    size_t nocc;                     /* --occlusion-degrees */
    int occ_degrees[PRT_PANEL_MAX];  /* ... its values */
    long width;                      /* --panel-width */
    bool check_cache;                /* --check-cache */
} figures_opts_t;

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator figures --out DIR [--mesh FILE] [--env FILE] [options]\n"
            "\n"
            "Draws the method's figures as PNG into DIR (made if missing):\n"
            "  basis.png      the real SH basis to degree 3 on spheres, coloured by sign\n"
            "  occlusion.png  a vertex's occlusion bits over the sphere beside their SH\n"
            "                 approximations (needs --mesh)\n"
            "  env.png        the map beside its exact SH approximations, each with its relative\n"
            "                 error: the numbers of `sh-error --function env:FILE` (its optimum\n"
            "                 row), printed too (needs --env)\n"
            "(the study panel: `prt-coordinator study ... --figure FILE.png`)\n"
            "\n"
            "  --only LIST               basis,occlusion,env (default: those the inputs allow)\n"
            "  --vertex N                the vertex to show (up to %d times; default: an exposed\n"
            "                            and a half-occluded one, chosen from the bits of %d)\n"
            "  --degrees LIST            the map's degrees (default 1,2,4,8,16)\n"
            "  --occlusion-degrees LIST  the occlusion's degrees, at most 2L (default 1,2,4,8,14)\n"
            "  --panel-width PX          a lat-long panel's width, %d .. %d (default %d; its\n"
            "                            height is half, a basis sphere 7/16 of it)\n"
            "  --check-cache             check the shown vertices' bits against the bake's in\n"
            "                            --cache (the same settings; exit 1 when they differ)\n"
            "%s"
            "The lines printed: 'figures: env degree=D relerr=E' a degree (E as sh-error's csv),\n"
            "'figures: occlusion vertex=V why=W visible=F' (with --check-cache 'bits=cache')\n"
            "and 'figures: wrote FILE'.\n",
            FIG_MAX_VERTICES, FIG_CANDIDATES, PRT_PANEL_MIN_WIDTH, PRT_PANEL_MAX_WIDTH,
            PRT_PANEL_DEFAULT_WIDTH, farm_settings_usage());
}

/* A comma list of at most PRT_PANEL_MAX degrees in 0 .. hi into out. */
static prt_rc_t parse_degrees(const char *name, const char *v, int hi, int *out, size_t *n,
                              prt_err_t *err)
{
    char buf[128], *save = NULL;
    snprintf(buf, sizeof buf, "%s", v);
    *n = 0;
    for (char *t = strtok_r(buf, ",", &save); t; t = strtok_r(NULL, ",", &save)) {
        long d;
        if (*n == PRT_PANEL_MAX)
            return prt_err_set(err, PRT_ERR_ARG, "%s: more than %d degrees", name, PRT_PANEL_MAX);
        prt_rc_t rc = cli_parse_long(name, t, 0, hi, &d, err);
        if (rc) return rc;
        out[(*n)++] = (int)d;
    }
    return *n ? PRT_OK : prt_err_set(err, PRT_ERR_ARG, "%s: no degree given", name);
}

static prt_rc_t parse_only(const char *v, figures_opts_t *o, prt_err_t *err)
{
    char buf[64], *save = NULL;
    snprintf(buf, sizeof buf, "%s", v);
    o->basis = o->occlusion = o->env = false;
    for (char *t = strtok_r(buf, ",", &save); t; t = strtok_r(NULL, ",", &save)) {
        if (!strcmp(t, "basis")) o->basis = true;
        else if (!strcmp(t, "occlusion")) o->occlusion = true;
        else if (!strcmp(t, "env")) o->env = true;
        else return prt_err_set(err, PRT_ERR_ARG, "--only: unknown figure '%s' (basis, occlusion, env)", t);
    }
    return PRT_OK;
}

/* One option with its value; -1 with err set on a bad one, 0 when not ours. */
static int figures_option(figures_opts_t *o, int argc, char **argv, int *i, bool *only,
                          prt_err_t *err)
{
    const char *a = argv[*i], *v;
    if (strcmp(a, "--env") && strcmp(a, "--out") && strcmp(a, "--only") && strcmp(a, "--vertex") &&
        strcmp(a, "--degrees") && strcmp(a, "--occlusion-degrees") && strcmp(a, "--panel-width"))
        return 0;
    if (!(v = cli_value(argc, argv, i, err))) return -1;
    prt_rc_t rc = PRT_OK;
    if (!strcmp(a, "--env")) o->env_path = v;
    else if (!strcmp(a, "--out")) o->out_dir = v;
    else if (!strcmp(a, "--only")) *only = true, rc = parse_only(v, o, err);
    else if (!strcmp(a, "--panel-width"))
        rc = cli_parse_long(a, v, PRT_PANEL_MIN_WIDTH, PRT_PANEL_MAX_WIDTH, &o->width, err);
    else if (!strcmp(a, "--degrees"))
        rc = parse_degrees(a, v, PRT_MAX_DEGREE, o->degrees, &o->ndeg, err);
    else if (!strcmp(a, "--occlusion-degrees"))
        rc = parse_degrees(a, v, PRT_COEFFS_MAX_DEGREE, o->occ_degrees, &o->nocc, err);
    else if (o->nvert == FIG_MAX_VERTICES)
        rc = prt_err_set(err, PRT_ERR_ARG, "--vertex: more than %d vertices", FIG_MAX_VERTICES);
    else rc = cli_parse_u64(a, v, &o->vertex[o->nvert++], err);
    return rc ? -1 : 1;
}

/* The command line into o: -1 to go on, else the exit code. */
static int parse_options(int argc, char **argv, figures_opts_t *o)
{
    prt_err_t err = {0};
    bool only = false;
    static const int map_degrees[5] = {1, 2, 4, 8, 16}, occ_degrees[5] = {1, 2, 4, 8, 14};
    *o = (figures_opts_t){.ndeg = 5, .nocc = 5, .width = PRT_PANEL_DEFAULT_WIDTH};
    memcpy(o->degrees, map_degrees, sizeof map_degrees);
    memcpy(o->occ_degrees, occ_degrees, sizeof occ_degrees);
    farm_settings_init(&o->set);
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        if (!strcmp(argv[i], "--check-cache")) {
            o->check_cache = true;
            continue;
        }
        int r = figures_option(o, argc, argv, &i, &only, &err);
        if (r == 0) r = farm_settings_option(&o->set, argc, argv, &i, &err);
        if (r < 0) goto usage_error;
        if (r == 0) {
            prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s'", argv[i]);
            goto usage_error;
        }
    }
    if (!only) o->basis = true, o->occlusion = o->set.mesh_path, o->env = o->env_path;
    if (!o->out_dir) prt_err_set(&err, PRT_ERR_ARG, "--out DIR is required");
    else if (o->occlusion && !o->set.mesh_path)
        prt_err_set(&err, PRT_ERR_ARG, "the occlusion figure needs --mesh FILE");
    else if (o->env && !o->env_path) prt_err_set(&err, PRT_ERR_ARG, "the map figure needs --env FILE");
    else return -1;
usage_error:
    fprintf(stderr, "figures: %s (try --help)\n", err.msg);
    return 2;
}

/* DIR/name into path. */
static void out_path(const figures_opts_t *o, const char *name, char *path, size_t size)
{
    snprintf(path, size, "%s/%s", o->out_dir, name);
}

/* The map figure: the exact projection of each channel at the highest degree (a lower
 * degree's coefficients are its prefix), the luminance's errors as sh-error computes them. */
static prt_rc_t figure_env(const figures_opts_t *o, prt_err_t *err)
{
    prt_envmap_t *env = NULL;
    double *full = NULL, *coeffs[PRT_PANEL_MAX] = {0}, relerr[PRT_PANEL_MAX];
    int B = 0;
    for (size_t k = 0; k < o->ndeg; k++) B = o->degrees[k] > B ? o->degrees[k] : B;
    size_t NB = prt_sh_count(B);
    prt_rc_t rc = prt_envmap_load(o->env_path, PRT_ENV_LATLONG, &env, err);
    if (!rc) rc = sh_error_env_relerr(env, o->ndeg, o->degrees, relerr, err);
    if (!rc && !(full = malloc(3 * NB * sizeof *full)))
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    for (int ch = 0; ch < 3 && !rc; ch++) rc = sh_error_env_coeffs(env, B, ch, full + ch * NB, err);
    for (size_t k = 0; k < o->ndeg && !rc; k++) {
        size_t N = prt_sh_count(o->degrees[k]);
        if (!(coeffs[k] = malloc(3 * N * sizeof *coeffs[k]))) {
            rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
            break;
        }
        for (int ch = 0; ch < 3; ch++)
            memcpy(coeffs[k] + (size_t)ch * N, full + (size_t)ch * NB, N * sizeof *full);
        printf("figures: env degree=%d relerr=%.6e\n", o->degrees[k], relerr[k]);
    }
    char path[4096];
    out_path(o, "env.png", path, sizeof path);
    const char *name = strrchr(o->env_path, '/');
    if (!rc) rc = prt_panel_env(env, name ? name + 1 : o->env_path, o->ndeg, o->degrees,
                                (const double *const *)coeffs, relerr, (int)o->width, path, err);
    if (!rc) printf("figures: wrote %s\n", path);
    for (size_t k = 0; k < PRT_PANEL_MAX; k++) free(coeffs[k]);
    free(full);
    prt_envmap_destroy(&env);
    return rc;
}

/* The occlusion figure's scene: the plan, its ray caster and its coefficient table. */
typedef struct occ_scene {
    farm_plan_t plan;        /* mesh, directions, eps */
    prt_accel_t *accel;      /* over the mesh */
    prt_coeffs_t *table;     /* the direction set's table at 2L */
} occ_scene_t;

/* The bits and c_v of vertex v (the kernels a bake's OCCLUSION job runs, with its inputs). */
static prt_rc_t vertex_bits(const occ_scene_t *s, uint64_t v, uint64_t *bits, float *c,
                            prt_err_t *err)
{
    prt_occlusion_job_t job;
    prt_occlusion_job_init(&job, s->plan.mesh, s->accel, s->plan.samples.dirs, s->plan.samples.count);
    job.eps = s->plan.eps;
    job.v0 = (size_t)v;
    job.v1 = (size_t)v + 1;
    job.threads = 2;
    memset(bits, 0, s->plan.stride_words * sizeof *bits);
    prt_rc_t rc = prt_occlusion_bake(&job, bits, NULL, err);
    if (!rc && c) rc = prt_coeffs_from_bits(s->table, bits, s->plan.stride_words, 1, PRT_SIMD_AUTO, c, err);
    return rc;
}

/* The visible share of the directions above v's tangent plane. */
static double visible_share(const occ_scene_t *s, uint64_t v, const uint64_t *bits)
{
    const float *n = s->plan.mesh->normals + 3 * v;
    size_t vis = 0, above = 0;
    for (size_t j = 0; j < s->plan.samples.count; j++) {
        const double *q = s->plan.samples.dirs + 3 * j;
        vis += (bits[j / 64] >> (j % 64)) & 1u;
        above += q[0] * n[0] + q[1] * n[1] + q[2] * n[2] > 0;
    }
    return above ? (double)vis / (double)above : 0.0;
}

/* An exposed vertex (the largest visible share) and a half-occluded one (nearest 1/2) among
 * FIG_CANDIDATES evenly spaced vertices (the lowest index on a tie). */
static prt_rc_t choose_vertices(const occ_scene_t *s, uint64_t *chosen, prt_err_t *err)
{
    size_t V = s->plan.mesh->vertex_count, step = V > FIG_CANDIDATES ? V / FIG_CANDIDATES : 1;
    uint64_t *bits = malloc(s->plan.stride_words * sizeof *bits);
    if (!bits) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    double best_exposed = -1, best_half = INFINITY;
    prt_rc_t rc = PRT_OK;
    for (size_t v = 0; v < V && !rc; v += step) {
        if ((rc = vertex_bits(s, v, bits, NULL, err))) break;
        double f = visible_share(s, v, bits);
        if (f > best_exposed) best_exposed = f, chosen[0] = v;
        if (fabs(f - 0.5) < best_half) best_half = fabs(f - 0.5), chosen[1] = v;
    }
    free(bits);
    return rc;
}

/* Vertex v's row of bits in the cache's occlusion artifact of these settings is bits.
 * Returns PRT_OK, PRT_ERR_CACHE (no such chunk: "bake first"; a short one) or
 * PRT_ERR_INTERNAL (they differ), err set. */
static prt_rc_t check_cached_bits(const occ_scene_t *s, const char *path, uint64_t v,
                                  const uint64_t *bits, prt_err_t *err)
{
    prt_cache_t *cache = NULL;
    void *data = NULL;
    size_t len = 0, row = s->plan.stride_words * sizeof *bits, at = (v % FARM_CHUNK_VERTICES) * row;
    prt_rc_t rc = prt_cache_open(path, PRT_CACHE_READONLY, &cache, err);
    if (rc) {
        char msg[sizeof err->msg];
        snprintf(msg, sizeof msg, "%s", err->msg);
        return prt_err_set(err, rc, "%s (bake first)", msg);
    }
    if (prt_cache_get(cache, s->plan.occlusion_key, v / FARM_CHUNK_VERTICES, &data, &len, NULL))
        rc = prt_err_set(err, PRT_ERR_CACHE, "%s: no occlusion bits of vertex %llu for these "
                         "settings (bake first): %s", path, (unsigned long long)v,
                         prt_cache_errmsg(cache));
    else if (len < at + row)
        rc = prt_err_set(err, PRT_ERR_CACHE, "%s: the occlusion chunk of vertex %llu is short",
                         path, (unsigned long long)v);
    else if (memcmp((const uint8_t *)data + at, bits, row))
        rc = prt_err_set(err, PRT_ERR_INTERNAL, "vertex %llu: its bits differ from the cache's",
                         (unsigned long long)v);
    free(data);
    prt_cache_close(&cache);
    return rc;
}

/* Draws the occlusion figure of the chosen vertices (verts, bits and coefficients filled). */
static prt_rc_t occlusion_draw(const figures_opts_t *o, const occ_scene_t *s, size_t n,
                               const uint64_t *ids, const char *const *why, prt_err_t *err)
{
    size_t W = s->plan.stride_words, C = s->plan.coeff_count;
    uint64_t *bits = malloc(n * W * sizeof *bits);
    float *c = malloc(n * C * sizeof *c);
    double *relerr = malloc(n * PRT_PANEL_MAX * sizeof *relerr);
    prt_panel_vertex_t verts[FIG_MAX_VERTICES];
    prt_rc_t rc = PRT_OK;
    if (!bits || !c || !relerr) rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    for (size_t k = 0; k < n && !rc; k++) {
        rc = vertex_bits(s, ids[k], bits + k * W, c + k * C, err);
        if (!rc && o->check_cache) rc = check_cached_bits(s, o->set.cache_path, ids[k], bits + k * W, err);
        verts[k] = (prt_panel_vertex_t){ids[k], why[k], bits + k * W,
                                        s->plan.mesh->normals + 3 * ids[k], c + k * C,
                                        relerr + k * PRT_PANEL_MAX};
        if (!rc)
            printf("figures: occlusion vertex=%llu why=%s visible=%.6f%s\n",
                   (unsigned long long)ids[k], why[k], visible_share(s, ids[k], bits + k * W),
                   o->check_cache ? " bits=cache" : "");
    }
    char path[4096];
    out_path(o, "occlusion.png", path, sizeof path);
    if (!rc) rc = prt_panel_occlusion(&s->plan.samples, s->plan.coeff_degree, n, verts, o->nocc,
                                      o->occ_degrees, (int)o->width, path, err);
    for (size_t k = 0; k < n && !rc; k++)
        for (size_t d = 0; d < o->nocc; d++)
            printf("figures: occlusion vertex=%llu degree=%d relerr=%.6e\n",
                   (unsigned long long)ids[k], o->occ_degrees[d], verts[k].relerr[d]);
    if (!rc) printf("figures: wrote %s\n", path);
    free(bits);
    free(c);
    free(relerr);
    return rc;
}

static prt_rc_t figure_occlusion(const figures_opts_t *o, prt_err_t *err)
{
    occ_scene_t s = {0};
    prt_rc_t rc = farm_plan_make(&o->set, &s.plan, err);
    if (!rc) rc = prt_accel_new(o->set.accel, s.plan.mesh, &s.accel, err);
    if (!rc && !(s.table = prt_coeffs_new(s.plan.samples.dirs, s.plan.samples.weights,
                                          s.plan.samples.count, s.plan.coeff_degree, err)))
        rc = err->rc;
    for (size_t k = 0; k < o->nocc && !rc; k++)
        if (o->occ_degrees[k] > s.plan.coeff_degree)
            rc = prt_err_set(err, PRT_ERR_ARG, "--occlusion-degrees: %d is above the bake's 2L = %d "
                             "(raise --degree)", o->occ_degrees[k], s.plan.coeff_degree);
    for (size_t k = 0; k < o->nvert && !rc; k++)
        if (o->vertex[k] >= s.plan.mesh->vertex_count)
            rc = prt_err_set(err, PRT_ERR_ARG, "--vertex: %llu is not below the mesh's %zu vertices",
                             (unsigned long long)o->vertex[k], s.plan.mesh->vertex_count);
    uint64_t auto_ids[2] = {0, 0};
    const char *why[FIG_MAX_VERTICES] = {"chosen", "chosen", "chosen", "chosen"};
    if (!rc && !o->nvert) {
        rc = choose_vertices(&s, auto_ids, err);
        why[0] = "exposed", why[1] = "half-occluded";
    }
    if (!rc) rc = occlusion_draw(o, &s, o->nvert ? o->nvert : 2, o->nvert ? o->vertex : auto_ids,
                                 why, err);
    prt_coeffs_destroy(&s.table);
    prt_accel_destroy(&s.accel);
    farm_plan_clear(&s.plan);
    return rc;
}

int cmd_figures(int argc, char **argv)
{
    figures_opts_t o;
    int code = parse_options(argc, argv, &o);
    if (code >= 0) return code;
    prt_err_t err = {0};
    char path[4096];
    if (mkdir(o.out_dir, 0777) && errno != EEXIST) {
        prt_err_set(&err, PRT_ERR_IO, "%s: cannot make the folder: %s", o.out_dir, strerror(errno));
        goto fail;
    }
    out_path(&o, "basis.png", path, sizeof path);
    if (o.basis) {
        if (prt_panel_basis(3, (int)o.width, path, &err)) goto fail;
        printf("figures: wrote %s\n", path);
    }
    if ((o.env && figure_env(&o, &err)) || (o.occlusion && figure_occlusion(&o, &err))) goto fail;
    return 0;
fail:
    fprintf(stderr, "figures: %s\n", err.msg);
    return err.rc == PRT_ERR_ARG ? 2 : 1; /* a bad command line, not a failed figure */
}
