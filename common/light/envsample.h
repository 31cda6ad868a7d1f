/* envsample.h: importance sampling of an environment map by luminance, for the reference
 * renderer (METHOD.md section 7, "Reference image"). The map's pixels (those in use, under its
 * mapping and rotation) are drawn with probability proportional to their luminance times their
 * solid angle, then a direction uniformly within the drawn pixel's cell; prt_envsample_pdf is
 * the density of that process with respect to solid angle, so the estimator
 * f(w) / pdf(w) is unbiased for integral f(w) dw wherever the map is non-zero. A pixel of zero
 * luminance is never drawn; a map that is black everywhere falls back to uniform directions
 * on the sphere (pdf 1 / (4 pi)). Read-only after creation: share it between threads.
 *
 * How (envsample.c): a pixel is drawn in O(1) from an alias table (Walker, Vose's
 * construction) by u1, the fraction of u1 left over giving the position across the cell and
 * u2 the position down it. Lat-long: uniform in (azimuth, cos t) over the cell, so the density
 * is the pixel's probability over the cell's solid angle (2 pi / W)(cos(pi y/H) -
 * cos(pi (y+1)/H)), constant over the cell. Probe: uniform over the part of the cell's image
 * square inside the disc (points outside are redrawn from a hash of (u1, u2)); the density
 * is the pixel's probability over that area (computed once per rim pixel by a 1024-column
 * rule) times the exact Jacobian of the angular map at the drawn point,
 * dA / dOmega = (S/2)^2 theta / (pi^2 sin theta), theta the angle from the probe's centre
 * direction; the rim itself (the probe frame's -c) has pdf 0. Pixel weights use the stored
 * pixels, while prt_envmap_sample interpolates bilinearly: near a pixel of zero luminance the
 * map may be non-zero where the pdf is 0, so combine with a strategy that covers the whole
 * integrand (as reference.h does with its lobes). Densities are kept as floats (a relative
 * 6e-8 off the exact value; draw and pdf return the same number). Tables: 20 bytes a pixel
 * (about 10 MB for a 1024 x 512 map, built in about 0.1 s). */
#ifndef PRT_ENVSAMPLE_H
#define PRT_ENVSAMPLE_H

#include "envmap.h"
#include "prt_error.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct prt_envsample prt_envsample_t;

/* Builds the sampling tables of env (which must outlive the sampler). NULL with err set on
 * PRT_ERR_NOMEM or PRT_ERR_ARG (NULL env). */
prt_envsample_t *prt_envsample_new(const prt_envmap_t *env, prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_envsample_destroy(prt_envsample_t **self_p);

/* The map the sampler was built from (prt_reference_tile checks that env and sampler belong
 * together). This function can't fail. */
const prt_envmap_t *prt_envsample_envmap(const prt_envsample_t *self);

/* Draws a direction from two uniform numbers u1, u2 in [0, 1) (others, NaN included, are
 * clamped into it): dir (unit, world frame, the
 * map's rotation applied) and *pdf its density with respect to solid angle (> 0).
 * Deterministic: the same (u1, u2) give the same bits. This function can't fail. */
void prt_envsample_draw(const prt_envsample_t *self, double u1, double u2, double dir[3],
                        double *pdf);

/* The density with respect to solid angle with which prt_envsample_draw returns direction
 * dir (need not be unit length; zero or non-finite is +z); 0 where it never draws.
 * This function can't fail. */
double prt_envsample_pdf(const prt_envsample_t *self, const double dir[3]);

#ifdef __cplusplus
}
#endif

#endif
