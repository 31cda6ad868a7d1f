/* rgbe_io.h: reading Radiance RGBE (.hdr, .pic) images, Greg Ward's format as Radiance writes
 * it, into float RGB: FORMAT 32-bit_rle_rgbe (the other header lines ignored: values as stored),
 * resolution -Y H +X W or +Y H +X W, scanlines flat or new-style run-length encoded; a pixel
 * (r, g, b, e) is (r, g, b) * 2^(e - 136), 0 when e = 0. Bad content is a code and a one-line
 * message naming the file; sizes are checked against PRT_IMAGE_MAX_SIDE and PRT_IMAGE_MAX_PIXELS
 * (exr_io.h) before anything is allocated. docs/envmap.md has the format as read. */
#ifndef PRT_RGBE_IO_H
#define PRT_RGBE_IO_H

#include "exr_io.h"
#include "prt_error.h"

#include <stdio.h>

/* Reads the Radiance file at path into out (zeroed or freed before the call; left zeroed on
 * failure) as a 3-channel float image, row 0 at the top. Returns PRT_OK, or PRT_ERR_IO (cannot
 * open or read), PRT_ERR_FORMAT (bad magic or resolution line, zero or unparsable size, truncated
 * header or scanline, a run past its scanline, a run-length marker of the wrong width),
 * PRT_ERR_UNSUPPORTED (XYZE, another orientation, old-style run-length encoding, over the size
 * limits) or PRT_ERR_NOMEM. */
prt_rc_t prt_rgbe_read(const char *path, prt_image_t *out, prt_err_t *err);

/* As prt_rgbe_read, from an open stream positioned at the file's first byte (e.g. from
 * fmemopen); name is used in messages only. Reads no further than the last scanline; the
 * stream is not closed. */
prt_rc_t prt_rgbe_read_stream(FILE *f, const char *name, prt_image_t *out, prt_err_t *err);

#endif
