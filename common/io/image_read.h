/* image_read.h: the steps the stream readers of prt_io (rgbe_io.c, pfm_io.c) share; private
 * to the library, not part of its API. Messages start with the name given. */
#ifndef PRT_IMAGE_READ_H
#define PRT_IMAGE_READ_H

#include "exr_io.h"
#include "prt_error.h"

#include <stddef.h>
#include <stdio.h>

/* A reader of an open stream, name used in its messages (prt_rgbe_read_stream and the like). */
typedef prt_rc_t (*prt_image_stream_reader_t)(FILE *f, const char *name, prt_image_t *out,
                                              prt_err_t *err);

/* Parses a size token: decimal digits only, no sign. Returns 1 and *v, or 0 (also on
 * overflow). This function can't fail otherwise. */
int prt_image_parse_size(const char *s, long *v);

/* Checks w x h (both >= 1) against PRT_IMAGE_MAX_SIDE and PRT_IMAGE_MAX_PIXELS
 * (PRT_ERR_UNSUPPORTED), then gives out its size, channels and pixels and *row a buffer for
 * one stored row, w * stored_pixel_bytes (PRT_ERR_NOMEM). Returns PRT_OK; on failure nothing
 * is left allocated. */
prt_rc_t prt_image_start(prt_image_t *out, const char *name, long w, long h, int channels,
                         size_t stored_pixel_bytes, unsigned char **row, prt_err_t *err);

/* Opens path and reads it with read (path as the name): PRT_ERR_ARG without a path,
 * PRT_ERR_IO when it cannot be opened, else read's result. out is zeroed first. */
prt_rc_t prt_image_read_path(const char *path, prt_image_stream_reader_t read, prt_image_t *out,
                             prt_err_t *err);

#endif
