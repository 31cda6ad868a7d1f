/* env_load.h: an environment map as the commands load it: prt_envmap_load, then the warning
 * of a black map on stderr (the library only flags it, prt_envmap_black). */
#ifndef PRT_ENV_LOAD_H
#define PRT_ENV_LOAD_H

#include "envmap.h"
#include "prt_error.h"

/* Loads the map in path as prt_envmap_load does (same codes, *out NULL on failure); a map
 * that is all 0 once its negatives are set to 0 is kept, with one warning line on stderr
 * naming the file. */
prt_rc_t env_load(const char *path, prt_env_mapping_t mapping, prt_envmap_t **out,
                  prt_err_t *err);

/* The warning line of a black map read from path, clamped values set to 0 (for the commands
 * that read the map's pixels themselves). This function can't fail. */
void env_warn_black(const char *path, size_t clamped);

#endif
