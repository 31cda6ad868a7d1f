/* test_sh_rotate.c: real-SH rotation matrices: identity, orthogonality, bands that do not
 * mix, the closed forms about z and at degree 1, composition, agreement with projecting
 * the turned function, apply in place, and refused arguments. */
#include "testutil.h"

#include "project.h"
#include "sampling.h"
#include "sh.h"
#include "sh_rotate.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

/* c = a b, row-major 3 x 3. */
static void mul3(const double a[9], const double b[9], double c[9])
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            c[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
}

/* R = Rz(yaw) Ry(pitch) Rx(roll), radians, as prt_envmap_set_rotation builds it. */
static void ypr(double yaw, double pitch, double roll, double r[9])
{
    const double rz[9] = {cos(yaw), -sin(yaw), 0, sin(yaw), cos(yaw), 0, 0, 0, 1};
    const double ry[9] = {cos(pitch), 0, sin(pitch), 0, 1, 0, -sin(pitch), 0, cos(pitch)};
    const double rx[9] = {1, 0, 0, 0, cos(roll), -sin(roll), 0, sin(roll), cos(roll)};
    double t[9];
    mul3(rz, ry, t);
    mul3(t, rx, r);
}

static prt_sh_rotation_t *make(int L, const double r[9])
{
    prt_err_t err = {0};
    prt_sh_rotation_t *d = prt_sh_rotation_new(L, r, &err);
    if (!d) fail_msg("prt_sh_rotation_new(%d): %s", L, err.msg);
    assert_int_equal(prt_sh_rotation_degree(d), L);
    return d;
}

/* Largest |D^l_{m m'} - want(l, m, m')| over all bands. */
typedef double (*entry_fn)(int l, int m, int mp, const void *ctx);
static double band_error(const prt_sh_rotation_t *d, entry_fn want, const void *ctx)
{
    double worst = 0;
    for (int l = 0; l <= prt_sh_rotation_degree(d); l++) {
        const double *b = prt_sh_rotation_band(d, l);
        const int n = 2 * l + 1;
        for (int m = -l; m <= l; m++)
            for (int mp = -l; mp <= l; mp++)
                worst = fmax(worst, fabs(b[(m + l) * n + mp + l] - want(l, m, mp, ctx)));
    }
    return worst;
}

static double identity_entry(int l, int m, int mp, const void *ctx)
{
    (void)l, (void)ctx;
    return m == mp;
}

static void test_identity(void **state)
{
    (void)state;
    const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    for (int L = 0; L <= 30; L += 10) {
        prt_sh_rotation_t *d = make(L, id);
        double e = band_error(d, identity_entry, NULL);
        print_message("identity, L = %d: max |D - I| %.3g\n", L, e);
        assert_true(e < 1e-13);
        prt_sh_rotation_destroy(&d);
        prt_sh_rotation_destroy(&d); /* safe twice */
    }
    prt_sh_rotation_destroy(NULL);
}

/* D^l D^l^T = I to 1e-13 for generic rotations, at degrees up to 40. */
static void test_orthogonal(void **state)
{
    (void)state;
    const int degrees[] = {1, 7, 30, 40};
    for (size_t k = 0; k < sizeof degrees / sizeof *degrees; k++) {
        const int L = degrees[k];
        double r[9];
        ypr(0.3 + k, -1.1 + 0.2 * k, 2.5 - k, r);
        prt_sh_rotation_t *d = make(L, r);
        double worst = 0;
        for (int l = 0; l <= L; l++) {
            const double *b = prt_sh_rotation_band(d, l);
            const int n = 2 * l + 1;
            for (int i = 0; i < n; i++)
                for (int j = 0; j < n; j++) {
                    double s = 0;
                    for (int q = 0; q < n; q++) s += b[i * n + q] * b[j * n + q];
                    worst = fmax(worst, fabs(s - (i == j)));
                }
        }
        print_message("L = %d: max |D D^T - I| %.3g\n", L, worst);
        assert_true(worst < 1e-13);
        prt_sh_rotation_destroy(&d);
    }
}

/* The whole (L+1)^2 x (L+1)^2 matrix integral Y_i(w) Y_j(R^T w) dw by an independent exact
 * rule (more rings and azimuths than the module's): zero between different bands, the
 * module's blocks within a band. */
static void test_block_diagonal(void **state)
{
    (void)state;
    const int L = 6;
    const size_t N = prt_sh_count(L);
    double r[9];
    ypr(0.9, 0.4, -0.7, r);
    prt_samples_t s = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_samples_gauss_product(L + 3, 2 * L + 5, &s, &err), PRT_OK);
    double *full = calloc(N * N, sizeof *full), *ya = malloc(N * sizeof *ya),
           *yb = malloc(N * sizeof *yb);
    for (size_t j = 0; j < s.count; j++) {
        const double *w = s.dirs + 3 * j;
        double t[3];
        for (int i = 0; i < 3; i++) t[i] = r[i] * w[0] + r[3 + i] * w[1] + r[6 + i] * w[2];
        prt_sh_eval(L, w, ya);
        prt_sh_eval(L, t, yb);
        for (size_t a = 0; a < N; a++)
            for (size_t b = 0; b < N; b++) full[a * N + b] += s.weights[j] * ya[a] * yb[b];
    }
    prt_sh_rotation_t *d = make(L, r);
    double off = 0, in = 0;
    for (size_t a = 0; a < N; a++)
        for (size_t b = 0; b < N; b++) {
            const int la = prt_sh_degree_of(a), lb = prt_sh_degree_of(b);
            if (la != lb) {
                off = fmax(off, fabs(full[a * N + b]));
            } else {
                const int n = 2 * la + 1;
                const size_t f = (size_t)la * la;
                in = fmax(in, fabs(full[a * N + b] -
                                   prt_sh_rotation_band(d, la)[(a - f) * n + (b - f)]));
            }
        }
    print_message("L = %d: largest entry between bands %.3g, within bands vs module %.3g\n", L,
                  off, in);
    assert_true(off < 1e-13 && in < 1e-13);
    prt_sh_rotation_destroy(&d);
    free(full), free(ya), free(yb);
    prt_samples_free(&s);
}

/* About z by a: E'(p) = E(p - a), so c cos(m p) + s sin(m p) turns into
 * (c cos(ma) - s sin(ma)) cos(m p) + (c sin(ma) + s cos(ma)) sin(m p). */
static double zrot_entry(int l, int m, int mp, const void *ctx)
{
    (void)l;
    const double a = *(const double *)ctx;
    if (m == 0 || mp == 0) return m == mp;
    if (abs(m) != abs(mp)) return 0;
    const int k = abs(m);
    if (m == mp) return cos(k * a);
    return m < 0 ? sin(k * a) : -sin(k * a); /* D_{-k k} = sin, D_{k -k} = -sin */
}

static void test_about_z(void **state)
{
    (void)state;
    const double angles[] = {0.7, -2.1, PI / 2};
    for (size_t k = 0; k < 3; k++) {
        const double a = angles[k];
        const double r[9] = {cos(a), -sin(a), 0, sin(a), cos(a), 0, 0, 0, 1};
        prt_sh_rotation_t *d = make(12, r);
        double e = band_error(d, zrot_entry, &a);
        print_message("about z by %g: max |D - closed form| %.3g\n", a, e);
        assert_true(e < 1e-13);
        prt_sh_rotation_destroy(&d);
    }
    /* The sign, concretely: yaw 90 carries the x lobe (Y_1^1) to +y (Y_1^-1). */
    const double yaw90[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1};
    prt_sh_rotation_t *d = make(1, yaw90);
    double in[4] = {0, 0, 0, 1}, out[4];
    prt_sh_rotation_apply(d, 1, in, out);
    assert_true(fabs(out[1] - 1) < 1e-14 && fabs(out[3]) < 1e-14);
    prt_sh_rotation_destroy(&d);
}

/* Degree 1 is R in the order (y, z, x): Y_1(R v) = k P R v, so D^1 = P R P^T. */
static double deg1_entry(int l, int m, int mp, const void *ctx)
{
    const double *r = ctx;
    static const int axis[3] = {1, 2, 0}; /* m = -1, 0, 1 -> y, z, x */
    if (l == 0) return 1;
    return r[3 * axis[m + 1] + axis[mp + 1]];
}

static void test_degree_one(void **state)
{
    (void)state;
    double r[9];
    ypr(0.5, 1.2, -0.3, r);
    prt_sh_rotation_t *d = make(1, r);
    double e = band_error(d, deg1_entry, r);
    assert_true(e < 1e-14);
    prt_sh_rotation_destroy(&d);
    /* A reflection (det -1) is orthogonal too: x -> -x. */
    const double mirror[9] = {-1, 0, 0, 0, 1, 0, 0, 0, 1};
    d = make(1, mirror);
    assert_true(band_error(d, deg1_entry, mirror) < 1e-14);
    prt_sh_rotation_destroy(&d);
}

/* D(R1 R2) = D(R1) D(R2), band by band. */
static void test_composition(void **state)
{
    (void)state;
    const int L = 15;
    double r1[9], r2[9], r12[9];
    ypr(0.4, -0.8, 1.9, r1);
    ypr(-2.2, 0.6, 0.1, r2);
    mul3(r1, r2, r12);
    prt_sh_rotation_t *d1 = make(L, r1), *d2 = make(L, r2), *d12 = make(L, r12);
    double worst = 0;
    for (int l = 0; l <= L; l++) {
        const int n = 2 * l + 1;
        const double *a = prt_sh_rotation_band(d1, l), *b = prt_sh_rotation_band(d2, l),
                     *c = prt_sh_rotation_band(d12, l);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double s = 0;
                for (int q = 0; q < n; q++) s += a[i * n + q] * b[q * n + j];
                worst = fmax(worst, fabs(s - c[i * n + j]));
            }
    }
    print_message("L = %d: max |D(R1 R2) - D(R1) D(R2)| %.3g\n", L, worst);
    assert_true(worst < 1e-13);
    prt_sh_rotation_destroy(&d1), prt_sh_rotation_destroy(&d2), prt_sh_rotation_destroy(&d12);
}

/* Turning the coefficients of f = sum c_i Y_i equals projecting f(R^T w) with an exact
 * rule (another Gauss product than the module's). */
struct turned { int L; const double *c; const double *r; double *y; };
static double turned_fn(const double w[3], void *ctx)
{
    struct turned *t = ctx;
    double v[3];
    for (int i = 0; i < 3; i++) v[i] = t->r[i] * w[0] + t->r[3 + i] * w[1] + t->r[6 + i] * w[2];
    prt_sh_eval(t->L, v, t->y);
    double f = 0;
    for (size_t i = 0; i < prt_sh_count(t->L); i++) f += t->c[i] * t->y[i];
    return f;
}

static void test_matches_projection(void **state)
{
    (void)state;
    const int L = 8;
    const size_t N = prt_sh_count(L);
    double c[81], y[81], want[81], got[81];
    for (size_t i = 0; i < N; i++) c[i] = sin(1.7 * i + 0.3) / (1 + prt_sh_degree_of(i));
    double r[9];
    ypr(2.0, -0.6, 0.8, r);
    struct turned t = {L, c, r, y};
    prt_samples_t s = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_samples_gauss_product(L + 2, 2 * L + 3, &s, &err), PRT_OK);
    double *values = malloc(s.count * sizeof *values);
    for (size_t j = 0; j < s.count; j++) values[j] = turned_fn(s.dirs + 3 * j, &t);
    assert_int_equal(prt_project_quad(L, &s, values, want, &err), PRT_OK);
    prt_sh_rotation_t *d = make(L, r);
    prt_sh_rotation_apply(d, L, c, got);
    double worst = 0;
    for (size_t i = 0; i < N; i++) worst = fmax(worst, fabs(got[i] - want[i]));
    print_message("L = %d: max |D c - projection of the turned function| %.3g\n", L, worst);
    assert_true(worst < 1e-12);
    /* In place gives the same; a lower degree uses the first bands only. */
    double same[81];
    memcpy(same, c, sizeof same);
    prt_sh_rotation_apply(d, L, same, same);
    assert_memory_equal(same, got, N * sizeof *got);
    double low[16];
    prt_sh_rotation_apply(d, 3, c, low);
    assert_memory_equal(low, got, sizeof low);
    prt_sh_rotation_destroy(&d);
    free(values);
    prt_samples_free(&s);
}

static void test_refusals(void **state)
{
    (void)state;
    const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    const double scaled[9] = {2, 0, 0, 0, 1, 0, 0, 0, 1};
    const double bad[9] = {1, 0, 0, 0, NAN, 0, 0, 0, 1};
    prt_err_t err = {0};
    assert_null(prt_sh_rotation_new(-1, id, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_sh_rotation_new(PRT_SH_ROTATE_MAX_DEGREE + 1, id, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    prt_err_clear(&err);
    assert_null(prt_sh_rotation_new(3, scaled, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    print_message("%s\n", err.msg);
    prt_err_clear(&err);
    assert_null(prt_sh_rotation_new(3, bad, &err));
    assert_int_equal(err.rc, PRT_ERR_ARG);
    assert_null(prt_sh_rotation_new(3, NULL, NULL));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_identity),       cmocka_unit_test(test_orthogonal),
        cmocka_unit_test(test_block_diagonal), cmocka_unit_test(test_about_z),
        cmocka_unit_test(test_degree_one),     cmocka_unit_test(test_composition),
        cmocka_unit_test(test_matches_projection), cmocka_unit_test(test_refusals),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
