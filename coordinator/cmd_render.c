/* cmd_render.c: `prt-coordinator render`: bakes what the cache lacks and traces the image
 * through the farm (bake.h), then projects the environment, computes each vertex's light
 * L_v = M_v e, shades the diffuse and specular layers, composites them and writes the
 * layered EXR and the tone-mapped PNG (METHOD.md section 7). Occlusion, transfer matrices
 * and the trace come from the cache, so another environment, material or rotation of the
 * same mesh and camera traces and bakes nothing. */
#include "bake.h"
#include "cli.h"
#include "commands.h"
#include "farm.h"

#include "cache.h"
#include "camera.h"
#include "envmap.h"
#include "exr_io.h"
#include "png_io.h"
#include "shade.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* The command line of a render beyond the farm's options. */
typedef struct render_opts {
    const char *env_path;        /* --env FILE */
    prt_env_mapping_t mapping;   /* --env-mapping */
    double rotate[3];            /* --env-rotate yaw,pitch,roll (degrees) */
    const char *out_path;        /* --out FILE.exr */
    const char *png_path;        /* --png FILE.png, or NULL */
    long width, height;          /* --width, --height */
    bool explicit_camera;        /* --eye given (else --camera auto) */
    double eye[3], at[3], up[3]; /* --eye, --at, --up */
    double fov;                  /* --fov: vertical field of view, degrees */
    double kd, ks, shininess;    /* --kd, --ks, --shininess */
    double albedo[3];            /* --albedo */
    bool flat_background;        /* --background given */
    double background[3];        /* --background r,g,b */
    double exposure;             /* --exposure EV (PNG only) */
    long threads;                /* --threads: shading threads in this process */
    prt_exr_compression_t compression; /* --exr-compression */
} render_opts_t;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator render --mesh FILE --env FILE --out FILE.exr [options]\n"
            "\n"
            "Renders FILE lit by the environment map with self-shadowing: bakes the occlusion\n"
            "and transfer matrices the cache lacks, traces the image through workers, shades\n"
            "diffuse and Phong specular layers from the transfer matrices and writes a layered\n"
            "EXR (R G B A, diffuse.R/G/B, specular.R/G/B, depth.Z, normal.X/Y/Z) and a PNG.\n"
            "Another --env, --env-rotate or material reuses bake and trace from the cache.\n"
            "\n"
            "  --env FILE          environment map: OpenEXR, Radiance .hdr or .pfm (required)\n"
            "  --env-mapping M     latlong (default) or probe (angular map)\n"
            "  --env-rotate Y,P,R  turn the map: yaw about +z, pitch about +y, roll about +x,\n"
            "                      degrees (docs/envmap.md; default 0,0,0)\n"
            "  --out FILE.exr      the layered EXR (required)\n"
            "  --png FILE.png      also a tone-mapped sRGB preview of the composite\n"
            "  --width W           image width in pixels (default 1024)\n"
            "  --height H          image height in pixels (default 1024)\n"
            "  --camera auto       frame the mesh's bounding sphere from +z, up +y (default)\n"
            "  --eye X,Y,Z         place the camera instead (with --at, --up)\n"
            "  --at X,Y,Z          the point seen at the image centre (default 0,0,0)\n"
            "  --up X,Y,Z          world up (default 0,1,0)\n"
            "  --fov DEG           vertical field of view (default 40)\n"
            "  --kd K              diffuse weight (default 1)\n"
            "  --ks K              specular weight (default 0.5)\n"
            "  --shininess S       Phong exponent (default 10)\n"
            "  --albedo R,G,B      diffuse colour (default 0.8,0.8,0.8)\n"
            "  --background R,G,B  flat colour where the rays miss (default: the environment)\n"
            "  --exposure EV       PNG exposure in stops (default 0)\n"
            "  --threads T         shading threads of this process (default: one per core)\n"
            "  --exr-compression C rle (default), none, zip, zips or piz: all lossless; on a\n"
            "                      1024x1024 render rle writes in 0.15 s, zip in 0.9 s at half\n"
            "                      the size\n"
            "%s"
            "\n"
            "composite = kd * albedo * diffuse + ks * specular, where diffuse is the irradiance\n"
            "(integral of the shadowed light times the clamped cosine: pi under a unit sky) and\n"
            "specular the same with the Phong lobe about the mirror direction.\n"
            "The last line printed is always\n"
            "  render: width=W height=H stages_reused=LIST seconds=S\n",
            bake_opts_usage());
}

/* Parses the render's own options; returns 1 (consumed), 0 (not one), -1 (err set). */
static int render_option(render_opts_t *r, int argc, char **argv, int *i, prt_err_t *err)
{
    static const char *const with_value[] = {
        "--env", "--env-mapping", "--env-rotate", "--out", "--png", "--width", "--height",
        "--camera", "--eye", "--at", "--up", "--fov", "--kd", "--ks", "--shininess", "--albedo",
        "--background", "--exposure", "--threads", "--exr-compression"};
    const char *a = argv[*i], *v;
    size_t k = 0, n = sizeof with_value / sizeof *with_value;
    while (k < n && strcmp(a, with_value[k])) k++;
    if (k == n) return 0;
    if (!(v = cli_value(argc, argv, i, err))) return -1;
    prt_rc_t rc = PRT_OK;
    if (!strcmp(a, "--env")) r->env_path = v;
    else if (!strcmp(a, "--env-mapping")) rc = prt_envmap_parse_mapping(v, &r->mapping, err);
    else if (!strcmp(a, "--env-rotate")) rc = prt_envmap_parse_rotation(v, r->rotate, err);
    else if (!strcmp(a, "--out")) r->out_path = v;
    else if (!strcmp(a, "--png")) r->png_path = v;
    else if (!strcmp(a, "--width")) rc = cli_parse_long(a, v, 1, 16384, &r->width, err);
    else if (!strcmp(a, "--height")) rc = cli_parse_long(a, v, 1, 16384, &r->height, err);
    else if (!strcmp(a, "--camera")) {
        if (strcmp(v, "auto"))
            rc = prt_err_set(err, PRT_ERR_ARG, "--camera: '%s': the only value is auto (place "
                             "the camera with --eye, --at, --up, --fov)", v);
    } else if (!strcmp(a, "--eye")) {
        rc = cli_parse_vec(a, v, 3, -1e30, 1e30, r->eye, err);
        r->explicit_camera = true;
    } else if (!strcmp(a, "--at")) rc = cli_parse_vec(a, v, 3, -1e30, 1e30, r->at, err);
    else if (!strcmp(a, "--up")) rc = cli_parse_vec(a, v, 3, -1e30, 1e30, r->up, err);
    else if (!strcmp(a, "--fov")) {
        rc = cli_parse_double(a, v, 1e-3, 179, &r->fov, err);
    } else if (!strcmp(a, "--kd")) rc = cli_parse_double(a, v, 0, 1e6, &r->kd, err);
    else if (!strcmp(a, "--ks")) rc = cli_parse_double(a, v, 0, 1e6, &r->ks, err);
    else if (!strcmp(a, "--shininess")) rc = cli_parse_double(a, v, 0, 1e6, &r->shininess, err);
    else if (!strcmp(a, "--albedo")) rc = cli_parse_vec(a, v, 3, 0, 1e6, r->albedo, err);
    else if (!strcmp(a, "--background")) {
        rc = cli_parse_vec(a, v, 3, 0, 1e30, r->background, err);
        r->flat_background = true;
    } else if (!strcmp(a, "--exposure")) rc = cli_parse_double(a, v, -64, 64, &r->exposure, err);
    else if (!strcmp(a, "--exr-compression")) {
        static const struct { const char *name; prt_exr_compression_t c; } lossless[] = {
            {"rle", PRT_EXR_RLE}, {"none", PRT_EXR_NONE}, {"zip", PRT_EXR_ZIP},
            {"zips", PRT_EXR_ZIPS}, {"piz", PRT_EXR_PIZ}};
        size_t m = 0;
        while (m < 5 && strcmp(v, lossless[m].name)) m++;
        if (m == 5)
            rc = prt_err_set(err, PRT_ERR_ARG, "--exr-compression: '%s' is not one of rle, none, "
                             "zip, zips, piz", v);
        else r->compression = lossless[m].c;
    } else rc = cli_parse_long(a, v, 1, PRT_SHADE_MAX_THREADS, &r->threads, err);
    if (rc && !err->msg[0]) prt_err_set(err, rc, "%s: bad value '%s'", a, v);
    else if (rc && strncmp(err->msg, a, strlen(a))) {
        char why[sizeof err->msg];
        snprintf(why, sizeof why, "%s", err->msg);
        prt_err_set(err, rc, "%s: %s", a, why);
    }
    return rc ? -1 : 1;
}

/* The vertex light of each transfer chunk as the cache reads it (into one chunk-sized
 * buffer, verified): L_v = M_v e for the chunk's vertices, so the matrices (314 MB for the
 * bunny at order 7) are never held at once. */
typedef struct light_walk {
    const float *e;       /* environment coefficients, 3 x N */
    int L;                /* degree */
    size_t N, packed, V;  /* coefficients, floats a matrix, vertices */
    float *light;         /* V x 3 x N, filled */
    uint64_t seen;        /* chunks done */
    prt_err_t *err;       /* why a chunk was refused */
} light_walk_t;

static prt_rc_t light_chunk(void *ctx, uint64_t index, const void *data, size_t length)
{
    light_walk_t *w = ctx;
    size_t v0 = (size_t)index * FARM_CHUNK_VERTICES;
    size_t n = v0 < w->V ? (w->V - v0 < FARM_CHUNK_VERTICES ? w->V - v0 : FARM_CHUNK_VERTICES) : 0;
    if (n == 0 || length != n * w->packed * sizeof(float))
        return prt_err_set(w->err, PRT_ERR_CACHE, "transfer chunk %llu has %zu bytes, expected %zu",
                           (unsigned long long)index, length, n * w->packed * sizeof(float));
    prt_rc_t rc = prt_shade_vertex_light(data, n, w->L, w->e, 1, w->light + v0 * 3 * w->N, w->err);
    if (rc == PRT_OK) w->seen++;
    return rc;
}

/* Writes the EXR (composite, layers, depth, normal) straight from the interleaved layers,
 * and the PNG of the composite. Sets lay's depth to 0 where nothing was hit (A = 0), so the
 * file holds no inf. */
static prt_rc_t write_outputs(const render_opts_t *r, prt_shade_layers_t *lay, const float *rgba,
                              prt_err_t *err)
{
    size_t P = (size_t)lay->width * lay->height;
    enum { CH = 14 };
    static const char *const names[CH] = {"R", "G", "B", "A", "diffuse.R", "diffuse.G",
                                          "diffuse.B", "specular.R", "specular.G", "specular.B",
                                          "depth.Z", "normal.X", "normal.Y", "normal.Z"};
    const float *planes[CH] = {rgba, rgba + 1, rgba + 2, rgba + 3,
                               lay->diffuse, lay->diffuse + 1, lay->diffuse + 2,
                               lay->specular, lay->specular + 1, lay->specular + 2,
                               lay->depth, lay->normal, lay->normal + 1, lay->normal + 2};
    static const size_t strides[CH] = {4, 4, 4, 4, 3, 3, 3, 3, 3, 3, 1, 3, 3, 3};
    for (size_t i = 0; i < P; i++)
        if (!(lay->coverage[i] > 0.5f)) lay->depth[i] = 0.0f;
    prt_exr_write_opts_t wo = {0};
    wo.compression = r->compression;
    prt_rc_t rc = prt_exr_write_strided(r->out_path, (int)lay->width, (int)lay->height, CH, names,
                                        planes, strides, &wo, err);
    if (rc || !r->png_path) return rc;
    uint8_t *rgb8 = malloc(P * 3);
    if (!rgb8) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the PNG");
    enum { BLOCK = 4096 };
    float rgb[3 * BLOCK];
    for (size_t i0 = 0; i0 < P; i0 += BLOCK) {
        size_t n = P - i0 < BLOCK ? P - i0 : BLOCK;
        for (size_t i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) rgb[3 * i + (size_t)c] = rgba[4 * (i0 + i) + (size_t)c];
        prt_tonemap_srgb8(rgb, n, r->exposure, rgb8 + 3 * i0);
    }
    rc = prt_png_write_rgb8(r->png_path, (int)lay->width, (int)lay->height, rgb8, err);
    free(rgb8);
    return rc;
}

int cmd_render(int argc, char **argv)
{
    render_opts_t r = {0};
    r.mapping = PRT_ENV_LATLONG;
    r.compression = PRT_EXR_RLE;
    r.width = r.height = 1024;
    r.up[1] = 1;
    r.fov = 40;
    r.kd = 1;
    r.ks = 0.5;
    r.shininess = 10;
    r.albedo[0] = r.albedo[1] = r.albedo[2] = 0.8;
    bake_opts_t o;
    bake_opts_init(&o);
    prt_err_t err = {0};
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        int k = render_option(&r, argc, argv, &i, &err);
        if (k == 0) k = bake_opts_option(&o, argc, argv, &i, &err);
        if (k == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
        if (k <= 0) {
            fprintf(stderr, "prt-coordinator render: %s\n", err.msg);
            return 2;
        }
    }
    if (!bake_opts_finish(&o, &err)) {
        if (!r.env_path) prt_err_set(&err, PRT_ERR_ARG, "--env FILE is required (try --help)");
        else if (!r.out_path) prt_err_set(&err, PRT_ERR_ARG, "--out FILE.exr is required (try --help)");
        else if (o.set.order > PRT_SHADE_MAX_DEGREE)
            prt_err_set(&err, PRT_ERR_ARG, "--order %ld: rendering supports at most %d",
                        o.set.order, PRT_SHADE_MAX_DEGREE);
    }
    if (err.rc) {
        fprintf(stderr, "prt-coordinator render: %s\n", err.msg);
        return 2;
    }
    if (r.threads == 0) {
        long cores = sysconf(_SC_NPROCESSORS_ONLN);
        r.threads = cores < 1 ? 1 : cores > PRT_SHADE_MAX_THREADS ? PRT_SHADE_MAX_THREADS : cores;
    }

    int code = 1;
    double t0 = now_s(), t;
    farm_plan_t plan = {0};
    farm_trace_t trace;
    prt_envmap_t *env = NULL;
    prt_cache_t *cache = NULL;
    prt_shade_ctx_t *ctx = NULL;
    prt_shade_layers_t lay = {0};
    float *light = NULL, *rgba = NULL, *e = NULL;
    double *coeffs = NULL;
    prt_trace_pixel_t *pixels = NULL;
    bake_report_t rep = {0};
    const int L = (int)o.set.order;
    const size_t N = (size_t)(L + 1) * (size_t)(L + 1);

    /* The environment first: a bad map fails before any baking. */
    if (prt_envmap_load(r.env_path, r.mapping, &env, &err)) goto fail;
    prt_envmap_set_rotation(env, r.rotate[0], r.rotate[1], r.rotate[2]);
    coeffs = malloc(3 * N * sizeof *coeffs);
    e = malloc(3 * N * sizeof *e);
    if (!coeffs || !e) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory");
        goto fail;
    }
    if (prt_envmap_project_auto(env, L, coeffs, &err)) goto fail;
    for (size_t k = 0; k < 3 * N; k++) e[k] = (float)coeffs[k];
    double t_env = now_s() - t0;

    t = now_s();
    if (farm_plan_make(&o.set, &plan, &err)) goto fail;
    prt_camera_t cam = {0};
    cam.width = (uint32_t)r.width;
    cam.height = (uint32_t)r.height;
    if (r.explicit_camera) {
        memcpy(cam.eye, r.eye, sizeof cam.eye);
        memcpy(cam.look_at, r.at, sizeof cam.look_at);
        memcpy(cam.up, r.up, sizeof cam.up);
        cam.fov_y_deg = r.fov;
    } else if (prt_camera_auto(plan.mesh->bounds_min, plan.mesh->bounds_max, r.fov, cam.width,
                               cam.height, NULL, NULL, &cam, &err)) {
        goto fail;
    }
    if (farm_trace_make(&plan, &o.set, &cam, &trace, &err)) goto fail;
    double t_load = now_s() - t;

    t = now_s();
    if (bake_run("render", &o, &plan, &trace, &rep, &err)) goto fail;
    double t_farm = now_s() - t;
    bool bake_reused = rep.reused_jobs == rep.jobs, trace_reused = rep.trace_reused == rep.trace_jobs;

    t = now_s();
    size_t V = plan.mesh->vertex_count, P = (size_t)cam.width * cam.height;
    pixels = malloc(P * sizeof *pixels);
    light = malloc(V * 3 * N * sizeof(float));
    rgba = malloc(P * 4 * sizeof(float));
    if (!pixels || !light || !rgba) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory for %zu vertices and %zu pixels", V, P);
        goto fail;
    }
    if (prt_cache_open(o.set.cache_path, PRT_CACHE_READONLY, &cache, &err)) goto fail;
    if (prt_cache_read_all(cache, trace.key, pixels,
                           (size_t)cam.width * FARM_TRACE_ROWS * sizeof *pixels, P * sizeof *pixels)) {
        prt_err_set(&err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
        goto fail;
    }
    double t_read = now_s() - t;

    t = now_s();
    light_walk_t walk = {e, L, N, plan.packed_floats, V, light, 0, &err};
    size_t chunk_bytes = FARM_CHUNK_VERTICES * plan.packed_floats * sizeof(float);
    float *chunk = malloc(chunk_bytes);
    if (!chunk) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory");
        goto fail;
    }
    prt_rc_t lrc = prt_cache_read_each(cache, plan.transfer_key, chunk, chunk_bytes,
                                       V * plan.packed_floats * sizeof(float), light_chunk, &walk);
    free(chunk);
    if (lrc && !err.rc) prt_err_set(&err, lrc, "reading the transfer matrices: %s", prt_cache_errmsg(cache));
    if (!lrc && walk.seen != plan.chunk_count)
        prt_err_set(&err, PRT_ERR_CACHE, "the cache lacks %llu of %llu transfer chunks",
                    (unsigned long long)(plan.chunk_count - walk.seen),
                    (unsigned long long)plan.chunk_count);
    if (err.rc) goto fail;
    prt_cache_close(&cache);
    double t_light = now_s() - t;

    t = now_s();
    if (!(ctx = prt_shade_ctx_new(L, r.shininess, &err))) goto fail;
    if (prt_shade_layers_alloc(&lay, cam.width, cam.height, &err)) goto fail;
    if (prt_shade_tile(ctx, plan.mesh, light, pixels, (int)r.threads, &lay, &err)) goto fail;
    prt_composite_t comp = {(float)r.kd, (float)r.ks,
                            {(float)r.albedo[0], (float)r.albedo[1], (float)r.albedo[2]},
                            {(float)r.background[0], (float)r.background[1], (float)r.background[2]}};
    if (prt_shade_composite(&lay, pixels, r.flat_background ? NULL : env, &comp, rgba, &err))
        goto fail;
    double t_shade = now_s() - t;

    t = now_s();
    if (write_outputs(&r, &lay, rgba, &err)) goto fail;
    double t_write = now_s() - t;

    char reused[32];
    snprintf(reused, sizeof reused, "%s", bake_reused && trace_reused ? "bake,trace"
                                          : bake_reused                 ? "bake"
                                          : trace_reused                ? "trace"
                                                                        : "none");
    printf("render: stage env seconds=%.3f (load and project to degree %d)\n", t_env, L);
    printf("render: stage load seconds=%.3f (mesh, directions, camera)\n", t_load);
    printf("render: stage bake+trace seconds=%.3f jobs=%zu reused_jobs=%zu trace_jobs=%zu "
           "reused_trace_jobs=%zu workers=%zu rays=%llu%s\n",
           t_farm, rep.jobs, rep.reused_jobs, rep.trace_jobs, rep.trace_reused, rep.workers,
           (unsigned long long)rep.rays, bake_reused && trace_reused ? " (all reused)" : "");
    printf("render: stage read seconds=%.3f (the trace from the cache)\n", t_read);
    printf("render: stage light seconds=%.3f (L_v = M_v e, %zu vertices, the transfer matrices "
           "read from the cache chunk by chunk)\n", t_light, V);
    printf("render: stage shade seconds=%.3f (%zu pixels, diffuse, specular, composite)\n",
           t_shade, P);
    printf("render: stage write seconds=%.3f (%s%s%s)\n", t_write, r.out_path,
           r.png_path ? ", " : "", r.png_path ? r.png_path : "");
    printf("render: width=%u height=%u stages_reused=%s seconds=%.3f\n", cam.width, cam.height,
           reused, now_s() - t0);
    fflush(stdout);
    code = 0;
fail:
    if (code) fprintf(stderr, "prt-coordinator render: %s\n", err.msg);
    prt_cache_close(&cache);
    prt_shade_ctx_destroy(&ctx);
    prt_shade_layers_free(&lay);
    prt_envmap_destroy(&env);
    farm_plan_clear(&plan);
    free(light);
    free(rgba);
    free(pixels);
    free(coeffs);
    free(e);
    return code;
}
