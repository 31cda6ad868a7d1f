/* pool.c: local prt-worker processes on a private ipc:// endpoint. */
#include "pool.h"
#include "clock.h"

#include <errno.h>
#include <limits.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

#define POOL_MAX 1024 /* most workers of a pool */

struct pool {
    char dir[PATH_MAX];      /* the private folder */
    char endpoint[PATH_MAX + 16]; /* ipc://dir/farm */
    char worker[PATH_MAX];   /* path of prt-worker */
    pid_t pids[POOL_MAX];    /* running workers (0: free slot) */
    int count;               /* workers wanted */
    int threads;             /* threads of each */
    int restarts;            /* replacements started so far */
    bool exhausted;          /* a worker died with no restart left */
    bool stopping;           /* pool_stop was called: no more restarts */
};

pool_t *pool_new(prt_err_t *err)
{
    pool_t *self = calloc(1, sizeof *self);
    if (!self) {
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        return NULL;
    }
    char exe[PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
    if (n <= 0) {
        prt_err_set(err, PRT_ERR_IO, "/proc/self/exe: %s", strerror(errno));
        goto fail;
    }
    exe[n] = '\0';
    char *slash = strrchr(exe, '/');
    if (slash) *slash = '\0';
    if (snprintf(self->worker, sizeof self->worker, "%s/prt-worker", slash ? exe : ".") >=
        (int)sizeof self->worker) {
        prt_err_set(err, PRT_ERR_IO, "%s: path too long", exe);
        goto fail;
    }
    if (access(self->worker, X_OK) != 0) {
        prt_err_set(err, PRT_ERR_IO, "%s: %s (the local pool needs prt-worker beside prt-coordinator)",
                    self->worker, strerror(errno));
        goto fail;
    }
    const char *tmp = getenv("TMPDIR");
    if (!tmp || !*tmp) tmp = "/tmp";
    if (snprintf(self->dir, sizeof self->dir, "%s/prtfarm-XXXXXX", tmp) >= (int)sizeof self->dir) {
        prt_err_set(err, PRT_ERR_IO, "TMPDIR is too long");
        goto fail;
    }
    if (!mkdtemp(self->dir)) {
        prt_err_set(err, PRT_ERR_IO, "%s: cannot create a private folder: %s", self->dir,
                    strerror(errno));
        self->dir[0] = '\0';
        goto fail;
    }
    if (chmod(self->dir, 0700) != 0) {
        prt_err_set(err, PRT_ERR_IO, "%s: chmod: %s", self->dir, strerror(errno));
        goto fail;
    }
    snprintf(self->endpoint, sizeof self->endpoint, "ipc://%s/farm", self->dir);
    return self;
fail:
    pool_destroy(&self);
    return NULL;
}

const char *pool_endpoint(const pool_t *self) { return self->endpoint; }

static prt_rc_t spawn_one(pool_t *self, int slot, prt_err_t *err)
{
    char threads[16], parent[24];
    snprintf(threads, sizeof threads, "%d", self->threads);
    snprintf(parent, sizeof parent, "%ld", (long)getpid());
    char *argv[] = {self->worker, "--connect", self->endpoint, "--threads", threads,
                    "--parent-pid", parent, NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, self->worker, NULL, NULL, argv, environ);
    if (rc != 0)
        return prt_err_set(err, PRT_ERR_IO, "%s: cannot start: %s", self->worker, strerror(rc));
    self->pids[slot] = pid;
    return PRT_OK;
}

prt_rc_t pool_start(pool_t *self, int count, int threads, prt_err_t *err)
{
    if (count > POOL_MAX)
        return prt_err_set(err, PRT_ERR_ARG, "--workers: at most %d local workers", POOL_MAX);
    self->count = count;
    self->threads = threads;
    for (int i = 0; i < count; i++) {
        prt_rc_t rc = spawn_one(self, i, err);
        if (rc) return rc;
    }
    return PRT_OK;
}

static void describe(int status, char *buf, size_t len)
{
    if (WIFSIGNALED(status)) snprintf(buf, len, "killed by signal %d", WTERMSIG(status));
    else snprintf(buf, len, "exited with status %d", WEXITSTATUS(status));
}

int pool_check(pool_t *self, pool_exit_fn *fn, void *ctx)
{
    int running = 0;
    for (int i = 0; i < self->count; i++) {
        if (!self->pids[i]) continue;
        int status;
        pid_t r = waitpid(self->pids[i], &status, WNOHANG);
        if (r == 0) {
            running++;
            continue;
        }
        pid_t pid = self->pids[i];
        self->pids[i] = 0;
        if (r == pid && fn) {
            char how[64];
            describe(status, how, sizeof how);
            fn(ctx, pid, how);
        }
        if (self->stopping) continue;
        if (self->restarts >= self->count * 4 + 4) {
            self->exhausted = true;
            continue;
        }
        self->restarts++;
        if (spawn_one(self, i, NULL) == PRT_OK) running++;
    }
    return running;
}

bool pool_has_pid(const pool_t *self, pid_t pid)
{
    for (int i = 0; i < self->count; i++)
        if (pid > 0 && self->pids[i] == pid) return true;
    return false;
}

bool pool_exhausted(const pool_t *self) { return self->exhausted; }

/* Reaps what exited; returns how many are still running. */
static int reap(pool_t *self)
{
    int running = 0;
    for (int i = 0; i < self->count; i++) {
        if (!self->pids[i]) continue;
        int status;
        pid_t r = waitpid(self->pids[i], &status, WNOHANG);
        if (r == 0) running++;
        else self->pids[i] = 0;
    }
    return running;
}

static void signal_all(pool_t *self, int sig)
{
    for (int i = 0; i < self->count; i++)
        if (self->pids[i]) kill(self->pids[i], sig);
}

void pool_stop(pool_t *self, int wait_ms)
{
    self->stopping = true;
    int64_t end = prt_clock_ms() + wait_ms;
    while (reap(self) > 0 && prt_clock_ms() < end) {
        struct timespec ts = {0, 10 * 1000 * 1000};
        nanosleep(&ts, NULL);
    }
    if (reap(self) == 0) return;
    signal_all(self, SIGTERM);
    end = prt_clock_ms() + 2000;
    while (reap(self) > 0 && prt_clock_ms() < end) {
        struct timespec ts = {0, 10 * 1000 * 1000};
        nanosleep(&ts, NULL);
    }
    if (reap(self) == 0) return;
    signal_all(self, SIGKILL);
    for (int i = 0; i < self->count; i++) {
        if (self->pids[i]) waitpid(self->pids[i], NULL, 0);
        self->pids[i] = 0;
    }
}

void pool_destroy(pool_t **self_p)
{
    if (!self_p || !*self_p) return;
    pool_t *self = *self_p;
    pool_stop(self, 0);
    if (self->dir[0]) {
        char sock[PATH_MAX + 8];
        snprintf(sock, sizeof sock, "%s/farm", self->dir);
        unlink(sock);
        rmdir(self->dir);
    }
    free(self);
    *self_p = NULL;
}
