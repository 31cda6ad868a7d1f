/* fuzz_mesh.c: libFuzzer target for the mesh loader. Each input is written to a private
 * temporary folder once with every supported extension (.off, .ply, .obj, .stl) and loaded;
 * whatever the bytes, prt_mesh_load must return (a mesh or an error with a message naming
 * the file) without crashing, leaking or hanging. Built and run by tests/fuzz.cmake. */
#include "mesh.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char dir[64];      /* the private temporary folder, "" until created */
static char paths[4][96]; /* one input file a format */
static const char *const exts[4] = {"off", "ply", "obj", "stl"};

static void cleanup(void)
{
    for (int i = 0; i < 4; i++) unlink(paths[i]);
    if (dir[0]) rmdir(dir);
}

static void init(void)
{
    snprintf(dir, sizeof dir, "/tmp/prt-fuzz-XXXXXX");
    if (!mkdtemp(dir)) {
        perror("fuzz_mesh: mkdtemp");
        abort();
    }
    for (int i = 0; i < 4; i++) snprintf(paths[i], sizeof paths[i], "%s/input.%s", dir, exts[i]);
    atexit(cleanup);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!dir[0]) init();
    for (int i = 0; i < 4; i++) {
        FILE *f = fopen(paths[i], "wb");
        if (!f) abort();
        if (size && fwrite(data, 1, size, f) != size) abort();
        fclose(f);
        prt_mesh_t *m = NULL;
        prt_err_t err = {0};
        prt_rc_t rc = prt_mesh_load(paths[i], NULL, &m, &err);
        /* The contract: a mesh and no error, or an error, a message and no mesh. */
        if (rc == PRT_OK) {
            if (!m || m->triangle_count == 0) abort();
            for (size_t t = 0; t < 3 * m->triangle_count; t++)
                if (m->triangles[t] >= m->vertex_count) abort();
        } else if (m || err.msg[0] == '\0' || strncmp(err.msg, paths[i], strlen(paths[i])) != 0) {
            abort();
        }
        prt_mesh_destroy(&m);
    }
    return 0;
}
