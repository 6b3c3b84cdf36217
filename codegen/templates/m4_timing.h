/* m4_timing.h -- SysTick timing on the Cortex-M4F (qemu mps2-an386, -icount shift=0).
 *
 * Header-only, for the golden harness (test_main.c) and any timing driver:
 *   sbw_timer_start()      start SysTick as a free-running 24-bit down-counter on the core clock;
 *   sbw_ticks()            the counter now;
 *   sbw_elapsed(t0, t1)    ticks from t0 to t1 (one wrap at most);
 *   sbw_calibrate()        ticks taken by a loop of 2 * SBW_CALIB_LOOPS instructions, so that
 *                          ticks * instructions / calib_ticks converts any timed span.
 */
#ifndef SBW_M4_TIMING_H
#define SBW_M4_TIMING_H

#define SBW_SYST_CSR (*(volatile unsigned long *)0xE000E010u)
#define SBW_SYST_RVR (*(volatile unsigned long *)0xE000E014u)
#define SBW_SYST_CVR (*(volatile unsigned long *)0xE000E018u)
#define SBW_CALIB_LOOPS 100000ul /* subs + bne: 2 instructions per loop */

static void sbw_timer_start(void)
{
    SBW_SYST_RVR = 0xFFFFFFul;
    SBW_SYST_CVR = 0ul;
    SBW_SYST_CSR = 5ul; /* enable, core clock, no interrupt */
}

static unsigned long sbw_ticks(void) { return SBW_SYST_CVR; }

static unsigned long sbw_elapsed(unsigned long t0, unsigned long t1)
{
    return (t0 - t1) & 0xFFFFFFul; /* down-counter */
}

static unsigned long sbw_calibrate(void)
{
    unsigned long n = SBW_CALIB_LOOPS, t0, t1;
    t0 = sbw_ticks();
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
    t1 = sbw_ticks();
    return sbw_elapsed(t0, t1);
}

#endif
