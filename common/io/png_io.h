/* png_io.h: 8-bit RGB PNG files (tone-mapped previews) through libpng, and the tone map
 * that makes them from linear HDR values.
 *
 * libpng reports errors by longjmp; here every such error becomes a prt_rc_t and a message
 * naming the file, and a damaged file never crashes the reader. */
#ifndef PRT_PNG_IO_H
#define PRT_PNG_IO_H

#include "prt_error.h"

#include <stddef.h>
#include <stdint.h>

/* The largest width or height the reader accepts (refused before allocating). */
#define PRT_PNG_MAX_SIDE 32768

/* Writes an 8-bit RGB PNG of width x height pixels (1 .. PRT_PNG_MAX_SIDE each) from rgb
 * (width*height*3 bytes, row 0 at the top, R G B per pixel). Returns PRT_OK, PRT_ERR_ARG
 * for bad arguments, PRT_ERR_IO when the file cannot be created or written (libpng's own
 * write errors included; a partly written file is removed), or PRT_ERR_NOMEM. */
prt_rc_t prt_png_write_rgb8(const char *path, int width, int height, const uint8_t *rgb,
                            prt_err_t *err);

/* As prt_png_write_rgb8, compressed harder (zlib level 9, adaptive filters): smaller files
 * for figures that are kept, at several times the writing time. */
prt_rc_t prt_png_write_rgb8_small(const char *path, int width, int height, const uint8_t *rgb,
                                  prt_err_t *err);

/* Reads a PNG file as 8-bit RGB: grey, palette, 16-bit and alpha images are converted
 * (16-bit values keep their high byte, alpha is dropped, no gamma correction). On success
 * sets *width, *height and *rgb (width*height*3 bytes, row 0 at the top, the caller frees
 * it with free()). Returns PRT_OK, or PRT_ERR_IO (the file cannot be opened or read),
 * PRT_ERR_FORMAT (not a PNG, truncated, corrupt), PRT_ERR_UNSUPPORTED (larger than
 * PRT_PNG_MAX_SIDE), PRT_ERR_NOMEM; on failure *rgb is NULL and *width = *height = 0. */
prt_rc_t prt_png_read_rgb8(const char *path, int *width, int *height, uint8_t **rgb,
                           prt_err_t *err);

/* Tone-maps count pixels of linear RGB (rgb: 3*count floats) to 8-bit sRGB (out: 3*count
 * bytes): each value is scaled by 2^exposure_ev, clamped to [0, 1] (NaN becomes 0), passed
 * through the sRGB transfer curve (12.92 v up to 0.0031308, else 1.055 v^(1/2.4) - 0.055),
 * and rounded to the nearest of 0..255. So 0 -> 0, 1 -> 255, 0.5 -> 188, and EV +1 doubles
 * the linear value. This function can't fail. */
void prt_tonemap_srgb8(const float *rgb, size_t count, double exposure_ev, uint8_t *out);

#define PRT_TONEMAP_KEY 0.18    /* the middle grey the log-average luminance is mapped to */
#define PRT_TONEMAP_DELTA 1e-4  /* added to each luminance before its log (black pixels) */

/* The automatic exposure of count pixels (linear RGB at rgb + i*stride; only those with
 * coverage[i] > 0.5 when coverage is not NULL): log2(KEY / exp(mean ln(DELTA + Y))), Y the
 * Rec. 709 luminance (NaN and negatives as 0), rounded to 1/100 stop, within [-64, 64]; 0
 * when no pixel counts. docs/render.md. This function can't fail. */
double prt_tonemap_auto_ev(const float *rgb, size_t stride, const float *coverage, size_t count);

#endif
