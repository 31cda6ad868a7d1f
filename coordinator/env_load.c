/* env_load.c: the commands' loading of an environment map. */
#include "env_load.h"

#include <stdio.h>

prt_rc_t env_load(const char *path, prt_env_mapping_t mapping, prt_envmap_t **out,
                  prt_err_t *err)
{
    prt_rc_t rc = prt_envmap_load(path, mapping, out, err);
    if (rc == PRT_OK && prt_envmap_black(*out)) env_warn_black(path, prt_envmap_clamped_count(*out));
    return rc;
}

void env_warn_black(const char *path, size_t clamped)
{
    fprintf(stderr, "warning: %s: every value is 0 (%zu negative ones set to 0): the light is "
                    "black\n", path, clamped);
}
