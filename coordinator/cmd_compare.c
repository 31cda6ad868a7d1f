/* cmd_compare.c: `prt-coordinator compare A.exr B.exr`: how far one render's layer is from a
 * reference's (B), over the pixels both cover: relative L2 error, PSNR, largest absolute
 * error, and optionally a false-colour PNG of where the error lies.
 *
 * Definitions (also in the usage text):
 *   - the layer's three channels are read from both files: beauty = R, G, B; diffuse =
 *     diffuse.R/G/B; specular = specular.R/G/B;
 *   - compared pixels (--mask coverage, the default): those with A > 0.5 in both files,
 *     where a file without an A channel covers every pixel; --mask all: every pixel;
 *   - over the compared pixels and the three channels, with d = a - b:
 *       relerr = sqrt(sum d^2) / sqrt(sum b^2)     (B is the reference; 0 when d is all 0,
 *                                                   inf when B is all 0 and d is not)
 *       maxabs = max |d|
 *       mse    = sum d^2 / (3 * pixels)
 *       peak   = max b
 *       psnr   = 10 log10(peak^2 / mse) dB         (inf when mse = 0; -inf when peak <= 0)
 *   - heatmap: per compared pixel the luminance of |d| (0.2126 |dR| + 0.7152 |dG| +
 *     0.0722 |dB|) divided by its largest value (so 0 everywhere when the images agree),
 *     through viridis (0 -> 68,1,84; 1 -> 253,231,37), linear between 9 stops; pixels not
 *     compared are black (0,0,0). */
#include "cli.h"
#include "commands.h"

#include "exr_io.h"
#include "png_io.h"

#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The layers and their channel names. */
static const struct {
    const char *name;         /* --layer value */
    const char *channels[3];  /* EXR channel names */
} LAYERS[] = {
    {"beauty", {"R", "G", "B"}},
    {"diffuse", {"diffuse.R", "diffuse.G", "diffuse.B"}},
    {"specular", {"specular.R", "specular.G", "specular.B"}},
};
enum { NLAYERS = sizeof LAYERS / sizeof *LAYERS };

/* Viridis at t = 0, 1/8, ..., 1 (matplotlib's table, rounded to 8 bits). */
static const uint8_t VIRIDIS[9][3] = {{68, 1, 84},    {72, 40, 120},  {62, 73, 137},
                                      {49, 104, 142}, {38, 130, 142}, {31, 158, 137},
                                      {53, 183, 121}, {110, 206, 88}, {253, 231, 37}};

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator compare A.exr B.exr [--layer L] [--mask M] [--heatmap FILE.png]\n"
            "\n"
            "Compares a layer of render A with the same layer of the reference B (files written\n"
            "by `render`, or any EXR with the layer's channels; both the same size).\n"
            "\n"
            "  --layer L          beauty (R,G,B; default), diffuse (diffuse.R/G/B) or specular\n"
            "                     (specular.R/G/B)\n"
            "  --mask M           coverage (default): the pixels with A > 0.5 in both files (a\n"
            "                     file without an A channel covers every pixel); all: every pixel\n"
            "  --heatmap FILE.png a false-colour map of the error: the luminance of |A - B| over\n"
            "                     its largest value, through viridis (dark purple = 0, yellow =\n"
            "                     the largest); black where pixels are not compared\n"
            "\n"
            "Over the compared pixels and the three channels, with d = a - b:\n"
            "  relerr = ||d||_2 / ||b||_2 (B is the reference)\n"
            "  psnr   = 10 log10(peak^2 / mean d^2) dB, peak = the largest value of B\n"
            "  maxabs = max |d|\n"
            "inf when the images agree (psnr) or B is all zero (relerr). Exit status 1 when a\n"
            "file cannot be read, lacks the layer, the sizes differ or no pixel is compared;\n"
            "2 on a bad command line. The last line printed is always\n"
            "  compare: relerr=E psnr=P maxabs=M\n");
}

/* Reads the layer (and A when with_alpha) of path into img: 4 channels when the file has A,
 * else 3 (*has_alpha false). A missing layer channel is PRT_ERR_UNSUPPORTED naming every one
 * the file lacks. */
static prt_rc_t read_layer(const char *path, int layer, bool with_alpha, prt_image_t *img,
                           bool *has_alpha, prt_err_t *err)
{
    const char *names[4] = {LAYERS[layer].channels[0], LAYERS[layer].channels[1],
                            LAYERS[layer].channels[2], "A"};
    *has_alpha = false;
    prt_rc_t rc = PRT_ERR_UNSUPPORTED;
    if (with_alpha) {
        rc = prt_exr_read_channels(path, 4, names, img, err);
        if (rc == PRT_OK) {
            *has_alpha = true;
            return PRT_OK;
        }
        if (rc != PRT_ERR_UNSUPPORTED || !strstr(err->msg, "no channel '")) return rc;
    }
    if (!with_alpha || strstr(err->msg, "no channel 'A'")) {
        rc = prt_exr_read_channels(path, 3, names, img, err);
        if (rc != PRT_ERR_UNSUPPORTED || !strstr(err->msg, "no channel '")) return rc;
    }
    /* Some layer channel is missing: name them all, with the file's list. */
    char have[PRT_ERRMSG_MAX] = "";
    const char *list = strstr(err->msg, "(channels:");
    if (list) snprintf(have, sizeof have, " %s", list);
    char missing[256] = "";
    for (int k = 0; k < 3; k++) {
        prt_image_t one = {0};
        prt_err_t e1 = {0};
        prt_rc_t r1 = prt_exr_read_channels(path, 1, &names[k], &one, &e1);
        prt_image_free(&one);
        if (r1 == PRT_ERR_UNSUPPORTED && strstr(e1.msg, "no channel '")) {
            size_t n = strlen(missing);
            snprintf(missing + n, sizeof missing - n, "%s%s", n ? ", " : "", names[k]);
        }
    }
    return prt_err_set(err, PRT_ERR_UNSUPPORTED, "%s: no channel %s of layer %s%s", path,
                       missing[0] ? missing : "(unknown)", LAYERS[layer].name, have);
}

static void viridis(double t, uint8_t out[3])
{
    if (!(t > 0)) t = 0;
    if (t > 1) t = 1;
    double s = t * 8;
    int i = (int)s;
    if (i > 7) i = 7;
    double f = s - i;
    for (int c = 0; c < 3; c++)
        out[c] = (uint8_t)floor(VIRIDIS[i][c] + f * (VIRIDIS[i + 1][c] - VIRIDIS[i][c]) + 0.5);
}

static void print_value(const char *key, double v, const char *fmt)
{
    if (isinf(v)) printf("%s=%s", key, v > 0 ? "inf" : "-inf");
    else printf(fmt, key, v);
}

/* The command line. */
typedef struct compare_opts {
    const char *paths[2]; /* A.exr, the reference B.exr */
    const char *heatmap;  /* --heatmap FILE.png, or NULL */
    int layer;            /* --layer: an index into LAYERS */
    bool mask_all;        /* --mask all (else coverage) */
} compare_opts_t;

/* The value v of option a (--layer, --mask or --heatmap) into o. PRT_OK or PRT_ERR_ARG with
 * err set. */
static prt_rc_t compare_option(compare_opts_t *o, const char *a, const char *v, prt_err_t *err)
{
    if (!strcmp(a, "--heatmap")) {
        o->heatmap = v;
    } else if (!strcmp(a, "--mask")) {
        if (!strcmp(v, "all")) o->mask_all = true;
        else if (!strcmp(v, "coverage")) o->mask_all = false;
        else return prt_err_set(err, PRT_ERR_ARG, "--mask: '%s' is not one of coverage, all", v);
    } else {
        o->layer = 0;
        while (o->layer < NLAYERS && strcmp(v, LAYERS[o->layer].name)) o->layer++;
        if (o->layer == NLAYERS)
            return prt_err_set(err, PRT_ERR_ARG,
                               "--layer: '%s' is not one of beauty, diffuse, specular", v);
    }
    return PRT_OK;
}

/* The command line into o: -1 to go on, else the exit code (0 after --help, 2 for a bad
 * command line, its error printed). */
static int parse_options(int argc, char **argv, compare_opts_t *o)
{
    int npaths = 0;
    prt_err_t err = {0};
    *o = (compare_opts_t){{NULL, NULL}, NULL, 0, false};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        }
        if (!strcmp(a, "--layer") || !strcmp(a, "--mask") || !strcmp(a, "--heatmap")) {
            if (!(v = cli_value(argc, argv, &i, &err)) || compare_option(o, a, v, &err)) break;
        } else if (a[0] == '-' && a[1]) {
            prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", a);
            break;
        } else if (npaths == 2) {
            prt_err_set(&err, PRT_ERR_ARG, "one file too many: '%s' (compare takes A.exr B.exr)", a);
            break;
        } else {
            o->paths[npaths++] = a;
        }
    }
    if (!err.rc && npaths < 2)
        prt_err_set(&err, PRT_ERR_ARG, "needs two files, A.exr and the reference B.exr (try --help)");
    if (!err.rc) return -1;
    fprintf(stderr, "prt-coordinator compare: %s\n", err.msg);
    return 2;
}

/* The differences of two images over the compared pixels. */
typedef struct compare_stats {
    int W, H;                    /* the images' size */
    size_t P, pixels;            /* pixels in all, compared */
    double sum_d2, sum_b2;       /* sum d^2, sum b^2 */
    double maxabs, peak, maxlum; /* max |d|, max b, the heatmap's largest luminance */
    double relerr, mse, psnr;    /* the figures (cmd_compare.c's top comment) */
} compare_stats_t;

/* The two files' layer (and A unless --mask all), of one size, into img and alpha. */
static prt_rc_t compare_read(const compare_opts_t *o, prt_image_t img[2], bool alpha[2],
                             prt_err_t *err)
{
    for (int f = 0; f < 2; f++) {
        prt_rc_t rc = read_layer(o->paths[f], o->layer, !o->mask_all, &img[f], &alpha[f], err);
        if (rc) return rc;
    }
    if (img[0].width != img[1].width || img[0].height != img[1].height)
        return prt_err_set(err, PRT_ERR_ARG, "sizes differ: %s is %d x %d, %s is %d x %d",
                           o->paths[0], img[0].width, img[0].height, o->paths[1], img[1].width,
                           img[1].height);
    return PRT_OK;
}

/* The sums over the compared pixels into *st, and when lum is given each pixel's luminance of
 * |d| (-1 where not compared). */
static void compare_sum(const prt_image_t img[2], const bool alpha[2], float *lum,
                        compare_stats_t *st)
{
    const size_t ca = (size_t)img[0].channels, cb = (size_t)img[1].channels;
    for (size_t i = 0; i < st->P; i++) {
        const float *pa = img[0].pixels + i * ca, *pb = img[1].pixels + i * cb;
        bool in = (!alpha[0] || pa[3] > 0.5f) && (!alpha[1] || pb[3] > 0.5f);
        if (lum) lum[i] = in ? 0.0f : -1.0f;
        if (!in) continue;
        st->pixels++;
        double d[3];
        for (int c = 0; c < 3; c++) {
            d[c] = (double)pa[c] - (double)pb[c];
            st->sum_d2 += d[c] * d[c];
            st->sum_b2 += (double)pb[c] * pb[c];
            if (fabs(d[c]) > st->maxabs) st->maxabs = fabs(d[c]);
            if (pb[c] > st->peak) st->peak = pb[c];
        }
        if (lum) {
            double l = 0.2126 * fabs(d[0]) + 0.7152 * fabs(d[1]) + 0.0722 * fabs(d[2]);
            lum[i] = (float)l;
            if (l > st->maxlum) st->maxlum = l;
        }
    }
}

/* The figures of img (and lum, P floats, for the heatmap, or NULL) into *st. PRT_OK, or
 * PRT_ERR_ARG when no pixel is compared. */
static prt_rc_t compare_measure(const compare_opts_t *o, const prt_image_t img[2],
                                const bool alpha[2], float *lum, compare_stats_t *st,
                                prt_err_t *err)
{
    compare_sum(img, alpha, lum, st);
    if (st->pixels == 0)
        return prt_err_set(err, PRT_ERR_ARG, "no pixel has A > 0.5 in both %s and %s (try --mask "
                           "all)", o->paths[0], o->paths[1]);
    double sum_d2 = st->sum_d2, sum_b2 = st->sum_b2, peak = st->peak;
    st->relerr = sum_d2 == 0 ? 0 : sum_b2 == 0 ? INFINITY : sqrt(sum_d2) / sqrt(sum_b2);
    st->mse = sum_d2 / (3.0 * (double)st->pixels);
    st->psnr = st->mse == 0 ? INFINITY : peak <= 0 ? -INFINITY : 10 * log10(peak * peak / st->mse);
    return PRT_OK;
}

/* The heatmap of lum (st->maxlum its largest value; -1 where not compared: black) as a PNG
 * at path. */
static prt_rc_t write_heatmap(const char *path, const compare_stats_t *st, const float *lum,
                              prt_err_t *err)
{
    uint8_t *rgb8 = malloc(st->P * 3);
    if (!rgb8) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the heatmap");
    for (size_t i = 0; i < st->P; i++) {
        if (lum[i] < 0) memset(rgb8 + 3 * i, 0, 3);
        else viridis(st->maxlum > 0 ? lum[i] / st->maxlum : 0, rgb8 + 3 * i);
    }
    prt_rc_t rc = prt_png_write_rgb8(path, st->W, st->H, rgb8, err);
    free(rgb8);
    return rc;
}

static void print_report(const compare_opts_t *o, const bool alpha[2], const compare_stats_t *st)
{
    printf("compare: a=%s b=%s layer=%s mask=%s (A in a: %s, in b: %s)\n", o->paths[0],
           o->paths[1], LAYERS[o->layer].name, o->mask_all ? "all" : "coverage",
           alpha[0] ? "yes" : "no", alpha[1] ? "yes" : "no");
    printf("compare: width=%d height=%d pixels=%zu of %zu\n", st->W, st->H, st->pixels, st->P);
    printf("compare: peak=%.9g mse=%.9g\n", st->peak, st->mse);
    if (o->heatmap)
        printf("compare: heatmap=%s (yellow = luminance error %.9g)\n", o->heatmap, st->maxlum);
    printf("compare: ");
    print_value("relerr", st->relerr, "%s=%.9g");
    printf(" ");
    print_value("psnr", st->psnr, "%s=%.6f");
    printf(" ");
    print_value("maxabs", st->maxabs, "%s=%.9g");
    printf("\n");
    fflush(stdout);
}

int cmd_compare(int argc, char **argv)
{
    compare_opts_t o;
    int code = parse_options(argc, argv, &o);
    if (code >= 0) return code;
    code = 1;
    prt_err_t err = {0};
    prt_image_t img[2] = {{0}, {0}};
    bool alpha[2] = {false, false};
    float *lum = NULL;
    compare_stats_t st = {.peak = -INFINITY};
    if (compare_read(&o, img, alpha, &err)) goto fail;
    st.W = img[0].width;
    st.H = img[0].height;
    st.P = (size_t)st.W * (size_t)st.H;
    if (o.heatmap && !(lum = malloc(st.P * sizeof *lum))) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory for the heatmap");
        goto fail;
    }
    if (compare_measure(&o, img, alpha, lum, &st, &err) ||
        (o.heatmap && write_heatmap(o.heatmap, &st, lum, &err)))
        goto fail;
    print_report(&o, alpha, &st);
    code = 0;
fail:
    if (code) fprintf(stderr, "prt-coordinator compare: %s\n", err.msg);
    prt_image_free(&img[0]);
    prt_image_free(&img[1]);
    free(lum);
    return code;
}
