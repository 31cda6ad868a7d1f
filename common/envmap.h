/* envmap.h: the environment map, distant light as a function of direction on the sphere.
 *
 * A map is an image plus a mapping that ties its pixels to directions. Directions follow
 * the project's convention (METHOD.md section 1): w = (sin t cos p, sin t sin p, cos t),
 * polar angle t in [0, pi] from +z (z is up), azimuth p in [0, 2 pi) from +x towards +y.
 *
 * Lat-long (equirectangular) mapping, for a W x H image:
 * - pixel column x covers p in [2 pi x / W, 2 pi (x+1) / W), its centre at
 *   p = 2 pi (x + 0.5) / W; column 0 starts at p = 0 (+x), columns wrap around;
 * - row y covers t in [pi y / H, pi (y+1) / H), its centre at t = pi (y + 0.5) / H;
 *   row 0 is at the top, next to +z, row H-1 next to -z.
 * In continuous image coordinates (u, v), u in [0, W], v in [0, H], pixel (x, y) covers
 * [x, x+1) x [y, y+1) and p = 2 pi u / W, t = pi v / H.
 *
 * A map is read-only after creation: share it between threads without locks. */
#ifndef PRT_ENVMAP_H
#define PRT_ENVMAP_H

#include "exr_io.h"
#include "prt_error.h"

/* How an image's pixels map to directions. */
typedef enum prt_env_mapping {
    PRT_ENV_LATLONG = 0 /* equirectangular, as described above */
} prt_env_mapping_t;

typedef struct prt_envmap prt_envmap_t;

/* Loads an environment map from an EXR file (through prt_exr_read, so every layout and
 * compression it reads) with the given mapping. A luminance-only (Y) map is grey; an alpha
 * channel is ignored. On success sets *out to a new map; on failure *out is NULL and the
 * code is prt_exr_read's, or PRT_ERR_ARG for an unknown mapping, or PRT_ERR_NOMEM. */
prt_rc_t prt_envmap_load(const char *path, prt_env_mapping_t mapping, prt_envmap_t **out,
                         prt_err_t *err);

/* Makes a map of img (1, 3 or 4 channels, finite values) with the given mapping. Always
 * takes ownership of img's pixels and zeroes *img, so prt_image_free(img) afterwards is
 * harmless. Returns the map, or NULL (the pixels freed) when out of memory, when img is not
 * a valid image (no pixels, size < 1, other channel counts) or the mapping is unknown. */
prt_envmap_t *prt_envmap_from_image(prt_image_t *img, prt_env_mapping_t mapping);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_envmap_destroy(prt_envmap_t **self_p);

/* The radiance arriving from direction dir (need not be unit length; the zero vector or a
 * non-finite one is taken as +z) as linear RGB, by bilinear interpolation between the four
 * nearest pixel centres: wraps in azimuth across the seam at p = 0, clamps in t beyond the
 * first and last rows' centres (at the poles). A direction within 1e-9 pixel of a pixel
 * centre returns that pixel's stored value exactly. Grey maps give r = g = b.
 * This function can't fail. */
void prt_envmap_sample(const prt_envmap_t *self, const double dir[3], float rgb[3]);

/* Rec. 709 luminance 0.2126 R + 0.7152 G + 0.0722 B of prt_envmap_sample(self, dir).
 * This function can't fail. */
double prt_envmap_luminance(const prt_envmap_t *self, const double dir[3]);

/* Width and height of the map's image in pixels. These functions can't fail. */
int prt_envmap_width(const prt_envmap_t *self);
int prt_envmap_height(const prt_envmap_t *self);

/* The map's mapping. This function can't fail. */
prt_env_mapping_t prt_envmap_mapping(const prt_envmap_t *self);

/* Sets dir to the unit direction of the centre of pixel (x, y) of the map (0 <= x < width,
 * 0 <= y < height, asserted), under its mapping. Sampling at that direction returns the
 * pixel's value. This function can't fail. */
void prt_envmap_pixel_dir(const prt_envmap_t *self, int x, int y, double dir[3]);

/* Lat-long mapping of a W x H image (W, H >= 1), usable without a map (e.g. to fill an
 * image from a function of direction): the unit direction at continuous image coordinates
 * (u, v), so the centre of pixel (x, y) is (x + 0.5, y + 0.5). This function can't fail. */
void prt_envmap_latlong_dir(int width, int height, double u, double v, double dir[3]);

/* The inverse: continuous image coordinates of direction dir (need not be unit length; zero
 * or non-finite is +z), u in [0, W), v in [0, H]. This function can't fail. */
void prt_envmap_latlong_coords(int width, int height, const double dir[3], double *u, double *v);

#endif
