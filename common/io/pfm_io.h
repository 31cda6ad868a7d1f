/* pfm_io.h: reading Portable Float Map (.pfm) images into float images.
 *
 * What is read: the magic "PF" (three channels, RGB) or "Pf" (one, grey), then, separated
 * by whitespace, the width and height in decimal and the scale, a decimal number whose
 * sign gives the byte order of the data (negative: little-endian, positive: big-endian)
 * and whose magnitude is ignored (values are returned as stored, as most readers do); one
 * whitespace character ends the header. Then width * height * channels IEEE 754 32-bit
 * floats, pixels interleaved, rows stored from the bottom of the image to the top: they
 * are flipped so that row 0 of the result is the top. Bytes after the last row are ignored.
 *
 * Bad content is an error code and a one-line message naming the file and the problem;
 * nothing in a file can abort the program. Sizes are checked against PRT_IMAGE_MAX_SIDE and
 * PRT_IMAGE_MAX_PIXELS (exr_io.h) before anything is allocated. */
#ifndef PRT_PFM_IO_H
#define PRT_PFM_IO_H

#include "exr_io.h"
#include "prt_error.h"

#include <stdio.h>

/* Reads the PFM file at path into out (zeroed or freed before the call; left zeroed on
 * failure): 3 channels for PF, 1 for Pf, row 0 at the top. Returns PRT_OK, or
 *   PRT_ERR_IO          the file cannot be opened or read;
 *   PRT_ERR_FORMAT      not a PFM file (bad magic), a bad, zero or overflowing width or
 *                       height, a bad or zero scale, a truncated header or data;
 *   PRT_ERR_UNSUPPORTED larger than PRT_IMAGE_MAX_SIDE / PRT_IMAGE_MAX_PIXELS;
 *   PRT_ERR_NUMERIC     a NaN or infinite value ("pixel (x, y) channel G is NaN", x and y
 *                       in the flipped image, row 0 at the top);
 *   PRT_ERR_NOMEM       out of memory. */
prt_rc_t prt_pfm_read(const char *path, prt_image_t *out, prt_err_t *err);

/* As prt_pfm_read, from an open stream positioned at the file's first byte (e.g. from
 * fmemopen); name is used in messages only. The stream is not closed. */
prt_rc_t prt_pfm_read_stream(FILE *f, const char *name, prt_image_t *out, prt_err_t *err);

#endif
