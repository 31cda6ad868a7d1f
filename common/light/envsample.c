/* envsample.c: importance sampling of an environment map by luminance (envsample.h).
 *
 * Tables: p_pix[i], the probability of pixel i = y * W + x (weight / total, weight the
 * clamped Rec. 709 luminance of the stored pixel times the pixel's solid angle), drawn in
 * O(1) by Walker's alias table (Vose's construction): bin b = floor(u1 n) of the n pixels
 * keeps pixel b with probability q_b, else gives its alias, the fraction of u1 n deciding
 * and then reused as the horizontal position in the cell, u2 the vertical one (one or two
 * cache lines a draw, against a dozen for two CDF searches in a large map). Within the
 * drawn pixel:
 * - lat-long: (azimuth, cos t) uniform over the cell, so the density is exactly
 *   p_pix / cell_solid_angle (kept as a float: a relative 6e-8 off, irrelevant to MIS), cell_solid_angle = (2 pi / W)(cos(pi y/H) - cos(pi (y+1)/H));
 * - probe: a point uniform in the part of the cell's image square inside the disc (a point
 *   outside is redrawn from a hash of the numbers, deterministically), so the density with
 *   respect to solid angle is p_pix / area_in * (dA / dOmega) at the drawn point, with the
 *   exact Jacobian of the angular map, dOmega = (2/S)^2 pi^2 sin(theta) / theta dA (pixels),
 *   theta = pi rho the angle from the probe's centre direction. area_in is 1 for a pixel
 *   whose four corners lie inside the disc, else the cell's area inside the disc computed
 *   by a 1024-column midpoint rule (the same table serves draw and pdf, so the two agree).
 */
#include "envsample.h"

#include "rng.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* One bin of the alias table (Walker, Vose): bin i keeps pixel i with probability q, else
 * gives its alias. */
typedef struct envsample_cell {
    double q;       /* probability of keeping bin i, in [0, 1] */
    uint32_t alias; /* the other pixel of bin i */
} envsample_cell_t;

struct prt_envsample {
    const prt_envmap_t *env;   /* the map (not owned) */
    prt_env_mapping_t mapping; /* its mapping */
    int w, h;                  /* its size in pixels */
    double rot[9];             /* R, world = R * map frame */
    int uniform;               /* 1: black map, uniform directions on the sphere */
    double *p_pix;             /* w * h: probability of each pixel (while building) */
    envsample_cell_t *cells;   /* w * h: the alias table */
    float *dens;               /* w * h: each pixel's probability over its cell's solid angle
                                  (lat-long) or over its area inside the disc (probe, still to
                                  be divided by the Jacobian); float: 2 MB for a 1024 x 512
                                  map, so a random look-up mostly stays in cache */
    double *row_sa;            /* lat-long: h, solid angle of a cell of each row */
    double *cdf_row;           /* h + 1: the rows' cumulative probabilities, 0 .. 1 */
    double *cdf_col;           /* w * h: within each row, the cumulative probability of its
                                  pixels 0 .. x (the row's last 1), for the inversion draw */
    double *area_in;           /* probe: w * h, area (pixels) of the cell inside the disc */
    uint32_t *guide;           /* h * GUIDE: within each row, the first pixel whose
                                  cumulative probability passes k / GUIDE (k < GUIDE), so the
                                  inversion searches only between two of them */
    float *texels;             /* lat-long, not uniform: w * h records of 4 floats, the
                                  pixel's value (r, g, b) and its dens, for
                                  prt_envsample_lookup; NULL else */
};


/* Area (in pixel units) of pixel (x, y)'s cell inside the disc of an S x S probe. */
static double probe_area_in(int S, int x, int y)
{
    /* Normalised coordinates: X = 2u/S - 1, Y = 1 - 2v/S. */
    double X0 = 2.0 * x / S - 1, X1 = 2.0 * (x + 1) / S - 1;
    double Yt = 1 - 2.0 * y / S, Yb = 1 - 2.0 * (y + 1) / S; /* Yb < Yt */
    int inside = 1;
    double cx[2] = {X0, X1}, cy[2] = {Yb, Yt};
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++)
            if (cx[i] * cx[i] + cy[j] * cy[j] > 1) inside = 0;
    if (inside) return 1.0;
    const int n = 1024;
    double sum = 0;
    for (int k = 0; k < n; k++) {
        double X = X0 + (X1 - X0) * (k + 0.5) / n;
        double s2 = 1 - X * X;
        if (s2 <= 0) continue;
        double s = sqrt(s2);
        double lo = Yb > -s ? Yb : -s, hi = Yt < s ? Yt : s;
        if (hi > lo) sum += hi - lo;
    }
    /* sum * dX is the normalised area; a pixel is (2/S)^2 of it. */
    double area = sum * (X1 - X0) / n / ((X1 - X0) * (Yt - Yb));
    return area > 0 ? area : 0;
}

/* dOmega / dA for the probe at normalised radius rho (dA in pixel units, size S). */
static double probe_jacobian(int S, double rho)
{
    double th = PI * rho;
    double sinc = th > 1e-8 ? sin(th) / th : 1.0;
    double k = 2.0 / S;
    return k * k * PI * PI * sinc;
}

/* Allocates self's tables for its map's size and mapping, and for a lat-long map fills the
 * solid angle of a cell of each row. Returns 0, or -1 when out of memory. */
static int tables_alloc(prt_envsample_t *self)
{
    const int W = self->w, H = self->h;
    const size_t n = (size_t)W * (size_t)H;
    self->p_pix = malloc(n * sizeof *self->p_pix);
    self->cells = malloc(n * sizeof *self->cells);
    self->dens = malloc(n * sizeof *self->dens);
    self->cdf_row = malloc(((size_t)H + 1) * sizeof *self->cdf_row);
    self->cdf_col = malloc(n * sizeof *self->cdf_col);
    if (!self->p_pix || !self->cells || !self->dens || !self->cdf_row || !self->cdf_col)
        return -1;
    if (self->mapping == PRT_ENV_LATLONG) {
        self->row_sa = malloc((size_t)H * sizeof *self->row_sa);
        if (!self->row_sa) return -1;
        for (int y = 0; y < H; y++)
            self->row_sa[y] = (2 * PI / W) * (cos(PI * y / H) - cos(PI * (y + 1) / H));
    } else {
        self->area_in = malloc(n * sizeof *self->area_in);
        if (!self->area_in) return -1;
    }
    return 0;
}

/* The weight of pixel (x, y) = i: the luminance of the stored pixel (sampled at its centre)
 * times its solid angle, 0 for an unused pixel or one that is not positive. Fills the probe's
 * area_in[i] on the way. */
static double pixel_weight(prt_envsample_t *self, int x, int y, size_t i)
{
    const prt_envmap_t *env = self->env;
    const int W = self->w;
    int used = prt_envmap_pixel_used(env, x, y);
    if (self->area_in) self->area_in[i] = used ? probe_area_in(W, x, y) : 0;
    if (!used) return 0;
    double d[3];
    float rgb[3];
    prt_envmap_pixel_dir(env, x, y, d);
    prt_envmap_sample(env, d, rgb);
    double lum = 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2];
    if (!(lum > 0) || !isfinite(lum)) lum = 0;
    double sa;
    if (self->row_sa) {
        sa = self->row_sa[y];
    } else {
        double X = (2.0 * x + 1) / W - 1, Y = 1 - (2.0 * y + 1) / W;
        sa = probe_jacobian(W, hypot(X, Y)) * self->area_in[i];
    }
    double wgt = lum * sa;
    return (wgt > 0) ? wgt : 0;
}

/* Fills p_pix with every pixel's weight; returns their total. This function can't fail. */
static double weigh_pixels(prt_envsample_t *self)
{
    const int W = self->w, H = self->h;
    double total = 0;
    for (int y = 0; y < H; y++) {
        double row = 0;
        for (int x = 0; x < W; x++) {
            size_t i = (size_t)y * (size_t)W + (size_t)x;
            double wgt = pixel_weight(self, x, y, i);
            self->p_pix[i] = wgt;
            row += wgt;
        }
        total += row; /* by rows: smaller rounding than one running sum */
    }
    return total;
}

/* Turns the weights into probabilities (over total), sets each pixel's density and starts
 * its bin (q = p n, its own alias), and sorts the bins into work: the small ones (q < 1)
 * from the front, *n_small of them, the large ones from the back. */
static void start_bins(prt_envsample_t *self, double total, uint32_t *work, size_t *n_small)
{
    const size_t W = (size_t)self->w, n = W * (size_t)self->h;
    size_t ns = 0, n_large = n;
    for (size_t i = 0; i < n; i++) {
        self->p_pix[i] /= total;
        envsample_cell_t *c = self->cells + i;
        c->q = self->p_pix[i] * (double)n;
        c->alias = (uint32_t)i;
        size_t y = i / W;
        self->dens[i] = (float)(self->p_pix[i] /
                                (self->row_sa ? self->row_sa[y]
                                              : (self->area_in[i] > 0 ? self->area_in[i] : 1)));
        if (self->p_pix[i] > 0 && !(self->dens[i] > 0)) self->dens[i] = FLT_MIN;
        if (c->q < 1) work[ns++] = (uint32_t)i;
        else work[--n_large] = (uint32_t)i;
    }
    *n_small = ns;
}

/* Vose's pairing over work (work[0 .. n_small) small, work[n_small .. n) large): each small
 * bin takes a large one as its alias, in a fixed order (deterministic). This function can't
 * fail. */
static void pair_bins(prt_envsample_t *self, uint32_t *work, size_t n_small)
{
    const size_t n = (size_t)self->w * (size_t)self->h;
    size_t si = 0, li = n_small;
    while (si < n_small && li < n) {
        uint32_t sm = work[si++], lg = work[li];
        self->cells[sm].alias = lg;
        self->cells[lg].q -= 1 - self->cells[sm].q;
        if (self->cells[lg].q < 1) {
            /* lg becomes small: it is processed in turn (its slot in the large part is
             * reused as a small one by swapping into the small stream). */
            li++;
            work[--si] = lg;
        }
    }
    /* Left-overs are 1 up to rounding. */
    for (; si < n_small; si++) self->cells[work[si]].q = 1;
    for (; li < n; li++) self->cells[work[li]].q = 1;
}

/* Rounding must never make a pixel of zero weight drawable: such a bin is never kept, and
 * an alias of zero weight becomes the heaviest pixel. This function can't fail. */
static void guard_zero_pixels(prt_envsample_t *self)
{
    const size_t n = (size_t)self->w * (size_t)self->h;
    size_t best = 0;
    for (size_t i = 1; i < n; i++)
        if (self->p_pix[i] > self->p_pix[best]) best = i;
    for (size_t i = 0; i < n; i++) {
        envsample_cell_t *c = self->cells + i;
        if (!(self->p_pix[c->alias] > 0)) c->alias = (uint32_t)best;
        if (!(self->p_pix[i] > 0)) c->q = 0;
    }
}

/* The inversion tables from the pixels' probabilities (p_pix, summing to 1): the rows'
 * cumulative sums and within each row its pixels', each ending at exactly 1 (a row of zero
 * weight keeps 0 .. 1 uniform; it is never drawn). This function can't fail. */
static void fill_cdfs(prt_envsample_t *self)
{
    const size_t W = (size_t)self->w, H = (size_t)self->h;
    double acc = 0;
    self->cdf_row[0] = 0;
    for (size_t y = 0; y < H; y++) {
        double row = 0;
        for (size_t x = 0; x < W; x++) row += self->p_pix[y * W + x];
        double run = 0;
        for (size_t x = 0; x < W; x++) {
            run += self->p_pix[y * W + x];
            self->cdf_col[y * W + x] = row > 0 ? run / row : (double)(x + 1) / (double)W;
        }
        self->cdf_col[y * W + W - 1] = 1;
        acc += row;
        self->cdf_row[y + 1] = acc;
    }
    for (size_t y = 1; y <= H; y++) self->cdf_row[y] /= acc;
    self->cdf_row[H] = 1;
}

/* Guide entries a row (a power of 2, so that u * GUIDE and k / GUIDE are exact). */
enum { GUIDE = 64 };

/* Each row's guide: entry k is the first x with cdf_col[x] > k / GUIDE (the row's last pixel
 * if none). PRT_ERR_NOMEM or PRT_OK. */
static prt_rc_t fill_guides(prt_envsample_t *self)
{
    const size_t W = (size_t)self->w, H = (size_t)self->h;
    if (!(self->guide = malloc(H * GUIDE * sizeof *self->guide))) return PRT_ERR_NOMEM;
    for (size_t y = 0; y < H; y++) {
        const double *row = self->cdf_col + y * W;
        size_t x = 0;
        for (size_t k = 0; k < GUIDE; k++) {
            double t = (double)k / GUIDE;
            while (x < W - 1 && !(row[x] > t)) x++;
            self->guide[y * GUIDE + k] = (uint32_t)x;
        }
    }
    return PRT_OK;
}

/* The lat-long look-up records: each pixel's value and dens. PRT_ERR_NOMEM or PRT_OK. */
static prt_rc_t fill_texels(prt_envsample_t *self)
{
    const size_t n = (size_t)self->w * (size_t)self->h;
    if (!(self->texels = malloc(n * 4 * sizeof *self->texels))) return PRT_ERR_NOMEM;
    for (size_t i = 0; i < n; i++) {
        float *t = self->texels + 4 * i;
        prt_envmap_texel(self->env, (int)(i % (size_t)self->w), (int)(i / (size_t)self->w), t);
        t[3] = self->dens[i];
    }
    return PRT_OK;
}

prt_envsample_t *prt_envsample_new(const prt_envmap_t *env, prt_err_t *err)
{
    if (!env) {
        prt_err_set(err, PRT_ERR_ARG, "envsample: NULL map");
        return NULL;
    }
    uint32_t *work = NULL;
    prt_envsample_t *self = calloc(1, sizeof *self);
    if (!self) goto nomem;
    self->env = env;
    self->mapping = prt_envmap_mapping(env);
    self->w = prt_envmap_width(env);
    self->h = prt_envmap_height(env);
    prt_envmap_rotation(env, self->rot);
    if (tables_alloc(self)) goto nomem;
    double total = weigh_pixels(self);
    if (!(total > 0) || !isfinite(total)) {
        self->uniform = 1;
        return self;
    }
    /* Vose's alias table over the n pixels. */
    size_t n_small;
    work = malloc((size_t)self->w * (size_t)self->h * sizeof *work);
    if (!work) goto nomem;
    start_bins(self, total, work, &n_small);
    pair_bins(self, work, n_small);
    guard_zero_pixels(self);
    fill_cdfs(self);
    if (fill_guides(self)) goto nomem;
    if (self->mapping == PRT_ENV_LATLONG && fill_texels(self)) goto nomem;
    free(work);
    free(self->p_pix);
    self->p_pix = NULL;
    return self;
nomem:
    free(work);
    prt_envsample_destroy(&self);
    prt_err_set(err, PRT_ERR_NOMEM, "envsample: out of memory");
    return NULL;
}

void prt_envsample_destroy(prt_envsample_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_envsample_t *self = *self_p;
    free(self->p_pix);
    free(self->cells);
    free(self->dens);
    free(self->row_sa);
    free(self->cdf_row);
    free(self->cdf_col);
    free(self->area_in);
    free(self->texels);
    free(self->guide);
    free(self);
    *self_p = NULL;
}

const prt_envmap_t *prt_envsample_envmap(const prt_envsample_t *self) { return self->env; }

static void to_world(const prt_envsample_t *self, const double l[3], double dir[3])
{
    const double *r = self->rot;
    for (int i = 0; i < 3; i++) dir[i] = r[3 * i] * l[0] + r[3 * i + 1] * l[1] + r[3 * i + 2] * l[2];
}

static void to_map(const prt_envsample_t *self, const double d[3], double l[3])
{
    const double *r = self->rot;
    for (int i = 0; i < 3; i++) l[i] = r[i] * d[0] + r[3 + i] * d[1] + r[6 + i] * d[2];
}

/* Clamps u1, u2 into [0, 1) and, for a black map, draws the uniform direction (returns 1). */
static int draw_start(const prt_envsample_t *self, double *u1, double *u2, double dir[3],
                      double *pdf)
{
    if (!(*u1 >= 0)) *u1 = 0;
    if (!(*u1 < 1)) *u1 = 0x1.fffffffffffffp-1;
    if (!(*u2 >= 0)) *u2 = 0;
    if (!(*u2 < 1)) *u2 = 0x1.fffffffffffffp-1;
    if (!self->uniform) return 0;
    double z = 1 - 2 * *u1, s = sqrt(fmax(0.0, 1 - z * z)), p = 2 * PI * *u2;
    dir[0] = s * cos(p), dir[1] = s * sin(p), dir[2] = z;
    *pdf = 1 / (4 * PI);
    return 1;
}

static void draw_in_cell(const prt_envsample_t *self, size_t i, double fx, double fy, double u1,
                         double u2, double dir[3], double *pdf);

void prt_envsample_draw(const prt_envsample_t *self, double u1, double u2, double dir[3],
                        double *pdf)
{
    if (draw_start(self, &u1, &u2, dir, pdf)) return;
    const int W = self->w, H = self->h;
    /* The alias table: bin b = floor(u1 n), its fraction decides and is reused for x. */
    const size_t n = (size_t)W * (size_t)H;
    double t = u1 * (double)n;
    size_t b = (size_t)t;
    if (b >= n) b = n - 1;
    double f = t - (double)b, fx;
    const envsample_cell_t *cb = self->cells + b;
    size_t i;
    if (f < cb->q) {
        i = b, fx = f / cb->q;
    } else {
        i = cb->alias, fx = (f - cb->q) / (1 - cb->q);
    }
    draw_in_cell(self, i, fx, u2, u1, u2, dir, pdf);
}

/* The first index j in [lo, hi] with c[j] > u, hi if none (c ascending; the caller knows that
 * the first such j of the whole array is in [lo, hi]). Can't fail. */
static size_t cdf_find(const double *c, size_t lo, size_t hi, double u)
{
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (c[mid] > u) hi = mid;
        else lo = mid + 1;
    }
    return lo;
}

void prt_envsample_draw_inverse(const prt_envsample_t *self, double u1, double u2,
                                double dir[3], double *pdf)
{
    if (draw_start(self, &u1, &u2, dir, pdf)) return;
    const size_t W = (size_t)self->w, H = (size_t)self->h;
    size_t y = cdf_find(self->cdf_row + 1, 0, H - 1, u1);
    const double *row = self->cdf_col + y * W;
    /* u2 * GUIDE is exact: guide[k] <= x <= guide[k + 1] (fill_guides). */
    size_t k = (size_t)(u2 * GUIDE);
    if (k > GUIDE - 1) k = GUIDE - 1;
    const uint32_t *g = self->guide + y * GUIDE;
    size_t x = cdf_find(row, g[k], k + 1 < GUIDE ? g[k + 1] : W - 1, u2);
    double y0 = self->cdf_row[y], y1 = self->cdf_row[y + 1];
    double x0 = x ? row[x - 1] : 0, x1 = row[x];
    draw_in_cell(self, y * W + x, (u2 - x0) / (x1 - x0), (u1 - y0) / (y1 - y0), u1, u2, dir,
                 pdf);
}

/* The direction at fractions (fx, fy) of pixel i's cell (u1, u2 seed the probe's redraws)
 * and its density. This function can't fail. */
static void draw_in_cell(const prt_envsample_t *self, size_t i, double fx, double fy, double u1,
                         double u2, double dir[3], double *pdf)
{
    const int W = self->w, H = self->h;
    if (!(fx >= 0)) fx = 0;
    if (fx >= 1) fx = 0x1.fffffffffffffp-1;
    if (!(fy >= 0)) fy = 0;
    if (fy >= 1) fy = 0x1.fffffffffffffp-1;
    const int x = (int)(i % (size_t)W), y = (int)(i / (size_t)W);
    const double dens = self->dens[i];
    double l[3];
    if (self->mapping == PRT_ENV_LATLONG) {
        double za = cos(PI * y / H), zb = cos(PI * (y + 1) / H);
        double z = za - fy * (za - zb);
        double st = sqrt(fmax(0.0, 1 - z * z));
        double p = PI - 2 * PI * (x + fx) / W;
        l[0] = st * cos(p), l[1] = st * sin(p), l[2] = z;
        *pdf = dens;
    } else {
        /* A uniform point of the cell inside the disc; outside points are redrawn. */
        uint64_t h = prt_mix64(((uint64_t)(u1 * 9007199254740992.0)) ^
                           prt_mix64((uint64_t)(u2 * 9007199254740992.0)));
        double X = 0, Y = 0, rho = 0;
        int ok = 0;
        for (int tries = 0; tries < 64; tries++) {
            double uu = x + fx, vv = y + fy;
            X = 2 * uu / W - 1, Y = 1 - 2 * vv / W;
            rho = hypot(X, Y);
            if (rho < 1) {
                ok = 1;
                break;
            }
            h = prt_mix64(h);
            fx = prt_u01(h);
            h = prt_mix64(h);
            fy = prt_u01(h);
        }
        if (!ok) { /* (never seen) the centre, which is inside the disc */
            X = (2.0 * x + 1) / W - 1, Y = 1 - (2.0 * y + 1) / W;
            rho = hypot(X, Y);
        }
        double da = 0, db = 0, dc = 1;
        if (rho > 0) {
            double th = PI * rho, k = sin(th) / rho;
            da = X * k, db = Y * k, dc = cos(th);
        }
        l[0] = dc, l[1] = -da, l[2] = db;
        *pdf = dens / probe_jacobian(W, rho);
    }
    to_world(self, l, dir);
}

/* Direction dir (need not be unit; zero or non-finite is +z) in the map's frame into l. */
static void map_frame(const prt_envsample_t *self, const double dir[3], double l[3])
{
    double d[3] = {dir[0], dir[1], dir[2]};
    if (!isfinite(d[0]) || !isfinite(d[1]) || !isfinite(d[2]) ||
        (d[0] == 0 && d[1] == 0 && d[2] == 0))
        d[0] = d[1] = 0, d[2] = 1;
    to_map(self, d, l);
}

/* The pixel at image coordinates (u, v), clamped into the W x rows image. Can't fail. */
static size_t pixel_at(int W, int rows, double u, double v)
{
    int x = (int)floor(u), y = (int)floor(v);
    if (x < 0) x = 0;
    if (x > W - 1) x = W - 1;
    if (y < 0) y = 0;
    if (y > rows - 1) y = rows - 1;
    return (size_t)y * (size_t)W + (size_t)x;
}

/* The lat-long pixel of map-frame direction l. Can't fail. */
static size_t latlong_pixel(const prt_envsample_t *self, const double l[3])
{
    double u, v;
    prt_envmap_latlong_coords(self->w, self->h, l, &u, &v);
    return pixel_at(self->w, self->h, u, v);
}

size_t prt_envsample_locate(const prt_envsample_t *self, const double dir[3])
{
    if (!self->texels) return 0;
    double l[3];
    map_frame(self, dir, l);
    size_t cell = latlong_pixel(self, l);
    __builtin_prefetch(self->texels + 4 * cell);
    return cell;
}

double prt_envsample_lookup_at(const prt_envsample_t *self, size_t cell, const double dir[3],
                               float rgb[3])
{
    if (!self->texels) {
        prt_envmap_sample_nearest(self->env, dir, rgb);
        return prt_envsample_pdf(self, dir);
    }
    const float *t = self->texels + 4 * cell;
    rgb[0] = t[0], rgb[1] = t[1], rgb[2] = t[2];
    return t[3];
}

double prt_envsample_lookup(const prt_envsample_t *self, const double dir[3], float rgb[3])
{
    return prt_envsample_lookup_at(self, prt_envsample_locate(self, dir), dir, rgb);
}

double prt_envsample_pdf(const prt_envsample_t *self, const double dir[3])
{
    if (self->uniform) return 1 / (4 * PI);
    double l[3];
    map_frame(self, dir, l);
    const int W = self->w;
    if (self->mapping == PRT_ENV_LATLONG) return self->dens[latlong_pixel(self, l)];
    double u, v;
    prt_envmap_probe_coords(W, l, &u, &v);
    double X = 2 * u / W - 1, Y = 1 - 2 * v / W, rho = hypot(X, Y);
    if (!(rho < 1)) return 0; /* the rim: never drawn */
    double dens = self->dens[pixel_at(W, W, u, v)];
    if (!(dens > 0)) return 0;
    return dens / probe_jacobian(W, rho);
}
