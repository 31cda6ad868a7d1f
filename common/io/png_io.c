/* png_io.c: 8-bit RGB PNG reading and writing with libpng, and the sRGB tone map.
 *
 * libpng's errors arrive in on_error, which keeps the message and longjmps back to the
 * setjmp of the function at work; every local changed after that setjmp and used after the
 * jump is volatile. */
#include "png_io.h"

#include <png.h>
#include <pthread.h>

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define PNG_SIG_SIZE 8 /* bytes of the PNG signature */

/* What libpng's error callback leaves for the caller. */
typedef struct png_failure {
    char msg[256];   /* libpng's last error message */
    int write_errno; /* errno of the failed write or flush of the output, 0 if none */
} png_failure_t;

/* Removes a partly written output, if it is a regular file (never a device like /dev/full). */
static void remove_partial(const char *path)
{
    struct stat st;
    if (lstat(path, &st) == 0 && S_ISREG(st.st_mode)) remove(path);
}

static void on_error(png_structp png, png_const_charp msg)
{
    png_failure_t *f = (png_failure_t *)png_get_error_ptr(png);
    if (f) snprintf(f->msg, sizeof f->msg, "%s", msg ? msg : "libpng error");
    png_longjmp(png, 1);
}

static void on_warning(png_structp png, png_const_charp msg)
{
    (void)png;
    (void)msg; /* warnings (bad ancillary chunks and the like) are not errors: stay quiet */
}

/* libpng's output, as its own stdio writer but keeping errno for the message. */
static void write_data(png_structp png, png_bytep data, size_t len)
{
    if (fwrite(data, 1, len, (FILE *)png_get_io_ptr(png)) != len) {
        ((png_failure_t *)png_get_error_ptr(png))->write_errno = errno;
        png_error(png, "write failed");
    }
}

static void flush_data(png_structp png)
{
    if (fflush((FILE *)png_get_io_ptr(png)) != 0) {
        ((png_failure_t *)png_get_error_ptr(png))->write_errno = errno;
        png_error(png, "flush failed");
    }
}

/* The writer of both forms: zlib level and libpng's filter set. */
static prt_rc_t write_rgb8(const char *path, int width, int height, const uint8_t *rgb,
                           int level, int filters, prt_err_t *err)
{
    if (!path || !rgb) return prt_err_set(err, PRT_ERR_ARG, "prt_png_write_rgb8: NULL argument");
    if (width < 1 || height < 1 || width > PRT_PNG_MAX_SIDE || height > PRT_PNG_MAX_SIDE)
        return prt_err_set(err, PRT_ERR_ARG, "%s: bad size %d x %d", path, width, height);

    png_failure_t failure = {{0}, 0};
    png_structp png = NULL;
    png_infop info = NULL;
    volatile prt_rc_t rc = PRT_OK;
    FILE *f = fopen(path, "wb");
    if (!f) return prt_err_set(err, PRT_ERR_IO, "%s: cannot create: %s", path, strerror(errno));

    png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &failure, on_error, on_warning);
    if (png) info = png_create_info_struct(png);
    if (!png || !info) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
        goto fail;
    }
    if (setjmp(png_jmpbuf(png))) {
        /* With the arguments checked above, what libpng can still fail on is the writing. */
        if (failure.write_errno)
            rc = prt_err_set(err, PRT_ERR_IO, "%s: %s: %s", path, failure.msg,
                             strerror(failure.write_errno));
        else rc = prt_err_set(err, PRT_ERR_IO, "%s: %s", path, failure.msg);
        goto fail;
    }
    png_set_write_fn(png, f, write_data, flush_data);
    png_set_compression_level(png, level);
    png_set_filter(png, 0, filters);
    png_set_IHDR(png, info, (png_uint_32)width, (png_uint_32)height, 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < height; y++)
        png_write_row(png, rgb + (size_t)y * (size_t)width * 3);
    png_write_end(png, info);

fail:
    if (png) png_destroy_write_struct(&png, info ? &info : NULL);
    if (fclose(f) != 0 && rc == PRT_OK)
        rc = prt_err_set(err, PRT_ERR_IO, "%s: close: %s", path, strerror(errno));
    if (rc != PRT_OK) remove_partial(path);
    else prt_err_clear(err);
    return rc;
}

prt_rc_t prt_png_write_rgb8(const char *path, int width, int height, const uint8_t *rgb,
                            prt_err_t *err)
{
    /* Previews: zlib level 1 and the Up filter write a 1024 x 1024 render in 0.03 s instead of
     * 0.25 s (level 6, adaptive filters) for a file about a quarter larger. */
    return write_rgb8(path, width, height, rgb, 1, PNG_FILTER_UP, err);
}

prt_rc_t prt_png_write_rgb8_small(const char *path, int width, int height, const uint8_t *rgb,
                                  prt_err_t *err)
{
    return write_rgb8(path, width, height, rgb, 9, PNG_ALL_FILTERS, err);
}

/* Checks the signature at the start of f (PNG_SIG_SIZE bytes). */
static prt_rc_t check_signature(FILE *f, const char *path, prt_err_t *err)
{
    unsigned char sig[PNG_SIG_SIZE];
    size_t got = fread(sig, 1, sizeof sig, f);
    if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read: %s", path, strerror(errno));
    if (got == 0)
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: empty file, not a PNG image", path);
    if (got < sizeof sig || png_sig_cmp(sig, 0, sizeof sig) != 0)
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: not a PNG file (no signature)", path);
    return PRT_OK;
}

/* Reads the header after the signature into *w, *h and sets libpng's conversions to 8-bit RGB.
 * libpng's errors jump to the caller's setjmp. */
static prt_rc_t read_header_rgb8(png_structp png, png_infop info, FILE *f, const char *path,
                                 png_uint_32 *w, png_uint_32 *h, prt_err_t *err)
{
    png_init_io(png, f);
    png_set_sig_bytes(png, PNG_SIG_SIZE);
    png_set_user_limits(png, PNG_UINT_31_MAX, PNG_UINT_31_MAX); /* our own limit below */
    png_read_info(png, info);
    int bit_depth = 0, color_type = 0;
    png_get_IHDR(png, info, w, h, &bit_depth, &color_type, NULL, NULL, NULL);
    if (*w > PRT_PNG_MAX_SIDE || *h > PRT_PNG_MAX_SIDE)
        return prt_err_set(err, PRT_ERR_UNSUPPORTED, "%s: image of %lu x %lu pixels is larger "
                           "than this program accepts", path, (unsigned long)*w,
                           (unsigned long)*h);
    png_set_expand(png);      /* palette -> RGB, grey < 8 bits -> 8 bits, tRNS -> alpha */
    png_set_strip_16(png);    /* 16 bits -> the high byte */
    png_set_strip_alpha(png);
    if (!(color_type & PNG_COLOR_MASK_COLOR)) png_set_gray_to_rgb(png);
    png_set_interlace_handling(png);
    png_read_update_info(png, info);
    if (png_get_rowbytes(png, info) != (size_t)*w * 3)
        return prt_err_set(err, PRT_ERR_INTERNAL, "%s: unexpected row size after conversion",
                           path);
    return PRT_OK;
}

/* Reads the w x h pixels into a new *pixels through a new *rows, the caller's (volatile) so
 * that it frees them after a libpng error's jump to its setjmp. */
static prt_rc_t read_pixels(png_structp png, const char *path, png_uint_32 w, png_uint_32 h,
                            uint8_t *volatile *pixels, png_bytep *volatile *rows, prt_err_t *err)
{
    *pixels = malloc((size_t)w * h * 3);
    *rows = malloc((size_t)h * sizeof **rows);
    if (!*pixels || !*rows)
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for %lu x %lu pixels", path,
                           (unsigned long)w, (unsigned long)h);
    for (png_uint_32 y = 0; y < h; y++)
        (*rows)[y] = *pixels + (size_t)y * w * 3;
    png_read_image(png, *rows);
    png_read_end(png, NULL);
    return PRT_OK;
}

prt_rc_t prt_png_read_rgb8(const char *path, int *width, int *height, uint8_t **rgb,
                           prt_err_t *err)
{
    if (!path || !width || !height || !rgb)
        return prt_err_set(err, PRT_ERR_ARG, "prt_png_read_rgb8: NULL argument");
    *width = *height = 0;
    *rgb = NULL;

    png_failure_t failure = {{0}, 0};
    png_structp png = NULL;
    png_infop info = NULL;
    uint8_t *volatile pixels = NULL;
    png_bytep *volatile rows = NULL;
    volatile prt_rc_t rc = PRT_OK;
    png_uint_32 w = 0, h = 0;
    FILE *f = fopen(path, "rb");
    if (!f) return prt_err_set(err, PRT_ERR_IO, "%s: cannot open: %s", path, strerror(errno));

    rc = check_signature(f, path, err);
    if (rc != PRT_OK) goto fail;
    png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &failure, on_error, on_warning);
    if (png) info = png_create_info_struct(png);
    if (!png || !info) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
        goto fail;
    }
    if (setjmp(png_jmpbuf(png))) {
        rc = prt_err_set(err, PRT_ERR_FORMAT, "%s: %s", path, failure.msg);
        goto fail;
    }
    rc = read_header_rgb8(png, info, f, path, &w, &h, err);
    if (rc == PRT_OK) rc = read_pixels(png, path, w, h, &pixels, &rows, err);

fail:
    if (png) png_destroy_read_struct(&png, info ? &info : NULL, NULL);
    fclose(f);
    free(rows);
    if (rc != PRT_OK) {
        free(pixels);
        return rc;
    }
    *width = (int)w;
    *height = (int)h;
    *rgb = pixels;
    prt_err_clear(err);
    return PRT_OK;
}

/* The sRGB code of a linear value v in [0, 1], rounded to 8 bits. */
static uint8_t srgb8(double v)
{
    double s = v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
    return (uint8_t)(s * 255.0 + 0.5);
}

/* first[k]: the least double v in [0, 1] with srgb8(v) >= k, for k = 1 .. 255, found by
 * bisection on the bit patterns (which order non-negative doubles), so a look-up gives
 * srgb8's own answer for every input without calling pow. */
static double first[256];
static pthread_once_t first_once = PTHREAD_ONCE_INIT;

static void first_init(void)
{
    for (int k = 1; k < 256; k++) {
        uint64_t lo = 0, hi;
        double one = 1.0;
        memcpy(&hi, &one, sizeof hi); /* srgb8(1) = 255 >= k */
        while (lo < hi) {
            uint64_t mid = lo + (hi - lo) / 2;
            double v;
            memcpy(&v, &mid, sizeof v);
            if (srgb8(v) >= k) hi = mid;
            else lo = mid + 1;
        }
        memcpy(&first[k], &lo, sizeof lo);
    }
}

void prt_tonemap_srgb8(const float *rgb, size_t count, double exposure_ev, uint8_t *out)
{
    pthread_once(&first_once, first_init);
    const double scale = exp2(exposure_ev);
    for (size_t i = 0; i < 3 * count; i++) {
        double v = (double)rgb[i] * scale;
        if (!(v > 0)) v = 0; /* negatives and NaN */
        else if (v > 1) v = 1;
        int k = 0; /* the largest k with first[k] <= v (first[0] = 0) */
        for (int step = 128; step > 0; step >>= 1)
            if (k + step < 256 && first[k + step] <= v) k += step;
        out[i] = (uint8_t)k;
    }
}

double prt_tonemap_auto_ev(const float *rgb, size_t stride, const float *coverage, size_t count)
{
    double sum = 0; /* in pixel order: the same bits for any thread count */
    size_t n = 0;
    for (size_t i = 0; i < count; i++) {
        if (coverage && !(coverage[i] > 0.5f)) continue;
        const float *p = rgb + i * stride;
        double y = 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
        if (!(y > 0)) y = 0;
        else if (y > 1e300) y = 1e300;
        sum += log(PRT_TONEMAP_DELTA + y);
        n++;
    }
    if (!n) return 0;
    double ev = round(100 * (log2(PRT_TONEMAP_KEY) - sum / (double)n / log(2.0))) / 100;
    return ev < -64 ? -64 : ev > 64 ? 64 : ev;
}
