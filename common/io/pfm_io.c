/* pfm_io.c: Portable Float Map reader, written from the format's description (the PF/Pf
 * header of three whitespace-separated fields, then raw 32-bit floats bottom row first). */
#include "pfm_io.h"

#include "image_read.h"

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

static const char *const CHANNEL_NAMES[3] = {"R", "G", "B"};

/* What the header says. */
typedef struct pfm_header {
    int channels; /* 3 (PF) or 1 (Pf) */
    long w, h;    /* width and height, >= 1 */
    int little;   /* the data is little-endian (a negative scale) */
} pfm_header_t;

/* The magic and the three header fields into *hd. */
static prt_rc_t read_header(FILE *f, const char *name, pfm_header_t *hd, prt_err_t *err)
{
    int m0 = getc(f), m1 = getc(f), m2 = getc(f);
    if (m0 != 'P' || (m1 != 'F' && m1 != 'f') || m2 == EOF || !is_space(m2)) {
        if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read error", name);
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: not a PFM file (no PF or Pf magic)", name);
    }
    hd->channels = m1 == 'F' ? 3 : 1;
    char tw[TOKEN_MAX], th[TOKEN_MAX], ts[TOKEN_MAX];
    int g1 = read_token(f, tw), g2 = g1 == 1 ? read_token(f, th) : g1;
    int g3 = g2 == 1 ? read_token(f, ts) : g2;
    if (g3 != 1) {
        if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read error in header", name);
        if (g3 == -1) return prt_err_set(err, PRT_ERR_FORMAT, "%s: bad header (a field too long)", name);
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: truncated header", name);
    }
    if (!prt_image_parse_size(tw, &hd->w) || !prt_image_parse_size(th, &hd->h))
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: bad size \"%s %s\"", name, tw, th);
    if (hd->w == 0 || hd->h == 0)
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: zero width or height (%ld x %ld)", name,
                           hd->w, hd->h);
    errno = 0;
    char *end = NULL;
    double scale = strtod(ts, &end);
    if (*end != '\0' || end == ts || !isfinite(scale) || scale == 0)
        return prt_err_set(err, PRT_ERR_FORMAT,
                           "%s: bad scale \"%s\" (a non-zero number; its sign is the byte order)",
                           name, ts);
    hd->little = scale < 0;
    return PRT_OK;
}

/* Stored row r (of hd->h, bottom first) through the buffer row into out's pixels. */
static prt_rc_t read_row(FILE *f, const char *name, const pfm_header_t *hd, long r,
                         unsigned char *row, prt_image_t *out, prt_err_t *err)
{
    const size_t row_values = (size_t)hd->w * (size_t)hd->channels;
    if (fread(row, 1, 4 * row_values, f) != 4 * row_values) {
        if (ferror(f)) return prt_err_set(err, PRT_ERR_IO, "%s: read error in data", name);
        return prt_err_set(err, PRT_ERR_FORMAT, "%s: truncated data (%ld of %ld rows)", name, r,
                           hd->h);
    }
    const long y = hd->h - 1 - r; /* stored bottom row first */
    float *dst = out->pixels + (size_t)y * row_values;
    for (size_t k = 0; k < row_values; k++) {
        const unsigned char *b = row + 4 * k;
        uint32_t bits = hd->little
            ? (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24
            : (uint32_t)b[3] | (uint32_t)b[2] << 8 | (uint32_t)b[1] << 16 | (uint32_t)b[0] << 24;
        float v;
        memcpy(&v, &bits, sizeof v);
        if (!isfinite(v)) {
            long x = (long)(k / (size_t)hd->channels);
            const char *cn = hd->channels == 1 ? "Y" : CHANNEL_NAMES[k % 3];
            return prt_err_set(err, PRT_ERR_NUMERIC, "%s: pixel (%ld, %ld) channel %s is %s",
                               name, x, y, cn, isnan(v) ? "NaN" : "infinite");
        }
        dst[k] = v;
    }
    return PRT_OK;
}

prt_rc_t prt_pfm_read_stream(FILE *f, const char *name, prt_image_t *out, prt_err_t *err)
{
    unsigned char *row = NULL;
    pfm_header_t hd = {0};
    *out = (prt_image_t){0};
    if (!name) name = "(stream)";
    prt_rc_t rc = read_header(f, name, &hd, err);
    if (rc == PRT_OK)
        rc = prt_image_start(out, name, hd.w, hd.h, hd.channels, 4 * (size_t)hd.channels, &row,
                             err);
    for (long r = 0; rc == PRT_OK && r < hd.h; r++) rc = read_row(f, name, &hd, r, row, out, err);
    free(row);
    if (rc != PRT_OK) prt_image_free(out);
    return rc;
}

prt_rc_t prt_pfm_read(const char *path, prt_image_t *out, prt_err_t *err)
{
    return prt_image_read_path(path, prt_pfm_read_stream, out, err);
}
