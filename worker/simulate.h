/* simulate.h: the answers of `prt-worker --simulate`, a testing aid for measuring the
 * coordinator: each job is answered at once, without casting a ray, with a result of the
 * right shape that every check of the coordinator accepts (zeros; trace pixels all misses).
 * They are not the scene's results: a bake with it needs a throw-away cache. */
#ifndef PRT_SIMULATE_H
#define PRT_SIMULATE_H

#include "proto.h"
#include "prt_error.h"

#include <stdint.h>

/* Encodes into buf the simulated RESULT of job j on scene (its hash scene_hash): OCCLUSION
 * zero bits and zero coefficients to degree 2L, COEFFS zero coefficients, TRACE_TILE a miss
 * a pixel, REFERENCE_TILE black pixels; rays 0. Returns PRT_OK, or fills *e (a range outside
 * the scene, a tile above JOBLOOP_MAX_TILE_PIXELS, another kind, memory) and returns its code. */
prt_rc_t simulate_result(const prt_msg_scene_t *scene, const uint8_t *scene_hash,
                         const prt_msg_job_t *j, prt_buf_t *buf, prt_err_t *e);

#endif
