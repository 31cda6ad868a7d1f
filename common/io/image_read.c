/* image_read.c: the steps the stream readers share (size tokens, the size limits and the
 * buffers, opening a path). */
#include "image_read.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

int prt_image_parse_size(const char *s, long *v)
{
    if (*s < '0' || *s > '9') return 0;
    errno = 0;
    char *end = NULL;
    long x = strtol(s, &end, 10);
    if (errno == ERANGE || *end != '\0') return 0;
    *v = x;
    return 1;
}

prt_rc_t prt_image_start(prt_image_t *out, const char *name, long w, long h, int channels,
                         size_t stored_pixel_bytes, unsigned char **row, prt_err_t *err)
{
    if (w > PRT_IMAGE_MAX_SIDE || h > PRT_IMAGE_MAX_SIDE ||
        (size_t)w * (size_t)h > PRT_IMAGE_MAX_PIXELS)
        return prt_err_set(err, PRT_ERR_UNSUPPORTED,
                           "%s: %ld x %ld pixels is larger than this reader accepts (%d a side, "
                           "%zu pixels)", name, w, h, PRT_IMAGE_MAX_SIDE, PRT_IMAGE_MAX_PIXELS);
    *row = malloc((size_t)w * stored_pixel_bytes);
    out->pixels = malloc(sizeof(float) * (size_t)channels * (size_t)w * (size_t)h);
    if (!*row || !out->pixels) {
        free(*row);
        *row = NULL;
        prt_image_free(out);
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for %ld x %ld pixels", name, w,
                           h);
    }
    out->width = (int)w;
    out->height = (int)h;
    out->channels = channels;
    return PRT_OK;
}

prt_rc_t prt_image_read_path(const char *path, prt_image_stream_reader_t read, prt_image_t *out,
                             prt_err_t *err)
{
    *out = (prt_image_t){0};
    if (!path) return prt_err_set(err, PRT_ERR_ARG, "no path given");
    FILE *f = fopen(path, "rb");
    if (!f) return prt_err_set(err, PRT_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
    prt_rc_t rc = read(f, path, out, err);
    fclose(f);
    return rc;
}
