/* jobloop.h: a worker's compute side: the scenes it keeps (mesh, acceleration structure,
 * table of the occlusion's coefficients, keyed by scene hash), the environment map it keeps
 * (keyed by its ENVMAP hash) and T compute threads that run occlusion, coeffs, trace and
 * reference jobs and send
 * each answer, encoded (RESULT or ERROR), as one multipart message on a ZeroMQ
 * PUSH socket of their own to an inproc endpoint: first a frame holding the job's
 * generation (8 bytes, little-endian), then the message's frames. The socket thread (main.c)
 * forwards answers of the current generation to the coordinator and drops the others, so
 * answers to a coordinator that went away never reach the next one. */
#ifndef PRT_JOBLOOP_H
#define PRT_JOBLOOP_H

#include "proto.h"
#include "prt_error.h"

#include <stdint.h>

typedef struct jobloop jobloop_t;

/* Starts threads compute threads (1..PRT_PROTO_MAX_THREADS) answering on inproc endpoint
 * results (bound by the caller before this call, e.g. "inproc://prt-worker-results").
 * job_delay_ms > 0 makes every job sleep that long first (a testing aid: it makes bakes last
 * long enough to be interrupted). Returns the loop, or NULL with err set. */
jobloop_t *jobloop_new(int threads, const char *results, int job_delay_ms, prt_err_t *err);

/* Stops the threads (each finishes the job in hand; queued jobs are dropped), frees the
 * scenes and sets *self_p to NULL. Safe on NULL and twice. This function can't fail. */
void jobloop_destroy(jobloop_t **self_p);

/* Takes a decoded SCENE: if a scene of that hash is kept already, nothing changes;
 * otherwise it becomes the current scene (its arrays are taken from *scene, which is left
 * without them) and its structures are built by the first job that needs them. The previous
 * scene is freed once no job uses it. Returns PRT_OK or PRT_ERR_NOMEM. */
prt_rc_t jobloop_scene(jobloop_t *self, prt_msg_scene_t *scene);

/* Takes a decoded ENVMAP: if the map kept has that hash, nothing changes; otherwise it
 * replaces it (prt_envmap_from_image takes envmap->pixels, which is left NULL, and
 * prt_envmap_set_rotation turns it by envmap->ypr_deg); its sampler (envsample.h) is built by
 * the first reference job on it. The previous map is freed once no job uses it. Returns
 * PRT_OK, or PRT_ERR_NOMEM with err set (the pixels freed, the kept map unchanged). */
prt_rc_t jobloop_envmap(jobloop_t *self, prt_msg_envmap_t *envmap, prt_err_t *err);

/* Most pixels of a trace or reference tile this worker runs (4096 x 4096); a larger one is
 * answered with an ERROR (PRT_ERR_UNSUPPORTED). */
#define JOBLOOP_MAX_TILE_PIXELS (1 << 24)

/* Queues job (already decoded; a COEFFS job's bits are copied) for generation. Kinds run:
 * OCCLUSION (RESULT: the range's occlusion bits and their coefficients to degree 2L, coeffs.h),
 * COEFFS (RESULT: the coefficients of the bits the job carries; no ray is cast), TRACE_TILE (RESULT: the tile's
 * prt_trace_pixel_t array, see proto.h; one thread a tile, so the bytes do not depend on the
 * thread count) and REFERENCE_TILE (prt_trace_tile for the tile, then prt_reference_tile with
 * the job's spp, shininess and seed, the scene's eps, the camera's width and all the worker's
 * threads: reference jobs take turns, one at a time; RESULT: the kernel's w * h * 6 floats,
 * whose bytes do not depend on the thread count either). The ray caster is built by the first
 * job of any of these kinds, the coefficients' table by the first vertex job, a map's sampler
 * by its first reference job. A job on a scene this worker does not keep, a reference job on
 * a map it does not keep (the message says "unknown environment map"), a job of another kind
 * (none other passes the decoder), whose range does not fit the scene, of more than
 * JOBLOOP_MAX_TILE_PIXELS pixels, or that fails (a scene that does not build, a camera or a trace the kernel refuses,
 * memory) is answered with an ERROR naming the job. Returns PRT_OK or PRT_ERR_NOMEM. */
prt_rc_t jobloop_job(jobloop_t *self, const prt_msg_job_t *job, uint64_t generation);

/* Drops the queued jobs (not the ones in hand). This function can't fail. */
void jobloop_drop(jobloop_t *self);

#endif
