/* bench-mesh: parses a mesh file with OpenMesh's readers and with prt_mesh_load (our own
 * reader for .off), checks both give the same mesh (same hash), and prints the rates; with a
 * CACHE, loads it through the cache as the commands do instead (coordinator/mesh_store.h).
 * Prints: bytes=… vertices=… openmesh_seconds=… openmesh_mb_per_s=… load_seconds=…
 *         load_mb_per_s=… same_hash=yes|no; with CACHE instead: vertices=… mesh_hash=…
 *         first_source=parsed|from_cache first_seconds=… again_seconds=… again_source=…
 * usage: bench-mesh MESH [REPEATS [CACHE]]   (the best of REPEATS loads, default 1; with CACHE,
 *        made when missing, one load and REPEATS more through it) */
#include "cache.h"
#include "clock.h"
#include "mesh_impl.h"
#include "mesh_store.h"
#include "sha256.h"

#include <sys/stat.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef prt_rc_t (*loader_fn)(const char *, const prt_mesh_load_opts_t *, prt_mesh_t **,
                              prt_err_t *);

/* The best time of repeats loads by fn; the last mesh into *out. Exits on a failure. */
static double best_load(loader_fn fn, const char *path, int repeats, prt_mesh_t **out)
{
    double best = 1e30;
    for (int r = 0; r < repeats; r++) {
        prt_err_t err = {0};
        prt_mesh_destroy(out);
        double t0 = prt_clock_s();
        if (fn(path, NULL, out, &err) != PRT_OK) {
            fprintf(stderr, "bench-mesh: %s\n", err.msg);
            exit(1);
        }
        double t = prt_clock_s() - t0;
        if (t < best) best = t;
    }
    return best;
}

static const char *source_name(mesh_source_t s)
{
    return s == MESH_FROM_CACHE ? "from_cache" : "parsed";
}

/* Loads path through the cache repeats times (the first may parse and store) and prints the
 * first load's source and time and the best of the others. */
static void cached_loads(const char *path, const char *cache_path, int repeats)
{
    prt_cache_t *c = NULL;
    prt_err_t err = {0};
    if (prt_cache_open(cache_path, PRT_CACHE_CREATE, &c, &err) != PRT_OK) {
        fprintf(stderr, "bench-mesh: %s\n", err.msg);
        exit(1);
    }
    prt_cache_close(&c);
    double best = 1e30;
    for (int r = 0; r <= repeats; r++) {
        prt_mesh_t *m = NULL;
        mesh_source_t src;
        double t0 = prt_clock_s();
        if (mesh_store_load(cache_path, path, 0, NULL, &m, &src, &err) != PRT_OK) {
            fprintf(stderr, "bench-mesh: %s\n", err.msg);
            exit(1);
        }
        double t = prt_clock_s() - t0;
        char hex[65];
        prt_sha256_hex(m->hash, hex);
        if (r == 0)
            printf("vertices=%zu\nmesh_hash=%s\nfirst_source=%s\nfirst_seconds=%.3f\n",
                   m->vertex_count, hex, source_name(src), t);
        else if (t < best)
            best = t;
        if (r == repeats)
            printf("again_seconds=%.3f\nagain_source=%s\n", best, source_name(src));
        prt_mesh_destroy(&m);
    }
}

int main(int argc, char **argv)
{
    if (argc < 2 || argc > 4) {
        fprintf(stderr, "usage: bench-mesh MESH [REPEATS [CACHE]]\n");
        return 2;
    }
    int repeats = argc >= 3 ? atoi(argv[2]) : 1;
    if (repeats < 1) repeats = 1;
    struct stat st;
    if (stat(argv[1], &st) != 0) {
        perror(argv[1]);
        return 1;
    }
    if (argc == 4) {
        cached_loads(argv[1], argv[3], repeats);
        return 0;
    }
    prt_mesh_t *a = NULL, *b = NULL;
    double t_om = best_load(prt_mesh_load_openmesh, argv[1], repeats, &a);
    double t_ours = best_load(prt_mesh_load, argv[1], repeats, &b);
    double mb = (double)st.st_size / 1e6;
    char hex[65];
    prt_sha256_hex(b->hash, hex);
    printf("bytes=%lld\nvertices=%zu\ntriangles=%zu\nmesh_hash=%s\n", (long long)st.st_size,
           b->vertex_count, b->triangle_count, hex);
    printf("openmesh_seconds=%.3f\nopenmesh_mb_per_s=%.1f\n", t_om, mb / t_om);
    printf("load_seconds=%.3f\nload_mb_per_s=%.1f\n", t_ours, mb / t_ours);
    printf("same_hash=%s\n", memcmp(a->hash, b->hash, 32) == 0 ? "yes" : "no");
    prt_mesh_destroy(&a);
    prt_mesh_destroy(&b);
    return 0;
}
