/* fuzz_image.c: the float image readers' contract, checked. */
#include "fuzz_image.h"
#include "fuzz_util.h"

#include <math.h>
#include <stdio.h>

void fuzz_image_check(prt_rc_t rc, prt_image_t *img, const prt_err_t *err, const char *name,
                      int channels, bool non_negative)
{
    if (rc != PRT_OK) {
        fuzz_check(!img->pixels && img->width == 0 && img->height == 0 && img->channels == 0,
                   "a failed read leaves the image zeroed");
        fuzz_check(fuzz_msg_names(err->msg, name), "a failure names the file");
        return;
    }
    fuzz_check(img->pixels && img->width >= 1 && img->height >= 1 &&
               img->width <= PRT_IMAGE_MAX_SIDE && img->height <= PRT_IMAGE_MAX_SIDE &&
               (size_t)img->width * (size_t)img->height <= PRT_IMAGE_MAX_PIXELS,
               "a read image has a size within the limits");
    if (channels)
        fuzz_check(img->channels == channels, "a read image has the channels asked for");
    else
        fuzz_check(img->channels == 1 || img->channels == 3 || img->channels == 4,
                   "a read image has 1, 3 or 4 channels");
    size_t n = (size_t)img->width * (size_t)img->height * (size_t)img->channels;
    for (size_t i = 0; i < n; i++) {
        fuzz_check(isfinite(img->pixels[i]), "every value read is finite");
        fuzz_check(!non_negative || img->pixels[i] >= 0.0f, "every value read is >= 0");
    }
    prt_image_free(img);
}

void fuzz_image_stream(const uint8_t *data, size_t size, prt_image_stream_reader_t read,
                       const char *name, int channels, bool non_negative)
{
    static const uint8_t empty[1];
    FILE *f = fmemopen(size ? (void *)data : (void *)empty, size ? size : 1, "rb");
    fuzz_check(f != NULL, "fmemopen");
    if (!size) fgetc(f); /* fmemopen refuses 0 bytes: an empty stream is one at its end */
    prt_image_t img = {0};
    prt_err_t err = {0};
    prt_rc_t rc = read(f, name, &img, &err);
    fclose(f);
    fuzz_image_check(rc, &img, &err, name, channels, non_negative);
}
