/* shade.h: the shade kernel (METHOD.md section 7, steps 4 and 5): the diffuse and specular
 * layers of an image tile from its trace pixels and the per-vertex incoming light
 * L_v = M_v e = A(e) c_v (prt_relight_vertices, transfer.h), and the composite of the layers
 * into the final colour. A pure compute module: it takes
 * arrays and fills the caller's buffers; it knows nothing of jobs, sockets or the cache.
 *
 * Conventions (those of sh.h, zonal.h and transfer.h): N = (L+1)^2 coefficients, flat index
 * j = l*l + l + m; a transfer matrix is its packed upper triangle, N (N + 1) / 2 floats
 * (transfer.h); colours are linear RGB, channel c = 0, 1, 2.
 *
 * Array layouts:
 * - environment coefficients `env`: 3 * N floats, channel-major, env[c * N + j] = e_c,j;
 * - per-vertex light `light`: V * 3 * N floats, vertex-major, then channel, then coefficient:
 *   light[(v * 3 + c) * N + j] = (M_v e_c)_j, the coefficients of L_i = o_v E in channel c;
 * - image planes of a tile of w x h pixels: pixel (x, y) of the tile (row 0 at the top) is
 *   element i = y * w + x, the order of prt_trace_tile's output; RGB planes hold 3 floats a
 *   pixel (plane[3 i + c]), scalar planes one.
 *
 * What the layers mean, at a hit with shading normal n and ray direction d (into the surface),
 * with L_i the interpolated incoming light of the hit point:
 *     diffuse_c  = integral L_i,c(w) max(0, w . n) dw
 *                = sum_lm L_lm sqrt(4 pi/(2l+1)) g_l^diffuse Y_l^m(n),  g^diffuse = max(0, x);
 *     specular_c = integral L_i,c(w) max(0, w . r)^s dw,   r = d - 2 (d . n) n,
 *                = sum_lm L_lm sqrt(4 pi/(2l+1)) g_l^Phong Y_l^m(r),    g^Phong = max(0, x)^s
 * (Funk-Hecke, METHOD.md section 4, with the zonal coefficients of zonal.h). The diffuse layer
 * is the irradiance at the point, exactly as METHOD.md writes it: no 1/pi; a constant unit
 * environment with nothing in the way gives diffuse = pi. The specular layer is the
 * unnormalised Phong lobe: the same environment gives 2 pi / (s + 1). A Lambertian surface of
 * albedo rho reflects rho / pi * diffuse, a Phong lobe normalised to integrate to 1 over the
 * sphere (s + 1) / (2 pi) * specular: fold those factors into k_d and k_s of the composite.
 * Both layers are truncated to the degree L of the light; nothing is clamped (a truncated
 * expansion may dip slightly below zero).
 *
 * Determinism: every output value depends only on its own inputs, computed in one fixed order;
 * results are bit-identical for any thread count and any split of an image into tiles.
 * The vector code (AVX2 when the processor has it, else SSE) and the scalar code do the same
 * operations in the same order, without FMA, so every build path gives the same bits (checked
 * by hand for L = 0 .. 16 with each path forced; tests/test_shade.c checks the bytes across
 * thread counts and tiles). */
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

/* The two layers at one point: light is 3 * N floats (channel-major, one vertex's block of
 * the light layout, or any interpolated light), normal the shading normal and dir the ray
 * direction into the surface (both normalised here; a zero normal is +z). Fills diffuse[3]
 * and specular[3] as defined above, with r = d - 2 (d . n) n from the normalised vectors,
 * by the same sums as prt_shade_tile (weights (1, 0, 0)): the tile gives the same bits at a
 * triangle's corner V0 (u = v = 0) with V0's light and normal.
 * This function can't fail. */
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
 * prt_trace_tile writes them), light the per-vertex light of mesh (mesh->vertex_count * 3 * N
 * floats at the context's degree, prt_relight_vertices' layout).
 * At a hit on triangle (V0, V1, V2) with barycentrics (u, v), weights w = (1-u-v, u, v) in
 * double:
 *   - normal: w0 n0 + w1 n1 + w2 n2 of the vertex normals, normalised (where that sum is
 *     shorter than 1e-12, the triangle's geometric normal (V1-V0) x (V2-V0), normalised). It
 *     is not flipped towards the eye: the light of the vertices lives on their normals' side;
 *   - diffuse, specular: as prt_shade_point with the interpolated light
 *     L = (w0 light_V0 + w1 light_V1) + w2 light_V2, in double (never rounded to float):
 *     sum_j L_cj diffuse_j Y_j(n) and sum_j L_cj specular_j Y_j(r), each in four partial
 *     sums by j mod 4 added as (s0 + s2) + (s1 + s3), then rounded to float;
 *   - coverage 1, depth the pixel's t.
 * A miss (triangle PRT_NO_HIT) gets zero diffuse, specular and normal, coverage 0, depth
 * INFINITY. threads: 0 or 1 the calling thread, else that many (clamped to
 * PRT_SHADE_MAX_THREADS) on bands of rows, a band whose thread cannot start run on the
 * calling thread; the same bytes for any count, and for any split of an image into tiles. Pixels are visited in blocks of 8 rows x
 * 32 columns (neighbours share vertices' light in the cache) and their directions evaluated
 * in batches (prt_sh_eval_batch_with, bit-identical to one at a time). At L = 7 one core
 * shades a 1024 x 1024 image with 40% hits in about 0.2-0.3 s (bench-shade). Every pixel is
 * checked first: a hit's triangle must be < mesh->triangle_count and its u, v, t and dir
 * finite.
 * Returns PRT_OK, or PRT_ERR_ARG (NULL argument or plane, zero size, a bad pixel: the message
 * names it) with out's planes untouched; PRT_ERR_NOMEM (planes unspecified). */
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

/* Composites the layers into rgba (4 floats a pixel, tile order):
 *   hit  (coverage > 0.5): rgb_c = kd * albedo_c * diffuse_c + ks * specular_c;
 *   miss (coverage <= 0.5): rgb = prt_envmap_sample(env, pixels[i].dir) when env is given,
 *        else background;
 *   a = coverage.
 * pixels (the tile's trace pixels, for the miss directions) is needed only with env and may
 * otherwise be NULL. Reads only diffuse, specular and coverage (and pixels). Returns PRT_OK,
 * or PRT_ERR_ARG (NULL layers, planes, params or rgba; env without pixels; zero size) with
 * rgba untouched. */
prt_rc_t prt_shade_composite(const prt_shade_layers_t *layers, const prt_trace_pixel_t *pixels,
                             const prt_envmap_t *env, const prt_composite_t *params, float *rgba,
                             prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
