/* panels.c: the figures' layouts (docs/figures.md) over figure.h's canvas. */
#include "panels.h"

#include "figure.h"
#include "png_io.h"
#include "sh.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const uint8_t PRT_PANEL_VISIBLE[3] = {250, 236, 200};
const uint8_t PRT_PANEL_OCCLUDED[3] = {40, 40, 48};
const uint8_t PRT_PANEL_BELOW[3] = {150, 150, 160};

#define BASIS_LEFT 70   /* columns left of the basis grid (row labels) */
#define BASIS_TOP 82    /* rows above it (title) */
#define BASIS_GAP 16    /* between spheres */
#define BASIS_LABEL 30  /* under each sphere (its name) */
#define TITLE_SIZE 18   /* a figure's title, px */
#define LABEL_SIZE 14   /* a panel's label, px */

/* ---------------------------------------------------------------------------------------
 * The basis. */

int prt_panel_sphere_size(int width)
{
    return width * 7 / 16;
}

void prt_panel_basis_cell(int L, int width, int l, int m, int *x, int *y)
{
    int S = prt_panel_sphere_size(width);
    *x = BASIS_LEFT + (m + L) * (S + BASIS_GAP);
    *y = BASIS_TOP + l * (S + BASIS_LABEL + BASIS_GAP / 2);
}

/* Y_l^m at a direction: ctx holds {l, m}. */
static double basis_eval(const double dir[3], void *ctx)
{
    const int *lm = ctx;
    double y[36];
    prt_sh_eval(lm[0], dir, y);
    return y[prt_sh_index(lm[0], lm[1])];
}

/* Appends the UTF-8 sub- (sub) or superscript form of the integer v to s. */
static void append_script(char *s, size_t size, int v, int sub)
{
    static const char *sup_digits[10] = {"\u2070", "\u00b9", "\u00b2", "\u00b3", "\u2074",
                                         "\u2075", "\u2076", "\u2077", "\u2078", "\u2079"};
    static const char *sub_digits[10] = {"\u2080", "\u2081", "\u2082", "\u2083", "\u2084",
                                         "\u2085", "\u2086", "\u2087", "\u2088", "\u2089"};
    size_t n = strlen(s);
    if (v < 0) n += (size_t)snprintf(s + n, size - n, "%s", sub ? "\u208b" : "\u207b");
    snprintf(s + n, size - n, "%s", (sub ? sub_digits : sup_digits)[abs(v) % 10]);
}

/* PRT_OK, or PRT_ERR_ARG when width is out of range. */
static prt_rc_t check_width(int width, prt_err_t *err)
{
    if (width < PRT_PANEL_MIN_WIDTH || width > PRT_PANEL_MAX_WIDTH)
        return prt_err_set(err, PRT_ERR_ARG, "panel width %d (%d .. %d)", width,
                           PRT_PANEL_MIN_WIDTH, PRT_PANEL_MAX_WIDTH);
    return PRT_OK;
}

prt_rc_t prt_panel_basis(int L, int width, const char *path, prt_err_t *err)
{
    if (L < 0 || L > 5) return prt_err_set(err, PRT_ERR_ARG, "basis: degree %d (0 .. 5)", L);
    if (check_width(width, err)) return err->rc;
    const int S = prt_panel_sphere_size(width);
    int x, y;
    prt_panel_basis_cell(L, width, L + 1, L + 1, &x, &y);
    prt_figure_t *fig = prt_figure_new(x + 10, y);
    uint8_t *rgb = malloc((size_t)S * S * 3);
    prt_rc_t rc = PRT_OK;
    if (!fig || !rgb) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the basis figure");
        goto done;
    }
    prt_figure_text(fig, 20, 30, TITLE_SIZE, PRT_FIGURE_LEFT, true,
                    "Real spherical harmonics Y\u2097\u1d50 (rows: degree l, columns: order m)");
    prt_figure_text(fig, 20, 50, LABEL_SIZE, PRT_FIGURE_LEFT, false,
                    "orange: Y > 0, blue: Y < 0, brightness |Y| / max |Y|\n"
                    "seen from azimuth 30\u00b0, elevation 20\u00b0, z up");
    for (int l = 0; l <= L && !rc; l++) {
        char row[16];
        snprintf(row, sizeof row, "l = %d", l);
        prt_panel_basis_cell(L, width, l, -L, &x, &y);
        prt_figure_text(fig, 12, y + S / 2 + 5, LABEL_SIZE + 1, PRT_FIGURE_LEFT, true, row);
        for (int m = -l; m <= l && !rc; m++) {
            int lm[2] = {l, m};
            if ((rc = prt_figure_sign_sphere(S, basis_eval, lm, rgb, NULL, err))) break;
            prt_panel_basis_cell(L, width, l, m, &x, &y);
            prt_figure_image(fig, x, y, S, S, rgb);
            char name[48] = "Y";
            append_script(name, sizeof name, l, 1);
            append_script(name, sizeof name, m, 0);
            prt_figure_text(fig, x + S / 2.0, y + S + 20, LABEL_SIZE + 2, PRT_FIGURE_CENTRE, false,
                            name);
        }
    }
    if (!rc) rc = prt_figure_write_png(fig, path, err);
done:
    free(rgb);
    prt_figure_destroy(&fig);
    return rc;
}

/* ---------------------------------------------------------------------------------------
 * Lat-long helpers. */

/* The direction of pixel (x, y)'s centre of a w x h lat-long image. */
static void latlong_dir(int w, int h, int x, int y, double dir[3])
{
    prt_envmap_latlong_dir(w, h, x + 0.5, y + 0.5, dir);
}

/* c0 + t (c1 - c0), t clamped to [0, 1], rounded. */
static void mix(const uint8_t c0[3], const uint8_t c1[3], double t, uint8_t out[3])
{
    t = isfinite(t) ? fmin(1, fmax(0, t)) : 0;
    for (int c = 0; c < 3; c++) out[c] = (uint8_t)lround(c0[c] + t * (c1[c] - c0[c]));
}

void prt_panel_bits_image(const prt_samples_t *dirs, const uint64_t *bits, const float normal[3],
                          int w, int h, uint8_t *rgb)
{
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double d[3], best = -INFINITY;
            size_t js = 0;
            latlong_dir(w, h, x, y, d);
            for (size_t j = 0; j < dirs->count; j++) {
                const double *q = dirs->dirs + 3 * j;
                double dot = d[0] * q[0] + d[1] * q[1] + d[2] * q[2];
                if (dot > best) best = dot, js = j;
            }
            const double *q = dirs->dirs + 3 * js;
            const uint8_t *c = (bits[js / 64] >> (js % 64)) & 1u ? PRT_PANEL_VISIBLE
                               : q[0] * normal[0] + q[1] * normal[1] + q[2] * normal[2] > 0
                                   ? PRT_PANEL_OCCLUDED
                                   : PRT_PANEL_BELOW;
            memcpy(rgb + 3 * ((size_t)y * (size_t)w + (size_t)x), c, 3);
        }
}

/* ---------------------------------------------------------------------------------------
 * A vertex's occlusion. */

/* Sum of c[i] y[i] for i < (L+1)^2. */
static double series(const float *c, const double *y, int L)
{
    double s = 0;
    for (size_t i = 0; i < prt_sh_count(L); i++) s += (double)c[i] * y[i];
    return s;
}

/* The relative error of each degree's reconstruction of v's c_v against its bits, over dirs. */
static void occlusion_errors(const prt_samples_t *dirs, const prt_sh_table_t *table, int K,
                             const prt_panel_vertex_t *v, size_t ndeg, const int *degrees,
                             double *y)
{
    double num[PRT_PANEL_MAX] = {0}, den = 0;
    for (size_t j = 0; j < dirs->count; j++) {
        double o = (double)((v->bits[j / 64] >> (j % 64)) & 1u), wj = dirs->weights[j];
        prt_sh_eval_with(table, K, dirs->dirs + 3 * j, y);
        den += wj * o * o;
        for (size_t k = 0; k < ndeg; k++) {
            double e = o - series(v->coeffs, y, degrees[k]);
            num[k] += wj * e * e;
        }
    }
    for (size_t k = 0; k < ndeg; k++) v->relerr[k] = den > 0 ? sqrt(num[k] / den) : NAN;
}

#define OCC_TOP 78                     /* rows above the first vertex's row */
#define OCC_ROW(h) (26 + (h) + 30) /* a vertex's row: its title, images, labels */

void prt_panel_occlusion_cell(int width, size_t v, size_t k, int *x, int *y)
{
    *x = 20 + (int)k * (width + 16);
    *y = OCC_TOP + (int)v * OCC_ROW(width / 2) + 26;
}

/* Row r of the occlusion figure: vertex v's bits and approximations, their labels. */
static void occlusion_row(prt_figure_t *fig, const prt_samples_t *dirs,
                          const prt_sh_table_t *table, const prt_panel_vertex_t *v,
                          size_t ndeg, const int *degrees, size_t r, int W, uint8_t *rgb,
                          double *y)
{
    const int H = W / 2;
    int x, top;
    prt_panel_occlusion_cell(W, r, 0, &x, &top);
    top -= 26;
    size_t visible = 0, above = 0;
    for (size_t j = 0; j < dirs->count; j++) {
        const double *q = dirs->dirs + 3 * j;
        visible += (v->bits[j / 64] >> (j % 64)) & 1u;
        above += q[0] * v->normal[0] + q[1] * v->normal[1] + q[2] * v->normal[2] > 0;
    }
    char text[160];
    snprintf(text, sizeof text, "vertex %llu (%s): %zu of its %zu directions above the tangent "
             "plane are visible (%.0f%%)", (unsigned long long)v->index, v->why, visible, above,
             above ? 100.0 * (double)visible / (double)above : 0.0);
    prt_figure_text(fig, x, top + 16, LABEL_SIZE + 1, PRT_FIGURE_LEFT, true, text);
    prt_panel_bits_image(dirs, v->bits, v->normal, W, H, rgb);
    prt_figure_image(fig, x, top + 26, W, H, rgb);
    prt_figure_text(fig, x + W / 2.0, top + 26 + H + 18, LABEL_SIZE, PRT_FIGURE_CENTRE, false,
                    "its bits");
    for (size_t k = 0; k < ndeg; k++) {
        for (int py = 0; py < H; py++)
            for (int px = 0; px < W; px++) {
                double d[3];
                latlong_dir(W, H, px, py, d);
                prt_sh_eval_with(table, degrees[k], d, y);
                mix(PRT_PANEL_OCCLUDED, PRT_PANEL_VISIBLE, series(v->coeffs, y, degrees[k]),
                    rgb + 3 * ((size_t)py * W + (size_t)px));
            }
        prt_panel_occlusion_cell(W, r, k + 1, &x, &top);
        top -= 26;
        prt_figure_image(fig, x, top + 26, W, H, rgb);
        snprintf(text, sizeof text, "L = %d: error %.4f", degrees[k], v->relerr[k]);
        prt_figure_text(fig, x + W / 2.0, top + 26 + H + 18, LABEL_SIZE, PRT_FIGURE_CENTRE, false,
                        text);
    }
}

prt_rc_t prt_panel_occlusion(const prt_samples_t *dirs, int K, size_t nvert,
                             prt_panel_vertex_t *verts, size_t ndeg, const int *degrees,
                             int width, const char *path, prt_err_t *err)
{
    if (check_width(width, err)) return err->rc;
    if (nvert < 1 || ndeg < 1 || ndeg > PRT_PANEL_MAX)
        return prt_err_set(err, PRT_ERR_ARG, "occlusion panel: %zu vertices, %zu degrees (1 .. %d)",
                           nvert, ndeg, PRT_PANEL_MAX);
    for (size_t k = 0; k < ndeg; k++)
        if (degrees[k] < 0 || degrees[k] > K)
            return prt_err_set(err, PRT_ERR_ARG, "occlusion panel: degree %d above the bake's %d",
                               degrees[k], K);
    const int W = width, H = width / 2;
    prt_figure_t *fig = prt_figure_new(20 + (int)(ndeg + 1) * (W + 16) + 4,
                                       OCC_TOP + (int)nvert * OCC_ROW(H));
    uint8_t *rgb = malloc((size_t)W * H * 3);
    double *y = malloc(prt_sh_count(K) * sizeof *y);
    prt_sh_table_t *table = prt_sh_table_new(K);
    prt_rc_t rc = PRT_OK;
    if (!fig || !rgb || !y || !table) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the occlusion figure");
        goto done;
    }
    prt_figure_text(fig, 20, 30, TITLE_SIZE, PRT_FIGURE_LEFT, true,
                    "A vertex's occlusion o(w) and its SH approximations by degree L");
    prt_figure_text(fig, 20, 50, LABEL_SIZE, PRT_FIGURE_LEFT, false,
                    "lat-long over the sphere (z up, +x in the middle); light: visible, dark: "
                    "occluded,\ngrey: below the tangent plane; errors: relative L2 against the bits "
                    "over the direction set");
    for (size_t v = 0; v < nvert; v++) {
        occlusion_errors(dirs, table, K, &verts[v], ndeg, degrees, y);
        occlusion_row(fig, dirs, table, &verts[v], ndeg, degrees, v, W, rgb, y);
    }
    rc = prt_figure_write_png(fig, path, err);
done:
    prt_sh_table_destroy(&table);
    free(y);
    free(rgb);
    prt_figure_destroy(&fig);
    return rc;
}

/* ---------------------------------------------------------------------------------------
 * A map and its approximations. */

/* The panel tone map: exposure ev, then Reinhard's roll-off on the largest channel, which
 * keeps the hue and every channel below 1 (a sun and its ringing stay in range instead of
 * flooding the panel white), then sRGB. img is overwritten. This function can't fail. */
static void rolloff_srgb8(float *img, size_t count, double ev, uint8_t *rgb)
{
    double gain = exp2(ev);
    for (size_t i = 0; i < count; i++) {
        float *p = img + 3 * i;
        double top = gain * fmax(0, fmax(p[0], fmax(p[1], p[2])));
        for (int c = 0; c < 3; c++) p[c] = (float)(gain * p[c] / (1 + top));
    }
    prt_tonemap_srgb8(img, count, 0, rgb);
}

/* Places a labelled lat-long image of linear RGB (overwritten) at grid cell k of a figure
 * with cols columns, tone-mapped at ev. */
static void env_cell(prt_figure_t *fig, int cols, int W, size_t k, float *img, double ev,
                     uint8_t *rgb, const char *label)
{
    const int H = W / 2;
    int x = 20 + (int)(k % (size_t)cols) * (W + 16), y = 82 + (int)(k / (size_t)cols) * (H + 34);
    rolloff_srgb8(img, (size_t)W * H, ev, rgb);
    prt_figure_image(fig, x, y, W, H, rgb);
    prt_figure_text(fig, x + W / 2.0, y + H + 20, LABEL_SIZE, PRT_FIGURE_CENTRE, false, label);
}

/* The map's own lat-long image: each pixel the mean of 4 x 4 bilinear samples in its cell. */
static void env_image(const prt_envmap_t *env, int W, float *img)
{
    const int H = W / 2;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double s[3] = {0, 0, 0}, d[3];
            float c[3];
            for (int k = 0; k < 16; k++) {
                prt_envmap_latlong_dir(W, H, x + (k % 4 + 0.5) / 4, y + (k / 4 + 0.5) / 4, d);
                prt_envmap_sample(env, d, c);
                for (int ch = 0; ch < 3; ch++) s[ch] += c[ch] / 16.0;
            }
            for (int ch = 0; ch < 3; ch++) img[3 * ((size_t)y * W + (size_t)x) + (size_t)ch] = (float)s[ch];
        }
}

prt_rc_t prt_panel_env(const prt_envmap_t *env, const char *name, size_t ndeg, const int *degrees,
                       const double *const *coeffs, const double *relerr, int width,
                       const char *path, prt_err_t *err)
{
    if (check_width(width, err)) return err->rc;
    if (ndeg < 1 || ndeg > PRT_PANEL_MAX)
        return prt_err_set(err, PRT_ERR_ARG, "map panel: %zu degrees (1 .. %d)", ndeg, PRT_PANEL_MAX);
    const int W = width, H = width / 2, cols = 3;
    int rows = (int)(ndeg + 1 + cols - 1) / cols, Lmax = 0;
    for (size_t k = 0; k < ndeg; k++) Lmax = degrees[k] > Lmax ? degrees[k] : Lmax;
    prt_figure_t *fig = prt_figure_new(20 + cols * (W + 16) + 4, 82 + rows * (H + 34) + 6);
    float *img = malloc((size_t)W * H * 3 * sizeof *img);
    uint8_t *rgb = malloc((size_t)W * H * 3);
    double *y = malloc(prt_sh_count(Lmax) * sizeof *y);
    prt_rc_t rc = PRT_OK;
    if (!fig || !img || !rgb || !y) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the map figure");
        goto done;
    }
    char text[160];
    snprintf(text, sizeof text, "%s and its SH approximations by degree L", name);
    prt_figure_text(fig, 20, 30, TITLE_SIZE, PRT_FIGURE_LEFT, true, text);
    env_image(env, W, img);
    double ev = prt_tonemap_auto_ev(img, 3, NULL, (size_t)W * H);
    snprintf(text, sizeof text, "exact projection per channel (black: below 0), %+.2f EV\n"
             "errors: relative L2 of the luminance (sh-error's optimum)", ev);
    prt_figure_text(fig, 20, 50, LABEL_SIZE, PRT_FIGURE_LEFT, false, text);
    env_cell(fig, cols, W, 0, img, ev, rgb, "the map");
    for (size_t k = 0; k < ndeg; k++) {
        size_t N = prt_sh_count(degrees[k]);
        for (int py = 0; py < H; py++)
            for (int px = 0; px < W; px++) {
                double d[3];
                latlong_dir(W, H, px, py, d);
                prt_sh_eval(degrees[k], d, y);
                for (int ch = 0; ch < 3; ch++) {
                    double s = 0;
                    for (size_t i = 0; i < N; i++) s += coeffs[k][(size_t)ch * N + i] * y[i];
                    img[3 * ((size_t)py * W + (size_t)px) + (size_t)ch] = (float)s;
                }
            }
        snprintf(text, sizeof text, "L = %d: error %.4f", degrees[k], relerr[k]);
        env_cell(fig, cols, W, k + 1, img, ev, rgb, text);
    }
    rc = prt_figure_write_png(fig, path, err);
done:
    free(y);
    free(rgb);
    free(img);
    prt_figure_destroy(&fig);
    return rc;
}

/* ---------------------------------------------------------------------------------------
 * A study. */

/* The heat colour of t in [0, 1]: black, purple, orange, pale yellow (after inferno). */
static void heat_colour(double t, uint8_t out[3])
{
    static const uint8_t stops[4][3] = {{0, 0, 4}, {120, 28, 109}, {237, 105, 37}, {252, 255, 164}};
    t = isfinite(t) ? fmin(1, fmax(0, t)) * 3 : 0;
    int k = t >= 3 ? 2 : (int)t;
    mix(stops[k], stops[k + 1], t - k, out);
}

static double luminance(const float *p)
{
    return 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
}

/* A study image tone-mapped at ev, light grey where the mesh is not. */
static void study_image(const prt_panel_study_t *s, const float *img, double ev, uint8_t *rgb)
{
    size_t P = (size_t)s->width * (size_t)s->height;
    prt_tonemap_srgb8(img, P, ev, rgb);
    for (size_t i = 0; i < P; i++)
        if (!(s->coverage[i] > 0.5f)) memset(rgb + 3 * i, 236, 3);
}

/* The heat map of |lum(img) - lum(reference)| / mean covered lum(reference). */
static void study_heat(const prt_panel_study_t *s, const float *img, uint8_t *rgb)
{
    size_t P = (size_t)s->width * (size_t)s->height, n = 0;
    double mean = 0;
    for (size_t i = 0; i < P; i++)
        if (s->coverage[i] > 0.5f) mean += luminance(s->reference + 3 * i), n++;
    mean = n ? mean / (double)n : 0;
    for (size_t i = 0; i < P; i++) {
        if (!(s->coverage[i] > 0.5f)) {
            memset(rgb + 3 * i, 236, 3);
            continue;
        }
        double e = fabs(luminance(img + 3 * i) - luminance(s->reference + 3 * i));
        heat_colour(mean > 0 ? e / mean / PRT_PANEL_HEAT_MAX : 0, rgb + 3 * i);
    }
}

/* The colour bar of the heat maps, in the box (x, y, w, h). */
static void study_colour_bar(prt_figure_t *fig, int x, int y, int w, uint8_t *rgb)
{
    const int h = 14;
    for (int i = 0; i < w; i++)
        for (int j = 0; j < h; j++) heat_colour((i + 0.5) / w, rgb + 3 * ((size_t)j * w + (size_t)i));
    prt_figure_image(fig, x, y, w, h, rgb);
    char text[64];
    prt_figure_text(fig, x, y + h + 16, LABEL_SIZE - 1, PRT_FIGURE_LEFT, false, "0");
    snprintf(text, sizeof text, "%.2g", PRT_PANEL_HEAT_MAX);
    prt_figure_text(fig, x + w, y + h + 16, LABEL_SIZE - 1, PRT_FIGURE_RIGHT, false, text);
    prt_figure_text(fig, x + w / 2.0, y - 8, LABEL_SIZE - 1, PRT_FIGURE_CENTRE, false,
                    "error / mean");
}

/* The error-by-degree plot of the study's table. */
static prt_rc_t study_plot(prt_figure_t *fig, const prt_panel_study_t *s, int x, int y, int w,
                           prt_err_t *err)
{
    prt_figure_series_t series[4] = {
        {"diffuse", s->nrows, s->degrees, s->diffuse, false},
        {"specular", s->nrows, s->degrees, s->specular, false},
        {"diffuse, net of the noise", s->nrows, s->degrees, s->net, false},
        {"reference noise, diffuse", s->nrows, s->degrees, s->noise, true}};
    prt_figure_plot_t plot = {"SH image against the reference", "SH degree L",
                              "relative L2 error", true, 4, series};
    return prt_figure_plot(fig, x, y, w, 340, &plot, err);
}

prt_rc_t prt_panel_study(const prt_panel_study_t *s, const char *path, prt_err_t *err)
{
    if (s->width < 32 || s->height < 32 || s->width > 1024 || s->height > 1024 ||
        s->nimages < 1 || s->nimages >= PRT_PANEL_MAX || s->nrows < 1)
        return prt_err_set(err, PRT_ERR_ARG, "study panel: %d x %d images, %zu of them, %zu rows",
                           s->width, s->height, s->nimages, s->nrows);
    /* Cells at least 150 px wide (their labels), the image centred in its cell. */
    int cw = (s->width < 150 ? 150 : s->width) + 16, cols = (int)s->nimages + 1;
    int rowh = s->height + 34, top = 84, pad = (cw - 16 - s->width) / 2;
    int W = 20 + cols * cw + 4 < 760 ? 760 : 20 + cols * cw + 4;
    prt_figure_t *fig = prt_figure_new(W, top + 2 * rowh + 350);
    uint8_t *rgb = malloc((size_t)(cw > s->width ? cw : s->width) * (size_t)s->height * 3);
    prt_rc_t rc = PRT_OK;
    if (!fig || !rgb) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the study figure");
        goto done;
    }
    size_t P = (size_t)s->width * (size_t)s->height;
    double ev = prt_tonemap_auto_ev(s->reference, 3, s->coverage, P);
    char text[160];
    prt_figure_text(fig, 20, 30, TITLE_SIZE, PRT_FIGURE_LEFT, true,
                    "SH images by degree against the reference (diffuse layer)");
    snprintf(text, sizeof text, "top: the images at the reference's exposure (%+.2f EV), each "
             "with its relative L2 error over the covered pixels;", ev);
    prt_figure_text(fig, 20, 50, LABEL_SIZE, PRT_FIGURE_LEFT, false, text);
    prt_figure_text(fig, 20, 68, LABEL_SIZE, PRT_FIGURE_LEFT, false,
                    "below: their error heat maps, |SH - reference| over the reference's mean "
                    "(luminance); the study's table by degree");
    study_image(s, s->reference, ev, rgb);
    prt_figure_image(fig, 20 + pad, top, s->width, s->height, rgb);
    snprintf(text, sizeof text, "reference, %ld spp", s->spp);
    prt_figure_text(fig, 20 + (cw - 16) / 2.0, top + s->height + 20, LABEL_SIZE,
                    PRT_FIGURE_CENTRE, false, text);
    study_colour_bar(fig, 30, top + rowh + s->height / 2, cw - 36, rgb);
    for (size_t k = 0; k < s->nimages; k++) {
        int x = 20 + (int)(k + 1) * cw;
        study_image(s, s->images[k], ev, rgb);
        prt_figure_image(fig, x + pad, top, s->width, s->height, rgb);
        snprintf(text, sizeof text, "L = %d: %.4f", s->image_degrees[k], s->image_errors[k]);
        prt_figure_text(fig, x + (cw - 16) / 2.0, top + s->height + 20, LABEL_SIZE,
                        PRT_FIGURE_CENTRE, false, text);
        study_heat(s, s->images[k], rgb);
        prt_figure_image(fig, x + pad, top + rowh, s->width, s->height, rgb);
    }
    rc = study_plot(fig, s, 20, top + 2 * rowh, W - 40, err);
    if (!rc) rc = prt_figure_write_png(fig, path, err);
done:
    free(rgb);
    prt_figure_destroy(&fig);
    return rc;
}
