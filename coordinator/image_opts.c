/* image_opts.c: the options, camera, bands, composite, outputs and report lines `render`,
 * `reference` and `study` share. */
#include "image_opts.h"
#include "env_load.h"
#include "out_file.h"

#include "cli.h"
#include "farm.h"
#include "png_io.h"
#include "sh.h"

#include <errno.h>
#include <libgen.h>
#include <limits.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

void image_opts_init(image_opts_t *r)
{
    memset(r, 0, sizeof *r);
    r->mapping = PRT_ENV_LATLONG;
    r->compression = PRT_EXR_RLE;
    r->width = r->height = 1024;
    r->up[1] = 1;
    r->fov = 40;
    r->kd = 1;
    r->ks = 0.5;
    r->shininess = 10;
    r->albedo[0] = r->albedo[1] = r->albedo[2] = 0.8;
}

const char *image_opts_usage(void)
{
    return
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
        "  --exposure EV       PNG exposure in stops (default auto: the log-average\n"
        "                      luminance of the covered pixels to middle grey 0.18)\n"
        "  --threads T         shading threads of this process (default: one per core)\n"
        "  --exr-compression C rle (default), none, zip, zips or piz: all lossless; on a\n"
        "                      1024x1024 render rle writes in 0.15 s, zip in 0.9 s at half\n"
        "                      the size\n";
}

int image_opts_option(image_opts_t *r, int argc, char **argv, int *i, prt_err_t *err)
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
        rc = cli_parse_vec(a, v, 3, -PRT_COORD_MAX, PRT_COORD_MAX, r->eye, err);
        r->explicit_camera = true;
    } else if (!strcmp(a, "--at")) rc = cli_parse_vec(a, v, 3, -PRT_COORD_MAX, PRT_COORD_MAX, r->at, err);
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
    } else if (!strcmp(a, "--exposure")) {
        rc = cli_parse_double(a, v, -64, 64, &r->exposure, err);
        r->exposure_given = true;
    }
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

int image_command_parse(const char *name, int argc, char **argv, void (*usage)(FILE *),
                        image_own_fn *own, void *ctx, image_opts_t *r, bake_opts_t *o)
{
    prt_err_t err = {0};
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        int k = own ? own(ctx, argc, argv, &i, &err) : 0;
        if (k == 0) k = image_opts_option(r, argc, argv, &i, &err);
        if (k == 0) k = bake_opts_option(o, argc, argv, &i, &err);
        if (k == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
        if (k <= 0) {
            fprintf(stderr, "prt-coordinator %s: %s\n", name, err.msg);
            return 2;
        }
    }
    if (bake_opts_finish(o, &err) || image_opts_finish(r, &err)) {
        fprintf(stderr, "prt-coordinator %s: %s\n", name, err.msg);
        return 2;
    }
    return -1;
}

/* The folder of path resolved (symlinks, "." and "..") and its last name joined into out,
 * or false when the folder does not resolve. */
static bool output_resolved(const char *path, char out[PATH_MAX])
{
    char dir[PATH_MAX], base[PATH_MAX], real[PATH_MAX];
    if (snprintf(dir, sizeof dir, "%s", path) >= (int)sizeof dir) return false;
    snprintf(base, sizeof base, "%s", path);
    if (!realpath(dirname(dir), real)) return false;
    return snprintf(out, PATH_MAX, "%s/%s", real, basename(base)) < PATH_MAX;
}

/* True when a and b name one file: the same device and inode if both exist, else the same
 * resolved folder and name. This function can't fail. */
static bool output_same(const char *a, const char *b)
{
    struct stat sa, sb;
    bool ea = stat(a, &sa) == 0, eb = stat(b, &sb) == 0;
    if (ea && eb) return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
    char ra[PATH_MAX], rb[PATH_MAX];
    return !ea && !eb && output_resolved(a, ra) && output_resolved(b, rb) && !strcmp(ra, rb);
}

/* PRT_OK when the file of option opt can be written: an existing writable file that is not a
 * folder, or a new name in a writable folder. Else PRT_ERR_ARG naming opt. */
static prt_rc_t output_writable(const char *opt, const char *path, prt_err_t *err)
{
    struct stat st;
    char dir[PATH_MAX];
    if (stat(path, &st) == 0) {
        if (S_ISDIR(st.st_mode))
            return prt_err_set(err, PRT_ERR_ARG, "%s %s: is a folder", opt, path);
        if (access(path, W_OK))
            return prt_err_set(err, PRT_ERR_ARG, "%s %s: cannot be written (%s)", opt, path,
                               strerror(errno));
        return PRT_OK;
    }
    if (snprintf(dir, sizeof dir, "%s", path) >= (int)sizeof dir)
        return prt_err_set(err, PRT_ERR_ARG, "%s: the name is too long", opt);
    const char *parent = dirname(dir);
    errno = 0;
    if (stat(parent, &st) || !S_ISDIR(st.st_mode) || access(parent, W_OK | X_OK))
        return prt_err_set(err, PRT_ERR_ARG, "%s %s: cannot be written (folder %s: %s)", opt,
                           path, parent, errno ? strerror(errno) : "not a folder");
    return PRT_OK;
}

prt_rc_t image_opts_finish(image_opts_t *r, prt_err_t *err)
{
    if (!r->env_path) return prt_err_set(err, PRT_ERR_ARG, "--env FILE is required (try --help)");
    if (!r->out_path) return prt_err_set(err, PRT_ERR_ARG, "--out FILE.exr is required (try --help)");
    if (strcmp(r->out_path, IMAGE_NO_OUTPUT)) {
        if (output_writable("--out", r->out_path, err)) return err->rc;
        if (r->png_path && output_writable("--png", r->png_path, err)) return err->rc;
        if (r->png_path && output_same(r->out_path, r->png_path))
            return prt_err_set(err, PRT_ERR_ARG, "--out %s and --png %s are the same file",
                               r->out_path, r->png_path);
    }
    if (r->threads == 0) {
        long cores = sysconf(_SC_NPROCESSORS_ONLN);
        r->threads = cores < 1 ? 1 : cores > PRT_SHADE_MAX_THREADS ? PRT_SHADE_MAX_THREADS : cores;
    }
    return PRT_OK;
}

prt_rc_t image_opts_camera(const image_opts_t *r, const prt_mesh_t *mesh, prt_camera_t *cam,
                           prt_err_t *err)
{
    memset(cam, 0, sizeof *cam);
    cam->width = (uint32_t)r->width;
    cam->height = (uint32_t)r->height;
    if (!r->explicit_camera)
        return prt_camera_auto(mesh->bounds_min, mesh->bounds_max, r->fov, cam->width,
                               cam->height, NULL, NULL, cam, err);
    memcpy(cam->eye, r->eye, sizeof cam->eye);
    memcpy(cam->look_at, r->at, sizeof cam->look_at);
    memcpy(cam->up, r->up, sizeof cam->up);
    cam->fov_y_deg = r->fov;
    return PRT_OK;
}

/* The tone-mapped PNG of the P pixels of rgba (width x height) at exposure ev, as path.
 * PRT_OK or the writer's code. */
static prt_rc_t image_write_png(const char *path, const float *rgba, size_t P, double ev,
                                uint32_t width, uint32_t height, prt_err_t *err)
{
    uint8_t *rgb8 = malloc(P * 3);
    if (!rgb8) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the PNG");
    enum { BLOCK = 4096 };
    float rgb[3 * BLOCK];
    for (size_t i0 = 0; i0 < P; i0 += BLOCK) {
        size_t n = P - i0 < BLOCK ? P - i0 : BLOCK;
        for (size_t i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) rgb[3 * i + (size_t)c] = rgba[4 * (i0 + i) + (size_t)c];
        prt_tonemap_srgb8(rgb, n, ev, rgb8 + 3 * i0);
    }
    prt_rc_t rc = prt_png_write_rgb8(path, (int)width, (int)height, rgb8, err);
    free(rgb8);
    return rc;
}

prt_rc_t image_write_outputs(const image_opts_t *r, prt_shade_layers_t *lay, const float *rgba,
                             double *png_ev, prt_err_t *err)
{
    size_t P = (size_t)lay->width * lay->height;
    double ev = r->exposure_given ? r->exposure : prt_tonemap_auto_ev(rgba, 4, lay->coverage, P);
    if (png_ev) *png_ev = ev;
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
    out_file_t exr, png; /* each written whole beside its name, then moved into place */
    prt_rc_t rc = out_file_begin(&exr, r->out_path, err);
    if (rc) return rc;
    if (r->png_path && (rc = out_file_begin(&png, r->png_path, err)))
        return out_file_end(&exr, rc, err);
    rc = prt_exr_write_strided(exr.temp, (int)lay->width, (int)lay->height, CH, names, planes,
                               strides, &wo, err);
    if (!rc && r->png_path)
        rc = image_write_png(png.temp, rgba, P, ev, lay->width, lay->height, err);
    rc = out_file_end(&exr, rc, err);
    return r->png_path ? out_file_end(&png, rc, err) : rc;
}

prt_rc_t image_read_bands(prt_cache_t *cache, const uint8_t key[PRT_CACHE_KEY_SIZE],
                          const prt_camera_t *cam, size_t pixel_bytes, void *out, prt_err_t *err)
{
    size_t P = (size_t)cam->width * cam->height, band = (size_t)cam->width * FARM_TRACE_ROWS;
    if (prt_cache_read_all(cache, key, out, band * pixel_bytes, P * pixel_bytes))
        return prt_err_set(err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
    return PRT_OK;
}

prt_rc_t image_composite(const image_opts_t *r, const prt_shade_layers_t *lay,
                         const prt_trace_pixel_t *pixels, const prt_envmap_t *env, float *rgba,
                         prt_err_t *err)
{
    prt_composite_t comp = {(float)r->kd, (float)r->ks,
                            {(float)r->albedo[0], (float)r->albedo[1], (float)r->albedo[2]},
                            {(float)r->background[0], (float)r->background[1],
                             (float)r->background[2]}};
    return prt_shade_composite(lay, pixels, r->flat_background ? NULL : env, &comp, rgba, err);
}

void image_print_stage(const char *name, const char *stage, double seconds, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    printf("%s: stage %s seconds=%.3f", name, stage, seconds);
    vprintf(fmt, ap);
    va_end(ap);
}

void image_print_png(const image_opts_t *r, double ev)
{
    if (r->png_path)
        printf(", %s at exposure %+.2f EV%s", r->png_path, ev, r->exposure_given ? "" : " (auto)");
    printf(")\n");
}

void image_print_last(const char *name, const prt_camera_t *cam, const char *extra,
                      const char *a, bool a_reused, const char *b, bool b_reused, double seconds)
{
    char reused[64];
    if (a_reused && b_reused) snprintf(reused, sizeof reused, "%s,%s", a, b);
    else snprintf(reused, sizeof reused, "%s", a_reused ? a : b_reused ? b : "none");
    printf("%s: width=%u height=%u%s stages_reused=%s seconds=%.3f\n", name, cam->width,
           cam->height, extra, reused, seconds);
    fflush(stdout);
}

/* The map as the wire carries it: RGB floats, negatives 0 (as prt_envmap_load does), the
 * mapping and the rotation. Fills *msg (pixels malloc'd) and *env (a map of the same pixels,
 * turned, for the composite's misses). */
prt_rc_t image_load_env(const image_opts_t *r, prt_msg_envmap_t *msg, prt_envmap_t **env,
                        prt_err_t *err)
{
    prt_image_t img = {0};
    prt_rc_t rc = prt_envmap_read_image(r->env_path, &img, err);
    if (rc) return rc;
    size_t P = (size_t)img.width * (size_t)img.height;
    float *rgb = malloc(P * 3 * sizeof *rgb), *copy = malloc(P * 3 * sizeof *copy);
    if (!rgb || !copy) {
        free(rgb);
        free(copy);
        prt_image_free(&img);
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", r->env_path);
    }
    size_t clamped = 0, lit = 0;
    for (size_t i = 0; i < P; i++)
        for (int c = 0; c < 3; c++) {
            float v = img.pixels[i * (size_t)img.channels + (img.channels >= 3 ? (size_t)c : 0)];
            rgb[3 * i + (size_t)c] = v > 0 ? v : 0.0f;
            clamped += v < 0 && (img.channels >= 3 || c == 0), lit += v > 0;
        }
    if (!lit) env_warn_black(r->env_path, clamped);
    memcpy(copy, rgb, P * 3 * sizeof *copy);
    *msg = (prt_msg_envmap_t){0};
    msg->width = (uint32_t)img.width;
    msg->height = (uint32_t)img.height;
    msg->mapping = (uint16_t)r->mapping;
    memcpy(msg->ypr_deg, r->rotate, sizeof msg->ypr_deg);
    msg->pixels = rgb;
    prt_image_t mine = {img.width, img.height, 3, copy};
    prt_image_free(&img);
    *env = prt_envmap_from_image(&mine, r->mapping);
    if (!*env) {
        free(rgb);
        msg->pixels = NULL;
        return prt_err_set(err, PRT_ERR_ARG, "%s: not usable as a %s map", r->env_path,
                           prt_envmap_mapping_name(r->mapping));
    }
    prt_envmap_set_rotation(*env, r->rotate[0], r->rotate[1], r->rotate[2]);
    return PRT_OK;
}

prt_rc_t image_geometry_layers(const prt_mesh_t *mesh, const prt_trace_pixel_t *pixels,
                               const prt_camera_t *cam, int threads, prt_shade_layers_t *lay,
                               prt_err_t *err)
{
    float *dark = calloc(mesh->vertex_count * 3, sizeof *dark); /* degree 0: 1 coefficient */
    prt_shade_ctx_t *ctx = prt_shade_ctx_new(0, 0, err);
    prt_rc_t rc = !dark ? prt_err_set(err, PRT_ERR_NOMEM, "out of memory") : !ctx ? err->rc : PRT_OK;
    if (!rc) rc = prt_shade_layers_alloc(lay, cam->width, cam->height, err);
    if (!rc) rc = prt_shade_tile(ctx, mesh, dark, pixels, threads, lay, err);
    prt_shade_ctx_destroy(&ctx);
    free(dark);
    return rc;
}
