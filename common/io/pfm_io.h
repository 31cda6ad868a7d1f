/* pfm_io.h: reading Portable Float Map (.pfm) images into float images: "PF" (RGB) or "Pf"
 * (grey), width, height and a scale whose sign gives the byte order (negative: little-endian;
 * its magnitude ignored: values as stored), then rows of interleaved 32-bit floats from the
 * bottom up, flipped so that row 0 is the top. Bad content is a code and a one-line message
 * naming the file; sizes are checked against PRT_IMAGE_MAX_SIDE and PRT_IMAGE_MAX_PIXELS
 * (exr_io.h) before anything is allocated. docs/envmap.md has the format as read. */
#ifndef PRT_PFM_IO_H
#define PRT_PFM_IO_H

#include "exr_io.h"
#include "prt_error.h"

#include <stdio.h>

/* Reads the PFM file at path into out (zeroed or freed before the call; left zeroed on
 * failure): 3 channels for PF, 1 for Pf, row 0 at the top. Returns PRT_OK, or PRT_ERR_IO
 * (cannot open or read), PRT_ERR_FORMAT (bad magic, a bad, zero or overflowing width or height,
 * a bad or zero scale, a truncated header or data), PRT_ERR_UNSUPPORTED (over the size limits),
 * PRT_ERR_NUMERIC (a NaN or infinite value: "pixel (x, y) channel G is NaN", row 0 at the top)
 * or PRT_ERR_NOMEM. */
prt_rc_t prt_pfm_read(const char *path, prt_image_t *out, prt_err_t *err);

/* As prt_pfm_read, from an open stream positioned at the file's first byte (e.g. from
 * fmemopen); name is used in messages only. The stream is not closed. */
prt_rc_t prt_pfm_read_stream(FILE *f, const char *name, prt_image_t *out, prt_err_t *err);

#endif
