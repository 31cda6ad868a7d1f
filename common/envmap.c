/* envmap.c: environment maps: an image, a mapping from directions to image coordinates,
 * and bilinear sampling. A new mapping adds a case to map_coords and pixel_dir. */
#include "envmap.h"

#include <assert.h>
#include <math.h>
#include <stdlib.h>

static const double PI = 3.14159265358979323846;

/* Interpolation weights this close to 0 or 1 are snapped, so that sampling at a pixel
 * centre, whose coordinates carry rounding from the trigonometry, is exact. */
static const double SNAP = 1e-9;

struct prt_envmap {
    prt_env_mapping_t mapping; /* how directions map to image coordinates */
    prt_image_t image;         /* owned pixels: 1 (grey), 3 or 4 channels (alpha unused) */
};

static int mapping_known(prt_env_mapping_t mapping)
{
    switch (mapping) {
    case PRT_ENV_LATLONG: return 1;
    }
    return 0;
}

prt_envmap_t *prt_envmap_from_image(prt_image_t *img, prt_env_mapping_t mapping)
{
    assert(img);
    prt_envmap_t *self = NULL;
    if (!img->pixels || img->width < 1 || img->height < 1 ||
        (img->channels != 1 && img->channels != 3 && img->channels != 4) ||
        !mapping_known(mapping))
        goto fail;
    self = calloc(1, sizeof *self);
    if (!self) goto fail;
    self->mapping = mapping;
    self->image = *img;
    *img = (prt_image_t){0};
    return self;
fail:
    prt_image_free(img);
    return NULL;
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
    prt_rc_t rc = prt_exr_read(path, &img, err);
    if (rc != PRT_OK) return rc;
    *out = prt_envmap_from_image(&img, mapping);
    if (!*out) return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
    return PRT_OK;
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

void prt_envmap_latlong_dir(int width, int height, double u, double v, double dir[3])
{
    double p = 2 * PI * u / width, t = PI * v / height;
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
    double p = atan2(y, x);
    if (p < 0) p += 2 * PI;
    double uu = p * width / (2 * PI);
    if (uu >= width) uu -= width; /* p rounded up to 2 pi */
    *u = uu;
    *v = t * height / PI;
}

/* Image coordinates of dir under the map's mapping. */
static void map_coords(const prt_envmap_t *self, const double dir[3], double *u, double *v)
{
    switch (self->mapping) {
    case PRT_ENV_LATLONG:
        prt_envmap_latlong_coords(self->image.width, self->image.height, dir, u, v);
        return;
    }
    *u = *v = 0; /* unreachable: the mapping was checked at creation */
}

void prt_envmap_pixel_dir(const prt_envmap_t *self, int x, int y, double dir[3])
{
    assert(x >= 0 && x < self->image.width && y >= 0 && y < self->image.height);
    switch (self->mapping) {
    case PRT_ENV_LATLONG:
        prt_envmap_latlong_dir(self->image.width, self->image.height, x + 0.5, y + 0.5, dir);
        return;
    }
}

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

void prt_envmap_sample(const prt_envmap_t *self, const double dir[3], float rgb[3])
{
    const prt_image_t *im = &self->image;
    const long w = im->width, h = im->height;
    double u, v;
    map_coords(self, dir, &u, &v);
    long x0, y0;
    double fx, fy;
    split(u - 0.5, &x0, &fx); /* u in [0, W), so x0 in [-1, W-1] */
    split(v - 0.5, &y0, &fy); /* v in [0, H], so y0 in [-1, H] */
    long x1 = x0 + 1;
    x0 = (x0 % w + w) % w;
    x1 = (x1 % w + w) % w;
    long y1 = y0 + 1;
    if (y0 < 0) y0 = 0;
    if (y0 > h - 1) y0 = h - 1;
    if (y1 < 0) y1 = 0;
    if (y1 > h - 1) y1 = h - 1;

    const int nc = im->channels;
    const float *p00 = im->pixels + ((size_t)y0 * (size_t)w + (size_t)x0) * (size_t)nc;
    const float *p01 = im->pixels + ((size_t)y0 * (size_t)w + (size_t)x1) * (size_t)nc;
    const float *p10 = im->pixels + ((size_t)y1 * (size_t)w + (size_t)x0) * (size_t)nc;
    const float *p11 = im->pixels + ((size_t)y1 * (size_t)w + (size_t)x1) * (size_t)nc;
    const double w00 = (1 - fx) * (1 - fy), w01 = fx * (1 - fy);
    const double w10 = (1 - fx) * fy, w11 = fx * fy;
    for (int c = 0; c < 3; c++) {
        int k = nc == 1 ? 0 : c;
        double s = w00 * p00[k] + w01 * p01[k] + w10 * p10[k] + w11 * p11[k];
        rgb[c] = (float)s;
    }
}

double prt_envmap_luminance(const prt_envmap_t *self, const double dir[3])
{
    float rgb[3];
    prt_envmap_sample(self, dir, rgb);
    return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2];
}
