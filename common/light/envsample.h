/* envsample.h: importance sampling of an environment map by luminance, for the reference
 * renderer (reference.h): a pixel in use (under the map's mapping and rotation) is drawn with
 * probability proportional to its luminance times its solid angle, then a direction uniformly
 * within its cell; a map black everywhere gives uniform directions on the sphere. Read-only
 * after creation: share it between threads. docs/envmap.md has the tables and densities. */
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

/* As prt_envsample_draw with the same pixel probabilities and densities, by inversion: u1
 * picks the row (its cumulative probabilities), u2 the pixel within it, their fractions the
 * point in the cell, so points stratified in the square stay stratified in directions. */
void prt_envsample_draw_inverse(const prt_envsample_t *self, double u1, double u2,
                                double dir[3], double *pdf);

/* The density with respect to solid angle with which prt_envsample_draw returns direction
 * dir (need not be unit length; zero or non-finite is +z); 0 where it never draws,
 * which includes places where prt_envmap_sample is not 0: combine with a strategy that covers
 * the whole integrand. This function can't fail. */
double prt_envsample_pdf(const prt_envsample_t *self, const double dir[3]);

/* prt_envsample_pdf(self, dir), returned, and prt_envmap_sample_nearest(map, dir, rgb) in one
 * look-up: a lat-long map's pixels are kept beside their densities, so a direction costs one
 * cache line instead of two. This function can't fail. */
double prt_envsample_lookup(const prt_envsample_t *self, const double dir[3], float rgb[3]);

/* The same look-up in two steps, so that a caller can start the memory reads of many
 * directions before it uses any: prt_envsample_locate returns dir's cell and asks the
 * processor for its record; prt_envsample_lookup_at(self, cell, dir, rgb) then returns what
 * prt_envsample_lookup(self, dir, rgb) does. These functions can't fail. */
size_t prt_envsample_locate(const prt_envsample_t *self, const double dir[3]);
double prt_envsample_lookup_at(const prt_envsample_t *self, size_t cell, const double dir[3],
                               float rgb[3]);

#ifdef __cplusplus
}
#endif

#endif
