/* figure.h: figures as PNG, drawn with Cairo: a white canvas on which images are placed pixel
 * for pixel, text is set in DejaVu Sans (anti-aliased, Cairo's text API) and log or linear
 * line plots are drawn; and the pixel rules of the figures' panels (a function on a sphere
 * coloured by its sign). docs/figures.md has the view, the colours and the layouts. */
#ifndef PRT_FIGURE_H
#define PRT_FIGURE_H

#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define PRT_FIGURE_MAX_SIDE 8192     /* widest and highest canvas */
#define PRT_FIGURE_MAX_SERIES 8      /* series in one plot */
#define PRT_FIGURE_VIEW_AZIMUTH 30.0 /* degrees: the sphere panels' viewer, azimuth from +x */
#define PRT_FIGURE_VIEW_ELEVATION 20.0 /* degrees: ... and elevation above the xy plane */

/* The hues of a sign panel (R G B): positive values, negative values, the background. */
extern const uint8_t PRT_FIGURE_POSITIVE[3];
extern const uint8_t PRT_FIGURE_NEGATIVE[3];
extern const uint8_t PRT_FIGURE_BACKGROUND[3];
/* The colours of plot series 0 .. 7 (R G B). */
extern const uint8_t PRT_FIGURE_COLOURS[PRT_FIGURE_MAX_SERIES][3];

typedef struct prt_figure prt_figure_t;

/* A white canvas of width x height pixels (1 .. PRT_FIGURE_MAX_SIDE each). Returns NULL when
 * a side is out of range or Cairo cannot make the surface (out of memory). */
prt_figure_t *prt_figure_new(int width, int height);

/* Frees the canvas and sets *self_p to NULL. Safe on NULL and twice. */
void prt_figure_destroy(prt_figure_t **self_p);

/* Copies the w x h RGB image rgb (row 0 at the top) onto the canvas with its top-left pixel
 * at (x, y), pixel for pixel: no scaling, no blending; what falls outside is cut. This
 * function can't fail. */
void prt_figure_image(prt_figure_t *fig, int x, int y, int w, int h, const uint8_t *rgb);

typedef enum prt_figure_align {
    PRT_FIGURE_LEFT = 0,   /* text starts at x */
    PRT_FIGURE_CENTRE = 1, /* text is centred on x */
    PRT_FIGURE_RIGHT = 2   /* text ends at x */
} prt_figure_align_t;

/* Sets text (UTF-8; NULL draws nothing) in black DejaVu Sans of size px, its baseline at y,
 * placed about x by align, bold when bold; each '\n' starts a line 1.3 size lower (a line is
 * cut at 511 bytes). This function can't fail. */
void prt_figure_text(prt_figure_t *fig, double x, double y, double size, prt_figure_align_t align,
                     bool bold, const char *text);

/* One series of a plot: n points (x[i], y[i]); NaN, infinite (and on a log axis y <= 0)
 * points are not drawn. */
typedef struct prt_figure_series {
    const char *name;  /* legend text; NULL or "" for no legend row */
    size_t n;          /* points */
    const double *x;   /* n abscissae */
    const double *y;   /* n ordinates */
    bool dashed;       /* drawn dashed, without markers */
} prt_figure_series_t;

/* A plot: titles, the y axis's scale and its series. */
typedef struct prt_figure_plot {
    const char *title, *xlabel, *ylabel;   /* NULL for none */
    bool logy;                             /* log-scale y axis */
    size_t nseries;                        /* 1 .. PRT_FIGURE_MAX_SERIES */
    const prt_figure_series_t *series;     /* the series, colour k for series k */
} prt_figure_plot_t;

/* The plot area inside a plot's box: this far from its left, right, top and bottom edges. */
#define PRT_FIGURE_PLOT_LEFT 70
#define PRT_FIGURE_PLOT_RIGHT 15
#define PRT_FIGURE_PLOT_TOP 30
#define PRT_FIGURE_PLOT_BOTTOM 45

/* Draws plot into the box (x, y, w, h) of the canvas: frame, grid, ticks with labels, lines
 * with markers (radius 3.5 px), legend. The x range is the points' own (+-1 if one value); the
 * y range on a log axis the decades around them, else theirs padded by 5%. Returns PRT_OK, or
 * PRT_ERR_ARG (nothing drawn) when the box is under 160 x 120, nseries is out of range or no
 * point can be drawn. */
prt_rc_t prt_figure_plot(prt_figure_t *fig, int x, int y, int w, int h,
                         const prt_figure_plot_t *plot, prt_err_t *err);

/* The canvas as RGB (width * height * 3 bytes, row 0 at the top). This function can't fail. */
void prt_figure_rgb(prt_figure_t *fig, uint8_t *rgb);

/* Writes the canvas as an RGB PNG (prt_png_write_rgb8_small). Returns PRT_OK, or its codes
 * (PRT_ERR_IO naming the file, PRT_ERR_NOMEM). */
prt_rc_t prt_figure_write_png(prt_figure_t *fig, const char *path, prt_err_t *err);

/* The world direction seen at pixel (px, py) of a size x size sphere panel: the unit normal
 * of the unit sphere under an orthographic viewer at PRT_FIGURE_VIEW_AZIMUTH / _ELEVATION (z
 * up). Returns 1 when the pixel's centre is on the disc, else 0 (dir unset). Can't fail. */
int prt_figure_sphere_dir(int size, int px, int py, double dir[3]);

/* The colour of value v on a sign panel with largest magnitude vmax > 0: the positive or the
 * negative hue (v = 0 counts as positive) times |v| / vmax (clamped to 1), each channel
 * rounded to the nearest integer. This function can't fail. */
void prt_figure_sign_colour(double v, double vmax, uint8_t rgb[3]);

/* A function of a unit direction; ctx is the caller's. */
typedef double (*prt_figure_fn_t)(const double dir[3], void *ctx);

/* Fills rgb (size * size * 3 bytes) with f on the sphere: each pixel on the disc gets
 * prt_figure_sign_colour(f(dir), vmax) with vmax the largest |f| over the disc's pixels, the
 * others PRT_FIGURE_BACKGROUND; *vmax_out (when not NULL) gets vmax. Returns PRT_OK, or
 * PRT_ERR_ARG when size is outside 2 .. PRT_FIGURE_MAX_SIDE or f is 0 or not finite at every
 * pixel. */
prt_rc_t prt_figure_sign_sphere(int size, prt_figure_fn_t f, void *ctx, uint8_t *rgb,
                                double *vmax_out, prt_err_t *err);

#endif
