/* mesh_gen.c: procedural meshes for tests (UV sphere, floor with a floating card, torus), each
 * through the same finishing step as a loaded mesh. */
#include "mesh.h"

#include <math.h>
#include <stdlib.h>

static const double PI = 3.14159265358979323846;

/* Allocates the arrays of a mesh about to be generated, or fails with PRT_ERR_NOMEM. */
static prt_rc_t alloc_arrays(const char *name, size_t nv, size_t nt, float **p, uint32_t **t,
                             prt_err_t *err)
{
    *p = malloc(3 * nv * sizeof **p);
    *t = malloc(3 * nt * sizeof **t);
    if (!*p || !*t) {
        free(*p);
        free(*t);
        *p = NULL;
        *t = NULL;
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory for %zu vertices", name, nv);
    }
    return PRT_OK;
}

static void set3(float *p, double x, double y, double z)
{
    p[0] = (float)x;
    p[1] = (float)y;
    p[2] = (float)z;
}

static void tri(uint32_t *t, size_t a, size_t b, size_t c)
{
    t[0] = (uint32_t)a;
    t[1] = (uint32_t)b;
    t[2] = (uint32_t)c;
}

prt_rc_t prt_mesh_sphere(int rings, int segments, double radius, prt_mesh_t **out, prt_err_t *err)
{
    static const char *name = "sphere";
    float *p = NULL;
    uint32_t *t = NULL;
    *out = NULL;
    if (rings < 2 || segments < 3 || rings > 65536 || segments > 65536 || !(radius > 0) ||
        !isfinite(radius))
        return prt_err_set(err, PRT_ERR_ARG,
                           "%s: need rings >= 2, segments >= 3, radius > 0 (got %d, %d, %g)", name,
                           rings, segments, radius);
    size_t R = (size_t)rings, S = (size_t)segments;
    size_t nv = 2 + (R - 1) * S, nt = 2 * S * (R - 1);
    if ((size_t)rings * (size_t)segments > 100000000)
        return prt_err_set(err, PRT_ERR_ARG, "%s: %d x %d is too many vertices", name, rings,
                           segments);
    prt_rc_t rc = alloc_arrays(name, nv, nt, &p, &t, err);
    if (rc) return rc;

    size_t south = nv - 1;
    set3(p, 0, 0, radius);
    for (size_t r = 1; r < R; r++) {
        double th = PI * (double)r / (double)R;
        for (size_t k = 0; k < S; k++) {
            double ph = 2 * PI * (double)k / (double)S;
            set3(&p[3 * (1 + (r - 1) * S + k)], radius * sin(th) * cos(ph),
                 radius * sin(th) * sin(ph), radius * cos(th));
        }
    }
    set3(&p[3 * south], 0, 0, -radius);

    uint32_t *q = t;
    for (size_t k = 0; k < S; k++) { /* northern cap */
        tri(q, 0, 1 + k, 1 + (k + 1) % S);
        q += 3;
    }
    for (size_t r = 1; r + 1 < R; r++) { /* bands between circle r and r + 1 */
        size_t a = 1 + (r - 1) * S, b = a + S;
        for (size_t k = 0; k < S; k++) {
            size_t k1 = (k + 1) % S;
            tri(q, a + k, b + k, b + k1);
            tri(q + 3, a + k, b + k1, a + k1);
            q += 6;
        }
    }
    size_t last = 1 + (R - 2) * S;
    for (size_t k = 0; k < S; k++) { /* southern cap */
        tri(q, south, last + (k + 1) % S, last + k);
        q += 3;
    }

    rc = prt_mesh_adopt_arrays(name, p, nv, t, nt, NULL, out, err);
    if (rc) return rc;
    /* Exact normals: the normalised positions. */
    prt_mesh_t *m = *out;
    for (size_t v = 0; v < m->vertex_count; v++) {
        const float *x = &m->positions[3 * v];
        double len = sqrt((double)x[0] * x[0] + (double)x[1] * x[1] + (double)x[2] * x[2]);
        set3(&m->normals[3 * v], x[0] / len, x[1] / len, x[2] / len);
    }
    return PRT_OK;
}

prt_rc_t prt_mesh_plane_with_occluder(int floor_cells, double half, double height,
                                      prt_mesh_t **out, prt_err_t *err)
{
    static const char *name = "plane_with_occluder";
    float *p = NULL;
    uint32_t *t = NULL;
    *out = NULL;
    if (floor_cells < 1 || floor_cells > 10000 || !(half > 0) || !(height > 0) ||
        !isfinite(half) || !isfinite(height))
        return prt_err_set(err, PRT_ERR_ARG,
                           "%s: need 1 <= floor_cells <= 10000, half > 0, height > 0 (got %d, "
                           "%g, %g)",
                           name, floor_cells, half, height);
    size_t n = (size_t)floor_cells, row = n + 1;
    size_t nv = row * row + 4, nt = 2 * n * n + 2;
    prt_rc_t rc = alloc_arrays(name, nv, nt, &p, &t, err);
    if (rc) return rc;

    for (size_t j = 0; j <= n; j++)
        for (size_t i = 0; i <= n; i++)
            set3(&p[3 * (j * row + i)], -1.0 + 2.0 * (double)i / (double)n,
                 -1.0 + 2.0 * (double)j / (double)n, 0.0);
    size_t c = row * row;
    set3(&p[3 * c], -half, -half, height);
    set3(&p[3 * (c + 1)], half, -half, height);
    set3(&p[3 * (c + 2)], half, half, height);
    set3(&p[3 * (c + 3)], -half, half, height);

    uint32_t *q = t;
    for (size_t j = 0; j < n; j++) {
        for (size_t i = 0; i < n; i++) {
            size_t v = j * row + i;
            tri(q, v, v + 1, v + row + 1); /* counter-clockwise seen from +z */
            tri(q + 3, v, v + row + 1, v + row);
            q += 6;
        }
    }
    tri(q, c, c + 2, c + 1); /* clockwise seen from +z: faces -z */
    tri(q + 3, c, c + 3, c + 2);

    return prt_mesh_adopt_arrays(name, p, nv, t, nt, NULL, out, err);
}

prt_rc_t prt_mesh_torus(int major_segments, int minor_segments, double major_radius,
                        double minor_radius, prt_mesh_t **out, prt_err_t *err)
{
    static const char *name = "torus";
    float *p = NULL;
    uint32_t *t = NULL;
    *out = NULL;
    if (major_segments < 3 || minor_segments < 3 || major_segments > 65536 ||
        minor_segments > 65536 || !(minor_radius > 0) || !(major_radius > minor_radius) ||
        !isfinite(major_radius))
        return prt_err_set(err, PRT_ERR_ARG,
                           "%s: need segments >= 3 and 0 < minor_radius < major_radius (got %d, "
                           "%d, %g, %g)",
                           name, major_segments, minor_segments, major_radius, minor_radius);
    size_t M = (size_t)major_segments, m = (size_t)minor_segments;
    if (M * m > 100000000)
        return prt_err_set(err, PRT_ERR_ARG, "%s: %zu x %zu is too many vertices", name, M, m);
    size_t nv = M * m, nt = 2 * M * m;
    prt_rc_t rc = alloc_arrays(name, nv, nt, &p, &t, err);
    if (rc) return rc;

    for (size_t i = 0; i < M; i++) {
        double ph = 2 * PI * (double)i / (double)M;
        for (size_t j = 0; j < m; j++) {
            double th = 2 * PI * (double)j / (double)m;
            double rr = major_radius + minor_radius * cos(th);
            set3(&p[3 * (i * m + j)], rr * cos(ph), rr * sin(ph), minor_radius * sin(th));
        }
    }
    uint32_t *q = t;
    for (size_t i = 0; i < M; i++) {
        size_t i1 = (i + 1) % M;
        for (size_t j = 0; j < m; j++) {
            size_t j1 = (j + 1) % m;
            /* Quad (i, j) (i1, j) (i1, j1) (i, j1): counter-clockwise seen from outside. */
            tri(q, i * m + j, i1 * m + j, i1 * m + j1);
            tri(q + 3, i * m + j, i1 * m + j1, i * m + j1);
            q += 6;
        }
    }

    rc = prt_mesh_adopt_arrays(name, p, nv, t, nt, NULL, out, err);
    if (rc) return rc;
    prt_mesh_t *me = *out;
    for (size_t i = 0; i < M; i++) {
        double ph = 2 * PI * (double)i / (double)M;
        for (size_t j = 0; j < m; j++) {
            double th = 2 * PI * (double)j / (double)m;
            set3(&me->normals[3 * (i * m + j)], cos(th) * cos(ph), cos(th) * sin(ph), sin(th));
        }
    }
    return PRT_OK;
}
