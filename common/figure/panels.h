/* panels.h: the method's figures as PNG (figure.h's canvas): the SH basis on spheres, a
 * vertex's occlusion beside its SH approximations, a map beside its SH approximations, a study
 * of SH images against the reference. Each is drawn from the numbers it is given and the
 * project's own evaluators. docs/figures.md has the layouts and colour rules. */
#ifndef PRT_PANELS_H
#define PRT_PANELS_H

#include "envmap.h"
#include "prt_error.h"
#include "sampling.h"

#include <stddef.h>
#include <stdint.h>

#define PRT_PANEL_MAX 8          /* approximations (degrees) in one row of a panel */
/* A panel's width: a lat-long image is width x width/2, a basis sphere width * 7/16 across. */
#define PRT_PANEL_DEFAULT_WIDTH 256
#define PRT_PANEL_MIN_WIDTH 128
#define PRT_PANEL_MAX_WIDTH 1024

/* The pixels across a basis sphere of a figure of panel width width. Can't fail. */
int prt_panel_sphere_size(int width);

/* The basis to degree L (0 .. 5) as a grid of spheres, row l, column m (prt_figure_sign_sphere
 * of Y_l^m), labelled, written to path. Returns PRT_OK, PRT_ERR_ARG (L or width out of
 * range), the writer's code. */
prt_rc_t prt_panel_basis(int L, int width, const char *path, prt_err_t *err);

/* The canvas position of the top-left pixel of sphere (l, m) in prt_panel_basis's figure of
 * degree L and panel width width. This function can't fail. */
void prt_panel_basis_cell(int L, int width, int l, int m, int *x, int *y);

/* The lat-long image (w x h, RGB) of a vertex's bits: each pixel takes the direction of dirs
 * nearest to its own (largest dot product, the lowest index on a tie): visible (its bit set)
 * PRT_PANEL_VISIBLE, occluded PRT_PANEL_OCCLUDED, below the tangent plane of normal
 * PRT_PANEL_BELOW. bits in occlusion.h's layout. This function can't fail. */
void prt_panel_bits_image(const prt_samples_t *dirs, const uint64_t *bits, const float normal[3],
                          int w, int h, uint8_t *rgb);
extern const uint8_t PRT_PANEL_VISIBLE[3];
extern const uint8_t PRT_PANEL_OCCLUDED[3];
extern const uint8_t PRT_PANEL_BELOW[3];

/* One vertex of an occlusion panel. */
typedef struct prt_panel_vertex {
    uint64_t index;        /* the vertex's index in the mesh */
    const char *why;       /* what it was chosen as ("exposed", "half-occluded", "chosen") */
    const uint64_t *bits;  /* its bits (occlusion.h's layout over dirs) */
    const float *normal;   /* its unit normal */
    const float *coeffs;   /* its c_v, (K+1)^2 floats */
    double *relerr;        /* out: the error of each degree's approximation (ndeg doubles) */
} prt_panel_vertex_t;

/* A row a vertex: its bits (prt_panel_bits_image) beside the reconstruction of its c_v at each
 * of degrees[0 .. ndeg-1] (<= K, ndeg <= PRT_PANEL_MAX) as lat-long images, each labelled with
 * its relative L2 error against the bits over dirs (with their weights), also stored in
 * relerr. Returns PRT_OK, PRT_ERR_ARG (a degree above K, no vertex, ndeg or width out of range),
 * PRT_ERR_NOMEM, the writer's code. */
prt_rc_t prt_panel_occlusion(const prt_samples_t *dirs, int K, size_t nvert,
                             prt_panel_vertex_t *verts, size_t ndeg, const int *degrees,
                             int width, const char *path, prt_err_t *err);

/* The canvas position of the top-left pixel of vertex v's image k (0: its bits, k: its
 * approximation at the k-th degree) in prt_panel_occlusion's figure of panel width width.
 * This function can't fail. */
void prt_panel_occlusion_cell(int width, size_t v, size_t k, int *x, int *y);

/* The map beside its SH approximations at degrees[k] from coeffs[k] (3 (degrees[k]+1)^2
 * doubles, channel-major), each labelled with relerr[k], all at the map's exposure
 * (prt_tonemap_auto_ev of its own lat-long image) with a highlight roll-off (docs/figures.md).
 * ndeg 1 .. PRT_PANEL_MAX. Returns PRT_OK, PRT_ERR_ARG, PRT_ERR_NOMEM, the writer's code. */
prt_rc_t prt_panel_env(const prt_envmap_t *env, const char *name, size_t ndeg, const int *degrees,
                       const double *const *coeffs, const double *relerr, int width,
                       const char *path, prt_err_t *err);

/* A study: the reference's and the SH images' diffuse layers (w x h, 3 floats a pixel),
 * tone-mapped at the reference's exposure over coverage, above each SH image's error heat
 * map (|SH - reference| luminance over the reference's mean covered luminance, on a fixed
 * scale 0 .. PRT_PANEL_HEAT_MAX), above the plot of the table's errors by degree. */
#define PRT_PANEL_HEAT_MAX 0.25
typedef struct prt_panel_study {
    int width, height;            /* the images' size, 32 .. 1024 each */
    const float *coverage;        /* w * h: > 0.5 where the mesh is */
    const float *reference;       /* w * h * 3 */
    long spp;                     /* the reference's samples a pixel (its label) */
    size_t nimages;               /* SH images shown, 1 .. PRT_PANEL_MAX - 1 */
    const float *const *images;   /* each w * h * 3 */
    const int *image_degrees;     /* each one's degree */
    const double *image_errors;   /* each one's diffuse relative error */
    size_t nrows;                 /* rows of the error table, >= 1 */
    const double *degrees;        /* each row's degree */
    const double *diffuse, *specular, *net, *noise; /* each row's errors; the diffuse net of
                                     the noise; the reference's diffuse noise */
} prt_panel_study_t;

/* Draws the study panel to path. Returns PRT_OK, PRT_ERR_ARG (sizes or counts out of range),
 * PRT_ERR_NOMEM, the writer's code. */
prt_rc_t prt_panel_study(const prt_panel_study_t *s, const char *path, prt_err_t *err);

#endif
