/* pool.h: the local worker pool of a coordinator: a private ipc:// endpoint in a mode-0700
 * temporary folder, and N prt-worker processes (the one next to this program's executable)
 * connected to it, each told to exit when this process dies. A worker that exits is started
 * again, up to a limit; at the end the pool stops them all. */
#ifndef PRT_POOL_H
#define PRT_POOL_H

#include "prt_error.h"

#include <stdbool.h>
#include <sys/types.h>

typedef struct pool pool_t;

/* Called by pool_check for each worker that exited: its pid and a one-line description
 * ("killed by signal 9", "exited with status 1"). */
typedef void (pool_exit_fn)(void *ctx, pid_t pid, const char *how);

/* Creates the private folder (mkdtemp under $TMPDIR or /tmp, mode 0700) and the endpoint
 * "ipc://FOLDER/farm" in it, and finds prt-worker beside /proc/self/exe. No process is
 * started yet. Returns the pool, or NULL with err set (PRT_ERR_IO: the folder or the worker
 * program; PRT_ERR_NOMEM). */
pool_t *pool_new(prt_err_t *err);

/* The endpoint to bind before pool_start. This function can't fail. */
const char *pool_endpoint(const pool_t *self);

/* Starts count workers of threads threads each, with --parent-pid of this process. Returns
 * PRT_OK, or PRT_ERR_IO with err set when a process cannot be started. */
prt_rc_t pool_start(pool_t *self, int count, int threads, prt_err_t *err);

/* Reaps workers that exited (without blocking), reports each through fn (may be NULL) and
 * starts a replacement while fewer than count * 4 + 4 restarts have been made. Returns
 * the number of workers running. This function can't fail. */
int pool_check(pool_t *self, pool_exit_fn *fn, void *ctx);

/* True when pid is one of the pool's running workers. This function can't fail. */
bool pool_has_pid(const pool_t *self, pid_t pid);

/* True once a worker died and the restart budget was spent. This function can't fail. */
bool pool_exhausted(const pool_t *self);

/* Waits up to wait_ms for the workers to exit by themselves (after a STOP), then sends
 * SIGTERM, then SIGKILL, and reaps them all. No restart after this. Can't fail. */
void pool_stop(pool_t *self, int wait_ms);

/* Stops any worker left (pool_stop with no wait), removes the endpoint and the folder, frees
 * the pool and sets *self_p to NULL. Safe on NULL and twice. This function can't fail. */
void pool_destroy(pool_t **self_p);

#endif
