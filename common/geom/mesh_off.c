/* mesh_off.c: the ASCII OFF reader of prt_mesh_load, streaming the file through one block of
 * memory, with the checks and messages of the OpenMesh path's pre-check (mesh_openmesh.cpp)
 * and the values OpenMesh's reader takes (each coordinate read as a float by strtof, as an
 * std::istream reads it). docs/kernels.md (Meshes) has the grammar. */
#include "mesh_impl.h"

#include <sys/stat.h>

#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define OFF_BLOCK (1u << 20) /* bytes read from the file at a time */
#define OFF_KEPT 64          /* bytes kept of a token that crosses a block's end: more than
                                any check reads (a count has <= 19, a real < 64) */
#define OFF_SHOWN 24         /* bytes of a token shown in a message */

/* ---------------------------------------------------------------------------------------
 * The number syntax (shared with the OpenMesh path's pre-check). */

bool prt_mesh_parse_count(const char *t, size_t n, unsigned long long *out)
{
    if (n == 0 || n > 19) return false;
    unsigned long long v = 0;
    for (size_t i = 0; i < n; i++) {
        if (t[i] < '0' || t[i] > '9') return false;
        v = v * 10 + (unsigned)(t[i] - '0');
    }
    *out = v;
    return true;
}

/* The digits from t[*i], *i moved past them; returns how many. */
static size_t digit_run(const char *t, size_t n, size_t *i)
{
    size_t k = 0;
    while (*i < n && t[*i] >= '0' && t[*i] <= '9') (*i)++, k++;
    return k;
}

/* Whether a token is a decimal number as std::istream reads one (no hex, nan or inf). */
static bool decimal_syntax(const char *t, size_t n)
{
    size_t i = 0, digits;
    if (i < n && (t[i] == '+' || t[i] == '-')) i++;
    digits = digit_run(t, n, &i);
    if (i < n && t[i] == '.') i++, digits += digit_run(t, n, &i);
    if (digits == 0) return false;
    if (i < n && (t[i] == 'e' || t[i] == 'E')) {
        i++;
        if (i < n && (t[i] == '+' || t[i] == '-')) i++;
        if (digit_run(t, n, &i) == 0) return false;
    }
    return i == n;
}

int prt_mesh_parse_real(const char *t, size_t n, double *out)
{
    char buf[64];
    if (n == 0 || n >= sizeof buf) return -1;
    memcpy(buf, t, n);
    buf[n] = '\0';
    char *e = NULL;
    double v = strtod(buf, &e);
    if (e != buf + n) return -1;
    *out = v;
    if (!isfinite(v) || fabs(v) > FLT_MAX) return 1;
    return decimal_syntax(t, n) ? 0 : -2;
}

/* ---------------------------------------------------------------------------------------
 * The file as a stream of tokens. */

typedef struct off_in {
    const char *path;   /* starts every message */
    int fd;             /* the open file */
    char *buf;          /* OFF_BLOCK bytes and a NUL after the last read */
    size_t pos, len;    /* the unread bytes are buf[pos .. len) */
    uint64_t offset;    /* file offset of buf[0] */
    uint64_t size;      /* the file's size when opened */
    uint64_t line;      /* line number of buf[pos], from 1 */
    prt_rc_t failed;    /* PRT_OK, or the code of a failed read (err is set) */
    char kept[OFF_KEPT + 1]; /* the head of a token that crossed a block's end, NUL ended */
    prt_err_t *err;     /* the failure's message */
} off_in_t;

static prt_rc_t off_fail(off_in_t *in, prt_rc_t rc, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Sets err to "PATH: message" and returns rc. */
static prt_rc_t off_fail(off_in_t *in, prt_rc_t rc, const char *fmt, ...)
{
    char msg[PRT_ERRMSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return prt_err_set(in->err, rc, "%s: %s", in->path, msg);
}

/* A token as a message shows it: at most 24 bytes, non-printable ones as '?', "..." after a
 * longer one. This function can't fail. */
static const char *shown(const char *t, size_t n, char out[OFF_SHOWN + 4])
{
    size_t i;
    for (i = 0; i < n && i < OFF_SHOWN; i++) out[i] = (t[i] >= 0x20 && t[i] < 0x7f) ? t[i] : '?';
    if (n > OFF_SHOWN) memcpy(out + i, "...", 3), i += 3;
    out[i] = '\0';
    return out;
}

static bool is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

/* Reads the next block after the current one. Returns false at the end of the file or on a
 * failed read (in->failed, err set). */
static bool refill(off_in_t *in)
{
    if (in->failed) return false;
    in->offset += in->len;
    in->pos = in->len = 0;
    ssize_t n;
    do n = read(in->fd, in->buf, OFF_BLOCK);
    while (n < 0 && errno == EINTR);
    if (n < 0) {
        in->failed = off_fail(in, PRT_ERR_IO, "cannot read: %s", strerror(errno));
        return false;
    }
    in->len = (size_t)n;
    in->buf[in->len] = '\0';
    return n > 0;
}

/* Bytes of the file after the current position (what the checks of counts compare with). */
static uint64_t bytes_left(const off_in_t *in)
{
    uint64_t at = in->offset + in->pos;
    return in->size > at ? in->size - at : 0;
}

/* The next whitespace-separated token: *t (NUL ended after at most OFF_KEPT bytes of it) and
 * its whole length *n; false at the end of the file (or a failed read). */
static bool next_token(off_in_t *in, const char **t, size_t *n)
{
    for (;;) {
        while (in->pos < in->len && is_space(in->buf[in->pos]))
            in->line += in->buf[in->pos++] == '\n';
        if (in->pos < in->len) break;
        if (!refill(in)) return false;
    }
    size_t start = in->pos;
    while (in->pos < in->len && !is_space(in->buf[in->pos])) in->pos++;
    if (in->pos < in->len) { /* ended inside the block: read in place (strtof stops at the space) */
        *t = in->buf + start;
        *n = in->pos - start;
        return true;
    }
    size_t total = in->pos - start, keep = total < OFF_KEPT ? total : OFF_KEPT;
    memcpy(in->kept, in->buf + start, keep);
    while (refill(in)) {
        while (in->pos < in->len && !is_space(in->buf[in->pos])) in->pos++;
        size_t more = in->pos < OFF_KEPT - keep ? in->pos : OFF_KEPT - keep;
        memcpy(in->kept + keep, in->buf, more);
        keep += more;
        total += in->pos;
        if (in->pos < in->len) break;
    }
    in->kept[keep] = '\0';
    *t = in->kept;
    *n = total;
    return !in->failed;
}

/* Skips to just after the next newline (std::getline). */
static void rest_of_line(off_in_t *in)
{
    for (;;) {
        const char *nl = memchr(in->buf + in->pos, '\n', in->len - in->pos);
        if (nl) {
            in->pos = (size_t)(nl - in->buf) + 1;
            in->line++;
            return;
        }
        if (!refill(in)) return;
    }
}

/* ---------------------------------------------------------------------------------------
 * The header. */

/* The first line without its '\n' (and trailing whitespace), malloc'd into *head (*len bytes),
 * the stream just after it. PRT_OK, PRT_ERR_IO or PRT_ERR_NOMEM. */
static prt_rc_t first_line(off_in_t *in, char **head, size_t *len)
{
    size_t cap = 256, n = 0;
    char *s = malloc(cap);
    if (!s) return off_fail(in, PRT_ERR_NOMEM, "out of memory");
    for (;;) {
        if (in->pos == in->len && !refill(in)) break;
        const char *p = in->buf + in->pos, *nl = memchr(p, '\n', in->len - in->pos);
        size_t take = nl ? (size_t)(nl - p) : in->len - in->pos;
        if (n + take + 1 > cap) {
            while (n + take + 1 > cap) cap *= 2;
            char *g = realloc(s, cap);
            if (!g) {
                free(s);
                return off_fail(in, PRT_ERR_NOMEM, "out of memory");
            }
            s = g;
        }
        memcpy(s + n, p, take);
        n += take;
        in->pos += take + (nl != NULL);
        if (nl) {
            in->line++;
            break;
        }
    }
    if (in->failed) {
        free(s);
        return in->failed;
    }
    while (n > 0 && is_space(s[n - 1])) n--;
    s[n] = '\0';
    *head = s;
    *len = n;
    return PRT_OK;
}

/* Whether the n bytes at s (NULs included) hold word. This function can't fail. */
static bool holds(const char *s, size_t n, const char *word)
{
    size_t w = strlen(word);
    for (size_t i = 0; i + w <= n; i++)
        if (memcmp(s + i, word, w) == 0) return true;
    return false;
}

/* Whether the n bytes at s are all ' ', '\t' or '\r'. This function can't fail. */
static bool only_blanks(const char *s, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (s[i] != ' ' && s[i] != '\t' && s[i] != '\r') return false;
    return true;
}

/* The header line [ST][C][N]OFF: *normals (NOFF) and *colors (COFF, faces' lines end with a
 * colour). */
static prt_rc_t header_line(off_in_t *in, bool *normals, bool *colors)
{
    char *h = NULL, s[OFF_SHOWN + 4];
    size_t n = 0, i = 0;
    prt_rc_t rc = first_line(in, &h, &n);
    if (rc) return rc;
    if (n >= 2 && h[0] == 'S' && h[1] == 'T') i += 2;
    if (i < n && h[i] == 'C') *colors = true, i++;
    if (i < n && h[i] == 'N') *normals = true, i++;
    if (i < n && (h[i] == '4' || h[i] == 'n'))
        rc = off_fail(in, PRT_ERR_UNSUPPORTED, "header '%s': only 3-dimensional OFF is supported",
                      shown(h, n, s));
    else if (n - i < 3 || memcmp(h + i, "OFF", 3) != 0)
        rc = off_fail(in, PRT_ERR_FORMAT, "not an OFF file: first line '%s' is not an OFF header",
                      shown(h, n, s));
    else if (holds(h + i + 3, n - i - 3, "BINARY"))
        rc = off_fail(in, PRT_ERR_UNSUPPORTED, "binary OFF is not supported");
    else if (!only_blanks(h + i + 3, n - i - 3))
        rc = off_fail(in, PRT_ERR_FORMAT, "header line '%s': counts must be on the next line",
                      shown(h, n, s));
    free(h);
    return rc;
}

/* The counts line: *nv vertices and *nf faces, checked against the bytes left. */
static prt_rc_t counts(off_in_t *in, unsigned long long *nv, unsigned long long *nf)
{
    static const char *what[3] = {"vertex", "face", "edge"};
    unsigned long long c[3];
    const char *t;
    size_t n;
    char s[OFF_SHOWN + 4];
    for (int k = 0; k < 3; k++) {
        if (!next_token(in, &t, &n))
            return in->failed ? in->failed
                              : off_fail(in, PRT_ERR_FORMAT,
                                         "header: the file ends before the %s count", what[k]);
        if (!prt_mesh_parse_count(t, n, &c[k]))
            return off_fail(in, PRT_ERR_FORMAT, "header: %s count '%s' is not a count", what[k],
                            shown(t, n, s));
    }
    *nv = c[0];
    *nf = c[1];
    /* A vertex takes at least 6 bytes ("0 0 0\n"), a face at least 8 ("3 0 1 2\n"). */
    unsigned long long room = bytes_left(in) + 1;
    if (*nv > room / 6 || *nf > room / 8 || *nv * 6 + *nf * 8 > room)
        return off_fail(in, PRT_ERR_FORMAT, "header says %llu vertices and %llu faces, more than "
                        "the remaining %llu bytes can hold", *nv, *nf, room - 1);
    if (*nv > UINT32_MAX - 1)
        return off_fail(in, PRT_ERR_UNSUPPORTED, "header says %llu vertices: too many", *nv);
    return PRT_OK;
}

/* ---------------------------------------------------------------------------------------
 * The body. */

/* The mesh being read: its arrays (malloc'd, grown as faces add triangles). */
typedef struct off_soup {
    float *positions;     /* 3 a vertex */
    uint32_t *triangles;  /* 3 a triangle, faces fan-triangulated */
    size_t triangle_count; /* triangles so far */
    size_t triangle_cap;  /* triangles the array holds */
} off_soup_t;

/* Value k of vertex v (0..2 its coordinates, 3..5 its normal), the token t: a finite float in
 * decimal into *value, or an error naming the line. */
static prt_rc_t vertex_value(off_in_t *in, const char *t, size_t n, unsigned long long v, int k,
                             float *value)
{
    if (n < OFF_KEPT && decimal_syntax(t, n)) {
        float f = strtof(t, NULL); /* correctly rounded, as std::istream >> float */
        if (fabsf(f) < 1e38f) {    /* else the exact test below, on the double */
            *value = f;
            return PRT_OK;
        }
    }
    double x;
    int r = prt_mesh_parse_real(t, n, &x);
    if (r == 0) {
        *value = strtof(t, NULL);
        return PRT_OK;
    }
    const char *what = k < 3 ? "coordinate" : "normal";
    char s[OFF_SHOWN + 4];
    if (r > 0)
        return off_fail(in, PRT_ERR_NUMERIC, "line %llu: vertex %llu has a non-finite %s %c = %s",
                        (unsigned long long)in->line, v, what, "xyz"[k % 3], shown(t, n, s));
    return off_fail(in, PRT_ERR_FORMAT, "line %llu: vertex %llu: %s %c '%s' is not a %snumber",
                    (unsigned long long)in->line, v, what, "xyz"[k % 3], shown(t, n, s),
                    r == -2 ? "decimal " : "");
}

static prt_rc_t vertices(off_in_t *in, unsigned long long nv, bool normals, off_soup_t *soup)
{
    const int per_vertex = normals ? 6 : 3;
    const char *t;
    size_t n;
    for (unsigned long long v = 0; v < nv; v++) {
        for (int k = 0; k < per_vertex; k++) {
            if (!next_token(in, &t, &n))
                return in->failed ? in->failed
                                  : off_fail(in, PRT_ERR_FORMAT,
                                             "truncated: the file ends in vertex %llu of %llu", v,
                                             nv);
            float x = 0.0f;
            prt_rc_t rc = vertex_value(in, t, n, v, k, &x);
            if (rc) return rc;
            if (k < 3) soup->positions[3 * v + (unsigned)k] = x;
        }
        rest_of_line(in);
    }
    return in->failed;
}

/* Adds triangle (a, b, c), growing the array. PRT_OK or PRT_ERR_NOMEM. */
static prt_rc_t add_triangle(off_in_t *in, off_soup_t *soup, uint32_t a, uint32_t b, uint32_t c)
{
    if (soup->triangle_count == soup->triangle_cap) {
        size_t cap = soup->triangle_cap < 1024 ? 1024 : 2 * soup->triangle_cap;
        uint32_t *g = cap > SIZE_MAX / 12 ? NULL : realloc(soup->triangles, 12 * cap);
        if (!g) return off_fail(in, PRT_ERR_NOMEM, "out of memory");
        soup->triangles = g;
        soup->triangle_cap = cap;
    }
    uint32_t *tri = &soup->triangles[3 * soup->triangle_count++];
    tri[0] = a, tri[1] = b, tri[2] = c;
    return PRT_OK;
}

/* Face f of nf: "k i1 .. ik" with 3 <= k and every index < nv, fan-triangulated. */
static prt_rc_t face(off_in_t *in, unsigned long long f, unsigned long long nf,
                     unsigned long long nv, off_soup_t *soup)
{
    const char *t;
    size_t n;
    char s[OFF_SHOWN + 4];
    unsigned long long k, idx, first = 0, prev = 0;
    if (!next_token(in, &t, &n))
        return in->failed ? in->failed
                          : off_fail(in, PRT_ERR_FORMAT,
                                     "truncated: the file ends before face %llu of %llu", f, nf);
    if (!prt_mesh_parse_count(t, n, &k))
        return off_fail(in, PRT_ERR_FORMAT, "face %llu: corner count '%s' is not a count", f,
                        shown(t, n, s));
    if (k < 3)
        return off_fail(in, PRT_ERR_FORMAT, "face %llu has %llu corners (3 or more needed)", f, k);
    if (k > (bytes_left(in) + 1) / 2)
        return off_fail(in, PRT_ERR_FORMAT, "face %llu claims %llu corners, more than the rest "
                        "of the file holds", f, k);
    for (unsigned long long c = 0; c < k; c++) {
        if (!next_token(in, &t, &n))
            return in->failed ? in->failed
                              : off_fail(in, PRT_ERR_FORMAT,
                                         "truncated: the file ends in face %llu of %llu", f, nf);
        if (!prt_mesh_parse_count(t, n, &idx) || idx >= nv)
            return off_fail(in, PRT_ERR_FORMAT, "face %llu has vertex index %s >= %llu vertices",
                            f, shown(t, n, s), nv);
        if (c == 0) first = idx;
        if (c >= 2) {
            prt_rc_t rc = add_triangle(in, soup, (uint32_t)first, (uint32_t)prev, (uint32_t)idx);
            if (rc) return rc;
        }
        prev = idx;
    }
    return PRT_OK;
}

/* Opens path as the OFF reader's stream: a regular file, not empty. */
static prt_rc_t off_open(off_in_t *in, const char *path, prt_err_t *err)
{
    *in = (off_in_t){.path = path, .fd = -1, .line = 1, .err = err};
    in->fd = open(path, O_RDONLY | O_CLOEXEC);
    if (in->fd < 0) return off_fail(in, PRT_ERR_IO, "cannot open: %s", strerror(errno));
    struct stat st;
    if (fstat(in->fd, &st) != 0 || !S_ISREG(st.st_mode))
        return off_fail(in, PRT_ERR_IO, "not a regular file");
    in->size = (uint64_t)st.st_size;
    in->buf = malloc(OFF_BLOCK + 1);
    if (!in->buf) return off_fail(in, PRT_ERR_NOMEM, "out of memory");
    if (!refill(in)) return in->failed ? in->failed : off_fail(in, PRT_ERR_FORMAT, "empty file");
    return PRT_OK;
}

prt_rc_t prt_mesh_load_off(const char *path, const prt_mesh_load_opts_t *opts, prt_mesh_t **out,
                           prt_err_t *err)
{
    off_in_t in;
    off_soup_t soup = {0};
    bool normals = false, colors = false;
    unsigned long long nv = 0, nf = 0;
    *out = NULL;
    if (!path) return prt_err_set(err, PRT_ERR_ARG, "prt_mesh_load: no path");
    prt_rc_t rc = off_open(&in, path, err);
    if (!rc) rc = header_line(&in, &normals, &colors);
    if (!rc) rc = counts(&in, &nv, &nf);
    if (!rc && nv && !(soup.positions = malloc(12 * nv)))
        rc = off_fail(&in, PRT_ERR_NOMEM, "out of memory for %llu vertices", nv);
    if (!rc) rc = vertices(&in, nv, normals, &soup);
    for (unsigned long long f = 0; !rc && f < nf; f++) {
        rc = face(&in, f, nf, nv, &soup);
        if (!rc && colors) rest_of_line(&in);
        if (!rc) rc = in.failed;
    }
    if (in.fd >= 0) close(in.fd);
    free(in.buf);
    if (rc) {
        free(soup.positions);
        free(soup.triangles);
        return rc;
    }
    return prt_mesh_adopt_arrays(path, soup.positions, (size_t)nv, soup.triangles,
                                 soup.triangle_count, opts, out, err);
}
