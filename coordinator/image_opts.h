/* image_opts.h: what `render`, `reference` and `study` share: the options of an image
 * (environment, camera, material, outputs), the camera they give, the bands they read, the
 * composite and the layered EXR and PNG they write, and their report lines.
 * docs/render.md describes the layers. */
#ifndef PRT_IMAGE_OPTS_H
#define PRT_IMAGE_OPTS_H

#include "cache.h"
#include "camera.h"
#include "envmap.h"
#include "exr_io.h"
#include "mesh.h"
#include "proto.h"
#include "prt_error.h"
#include "runtime.h"
#include "shade.h"
#include "transfer.h"

#include <stdbool.h>
#include <stdio.h>

/* The command line of an image beyond the farm's options. */
typedef struct image_opts {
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
    bool exposure_given;         /* else the PNG's exposure is prt_tonemap_auto_ev's */
    long threads;                /* --threads: shading threads in this process */
    prt_exr_compression_t compression; /* --exr-compression */
} image_opts_t;

/* Fills *r with the defaults (1024 x 1024, auto camera, fov 40, kd 1, ks 0.5, shininess 10,
 * albedo 0.8, RLE). This function can't fail. */
void image_opts_init(image_opts_t *r);

/* If argv[*i] is one of the image options, consumes it and its value and returns 1; 0 if it
 * is not one; -1 with err set ("--fov: ...") for a bad or missing value. */
int image_opts_option(image_opts_t *r, int argc, char **argv, int *i, prt_err_t *err);

/* The usage lines of the image options. This function can't fail. */
const char *image_opts_usage(void);

/* The --out of a command that writes no image (study): not checked as a file. */
#define IMAGE_NO_OUTPUT "(none)"

/* Checks the options together (--env and --out given; --out and --png writable and not one
 * file) and resolves --threads 0. PRT_OK or PRT_ERR_ARG with err set. */
prt_rc_t image_opts_finish(image_opts_t *r, prt_err_t *err);

/* A command's own options: 1 when argv[*i] was one (consumed, *i advanced), 0 when not, -1
 * with err set for a bad value. */
typedef int (image_own_fn)(void *ctx, int argc, char **argv, int *i, prt_err_t *err);

/* The command line of an image command (render, reference, study): --help prints usage to
 * stdout; then each argument goes to own (may be NULL), the image options and the farm's;
 * then both are checked together. Errors print "prt-coordinator NAME: ..." on stderr.
 * Returns -1 to go on, else the exit code (0 after --help, 2 for a bad command line). */
int image_command_parse(const char *name, int argc, char **argv, void (*usage)(FILE *),
                        image_own_fn *own, void *ctx, image_opts_t *r, bake_opts_t *o);

/* The camera of the options for mesh: --eye/--at/--up/--fov, or --camera auto framing the
 * mesh's bounding sphere. PRT_OK or PRT_ERR_ARG. */
prt_rc_t image_opts_camera(const image_opts_t *r, const prt_mesh_t *mesh, prt_camera_t *cam,
                           prt_err_t *err);

/* Writes the EXR (composite, layers, depth, normal) straight from the interleaved layers, and
 * the PNG of the composite when asked, at --exposure or the automatic one (set in *png_ev when
 * not NULL). Sets lay's depth to 0 where nothing was hit (A = 0), so the file holds no inf. On
 * failure removes the files this call created. */
prt_rc_t image_write_outputs(const image_opts_t *r, prt_shade_layers_t *lay, const float *rgba,
                             double *png_ev, prt_err_t *err);

/* Allocates *lay for cam's image and fills its coverage, depth and normal from the trace
 * pixels exactly as render's shading does (the shade kernel at degree 0 under no light), with
 * diffuse and specular 0: the geometry layers of an image whose lighting comes from
 * elsewhere (the reference). PRT_OK, or PRT_ERR_NOMEM / PRT_ERR_ARG with err set. */
prt_rc_t image_geometry_layers(const prt_mesh_t *mesh, const prt_trace_pixel_t *pixels,
                               const prt_camera_t *cam, int threads, prt_shade_layers_t *lay,
                               prt_err_t *err);

/* Reads the artifact of key, stored a band of FARM_TRACE_ROWS rows of cam's image a chunk
 * at pixel_bytes a pixel (the trace, the reference), whole into out. PRT_OK, or
 * PRT_ERR_CACHE with the cache's message in err. */
prt_rc_t image_read_bands(prt_cache_t *cache, const uint8_t key[PRT_CACHE_KEY_SIZE],
                          const prt_camera_t *cam, size_t pixel_bytes, void *out, prt_err_t *err);

/* Composites lay into rgba (prt_shade_composite) with the material of r, and where the rays
 * miss, --background or else env. PRT_OK or the compositor's code with err set. */
prt_rc_t image_composite(const image_opts_t *r, const prt_shade_layers_t *lay,
                         const prt_trace_pixel_t *pixels, const prt_envmap_t *env, float *rgba,
                         prt_err_t *err);

/* Prints a stage line of command name: "NAME: stage STAGE seconds=S", then fmt's text, which
 * ends the line. This function can't fail. */
void image_print_stage(const char *name, const char *stage, double seconds, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* Ends a write stage line: ", PNG at exposure +E EV (auto)" when a PNG was written, then ")". */
void image_print_png(const image_opts_t *r, double ev);

/* Prints the last line of an image command, "NAME: width=W height=H[EXTRA] stages_reused=LIST
 * seconds=S", LIST "A,B", "A", "B" or "none" as the cache served stages a and b, a alone, b
 * alone or neither; flushes stdout. This function can't fail. */
void image_print_last(const char *name, const prt_camera_t *cam, const char *extra,
                      const char *a, bool a_reused, const char *b, bool b_reused, double seconds);

/* The map of --env as the wire carries it: *msg gets RGB floats (malloc'd; negatives 0, as
 * prt_envmap_load does), the mapping and the rotation; *env a map of the same pixels, turned.
 * PRT_OK or the reader's code with err set. */
prt_rc_t image_load_env(const image_opts_t *r, prt_msg_envmap_t *msg, prt_envmap_t **env,
                        prt_err_t *err);

#endif
