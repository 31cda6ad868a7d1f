/* view_data.c: the bodies `view` serves (see view_data.h). */
#include "view_data.h"

#include "env_load.h"
#include "sh.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the data endpoints are the host's bytes: little-endian hosts only"
#endif

/* Adds a body (taken: freed with d, also on failure). */
static prt_rc_t add_blob(view_data_t *d, const char *path, const char *type, void *data,
                         size_t size, prt_err_t *err)
{
    if (!data) return prt_err_set(err, PRT_ERR_NOMEM, "view: out of memory for %s", path);
    if (d->count == HTTP_MAX_ROUTES) {
        free(data);
        return prt_err_set(err, PRT_ERR_ARG, "view: more than %d bodies", HTTP_MAX_ROUTES);
    }
    view_blob_t *b = &d->blobs[d->count++];
    snprintf(b->path, sizeof b->path, "%s", path);
    b->type = type;
    b->data = data;
    b->size = size;
    return PRT_OK;
}

/* Adds a copy of size bytes at src. */
static prt_rc_t add_copy(view_data_t *d, const char *path, const void *src, size_t size,
                         prt_err_t *err)
{
    void *copy = malloc(size ? size : 1);
    if (copy) memcpy(copy, src, size);
    return add_blob(d, path, "application/octet-stream", copy, size, err);
}

/* The whole file at path, malloc'd, into *data and *size. */
static prt_rc_t read_file(const char *path, void **data, size_t *size, prt_err_t *err)
{
    FILE *f = fopen(path, "rb");
    long n = -1;
    if (f && fseek(f, 0, SEEK_END) == 0) n = ftell(f);
    if (n < 0 || fseek(f, 0, SEEK_SET) != 0) {
        if (f) fclose(f);
        return prt_err_set(err, PRT_ERR_IO, "%s: cannot read the page's file", path);
    }
    *data = malloc((size_t)n + 1);
    if (*data && fread(*data, 1, (size_t)n, f) != (size_t)n) {
        free(*data);
        *data = NULL;
    }
    fclose(f);
    if (!*data) return prt_err_set(err, PRT_ERR_IO, "%s: cannot read the page's file", path);
    *size = (size_t)n;
    return PRT_OK;
}

prt_rc_t view_data_add_page(view_data_t *d, const char *web_dir, prt_err_t *err)
{
    static const struct { const char *file, *route, *type; } PAGE[] = {
        {"index.html", "/", "text/html; charset=utf-8"},
        {"viewer.js", "/viewer.js", "text/javascript; charset=utf-8"},
        {"viewer.css", "/viewer.css", "text/css; charset=utf-8"},
        {"relight_worker.js", "/relight_worker.js", "text/javascript; charset=utf-8"},
    };
    for (size_t i = 0; i < sizeof PAGE / sizeof *PAGE; i++) {
        char path[4096];
        void *data = NULL;
        size_t size = 0;
        snprintf(path, sizeof path, "%s/%s", web_dir, PAGE[i].file);
        prt_rc_t rc = read_file(path, &data, &size, err);
        if (!rc) rc = add_blob(d, PAGE[i].route, PAGE[i].type, data, size, err);
        if (rc) return rc;
    }
    return PRT_OK;
}

/* The lat-long preview of map: each pixel the mean of 4 x 4 bilinear samples in its cell. */
static float *map_preview(const prt_envmap_t *env)
{
    enum { W = VIEW_PREVIEW_WIDTH, H = VIEW_PREVIEW_HEIGHT, S = 4 };
    float *rgb = malloc((size_t)W * H * 3 * sizeof *rgb);
    for (int y = 0; rgb && y < H; y++)
        for (int x = 0; x < W; x++) {
            double sum[3] = {0, 0, 0}, dir[3];
            for (int k = 0; k < S * S; k++) {
                float v[3];
                prt_envmap_latlong_dir(W, H, x + (k % S + 0.5) / S, y + (k / S + 0.5) / S, dir);
                prt_envmap_sample(env, dir, v);
                for (int c = 0; c < 3; c++) sum[c] += v[c];
            }
            for (int c = 0; c < 3; c++) rgb[((size_t)y * W + x) * 3 + c] = (float)(sum[c] / (S * S));
        }
    return rgb;
}

/* The file name of path as a JSON string's content: printable ASCII, quotes and backslashes
 * replaced. */
static void json_name(const char *path, char *out, size_t cap)
{
    const char *s = strrchr(path, '/');
    s = s ? s + 1 : path;
    size_t n = 0;
    for (; *s && n + 1 < cap; s++)
        out[n++] = (*s < 0x20 || *s > 0x7e || *s == '"' || *s == '\\') ? '_' : *s;
    out[n] = '\0';
}

prt_rc_t view_data_add_map(view_data_t *d, int index, const char *path,
                           prt_env_mapping_t mapping, int L, prt_err_t *err)
{
    prt_envmap_t *env = NULL;
    size_t N = prt_sh_count(L);
    double *coeffs = NULL;
    prt_rc_t rc = env_load(path, mapping, &env, err);
    if (rc) return rc;
    if (!(coeffs = malloc(3 * N * sizeof *coeffs))) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
        goto done;
    }
    char route[64], route2[64], name[256];
    snprintf(route, sizeof route, "/data/map%d.f64", index);
    snprintf(route2, sizeof route2, "/data/map%d-preview.f32", index);
    if ((rc = prt_envmap_project_auto(env, L, coeffs, err))) goto done;
    rc = add_blob(d, route, "application/octet-stream", coeffs, 3 * N * sizeof *coeffs, err);
    coeffs = NULL;
    if (!rc)
        rc = add_blob(d, route2, "application/octet-stream", map_preview(env),
                      (size_t)VIEW_PREVIEW_WIDTH * VIEW_PREVIEW_HEIGHT * 3 * sizeof(float), err);
    if (rc) goto done;
    json_name(path, name, sizeof name);
    size_t used = strlen(d->maps_json);
    snprintf(d->maps_json + used, sizeof d->maps_json - used,
             "%s{\"name\": \"%s\", \"coeffs\": \"%s\", \"preview\": \"%s\", "
             "\"preview_width\": %d, \"preview_height\": %d}",
             used ? ", " : "", name, route, route2, VIEW_PREVIEW_WIDTH, VIEW_PREVIEW_HEIGHT);
done:
    free(coeffs);
    prt_envmap_destroy(&env);
    return rc;
}

prt_rc_t view_data_add_mesh(view_data_t *d, const prt_mesh_t *mesh, int L, float *coeffs,
                            size_t stride, prt_err_t *err)
{
    size_t V = mesh->vertex_count, T = mesh->triangle_count;
    prt_rc_t rc = add_blob(d, "/data/coeffs.f32", "application/octet-stream", coeffs,
                           V * stride * sizeof *coeffs, err);
    if (!rc) rc = add_copy(d, "/data/positions.f32", mesh->positions, V * 3 * sizeof(float), err);
    if (!rc) rc = add_copy(d, "/data/normals.f32", mesh->normals, V * 3 * sizeof(float), err);
    if (!rc) rc = add_copy(d, "/data/indices.u32", mesh->triangles, T * 3 * sizeof(uint32_t), err);
    if (rc) return rc;
    size_t cap = sizeof d->maps_json + 1024;
    char *json = malloc(cap);
    if (json) {
        const float *lo = mesh->bounds_min, *hi = mesh->bounds_max;
        int n = snprintf(json, cap,
            "{\"format\": 1, \"vertices\": %zu, \"triangles\": %zu, \"degree\": %d, "
            "\"coeff_degree\": %d, \"coeff_stride\": %zu,\n"
            " \"bounds\": [[%.9g, %.9g, %.9g], [%.9g, %.9g, %.9g]],\n"
            " \"positions\": \"/data/positions.f32\", \"normals\": \"/data/normals.f32\", "
            "\"indices\": \"/data/indices.u32\", \"coeffs\": \"/data/coeffs.f32\",\n"
            " \"maps\": [%s]}\n",
            V, T, L, 2 * L, stride, lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], d->maps_json);
        return add_blob(d, "/data/manifest.json", "application/json", json, (size_t)n, err);
    }
    return prt_err_set(err, PRT_ERR_NOMEM, "view: out of memory for the manifest");
}

size_t view_data_routes(const view_data_t *d, http_route_t *routes)
{
    for (size_t i = 0; i < d->count; i++)
        routes[i] = (http_route_t){d->blobs[i].path, d->blobs[i].type, d->blobs[i].data,
                                   d->blobs[i].size};
    return d->count;
}

void view_data_clear(view_data_t *d)
{
    for (size_t i = 0; i < d->count; i++) free(d->blobs[i].data);
    memset(d, 0, sizeof *d);
}
