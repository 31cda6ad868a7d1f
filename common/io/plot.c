/* plot.c: line plots into an RGB8 image (plot.h): a 5x7 bitmap font, Bresenham lines clipped
 * by Liang-Barsky, markers, ticks, legend. */
#include "plot.h"

#include "png_io.h"

#include <assert.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const uint8_t PRT_PLOT_COLOURS[PRT_PLOT_MAX_SERIES][3] = {
    {31, 119, 180}, {255, 127, 14}, {44, 160, 44},   {214, 39, 40},
    {148, 103, 189}, {140, 86, 75}, {227, 119, 194}, {23, 190, 207}};

/* The font: ASCII 32..126, 5 columns of 7 rows each, bit 0 = the top row. */
static const uint8_t font5x7[95][5] = {
    {0x00, 0x00, 0x00, 0x00, 0x00}, /* ' ' */ {0x00, 0x00, 0x5F, 0x00, 0x00}, /* ! */
    {0x00, 0x07, 0x00, 0x07, 0x00}, /* " */   {0x14, 0x7F, 0x14, 0x7F, 0x14}, /* # */
    {0x24, 0x2A, 0x7F, 0x2A, 0x12}, /* $ */   {0x23, 0x13, 0x08, 0x64, 0x62}, /* % */
    {0x36, 0x49, 0x55, 0x22, 0x50}, /* & */   {0x00, 0x05, 0x03, 0x00, 0x00}, /* ' */
    {0x00, 0x1C, 0x22, 0x41, 0x00}, /* ( */   {0x00, 0x41, 0x22, 0x1C, 0x00}, /* ) */
    {0x14, 0x08, 0x3E, 0x08, 0x14}, /* * */   {0x08, 0x08, 0x3E, 0x08, 0x08}, /* + */
    {0x00, 0x50, 0x30, 0x00, 0x00}, /* , */   {0x08, 0x08, 0x08, 0x08, 0x08}, /* - */
    {0x00, 0x60, 0x60, 0x00, 0x00}, /* . */   {0x20, 0x10, 0x08, 0x04, 0x02}, /* / */
    {0x3E, 0x51, 0x49, 0x45, 0x3E}, /* 0 */   {0x00, 0x42, 0x7F, 0x40, 0x00}, /* 1 */
    {0x42, 0x61, 0x51, 0x49, 0x46}, /* 2 */   {0x21, 0x41, 0x45, 0x4B, 0x31}, /* 3 */
    {0x18, 0x14, 0x12, 0x7F, 0x10}, /* 4 */   {0x27, 0x45, 0x45, 0x45, 0x39}, /* 5 */
    {0x3C, 0x4A, 0x49, 0x49, 0x30}, /* 6 */   {0x01, 0x71, 0x09, 0x05, 0x03}, /* 7 */
    {0x36, 0x49, 0x49, 0x49, 0x36}, /* 8 */   {0x06, 0x49, 0x49, 0x29, 0x1E}, /* 9 */
    {0x00, 0x36, 0x36, 0x00, 0x00}, /* : */   {0x00, 0x56, 0x36, 0x00, 0x00}, /* ; */
    {0x08, 0x14, 0x22, 0x41, 0x00}, /* < */   {0x14, 0x14, 0x14, 0x14, 0x14}, /* = */
    {0x00, 0x41, 0x22, 0x14, 0x08}, /* > */   {0x02, 0x01, 0x51, 0x09, 0x06}, /* ? */
    {0x32, 0x49, 0x79, 0x41, 0x3E}, /* @ */   {0x7E, 0x11, 0x11, 0x11, 0x7E}, /* A */
    {0x7F, 0x49, 0x49, 0x49, 0x36}, /* B */   {0x3E, 0x41, 0x41, 0x41, 0x22}, /* C */
    {0x7F, 0x41, 0x41, 0x22, 0x1C}, /* D */   {0x7F, 0x49, 0x49, 0x49, 0x41}, /* E */
    {0x7F, 0x09, 0x09, 0x09, 0x01}, /* F */   {0x3E, 0x41, 0x49, 0x49, 0x7A}, /* G */
    {0x7F, 0x08, 0x08, 0x08, 0x7F}, /* H */   {0x00, 0x41, 0x7F, 0x41, 0x00}, /* I */
    {0x20, 0x40, 0x41, 0x3F, 0x01}, /* J */   {0x7F, 0x08, 0x14, 0x22, 0x41}, /* K */
    {0x7F, 0x40, 0x40, 0x40, 0x40}, /* L */   {0x7F, 0x02, 0x0C, 0x02, 0x7F}, /* M */
    {0x7F, 0x04, 0x08, 0x10, 0x7F}, /* N */   {0x3E, 0x41, 0x41, 0x41, 0x3E}, /* O */
    {0x7F, 0x09, 0x09, 0x09, 0x06}, /* P */   {0x3E, 0x41, 0x51, 0x21, 0x5E}, /* Q */
    {0x7F, 0x09, 0x19, 0x29, 0x46}, /* R */   {0x46, 0x49, 0x49, 0x49, 0x31}, /* S */
    {0x01, 0x01, 0x7F, 0x01, 0x01}, /* T */   {0x3F, 0x40, 0x40, 0x40, 0x3F}, /* U */
    {0x1F, 0x20, 0x40, 0x20, 0x1F}, /* V */   {0x3F, 0x40, 0x38, 0x40, 0x3F}, /* W */
    {0x63, 0x14, 0x08, 0x14, 0x63}, /* X */   {0x07, 0x08, 0x70, 0x08, 0x07}, /* Y */
    {0x61, 0x51, 0x49, 0x45, 0x43}, /* Z */   {0x00, 0x7F, 0x41, 0x41, 0x00}, /* [ */
    {0x02, 0x04, 0x08, 0x10, 0x20}, /* \ */   {0x00, 0x41, 0x41, 0x7F, 0x00}, /* ] */
    {0x04, 0x02, 0x01, 0x02, 0x04}, /* ^ */   {0x40, 0x40, 0x40, 0x40, 0x40}, /* _ */
    {0x00, 0x01, 0x02, 0x04, 0x00}, /* ` */   {0x20, 0x54, 0x54, 0x54, 0x78}, /* a */
    {0x7F, 0x48, 0x44, 0x44, 0x38}, /* b */   {0x38, 0x44, 0x44, 0x44, 0x20}, /* c */
    {0x38, 0x44, 0x44, 0x48, 0x7F}, /* d */   {0x38, 0x54, 0x54, 0x54, 0x18}, /* e */
    {0x08, 0x7E, 0x09, 0x01, 0x02}, /* f */   {0x0C, 0x52, 0x52, 0x52, 0x3E}, /* g */
    {0x7F, 0x08, 0x04, 0x04, 0x78}, /* h */   {0x00, 0x44, 0x7D, 0x40, 0x00}, /* i */
    {0x20, 0x40, 0x44, 0x3D, 0x00}, /* j */   {0x7F, 0x10, 0x28, 0x44, 0x00}, /* k */
    {0x00, 0x41, 0x7F, 0x40, 0x00}, /* l */   {0x7C, 0x04, 0x18, 0x04, 0x78}, /* m */
    {0x7C, 0x08, 0x04, 0x04, 0x78}, /* n */   {0x38, 0x44, 0x44, 0x44, 0x38}, /* o */
    {0x7C, 0x14, 0x14, 0x14, 0x08}, /* p */   {0x08, 0x14, 0x14, 0x18, 0x7C}, /* q */
    {0x7C, 0x08, 0x04, 0x04, 0x08}, /* r */   {0x48, 0x54, 0x54, 0x54, 0x20}, /* s */
    {0x04, 0x3F, 0x44, 0x40, 0x20}, /* t */   {0x3C, 0x40, 0x40, 0x20, 0x7C}, /* u */
    {0x1C, 0x20, 0x40, 0x20, 0x1C}, /* v */   {0x3C, 0x40, 0x30, 0x40, 0x3C}, /* w */
    {0x44, 0x28, 0x10, 0x28, 0x44}, /* x */   {0x0C, 0x50, 0x50, 0x50, 0x3C}, /* y */
    {0x44, 0x64, 0x54, 0x4C, 0x44}, /* z */   {0x00, 0x08, 0x36, 0x41, 0x00}, /* { */
    {0x00, 0x00, 0x7F, 0x00, 0x00}, /* | */   {0x00, 0x41, 0x36, 0x08, 0x00}, /* } */
    {0x08, 0x04, 0x08, 0x10, 0x08}, /* ~ */
};

static const uint8_t BLACK[3] = {0, 0, 0};
static const uint8_t WHITE[3] = {255, 255, 255};
static const uint8_t GRID[3] = {225, 225, 225};

typedef struct plot_series {
    char name[PRT_PLOT_MAX_TEXT + 1]; /* legend text, "" for none */
    size_t n;                         /* points */
    double *x, *y;                    /* n values each, owned */
} plot_series_t;

struct prt_plot {
    int width, height;                  /* image size in pixels */
    char title[PRT_PLOT_MAX_TEXT + 1];  /* "" for none */
    char xlabel[PRT_PLOT_MAX_TEXT + 1]; /* x axis title */
    char ylabel[PRT_PLOT_MAX_TEXT + 1]; /* y axis title */
    bool logy;                          /* log-scale y axis */
    bool fixed_x, fixed_y;              /* ranges set by the caller */
    double xlo, xhi, ylo, yhi;          /* the fixed ranges (valid when fixed_*) */
    size_t nseries;                     /* series used */
    plot_series_t series[PRT_PLOT_MAX_SERIES]; /* in the order added */
};

/* The drawing target and the mapping of one render. */
typedef struct canvas {
    uint8_t *rgb;          /* width * height * 3 */
    int w, h;              /* size */
    int x0, x1, y0, y1;    /* plot area, inclusive */
    double xlo, xhi;       /* x range */
    double Ylo, Yhi;       /* y range, in log10 on a log axis */
    bool logy;             /* log y axis */
} canvas_t;

prt_plot_t *prt_plot_new(int width, int height)
{
    if (width < PRT_PLOT_MIN_WIDTH || width > PRT_PLOT_MAX_SIDE || height < PRT_PLOT_MIN_HEIGHT ||
        height > PRT_PLOT_MAX_SIDE)
        return NULL;
    prt_plot_t *p = calloc(1, sizeof *p);
    if (!p) return NULL;
    p->width = width;
    p->height = height;
    return p;
}

void prt_plot_destroy(prt_plot_t **self_p)
{
    if (!self_p || !*self_p) return;
    prt_plot_t *p = *self_p;
    for (size_t k = 0; k < p->nseries; k++) {
        free(p->series[k].x);
        free(p->series[k].y);
    }
    free(p);
    *self_p = NULL;
}

static void copy_text(char *dst, const char *src)
{
    size_t n = 0;
    if (src)
        for (; src[n] && n < PRT_PLOT_MAX_TEXT; n++) dst[n] = src[n];
    dst[n] = '\0';
}

void prt_plot_title(prt_plot_t *plot, const char *text) { assert(plot); copy_text(plot->title, text); }
void prt_plot_xlabel(prt_plot_t *plot, const char *text) { assert(plot); copy_text(plot->xlabel, text); }
void prt_plot_ylabel(prt_plot_t *plot, const char *text) { assert(plot); copy_text(plot->ylabel, text); }
void prt_plot_logy(prt_plot_t *plot, bool logy) { assert(plot); plot->logy = logy; }

static prt_rc_t check_range(const char *axis, double lo, double hi, prt_err_t *err)
{
    if (!isfinite(lo) || !isfinite(hi) || !(lo < hi))
        return prt_err_set(err, PRT_ERR_ARG, "plot: %s range [%g, %g] is not finite with lo < hi",
                           axis, lo, hi);
    return PRT_OK;
}

prt_rc_t prt_plot_xrange(prt_plot_t *plot, double lo, double hi, prt_err_t *err)
{
    assert(plot);
    prt_rc_t rc = check_range("x", lo, hi, err);
    if (rc) return rc;
    plot->fixed_x = true;
    plot->xlo = lo;
    plot->xhi = hi;
    return PRT_OK;
}

prt_rc_t prt_plot_yrange(prt_plot_t *plot, double lo, double hi, prt_err_t *err)
{
    assert(plot);
    prt_rc_t rc = check_range("y", lo, hi, err);
    if (rc) return rc;
    plot->fixed_y = true;
    plot->ylo = lo;
    plot->yhi = hi;
    return PRT_OK;
}

prt_rc_t prt_plot_series(prt_plot_t *plot, const char *name, size_t n, const double *x,
                         const double *y, prt_err_t *err)
{
    assert(plot && x && y);
    if (n == 0 || n > PRT_PLOT_MAX_POINTS)
        return prt_err_set(err, PRT_ERR_ARG, "plot: series '%s' has %zu points (1 .. %d)",
                           name ? name : "", n, PRT_PLOT_MAX_POINTS);
    if (plot->nseries == PRT_PLOT_MAX_SERIES)
        return prt_err_set(err, PRT_ERR_ARG, "plot: more than %d series", PRT_PLOT_MAX_SERIES);
    plot_series_t *s = &plot->series[plot->nseries];
    s->x = malloc(n * sizeof *s->x);
    s->y = malloc(n * sizeof *s->y);
    if (!s->x || !s->y) {
        free(s->x);
        free(s->y);
        s->x = s->y = NULL;
        return prt_err_set(err, PRT_ERR_NOMEM, "plot: out of memory for %zu points", n);
    }
    memcpy(s->x, x, n * sizeof *x);
    memcpy(s->y, y, n * sizeof *y);
    s->n = n;
    copy_text(s->name, name);
    plot->nseries++;
    return PRT_OK;
}

/* ---- pixels, lines, text ---- */

static void put(const canvas_t *c, long x, long y, const uint8_t col[3])
{
    if (x < 0 || y < 0 || x >= c->w || y >= c->h) return;
    uint8_t *p = c->rgb + ((size_t)y * (size_t)c->w + (size_t)x) * 3;
    p[0] = col[0];
    p[1] = col[1];
    p[2] = col[2];
}

/* A pixel inside the plot area only. */
static void put_area(const canvas_t *c, long x, long y, const uint8_t col[3])
{
    if (x < c->x0 || x > c->x1 || y < c->y0 || y > c->y1) return;
    put(c, x, y, col);
}

static void fill_rect(const canvas_t *c, long xa, long ya, long xb, long yb, const uint8_t col[3])
{
    for (long y = ya; y <= yb; y++)
        for (long x = xa; x <= xb; x++) put(c, x, y, col);
}

/* Bresenham's line from (xa, ya) to (xb, yb), both ends included, clipped to the image. */
static void line(const canvas_t *c, long xa, long ya, long xb, long yb, const uint8_t col[3])
{
    long dx = labs(xb - xa), dy = -labs(yb - ya);
    long sx = xa < xb ? 1 : -1, sy = ya < yb ? 1 : -1, e = dx + dy;
    for (;;) {
        put(c, xa, ya, col);
        if (xa == xb && ya == yb) break;
        long e2 = 2 * e;
        if (e2 >= dy) {
            e += dy;
            xa += sx;
        }
        if (e2 <= dx) {
            e += dx;
            ya += sy;
        }
    }
}

/* Liang-Barsky: clips the segment to the plot area; false when nothing is left. */
static bool clip(const canvas_t *c, double *xa, double *ya, double *xb, double *yb)
{
    double t0 = 0, t1 = 1, dx = *xb - *xa, dy = *yb - *ya;
    const double p[4] = {-dx, dx, -dy, dy};
    const double q[4] = {*xa - c->x0, c->x1 - *xa, *ya - c->y0, c->y1 - *ya};
    for (int i = 0; i < 4; i++) {
        if (p[i] == 0) {
            if (q[i] < 0) return false;
            continue;
        }
        double t = q[i] / p[i];
        if (p[i] < 0) {
            if (t > t1) return false;
            if (t > t0) t0 = t;
        } else {
            if (t < t0) return false;
            if (t < t1) t1 = t;
        }
    }
    double ax = *xa + t0 * dx, ay = *ya + t0 * dy, bx = *xa + t1 * dx, by = *ya + t1 * dy;
    *xa = ax;
    *ya = ay;
    *xb = bx;
    *yb = by;
    return true;
}

static int glyph_index(char ch)
{
    unsigned char u = (unsigned char)ch;
    return u >= 32 && u <= 126 ? u - 32 : '?' - 32;
}

/* Pixels of a string: 6 columns a character (5 and a space) at scale s, less the last space. */
static long text_width(const char *s, int scale)
{
    size_t n = strlen(s);
    return n ? (long)(6 * n - 1) * scale : 0;
}

/* Draws s with its top-left corner at (x, y), each font pixel s x s. */
static void text(const canvas_t *c, long x, long y, const char *s, int scale, const uint8_t col[3])
{
    for (; *s; s++, x += 6 * scale) {
        const uint8_t *g = font5x7[glyph_index(*s)];
        for (int gx = 0; gx < 5; gx++)
            for (int gy = 0; gy < 7; gy++)
                if (g[gx] >> gy & 1)
                    fill_rect(c, x + gx * scale, y + gy * scale, x + gx * scale + scale - 1,
                              y + gy * scale + scale - 1, col);
    }
}

/* Draws s turned a quarter counter-clockwise (reading upwards): the glyphs' tops face left,
 * column x is the glyphs' top, row y the bottom of the first character. */
static void text_up(const canvas_t *c, long x, long y, const char *s, const uint8_t col[3])
{
    for (; *s; s++, y -= 6) {
        const uint8_t *g = font5x7[glyph_index(*s)];
        for (int gx = 0; gx < 5; gx++)
            for (int gy = 0; gy < 7; gy++)
                if (g[gx] >> gy & 1) put(c, x + gy, y - gx, col);
    }
}

/* ---- mapping and ticks ---- */

static bool drawn(const canvas_t *c, double x, double y)
{
    return isfinite(x) && isfinite(y) && (!c->logy || y > 0);
}

static double map_x(const canvas_t *c, double x)
{
    return c->x0 + (x - c->xlo) / (c->xhi - c->xlo) * (c->x1 - c->x0);
}

static double map_y(const canvas_t *c, double y)
{
    double Y = c->logy ? log10(y) : y;
    return c->y1 - (Y - c->Ylo) / (c->Yhi - c->Ylo) * (c->y1 - c->y0);
}

static long px_round(double v) { return (long)floor(v + 0.5); }

/* The nice step (1, 2 or 5 times a power of ten) nearest to span / 5. */
static double nice_step(double span)
{
    double raw = span / 5, mag = pow(10, floor(log10(raw))), f = raw / mag;
    return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * mag;
}

static void marker(const canvas_t *c, int shape, long cx, long cy, const uint8_t col[3])
{
    for (int dy = -3; dy <= 3; dy++)
        for (int dx = -3; dx <= 3; dx++) {
            int ax = abs(dx), ay = abs(dy);
            bool on;
            switch (shape) {
            case 0: on = dx * dx + dy * dy <= 10; break;                 /* circle */
            case 1: on = ax <= 3 && ay <= 3; break;                      /* square */
            case 2: on = 2 * ax <= dy + 3; break;                        /* triangle up */
            case 3: on = ax + ay <= 3; break;                            /* diamond */
            case 4: on = ax == ay; break;                                /* x */
            case 5: on = dx == 0 || dy == 0; break;                      /* plus */
            case 6: on = 2 * ax <= 3 - dy; break;                        /* triangle down */
            default: on = dx == 0 || dy == 0 || ax == ay; break;         /* star */
            }
            if (on) put_area(c, cx + dx, cy + dy, col);
        }
}

/* Fills in the automatic ranges; PRT_ERR_ARG when nothing can be drawn. */
static prt_rc_t ranges(const prt_plot_t *p, canvas_t *c, double *ystep, prt_err_t *err)
{
    double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
    size_t count = 0;
    for (size_t k = 0; k < p->nseries; k++)
        for (size_t i = 0; i < p->series[k].n; i++) {
            double x = p->series[k].x[i], y = p->series[k].y[i];
            if (!drawn(c, x, y)) continue;
            count++;
            if (x < xmin) xmin = x;
            if (x > xmax) xmax = x;
            if (y < ymin) ymin = y;
            if (y > ymax) ymax = y;
        }
    if (count == 0)
        return prt_err_set(err, PRT_ERR_ARG, "plot: no point to draw (%s)",
                           p->nseries == 0 ? "no series"
                           : c->logy       ? "none finite with y > 0 on the log axis"
                                           : "none finite");
    if (p->fixed_x) {
        c->xlo = p->xlo;
        c->xhi = p->xhi;
    } else if (xmin == xmax) {
        c->xlo = xmin - 1;
        c->xhi = xmax + 1;
    } else {
        c->xlo = xmin;
        c->xhi = xmax;
    }
    if (c->logy) {
        if (p->fixed_y) {
            if (!(p->ylo > 0))
                return prt_err_set(err, PRT_ERR_ARG, "plot: y range [%g, %g] on a log axis needs "
                                   "lo > 0", p->ylo, p->yhi);
            c->Ylo = log10(p->ylo);
            c->Yhi = log10(p->yhi);
        } else {
            c->Ylo = floor(log10(ymin));
            c->Yhi = ceil(log10(ymax));
            if (c->Ylo == c->Yhi) {
                c->Ylo -= 1;
                c->Yhi += 1;
            }
        }
        *ystep = 1;
    } else if (p->fixed_y) {
        c->Ylo = p->ylo;
        c->Yhi = p->yhi;
        *ystep = nice_step(c->Yhi - c->Ylo);
    } else {
        if (ymin == ymax) {
            ymin -= 1;
            ymax += 1;
        }
        *ystep = nice_step(ymax - ymin);
        c->Ylo = floor(ymin / *ystep) * *ystep;
        c->Yhi = ceil(ymax / *ystep) * *ystep;
    }
    return PRT_OK;
}

/* One tick on the x axis (len px down from the frame) with an optional label and grid line. */
static void x_tick(const canvas_t *c, long px, int len, const char *label)
{
    if (label) line(c, px, c->y0 + 1, px, c->y1 - 1, GRID);
    line(c, px, c->y1 + 1, px, c->y1 + len, BLACK);
    if (label) text(c, px - text_width(label, 1) / 2, c->y1 + 9, label, 1, BLACK);
}

static void y_tick(const canvas_t *c, long py, int len, const char *label)
{
    if (label) line(c, c->x0 + 1, py, c->x1 - 1, py, GRID);
    line(c, c->x0 - 1, py, c->x0 - len, py, BLACK);
    if (label) text(c, c->x0 - 9 - text_width(label, 1), py - 3, label, 1, BLACK);
}

/* Labels of linear ticks: the multiple of step, with rounding noise and -0 removed. */
static void linear_label(char *buf, size_t cap, double v, double step)
{
    v = round(v / step) * step;
    if (fabs(v) < step * 1e-9) v = 0;
    snprintf(buf, cap, "%.6g", v);
}

static void axes(const canvas_t *c, double xstep, double ystep)
{
    char buf[64];
    /* x ticks: multiples of the step inside the range (a tiny slack for rounding). */
    double slack = 1e-9 * xstep;
    for (double k = ceil((c->xlo - slack) / xstep); k * xstep <= c->xhi + slack; k++) {
        linear_label(buf, sizeof buf, k * xstep, xstep);
        x_tick(c, px_round(map_x(c, k * xstep)), 6, buf);
    }
    if (c->logy) {
        long d0 = (long)ceil(c->Ylo - 1e-9), d1 = (long)floor(c->Yhi + 1e-9);
        long every = (d1 - d0 + 1 > 10) ? (d1 - d0 + 9) / 10 : 1;
        for (long d = (long)floor(c->Ylo); d <= (long)ceil(c->Yhi); d++) {
            for (int m = 2; m <= 9; m++) {
                double Y = (double)d + log10(m);
                if (Y < c->Ylo || Y > c->Yhi) continue;
                y_tick(c, px_round(c->y1 - (Y - c->Ylo) / (c->Yhi - c->Ylo) * (c->y1 - c->y0)), 3,
                       NULL);
            }
            if (d < d0 || d > d1) continue;
            snprintf(buf, sizeof buf, "1e%ld", d);
            long py = px_round(c->y1 - ((double)d - c->Ylo) / (c->Yhi - c->Ylo) * (c->y1 - c->y0));
            y_tick(c, py, 6, (d - d0) % every == 0 ? buf : NULL);
            if ((d - d0) % every) line(c, c->x0 + 1, py, c->x1 - 1, py, GRID);
        }
    } else {
        double slack_y = 1e-9 * ystep;
        for (double k = ceil((c->Ylo - slack_y) / ystep); k * ystep <= c->Yhi + slack_y; k++) {
            linear_label(buf, sizeof buf, k * ystep, ystep);
            y_tick(c, px_round(map_y(c, k * ystep)), 6, buf);
        }
    }
}

static void legend(const prt_plot_t *p, const canvas_t *c)
{
    size_t rows = 0;
    long widest = 0;
    for (size_t k = 0; k < p->nseries; k++)
        if (p->series[k].name[0]) {
            rows++;
            long w = text_width(p->series[k].name, 1);
            if (w > widest) widest = w;
        }
    if (rows == 0) return;
    long bw = 6 + 24 + 6 + widest + 6, bh = 4 + 12 * (long)rows;
    long right = c->x1 - 8, top = c->y0 + 8, left = right - bw;
    fill_rect(c, left, top, right, top + bh, WHITE);
    line(c, left, top, right, top, BLACK);
    line(c, left, top + bh, right, top + bh, BLACK);
    line(c, left, top, left, top + bh, BLACK);
    line(c, right, top, right, top + bh, BLACK);
    long row = 0;
    for (size_t k = 0; k < p->nseries; k++) {
        if (!p->series[k].name[0]) continue;
        long cy = top + 8 + 12 * row++;
        line(c, left + 6, cy, left + 30, cy, PRT_PLOT_COLOURS[k]);
        marker(c, (int)k, left + 18, cy, PRT_PLOT_COLOURS[k]);
        text(c, left + 36, cy - 3, p->series[k].name, 1, BLACK);
    }
}

prt_rc_t prt_plot_render(const prt_plot_t *p, uint8_t *rgb, prt_err_t *err)
{
    assert(p && rgb);
    canvas_t c = {0};
    c.rgb = rgb;
    c.w = p->width;
    c.h = p->height;
    c.x0 = PRT_PLOT_MARGIN_LEFT;
    c.x1 = p->width - 1 - PRT_PLOT_MARGIN_RIGHT;
    c.y0 = PRT_PLOT_MARGIN_TOP;
    c.y1 = p->height - 1 - PRT_PLOT_MARGIN_BOTTOM;
    c.logy = p->logy;
    double ystep = 1;
    prt_rc_t rc = ranges(p, &c, &ystep, err);
    if (rc) return rc;
    memset(rgb, 255, (size_t)c.w * (size_t)c.h * 3);

    axes(&c, nice_step(c.xhi - c.xlo), ystep);
    line(&c, c.x0, c.y0, c.x1, c.y0, BLACK);
    line(&c, c.x0, c.y1, c.x1, c.y1, BLACK);
    line(&c, c.x0, c.y0, c.x0, c.y1, BLACK);
    line(&c, c.x1, c.y0, c.x1, c.y1, BLACK);
    if (p->title[0])
        text(&c, (c.x0 + c.x1) / 2 - text_width(p->title, 2) / 2, PRT_PLOT_TITLE_TOP, p->title, 2,
             BLACK);
    if (p->xlabel[0])
        text(&c, (c.x0 + c.x1) / 2 - text_width(p->xlabel, 1) / 2, c.y1 + 28, p->xlabel, 1, BLACK);
    if (p->ylabel[0])
        text_up(&c, 8, (c.y0 + c.y1) / 2 + text_width(p->ylabel, 1) / 2, p->ylabel, BLACK);

    for (size_t k = 0; k < p->nseries; k++) {
        const plot_series_t *s = &p->series[k];
        for (size_t i = 1; i < s->n; i++) {
            if (!drawn(&c, s->x[i - 1], s->y[i - 1]) || !drawn(&c, s->x[i], s->y[i])) continue;
            double xa = map_x(&c, s->x[i - 1]), ya = map_y(&c, s->y[i - 1]);
            double xb = map_x(&c, s->x[i]), yb = map_y(&c, s->y[i]);
            if (!isfinite(xa) || !isfinite(ya) || !isfinite(xb) || !isfinite(yb)) continue;
            if (clip(&c, &xa, &ya, &xb, &yb))
                line(&c, px_round(xa), px_round(ya), px_round(xb), px_round(yb),
                     PRT_PLOT_COLOURS[k]);
        }
    }
    for (size_t k = 0; k < p->nseries; k++) {
        const plot_series_t *s = &p->series[k];
        for (size_t i = 0; i < s->n; i++) {
            if (!drawn(&c, s->x[i], s->y[i])) continue;
            double X = map_x(&c, s->x[i]), Y = map_y(&c, s->y[i]);
            if (X < c.x0 - 0.5 || X > c.x1 + 0.5 || Y < c.y0 - 0.5 || Y > c.y1 + 0.5) continue;
            marker(&c, (int)k, px_round(X), px_round(Y), PRT_PLOT_COLOURS[k]);
        }
    }
    legend(p, &c);
    return PRT_OK;
}

prt_rc_t prt_plot_write_png(const prt_plot_t *plot, const char *path, prt_err_t *err)
{
    assert(plot && path);
    uint8_t *rgb = malloc((size_t)plot->width * (size_t)plot->height * 3);
    if (!rgb) return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for the plot", path);
    prt_rc_t rc = prt_plot_render(plot, rgb, err);
    if (rc == PRT_OK) rc = prt_png_write_rgb8(path, plot->width, plot->height, rgb, err);
    free(rgb);
    return rc;
}
