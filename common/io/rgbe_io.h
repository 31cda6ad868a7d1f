/* rgbe_io.h: reading Radiance RGBE (.hdr, .pic) images into float RGB.
 *
 * What is read (Greg Ward's format as Radiance writes it):
 * - a first line starting "#?RADIANCE" or "#?RGBE"; header lines up to an empty line, of
 *   which only FORMAT= matters: it must be 32-bit_rle_rgbe when present (32-bit_rle_xyze is
 *   refused as unsupported); EXPOSURE=, PRIMARIES=, COLORCORR= and the rest are ignored,
 *   as most renderers do, so values are the stored ones;
 * - the resolution line "-Y H +X W" (rows top to bottom, the usual one) or "+Y H +X W"
 *   (rows stored bottom to top: flipped so that row 0 of the image is the top); the six
 *   other orientations (columns first, or right to left) are refused as unsupported;
 * - each scanline either new-style run-length encoded (the bytes 2, 2, W >> 8, W & 255,
 *   then the four components one after the other, each as runs: a count byte c > 128
 *   followed by one byte repeated c - 128 times, or 0 < c <= 128 followed by c literal
 *   bytes) or flat (W pixels of four bytes R, G, B, E). Old-style run-length encoding (a
 *   pixel 1, 1, 1, n repeating the previous one) is refused as unsupported.
 * A pixel (r, g, b, e) is (r, g, b) * 2^(e - 136), and 0 when e = 0 (Ward's rgbe.c, no
 * half-unit offset), so every value is finite and >= 0.
 *
 * Bad content is an error code and a one-line message naming the file and the problem;
 * nothing in a file can abort the program. Sizes are checked against PRT_IMAGE_MAX_SIDE and
 * PRT_IMAGE_MAX_PIXELS (exr_io.h) before anything is allocated. */
#ifndef PRT_RGBE_IO_H
#define PRT_RGBE_IO_H

#include "exr_io.h"
#include "prt_error.h"

#include <stdio.h>

/* Reads the Radiance file at path into out (zeroed or freed before the call; left zeroed
 * on failure) as a 3-channel float image, row 0 at the top. Returns PRT_OK, or
 *   PRT_ERR_IO          the file cannot be opened or read;
 *   PRT_ERR_FORMAT      not a Radiance file (bad magic), a bad or missing resolution line,
 *                       a zero or unparsable size, a truncated header or scanline, a run
 *                       that overruns its scanline or a run-length header of the wrong
 *                       width;
 *   PRT_ERR_UNSUPPORTED another FORMAT (XYZE), another orientation, old-style run-length
 *                       encoding, or larger than PRT_IMAGE_MAX_SIDE / PRT_IMAGE_MAX_PIXELS;
 *   PRT_ERR_NOMEM       out of memory. */
prt_rc_t prt_rgbe_read(const char *path, prt_image_t *out, prt_err_t *err);

/* As prt_rgbe_read, from an open stream positioned at the file's first byte (e.g. from
 * fmemopen); name is used in messages only. Reads no further than the last scanline; the
 * stream is not closed. */
prt_rc_t prt_rgbe_read_stream(FILE *f, const char *name, prt_image_t *out, prt_err_t *err);

#endif
