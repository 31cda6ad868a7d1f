/* envmap.h: the environment map, distant light as a function of direction on the sphere: an
 * image, a mapping that ties its pixels to directions (lat-long or probe) and an optional
 * rotation. Directions: w = (sin t cos p, sin t sin p, cos t), t from +z (z is up).
 * docs/envmap.md has the file formats, both mappings, the rotation and the SH projection.
 * A map is read-only after creation (and prt_envmap_set_rotation, part of its set-up): share
 * it between threads without locks. */
#ifndef PRT_ENVMAP_H
#define PRT_ENVMAP_H

#include "exr_io.h"
#include "prt_error.h"
#include "sampling.h"

#include <stddef.h>

/* How an image's pixels map to directions. */
typedef enum prt_env_mapping {
    PRT_ENV_LATLONG = 0, /* "latlong": equirectangular (docs/envmap.md) */
    PRT_ENV_PROBE = 1    /* "probe": angular map (light probe), square (docs/envmap.md) */
} prt_env_mapping_t;

/* Image file formats, as recognised from a file's first bytes. */
typedef enum prt_env_format {
    PRT_ENV_FORMAT_UNKNOWN = 0, /* none of the below */
    PRT_ENV_FORMAT_EXR = 1,     /* OpenEXR: bytes 76 2f 31 01 */
    PRT_ENV_FORMAT_RGBE = 2,    /* Radiance: "#?" */
    PRT_ENV_FORMAT_PFM = 3      /* PFM: "PF" or "Pf" and whitespace */
} prt_env_format_t;

typedef struct prt_envmap prt_envmap_t;

/* The largest value a loaded map may hold: projections, luminance sums and rendered radiance
 * (SH sums over a few thousand products of at most 4 pi) then stay far inside float range.
 * A Radiance pixel may reach 1.7e38, a PFM 3.4e38: beyond this they are refused. */
#define PRT_ENV_VALUE_MAX 1e30

/* The format of the file at path from its first four bytes, into *out. Returns PRT_OK
 * (*out may be PRT_ENV_FORMAT_UNKNOWN), or PRT_ERR_IO when the file cannot be opened or
 * read. */
prt_rc_t prt_envmap_sniff(const char *path, prt_env_format_t *out, prt_err_t *err);

/* Reads the image at path with the reader its content calls for (prt_exr_read,
 * prt_rgbe_read or prt_pfm_read) into out (zeroed or freed before; zeroed on failure).
 * Returns that reader's code, PRT_ERR_IO when the file cannot be opened, or
 * PRT_ERR_FORMAT ("not an OpenEXR, Radiance or PFM file") for other content, an empty file
 * included. */
prt_rc_t prt_envmap_read_image(const char *path, prt_image_t *out, prt_err_t *err);

/* Loads the map in path (EXR, .hdr or PFM, by content) with mapping, no rotation; Y or Pf is
 * grey, alpha ignored. NaN, inf or above PRT_ENV_VALUE_MAX is PRT_ERR_NUMERIC naming the pixel;
 * negatives become 0, counted (prt_envmap_clamped_count); an all-0 map loads, flagged
 * (prt_envmap_black), nothing printed. Sets *out, or NULL with the reader's code, PRT_ERR_ARG
 * (unknown mapping), PRT_ERR_UNSUPPORTED (a probe not square), PRT_ERR_NUMERIC, PRT_ERR_NOMEM. */
prt_rc_t prt_envmap_load(const char *path, prt_env_mapping_t mapping, prt_envmap_t **out,
                         prt_err_t *err);

/* Sets *out to the mapping called name ("latlong" or "probe"). Returns PRT_OK, or
 * PRT_ERR_ARG listing the valid names (*out unchanged). */
prt_rc_t prt_envmap_parse_mapping(const char *name, prt_env_mapping_t *out, prt_err_t *err);

/* The mapping's name as prt_envmap_parse_mapping accepts it, "unknown" for other values.
 * This function can't fail. */
const char *prt_envmap_mapping_name(prt_env_mapping_t mapping);

/* Makes a map of img (1, 3 or 4 channels, finite values, used as given: negative values are
 * kept, so a signed test function is a valid map) with the given mapping, no rotation. Always
 * takes ownership of img's pixels and zeroes *img, so prt_image_free(img) afterwards is
 * harmless. Returns the map, or NULL (the pixels freed) when out of memory, when img is not
 * a valid image (no pixels, size < 1, other channel counts), the mapping is unknown, or a
 * probe image is not square. */
prt_envmap_t *prt_envmap_from_image(prt_image_t *img, prt_env_mapping_t mapping);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_envmap_destroy(prt_envmap_t **self_p);

/* The radiance from direction dir (any length; zero or non-finite is +z), linear RGB, after
 * the map's rotation: bilinear between the four nearest pixel centres (lat-long wraps in
 * azimuth and clamps at the poles; a probe uses only the pixels inside its disc, weights
 * renormalised). Within 1e-9 pixel of a used centre it is that pixel's value exactly; a grey
 * map gives r = g = b. docs/envmap.md has the details. This function can't fail. */
void prt_envmap_sample(const prt_envmap_t *self, const double dir[3], float rgb[3]);

/* The value of the pixel whose cell holds direction dir (as prt_envmap_sample takes it): the
 * map as a piecewise-constant function, each pixel constant over its cell. That is the
 * function the pixel-grid projection integrates (prt_envmap_project_auto) and the one
 * envsample.h's density follows, so the reference renderer samples it. Probe pixels outside
 * the disc are never returned (the bilinear value is). This function can't fail. */
void prt_envmap_sample_nearest(const prt_envmap_t *self, const double dir[3], float rgb[3]);

/* Rec. 709 luminance 0.2126 R + 0.7152 G + 0.0722 B of prt_envmap_sample(self, dir).
 * This function can't fail. */
double prt_envmap_luminance(const prt_envmap_t *self, const double dir[3]);

/* The stored value of pixel (x, y) (0 <= x < width, 0 <= y < height): what
 * prt_envmap_sample_nearest returns for a direction in its cell. This function can't fail. */
void prt_envmap_texel(const prt_envmap_t *self, int x, int y, float rgb[3]);

/* Width and height of the map's image in pixels. These functions can't fail. */
int prt_envmap_width(const prt_envmap_t *self);
int prt_envmap_height(const prt_envmap_t *self);

/* The map's mapping. This function can't fail. */
prt_env_mapping_t prt_envmap_mapping(const prt_envmap_t *self);

/* How many negative values prt_envmap_load set to 0 (0 for a map from prt_envmap_from_image).
 * This function can't fail. */
size_t prt_envmap_clamped_count(const prt_envmap_t *self);

/* 1 when prt_envmap_load found no colour value above 0 (all 0 once negatives are set to 0:
 * the light is black), else 0 (always 0 for a map from prt_envmap_from_image). This function
 * can't fail. */
int prt_envmap_black(const prt_envmap_t *self);

/* Sets the map's rotation (degrees, finite, any range; docs/envmap.md):
 * R = Rz(yaw) Ry(pitch) Rx(roll). Replaces an earlier rotation (it does not compose); 0, 0, 0
 * is none. Multiples of 90 degrees give exact 0 and +-1 entries. Call before sharing the map
 * between threads. This function can't fail. */
void prt_envmap_set_rotation(prt_envmap_t *self, double yaw_deg, double pitch_deg,
                             double roll_deg);

/* Copies the map's rotation matrix R, row-major (world = R * map frame), into r.
 * This function can't fail. */
void prt_envmap_rotation(const prt_envmap_t *self, double r[9]);

/* Parses "yaw,pitch,roll" in degrees (one to three finite decimal numbers separated by
 * commas, blanks allowed around them; missing trailing ones are 0: "90" is a yaw of 90)
 * into ypr_deg[0..2]. Returns PRT_OK, or PRT_ERR_ARG naming the bad text (ypr_deg
 * unchanged). */
prt_rc_t prt_envmap_parse_rotation(const char *text, double ypr_deg[3], prt_err_t *err);

/* Sets dir to the unit direction (world, after the rotation) of the centre of pixel (x, y)
 * of the map (0 <= x < width, 0 <= y < height, asserted), under its mapping. Sampling at
 * that direction returns the pixel's value, for a probe when the pixel is inside the disc
 * (prt_envmap_pixel_used); a probe pixel outside the disc gives the nearest point of the
 * rim, the probe frame's -c. This function can't fail. */
void prt_envmap_pixel_dir(const prt_envmap_t *self, int x, int y, double dir[3]);

/* 1 when pixel (x, y) (in range, asserted) carries a direction: always for lat-long; for a
 * probe when its centre lies inside the disc, (X^2 + Y^2 <= 1). This function can't fail. */
int prt_envmap_pixel_used(const prt_envmap_t *self, int x, int y);

/* Lat-long mapping of a W x H image (W, H >= 1), usable without a map (e.g. to fill an
 * image from a function of direction): the unit direction at continuous image coordinates
 * (u, v), so the centre of pixel (x, y) is (x + 0.5, y + 0.5). This function can't fail. */
void prt_envmap_latlong_dir(int width, int height, double u, double v, double dir[3]);

/* The inverse: continuous image coordinates of direction dir (need not be unit length; zero
 * or non-finite is +z), u in [0, W), v in [0, H]. This function can't fail. */
void prt_envmap_latlong_coords(int width, int height, const double dir[3], double *u, double *v);


/* Probe mapping of an S x S image (S >= 1), usable without a map, no rotation: the unit
 * world direction at continuous image coordinates (u, v) in [0, S]^2, so the centre of pixel
 * (x, y) is (x + 0.5, y + 0.5). Points outside the disc are taken to the nearest point of the
 * rim (all of which is the probe frame's -c, world -x). This function can't fail. */
void prt_envmap_probe_dir(int size, double u, double v, double dir[3]);

/* The inverse: continuous image coordinates (u, v), inside the disc, of world direction dir
 * (need not be unit length; zero or non-finite is +z). The probe frame's -c (world -x),
 * which is the whole rim, gives the rim's rightmost point (S, S/2). This function can't
 * fail. */
void prt_envmap_probe_coords(int size, const double dir[3], double *u, double *v);

/* Projection methods of prt_envmap_project (project.h). */
typedef enum prt_env_project_method {
    PRT_ENV_PROJECT_QUAD = 0, /* quadrature with the pattern's weights, prt_project_quad */
    PRT_ENV_PROJECT_LSQ = 1   /* least squares, prt_project_lsq (pattern-agnostic, slower) */
} prt_env_project_method_t;

/* SH projection of the map per colour channel at degree L: samples it (prt_envmap_sample) at
 * the pattern's directions and projects R, G and B with the method. coeffs gets 3 (L+1)^2
 * doubles, channel-major (R's, then G's, then B's). Returns PRT_OK, the projection's code
 * (PRT_ERR_ARG: L outside 0 .. PRT_SH_MAX_DEGREE, an empty pattern, for LSQ fewer than (L+1)^2
 * directions), PRT_ERR_ARG (unknown method), PRT_ERR_NOMEM; coeffs is then unspecified. */
prt_rc_t prt_envmap_project(const prt_envmap_t *self, int L, const prt_samples_t *samples,
                            prt_env_project_method_t method, double *coeffs, prt_err_t *err);

/* Creates into *out (overwritten; free a previous set first) the pattern
 * prt_envmap_project_auto uses at degree L, dense enough not to alias the map: a lat-long of
 * W, H >= 2 (L+1) gets its own pixel grid (each centre, rotated, with its cell's exact solid
 * angle), any other map the Gauss-Legendre product of max(L + 1, H or S) rings and twice as
 * many azimuths (docs/envmap.md). Returns PRT_OK, PRT_ERR_ARG (L out of range),
 * PRT_ERR_NOMEM; *out is zeroed on failure. */
prt_rc_t prt_envmap_project_samples(const prt_envmap_t *self, int L, prt_samples_t *out,
                                    prt_err_t *err);

/* SH projection at degree L (coeffs as prt_envmap_project) by quadrature over the pattern of
 * prt_envmap_project_samples, using the pixel values directly on the pixel grid. A rotated
 * grid up to PRT_SH_ROTATE_MAX_DEGREE is projected unrotated and turned band by band
 * (sh_rotate.h), equal to the direct route up to rounding; docs/envmap.md has both routes and
 * their cost. Returns as prt_envmap_project. */
prt_rc_t prt_envmap_project_auto(const prt_envmap_t *self, int L, double *coeffs,
                                 prt_err_t *err);

#endif
