/* bench-subdivide: the large meshes of the scale figures, made from a real one. Each level
 * splits every triangle 1:4 at its edges' midpoints (the surface does not move; a closed mesh
 * of V vertices and F triangles gets V + 3F/2 vertices and 4F triangles), and the result is
 * written as OFF with every float exact (%.9g). The same input gives the same bytes.
 * Prints: vertices=… triangles=… seconds=…
 * usage: bench-subdivide IN_MESH LEVELS OUT.off   (bunny00.off: 1 -> 150,818, 2 -> 603,266,
 *                                                   3 -> 2,413,058 vertices) */
#include "mesh.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct {
    float *pos;     /* 3 * count */
    size_t count, cap;
    uint32_t *tri;  /* 3 * tri_count */
    size_t tri_count;
} grid_mesh_t;

typedef struct {
    uint64_t *keys; /* (min << 32 | max) + 1; 0 = empty */
    uint32_t *vals;
    size_t mask;
} edge_map_t;

static void die(const char *msg)
{
    fprintf(stderr, "bench-subdivide: %s\n", msg);
    exit(1);
}

static void *xcalloc(size_t n, size_t size)
{
    void *p = calloc(n, size);
    if (!p)
        die("out of memory");
    return p;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* The vertex at the midpoint of edge (a, b), made the first time the edge is met. */
static uint32_t midpoint(grid_mesh_t *m, edge_map_t *map, uint32_t a, uint32_t b)
{
    uint32_t lo = a < b ? a : b, hi = a < b ? b : a;
    uint64_t key = (((uint64_t)lo << 32) | hi) + 1;
    size_t i = (size_t)((key * 0x9E3779B97F4A7C15ull) >> 17) & map->mask;
    while (map->keys[i] != 0 && map->keys[i] != key)
        i = (i + 1) & map->mask;
    if (map->keys[i] == key)
        return map->vals[i];
    if (m->count == m->cap || m->count >= UINT32_MAX)
        die("too many vertices");
    for (int k = 0; k < 3; k++)
        m->pos[3 * m->count + k] = (m->pos[3 * lo + k] + m->pos[3 * hi + k]) * 0.5f;
    map->keys[i] = key;
    map->vals[i] = (uint32_t)m->count;
    return (uint32_t)m->count++;
}

/* One 1:4 level: new arrays in *m. */
static void split_level(grid_mesh_t *m)
{
    size_t edges_max = 3 * m->tri_count;
    size_t slots = 1;
    while (slots < 2 * edges_max)
        slots <<= 1;
    edge_map_t map = {xcalloc(slots, sizeof(uint64_t)), xcalloc(slots, sizeof(uint32_t)),
                      slots - 1};
    grid_mesh_t out = {xcalloc(3 * (m->count + edges_max), sizeof(float)), m->count,
                       m->count + edges_max, xcalloc(12 * m->tri_count, sizeof(uint32_t)),
                       4 * m->tri_count};
    memcpy(out.pos, m->pos, 3 * m->count * sizeof(float));
    for (size_t t = 0; t < m->tri_count; t++) {
        const uint32_t *v = m->tri + 3 * t;
        uint32_t ab = midpoint(&out, &map, v[0], v[1]);
        uint32_t bc = midpoint(&out, &map, v[1], v[2]);
        uint32_t ca = midpoint(&out, &map, v[2], v[0]);
        uint32_t quad[12] = {v[0], ab, ca, ab, v[1], bc, ca, bc, v[2], ab, bc, ca};
        memcpy(out.tri + 12 * t, quad, sizeof quad);
    }
    free(map.keys);
    free(map.vals);
    free(m->pos);
    free(m->tri);
    *m = out;
}

static void write_off(const grid_mesh_t *m, const char *path)
{
    FILE *f = fopen(path, "w");
    if (!f)
        die("cannot create the output file");
    fprintf(f, "OFF\n%zu %zu 0\n", m->count, m->tri_count);
    for (size_t i = 0; i < m->count; i++)
        fprintf(f, "%.9g %.9g %.9g\n", m->pos[3 * i], m->pos[3 * i + 1], m->pos[3 * i + 2]);
    for (size_t t = 0; t < m->tri_count; t++)
        fprintf(f, "3 %u %u %u\n", m->tri[3 * t], m->tri[3 * t + 1], m->tri[3 * t + 2]);
    if (fclose(f) != 0)
        die("cannot write the output file");
}

int main(int argc, char **argv)
{
    if (argc != 4 || atoi(argv[2]) < 0 || atoi(argv[2]) > 6) {
        fprintf(stderr, "usage: bench-subdivide IN_MESH LEVELS(0-6) OUT.off\n");
        return 2;
    }
    double t0 = now_s();
    prt_err_t err = {0};
    prt_mesh_t *in = NULL;
    if (prt_mesh_load(argv[1], NULL, &in, &err) != PRT_OK)
        die(err.msg);
    grid_mesh_t m = {xcalloc(3 * in->vertex_count, sizeof(float)), in->vertex_count,
                     in->vertex_count, xcalloc(3 * in->triangle_count, sizeof(uint32_t)),
                     in->triangle_count};
    memcpy(m.pos, in->positions, 3 * m.count * sizeof(float));
    memcpy(m.tri, in->triangles, 3 * m.tri_count * sizeof(uint32_t));
    prt_mesh_destroy(&in);
    for (int level = atoi(argv[2]); level > 0; level--)
        split_level(&m);
    write_off(&m, argv[3]);
    printf("vertices=%zu triangles=%zu seconds=%.2f\n", m.count, m.tri_count, now_s() - t0);
    free(m.pos);
    free(m.tri);
    return 0;
}
