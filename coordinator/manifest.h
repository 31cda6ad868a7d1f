/* manifest.h: the assets of a batch of bakes (bake --manifest FILE): one a line, mesh=PATH
 * and the settings that differ from the command line's as key=value words, `#` comments;
 * every line checked and its mesh planned before any work, then the assets ordered largest
 * first (docs/operations.md, "Batches"). */
#ifndef PRT_MANIFEST_H
#define PRT_MANIFEST_H

#include "farm.h"
#include "runtime.h"

#include <stddef.h>

/* One asset of the batch. */
typedef struct manifest_asset {
    bake_opts_t o;    /* its options: the command line's, the line's keys over them */
    farm_plan_t plan; /* its plan (the mesh loaded) */
    unsigned line;    /* its line in the manifest */
    size_t index;     /* its place among the manifest's assets, from 0 */
} manifest_asset_t;

/* The batch. */
typedef struct manifest {
    manifest_asset_t *assets; /* in the order of the bake: most vertices first, ties in the
                                 manifest's order */
    size_t count;             /* how many */
    char *text;               /* the file's text (the options' strings point into it) */
    char **paths;             /* the mesh paths, resolved against the manifest's folder */
} manifest_t;

/* Reads the manifest at path, each line's keys over defaults, plans every asset (its mesh
 * loaded) and orders them. Returns PRT_OK, or the first bad line's code with err set to one
 * line naming the file and the line ("m.txt:3: unknown key 'oder'"); *m then holds nothing. */
prt_rc_t manifest_load(const char *path, const bake_opts_t *defaults, manifest_t *m,
                       prt_err_t *err);

/* Frees the plans and the text and zeroes *m. Safe twice. This function can't fail. */
void manifest_clear(manifest_t *m);

#endif
