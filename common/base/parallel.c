/* parallel.c: contiguous ranges on threads, with the calling thread as slot 0. */
#include "parallel.h"

#include <pthread.h>
#include <stdbool.h>

/* One slot's share. */
typedef struct share {
    prt_range_fn *fn; /* the work */
    void *ctx;        /* its shared data */
    size_t begin;     /* first item */
    size_t end;       /* one past the last */
    int slot;         /* the slot */
} share_t;

static void *share_run(void *arg)
{
    share_t *s = arg;
    s->fn(s->ctx, s->begin, s->end, s->slot);
    return NULL;
}

int prt_parallel_slots(int threads, size_t items)
{
    size_t t = threads < 1 ? 1 : (size_t)threads;
    if (t > PRT_PARALLEL_MAX_THREADS) t = PRT_PARALLEL_MAX_THREADS;
    if (t > items) t = items ? items : 1;
    return (int)t;
}

int prt_parallel_for(int threads, size_t items, prt_range_fn *fn, void *ctx)
{
    int T = prt_parallel_slots(threads, items);
    share_t shares[PRT_PARALLEL_MAX_THREADS];
    pthread_t ids[PRT_PARALLEL_MAX_THREADS];
    bool started[PRT_PARALLEL_MAX_THREADS];
    for (int t = 0; t < T; t++) {
        shares[t] = (share_t){fn, ctx, items * (size_t)t / (size_t)T,
                              items * (size_t)(t + 1) / (size_t)T, t};
        started[t] = t > 0 && pthread_create(&ids[t], NULL, share_run, &shares[t]) == 0;
    }
    for (int t = 0; t < T; t++)
        if (!started[t]) share_run(&shares[t]);
    for (int t = 1; t < T; t++)
        if (started[t]) pthread_join(ids[t], NULL);
    return T;
}
