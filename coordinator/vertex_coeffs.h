/* vertex_coeffs.h: the baked occlusion coefficients c_v (METHOD.md section 6) of a plan's
 * vertices, read from the cache at the lowest complete degree K >= 2L, so one bake serves
 * every lower degree. Each chunk is verified on the way. */
#ifndef PRT_VERTEX_COEFFS_H
#define PRT_VERTEX_COEFFS_H

#include "cache.h"
#include "farm.h"
#include "prt_error.h"

#include <stddef.h>
#include <stdint.h>

/* Takes n vertices from v0: row i at c + i * stride floats, stride = (K+1)^2 >= (2L+1)^2.
 * Returns PRT_OK to go on; any other code stops the walk and is returned. */
typedef prt_rc_t(farm_coeffs_fn)(void *ctx, uint64_t v0, size_t n, const float *c,
                                 size_t stride);

/* Calls fn for every chunk of the plan's coefficients in vertex order. Returns PRT_OK, fn's
 * code, or PRT_ERR_CACHE (none complete: "bake first"; a chunk missing, short or corrupt) /
 * PRT_ERR_NOMEM, err set. */
prt_rc_t farm_coeffs_walk(prt_cache_t *cache, const farm_plan_t *plan, int L, farm_coeffs_fn *fn,
                          void *ctx, prt_err_t *err);

/* As farm_coeffs_walk for the count chunks named in chunks (ascending, each < the plan's
 * chunk_count) only, each read by its index: for a reader that needs a few vertices of a
 * large mesh. Returns as farm_coeffs_walk. */
prt_rc_t farm_coeffs_walk_some(prt_cache_t *cache, const farm_plan_t *plan, int L,
                               const uint64_t *chunks, size_t count, farm_coeffs_fn *fn,
                               void *ctx, prt_err_t *err);

/* Every vertex's c_v cut to (2L+1)^2 floats, rows contiguous, into *out (malloc'd; free()
 * it). Returns as farm_coeffs_walk, *out NULL on failure. */
prt_rc_t farm_coeffs_read(prt_cache_t *cache, const farm_plan_t *plan, int L, float **out,
                          prt_err_t *err);

#endif
