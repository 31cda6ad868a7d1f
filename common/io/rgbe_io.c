/* rgbe_io.c: Radiance RGBE reader: header, resolution line, flat and new-style run-length
 * scanlines, written from the format's description (Ward, "Real Pixels", Graphics Gems II,
 * and the Radiance file format notes). */
#include "rgbe_io.h"

#include "image_read.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The longest header line and the most header bytes accepted before the resolution line. */
#define HEADER_LINE_MAX 4096
#define HEADER_BYTES_MAX (1 << 20)

/* Reads one line (without its '\n') into buf (capacity cap). Returns 1 on a line, 0 at end of
 * file before any byte, -1 when the line is longer than cap - 1, -2 at end of file inside a
 * line (no '\n'). *used grows by the bytes consumed. */
static int read_line(FILE *f, char *buf, size_t cap, size_t *used)
{
    size_t n = 0;
    for (;;) {
        int c = getc(f);
        if (c == EOF) {
            buf[n] = '\0';
            return n == 0 ? 0 : -2;
        }
        (*used)++;
        if (c == '\n') {
            buf[n] = '\0';
            return 1;
        }
        if (n + 1 >= cap) return -1;
        buf[n++] = (char)c;
    }
}

/* Converts one RGBE pixel to float RGB. */
static void rgbe_to_float(const unsigned char *p, float *rgb)
{
    if (p[3] == 0) {
        rgb[0] = rgb[1] = rgb[2] = 0;
        return;
    }
    float f = ldexpf(1.0f, (int)p[3] - 136);
    rgb[0] = p[0] * f;
    rgb[1] = p[1] * f;
    rgb[2] = p[2] * f;
}

/* The error of a scanline that ends early: a read error, or the end of the file. */
static prt_rc_t scanline_short(FILE *f, const char *name, long y, prt_err_t *err)
{
    if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read error at scanline %ld", name, y);
    return prt_err_set(err, PRT_ERR_FORMAT, "%s: truncated at scanline %ld", name, y);
}

/* Reads the run-length encoded components of one scanline (after its 4-byte marker) into
 * line (4 * w bytes, pixel-interleaved). Returns PRT_OK or a coded error. */
static prt_rc_t read_rle_scanline(FILE *f, const char *name, long y, long w, unsigned char *line,
                                  prt_err_t *err)
{
    for (int c = 0; c < 4; c++) {
        long x = 0;
        while (x < w) {
            int count = getc(f);
            if (count == EOF) goto truncated;
            if (count > 128) {
                long run = count - 128;
                int value = getc(f);
                if (value == EOF) goto truncated;
                if (run > w - x)
                    return prt_err_set(err, PRT_ERR_FORMAT,
                                       "%s: scanline %ld: a run of %ld overruns the width %ld",
                                       name, y, run, w);
                for (long k = 0; k < run; k++) line[4 * (x + k) + c] = (unsigned char)value;
                x += run;
            } else {
                if (count == 0)
                    return prt_err_set(err, PRT_ERR_FORMAT,
                                       "%s: scanline %ld: a run of length 0", name, y);
                if (count > w - x)
                    return prt_err_set(err, PRT_ERR_FORMAT,
                                       "%s: scanline %ld: %d literal bytes overrun the width %ld",
                                       name, y, count, w);
                for (int k = 0; k < count; k++) {
                    int value = getc(f);
                    if (value == EOF) goto truncated;
                    line[4 * (x + k) + c] = (unsigned char)value;
                }
                x += count;
            }
        }
    }
    return PRT_OK;
truncated:
    return scanline_short(f, name, y, err);
}

/* The magic line, into buf (HEADER_LINE_MAX bytes); *used counts the bytes read. */
static prt_rc_t read_magic(FILE *f, const char *name, char *buf, size_t *used, prt_err_t *err)
{
    int got = read_line(f, buf, HEADER_LINE_MAX, used);
    int magic = strncmp(buf, "#?RADIANCE", 10) == 0 || strncmp(buf, "#?RGBE", 6) == 0;
    if (got == 1 && magic) return PRT_OK;
    if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read error", name);
    if (got == -2 && magic) return prt_err_set(err, PRT_ERR_FORMAT, "%s: truncated header", name);
    return prt_err_set(err, PRT_ERR_FORMAT,
                       "%s: not a Radiance RGBE file (no #?RADIANCE or #?RGBE first line)", name);
}

/* A FORMAT= line's value (after "FORMAT="): 32-bit_rle_rgbe, else an error. */
static prt_rc_t check_format(const char *fmt, const char *name, prt_err_t *err)
{
    size_t n = strlen(fmt);
    while (n > 0 && (fmt[n - 1] == ' ' || fmt[n - 1] == '\t' || fmt[n - 1] == '\r')) n--;
    if (n == 15 && strncmp(fmt, "32-bit_rle_rgbe", 15) == 0) return PRT_OK;
    if (n == 15 && strncmp(fmt, "32-bit_rle_xyze", 15) == 0)
        return prt_err_set(err, PRT_ERR_UNSUPPORTED,
                           "%s: FORMAT=32-bit_rle_xyze (XYZE) is not supported, "
                           "only 32-bit_rle_rgbe", name);
    return prt_err_set(err, PRT_ERR_FORMAT, "%s: unknown FORMAT=%.*s", name,
                       (int)(n > 64 ? 64 : n), fmt);
}

/* The header lines up to an empty one (buf and *used as read_magic's). */
static prt_rc_t read_header(FILE *f, const char *name, char *buf, size_t *used, prt_err_t *err)
{
    for (;;) {
        int got = read_line(f, buf, HEADER_LINE_MAX, used);
        if (got == -1)
            return prt_err_set(err, PRT_ERR_FORMAT, "%s: header line longer than %d bytes",
                               name, HEADER_LINE_MAX - 1);
        if (got != 1) {
            if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read error in header", name);
            return prt_err_set(err, PRT_ERR_FORMAT, "%s: truncated header (no empty line)", name);
        }
        if (*used > HEADER_BYTES_MAX)
            return prt_err_set(err, PRT_ERR_FORMAT, "%s: header longer than %d bytes", name,
                               HEADER_BYTES_MAX);
        if (buf[0] == '\0') return PRT_OK;
        if (strncmp(buf, "FORMAT=", 7) == 0) {
            prt_rc_t rc = check_format(buf + 7, name, err);
            if (rc != PRT_OK) return rc;
        }
    }
}

/* The resolution line (buf and *used as read_magic's): *w, *h and *flip (rows stored
 * bottom to top). */
static prt_rc_t read_resolution(FILE *f, const char *name, char *buf, size_t *used, long *w,
                                long *h, int *flip, prt_err_t *err)
{
    int got = read_line(f, buf, HEADER_LINE_MAX, used);
    if (got != 1) {
        if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read error", name);
        if (got == -1)
            return prt_err_set(err, PRT_ERR_FORMAT, "%s: bad resolution line (too long)", name);
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: truncated header (no resolution line)", name);
    }
    char axis1[3], axis2[3], num1[32], num2[32];
    int consumed = -1;
    if (sscanf(buf, "%2s %31s %2s %31s %n", axis1, num1, axis2, num2, &consumed) != 4 ||
        consumed < 0 || buf[consumed] != '\0' || strlen(axis1) != 2 || strlen(axis2) != 2 ||
        (axis1[0] != '+' && axis1[0] != '-') || (axis2[0] != '+' && axis2[0] != '-') ||
        (axis1[1] != 'X' && axis1[1] != 'Y') || (axis2[1] != 'X' && axis2[1] != 'Y') ||
        axis1[1] == axis2[1])
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: bad resolution line \"%.64s\"", name, buf);
    if (!prt_image_parse_size(num1, h) || !prt_image_parse_size(num2, w))
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: bad size in resolution line \"%.64s\"",
                           name, buf);
    if (*h == 0 || *w == 0)
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: zero width or height in \"%.64s\"", name,
                           buf);
    if (!(axis1[1] == 'Y' && axis2[0] == '+' && axis2[1] == 'X'))
        return prt_err_set(err, PRT_ERR_UNSUPPORTED,
                           "%s: orientation \"%s H %s W\" is not supported (only -Y H +X W "
                           "and +Y H +X W)", name, axis1, axis2);
    *flip = axis1[0] == '+'; /* +Y: the first row stored is the bottom one */
    return PRT_OK;
}

/* Scanline y of width w, run-length encoded or flat, into line (4 * w bytes). */
static prt_rc_t read_scanline(FILE *f, const char *name, long y, long w, unsigned char *line,
                              prt_err_t *err)
{
    if (fread(line, 1, 4, f) != 4) return scanline_short(f, name, y, err);
    int rle_marker = line[0] == 2 && line[1] == 2 && !(line[2] & 0x80);
    if (rle_marker && w >= 8 && w <= 0x7fff) {
        long lw = ((long)line[2] << 8) | line[3];
        if (lw != w)
            return prt_err_set(err, PRT_ERR_FORMAT,
                               "%s: scanline %ld: run-length header gives width %ld, expected %ld",
                               name, y, lw, w);
        return read_rle_scanline(f, name, y, w, line, err);
    }
    if (w > 1 && fread(line + 4, 1, 4 * (size_t)(w - 1), f) != 4 * (size_t)(w - 1))
        return scanline_short(f, name, y, err);
    for (long x = 0; x < w; x++) {
        const unsigned char *p = line + 4 * x;
        if (p[0] == 1 && p[1] == 1 && p[2] == 1)
            return prt_err_set(err, PRT_ERR_UNSUPPORTED,
                               "%s: old-style run-length encoding (scanline %ld, pixel %ld) "
                               "is not supported", name, y, x);
    }
    return PRT_OK;
}

prt_rc_t prt_rgbe_read_stream(FILE *f, const char *name, prt_image_t *out, prt_err_t *err)
{
    unsigned char *line = NULL;
    char buf[HEADER_LINE_MAX];
    size_t used = 0;
    long w = 0, h = 0;
    int flip = 0;
    *out = (prt_image_t){0};
    if (!name) name = "(stream)";
    prt_rc_t rc = read_magic(f, name, buf, &used, err);
    if (rc == PRT_OK) rc = read_header(f, name, buf, &used, err);
    if (rc == PRT_OK) rc = read_resolution(f, name, buf, &used, &w, &h, &flip, err);
    if (rc == PRT_OK) rc = prt_image_start(out, name, w, h, 3, 4, &line, err);
    for (long y = 0; rc == PRT_OK && y < h; y++) {
        rc = read_scanline(f, name, y, w, line, err);
        if (rc != PRT_OK) break;
        long row = flip ? h - 1 - y : y;
        float *dst = out->pixels + 3 * (size_t)row * (size_t)w;
        for (long x = 0; x < w; x++) rgbe_to_float(line + 4 * x, dst + 3 * x);
    }
    free(line);
    if (rc != PRT_OK) prt_image_free(out);
    return rc;
}

prt_rc_t prt_rgbe_read(const char *path, prt_image_t *out, prt_err_t *err)
{
    return prt_image_read_path(path, prt_rgbe_read_stream, out, err);
}
