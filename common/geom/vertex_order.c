/* vertex_order.c: Morton order of the vertices inside windows of the mesh's order. */
#include "vertex_order.h"

#include <stdlib.h>
#include <string.h>

/* The low 21 bits of x, spread to every third bit. */
static uint64_t spread3(uint64_t x)
{
    x &= 0x1fffff;
    x = (x | x << 32) & 0x1f00000000ffffull;
    x = (x | x << 16) & 0x1f0000ff0000ffull;
    x = (x | x << 8) & 0x100f00f00f00f00full;
    x = (x | x << 4) & 0x10c30c30c30c30c3ull;
    x = (x | x << 2) & 0x1249249249249249ull;
    return x;
}

uint64_t prt_morton3(const float p[3], const float lo[3], const float hi[3])
{
    uint64_t code = 0;
    for (int k = 0; k < 3; k++) {
        double extent = (double)hi[k] - (double)lo[k];
        double t = extent > 0 ? ((double)p[k] - (double)lo[k]) / extent : 0.0;
        /* Exact IEEE operations in double: the same cell on every machine. */
        double cell = t * 2097152.0;
        uint64_t q = !(cell > 0) ? 0 : cell >= 2097151.0 ? 2097151 : (uint64_t)cell;
        code |= spread3(q) << k;
    }
    return code;
}

typedef struct keyed {
    uint64_t code;
    uint32_t vertex;
} keyed_t;

/* Sorts keys[0..n-1] by code, ties in the order given (a stable LSD radix sort, a byte a
 * pass; tmp has room for n). Leaves the result in keys. */
static void sort_by_code(keyed_t *keys, keyed_t *tmp, size_t n)
{
    for (int shift = 0; shift < 64; shift += 8) {
        size_t count[257] = {0};
        for (size_t i = 0; i < n; i++) count[((keys[i].code >> shift) & 0xff) + 1]++;
        if (count[((keys[0].code >> shift) & 0xff) + 1] == n) continue; /* one byte value */
        for (int b = 0; b < 256; b++) count[b + 1] += count[b];
        for (size_t i = 0; i < n; i++) tmp[count[(keys[i].code >> shift) & 0xff]++] = keys[i];
        memcpy(keys, tmp, n * sizeof *keys);
    }
}

prt_rc_t prt_vertex_order(const prt_mesh_t *mesh, uint32_t window, uint32_t *order,
                          prt_err_t *err)
{
    size_t V = mesh->vertex_count;
    if (window == 0) return prt_err_set(err, PRT_ERR_ARG, "vertex order: a window of 0 vertices");
    if (V > UINT32_MAX)
        return prt_err_set(err, PRT_ERR_ARG, "vertex order: %zu vertices are too many", V);
    size_t W = window < V ? window : V;
    keyed_t *keys = malloc((W ? W : 1) * sizeof *keys), *tmp = malloc((W ? W : 1) * sizeof *tmp);
    if (!keys || !tmp) {
        free(keys);
        free(tmp);
        return prt_err_set(err, PRT_ERR_NOMEM, "vertex order: out of memory");
    }
    for (size_t s = 0; s < V; s += W) {
        size_t n = V - s < W ? V - s : W;
        for (size_t i = 0; i < n; i++) {
            keys[i].vertex = (uint32_t)(s + i);
            keys[i].code = prt_morton3(mesh->positions + 3 * (s + i), mesh->bounds_min,
                                       mesh->bounds_max);
        }
        if (n) sort_by_code(keys, tmp, n);
        for (size_t i = 0; i < n; i++) order[s + i] = keys[i].vertex;
    }
    free(keys);
    free(tmp);
    return PRT_OK;
}
