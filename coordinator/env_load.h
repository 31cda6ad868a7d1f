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

#endif
