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

/* Vertices whose t_v (and c_v) are computed and written at once. */
#define EXPORT_GROUP 4096

/* The mesh file being written as the coefficients are read: t_v (and c_v) a group of
 * EXPORT_GROUP vertices at a time, so that neither is ever held whole. */
typedef struct export_stream {
    const export_data_t *d;
    prt_mesh_writer_t w;          /* the mesh file */
    prt_vertex_attr_t attrs[2];   /* its attributes, t_v and c_v (w keeps a pointer) */
    prt_diffuse_transfer_t *dt;   /* degree L */
    size_t N, NK;                 /* values of t_v, (L+1)^2, and of c_v, (2L+1)^2 */
    size_t stride;                /* floats a stored vertex (0 until the first chunk) */
    float *rows, *t, *c;          /* the group's stored coefficients, t_v, c_v */
    size_t group_v0, group_n;     /* the group's first vertex and its size so far */
    prt_err_t *err;               /* why a chunk was refused */
} export_stream_t;

static prt_rc_t stream_flush(export_stream_t *s)
{
    if (s->group_n == 0) return PRT_OK;
    const float *normals = s->d->plan->mesh->normals + 3 * s->group_v0;
    prt_rc_t rc = prt_diffuse_transfer_vertices(s->dt, s->rows, s->stride, normals, s->group_n,
                                                (int)s->d->x->threads, s->t, s->err);
    for (size_t k = 0; s->c && k < s->group_n; k++)
        memcpy(s->c + k * s->NK, s->rows + k * s->stride, s->NK * sizeof(float));
    const float *values[2] = {s->t, s->c};
    if (!rc) rc = prt_mesh_writer_vertices(&s->w, s->group_n, values, s->err);
    s->group_v0 += s->group_n;
    s->group_n = 0;
    return rc;
}

/* One chunk of cached coefficients (in vertex order, the walk's) into the group. */
static prt_rc_t stream_chunk(void *ctx, uint64_t v0, size_t n, const float *c, size_t stride)
{
    export_stream_t *s = ctx;
    (void)v0; /* the walk's order: the group's next vertices */
    if (!s->rows) {
        s->stride = stride;
        s->rows = malloc(EXPORT_GROUP * stride * sizeof(float));
        s->t = malloc(EXPORT_GROUP * s->N * sizeof(float));
        s->c = s->d->x->with_coeffs ? malloc(EXPORT_GROUP * s->NK * sizeof(float)) : NULL;
        if (!s->rows || !s->t || (s->d->x->with_coeffs && !s->c))
            return prt_err_set(s->err, PRT_ERR_NOMEM, "out of memory");
    }
    memcpy(s->rows + s->group_n * stride, c, n * stride * sizeof(float));
    s->group_n += n;
    return s->group_n + FARM_CHUNK_VERTICES > EXPORT_GROUP ? stream_flush(s) : PRT_OK;
}

/* Opens the mesh file of d at path (the conventions' JSON in a .glb's extras; a .ply's
 * comment names the sidecar) into s->w. */
static prt_rc_t stream_open(export_stream_t *s, const char *path, const char *json,
                            const char *sidecar, prt_err_t *err)
{
    const export_data_t *d = s->d;
    const prt_mesh_t *m = d->plan->mesh;
    const bool glb = d->x->format == EXPORT_GLB;
    int L = d->plan->degree;
    s->attrs[0] = (prt_vertex_attr_t){glb ? "_PRT_T" : "prt_t", NULL, s->N};
    s->attrs[1] = (prt_vertex_attr_t){glb ? "_PRT_C" : "prt_c", NULL, s->NK};
    prt_attr_mesh_t am = {m->vertex_count, m->triangle_count, m->positions, m->normals,
                          m->triangles, s->attrs, d->x->with_coeffs ? 2 : 1};
    if (glb) return prt_gltf_open(path, &am, json, &s->w, err);
    char comment[640];
    const char *base = strrchr(sidecar, '/');
    snprintf(comment, sizeof comment, "prtfarm %s export: t_v at degree %d, conventions in "
             "%s beside this file", PRT_VERSION, L, base ? base + 1 : sidecar);
    const char *comments[1] = {comment};
    return prt_ply_open(path, &am, comments, 1, &s->w, err);
}

/* The mesh file at path from the cached coefficients, written as they are read. */
static prt_rc_t stream_write(const export_data_t *d, const char *path, const char *json,
                             const char *sidecar, prt_err_t *err)
{
    int L = d->plan->degree;
    export_stream_t s = {.d = d, .dt = prt_diffuse_transfer_new(L, err), .N = prt_sh_count(L),
                         .NK = prt_sh_count(2 * L), .err = err};
    prt_cache_t *cache = NULL;
    prt_rc_t rc = s.dt ? stream_open(&s, path, json, sidecar, err) : err->rc;
    if (rc) {
        prt_diffuse_transfer_destroy(&s.dt);
        return rc;
    }
    rc = prt_cache_open(d->set->cache_path, PRT_CACHE_READONLY, &cache, err);
    if (!rc) rc = farm_coeffs_walk(cache, d->plan, L, stream_chunk, &s, err);
    if (!rc) rc = stream_flush(&s);
    rc = prt_mesh_writer_close(&s.w, rc, err);
    prt_cache_close(&cache);
    prt_diffuse_transfer_destroy(&s.dt);
    free(s.rows);
    free(s.t);
    free(s.c);
    return rc;
}

/* The files, bake_run_read's reader: the mesh with t_v (and c_v) and the conventions. */
typedef struct export_files {
    const export_data_t *d;
    const char *sidecar; /* the .ply's JSON sidecar, or NULL */
} export_files_t;

static prt_rc_t export_write(void *ctx, prt_err_t *err)
{
    const export_files_t *f = ctx;
    const export_data_t *d = f->d;
    char *json = NULL;
    size_t json_len = 0;
    FILE *mem = open_memstream(&json, &json_len);
    if (!mem) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    json_conventions(mem, d);
    prt_rc_t rc = fclose(mem) == 0 && json ? PRT_OK
                                           : prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    out_file_t out, side; /* each written whole beside its name, then moved into place */
    if (!rc) rc = out_file_begin(&out, d->x->out, err);
    if (!rc && d->x->format == EXPORT_GLB) {
        rc = out_file_end(&out, stream_write(d, out.temp, json, NULL, err), err);
    } else if (!rc && (rc = out_file_begin(&side, f->sidecar, err))) {
        out_file_end(&out, rc, err);
    } else if (!rc) {
        rc = stream_write(d, out.temp, NULL, f->sidecar, err);
        if (!rc) rc = write_text(side.temp, json, err);
        rc = out_file_end(&side, out_file_end(&out, rc, err), err);
    }
    free(json);
    return rc;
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
    char *sidecar = sidecar_path(&x);
    struct stat st;
    if ((x.format == EXPORT_PLY && !sidecar) ||
        probe_writable(x.out, &err) || (sidecar && probe_writable(sidecar, &err)))
        goto fail;
    if (x.env_path && export_env(&x, (int)o.set.degree, &env, &err)) goto fail;
    export_data_t d = {&plan, &o.set, env, &x};
    export_files_t files = {&d, sidecar};
    if (farm_plan_make(&o.set, &plan, &err) ||
        bake_run_read("export", &o, &plan, NULL, &rep, export_write, &files, &err))
        goto fail;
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
    return code;
}
