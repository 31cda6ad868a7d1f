/* cmd_export.c: `prt-coordinator export`: bakes what the cache lacks, then writes the mesh
 * with every vertex's diffuse transfer vector t_v (diffuse_transfer.h) as binary glTF custom
 * attributes or PLY properties, and the conventions that give them meaning (glTF extras or a
 * JSON sidecar); optionally c_v and the coefficients e of a map. docs/export.md. */
#include "cli.h"
#include "commands.h"
#include "clock.h"
#include "farm.h"
#include "out_file.h"
#include "runtime.h"
#include "vertex_coeffs.h"

#include "cache.h"
#include "diffuse_transfer.h"
#include "env_load.h"
#include "envmap.h"
#include "gltf_io.h"
#include "partial_file.h"
#include "ply_io.h"
#include "sh.h"
#include "shade.h"

#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* The file formats. */
typedef enum export_format {
    EXPORT_NONE = 0, /* --format not given */
    EXPORT_GLB,      /* binary glTF 2.0, conventions in the mesh's extras */
    EXPORT_PLY       /* binary PLY, conventions in OUT.json */
} export_format_t;

/* The command line beyond the farm's options. */
typedef struct export_opts {
    export_format_t format;    /* --format */
    const char *out;           /* --out FILE */
    bool with_coeffs;          /* --with-coefficients */
    const char *env_path;      /* --env FILE, or NULL */
    prt_env_mapping_t mapping; /* --env-mapping */
    double rotate[3];          /* --env-rotate yaw,pitch,roll (degrees) */
    long threads;              /* --threads: threads computing t_v */
} export_opts_t;

/* What the conventions are written from. */
typedef struct export_data {
    const farm_plan_t *plan;    /* mesh, directions, degree */
    const farm_settings_t *set; /* --mesh as given, the pattern */
    const double *env;          /* 3 N map coefficients, channel-major, or NULL */
    const export_opts_t *x;     /* the options */
} export_data_t;

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator export --mesh FILE --format glb|ply --out FILE [options]\n"
            "\n"
            "Bakes what the cache lacks, then writes the mesh with every vertex's diffuse\n"
            "transfer vector t_v (N = (L+1)^2 floats at --degree L): t_v . e_c, with e_c the SH\n"
            "coefficients of a map in channel c, is the self-shadowed irradiance at the vertex,\n"
            "render's diffuse layer there (a Lambertian surface of albedo rho reflects\n"
            "rho / pi times it). docs/export.md gives the conventions and a shader.\n"
            "\n"
            "  --format glb|ply    binary glTF 2.0 (attributes _PRT_T0.. as VEC4 floats, the last\n"
            "                      padded with zeros; conventions in the mesh's extras.prt) or\n"
            "                      binary PLY (properties prt_t0..; conventions in OUT.json)\n"
            "  --out FILE          the output file (required)\n"
            "  --with-coefficients also c_v, the occlusion's (2L+1)^2 SH coefficients (_PRT_C..,\n"
            "                      prt_c..): the shadowed light M_v e for glossy materials\n"
            "  --env FILE          also the map's coefficients e (as render projects them) in\n"
            "                      the conventions, with --env-mapping latlong|probe and\n"
            "                      --env-rotate Y,P,R (degrees) as for render\n"
            "  --threads T         threads computing t_v (default: one per core)\n"
            "\nbake settings and farm options:\n%s"
            "\nThe last line printed is always\n"
            "  export: format=F vertices=V degree=L values_per_vertex=N coefficients=0|K\n"
            "          jobs=J reused_jobs=U bytes=B seconds=S out=FILE\n",
            bake_opts_usage());
}

/* export's own options: 1 consumed, 0 not one of them, -1 a bad value (err set). */
static int export_option(export_opts_t *x, int argc, char **argv, int *i, prt_err_t *err)
{
    const char *a = argv[*i], *v;
    if (!strcmp(a, "--with-coefficients")) {
        x->with_coeffs = true;
        return 1;
    }
    static const char *const with_value[] = {"--format", "--out", "--env", "--env-mapping",
                                             "--env-rotate", "--threads"};
    size_t k = 0, n = sizeof with_value / sizeof *with_value;
    while (k < n && strcmp(a, with_value[k])) k++;
    if (k == n) return 0;
    if (!(v = cli_value(argc, argv, i, err))) return -1;
    prt_rc_t rc = PRT_OK;
    if (!strcmp(a, "--format")) {
        x->format = !strcmp(v, "glb") ? EXPORT_GLB : !strcmp(v, "ply") ? EXPORT_PLY : EXPORT_NONE;
        if (x->format == EXPORT_NONE)
            rc = prt_err_set(err, PRT_ERR_ARG, "--format: unknown format '%s' (glb or ply)", v);
    } else if (!strcmp(a, "--out")) x->out = v;
    else if (!strcmp(a, "--env")) x->env_path = v;
    else if (!strcmp(a, "--env-mapping")) rc = prt_envmap_parse_mapping(v, &x->mapping, err);
    else if (!strcmp(a, "--env-rotate")) rc = prt_envmap_parse_rotation(v, x->rotate, err);
    else rc = cli_parse_long(a, v, 1, PRT_PARALLEL_MAX_THREADS, &x->threads, err);
    return rc ? -1 : 1;
}

/* The command line: 0 after --help, 2 for a bad one (the error printed), -1 to go on. */
static int export_parse(int argc, char **argv, export_opts_t *x, bake_opts_t *o)
{
    prt_err_t err = {0};
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        int k = export_option(x, argc, argv, &i, &err);
        if (k == 0) k = bake_opts_option(o, argc, argv, &i, &err);
        if (k == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
        if (k <= 0) goto bad;
    }
    if (bake_opts_finish(o, &err)) goto bad;
    if (x->format == EXPORT_NONE || !x->out) {
        prt_err_set(&err, PRT_ERR_ARG, "%s is required (try --help)",
                    x->format == EXPORT_NONE ? "--format glb|ply" : "--out FILE");
        goto bad;
    }
    if (x->threads == 0) {
        long cores = sysconf(_SC_NPROCESSORS_ONLN);
        x->threads = cores < 1 ? 1 : cores > PRT_PARALLEL_MAX_THREADS ? PRT_PARALLEL_MAX_THREADS
                                                                      : cores;
    }
    return -1;
bad:
    fprintf(stderr, "prt-coordinator export: %s\n", err.msg);
    return 2;
}

/* ---- the conventions --------------------------------------------------------------------- */

/* s as a JSON string. */
static void json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        if (*p == '"' || *p == '\\') fprintf(f, "\\%c", *p);
        else if (*p < 0x20) fprintf(f, "\\u%04x", *p);
        else fputc(*p, f);
    }
    fputc('"', f);
}

/* An array of n doubles, exact to the last bit. */
static void json_doubles(FILE *f, const double *v, size_t n)
{
    fputc('[', f);
    for (size_t i = 0; i < n; i++) fprintf(f, "%s%.17g", i ? "," : "", v[i]);
    fputc(']', f);
}

/* The names of an attribute's values: the glTF accessors (VEC4 slices) or PLY properties. */
static void json_names(FILE *f, export_format_t format, const char *prefix, size_t width)
{
    size_t n = format == EXPORT_GLB ? (width + 3) / 4 : width;
    fputc('[', f);
    for (size_t i = 0; i < n; i++) fprintf(f, "%s\"%s%zu\"", i ? "," : "", prefix, i);
    fputc(']', f);
}

/* The map's part of the conventions. */
static void json_environment(FILE *f, const export_data_t *d, size_t N)
{
    const export_opts_t *x = d->x;
    fprintf(f, ",\"environment\":{\"file\":");
    json_string(f, x->env_path);
    fprintf(f, ",\"mapping\":\"%s\",\"rotation_ypr_deg\":", prt_envmap_mapping_name(x->mapping));
    json_doubles(f, x->rotate, 3);
    fprintf(f, ",\"projection\":\"to the export's degree, as render projects the map\","
            "\"coefficients_rgb\":[");
    for (int c = 0; c < 3; c++) {
        if (c) fputc(',', f);
        json_doubles(f, d->env + (size_t)c * N, N);
    }
    fprintf(f, "]}");
}

/* The conventions object, {"prt": {...}}: what the values are and how to use them. */
static void json_conventions(FILE *f, const export_data_t *d)
{
    const farm_plan_t *p = d->plan;
    const bool glb = d->x->format == EXPORT_GLB;
    int L = p->degree;
    size_t N = prt_sh_count(L);
    double dl[PRT_MAX_DEGREE + 1];
    prt_shade_ctx_t *ctx = prt_shade_ctx_new(L, 1.0, NULL);
    for (int l = 0; l <= L; l++) dl[l] = ctx ? prt_shade_ctx_diffuse_factors(ctx)[l] : 0.0;
    prt_shade_ctx_destroy(&ctx);
    fprintf(f, "{\"prt\":{\"generator\":\"prtfarm %s\",\"conventions_version\":1,\"mesh\":",
            PRT_VERSION);
    json_string(f, d->set->mesh_path);
    fprintf(f, ",\"vertices\":%zu,\"degree\":%d,\"coefficients_per_vertex\":%zu,"
            "\"transfer\":{\"names\":", p->mesh->vertex_count, L, N);
    json_names(f, d->x->format, glb ? "_PRT_T" : "prt_t", N);
    fprintf(f, ",\"layout\":\"%s\",\"meaning\":\"t_v = M_v (d * Y(n_v)): the transfer matrix "
            "of the vertex (self-shadowing) times the clamped-cosine kernel about its normal\","
            "\"irradiance\":\"E_c(v) = sum_j t_v[j] e_c[j], e_c the SH coefficients of the "
            "distant light in channel c (radiance); a unit sky unoccluded gives pi\","
            "\"radiance\":\"Lambertian albedo rho: L_out,c = rho_c / pi * E_c(v); prtfarm's "
            "render shows kd * albedo_c * E_c(v)\",\"interpolation\":\"linear across "
            "triangles: render's value at the vertices (render interpolates the light and "
            "takes the cosine at the interpolated normal)\"}",
            glb ? "t_v[j] is component j % 4 of attribute _PRT_T(j / 4); components past N - 1 "
                  "are 0"
                : "t_v[j] is vertex property prt_t<j>");
    fprintf(f, ",\"sh\":{\"basis\":\"real spherical harmonics, orthonormal over the sphere "
            "(integral Y_i Y_j dw = delta_ij), no Condon-Shortley phase: Y_1^-1, Y_1^0, Y_1^1 "
            "= sqrt(3/(4 pi)) (y, z, x)\",\"ordering\":\"j = l*l + l + m, l = 0..L, m = -l..l\","
            "\"direction\":\"w = (sin t cos p, sin t sin p, cos t), t from +z\","
            "\"frame\":\"the coordinates of POSITION and NORMAL as stored (the mesh file's, no "
            "axis conversion, no node transform); the light's directions are in this frame, "
            "+z the zenith of a lat-long map (docs/envmap.md)\"}");
    fprintf(f, ",\"cosine_kernel\":{\"folded_in\":true,\"function\":\"max(0, w . n_v)\","
            "\"factors_by_degree\":");
    json_doubles(f, dl, (size_t)L + 1);
    fprintf(f, ",\"factor\":\"d_l = sqrt(4 pi / (2 l + 1)) g_l, g_l the zonal coefficients of "
            "max(0, x) (Funk-Hecke)\"},\"occlusion\":{\"directions\":%zu,\"pattern\":\"%s\","
            "\"ray_offset\":%.9g,\"below_horizon\":\"occluded\"}",
            p->samples.count, prt_pattern_name(d->set->pattern), (double)p->eps);
    if (d->x->with_coeffs) {
        fprintf(f, ",\"coefficients\":{\"degree\":%d,\"count\":%zu,\"names\":", 2 * L,
                prt_sh_count(2 * L));
        json_names(f, d->x->format, glb ? "_PRT_C" : "prt_c", prt_sh_count(2 * L));
        fprintf(f, ",\"meaning\":\"c_v[i] = sum_s w_s o_v(x_s) Y_i(x_s), the occlusion's SH "
                "coefficients; M_v[j][k] = sum_i c_v[i] G(i,j,k) (Gaunt), the shadowed light "
                "M_v e\"}");
    }
    if (d->env) json_environment(f, d, N);
    fprintf(f, "}}");
}

/* ---- the run ------------------------------------------------------------------------------ */

/* The map of --env, turned and projected to degree L as render does: *env 3 N doubles. */
static prt_rc_t export_env(const export_opts_t *x, int L, double **env, prt_err_t *err)
{
    prt_envmap_t *map = NULL;
    prt_rc_t rc = env_load(x->env_path, x->mapping, &map, err);
    if (rc) return rc;
    prt_envmap_set_rotation(map, x->rotate[0], x->rotate[1], x->rotate[2]);
    if (!(*env = malloc(3 * prt_sh_count(L) * sizeof **env)))
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    else rc = prt_envmap_project_auto(map, L, *env, err);
    prt_envmap_destroy(&map);
    return rc;
}

/* The file of the conventions: OUT.json for PLY, none for glb (NULL). Malloc'd. */
static char *sidecar_path(const export_opts_t *x)
{
    if (x->format != EXPORT_PLY) return NULL;
    size_t n = strlen(x->out) + 6;
    char *p = malloc(n);
    if (p) snprintf(p, n, "%s.json", x->out);
    return p;
}

/* Fails early, before any baking, when path cannot be written: its temporary is made and
 * removed again (out_file.h), an existing file is left as it is. */
static prt_rc_t probe_writable(const char *path, prt_err_t *err)
{
    out_file_t o;
    if (!path) return prt_err_set(err, PRT_ERR_IO, "sidecar: cannot write");
    prt_rc_t rc = out_file_begin(&o, path, err);
    if (rc) return rc;
    out_file_end(&o, PRT_ERR_IO, NULL); /* the probe's temporary removed */
    return PRT_OK;
}

/* Writes the conventions text as path. */
static prt_rc_t write_text(const char *path, const char *text, prt_err_t *err)
{
    FILE *f = fopen(path, "wb");
    int bad = !f || fputs(text, f) == EOF || fputc('\n', f) == EOF;
    if ((f && fclose(f) != 0) || bad) {
        if (f) prt_remove_partial(path);
        return prt_err_set(err, PRT_ERR_IO, "%s: cannot write", path);
    }
    return PRT_OK;
}

/* The files: the mesh with t_v (and c_v) and the conventions, from c (V rows of (2L+1)^2). */
static prt_rc_t export_write(const export_data_t *d, const float *t, const float *c,
                             const char *sidecar, prt_err_t *err)
{
    const prt_mesh_t *m = d->plan->mesh;
    const bool glb = d->x->format == EXPORT_GLB;
    int L = d->plan->degree;
    prt_vertex_attr_t attrs[2] = {{glb ? "_PRT_T" : "prt_t", t, prt_sh_count(L)},
                                  {glb ? "_PRT_C" : "prt_c", c, prt_sh_count(2 * L)}};
    prt_attr_mesh_t am = {m->vertex_count, m->triangle_count, m->positions, m->normals,
                          m->triangles, attrs, d->x->with_coeffs ? 2 : 1};
    char *json = NULL;
    size_t json_len = 0;
    FILE *mem = open_memstream(&json, &json_len);
    if (!mem) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    json_conventions(mem, d);
    prt_rc_t rc = fclose(mem) == 0 && json ? PRT_OK
                                           : prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    out_file_t out, side; /* each written whole beside its name, then moved into place */
    if (!rc) rc = out_file_begin(&out, d->x->out, err);
    if (!rc && glb) rc = out_file_end(&out, prt_gltf_write_glb(out.temp, &am, json, err), err);
    if (!rc && !glb && (rc = out_file_begin(&side, sidecar, err))) out_file_end(&out, rc, err);
    else if (!rc && !glb) {
        char comment[640];
        const char *base = strrchr(sidecar, '/');
        snprintf(comment, sizeof comment, "prtfarm %s export: t_v at degree %d, conventions in "
                 "%s beside this file", PRT_VERSION, L, base ? base + 1 : sidecar);
        const char *comments[1] = {comment};
        rc = prt_ply_write(out.temp, &am, comments, 1, err);
        if (!rc) rc = write_text(side.temp, json, err);
        rc = out_file_end(&side, out_file_end(&out, rc, err), err);
    }
    free(json);
    return rc;
}

/* t_v of the vertices of one chunk of cached coefficients, as the walk reads them. */
typedef struct transfer_walk {
    prt_diffuse_transfer_t *dt;       /* degree L */
    const float *normals;             /* the mesh's */
    size_t N;                         /* values of t_v, (L+1)^2 */
    int threads;                      /* --threads */
    float *t;                         /* V x N, filled */
    prt_err_t *err;                   /* why a chunk was refused */
} transfer_walk_t;

static prt_rc_t transfer_chunk(void *ctx, uint64_t v0, size_t n, const float *c, size_t stride)
{
    transfer_walk_t *w = ctx;
    return prt_diffuse_transfer_vertices(w->dt, c, stride, w->normals + 3 * v0, n, w->threads,
                                         w->t + v0 * w->N, w->err);
}

/* t_v of every vertex from the cached c_v (malloc'd into *t), and with --with-coefficients
 * the c_v too (into *c; else the coefficients are read chunk by chunk, never held whole). */
static prt_rc_t export_vectors(const export_opts_t *x, const farm_settings_t *set,
                               const farm_plan_t *plan, float **t, float **c, prt_err_t *err)
{
    prt_cache_t *cache = NULL;
    int L = plan->degree;
    size_t V = plan->mesh->vertex_count;
    transfer_walk_t w = {prt_diffuse_transfer_new(L, err), plan->mesh->normals, prt_sh_count(L),
                         (int)x->threads, NULL, err};
    prt_rc_t rc = w.dt ? PRT_OK : err->rc;
    if (!rc && !(*t = w.t = malloc((V ? V : 1) * w.N * sizeof **t)))
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu vertices", V);
    if (!rc) rc = prt_cache_open(set->cache_path, PRT_CACHE_READONLY, &cache, err);
    if (!rc && x->with_coeffs) rc = farm_coeffs_read(cache, plan, L, c, err);
    if (!rc && x->with_coeffs)
        rc = prt_diffuse_transfer_vertices(w.dt, *c, prt_sh_count(2 * L), plan->mesh->normals, V,
                                           (int)x->threads, *t, err);
    else if (!rc)
        rc = farm_coeffs_walk(cache, plan, L, transfer_chunk, &w, err);
    prt_diffuse_transfer_destroy(&w.dt);
    prt_cache_close(&cache);
    return rc;
}

/* export_vectors as bake_run_read's reader. */
typedef struct export_read {
    const export_opts_t *x;
    const farm_settings_t *set;
    const farm_plan_t *plan;
    float **t, **c;
} export_read_t;

static prt_rc_t export_read(void *ctx, prt_err_t *err)
{
    export_read_t *er = ctx;
    free(*er->t);
    free(*er->c);
    *er->t = *er->c = NULL;
    return export_vectors(er->x, er->set, er->plan, er->t, er->c, err);
}

int cmd_export(int argc, char **argv)
{
    export_opts_t x = {0};
    x.mapping = PRT_ENV_LATLONG;
    bake_opts_t o;
    bake_opts_init(&o);
    int code = export_parse(argc, argv, &x, &o);
    if (code >= 0) return code;
    code = 1;
    prt_err_t err = {0};
    farm_plan_t plan = {0};
    bake_report_t rep = {0};
    double *env = NULL, t0 = prt_clock_s();
    float *t = NULL, *c = NULL;
    char *sidecar = sidecar_path(&x);
    struct stat st;
    if ((x.format == EXPORT_PLY && !sidecar) ||
        probe_writable(x.out, &err) || (sidecar && probe_writable(sidecar, &err)))
        goto fail;
    if (x.env_path && export_env(&x, (int)o.set.degree, &env, &err)) goto fail;
    export_read_t er = {&x, &o.set, &plan, &t, &c};
    if (farm_plan_make(&o.set, &plan, &err) ||
        bake_run_read("export", &o, &plan, NULL, &rep, export_read, &er, &err))
        goto fail;
    export_data_t d = {&plan, &o.set, env, &x};
    if (export_write(&d, t, c, sidecar, &err)) goto fail;
    if (stat(x.out, &st) != 0) {
        prt_err_set(&err, PRT_ERR_IO, "%s: cannot read back its size", x.out);
        goto fail;
    }
    printf("export: format=%s vertices=%zu degree=%d values_per_vertex=%zu coefficients=%zu "
           "jobs=%zu reused_jobs=%zu bytes=%lld seconds=%.3f out=%s\n",
           x.format == EXPORT_GLB ? "glb" : "ply", plan.mesh->vertex_count, plan.degree,
           prt_sh_count(plan.degree), x.with_coeffs ? prt_sh_count(2 * plan.degree) : 0,
           rep.jobs, rep.reused_jobs, (long long)st.st_size, prt_clock_s() - t0, x.out);
    fflush(stdout);
    code = 0;
fail:
    if (code) { /* no old file is left to pass for this run's (written whole: out_file.h) */
        fprintf(stderr, "prt-coordinator export: %s\n", err.msg[0] ? err.msg : "out of memory");
        prt_remove_partial(x.out);
        if (sidecar) prt_remove_partial(sidecar);
    }
    farm_plan_clear(&plan);
    free(sidecar);
    free(env);
    free(t);
    free(c);
    return code;
}
