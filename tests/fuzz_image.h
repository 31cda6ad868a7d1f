/* fuzz_image.h: the contract of the float image readers (EXR, Radiance HDR, PFM) as the
 * libFuzzer targets check it. */
#ifndef PRT_FUZZ_IMAGE_H
#define PRT_FUZZ_IMAGE_H

#include "exr_io.h"
#include "image_read.h"
#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Checks a reader's outcome, then frees img: PRT_OK with a filled image (sizes within the
 * limits, channels channels or, when 0, 1, 3 or 4; every value finite and, with non_negative,
 * >= 0), or a failure with a zeroed image and a message starting with name. Aborts on a
 * broken contract. */
void fuzz_image_check(prt_rc_t rc, prt_image_t *img, const prt_err_t *err, const char *name,
                      int channels, bool non_negative);

/* Reads the size bytes of data with a stream reader (through fmemopen), name in its messages,
 * and checks the outcome as fuzz_image_check. */
void fuzz_image_stream(const uint8_t *data, size_t size, prt_image_stream_reader_t read,
                       const char *name, int channels, bool non_negative);

#endif
