/* envmap.c: environment maps: an image, a mapping from directions to image coordinates,
 * a rotation, bilinear sampling and SH projection. A new mapping adds a case to
 * mapping_known, map_coords, local_pixel_dir, prt_envmap_pixel_used and the weights of
 * prt_envmap_sample. */
#include "envmap.h"

#include "pfm_io.h"
#include "project.h"
#include "rgbe_io.h"
#include "sh_rotate.h"

#include <assert.h>
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* Interpolation weights this close to 0 or 1 are snapped, so that sampling at a pixel
 * centre, whose coordinates carry rounding from the trigonometry, is exact. */
static const double SNAP = 1e-9;

struct prt_envmap {
    prt_env_mapping_t mapping; /* how directions map to image coordinates */
    prt_image_t image;         /* owned pixels: 1 (grey), 3 or 4 channels (alpha unused) */
    int rotated;               /* 0: rot is the identity and is skipped */
    double rot[9];             /* R, row-major: world direction = R * map-frame direction */
    size_t clamped;            /* negative values set to 0 by prt_envmap_load */
    int black;                 /* 1: prt_envmap_load found no colour value above 0 */
};

static int mapping_known(prt_env_mapping_t mapping)
{
    switch (mapping) {
    case PRT_ENV_LATLONG: return 1;
    case PRT_ENV_PROBE: return 1;
    }
    return 0;
}

static void set_identity(double r[9])
{
    for (int i = 0; i < 9; i++) r[i] = i % 4 == 0;
}

prt_envmap_t *prt_envmap_from_image(prt_image_t *img, prt_env_mapping_t mapping)
{
    assert(img);
    prt_envmap_t *self = NULL;
    if (!img->pixels || img->width < 1 || img->height < 1 ||
        (img->channels != 1 && img->channels != 3 && img->channels != 4) ||
        !mapping_known(mapping) || (mapping == PRT_ENV_PROBE && img->width != img->height))
        goto fail;
    self = calloc(1, sizeof *self);
    if (!self) goto fail;
    self->mapping = mapping;
    set_identity(self->rot);
    self->image = *img;
    *img = (prt_image_t){0};
    return self;
fail:
    prt_image_free(img);
    return NULL;
}

prt_rc_t prt_envmap_sniff(const char *path, prt_env_format_t *out, prt_err_t *err)
{
    assert(out);
    *out = PRT_ENV_FORMAT_UNKNOWN;
    if (!path) return prt_err_set(err, PRT_ERR_ARG, "no path given");
    FILE *f = fopen(path, "rb");
    if (!f) return prt_err_set(err, PRT_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
    unsigned char b[4] = {0};
    size_t n = fread(b, 1, sizeof b, f);
    int bad = ferror(f);
    fclose(f);
    if (bad) return prt_err_set(err, PRT_ERR_IO, "%s: read error", path);
    if (n == 4 && b[0] == 0x76 && b[1] == 0x2f && b[2] == 0x31 && b[3] == 0x01)
        *out = PRT_ENV_FORMAT_EXR;
    else if (n >= 2 && b[0] == '#' && b[1] == '?')
        *out = PRT_ENV_FORMAT_RGBE;
    else if (n >= 3 && b[0] == 'P' && (b[1] == 'F' || b[1] == 'f') &&
             (b[2] == ' ' || b[2] == '\n' || b[2] == '\r' || b[2] == '\t'))
        *out = PRT_ENV_FORMAT_PFM;
    return PRT_OK;
}

prt_rc_t prt_envmap_read_image(const char *path, prt_image_t *out, prt_err_t *err)
{
    assert(out);
    *out = (prt_image_t){0};
    prt_env_format_t fmt;
    prt_rc_t rc = prt_envmap_sniff(path, &fmt, err);
    if (rc != PRT_OK) return rc;
    switch (fmt) {
    case PRT_ENV_FORMAT_EXR: return prt_exr_read(path, out, err);
    case PRT_ENV_FORMAT_RGBE: return prt_rgbe_read(path, out, err);
    case PRT_ENV_FORMAT_PFM: return prt_pfm_read(path, out, err);
    case PRT_ENV_FORMAT_UNKNOWN: break;
    }
    return prt_err_set(err, PRT_ERR_FORMAT,
                       "%s: not an OpenEXR, Radiance (.hdr) or PFM file (unknown first bytes)",
                       path);
}

/* Refuses non-finite values and values above PRT_ENV_VALUE_MAX (naming the first) and sets
 * negative ones to 0, counting them; only the colour channels (an alpha channel is not
 * used). *any sets when a value above 0 is left. */
static prt_rc_t check_values(const char *path, prt_image_t *img, size_t *clamped, int *any,
                             prt_err_t *err)
{
    static const char *const names[3] = {"R", "G", "B"};
    const int nc = img->channels, used = nc == 1 ? 1 : 3;
    const size_t npix = (size_t)img->width * (size_t)img->height;
    size_t count = 0;
    for (size_t i = 0; i < npix; i++) {
        float *p = img->pixels + i * (size_t)nc;
        for (int c = 0; c < used; c++) {
            if (!isfinite(p[c]))
                return prt_err_set(err, PRT_ERR_NUMERIC, "%s: pixel (%zu, %zu) channel %s is %s",
                                   path, i % (size_t)img->width, i / (size_t)img->width,
                                   nc == 1 ? "Y" : names[c], isnan(p[c]) ? "NaN" : "infinite");
            if (p[c] > PRT_ENV_VALUE_MAX)
                return prt_err_set(err, PRT_ERR_NUMERIC,
                                   "%s: pixel (%zu, %zu) channel %s is %g, above the limit %g",
                                   path, i % (size_t)img->width, i / (size_t)img->width,
                                   nc == 1 ? "Y" : names[c], (double)p[c], PRT_ENV_VALUE_MAX);
            *any |= p[c] > 0;
            if (p[c] < 0) {
                p[c] = 0;
                count++;
            }
        }
    }
    *clamped = count;
    return PRT_OK;
}

prt_rc_t prt_envmap_load(const char *path, prt_env_mapping_t mapping, prt_envmap_t **out,
                         prt_err_t *err)
{
    assert(out);
    *out = NULL;
    prt_image_t img = {0};
    if (!mapping_known(mapping))
        return prt_err_set(err, PRT_ERR_ARG, "%s: unknown environment mapping %d",
                           path ? path : "(null)", (int)mapping);
    prt_rc_t rc = prt_envmap_read_image(path, &img, err);
    if (rc != PRT_OK) return rc;
    size_t clamped = 0;
    int any = 0;
    rc = check_values(path, &img, &clamped, &any, err);
    if (rc != PRT_OK) goto fail;
    if (mapping == PRT_ENV_PROBE && img.width != img.height) {
        rc = prt_err_set(err, PRT_ERR_UNSUPPORTED,
                         "%s: a probe (angular) map must be square, this one is %d x %d", path,
                         img.width, img.height);
        goto fail;
    }
    *out = prt_envmap_from_image(&img, mapping);
    if (!*out) return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
    (*out)->clamped = clamped;
    (*out)->black = !any;
    return PRT_OK;
fail:
    prt_image_free(&img);
    return rc;
}

prt_rc_t prt_envmap_parse_mapping(const char *name, prt_env_mapping_t *out, prt_err_t *err)
{
    if (name && strcmp(name, "latlong") == 0) *out = PRT_ENV_LATLONG;
    else if (name && strcmp(name, "probe") == 0) *out = PRT_ENV_PROBE;
    else
        return prt_err_set(err, PRT_ERR_ARG,
                           "unknown environment mapping \"%s\" (latlong or probe)",
                           name ? name : "(null)");
    return PRT_OK;
}

const char *prt_envmap_mapping_name(prt_env_mapping_t mapping)
{
    switch (mapping) {
    case PRT_ENV_LATLONG: return "latlong";
    case PRT_ENV_PROBE: return "probe";
    }
    return "unknown";
}

void prt_envmap_destroy(prt_envmap_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_image_free(&(*self_p)->image);
    free(*self_p);
    *self_p = NULL;
}

int prt_envmap_width(const prt_envmap_t *self) { return self->image.width; }
int prt_envmap_height(const prt_envmap_t *self) { return self->image.height; }
prt_env_mapping_t prt_envmap_mapping(const prt_envmap_t *self) { return self->mapping; }
size_t prt_envmap_clamped_count(const prt_envmap_t *self) { return self->clamped; }
int prt_envmap_black(const prt_envmap_t *self) { return self->black; }

/* ---- rotation ---- */

/* sin and cos of an angle in degrees, exact at multiples of 90. */
static void sincos_deg(double deg, double *s, double *c)
{
    double r = fmod(deg, 360.0);
    if (r < 0) r += 360.0;
    if (r == 0) *s = 0, *c = 1;
    else if (r == 90) *s = 1, *c = 0;
    else if (r == 180) *s = 0, *c = -1;
    else if (r == 270) *s = -1, *c = 0;
    else *s = sin(r * (PI / 180)), *c = cos(r * (PI / 180));
}

/* c = a b for row-major 3 x 3 matrices (c may not alias a or b). */
static void matmul3(const double a[9], const double b[9], double c[9])
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            c[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
}

void prt_envmap_set_rotation(prt_envmap_t *self, double yaw_deg, double pitch_deg,
                             double roll_deg)
{
    assert(self && isfinite(yaw_deg) && isfinite(pitch_deg) && isfinite(roll_deg));
    double sy, cy, sp, cp, sr, cr;
    sincos_deg(yaw_deg, &sy, &cy);
    sincos_deg(pitch_deg, &sp, &cp);
    sincos_deg(roll_deg, &sr, &cr);
    const double rz[9] = {cy, -sy, 0, sy, cy, 0, 0, 0, 1};
    const double ry[9] = {cp, 0, sp, 0, 1, 0, -sp, 0, cp};
    const double rx[9] = {1, 0, 0, 0, cr, -sr, 0, sr, cr};
    double t[9];
    matmul3(rz, ry, t);
    matmul3(t, rx, self->rot);
    self->rotated = 0;
    for (int i = 0; i < 9; i++) self->rotated |= self->rot[i] != (i % 4 == 0); /* -0 == 0 */
    if (!self->rotated) set_identity(self->rot); /* no -0 entries */
}

void prt_envmap_rotation(const prt_envmap_t *self, double r[9])
{
    memcpy(r, self->rot, sizeof self->rot);
}

prt_rc_t prt_envmap_parse_rotation(const char *text, double ypr_deg[3], prt_err_t *err)
{
    double v[3] = {0, 0, 0};
    if (!text) return prt_err_set(err, PRT_ERR_ARG, "no rotation given (yaw,pitch,roll)");
    const char *s = text;
    int k = 0;
    for (;;) {
        char *end = NULL;
        double x = strtod(s, &end);
        if (end == s || !isfinite(x)) goto bad;
        v[k++] = x;
        s = end;
        while (*s == ' ' || *s == '\t') s++;
        if (*s == '\0') break;
        if (*s != ',' || k == 3) goto bad;
        s++;
    }
    memcpy(ypr_deg, v, sizeof v);
    return PRT_OK;
bad:
    return prt_err_set(err, PRT_ERR_ARG,
                       "bad rotation \"%.100s\": want yaw,pitch,roll in degrees (1 to 3 "
                       "finite numbers)", text);
}

/* ---- mappings ---- */

void prt_envmap_latlong_dir(int width, int height, double u, double v, double dir[3])
{
    double p = PI - 2 * PI * u / width, t = PI * v / height;
    double st = sin(t);
    dir[0] = st * cos(p);
    dir[1] = st * sin(p);
    dir[2] = cos(t);
}

void prt_envmap_latlong_coords(int width, int height, const double dir[3], double *u, double *v)
{
    double x = dir[0], y = dir[1], z = dir[2];
    if (!isfinite(x) || !isfinite(y) || !isfinite(z)) x = y = 0, z = 1;
    /* atan2 of (sin t, cos t) is well conditioned at the poles, unlike acos(z). */
    double t = atan2(hypot(x, y), z);
    if (x == 0 && y == 0 && z == 0) t = 0;
    double p = atan2(y, x); /* in [-pi, pi] */
    double uu = (PI - p) * width / (2 * PI);
    if (uu >= width) uu -= width; /* p = -pi: the left edge, where the columns wrap */
    *u = uu;
    *v = t * height / PI;
}

/* The probe frame (a, b, c) and the world: world = (c, -a, b), so a = -world y,
 * b = world z, c = world x. */
void prt_envmap_probe_dir(int size, double u, double v, double dir[3])
{
    double X = 2 * u / size - 1, Y = 1 - 2 * v / size;
    double rho = hypot(X, Y);
    if (rho > 1) X /= rho, Y /= rho, rho = 1;
    double da = 0, db = 0, dc = 1;
    if (rho > 0) {
        double th = PI * rho, k = sin(th) / rho;
        da = X * k, db = Y * k, dc = cos(th);
    }
    dir[0] = dc;
    dir[1] = -da;
    dir[2] = db;
}

void prt_envmap_probe_coords(int size, const double dir[3], double *u, double *v)
{
    double x = dir[0], y = dir[1], z = dir[2];
    if (!isfinite(x) || !isfinite(y) || !isfinite(z) || (x == 0 && y == 0 && z == 0))
        x = y = 0, z = 1;
    double da = -y, db = z, dc = x;
    double s = hypot(da, db);
    double X = 0, Y = 0;
    if (s > 0) {
        double rho = atan2(s, dc) / PI; /* the angle from +c over pi, well conditioned */
        X = da / s * rho, Y = db / s * rho;
    } else if (dc < 0) {
        X = 1; /* -c is the whole rim: its rightmost point */
    }
    *u = (X + 1) * size / 2;
    *v = (1 - Y) * size / 2;
}

/* Image coordinates of a map-frame direction under the map's mapping. */
static void map_coords(const prt_envmap_t *self, const double dir[3], double *u, double *v)
{
    switch (self->mapping) {
    case PRT_ENV_LATLONG:
        prt_envmap_latlong_coords(self->image.width, self->image.height, dir, u, v);
        return;
    case PRT_ENV_PROBE:
        prt_envmap_probe_coords(self->image.width, dir, u, v);
        return;
    }
    *u = *v = 0; /* unreachable: the mapping was checked at creation */
}

/* Map-frame direction of the centre of pixel (x, y). */
static void local_pixel_dir(const prt_envmap_t *self, int x, int y, double dir[3])
{
    switch (self->mapping) {
    case PRT_ENV_LATLONG:
        prt_envmap_latlong_dir(self->image.width, self->image.height, x + 0.5, y + 0.5, dir);
        return;
    case PRT_ENV_PROBE:
        prt_envmap_probe_dir(self->image.width, x + 0.5, y + 0.5, dir);
        return;
    }
    dir[0] = dir[1] = 0, dir[2] = 1; /* unreachable */
}

/* Whether a probe pixel's centre lies inside the disc. */
static int probe_used(long size, long x, long y)
{
    double X = (2.0 * x + 1) / size - 1, Y = 1 - (2.0 * y + 1) / size;
    return X * X + Y * Y <= 1;
}

int prt_envmap_pixel_used(const prt_envmap_t *self, int x, int y)
{
    assert(x >= 0 && x < self->image.width && y >= 0 && y < self->image.height);
    return self->mapping != PRT_ENV_PROBE || probe_used(self->image.width, x, y);
}

/* out = R v, or R^T v with transpose. */
static void rotate(const double r[9], int transpose, const double v[3], double out[3])
{
    for (int i = 0; i < 3; i++)
        out[i] = transpose ? r[i] * v[0] + r[3 + i] * v[1] + r[6 + i] * v[2]
                           : r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2];
}

void prt_envmap_pixel_dir(const prt_envmap_t *self, int x, int y, double dir[3])
{
    assert(x >= 0 && x < self->image.width && y >= 0 && y < self->image.height);
    if (!self->rotated) {
        local_pixel_dir(self, x, y, dir);
        return;
    }
    double d[3];
    local_pixel_dir(self, x, y, d);
    rotate(self->rot, 0, d, dir);
}

/* ---- sampling ---- */

/* Splits a continuous coordinate c (pixel centres at integers) into a cell index and a
 * weight in [0, 1), snapping weights next to 0 or 1. */
static void split(double c, long *i, double *f)
{
    double fl = floor(c);
    double fr = c - fl;
    if (fr < SNAP) fr = 0;
    else if (fr > 1 - SNAP) fr = 0, fl += 1;
    *i = (long)fl;
    *f = fr;
}

static long clampl(long v, long lo, long hi) { return v < lo ? lo : v > hi ? hi : v; }

/* Image coordinates of world direction dir (zero or non-finite: +z), the rotation undone. */
static void world_coords(const prt_envmap_t *self, const double dir[3], double *u, double *v)
{
    double d[3] = {dir[0], dir[1], dir[2]};
    if (!isfinite(d[0]) || !isfinite(d[1]) || !isfinite(d[2]) ||
        (d[0] == 0 && d[1] == 0 && d[2] == 0))
        d[0] = d[1] = 0, d[2] = 1; /* world +z */
    if (self->rotated) {
        double l[3];
        rotate(self->rot, 1, d, l);
        memcpy(d, l, sizeof d);
    }
    map_coords(self, d, u, v);
}

void prt_envmap_sample(const prt_envmap_t *self, const double dir[3], float rgb[3])
{
    const prt_image_t *im = &self->image;
    const long w = im->width, h = im->height;
    double u, v;
    world_coords(self, dir, &u, &v);
    long x0, y0;
    double fx, fy;
    split(u - 0.5, &x0, &fx);
    split(v - 0.5, &y0, &fy);
    long x1 = x0 + 1, y1 = y0 + 1;
    double w00 = (1 - fx) * (1 - fy), w01 = fx * (1 - fy);
    double w10 = (1 - fx) * fy, w11 = fx * fy;
    if (self->mapping == PRT_ENV_PROBE) {
        x0 = clampl(x0, 0, w - 1), x1 = clampl(x1, 0, w - 1);
        y0 = clampl(y0, 0, h - 1), y1 = clampl(y1, 0, h - 1);
        /* Only pixels inside the disc count; renormalise near the rim. */
        if (!probe_used(w, x0, y0)) w00 = 0;
        if (!probe_used(w, x1, y0)) w01 = 0;
        if (!probe_used(w, x0, y1)) w10 = 0;
        if (!probe_used(w, x1, y1)) w11 = 0;
        double sum = w00 + w01 + w10 + w11;
        if (sum > 0 && sum != 1) {
            w00 /= sum, w01 /= sum, w10 /= sum, w11 /= sum;
        } else if (sum == 0) { /* not seen for points inside the disc; stays defined */
            x0 = x1 = clampl((long)floor(u), 0, w - 1);
            y0 = y1 = clampl((long)floor(v), 0, h - 1);
            w00 = 1, w01 = w10 = w11 = 0;
        }
    } else {
        /* u in [0, W), so x0 in [-1, W-1]; v in [0, H], so y0 in [-1, H]. */
        x0 = (x0 % w + w) % w;
        x1 = (x1 % w + w) % w;
        y0 = clampl(y0, 0, h - 1), y1 = clampl(y1, 0, h - 1);
    }

    const int nc = im->channels;
    const float *p00 = im->pixels + ((size_t)y0 * (size_t)w + (size_t)x0) * (size_t)nc;
    const float *p01 = im->pixels + ((size_t)y0 * (size_t)w + (size_t)x1) * (size_t)nc;
    const float *p10 = im->pixels + ((size_t)y1 * (size_t)w + (size_t)x0) * (size_t)nc;
    const float *p11 = im->pixels + ((size_t)y1 * (size_t)w + (size_t)x1) * (size_t)nc;
    for (int c = 0; c < 3; c++) {
        int k = nc == 1 ? 0 : c;
        double s = w00 * p00[k] + w01 * p01[k] + w10 * p10[k] + w11 * p11[k];
        rgb[c] = (float)s;
    }
}

void prt_envmap_texel(const prt_envmap_t *self, int x, int y, float rgb[3])
{
    const prt_image_t *im = &self->image;
    assert(x >= 0 && x < im->width && y >= 0 && y < im->height);
    const int nc = im->channels;
    const float *p = im->pixels + ((size_t)y * (size_t)im->width + (size_t)x) * (size_t)nc;
    for (int c = 0; c < 3; c++) rgb[c] = p[nc == 1 ? 0 : c];
}

void prt_envmap_sample_nearest(const prt_envmap_t *self, const double dir[3], float rgb[3])
{
    const prt_image_t *im = &self->image;
    const long w = im->width, h = im->height;
    double u, v;
    world_coords(self, dir, &u, &v);
    long x = clampl((long)floor(u), 0, w - 1), y = clampl((long)floor(v), 0, h - 1);
    if (self->mapping == PRT_ENV_PROBE && !probe_used(w, x, y)) { /* on the rim's edge */
        prt_envmap_sample(self, dir, rgb);
        return;
    }
    const int nc = im->channels;
    const float *p = im->pixels + ((size_t)y * (size_t)w + (size_t)x) * (size_t)nc;
    for (int c = 0; c < 3; c++) rgb[c] = p[nc == 1 ? 0 : c];
}

double prt_envmap_luminance(const prt_envmap_t *self, const double dir[3])
{
    float rgb[3];
    prt_envmap_sample(self, dir, rgb);
    return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2];
}

/* ---- projection ---- */

/* Projects the channel planes values (3 planes of s->count, or 1 for a grey map) into
 * coeffs (3 x (L+1)^2, channel-major). */
static prt_rc_t project_channels(int L, const prt_samples_t *s, const double *values, int grey,
                                 prt_env_project_method_t method, double *coeffs, prt_err_t *err)
{
    const size_t N = prt_sh_count(L), M = s->count;
    for (int c = 0; c < (grey ? 1 : 3); c++) {
        prt_rc_t rc = method == PRT_ENV_PROJECT_QUAD
                          ? prt_project_quad(L, s, values + c * M, coeffs + c * N, err)
                          : prt_project_lsq(L, s, values + c * M, coeffs + c * N, err);
        if (rc != PRT_OK) return rc;
    }
    if (grey) {
        memcpy(coeffs + N, coeffs, N * sizeof *coeffs);
        memcpy(coeffs + 2 * N, coeffs, N * sizeof *coeffs);
    }
    return PRT_OK;
}

/* Fills values (3 planes of s->count doubles; the first only for a grey map) by sampling. */
static void sample_planes(const prt_envmap_t *self, const prt_samples_t *s, double *values)
{
    const size_t M = s->count;
    const int grey = self->image.channels == 1;
    for (size_t j = 0; j < M; j++) {
        float rgb[3];
        prt_envmap_sample(self, s->dirs + 3 * j, rgb);
        values[j] = rgb[0];
        if (!grey) values[M + j] = rgb[1], values[2 * M + j] = rgb[2];
    }
}

static prt_rc_t check_degree(int L, prt_err_t *err)
{
    if (L < 0 || L > PRT_SH_MAX_DEGREE)
        return prt_err_set(err, PRT_ERR_ARG, "SH degree %d outside 0 .. %d", L, PRT_SH_MAX_DEGREE);
    return PRT_OK;
}

prt_rc_t prt_envmap_project(const prt_envmap_t *self, int L, const prt_samples_t *samples,
                            prt_env_project_method_t method, double *coeffs, prt_err_t *err)
{
    assert(self && coeffs);
    if (method != PRT_ENV_PROJECT_QUAD && method != PRT_ENV_PROJECT_LSQ)
        return prt_err_set(err, PRT_ERR_ARG, "unknown projection method %d", (int)method);
    prt_rc_t rc = check_degree(L, err);
    if (rc != PRT_OK) return rc;
    if (!samples || samples->count == 0)
        return prt_err_set(err, PRT_ERR_ARG, "empty sampling pattern");
    const size_t M = samples->count;
    if (M > SIZE_MAX / (3 * sizeof(double)))
        return prt_err_set(err, PRT_ERR_NOMEM, "pattern of %zu directions too large", M);
    const int grey = self->image.channels == 1;
    double *values = malloc((grey ? 1 : 3) * M * sizeof *values);
    if (!values) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu samples", M);
    sample_planes(self, samples, values);
    rc = project_channels(L, samples, values, grey, method, coeffs, err);
    free(values);
    return rc;
}

/* Whether prt_envmap_project_samples uses the map's own pixel grid at degree L. */
static int uses_pixel_grid(const prt_envmap_t *self, int L)
{
    const long need = 2 * ((long)L + 1);
    return self->mapping == PRT_ENV_LATLONG && self->image.width >= need &&
           self->image.height >= need;
}

/* The map's pixel grid as a pattern (uses_pixel_grid), its directions turned by the map's
 * rotation when turn is set, else in the map's own frame (rows then rings of equal cos t). */
static prt_rc_t pixel_grid_samples(const prt_envmap_t *self, int turn, prt_samples_t *out,
                                   prt_err_t *err)
{
    const int W = self->image.width, H = self->image.height;
    const size_t count = (size_t)W * (size_t)H; /* <= 2^27 pixels (the readers' limit) */
    double *cosp = malloc((size_t)W * 2 * sizeof *cosp);
    out->dirs = malloc(3 * count * sizeof *out->dirs);
    out->weights = malloc(count * sizeof *out->weights);
    if (!cosp || !out->dirs || !out->weights) {
        free(cosp);
        prt_samples_free(out);
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu directions", count);
    }
    double *sinp = cosp + W;
    for (int x = 0; x < W; x++) { /* as prt_envmap_latlong_dir, so the same directions */
        double p = PI - 2 * PI * (x + 0.5) / W;
        cosp[x] = cos(p), sinp[x] = sin(p);
    }
    out->count = count;
    for (int y = 0; y < H; y++) {
        const double t = PI * (y + 0.5) / H, st = sin(t), ct = cos(t);
        const double area = 2 * PI / W * (cos(PI * y / H) - cos(PI * (y + 1) / H));
        for (int x = 0; x < W; x++) {
            const size_t j = (size_t)y * (size_t)W + (size_t)x;
            double d[3] = {st * cosp[x], st * sinp[x], ct};
            if (turn) rotate(self->rot, 0, d, out->dirs + 3 * j);
            else memcpy(out->dirs + 3 * j, d, sizeof d);
            out->weights[j] = area;
        }
    }
    free(cosp);
    return PRT_OK;
}

prt_rc_t prt_envmap_project_samples(const prt_envmap_t *self, int L, prt_samples_t *out,
                                    prt_err_t *err)
{
    assert(self && out);
    *out = (prt_samples_t){0};
    prt_rc_t rc = check_degree(L, err);
    if (rc != PRT_OK) return rc;
    if (!uses_pixel_grid(self, L)) {
        const int W = self->image.width, H = self->image.height;
        size_t n = (size_t)(self->mapping == PRT_ENV_LATLONG ? H : W);
        if (n < (size_t)L + 1) n = (size_t)L + 1;
        return prt_samples_gauss_product(n, 2 * n, out, err);
    }
    return pixel_grid_samples(self, self->rotated, out, err);
}

/* On the pixel grid, a rotation is applied to the coefficients of the unrotated map:
 * Y_lm(R d) = sum_m' D^l_{m m'} Y_lm'(d) at every d (sh_rotate.h), so the quadrature over
 * the turned pixel centres R d_j equals D times the quadrature over d_j, whose rows are
 * rings (one Legendre evaluation a row), up to rounding. Above PRT_SH_ROTATE_MAX_DEGREE the
 * turned grid is projected directly. */
prt_rc_t prt_envmap_project_auto(const prt_envmap_t *self, int L, double *coeffs,
                                 prt_err_t *err)
{
    assert(self && coeffs);
    prt_samples_t s = {0};
    double *values = NULL;
    prt_sh_rotation_t *rotation = NULL;
    prt_rc_t rc = check_degree(L, err);
    if (rc != PRT_OK) return rc;
    const int grid = uses_pixel_grid(self, L);
    const int turn_coeffs = grid && self->rotated && L <= PRT_SH_ROTATE_MAX_DEGREE;
    if (turn_coeffs) {
        prt_err_t rerr = {0};
        rotation = prt_sh_rotation_new(L, self->rot, &rerr);
        if (!rotation) { /* out of memory: R is a rotation and L in range */
            rc = prt_err_set(err, rerr.rc, "%s", rerr.msg);
            goto done;
        }
        rc = pixel_grid_samples(self, 0, &s, err);
    } else {
        rc = prt_envmap_project_samples(self, L, &s, err);
    }
    if (rc != PRT_OK) goto done;
    const int grey = self->image.channels == 1;
    const size_t M = s.count;
    values = malloc((grey ? 1 : 3) * M * sizeof *values);
    if (!values) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu samples", M);
        goto done;
    }
    if (grid) { /* the pixels themselves, in the grid's order */
        const int nc = self->image.channels;
        const float *px = self->image.pixels;
        for (size_t j = 0; j < M; j++) {
            const float *p = px + j * (size_t)nc;
            values[j] = p[0];
            if (!grey) values[M + j] = p[1], values[2 * M + j] = p[2];
        }
    } else {
        sample_planes(self, &s, values);
    }
    rc = project_channels(L, &s, values, grey, PRT_ENV_PROJECT_QUAD, coeffs, err);
    if (rc == PRT_OK && rotation) {
        const size_t N = prt_sh_count(L);
        for (int c = 0; c < 3; c++) /* in place; a grey map's equal channels stay equal */
            prt_sh_rotation_apply(rotation, L, coeffs + c * N, coeffs + c * N);
    }
done:
    prt_sh_rotation_destroy(&rotation);
    free(values);
    prt_samples_free(&s);
    return rc;
}
