/* shade.h: the shade kernel (METHOD.md section 7, steps 4 and 5): the diffuse and specular
 * layers of an image tile from its trace pixels and the per-vertex light L_v = A(e) c_v
 * (prt_relight_vertices, transfer.h; V x 3 x N floats, light[(v * 3 + c) * N + j]), and their
 * composite. Arrays in, the caller's buffers out. Every output depends only on its own inputs,
 * in one fixed order: the same bits for any thread count, tiling or SIMD path.
 * docs/render.md has the layouts, what the layers mean and how they are summed. */
#ifndef PRT_SHADE_H
#define PRT_SHADE_H

#include "degree.h"
#include "envmap.h"
#include "mesh.h"
#include "parallel.h"
#include "prt_error.h"
#include "trace.h"

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The most threads a call starts (parallel.h's); larger requests are clamped to it. */
#define PRT_SHADE_MAX_THREADS PRT_PARALLEL_MAX_THREADS

/* The shading settings of one degree L and shininess s: the scaled zonal factors
 *     diffuse_l  = sqrt(4 pi/(2l+1)) g_l of max(0, x),
 *     specular_l = sqrt(4 pi/(2l+1)) g_l of max(0, x)^s    (prt_zonal_power_cosine),
 * expanded to one factor per coefficient, and the SH recurrence table of degree L.
 * Read-only after creation: share it between threads without locks. */
typedef struct prt_shade_ctx prt_shade_ctx_t;

/* Creates the context for degree L (0 .. PRT_MAX_DEGREE) and Phong shininess s (finite,
 * >= 0; s = 1 makes the specular lobe the clamped cosine). Returns it, or NULL with err set:
 * PRT_ERR_ARG for L or s out of range, PRT_ERR_NOMEM. */
prt_shade_ctx_t *prt_shade_ctx_new(int L, double shininess, prt_err_t *err);

/* Destroys *self_p and sets it to NULL; safe on NULL and twice. */
void prt_shade_ctx_destroy(prt_shade_ctx_t **self_p);

/* The degree and the shininess the context was made with. These functions can't fail. */
int prt_shade_ctx_degree(const prt_shade_ctx_t *self);
double prt_shade_ctx_shininess(const prt_shade_ctx_t *self);

/* The scaled zonal factors by degree, L + 1 values each, owned by the context (diffuse[0] is
 * pi, specular[0] is 2 pi / (s + 1)). These functions can't fail. */
const double *prt_shade_ctx_diffuse_factors(const prt_shade_ctx_t *self);
const double *prt_shade_ctx_specular_factors(const prt_shade_ctx_t *self);

/* The two layers at one point: light is 3 * N floats (one vertex's block of the light layout,
 * or an interpolated one), normal the shading normal and dir the ray direction into the
 * surface (both normalised here; a zero normal is +z), r = d - 2 (d . n) n. Fills diffuse[3]
 * and specular[3] by prt_shade_tile's sums: the same bits as the tile at a triangle's corner
 * V0 (u = v = 0) with V0's light and normal. This function can't fail. */
void prt_shade_point(const prt_shade_ctx_t *self, const float *light, const double normal[3],
                     const double dir[3], float diffuse[3], float specular[3]);

/* The layers of a tile: separate planes, each width * height pixels in tile order. Owned by
 * the caller (prt_shade_layers_alloc / prt_shade_layers_free, or the caller's own buffers). */
typedef struct prt_shade_layers {
    uint32_t width;  /* tile width in pixels */
    uint32_t height; /* tile height in pixels */
    float *diffuse;  /* 3 a pixel: the diffuse (irradiance) layer, RGB; 0 on a miss */
    float *specular; /* 3 a pixel: the Phong layer, RGB; 0 on a miss */
    float *coverage; /* 1 a pixel: 1 where the ray hit the mesh, 0 on a miss */
    float *depth;    /* 1 a pixel: the hit distance t from the eye; INFINITY on a miss */
    float *normal;   /* 3 a pixel: the unit shading normal; 0 on a miss */
} prt_shade_layers_t;

/* Allocates the five planes of a width x height tile into *out (overwritten: free a previous
 * set first), contents unspecified. Returns PRT_OK; PRT_ERR_ARG for a zero size or more than
 * 2^31 pixels; PRT_ERR_NOMEM. On failure *out is zeroed. */
prt_rc_t prt_shade_layers_alloc(prt_shade_layers_t *out, uint32_t width, uint32_t height,
                                prt_err_t *err);

/* Frees the planes of *layers and zeroes it; safe on a zeroed struct, on NULL and twice.
 * This function can't fail. */
void prt_shade_layers_free(prt_shade_layers_t *layers);

/* Shades a tile: pixels holds out->width * out->height trace pixels in tile order (as
 * prt_trace_tile writes them), light the per-vertex light of mesh at the context's degree.
 * A hit gets the interpolated vertex normal, prt_shade_point's layers of the interpolated
 * light, coverage 1 and depth t; a miss zeros, coverage 0, depth INFINITY. threads: 0 or 1
 * the calling thread, else up to PRT_SHADE_MAX_THREADS (the same bytes). Returns PRT_OK,
 * PRT_ERR_ARG (a NULL, zero size, a bad pixel: named; out untouched), PRT_ERR_NOMEM. */
prt_rc_t prt_shade_tile(const prt_shade_ctx_t *self, const prt_mesh_t *mesh, const float *light,
                        const prt_trace_pixel_t *pixels, int threads, prt_shade_layers_t *out,
                        prt_err_t *err);

/* The composite's material and background. Zero-initialise ({0}) for black. */
typedef struct prt_composite {
    float kd;            /* diffuse weight k_d */
    float ks;            /* specular weight k_s */
    float albedo[3];     /* diffuse colour, RGB, multiplies the diffuse layer */
    float background[3]; /* the colour of a miss when no environment map is given */
} prt_composite_t;

/* Composites the layers into rgba (4 floats a pixel, tile order): a hit (coverage > 0.5) is
 * kd * albedo_c * diffuse_c + ks * specular_c, a miss prt_envmap_sample(env, pixels[i].dir)
 * or, without env, background; a = coverage. pixels may be NULL without env. Returns PRT_OK,
 * or PRT_ERR_ARG (NULL layers, planes, params or rgba; env without pixels; zero size) with
 * rgba untouched. */
prt_rc_t prt_shade_composite(const prt_shade_layers_t *layers, const prt_trace_pixel_t *pixels,
                             const prt_envmap_t *env, const prt_composite_t *params, float *rgba,
                             prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
