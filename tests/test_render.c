/* test_render.c: `prt-coordinator render` end to end: the real coordinator and its own local
 * pool of workers, on meshes and environment maps this test writes, outputs read back from
 * the layered EXR.
 *  - a UV sphere under an environment of known SH coefficients (degree <= 2, a different
 *    combination per channel), --order 2 and 7: diffuse against Funk-Hecke's closed form,
 *    with and without the term the truncation of the hemisphere-masked light costs, and
 *    both layers against the method done exactly (exact masked light at every vertex,
 *    interpolated at the hit found by an independent trace); specular also against the
 *    Phong closed form where the lobe clears the horizon; depth against that trace (no ray
 *    may fall through the surface);
 *  - a floor with a square card above it under a constant sky: the floor's irradiance
 *    against pi (1 - F), F the card's exact form factor, so the shadow is where and as dark
 *    as geometry says;
 *  - relighting (another map, material, --env-rotate) on the same cache reuses bake and
 *    trace, with bit-identical coverage, depth and normal layers, and the rotated light is
 *    where the rotation puts it;
 *  - the layers: every channel by name, the composite exactly kd albedo diffuse + ks specular
 *    at hits and the environment (or --background) at misses, A in {0, 1}, exrheader's list
 *    when exrheader is installed;
 *  - bad input: exit 2 (command line) or 1 (failed work), one line on stderr naming the
 *    problem, no output file.
 * PRT_KEEP_TMP=1 keeps the test's directory (renders, caches, outputs) for inspection. */
#include "testutil.h"

#include "accel.h"
#include "camera.h"
#include "envmap.h"
#include "exr_io.h"
#include "mesh.h"
#include "sh.h"
#include "sampling.h"
#include "zonal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>

static const double PI = 3.14159265358979323846;

/* The largest degree this test renders at, and its coefficient count. */
#define TEST_MAX_DEGREE 7
#define TEST_MAX_COEFFS 64

static char g_dir[256];   /* the test's private directory */
static char g_bin[4096];  /* prt-coordinator */

/* The sphere scene: camera on +z looking at the unit sphere. */
#define SPH_EYE "0,0,4"
#define SPH_FOV 35.0
#define SPH_SIZE 128
#define SPH_DIRS "10000"

/* The environment of test 1: SH coefficients (degree <= 2) per channel. A positive constant
 * dominates, so the map is positive everywhere (nothing is clamped by the loader). */
static const double ENV_E[3][9] = {
    /* R: constant, z (l=1,m=0), xy (l=2,m=-2) */
    {2.0, 0, 0.4, 0, 0.3, 0, 0, 0, 0},
    /* G: constant, x (l=1,m=1), 3z^2-1 (l=2,m=0) */
    {2.0, 0, 0, -0.3, 0, 0, 0.4, 0, 0},
    /* B: constant, y (l=1,m=-1), x^2-y^2 (l=2,m=2) */
    {2.0, 0.2, 0, 0, 0, 0, 0, 0, 0.5},
};

/* The 14 channels of a render, in the order asked for from the file. */
enum { CH_R, CH_G, CH_B, CH_A, CH_DR, CH_DG, CH_DB, CH_SR, CH_SG, CH_SB, CH_Z, CH_NX, CH_NY,
       CH_NZ, CH_COUNT };
static const char *const CH_NAMES[CH_COUNT] = {
    "R", "G", "B", "A", "diffuse.R", "diffuse.G", "diffuse.B", "specular.R", "specular.G",
    "specular.B", "depth.Z", "normal.X", "normal.Y", "normal.Z"};

/* ---- helpers ------------------------------------------------------------------------- */

static int file_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* Writes mesh as an ASCII OFF file (positions printed to 9 digits: float round trip). */
static void write_off(const char *path, const prt_mesh_t *m)
{
    FILE *f = fopen(path, "w");
    if (!f) fail_msg("cannot write %s", path);
    fprintf(f, "OFF\n%zu %zu 0\n", m->vertex_count, m->triangle_count);
    for (size_t v = 0; v < m->vertex_count; v++)
        fprintf(f, "%.9g %.9g %.9g\n", m->positions[3 * v], m->positions[3 * v + 1],
                m->positions[3 * v + 2]);
    for (size_t t = 0; t < m->triangle_count; t++)
        fprintf(f, "3 %u %u %u\n", m->triangles[3 * t], m->triangles[3 * t + 1],
                m->triangles[3 * t + 2]);
    fclose(f);
}

/* Writes a W x H lat-long float RGB EXR whose pixel (x, y) is fn(centre direction). */
typedef void (*env_fn)(const double dir[3], void *ctx, float rgb[3]);
static void write_env(const char *path, int W, int H, env_fn fn, void *ctx)
{
    size_t P = (size_t)W * H;
    float *planes = malloc(3 * P * sizeof *planes);
    assert_non_null(planes);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double d[3];
            float rgb[3];
            prt_envmap_latlong_dir(W, H, x + 0.5, y + 0.5, d);
            fn(d, ctx, rgb);
            for (int c = 0; c < 3; c++) planes[(size_t)c * P + (size_t)y * W + x] = rgb[c];
        }
    const char *names[3] = {"R", "G", "B"};
    const float *pl[3] = {planes, planes + P, planes + 2 * P};
    prt_err_t err = {0};
    if (prt_exr_write(path, W, H, 3, names, pl, &err)) fail_msg("%s", err.msg);
    free(planes);
}

static void env_sh(const double dir[3], void *ctx, float rgb[3])
{
    const double (*e)[9] = ctx;
    double y[9];
    prt_sh_eval(2, dir, y);
    for (int c = 0; c < 3; c++) {
        double s = 0;
        for (int j = 0; j < 9; j++) s += e[c][j] * y[j];
        rgb[c] = (float)s;
    }
}

static void env_const(const double dir[3], void *ctx, float rgb[3])
{
    (void)dir;
    const float *v = ctx;
    for (int c = 0; c < 3; c++) rgb[c] = v[c];
}

/* Runs `prt-coordinator render ARGS` in the test directory with stdout and stderr to
 * files; returns the exit status (128 + signal when killed). */
static int render(const char *args, const char *out_name, const char *err_name)
{
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "cd '%s' && TMPDIR='%s' '%s' render %s >'%s' 2>'%s'", g_dir, g_dir,
             g_bin, args, tu_path(g_dir, out_name), tu_path(g_dir, err_name));
    int st = system(cmd);
    if (st == -1) fail_msg("cannot run %s", cmd);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
}

/* The whole text of a small file (static buffer). */
static const char *slurp(const char *path)
{
    static char buf[65536];
    FILE *f = fopen(path, "r");
    buf[0] = '\0';
    if (!f) return buf;
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    buf[n] = '\0';
    fclose(f);
    return buf;
}

/* The last line of a file (static buffer, without its newline). */
static const char *last_line(const char *path)
{
    static char line[4096];
    const char *t = slurp(path);
    size_t n = strlen(t);
    while (n && t[n - 1] == '\n') n--;
    size_t s = n;
    while (s && t[s - 1] != '\n') s--;
    size_t k = n - s < sizeof line - 1 ? n - s : sizeof line - 1;
    memcpy(line, t + s, k);
    line[k] = '\0';
    return line;
}

/* Runs a render that must succeed, printing its outputs when it does not. */
static void render_ok(const char *args, const char *tag)
{
    char o[64], e[64];
    snprintf(o, sizeof o, "%s.stdout", tag);
    snprintf(e, sizeof e, "%s.stderr", tag);
    int rc = render(args, o, e);
    if (rc != 0) {
        print_error("render %s exited %d\nstdout: %s\n", args, rc, slurp(tu_path(g_dir, o)));
        print_error("stderr: %s\n", slurp(tu_path(g_dir, e)));
        fail_msg("render failed");
    }
    const char *last = last_line(tu_path(g_dir, o));
    if (strncmp(last, "render: width=", 14)) fail_msg("last line '%s'", last);
}

static void read_layers(const char *path, prt_image_t *img)
{
    prt_err_t err = {0};
    memset(img, 0, sizeof *img);
    if (prt_exr_read_channels(path, CH_COUNT, CH_NAMES, img, &err)) fail_msg("%s", err.msg);
    assert_int_equal(img->channels, CH_COUNT);
}

/* The unit ray direction through pixel (x, y), as the trace makes it. */
static void pixel_dir(const prt_camera_frame_t *fr, int x, int y, float dir[3])
{
    float org[3];
    prt_camera_ray(fr, x + 0.5, y + 0.5, org, dir);
}

static void make_frame(const double eye[3], const double at[3], double fov, int w, int h,
                       prt_camera_frame_t *fr)
{
    prt_camera_t cam = {{eye[0], eye[1], eye[2]}, {at[0], at[1], at[2]}, {0, 1, 0}, fov,
                        (uint32_t)w, (uint32_t)h};
    prt_err_t err = {0};
    if (prt_camera_frame(&cam, fr, &err)) fail_msg("%s", err.msg);
}

/* Every value of channel ch of a and b is the same bits. */
static void assert_channel_identical(const prt_image_t *a, const prt_image_t *b, int ch)
{
    assert_int_equal(a->width, b->width);
    assert_int_equal(a->height, b->height);
    size_t P = (size_t)a->width * a->height;
    for (size_t i = 0; i < P; i++)
        if (memcmp(&a->pixels[i * CH_COUNT + ch], &b->pixels[i * CH_COUNT + ch], sizeof(float)))
            fail_msg("%s differs at pixel %zu: %.9g vs %.9g", CH_NAMES[ch], i,
                     a->pixels[i * CH_COUNT + ch], b->pixels[i * CH_COUNT + ch]);
}

/* ---- closed forms -------------------------------------------------------------------- */

/* Irradiance of the degree-2 environment e (row-major R^T applied: the map turned by R, so
 * the light from direction w is E(R^T w)) at normal n: Funk-Hecke,
 * sum_lm e_lm sqrt(4 pi/(2l+1)) g_l Y_lm(R^T n), g_l of max(0, x) (pi, 2 pi/3, pi/4). With
 * trunc_L >= 0 also what the method gives at a vertex of a convex mesh with light truncated
 * at degree L: the light there is E times the hemisphere H about n, projected to degree L,
 * and the clamped cosine then misses the even degrees l > L of H E's zonal part about n,
 * which only E's degree-1 part b x (b = sum_m e_1m Y_1m(n)) has: a loss of b * T_L with
 * T_L = 2 pi sum_{l > L, even} (2l + 1)/2 I_l^2, I_l = integral_0^1 x P_l(x) dx. */
static double trunc_loss(int L)
{
    if (L < 0) return 0;
    static double I[4002];
    I[0] = 0.5, I[1] = 1.0 / 3;
    for (int l = 0; l + 2 < 4002; l++) I[l + 2] = I[l] * (1.0 - l) / (l + 4.0);
    double t = 0;
    for (int l = 4000; l > L; l--)
        if (l % 2 == 0) t += 2 * PI * (2 * l + 1) / 2.0 * I[l] * I[l];
    return t;
}

static void rot_t(const double R[9], const double v[3], double out[3])
{
    for (int i = 0; i < 3; i++) out[i] = R[i] * v[0] + R[3 + i] * v[1] + R[6 + i] * v[2];
}

static void irradiance_closed(const double e[3][9], const double R[9], const double n[3],
                              double loss, double out[3])
{
    double g[3], m[3], y[9];
    prt_err_t err = {0};
    assert_int_equal(prt_zonal_power_cosine(2, 1, g, &err), PRT_OK);
    for (int l = 0; l <= 2; l++) g[l] *= sqrt(4 * PI / (2 * l + 1));
    rot_t(R, n, m);
    prt_sh_eval(2, m, y);
    for (int c = 0; c < 3; c++) {
        double s = 0;
        for (int j = 0; j < 9; j++) s += e[c][j] * g[prt_sh_degree_of((size_t)j)] * y[j];
        double b = e[c][1] * y[1] + e[c][2] * y[2] + e[c][3] * y[3];
        out[c] = s - loss * b;
    }
}

/* The Phong lobe max(0, w . r)^s over the unmasked degree-2 environment. */
static void phong_closed(const double e[3][9], const double r[3], double s, double out[3])
{
    double g[3], y[9];
    prt_err_t err = {0};
    assert_int_equal(prt_zonal_power_cosine(2, s, g, &err), PRT_OK);
    for (int l = 0; l <= 2; l++) g[l] *= sqrt(4 * PI / (2 * l + 1));
    prt_sh_eval(2, r, y);
    for (int c = 0; c < 3; c++) {
        double t = 0;
        for (int j = 0; j < 9; j++) t += e[c][j] * g[prt_sh_degree_of((size_t)j)] * y[j];
        out[c] = t;
    }
}

/* What the method computes at a vertex of a convex mesh with normal n, for any degree L,
 * with no quadrature error: the light there is H E (H the hemisphere about n, E the map
 * turned by R) projected to degree L, c_j = integral_{w.n > 0} E(R^T w) Y_j(w) dw, and the
 * layers are sum_j c_j f_l Y_j(n) (diffuse) and sum_j c_j f^s_l Y_j(r) (specular). c_j is
 * computed exactly: on the hemisphere in a frame about n, E Y_j is a polynomial of degree
 * <= L + 2 <= 9 in w; its terms odd in sin t carry odd powers of cos p, sin p and vanish over
 * the 16 equally spaced azimuths (exact for trigonometric degree <= 15), the rest are
 * polynomials in u = cos t of degree <= 9, exact with 8 Gauss-Legendre nodes on [0, 1]
 * (degree 15). */
static void masked_light(int L, const double e[3][9], const double R[9], const double n[3],
                         double c[3][TEST_MAX_COEFFS])
{
    enum { NU = 8, NA = 16 };
    static double gx[NU], gw[NU];
    static int ready;
    prt_err_t err = {0};
    if (!ready) {
        assert_int_equal(prt_gauss_legendre(NU, gx, gw, &err), PRT_OK);
        ready = 1;
    }
    const size_t N = prt_sh_count(L);
    double y[TEST_MAX_COEFFS], ye[9];
    assert_true(N <= TEST_MAX_COEFFS);
    memset(c, 0, 3 * sizeof c[0]);
    /* A frame t1, t2, n. */
    double a[3] = {fabs(n[0]) < 0.9 ? 1 : 0, fabs(n[0]) < 0.9 ? 0 : 1, 0}, t1[3], t2[3];
    double an = a[0] * n[0] + a[1] * n[1] + a[2] * n[2];
    for (int i = 0; i < 3; i++) t1[i] = a[i] - an * n[i];
    double l1 = sqrt(t1[0] * t1[0] + t1[1] * t1[1] + t1[2] * t1[2]);
    for (int i = 0; i < 3; i++) t1[i] /= l1;
    t2[0] = n[1] * t1[2] - n[2] * t1[1];
    t2[1] = n[2] * t1[0] - n[0] * t1[2];
    t2[2] = n[0] * t1[1] - n[1] * t1[0];
    for (int iu = 0; iu < NU; iu++) {
        double u = 0.5 * (gx[iu] + 1), st = sqrt(fmax(0, 1 - u * u));
        for (int ia = 0; ia < NA; ia++) {
            double ph = 2 * PI * ia / NA, cp = cos(ph), sp = sin(ph), w[3], m[3];
            for (int i = 0; i < 3; i++) w[i] = st * (cp * t1[i] + sp * t2[i]) + u * n[i];
            double wt = 0.5 * gw[iu] * 2 * PI / NA;
            rot_t(R, w, m);
            prt_sh_eval(2, m, ye);
            prt_sh_eval(L, w, y);
            for (int ch = 0; ch < 3; ch++) {
                double E = 0;
                for (int j = 0; j < 9; j++) E += e[ch][j] * ye[j];
                for (size_t j = 0; j < N; j++) c[ch][j] += wt * E * y[j];
            }
        }
    }
}

/* The two layers of light coefficients c (degree L) at normal n and mirror direction r. */
static void layers_of(int L, const double c[3][TEST_MAX_COEFFS], const double n[3],
                      const double r[3], double s, double diffuse[3], double specular[3])
{
    prt_err_t err = {0};
    const size_t N = prt_sh_count(L);
    double gd[TEST_MAX_DEGREE + 1], gs[TEST_MAX_DEGREE + 1];
    assert_int_equal(prt_zonal_power_cosine(L, 1, gd, &err), PRT_OK);
    assert_int_equal(prt_zonal_power_cosine(L, s, gs, &err), PRT_OK);
    double yn[TEST_MAX_COEFFS], yr[TEST_MAX_COEFFS];
    prt_sh_eval(L, n, yn);
    prt_sh_eval(L, r, yr);
    for (int ch = 0; ch < 3; ch++) {
        double dsum = 0, ssum = 0;
        for (size_t j = 0; j < N; j++) {
            int l = prt_sh_degree_of(j);
            double f = sqrt(4 * PI / (2 * l + 1));
            dsum += c[ch][j] * f * gd[l] * yn[j];
            ssum += c[ch][j] * f * gs[l] * yr[j];
        }
        diffuse[ch] = dsum;
        specular[ch] = ssum;
    }
}

/* The sphere mesh as the coordinator loads it (same loader: the same area-weighted vertex
 * normals), a ray caster over it, and each vertex's exact masked light, made on demand. */
typedef struct sphere_ref {
    prt_mesh_t *mesh;
    prt_accel_t *accel;
    double (*light)[3][TEST_MAX_COEFFS]; /* per vertex */
    unsigned char *have;                       /* per vertex: light computed */
} sphere_ref_t;

static void sphere_ref_init(sphere_ref_t *sr)
{
    prt_err_t err = {0};
    memset(sr, 0, sizeof *sr);
    if (prt_mesh_load(tu_path(g_dir, "sphere.off"), NULL, &sr->mesh, &err)) fail_msg("%s", err.msg);
    if (prt_accel_new_by_name("grid", sr->mesh, &sr->accel, &err))
        fail_msg("%s", err.msg);
    sr->light = calloc(sr->mesh->vertex_count, sizeof *sr->light);
    sr->have = calloc(sr->mesh->vertex_count, 1);
    assert_true(sr->light && sr->have);
}

static void sphere_ref_free(sphere_ref_t *sr)
{
    free(sr->light);
    free(sr->have);
    prt_accel_destroy(&sr->accel);
    prt_mesh_destroy(&sr->mesh);
}

/* What the method computes at the pixel of ray (eye, d) with an exact masked light at every
 * vertex (no direction set): L = w0 L_V0 + w1 L_V1 + w2 L_V2 at the hit's barycentrics,
 * shaded at the interpolated normal n, and the hit distance t, by the project's "grid"
 * backend in this process. Returns 0 when the ray misses. */
static int sphere_ref_pixel(sphere_ref_t *sr, int L, const double R[9], const float eye[3],
                            const float d[3], double s, double diffuse[3], double specular[3],
                            float *t)
{
    prt_ray_t ray = {{eye[0], eye[1], eye[2]}, 0, {d[0], d[1], d[2]}, INFINITY};
    prt_hit_t hit;
    prt_accel_intersect(sr->accel, &ray, &hit);
    if (hit.triangle == PRT_NO_HIT) return 0;
    *t = hit.t;
    const uint32_t *tri = sr->mesh->triangles + 3 * (size_t)hit.triangle;
    double w[3] = {1.0 - hit.u - hit.v, hit.u, hit.v}, n[3] = {0, 0, 0};
    double c[3][TEST_MAX_COEFFS] = {{0}};
    const size_t N = prt_sh_count(L);
    for (int k = 0; k < 3; k++) {
        uint32_t v = tri[k];
        const float *nv = sr->mesh->normals + 3 * (size_t)v;
        if (!sr->have[v]) {
            double nd[3] = {nv[0], nv[1], nv[2]};
            double len = sqrt(nd[0] * nd[0] + nd[1] * nd[1] + nd[2] * nd[2]);
            for (int i = 0; i < 3; i++) nd[i] /= len;
            masked_light(L, ENV_E, R, nd, sr->light[v]);
            sr->have[v] = 1;
        }
        for (int i = 0; i < 3; i++) n[i] += w[k] * nv[i];
        for (int ch = 0; ch < 3; ch++)
            for (size_t j = 0; j < N; j++) c[ch][j] += w[k] * sr->light[v][ch][j];
    }
    double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int i = 0; i < 3; i++) n[i] /= len;
    double dn = d[0] * n[0] + d[1] * n[1] + d[2] * n[2];
    double r[3] = {d[0] - 2 * dn * n[0], d[1] - 2 * dn * n[1], d[2] - 2 * dn * n[2]};
    layers_of(L, (const double(*)[TEST_MAX_COEFFS])c, n, r, s, diffuse, specular);
    return 1;
}

/* ---- test 1 and 4: the sphere, the layers, the composite -------------------------------- */

typedef struct sphere_stats {
    double max_rel;       /* diffuse against the closed form with the truncation term */
    double max_rel_plain; /* diffuse against the plain closed form */
    double max_cross;     /* the exact masked light's diffuse against that closed form, at
                             the pixel's normal (pure maths: the truncation analysis) */
    double max_rel_interp;/* diffuse against the method with exact vertex light, interpolated
                             (what remains is the direction set's quadrature error) */
    double max_rel_spec;  /* specular against the same */
    double max_rel_phong; /* specular against the unmasked Phong closed form, r near n */
    size_t hits, phong_pixels;
    size_t holes;         /* pixels whose ray fell through the front surface: a miss inside
                             the sphere, or a hit farther than the independent trace's */
} sphere_stats_t;

/* Checks a sphere render of the degree-2 map ENV_E turned by R at degree L: layers, A,
 * composite (kd, ks, albedo 0.8), misses = the map's sample (env_path) or background. */
static void check_sphere(const char *exr, int L, const double R[9], const char *env_path,
                         const float *background, float kd, float ks, double shininess,
                         sphere_stats_t *st)
{
    prt_image_t img;
    read_layers(exr, &img);
    assert_int_equal(img.width, SPH_SIZE);
    assert_int_equal(img.height, SPH_SIZE);
    const double eye[3] = {0, 0, 4}, at[3] = {0, 0, 0};
    prt_camera_frame_t fr;
    make_frame(eye, at, SPH_FOV, SPH_SIZE, SPH_SIZE, &fr);
    prt_envmap_t *env = NULL;
    prt_err_t err = {0};
    if (env_path) {
        if (prt_envmap_load(env_path, PRT_ENV_LATLONG, &env, &err)) fail_msg("%s", err.msg);
        double ypr[3] = {0, 0, 0};
        /* R is Rz(yaw) only in these tests: recover the yaw. */
        ypr[0] = atan2(R[3], R[0]) * 180 / PI;
        prt_envmap_set_rotation(env, ypr[0], ypr[1], ypr[2]);
    }
    const double loss = trunc_loss(L);
    memset(st, 0, sizeof *st);
    sphere_ref_t sr;
    sphere_ref_init(&sr);
    const float alb = 0.8f;
    for (int y = 0; y < img.height; y++)
        for (int x = 0; x < img.width; x++) {
            const float *p = img.pixels + ((size_t)y * img.width + x) * CH_COUNT;
            float d[3];
            pixel_dir(&fr, x, y, d);
            if (p[CH_A] != 0.0f && p[CH_A] != 1.0f) fail_msg("A = %g at (%d, %d)", p[CH_A], x, y);
            /* Coverage against the geometry: the ray's distance from the centre (|eye| = 4).
             * The tessellation (48 rings, 96 segments) lies inside the unit sphere by less than
             * 1 - cos(pi/48) < 2.2e-3; 4e-3 allowed. */
            double od = eye[2] * d[2], dist = sqrt(fmax(0, 16 - od * od));
            if (p[CH_A] == 0.0f) {
                if (dist < 1 - 4e-3) {
                    if (st->holes++ < 3)
                        print_message("(%d, %d) misses the sphere (ray %.3g from the centre)\n", x,
                                      y, dist);
                    continue;
                }
                for (int k = CH_DR; k < CH_COUNT; k++)
                    if (p[k] != 0.0f) fail_msg("miss (%d, %d): %s = %g", x, y, CH_NAMES[k], p[k]);
                float want[3];
                if (env) {
                    double dd[3] = {d[0], d[1], d[2]};
                    prt_envmap_sample(env, dd, want);
                } else {
                    memcpy(want, background, sizeof want);
                }
                for (int c = 0; c < 3; c++)
                    if (memcmp(&p[CH_R + c], &want[c], sizeof(float)))
                        fail_msg("miss (%d, %d) channel %d: %.9g, expected %.9g", x, y, c,
                                 p[CH_R + c], want[c]);
                continue;
            }
            if (dist > 1 + 1e-4) fail_msg("(%d, %d) hits outside the sphere", x, y);
            /* The composite, exactly as float. */
            for (int c = 0; c < 3; c++) {
                float want = kd * alb * p[CH_DR + c] + ks * p[CH_SR + c];
                if (memcmp(&p[CH_R + c], &want, sizeof(float)))
                    fail_msg("hit (%d, %d) channel %d: %.9g, expected %.9g", x, y, c, p[CH_R + c],
                             want);
            }
            /* Depth: the hit lies on the tessellated unit sphere. */
            double h[3] = {eye[0] + p[CH_Z] * d[0], eye[1] + p[CH_Z] * d[1],
                           eye[2] + p[CH_Z] * d[2]};
            double rad = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
            if (fabs(rad - 1) > 4e-3) fail_msg("hit (%d, %d) at radius %g", x, y, rad);
            double n[3] = {p[CH_NX], p[CH_NY], p[CH_NZ]};
            double nl = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            assert_true(fabs(nl - 1) < 1e-5);
            st->hits++;
            double ref[3], plain[3], me_d[3], me_s[3], id[3], is[3];
            for (int i = 0; i < 3; i++) n[i] /= nl;
            double dn = d[0] * n[0] + d[1] * n[1] + d[2] * n[2];
            double r[3] = {d[0] - 2 * dn * n[0], d[1] - 2 * dn * n[1], d[2] - 2 * dn * n[2]};
            irradiance_closed(ENV_E, R, n, loss, ref);
            irradiance_closed(ENV_E, R, n, 0, plain);
            const float eyef[3] = {(float)eye[0], (float)eye[1], (float)eye[2]};
            float t_ref = 0;
            int have_ref = sphere_ref_pixel(&sr, L, R, eyef, d, shininess, id, is, &t_ref);
            if (!have_ref || fabsf(p[CH_Z] - t_ref) > 1e-4f * t_ref) {
                if (st->holes++ < 3)
                    print_message("(%d, %d) hit at t = %.6g, the front surface is at t = %.6g\n", x,
                                  y, p[CH_Z], t_ref);
                continue;
            }
            int cross = (x + 3 * y) % 13 == 0;
            if (cross) {
                double c[3][TEST_MAX_COEFFS];
                masked_light(L, ENV_E, R, n, c);
                layers_of(L, (const double(*)[TEST_MAX_COEFFS])c, n, r, shininess, me_d,
                          me_s);
            }
            for (int c = 0; c < 3; c++) {
                double got = p[CH_DR + c];
                double rel = fabs(got - ref[c]) / ref[c], relp = fabs(got - plain[c]) / plain[c];
                if (rel > st->max_rel) st->max_rel = rel;
                if (relp > st->max_rel_plain) st->max_rel_plain = relp;
                if (cross && fabs(me_d[c] - ref[c]) / ref[c] > st->max_cross)
                    st->max_cross = fabs(me_d[c] - ref[c]) / ref[c];
                double ri = fabs(got - id[c]) / id[c];
                if (ri > st->max_rel_interp) st->max_rel_interp = ri;
                double rs = fabs(p[CH_SR + c] - is[c]) / is[c];
                if (rs > st->max_rel_spec) st->max_rel_spec = rs;
            }
            /* Against the Phong closed form of the unmasked map: where r is within 30 degrees
             * of n, the lobe (s = 10: max(0, cos)^10 < 2e-5 beyond 60 degrees from r) lies
             * above the horizon, so only the truncation of H E separates the two. */
            if (-dn > cos(30 * PI / 180)) {
                double sp[3], rr[3];
                rot_t(R, r, rr);
                phong_closed(ENV_E, rr, shininess, sp);
                for (int c = 0; c < 3; c++) {
                    double rel = fabs(p[CH_SR + c] - sp[c]) / sp[c];
                    if (rel > st->max_rel_phong) st->max_rel_phong = rel;
                }
                st->phong_pixels++;
            }
        }
    sphere_ref_free(&sr);
    prt_envmap_destroy(&env);
    prt_image_free(&img);
}

static const double R_ID[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};

static void test_sphere_closed_form(void **state)
{
    (void)state;
    char env[512];
    snprintf(env, sizeof env, "%s", tu_path(g_dir, "env_sh.exr"));
    write_env(env, 512, 256, env_sh, (void *)ENV_E);
    const int orders[2] = {2, 7};
    sphere_stats_t st[2];
    for (int k = 0; k < 2; k++) {
        char args[2048], out[64], cache[64], png[80];
        snprintf(out, sizeof out, "sphere_L%d.exr", orders[k]);
        snprintf(cache, sizeof cache, "sphere_L%d.db", orders[k]);
        snprintf(png, sizeof png, "%s.png", out);
        snprintf(args, sizeof args,
                 "--mesh sphere.off --env env_sh.exr --out %s --cache %s --order %d "
                 "--directions " SPH_DIRS " --pattern fibonacci --workers 2 --quiet --width %d "
                 "--height %d --eye " SPH_EYE " --at 0,0,0 --fov %g --png %s",
                 out, cache, orders[k], SPH_SIZE, SPH_SIZE, SPH_FOV, png);
        render_ok(args, out);
        assert_true(file_exists(tu_path(g_dir, png)));
        check_sphere(tu_path(g_dir, out), orders[k], R_ID, env, NULL, 1.0f, 0.5f, 10, &st[k]);
        print_message("sphere L=%d: diffuse max rel err %.3g against the method with exact "
                      "vertex light (interpolated as the renderer does), specular %.3g\n",
                      orders[k], st[k].max_rel_interp, st[k].max_rel_spec);
        print_message("sphere L=%d: %zu hits; diffuse max rel err %.3g against the closed form "
                      "with the truncation term (T_L = %.4g), %.3g against the plain closed "
                      "form; specular (s = 10) max rel err %.3g against the unmasked Phong "
                      "closed form (%zu pixels, r within 30 degrees of n); exact-value "
                      "cross-check %.2g; %zu holes\n",
                      orders[k], st[k].hits, st[k].max_rel, trunc_loss(orders[k]),
                      st[k].max_rel_plain, st[k].max_rel_phong,
                      st[k].phong_pixels, st[k].max_cross, st[k].holes);
    }
    /* The layer names, seen by OpenEXR's own tool when it is installed. */
    char text[16384];
    if (tu_run("command -v exrheader", text, sizeof text) == 0) {
        char cmd[1024];
        snprintf(cmd, sizeof cmd, "exrheader '%s'", tu_path(g_dir, "sphere_L2.exr"));
        assert_int_equal(tu_run(cmd, text, sizeof text), 0);
        for (int c = 0; c < CH_COUNT; c++) {
            char want[64];
            snprintf(want, sizeof want, " %s,", CH_NAMES[c]);
            if (!strstr(text, want)) fail_msg("exrheader does not list %s:\n%s", CH_NAMES[c], text);
        }
    } else {
        print_message("exrheader not on PATH: its check skipped\n");
    }
    for (int k = 0; k < 2; k++) {
        assert_true(st[k].hits > 3000);
        /* The analysis behind the truncation term, against the exact masked projection. */
        assert_true(st[k].max_cross < 1e-9);
        /* The issue's bar: 1e-3 relative, against what the method computes at degree L
         * (measured 8.2e-4 at L = 2, 7.3e-4 at L = 7: the interpolation of the light across
         * a triangle of the curved mesh, plus the direction set). */
        assert_true(st[k].max_rel < 1e-3);
        /* With the interpolation done exactly as the renderer does it, only the quadrature of
         * the masked light over the 5,000 directions of a hemisphere remains: measured 5.1e-4
         * (L = 2) and 2.3e-4 (L = 7) for diffuse. The Phong lobe (s = 10) keeps much more of
         * the high degrees of the light, where the quadrature of the horizon's step is
         * noisiest: measured 5.7e-3 and 7.1e-3; 1e-2 allowed. */
        assert_true(st[k].max_rel_interp < 1e-3);
        assert_true(st[k].max_rel_spec < 1e-2);
        /* Rays through the image's diagonal meet the meridian edges at 45 degrees exactly:
         * a watertight trace hits one of the two triangles, none may fall through. */
        if (st[k].holes)
            fail_msg("L=%d: %zu pixels fell through the sphere's front surface (rays through "
                     "shared edges: a miss, or a hit on the back)", orders[k], st[k].holes);
    }
    /* At degree 7 the truncation term is below 1e-3 of the plain closed form as well
     * (measured 6.8e-4; at L = 2 it is 1.8e-3, the term T_2 b of 5e-3 relative at most). */
    assert_true(st[1].max_rel_plain < 1e-3);
    /* Specular against the unmasked Phong closed form where the lobe clears the horizon: at
     * L = 7 only the truncation of the masked light separates them (measured 2.9e-3; at
     * L = 2 it is 0.25: a degree-2 light cannot carry a lobe of s = 10). */
    assert_true(st[1].max_rel_phong < 5e-3);
}

/* ---- test 2: the shadow of a card on a floor ------------------------------------------ */

#define CARD_HALF 0.25
#define CARD_HEIGHT 0.5
#define FLOOR_CELLS 40

/* The form factor from a floor point to the part of the card plane over [0, a] x [0, b]
 * (signed: odd in a and in b), relative to the point and at height h:
 * (1/2 pi) [A/sqrt(1+A^2) atan(B/sqrt(1+A^2)) + B/sqrt(1+B^2) atan(A/sqrt(1+B^2))],
 * A = a/h, B = b/h: the cosine-weighted solid angle of that rectangle over pi. */
static double corner_ff(double a, double b, double h)
{
    double A = a / h, B = b / h, sa = sqrt(1 + A * A), sb = sqrt(1 + B * B);
    return (A / sa * atan(B / sa) + B / sb * atan(A / sb)) / (2 * PI);
}

/* The card's form factor from floor point (x, y): superposition of the four corners. */
static double card_ff(double x, double y)
{
    double x1 = -CARD_HALF - x, x2 = CARD_HALF - x, y1 = -CARD_HALF - y, y2 = CARD_HALF - y,
           h = CARD_HEIGHT;
    return corner_ff(x2, y2, h) - corner_ff(x1, y2, h) - corner_ff(x2, y1, h) +
           corner_ff(x1, y1, h);
}

static void test_shadow(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_plane_with_occluder(FLOOR_CELLS, CARD_HALF, CARD_HEIGHT, &m, &err),
                     PRT_OK);
    write_off(tu_path(g_dir, "floor.off"), m);
    prt_mesh_destroy(&m);
    const float one[3] = {1, 1, 1};
    write_env(tu_path(g_dir, "env_one.exr"), 64, 32, env_const, (void *)one);
    const int W = 96, H = 96;
    const double eye[3] = {0, -2.4, 1.6}, at[3] = {0, 0, 0}, fov = 50;
    char args[2048];
    snprintf(args, sizeof args,
             "--mesh floor.off --env env_one.exr --out floor.exr --cache floor.db --order 7 "
             "--directions 4000 --workers 2 --quiet --width %d --height %d --eye %g,%g,%g "
             "--at 0,0,0 --fov %g --background 0.25,0.5,0.75",
             W, H, eye[0], eye[1], eye[2], fov);
    render_ok(args, "floor");
    prt_image_t img;
    read_layers(tu_path(g_dir, "floor.exr"), &img);
    prt_camera_frame_t fr;
    make_frame(eye, at, fov, W, H, &fr);
    const float bg[3] = {0.25f, 0.5f, 0.75f};
    double max_abs = 0, max_abs_far = 0, centre_got = -1, centre_d2 = 1e30, centre_want = 0;
    size_t floor_px = 0, far_px = 0, misses = 0;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            const float *p = img.pixels + ((size_t)y * W + x) * CH_COUNT;
            assert_true(p[CH_A] == 0.0f || p[CH_A] == 1.0f);
            if (p[CH_A] == 0.0f) {
                misses++;
                for (int c = 0; c < 3; c++)
                    if (memcmp(&p[CH_R + c], &bg[c], sizeof(float)))
                        fail_msg("miss (%d, %d) is not the --background colour", x, y);
                continue;
            }
            float d[3];
            pixel_dir(&fr, x, y, d);
            double q[3] = {eye[0] + p[CH_Z] * d[0], eye[1] + p[CH_Z] * d[1],
                           eye[2] + p[CH_Z] * d[2]};
            if (fabs(q[2]) > 1e-4 || p[CH_NZ] < 0.999f) continue; /* the card */
            /* Half a cell from the floor's edge: the light there is interpolated from the
             * edge vertices like anywhere else, but keep clear of the rim pixels. */
            if (fabs(q[0]) > 0.97 || fabs(q[1]) > 0.97) continue;
            floor_px++;
            double want = PI * (1 - card_ff(q[0], q[1]));
            for (int c = 0; c < 3; c++) {
                double e = fabs(p[CH_DR + c] - want);
                if (e > max_abs) max_abs = e;
                double r2 = q[0] * q[0] + q[1] * q[1];
                if (r2 > 0.8 * 0.8 && e > max_abs_far) max_abs_far = e;
            }
            if (q[0] * q[0] + q[1] * q[1] > 0.8 * 0.8) far_px++;
            double r2 = q[0] * q[0] + q[1] * q[1];
            if (r2 < centre_d2) {
                centre_d2 = r2;
                centre_got = p[CH_DR];
                centre_want = want;
            }
        }
    print_message("floor: %zu floor pixels (%zu beyond 0.8 of the card), %zu misses; diffuse "
                  "max |err| %.4g (%.3g of pi), beyond 0.8: %.4g; below the card (%.3g from the "
                  "centre): %.5g, pi (1 - F) = %.5g, unshadowed pi\n",
                  floor_px, far_px, misses, max_abs, max_abs / PI, max_abs_far,
                  sqrt(centre_d2), centre_got, centre_want);
    assert_true(floor_px > 2000 && far_px > 200);
    assert_true(misses > 0);
    assert_true(centre_d2 < 0.05 * 0.05);
    /* Far from the card: the unshadowed pi, less the card's small form factor. */
    assert_true(max_abs_far < 0.005 * PI); /* measured 0.0019 pi */
    /* Everywhere on the floor, the shadow as the form factor says, to 1% of pi (measured
     * 0.46%: the card's edge seen through 2,000 hemisphere directions, then truncated at
     * degree 7). */
    assert_true(max_abs < 0.01 * PI);
    /* Below the card: darker than 80% of the unshadowed value (F = 0.2396 there). */
    assert_true(centre_got < 0.8 * PI);
    assert_true(fabs(centre_got - centre_want) < 0.005 * PI); /* measured 0.0003 pi */
    prt_image_free(&img);
}

/* ---- test 3: relighting reuses bake and trace ------------------------------------------ */

static void test_relight(void **state)
{
    (void)state;
    const char *base = "--mesh sphere.off --cache sphere_L2.db --order 2 --directions " SPH_DIRS
                       " --pattern fibonacci --workers 1 --quiet --width 128 --height 128 --eye "
                       SPH_EYE " --at 0,0,0 --fov 35";
    char args[2048];
    /* The first render (a cache hit when test 1 ran, else it bakes). */
    snprintf(args, sizeof args, "%s --env env_sh.exr --out relight0.exr", base);
    render_ok(args, "relight0");
    prt_image_t first;
    read_layers(tu_path(g_dir, "relight0.exr"), &first);
    const char *variants[3][2] = {
        {"--env env_one.exr --out relight1.exr", "relight1"},
        {"--env env_sh.exr --kd 0.5 --ks 2 --shininess 3 --background 0,1,0 --out relight2.exr",
         "relight2"},
        {"--env env_sh.exr --env-rotate 90,0,0 --out relight3.exr", "relight3"},
    };
    for (int k = 0; k < 3; k++) {
        snprintf(args, sizeof args, "%s %s", base, variants[k][0]);
        render_ok(args, variants[k][1]);
        char o[64], exr[64];
        snprintf(o, sizeof o, "%s.stdout", variants[k][1]);
        snprintf(exr, sizeof exr, "%s.exr", variants[k][1]);
        const char *last = last_line(tu_path(g_dir, o));
        if (!strstr(last, " stages_reused=bake,trace "))
            fail_msg("%s: last line '%s'", variants[k][0], last);
        prt_image_t img;
        read_layers(tu_path(g_dir, exr), &img);
        assert_channel_identical(&first, &img, CH_A);
        assert_channel_identical(&first, &img, CH_Z);
        assert_channel_identical(&first, &img, CH_NX);
        assert_channel_identical(&first, &img, CH_NY);
        assert_channel_identical(&first, &img, CH_NZ);
        prt_image_free(&img);
    }
    prt_image_free(&first);
    sphere_stats_t st;
    /* A constant unit map: diffuse pi, specular 2 pi / (s + 1) at every hit (exact at any
     * degree >= 1 for a convex mesh, up to the direction set). */
    prt_image_t one;
    read_layers(tu_path(g_dir, "relight1.exr"), &one);
    double max_d = 0;
    for (size_t i = 0; i < (size_t)one.width * one.height; i++) {
        const float *p = one.pixels + i * CH_COUNT;
        if (p[CH_A] == 0.0f) continue;
        for (int c = 0; c < 3; c++) {
            double e = fabs(p[CH_DR + c] - PI) / PI;
            if (e > max_d) max_d = e;
        }
    }
    prt_image_free(&one);
    print_message("relight: constant map, diffuse max rel err against pi %.3g\n", max_d);
    assert_true(max_d < 1e-3);
    /* The material: composite with kd 0.5, ks 2, the --background at misses. */
    const float green[3] = {0, 1, 0};
    check_sphere(tu_path(g_dir, "relight2.exr"), 2, R_ID, NULL, green, 0.5f, 2.0f, 3, &st);
    print_message("relight: shininess 3, specular max rel err %.3g (masked-light exact value), "
                  "%.3g (Phong closed form)\n", st.max_rel_spec, st.max_rel_phong);
    assert_true(st.max_rel < 1e-3);
    assert_true(st.max_rel_spec < 1e-2);
    /* The map turned by a yaw of 90 degrees: the light from w is E(R^T w). */
    const double Rz[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1};
    check_sphere(tu_path(g_dir, "relight3.exr"), 2, Rz, tu_path(g_dir, "env_sh.exr"), NULL, 1.0f,
                 0.5f, 10, &st);
    print_message("relight: --env-rotate 90, diffuse max rel err %.3g\n", st.max_rel);
    assert_true(st.max_rel < 1e-3);
}

/* ---- test 6: bad input ----------------------------------------------------------------- */

static void expect_failure(const char *args, int code, const char *needle, const char *out)
{
    char tag[64];
    static int k;
    snprintf(tag, sizeof tag, "bad%d", ++k);
    char o[80], e[80];
    snprintf(o, sizeof o, "%s.stdout", tag);
    snprintf(e, sizeof e, "%s.stderr", tag);
    int rc = render(args, o, e);
    const char *msg = slurp(tu_path(g_dir, e));
    size_t len = strlen(msg);
    print_message("%s -> exit %d: %s", args, rc, msg);
    if (rc != code) fail_msg("'%s' exited %d, expected %d; stderr: %s", args, rc, code, msg);
    if (len == 0 || msg[len - 1] != '\n' || strchr(msg, '\n') != msg + len - 1)
        fail_msg("'%s': stderr is not one line: '%s'", args, msg);
    if (!strstr(msg, needle)) fail_msg("'%s': stderr '%s' does not name '%s'", args, msg, needle);
    if (out && file_exists(tu_path(g_dir, out))) fail_msg("'%s' wrote %s", args, out);
}

static void test_bad_input(void **state)
{
    (void)state;
    const char *base = "--mesh sphere.off --cache bad.db --order 2 --directions 200 --workers 1 "
                       "--quiet --width 16 --height 16";
    tu_write_file(tu_path(g_dir, "not_an_image.exr"), "hello, world\n", 13);
    /* A map with one NaN pixel. */
    {
        const int W = 32, H = 16;
        float *pl = calloc(3 * (size_t)W * H, sizeof *pl);
        assert_non_null(pl);
        for (int i = 0; i < 3 * W * H; i++) pl[i] = 1.0f;
        pl[(size_t)W * H + 5 * W + 7] = NAN; /* G of pixel (7, 5) */
        const char *names[3] = {"R", "G", "B"};
        const float *p3[3] = {pl, pl + W * H, pl + 2 * W * H};
        prt_err_t err = {0};
        assert_int_equal(prt_exr_write(tu_path(g_dir, "nan.exr"), W, H, 3, names, p3, &err),
                         PRT_OK);
        free(pl);
    }
    char args[2048];
    snprintf(args, sizeof args, "%s --env no_such_map.exr --out bad1.exr", base);
    expect_failure(args, 1, "no_such_map.exr", "bad1.exr");
    snprintf(args, sizeof args, "%s --env not_an_image.exr --out bad2.exr", base);
    expect_failure(args, 1, "not_an_image.exr", "bad2.exr");
    snprintf(args, sizeof args, "%s --env nan.exr --out bad3.exr", base);
    expect_failure(args, 1, "nan.exr", "bad3.exr");
    snprintf(args, sizeof args, "%s --env env_one.exr --env-rotate 90,abc --out bad4.exr", base);
    expect_failure(args, 2, "90,abc", "bad4.exr");
    snprintf(args, sizeof args, "%s --env env_one.exr --camera foo --out bad5.exr", base);
    expect_failure(args, 2, "--camera", "bad5.exr");
    snprintf(args, sizeof args, "%s --env env_one.exr", base);
    expect_failure(args, 2, "--out", NULL);
    /* Nothing was baked for any of them. */
    assert_false(file_exists(tu_path(g_dir, "bad1.exr.png")));
}

/* ---- set-up ---------------------------------------------------------------------------- */

static int setup(void **state)
{
    (void)state;
    const char *bin = tu_bin_path("prt-coordinator");
    if (!bin) {
        fprintf(stderr, "PRT_BIN_DIR is not set\n");
        return -1;
    }
    snprintf(g_bin, sizeof g_bin, "%s", bin);
    snprintf(g_dir, sizeof g_dir, "%s", tu_tmpdir());
    /* The sphere: 48 rings x 96 segments, 4,514 vertices. */
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    if (prt_mesh_sphere(48, 96, 1.0, &m, &err)) {
        fprintf(stderr, "%s\n", err.msg);
        return -1;
    }
    write_off(tu_path(g_dir, "sphere.off"), m);
    prt_mesh_destroy(&m);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    if (getenv("PRT_KEEP_TMP")) fprintf(stderr, "kept %s\n", g_dir);
    else tu_rmtree(g_dir);
    return 0;
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sphere_closed_form),
        cmocka_unit_test(test_shadow),
        cmocka_unit_test(test_relight),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
