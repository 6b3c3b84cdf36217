/* bench_m4.h -- SysTick timing on the Cortex-M4 under qemu -icount shift=0, shared by
 * bench_ctrl.c and bench_qp.c (included only in -DBENCH_M4 builds; benchmarks/qp_build.py
 * puts this directory on the M4 include path).
 *
 * bench_calibrate() starts SysTick and prints "calib ticks instructions" for a loop of
 * 2 x 100 000 instructions, so that ticks x instructions / calib_ticks converts any timed
 * span; el(t0, t1) is the down-counter's elapsed ticks (24 bits).
 */
#ifndef BENCH_M4_H
#define BENCH_M4_H

#include <stdio.h>

#define CSR (*(volatile unsigned long *)0xE000E010u)
#define RVR (*(volatile unsigned long *)0xE000E014u)
#define CVR (*(volatile unsigned long *)0xE000E018u)

static unsigned long el(unsigned long t0, unsigned long t1) { return (t0 - t1) & 0xFFFFFFul; }

static void bench_calibrate(void)
{
    unsigned long t0, t1, n = 100000ul;
    RVR = 0xFFFFFFul;
    CVR = 0ul;
    CSR = 5ul;
    t0 = CVR;
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
    t1 = CVR;
    printf("calib %lu %lu\n", el(t0, t1), 200000ul);
}

#endif
