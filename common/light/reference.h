/* reference.h: the reference renderer (METHOD.md section 7, "Reference image"): the same
 * layers as the spherical-harmonic renderer (shade.h), computed without spherical harmonics by
 * integrating the environment times the true visibility times the BRDF lobe at every shaded
 * point, by Monte Carlo with multiple importance sampling. The ground truth SH images are
 * measured against. A kernel: it takes a tile's trace pixels and fills the caller's buffer;
 * it knows nothing of jobs, sockets or the cache.
 *
 * At a hit (the trace pixel's triangle and barycentrics), with p the interpolated position,
 * n the shading normal (the vertex normals interpolated and normalised, as shade.h), d the ray
 * direction and r = d - 2 (d . n) n, with V(w) = 1 when w . n > 0 and the ray p + eps n + s w,
 * s > 0, hits no triangle (eps as the occlusion bake's), else 0:
 *     diffuse_c  = integral E_c(w) V(w) max(0, w . n) dw
 *     specular_c = integral E_c(w) V(w) max(0, w . r)^s dw
 * where E is the map as a piecewise-constant function (prt_envmap_sample_nearest: each pixel
 * constant over its cell), the function the SH projection of the map integrates and the one
 * the map's sampling density is proportional to, so a bright pixel (a sun) gives no fireflies
 * through the bilinear spread of its value into dim neighbours' cells
 * the quantities shade.h's layers approximate with SH (no 1/pi, the unnormalised Phong lobe).
 * Each layer is estimated with spp samples a pixel from each of two strategies, combined by
 * the balance heuristic: the environment's luminance (envsample.h, density p_e) and the
 * layer's own lobe (the cosine about n, p_c = (w . n) / pi, for diffuse; the Phong lobe about
 * r, p_s = (s + 1) / (2 pi) (w . r)^s, for specular):
 *     diffuse  = 1/spp sum_k f_d(w_e,k) / (p_e + p_c) + f_d(w_c,k) / (p_e + p_c),
 *     specular = 1/spp sum_k f_s(w_e,k) / (p_e + p_s) + f_s(w_s,k) / (p_e + p_s),
 * the environment draw w_e,k shared by the two layers: 3 spp directions a pixel, and a shadow
 * ray for each that lies above the tangent plane and carries light (a fan per batch of
 * directions, prt_accel_occluded_fan, from p + eps n along the shading normal, as the bake
 * offsets along the vertex normal; tnear 0, unbounded). Misses are 0 in both layers. Under a
 * constant environment the per-pixel relative standard deviation is about 0.35 / sqrt(spp)
 * for diffuse and 0.22 / sqrt(spp) for specular (s = 32; tests/test_reference.c).
 * Speed (bench-reference, Release, Embree, 2 threads on a shared 2-core machine): the 512 x 512
 * bunny under courtyard.exr (61,915 hit pixels) takes about 1.6 s at spp 16, 5-7 s at 64 and
 * 26 s at 256, some 2 million directions a second; the map look-ups (random access to the
 * map and the sampler's tables) cost more than the shadow rays.
 *
 * Determinism: the random numbers of pixel (x, y) of the image (not of the tile) and sample k
 * come from a counter-based generator keyed by (seed, y * width + x, k): number d < 6 of the
 * sample (map 0, 1; cosine 2, 3; Phong 4, 5) is the top 53 bits of
 * mix(mix(mix(seed) ^ (y * width + x)) ^ (6 k + d)), mix the SplitMix64 finaliser. The sums
 * are in double in sample order, so a pixel's bits do not depend on the tile, the thread
 * count or the order of work. */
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

/* The settings of a reference tile (part of its cache key). */
typedef struct prt_reference_params {
    uint32_t spp;        /* samples a pixel and layer, 1 .. PRT_REFERENCE_MAX_SPP */
    double shininess;    /* Phong exponent s >= 0 of the specular layer */
    float eps;           /* ray offset along the normal, finite, >= 0
                            (prt_occlusion_default_eps, as the bake) */
    uint64_t seed;       /* the generator's key */
    uint32_t width;      /* the image's width, for the pixel index y * width + x */
} prt_reference_params_t;

/* Shades the tile: for pixel i of the tile (row-major, as prt_trace_tile's output),
 * out[6 i + c] = diffuse_c and out[6 i + 3 + c] = specular_c. pixels are the tile's trace
 * pixels (prt_trace_tile with the same camera), mesh and accel the scene they were traced in,
 * env and sampler the environment (sampler built from env, checked). threads >= 1 (clamped
 * to 64 and to the tile's rows; rows are shared out from an atomic counter; if a thread
 * cannot be started the others do its rows). A miss is checked for nothing else.
 * Returns PRT_OK, or PRT_ERR_ARG (NULL argument, threads < 1, a sampler of another map, bad
 * params: spp out of range, shininess not finite or < 0, eps not finite or < 0, width 0 or
 * less than the tile's right edge; an empty tile; a trace pixel naming a triangle the mesh
 * lacks or holding non-finite u, v, t or dir: the message names it) with out untouched,
 * PRT_ERR_NOMEM (out unspecified). */
prt_rc_t prt_reference_tile(const prt_mesh_t *mesh, const prt_accel_t *accel,
                            const prt_envmap_t *env, const prt_envsample_t *sampler,
                            const prt_reference_params_t *params, const prt_tile_t *tile,
                            const prt_trace_pixel_t *pixels, int threads, float *out,
                            prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
