/* fuzz_mesh.c: libFuzzer target for the mesh loader. Each input is written to the private
 * folder once with every supported extension (.off, .ply, .obj, .stl) and loaded; whatever
 * the bytes, prt_mesh_load must return a sound mesh (check_mesh) or an error with a message
 * naming the file, without crashing, leaking or hanging. As .off, our own reader (which
 * prt_mesh_load uses) and OpenMesh's must agree: the same code and message, or the same mesh.
 * Built and run by tests/fuzz.cmake. */
#include "fuzz_util.h"
#include "mesh_impl.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

static const char *const names[4] = {"input.off", "input.ply", "input.obj", "input.stl"};

/* What a loaded mesh promises: triangles with indices in range, finite positions within
 * +-PRT_COORD_MAX and inside the bounds, unit normals. */
static void check_mesh(const prt_mesh_t *m)
{
    fuzz_check(m && m->triangle_count > 0, "a loaded mesh has triangles");
    for (size_t t = 0; t < 3 * m->triangle_count; t++)
        fuzz_check(m->triangles[t] < m->vertex_count, "a triangle index is in range");
    for (size_t v = 0; v < m->vertex_count; v++) {
        double len2 = 0;
        for (int k = 0; k < 3; k++) {
            float p = m->positions[3 * v + k], n = m->normals[3 * v + k];
            fuzz_check(isfinite(p) && fabsf(p) <= PRT_COORD_MAX && p >= m->bounds_min[k] &&
                       p <= m->bounds_max[k], "a position is finite and inside the bounds");
            fuzz_check(isfinite(n), "a normal is finite");
            len2 += (double)n * n;
        }
        fuzz_check(fabs(sqrt(len2) - 1.0) < 1e-3, "a normal has unit length");
    }
}

/* OpenMesh's path on the .off file: what prt_mesh_load gave (rc, m, err) and nothing else. */
static void check_same_as_openmesh(const char *path, prt_rc_t rc, const prt_mesh_t *m,
                                   const prt_err_t *err)
{
    prt_mesh_t *o = NULL;
    prt_err_t oerr = {0};
    prt_rc_t orc = prt_mesh_load_openmesh(path, NULL, &o, &oerr);
    fuzz_check(orc == rc && strcmp(oerr.msg, err->msg) == 0,
               "our OFF reader and OpenMesh's give the same code and message");
    fuzz_check(rc != PRT_OK || (o->vertex_count == m->vertex_count &&
                                memcmp(o->hash, m->hash, 32) == 0),
               "our OFF reader and OpenMesh's give the same mesh");
    prt_mesh_destroy(&o);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    for (int i = 0; i < 4; i++) {
        char path[512];
        strcpy(path, fuzz_write(names[i], data, size));
        prt_mesh_t *m = NULL;
        prt_err_t err = {0};
        prt_rc_t rc = prt_mesh_load(path, NULL, &m, &err);
        /* The contract: a mesh and no error, or an error, a message and no mesh. */
        if (rc == PRT_OK) {
            check_mesh(m);
        } else {
            fuzz_check(!m && fuzz_msg_names(err.msg, path), "a failure names the file");
        }
        if (i == 0) check_same_as_openmesh(path, rc, m, &err);
        prt_mesh_destroy(&m);
        fuzz_remove(names[i]);
    }
    return 0;
}
