/* plot.h: small line plots (several series of x, y points) drawn into an 8-bit RGB image by
 * the project's own rasteriser (a 5x7 bitmap font, Bresenham lines, filled markers) and
 * written as PNG (libpng, nothing else). docs/kernels.md has the layout, the axis mapping,
 * the automatic ranges and ticks, and each series' colour and marker. */
#ifndef PRT_PLOT_H
#define PRT_PLOT_H

#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define PRT_PLOT_MIN_WIDTH 200   /* narrowest plot prt_plot_new accepts */
#define PRT_PLOT_MIN_HEIGHT 150  /* lowest plot prt_plot_new accepts */
#define PRT_PLOT_MAX_SIDE 8192   /* widest and highest plot */
#define PRT_PLOT_MAX_SERIES 8    /* series in one plot */
#define PRT_PLOT_MAX_POINTS 1000000 /* points in one series */
#define PRT_PLOT_MAX_TEXT 127    /* characters kept of a title, an axis title or a name */

#define PRT_PLOT_MARGIN_LEFT 80  /* columns left of the plot area (y labels and title) */
#define PRT_PLOT_MARGIN_RIGHT 20 /* columns right of the plot area */
#define PRT_PLOT_MARGIN_TOP 40   /* rows above the plot area (the title) */
#define PRT_PLOT_MARGIN_BOTTOM 50 /* rows below the plot area (x labels and title) */
#define PRT_PLOT_TITLE_TOP 10    /* first row of the title's glyphs */

/* The colours of series 0 .. 7, R G B (distinct hues on white, after Tableau's 10). */
extern const uint8_t PRT_PLOT_COLOURS[PRT_PLOT_MAX_SERIES][3];

typedef struct prt_plot prt_plot_t;

/* A new empty plot of width x height pixels (PRT_PLOT_MIN_WIDTH .. PRT_PLOT_MAX_SIDE by
 * PRT_PLOT_MIN_HEIGHT .. PRT_PLOT_MAX_SIDE), linear axes, automatic ranges, no titles.
 * Returns NULL when a side is out of range or memory runs out. */
prt_plot_t *prt_plot_new(int width, int height);

/* Frees the plot and sets *self_p to NULL. Safe on NULL and twice. */
void prt_plot_destroy(prt_plot_t **self_p);

/* Set the title, the x axis title and the y axis title (copied; NULL or "" for none; cut to
 * PRT_PLOT_MAX_TEXT characters; a character outside ASCII 32-126 is drawn as '?'). These
 * functions can't fail. */
void prt_plot_title(prt_plot_t *plot, const char *text);
void prt_plot_xlabel(prt_plot_t *plot, const char *text);
void prt_plot_ylabel(prt_plot_t *plot, const char *text);

/* A log-scale y axis (true) or a linear one (false, the default). This function can't fail. */
void prt_plot_logy(prt_plot_t *plot, bool logy);

/* Fix the x or the y range to [lo, hi] instead of the automatic one. Returns PRT_OK, or
 * PRT_ERR_ARG (plot unchanged) unless lo and hi are finite and lo < hi. A y range with
 * lo <= 0 on a log axis is refused when the plot is drawn. */
prt_rc_t prt_plot_xrange(prt_plot_t *plot, double lo, double hi, prt_err_t *err);
prt_rc_t prt_plot_yrange(prt_plot_t *plot, double lo, double hi, prt_err_t *err);

/* Adds a series of n points (x[i], y[i]), copied, named name (NULL or "" for none: then it
 * has no legend row). NaN and infinite values are accepted and not drawn (a gap). Returns
 * PRT_OK, or PRT_ERR_ARG (plot unchanged) when n is 0 or above PRT_PLOT_MAX_POINTS or the plot
 * already has PRT_PLOT_MAX_SERIES series, PRT_ERR_NOMEM. x and y must not be NULL. */
prt_rc_t prt_plot_series(prt_plot_t *plot, const char *name, size_t n, const double *x,
                         const double *y, prt_err_t *err);

/* Draws the plot into rgb (width * height * 3 bytes, row 0 at the top, R G B). Returns PRT_OK,
 * or PRT_ERR_ARG when no point of any series can be drawn (none finite, or none with y > 0
 * on a log axis) or a fixed y range has lo <= 0 on a log axis; rgb is then left as it was. */
prt_rc_t prt_plot_render(const prt_plot_t *plot, uint8_t *rgb, prt_err_t *err);

/* Draws the plot and writes it as an RGB PNG file. Returns PRT_OK, the errors of
 * prt_plot_render, or those of prt_png_write_rgb8 (PRT_ERR_IO naming the file, PRT_ERR_NOMEM). */
prt_rc_t prt_plot_write_png(const prt_plot_t *plot, const char *path, prt_err_t *err);

#endif
