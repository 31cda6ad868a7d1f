/* figure.c: the canvas (a Cairo RGB24 image surface), its text and plots, and the sign
 * panels' pixel rules. */
#include "figure.h"

#include "png_io.h"

#include <cairo.h>
#include <fontconfig/fontconfig.h>
#include <pthread.h>
#include <stdatomic.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define FONT "DejaVu Sans"

const uint8_t PRT_FIGURE_POSITIVE[3] = {235, 125, 30};
const uint8_t PRT_FIGURE_NEGATIVE[3] = {40, 120, 235};
const uint8_t PRT_FIGURE_BACKGROUND[3] = {255, 255, 255};
const uint8_t PRT_FIGURE_COLOURS[PRT_FIGURE_MAX_SERIES][3] = {
    {31, 119, 180}, {214, 39, 40}, {44, 160, 44}, {255, 127, 14},
    {148, 103, 189}, {140, 86, 75}, {127, 127, 127}, {23, 190, 207}};

struct prt_figure {
    cairo_surface_t *surface; /* the canvas, CAIRO_FORMAT_RGB24 */
    cairo_t *cr;              /* its drawing context */
    int width, height;        /* its size in pixels */
};

/* Canvases alive: Cairo's reset below is allowed only when none is. */
static atomic_int live_figures;

/* Cairo's and fontconfig's caches of fonts live as long as the process: at its exit they are
 * freed (when no canvas is left), so a leak checker sees only the program's own memory. */
static void release_font_caches(void)
{
    if (atomic_load(&live_figures) != 0) return;
    cairo_debug_reset_static_data();
    FcFini();
}

static pthread_once_t release_once = PTHREAD_ONCE_INIT;

static void register_release(void)
{
    atexit(release_font_caches);
}

prt_figure_t *prt_figure_new(int width, int height)
{
    pthread_once(&release_once, register_release);
    if (width < 1 || height < 1 || width > PRT_FIGURE_MAX_SIDE || height > PRT_FIGURE_MAX_SIDE)
        return NULL;
    prt_figure_t *fig = calloc(1, sizeof *fig);
    if (!fig) return NULL;
    atomic_fetch_add(&live_figures, 1);
    fig->width = width;
    fig->height = height;
    fig->surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height);
    fig->cr = cairo_create(fig->surface);
    if (cairo_surface_status(fig->surface) != CAIRO_STATUS_SUCCESS ||
        cairo_status(fig->cr) != CAIRO_STATUS_SUCCESS) {
        prt_figure_destroy(&fig);
        return NULL;
    }
    cairo_set_source_rgb(fig->cr, 1, 1, 1);
    cairo_paint(fig->cr);
    return fig;
}

void prt_figure_destroy(prt_figure_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_figure_t *fig = *self_p;
    atomic_fetch_sub(&live_figures, 1);
    if (fig->cr) cairo_destroy(fig->cr);
    if (fig->surface) cairo_surface_destroy(fig->surface);
    free(fig);
    *self_p = NULL;
}

void prt_figure_image(prt_figure_t *fig, int x, int y, int w, int h, const uint8_t *rgb)
{
    cairo_surface_flush(fig->surface);
    unsigned char *data = cairo_image_surface_get_data(fig->surface);
    int stride = cairo_image_surface_get_stride(fig->surface);
    for (int j = 0; j < h; j++) {
        int cy = y + j;
        if (cy < 0 || cy >= fig->height) continue;
        uint32_t *row = (uint32_t *)(void *)(data + (size_t)cy * (size_t)stride);
        for (int i = 0; i < w; i++) {
            int cx = x + i;
            if (cx < 0 || cx >= fig->width) continue;
            const uint8_t *p = rgb + 3 * ((size_t)j * (size_t)w + (size_t)i);
            row[cx] = (uint32_t)p[0] << 16 | (uint32_t)p[1] << 8 | (uint32_t)p[2];
        }
    }
    cairo_surface_mark_dirty(fig->surface);
}

void prt_figure_text(prt_figure_t *fig, double x, double y, double size, prt_figure_align_t align,
                     bool bold, const char *text)
{
    if (!text || !*text) return;
    cairo_t *cr = fig->cr;
    cairo_select_font_face(cr, FONT, CAIRO_FONT_SLANT_NORMAL,
                           bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size);
    cairo_set_source_rgb(cr, 0, 0, 0);
    char line[512];
    for (const char *p = text; *p; y += 1.3 * size) {
        size_t n = strcspn(p, "\n");
        snprintf(line, sizeof line, "%.*s", (int)(n < sizeof line ? n : sizeof line - 1), p);
        cairo_text_extents_t te;
        cairo_text_extents(cr, line, &te);
        double x0 = align == PRT_FIGURE_CENTRE ? x - te.x_advance / 2
                    : align == PRT_FIGURE_RIGHT ? x - te.x_advance : x;
        cairo_move_to(cr, x0, y);
        cairo_show_text(cr, line);
        p += n;
        if (*p == '\n') p++;
    }
}

/* Vertical text (the y axis title), centred on (x, y), reading upwards. */
static void text_up(cairo_t *cr, double x, double y, double size, const char *text)
{
    if (!text || !*text) return;
    cairo_save(cr);
    cairo_select_font_face(cr, FONT, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size);
    cairo_text_extents_t te;
    cairo_text_extents(cr, text, &te);
    cairo_translate(cr, x, y);
    cairo_rotate(cr, -M_PI / 2);
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_move_to(cr, -te.x_advance / 2, 0);
    cairo_show_text(cr, text);
    cairo_restore(cr);
}

/* The range of the drawable points of the plot: PRT_OK, or PRT_ERR_ARG when there are none. */
static prt_rc_t plot_ranges(const prt_figure_plot_t *p, double *x0, double *x1, double *y0,
                            double *y1, prt_err_t *err)
{
    *x0 = *y0 = INFINITY;
    *x1 = *y1 = -INFINITY;
    for (size_t s = 0; s < p->nseries; s++)
        for (size_t i = 0; i < p->series[s].n; i++) {
            double x = p->series[s].x[i], y = p->series[s].y[i];
            if (!isfinite(x) || !isfinite(y) || (p->logy && y <= 0)) continue;
            *x0 = fmin(*x0, x);
            *x1 = fmax(*x1, x);
            *y0 = fmin(*y0, y);
            *y1 = fmax(*y1, y);
        }
    if (!(*x0 <= *x1)) return prt_err_set(err, PRT_ERR_ARG, "plot: no point to draw");
    if (*x0 == *x1) *x0 -= 1, *x1 += 1;
    if (p->logy) {
        *y0 = pow(10, floor(log10(*y0)));
        *y1 = pow(10, ceil(log10(*y1)));
        if (*y0 == *y1) *y0 /= 10, *y1 *= 10;
    } else {
        double pad = *y1 > *y0 ? 0.05 * (*y1 - *y0) : 1;
        *y0 -= pad, *y1 += pad;
    }
    return PRT_OK;
}

/* The plot's mapping from data to canvas. */
typedef struct plot_box {
    double left, top, right, bottom; /* the plot area on the canvas */
    double x0, x1, y0, y1;           /* the data range */
    bool logy;                       /* log y axis */
} plot_box_t;

static double box_x(const plot_box_t *b, double x)
{
    return b->left + (x - b->x0) / (b->x1 - b->x0) * (b->right - b->left);
}

static double box_y(const plot_box_t *b, double y)
{
    double t = b->logy ? (log10(y) - log10(b->y0)) / (log10(b->y1) - log10(b->y0))
                       : (y - b->y0) / (b->y1 - b->y0);
    return b->bottom - t * (b->bottom - b->top);
}

/* Grid lines and tick labels: integers (or a step of them) on x, decades or five steps on y. */
static void plot_axes(cairo_t *cr, const plot_box_t *b)
{
    char label[32];
    double span = b->x1 - b->x0, step = span <= 12 ? 1 : span <= 30 ? 2 : ceil(span / 10);
    cairo_select_font_face(cr, FONT, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, 12);
    cairo_set_line_width(cr, 1);
    for (double x = ceil(b->x0 / step) * step; x <= b->x1 + 1e-9; x += step) {
        double px = floor(box_x(b, x)) + 0.5;
        cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
        cairo_move_to(cr, px, b->top);
        cairo_line_to(cr, px, b->bottom);
        cairo_stroke(cr);
        snprintf(label, sizeof label, "%g", x);
        cairo_text_extents_t te;
        cairo_text_extents(cr, label, &te);
        cairo_set_source_rgb(cr, 0, 0, 0);
        cairo_move_to(cr, px - te.x_advance / 2, b->bottom + 16);
        cairo_show_text(cr, label);
    }
    int nticks = b->logy ? (int)lround(log10(b->y1 / b->y0)) : 5;
    for (int k = 0; k <= nticks; k++) {
        double y = b->logy ? b->y0 * pow(10, k) : b->y0 + (b->y1 - b->y0) * k / nticks;
        double py = floor(box_y(b, y)) + 0.5;
        cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
        cairo_move_to(cr, b->left, py);
        cairo_line_to(cr, b->right, py);
        cairo_stroke(cr);
        if (b->logy) snprintf(label, sizeof label, "1e%d", (int)lround(log10(y)));
        else snprintf(label, sizeof label, "%.3g", y);
        cairo_text_extents_t te;
        cairo_text_extents(cr, label, &te);
        cairo_set_source_rgb(cr, 0, 0, 0);
        cairo_move_to(cr, b->left - 6 - te.x_advance, py + 4);
        cairo_show_text(cr, label);
    }
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_rectangle(cr, floor(b->left) + 0.5, floor(b->top) + 0.5, floor(b->right - b->left),
                    floor(b->bottom - b->top));
    cairo_stroke(cr);
}

/* One series: its line (broken at undrawable points), its markers and its legend row k. */
static void plot_series(cairo_t *cr, const plot_box_t *b, const prt_figure_series_t *s, int k,
                        int *legend_row)
{
    const uint8_t *c = PRT_FIGURE_COLOURS[k];
    cairo_set_source_rgb(cr, c[0] / 255.0, c[1] / 255.0, c[2] / 255.0);
    cairo_set_line_width(cr, 2);
    double dash[2] = {6, 4};
    cairo_set_dash(cr, dash, s->dashed ? 2 : 0, 0);
    bool pen = false;
    for (size_t i = 0; i < s->n; i++) {
        double x = s->x[i], y = s->y[i];
        if (!isfinite(x) || !isfinite(y) || (b->logy && y <= 0)) {
            pen = false;
            continue;
        }
        if (pen) cairo_line_to(cr, box_x(b, x), box_y(b, y));
        else cairo_move_to(cr, box_x(b, x), box_y(b, y));
        pen = true;
    }
    cairo_stroke(cr);
    cairo_set_dash(cr, dash, 0, 0);
    for (size_t i = 0; i < s->n && !s->dashed; i++) {
        double x = s->x[i], y = s->y[i];
        if (!isfinite(x) || !isfinite(y) || (b->logy && y <= 0)) continue;
        cairo_arc(cr, box_x(b, x), box_y(b, y), 3.5, 0, 2 * M_PI);
        cairo_fill(cr);
    }
    if (!s->name || !*s->name) return;
    double ly = b->top + 16 + 18 * (*legend_row)++, lx = b->right - 250;
    cairo_set_dash(cr, dash, s->dashed ? 2 : 0, 0);
    cairo_move_to(cr, lx, ly - 4);
    cairo_line_to(cr, lx + 24, ly - 4);
    cairo_stroke(cr);
    cairo_set_dash(cr, dash, 0, 0);
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_move_to(cr, lx + 30, ly);
    cairo_show_text(cr, s->name);
}

prt_rc_t prt_figure_plot(prt_figure_t *fig, int x, int y, int w, int h,
                         const prt_figure_plot_t *plot, prt_err_t *err)
{
    if (w < 160 || h < 120)
        return prt_err_set(err, PRT_ERR_ARG, "plot: a box of %d x %d is under 160 x 120", w, h);
    if (plot->nseries < 1 || plot->nseries > PRT_FIGURE_MAX_SERIES)
        return prt_err_set(err, PRT_ERR_ARG, "plot: %zu series (1 .. %d)", plot->nseries,
                           PRT_FIGURE_MAX_SERIES);
    plot_box_t b = {.left = x + PRT_FIGURE_PLOT_LEFT, .top = y + PRT_FIGURE_PLOT_TOP,
                    .right = x + w - PRT_FIGURE_PLOT_RIGHT, .bottom = y + h - PRT_FIGURE_PLOT_BOTTOM,
                    .logy = plot->logy};
    prt_rc_t rc = plot_ranges(plot, &b.x0, &b.x1, &b.y0, &b.y1, err);
    if (rc) return rc;
    cairo_t *cr = fig->cr;
    cairo_save(cr);
    plot_axes(cr, &b);
    int legend_row = 0;
    for (size_t s = 0; s < plot->nseries; s++)
        plot_series(cr, &b, &plot->series[s], (int)s, &legend_row);
    cairo_restore(cr);
    prt_figure_text(fig, (b.left + b.right) / 2, y + 18, 15, PRT_FIGURE_CENTRE, true, plot->title);
    prt_figure_text(fig, (b.left + b.right) / 2, y + h - 10, 13, PRT_FIGURE_CENTRE, false,
                    plot->xlabel);
    text_up(cr, x + 16, (b.top + b.bottom) / 2, 13, plot->ylabel);
    return PRT_OK;
}

void prt_figure_rgb(prt_figure_t *fig, uint8_t *rgb)
{
    cairo_surface_flush(fig->surface);
    const unsigned char *data = cairo_image_surface_get_data(fig->surface);
    int stride = cairo_image_surface_get_stride(fig->surface);
    for (int j = 0; j < fig->height; j++) {
        const uint32_t *row = (const uint32_t *)(const void *)(data + (size_t)j * (size_t)stride);
        for (int i = 0; i < fig->width; i++) {
            uint8_t *p = rgb + 3 * ((size_t)j * (size_t)fig->width + (size_t)i);
            p[0] = (uint8_t)(row[i] >> 16);
            p[1] = (uint8_t)(row[i] >> 8);
            p[2] = (uint8_t)row[i];
        }
    }
}

prt_rc_t prt_figure_write_png(prt_figure_t *fig, const char *path, prt_err_t *err)
{
    uint8_t *rgb = malloc((size_t)fig->width * (size_t)fig->height * 3);
    if (!rgb) return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for the figure", path);
    prt_figure_rgb(fig, rgb);
    prt_rc_t rc = prt_png_write_rgb8_small(path, fig->width, fig->height, rgb, err);
    free(rgb);
    return rc;
}

int prt_figure_sphere_dir(int size, int px, int py, double dir[3])
{
    double u = 2.0 * (px + 0.5) / size - 1.0, v = 1.0 - 2.0 * (py + 0.5) / size;
    double r2 = u * u + v * v;
    if (r2 > 1.0) return 0;
    double w = sqrt(1.0 - r2);
    double az = PRT_FIGURE_VIEW_AZIMUTH * M_PI / 180, el = PRT_FIGURE_VIEW_ELEVATION * M_PI / 180;
    /* The viewer's frame: f towards the viewer, r to its right, up = f x r's partner. */
    double f[3] = {cos(el) * cos(az), cos(el) * sin(az), sin(el)};
    double r[3] = {-sin(az), cos(az), 0.0};
    double up[3] = {-sin(el) * cos(az), -sin(el) * sin(az), cos(el)};
    for (int k = 0; k < 3; k++) dir[k] = u * r[k] + v * up[k] + w * f[k];
    return 1;
}

void prt_figure_sign_colour(double v, double vmax, uint8_t rgb[3])
{
    const uint8_t *hue = v >= 0 ? PRT_FIGURE_POSITIVE : PRT_FIGURE_NEGATIVE;
    double b = fmin(1.0, fabs(v) / vmax);
    for (int c = 0; c < 3; c++) rgb[c] = (uint8_t)lround(hue[c] * b);
}

prt_rc_t prt_figure_sign_sphere(int size, prt_figure_fn_t f, void *ctx, uint8_t *rgb,
                                double *vmax_out, prt_err_t *err)
{
    if (size < 2 || size > PRT_FIGURE_MAX_SIDE)
        return prt_err_set(err, PRT_ERR_ARG, "sphere panel: size %d (2 .. %d)", size,
                           PRT_FIGURE_MAX_SIDE);
    double *v = malloc((size_t)size * (size_t)size * sizeof *v);
    if (!v) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for a sphere panel");
    double vmax = 0.0, dir[3];
    for (int py = 0; py < size; py++)
        for (int px = 0; px < size; px++) {
            size_t i = (size_t)py * (size_t)size + (size_t)px;
            v[i] = prt_figure_sphere_dir(size, px, py, dir) ? f(dir, ctx) : NAN;
            if (isfinite(v[i])) vmax = fmax(vmax, fabs(v[i]));
        }
    if (!(vmax > 0)) {
        free(v);
        return prt_err_set(err, PRT_ERR_ARG, "sphere panel: the function is 0 or not finite");
    }
    for (size_t i = 0; i < (size_t)size * (size_t)size; i++) {
        if (isfinite(v[i])) prt_figure_sign_colour(v[i], vmax, rgb + 3 * i);
        else memcpy(rgb + 3 * i, PRT_FIGURE_BACKGROUND, 3);
    }
    if (vmax_out) *vmax_out = vmax;
    free(v);
    return PRT_OK;
}
