/* pfm_io.c: Portable Float Map reader, written from the format's description (the PF/Pf
 * header of three whitespace-separated fields, then raw 32-bit floats bottom row first). */
#include "pfm_io.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define TOKEN_MAX 64

static int is_space(int c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }

/* Skips whitespace, then reads one token of non-whitespace characters into buf (capacity
 * TOKEN_MAX), consuming the single whitespace character after it. Returns 1 on a token,
 * 0 at end of file (before or inside the token), -1 when the token is too long. */
static int read_token(FILE *f, char *buf)
{
    int c;
    do c = getc(f);
    while (c != EOF && is_space(c));
    size_t n = 0;
    while (c != EOF && !is_space(c)) {
        if (n + 1 >= TOKEN_MAX) return -1;
        buf[n++] = (char)c;
        c = getc(f);
    }
    buf[n] = '\0';
    return c == EOF ? 0 : 1; /* a token must be followed by whitespace */
}

/* Parses a size token: decimal digits only. Returns 1 and *v, or 0 (also on overflow). */
static int parse_size(const char *s, long *v)
{
    if (*s < '0' || *s > '9') return 0;
    errno = 0;
    char *end = NULL;
    long x = strtol(s, &end, 10);
    if (errno == ERANGE || *end != '\0') return 0;
    *v = x;
    return 1;
}

static const char *const CHANNEL_NAMES[3] = {"R", "G", "B"};

prt_rc_t prt_pfm_read_stream(FILE *f, const char *name, prt_image_t *out, prt_err_t *err)
{
    prt_rc_t rc = PRT_OK;
    unsigned char *row = NULL;
    *out = (prt_image_t){0};
    if (!name) name = "(stream)";

    int m0 = getc(f), m1 = getc(f), m2 = getc(f);
    if (m0 != 'P' || (m1 != 'F' && m1 != 'f') || m2 == EOF || !is_space(m2)) {
        if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read error", name);
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: not a PFM file (no PF or Pf magic)", name);
    }
    const int channels = m1 == 'F' ? 3 : 1;
    char tw[TOKEN_MAX], th[TOKEN_MAX], ts[TOKEN_MAX];
    int g1 = read_token(f, tw), g2 = g1 == 1 ? read_token(f, th) : g1;
    int g3 = g2 == 1 ? read_token(f, ts) : g2;
    if (g3 != 1) {
        if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read error in header", name);
        if (g3 == -1) return prt_err_set(err, PRT_ERR_FORMAT, "%s: bad header (a field too long)", name);
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: truncated header", name);
    }
    long w, h;
    if (!parse_size(tw, &w) || !parse_size(th, &h))
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: bad size \"%s %s\"", name, tw, th);
    if (w == 0 || h == 0)
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: zero width or height (%ld x %ld)", name, w, h);
    errno = 0;
    char *end = NULL;
    double scale = strtod(ts, &end);
    if (*end != '\0' || end == ts || !isfinite(scale) || scale == 0)
        return prt_err_set(err, PRT_ERR_FORMAT,
                           "%s: bad scale \"%s\" (a non-zero number; its sign is the byte order)",
                           name, ts);
    const int little = scale < 0;
    if (w > PRT_IMAGE_MAX_SIDE || h > PRT_IMAGE_MAX_SIDE ||
        (size_t)w * (size_t)h > PRT_IMAGE_MAX_PIXELS)
        return prt_err_set(err, PRT_ERR_UNSUPPORTED,
                           "%s: %ld x %ld pixels is larger than this reader accepts (%d a side, "
                           "%zu pixels)", name, w, h, PRT_IMAGE_MAX_SIDE, PRT_IMAGE_MAX_PIXELS);

    const size_t row_values = (size_t)w * (size_t)channels;
    row = malloc(4 * row_values);
    out->pixels = malloc(sizeof(float) * row_values * (size_t)h);
    if (!row || !out->pixels) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for %ld x %ld pixels", name, w, h);
        goto fail;
    }
    out->width = (int)w;
    out->height = (int)h;
    out->channels = channels;

    for (long r = 0; r < h; r++) {
        if (fread(row, 1, 4 * row_values, f) != 4 * row_values) {
            if (ferror(f)) rc = prt_err_set(err, PRT_ERR_IO, "%s: read error in data", name);
            else rc = prt_err_set(err, PRT_ERR_FORMAT,
                                  "%s: truncated data (%ld of %ld rows)", name, r, h);
            goto fail;
        }
        const long y = h - 1 - r; /* stored bottom row first */
        float *dst = out->pixels + (size_t)y * row_values;
        for (size_t k = 0; k < row_values; k++) {
            const unsigned char *b = row + 4 * k;
            uint32_t bits = little
                ? (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24
                : (uint32_t)b[3] | (uint32_t)b[2] << 8 | (uint32_t)b[1] << 16 | (uint32_t)b[0] << 24;
            float v;
            memcpy(&v, &bits, sizeof v);
            if (!isfinite(v)) {
                long x = (long)(k / (size_t)channels);
                const char *cn = channels == 1 ? "Y" : CHANNEL_NAMES[k % 3];
                rc = prt_err_set(err, PRT_ERR_NUMERIC, "%s: pixel (%ld, %ld) channel %s is %s",
                                 name, x, y, cn, isnan(v) ? "NaN" : "infinite");
                goto fail;
            }
            dst[k] = v;
        }
    }
    free(row);
    return PRT_OK;
fail:
    free(row);
    prt_image_free(out);
    return rc;
}

prt_rc_t prt_pfm_read(const char *path, prt_image_t *out, prt_err_t *err)
{
    *out = (prt_image_t){0};
    if (!path) return prt_err_set(err, PRT_ERR_ARG, "no path given");
    FILE *f = fopen(path, "rb");
    if (!f) return prt_err_set(err, PRT_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
    prt_rc_t rc = prt_pfm_read_stream(f, path, out, err);
    fclose(f);
    return rc;
}
