/* bench_common.h -- what bench_ctrl.c and bench_qp.c share: timing of one call and the output.
 *
 * -DBENCH_M4 (Cortex-M4F under qemu -icount shift=0): SysTick around each call through the
 * generated directory's m4_timing.h (benchmarks/qp_build.py puts it on the include path), and
 * bench_start() prints "calib ticks instructions" first; on the host the ticks are 0 (callgrind
 * counts instead).  bench_print() writes one line per call: status iterations u ticks.
 */
#ifndef BENCH_COMMON_H
#define BENCH_COMMON_H

#include <stdio.h>

#ifdef BENCH_M4
#include "m4_timing.h"
#define BENCH_TIME(slot, call) \
    do { unsigned long t0_ = sbw_ticks(); call; (slot) = sbw_elapsed(t0_, sbw_ticks()); } while (0)
#define BENCH_U_FMT "%d %d %.9g %lu\n"
#else
#define BENCH_TIME(slot, call) do { call; (slot) = 0ul; } while (0)
#define BENCH_U_FMT "%d %d %.17g %lu\n"
#endif

static void bench_start(void)
{
#ifdef BENCH_M4
    sbw_timer_start();
    printf("calib %lu %lu\n", sbw_calibrate(), 2ul * SBW_CALIB_LOOPS);
#endif
}

static void bench_print(int n, const int *st, const int *it, const double *u,
                        const unsigned long *ticks)
{
    int i;
    for (i = 0; i < n; ++i) { printf(BENCH_U_FMT, st[i], it[i], u[i], ticks[i]); }
}

#endif
