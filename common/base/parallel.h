/* parallel.h: the one fan-out of the kernels' threads. Items [0, n) are cut into contiguous
 * ranges, one a slot; slot 0 runs on the calling thread, and a slot whose thread cannot be
 * started runs there too, afterwards. The cut depends on the slot count only, and kernels
 * compute each output in one fixed order inside a range, so results do not depend on it. */
#ifndef PRT_PARALLEL_H
#define PRT_PARALLEL_H

#include <stddef.h>

/* The most slots a fan-out uses. */
#define PRT_PARALLEL_MAX_THREADS 256

/* The work of one slot: items [begin, end); slot < the slot count, for per-slot scratch. */
typedef void (prt_range_fn)(void *ctx, size_t begin, size_t end, int slot);

/* The slot count for threads and items: threads clamped to 1 .. PRT_PARALLEL_MAX_THREADS and
 * to items (at least 1). This function can't fail. */
int prt_parallel_slots(int threads, size_t items);

/* Runs fn over [0, items) on prt_parallel_slots(threads, items) slots T, slot t on items
 * [items t / T, items (t + 1) / T), and returns when all are done. Returns T. Can't fail. */
int prt_parallel_for(int threads, size_t items, prt_range_fn *fn, void *ctx);

#endif
