/* reference.h: the reference renderer (METHOD.md section 7, "Reference image"), the ground
 * truth SH images are measured against: shade.h's two layers without spherical harmonics, the
 * map times the true visibility times the lobe, by Monte Carlo with multiple importance
 * sampling. A kernel: trace pixels in, the caller's buffer out; a pixel's bits depend only on
 * its image position and the seed, not on the tile or the threads. docs/render.md has the
 * integrals, the estimators, the shadow rays and the random numbers. */
#ifndef PRT_REFERENCE_H
#define PRT_REFERENCE_H

#include "accel.h"
#include "envmap.h"
#include "envsample.h"
#include "mesh.h"
#include "prt_error.h"
#include "trace.h"

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PRT_REFERENCE_MAX_SPP 1048576 /* most samples a pixel */

/* How a pixel's samples are drawn (docs/render.md, "Random numbers"): independent uniform
 * numbers, or a 2D Owen-scrambled Sobol net per strategy, scrambled per pixel and seed. */
typedef enum prt_reference_sampler {
    PRT_REFERENCE_RANDOM = 0,     /* independent numbers (the default) */
    PRT_REFERENCE_OWEN_SOBOL = 1, /* stratified: lower variance, still unbiased */
} prt_reference_sampler_t;

/* The settings of a reference tile (part of its cache key). */
typedef struct prt_reference_params {
    uint32_t spp;        /* samples a pixel and layer, 1 .. PRT_REFERENCE_MAX_SPP */
    double shininess;    /* Phong exponent s >= 0 of the specular layer */
    float eps;           /* ray offset along the normal, finite, >= 0
                            (prt_occlusion_default_eps, as the bake) */
    uint64_t seed;       /* the generator's key */
    uint32_t width;      /* the image's width, for the pixel index y * width + x */
    prt_reference_sampler_t sampler; /* how the samples are drawn */
} prt_reference_params_t;

/* Fills out[6 i + c] = diffuse_c and out[6 i + 3 + c] = specular_c for pixel i of the tile
 * (row-major, as prt_trace_tile's output; 0 at a miss): pixels are the tile's trace pixels,
 * mesh and accel the scene they were traced in, sampler built from env; threads >= 1. Returns
 * PRT_OK, PRT_ERR_ARG with out untouched (a NULL argument, threads < 1, a sampler of another
 * map, bad params or params->sampler, an empty tile, a hit naming a triangle the mesh lacks
 * or with non-finite u, v, t or dir: the message names it) or PRT_ERR_NOMEM (out unspecified). */
prt_rc_t prt_reference_tile(const prt_mesh_t *mesh, const prt_accel_t *accel,
                            const prt_envmap_t *env, const prt_envsample_t *sampler,
                            const prt_reference_params_t *params, const prt_tile_t *tile,
                            const prt_trace_pixel_t *pixels, int threads, float *out,
                            prt_err_t *err);

/* Relative L2 error of layer (0 diffuse, 1 specular) of a (3 floats a pixel at a_stride
 * floats a pixel, from a_off) against the reference b (6 floats a pixel, as out) over the P
 * pixels with coverage > 0.5: 0 when they agree, inf when b is 0 there and a is not. */
double prt_reference_relerr(const float *a, int a_stride, int a_off, const float *b, int layer,
                            const float *coverage, size_t P);

/* The reference's own noise from two seeds' images r0, r1 (6 floats a pixel): per layer
 * prt_reference_relerr(r1, r0) / sqrt(2), noise[0] diffuse, noise[1] specular. Can't fail. */
void prt_reference_noise(const float *r0, const float *r1, const float *coverage, size_t P,
                         double noise[2]);

#ifdef __cplusplus
}
#endif

#endif
