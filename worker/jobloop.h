/* jobloop.h: a worker's compute side: the scenes it keeps (mesh, ray caster, coefficient
 * table; by scene hash), the environment map it keeps (by ENVMAP hash) and the compute
 * threads that run jobs and push each answer (RESULT or ERROR) to an inproc endpoint behind a
 * frame of the job's generation; the socket thread (main.c) forwards only the current
 * generation's. docs/architecture.md has the answer's frames and why. */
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

/* From now on every job is answered with simulate.h's result (no ray cast: a testing aid
 * for measuring the coordinator). This function can't fail. */
void jobloop_simulate(jobloop_t *self);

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

/* Queues job (decoded; a COEFFS job's bits are copied) for generation: OCCLUSION, COEFFS,
 * TRACE_TILE or REFERENCE_TILE (docs/architecture.md has what each runs). A job on a scene or
 * a map this worker does not keep ("unknown environment map"), whose range does not fit the
 * scene, of more than JOBLOOP_MAX_TILE_PIXELS pixels, or that fails (a scene that does not
 * build, a camera or trace the kernel refuses, memory) is answered with an ERROR naming the
 * job. Returns PRT_OK or PRT_ERR_NOMEM. */
prt_rc_t jobloop_job(jobloop_t *self, const prt_msg_job_t *job, uint64_t generation);

/* Drops the queued jobs (not the ones in hand). This function can't fail. */
void jobloop_drop(jobloop_t *self);

#endif
