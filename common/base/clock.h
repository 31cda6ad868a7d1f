/* clock.h: the one monotonic clock of the programs (progress, leases, heartbeats, stage
 * timings). Never used for anything that is stored or digested. */
#ifndef PRT_CLOCK_H
#define PRT_CLOCK_H

#include <stdint.h>

/* Milliseconds and seconds of CLOCK_MONOTONIC since an arbitrary start. These functions
 * can't fail. */
int64_t prt_clock_ms(void);
double prt_clock_s(void);

#endif
