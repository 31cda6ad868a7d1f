/* envmap.h: the environment map, distant light as a function of direction on the sphere.
 *
 * A map is an image plus a mapping that ties its pixels to directions, and an optional
 * rotation. Directions follow the project's convention (METHOD.md section 1):
 * w = (sin t cos p, sin t sin p, cos t), polar angle t in [0, pi] from +z (z is up),
 * azimuth p in [0, 2 pi) from +x towards +y. docs/envmap.md has the whole story.
 *
 * Files (prt_envmap_load, prt_envmap_read_image) are recognised by their first bytes, not
 * their names: OpenEXR (exr_io.h), Radiance RGBE .hdr (rgbe_io.h), PFM (pfm_io.h).
 *
 * Lat-long (equirectangular) mapping, for a W x H image, the convention of Blender (whose
 * world maps are the project's real data) and of most renderers: the panorama as seen from
 * inside, z up:
 * - the middle of the image (u = W / 2) is +x; to the right the azimuth falls (turning
 *   right turns clockwise seen from above): u = W / 4 is +y, u = 3 W / 4 is -y, and the left
 *   and right edges are -x, where the columns wrap around. Pixel column x covers
 *   p in (pi - 2 pi (x+1) / W, pi - 2 pi x / W], its centre at p = pi - 2 pi (x + 0.5) / W;
 * - row y covers t in [pi y / H, pi (y+1) / H), its centre at t = pi (y + 0.5) / H;
 *   row 0 is at the top, next to +z, row H-1 next to -z.
 * In continuous image coordinates (u, v), u in [0, W], v in [0, H], pixel (x, y) covers
 * [x, x+1) x [y, y+1) and p = pi - 2 pi u / W, t = pi v / H.
 *
 * Probe (angular map, Debevec's light-probe format) mapping, for a square S x S image:
 * - the probe frame is that of the camera that photographed the mirror ball: a right,
 *   b up, c towards the camera (the camera looks along -c). The image shows the disc
 *   inscribed in the square; with normalised image coordinates (X, Y) in [-1, 1]^2,
 *   X = 2 u / S - 1 to the right, Y = 1 - 2 v / S upwards, a probe-frame direction
 *   D = (Da, Db, Dc) is at (X, Y) = (Da r, Db r), r = acos(Dc) / (pi sqrt(Da^2 + Db^2)):
 *   the centre shows +c, the radius is proportional to the angle from +c, the rim is -c
 *   (Debevec's formula). Pixels whose centres lie outside the disc are not used.
 * - probe frame to world (z up): world = (Dc, -Da, Db), i.e. +c (the centre) is world +x,
 *   up in the image (+b) is world +z, right (+a) is world -y. It is chosen so that a probe
 *   and a lat-long panorama of the same place, converted one into the other the usual way
 *   (the probe's centre in the middle of the panorama, up at the top, the two images the
 *   same way round there), give the same world directions: the probe's centre is the
 *   lat-long's middle (world +x), and moving right in either image near it moves towards
 *   world -y.
 *
 * Rotation (prt_envmap_set_rotation): yaw, pitch, roll in degrees give
 * R = Rz(yaw) Ry(pitch) Rx(roll), each a right-handed (counter-clockwise seen from the
 * axis' tip) rotation about the world axis: yaw about +z (up; +x turns towards +y), pitch
 * about +y (+z towards +x), roll about +x (+y towards +z). The map is turned by R: what the
 * unrotated map shows in direction d appears in direction R d, so
 * sample(dir) = unrotated_sample(R^T dir).
 *
 * A map is read-only after creation (and after prt_envmap_set_rotation, which belongs to
 * its set-up): share it between threads without locks. */
#ifndef PRT_ENVMAP_H
#define PRT_ENVMAP_H

#include "exr_io.h"
#include "prt_error.h"
#include "sampling.h"

#include <stddef.h>

/* How an image's pixels map to directions. */
typedef enum prt_env_mapping {
    PRT_ENV_LATLONG = 0, /* "latlong": equirectangular, as described above */
    PRT_ENV_PROBE = 1    /* "probe": angular map (light probe), square, as described above */
} prt_env_mapping_t;

/* Image file formats, as recognised from a file's first bytes. */
typedef enum prt_env_format {
    PRT_ENV_FORMAT_UNKNOWN = 0, /* none of the below */
    PRT_ENV_FORMAT_EXR = 1,     /* OpenEXR: bytes 76 2f 31 01 */
    PRT_ENV_FORMAT_RGBE = 2,    /* Radiance: "#?" */
    PRT_ENV_FORMAT_PFM = 3      /* PFM: "PF" or "Pf" and whitespace */
} prt_env_format_t;

typedef struct prt_envmap prt_envmap_t;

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

/* Loads an environment map from an EXR, Radiance .hdr or PFM file, recognised by content
 * (prt_envmap_read_image), with the given mapping and no rotation. A luminance-only (Y, Pf)
 * map is grey; an alpha channel is ignored. Values are checked: a NaN or infinite one is
 * PRT_ERR_NUMERIC naming the pixel ("pixel (x, y) channel R is NaN"); a negative one is
 * set to 0 (radiance is never negative; lossy EXR compression such as DWAB leaves small
 * negative ringing, e.g. 1818 values down to -0.0032 in data/courtyard.exr) and counted,
 * see prt_envmap_clamped_count. A probe map must be square (else PRT_ERR_UNSUPPORTED).
 * On success sets *out to a new map; on failure *out is NULL and the code is the reader's,
 * or PRT_ERR_ARG for an unknown mapping, or PRT_ERR_NUMERIC, PRT_ERR_UNSUPPORTED as above,
 * or PRT_ERR_NOMEM. */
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

/* The radiance arriving from direction dir (need not be unit length; the zero vector or a
 * non-finite one is taken as +z) as linear RGB, by bilinear interpolation between the four
 * nearest pixel centres, after the map's rotation (dir is turned by R^T). Lat-long: wraps
 * in azimuth across the seam at p = 0, clamps in t beyond the first and last rows' centres
 * (at the poles). Probe: of the four pixels only those whose centres lie inside the disc
 * count, their weights renormalised (near the rim); clamped at the image's edges. A
 * direction within 1e-9 pixel of a (used) pixel centre returns that pixel's stored value
 * exactly. Grey maps give r = g = b. This function can't fail. */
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

/* Width and height of the map's image in pixels. These functions can't fail. */
int prt_envmap_width(const prt_envmap_t *self);
int prt_envmap_height(const prt_envmap_t *self);

/* The map's mapping. This function can't fail. */
prt_env_mapping_t prt_envmap_mapping(const prt_envmap_t *self);

/* How many negative values prt_envmap_load set to 0 (0 for a map from prt_envmap_from_image).
 * This function can't fail. */
size_t prt_envmap_clamped_count(const prt_envmap_t *self);

/* Sets the map's rotation (degrees, finite, any range; see the top of this file):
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
 * rim (all of which is the probe frame's -c, world +x). This function can't fail. */
void prt_envmap_probe_dir(int size, double u, double v, double dir[3]);

/* The inverse: continuous image coordinates (u, v), inside the disc, of world direction dir
 * (need not be unit length; zero or non-finite is +z). The probe frame's -c (world +x),
 * which is the whole rim, gives the rim's rightmost point (S, S/2). This function can't
 * fail. */
void prt_envmap_probe_coords(int size, const double dir[3], double *u, double *v);

/* Projection methods of prt_envmap_project (project.h). */
typedef enum prt_env_project_method {
    PRT_ENV_PROJECT_QUAD = 0, /* quadrature with the pattern's weights, prt_project_quad */
    PRT_ENV_PROJECT_LSQ = 1   /* least squares, prt_project_lsq (pattern-agnostic, slower) */
} prt_env_project_method_t;

/* SH projection of the map, per colour channel, at degree L: samples the map (bilinear,
 * rotation applied, prt_envmap_sample) at the pattern's directions and projects R, G and B
 * with the method. coeffs gets 3 * (L+1)^2 doubles, channel-major: R's (L+1)^2 coefficients,
 * then G's, then B's (a grey map's three are equal). Memory: 3 doubles a direction.
 * Returns PRT_OK, or the projection's code (PRT_ERR_ARG for L outside 0 .. PRT_SH_MAX_DEGREE,
 * an empty pattern, or for LSQ fewer directions than (L+1)^2 ...), PRT_ERR_ARG for an
 * unknown method, PRT_ERR_NOMEM. On failure coeffs is unspecified. */
prt_rc_t prt_envmap_project(const prt_envmap_t *self, int L, const prt_samples_t *samples,
                            prt_env_project_method_t method, double *coeffs, prt_err_t *err);

/* Creates into *out (overwritten; free a previous set first) the pattern that
 * prt_envmap_project_auto uses at degree L, dense enough that the map is not aliased:
 * - lat-long with W, H >= 2 (L+1): the map's own pixel grid, one direction a pixel centre
 *   (turned by the rotation) with the exact solid angle of its cell,
 *   (2 pi / W)(cos(pi y / H) - cos(pi (y+1) / H)); every pixel counts once, nothing is
 *   interpolated;
 * - otherwise (a probe, or a lat-long too small for L): the Gauss-Legendre product rule
 *   (prt_samples_gauss_product) with n = max(L + 1, R) rings and 2n azimuths, R = H for a
 *   lat-long and S for a probe (two rings a pixel along the probe's radius), sampled
 *   bilinearly; it is exact for the SH part up to degree L.
 * Returns PRT_OK, PRT_ERR_ARG for L out of range, PRT_ERR_NOMEM; *out zeroed on failure. */
prt_rc_t prt_envmap_project_samples(const prt_envmap_t *self, int L, prt_samples_t *out,
                                    prt_err_t *err);

/* SH projection at degree L (coeffs as prt_envmap_project) by quadrature over the pattern of
 * prt_envmap_project_samples; on the pixel grid the pixel values are used directly. With a
 * rotation on the pixel grid (L <= PRT_SH_ROTATE_MAX_DEGREE) the unrotated grid, whose rows
 * are rings of equal cos t, is projected and the coefficients turned band by band,
 * e'_lm = sum_m' D^l_{m m'}(R) e_lm' (sh_rotate.h): the same quadrature over the turned
 * pixel centres summed in another order, equal to projecting the turned grid up to
 * rounding (~1e-14 of the norm). A 1024 x 512 map takes 0.04-0.07 s to degree 7 and
 * 0.08-0.17 s to degree 30 in a Release build, rotated or not (D adds 0.03 ms at degree 7,
 * 8-11 ms at degree 30, 0.3 s at 64), see docs/envmap.md. Above
 * PRT_SH_ROTATE_MAX_DEGREE (128) the turned grid is projected directly (far slower: no
 * rings). Returns as prt_envmap_project. */
prt_rc_t prt_envmap_project_auto(const prt_envmap_t *self, int L, double *coeffs,
                                 prt_err_t *err);

#endif
