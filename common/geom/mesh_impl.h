/* mesh_impl.h: what the mesh loaders share inside geom (and its tests): the number syntax of
 * the text formats, and the two OFF paths: our own streaming reader (mesh_off.c), which
 * prt_mesh_load uses, and OpenMesh's, kept as the reference it is checked against. */
#ifndef PRT_MESH_IMPL_H
#define PRT_MESH_IMPL_H

#include "mesh.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Whether the n bytes at t are a whole decimal unsigned integer of at most 19 digits; its
 * value into *out. This function can't fail. */
bool prt_mesh_parse_count(const char *t, size_t n, unsigned long long *out);

/* The n bytes at t as a real number: 0 for a finite float written in decimal
 * ([+-]digits[.digits][e[+-]digits]), 1 for a number that is not finite as a float (nan, inf,
 * beyond FLT_MAX), -1 for no number, -2 for a finite number not in decimal (hex). The value
 * (as a double) into *out when it is a number. This function can't fail. */
int prt_mesh_parse_real(const char *t, size_t n, double *out);

/* Loads an ASCII OFF file as prt_mesh_load does, reading it block by block without OpenMesh:
 * the same meshes, codes and messages. */
prt_rc_t prt_mesh_load_off(const char *path, const prt_mesh_load_opts_t *opts, prt_mesh_t **out,
                           prt_err_t *err);

/* prt_mesh_load through OpenMesh's readers for every format, .off included: the reference of
 * the tests and of bench/bench_mesh_load.sh. */
prt_rc_t prt_mesh_load_openmesh(const char *path, const prt_mesh_load_opts_t *opts,
                                prt_mesh_t **out, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
