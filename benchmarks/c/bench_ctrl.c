/* bench_ctrl.c -- the whole generated controller step, each step timed on its own.
 *
 * Built by benchmarks/qp_peers.py in a `sbw-design codegen` directory (c-float / c-double;
 * -DBENCH_GOLDEN_RAW: a fixed-point directory, benchmarks/c_cases.py): replays the golden
 * inputs (sbw_golden.c) through sbw_ctrl_step.  Host: callgrind counts
 * each sbw_ctrl_step (--toggle-collect, --dump-after).  Cortex-M4 (-DBENCH_M4): SysTick
 * around each step and a calibration loop of known length (qemu -icount shift=0).
 * Prints "calib ticks instructions" (M4), then per step: qp_status qp_iters u ticks (u raw
 * in a fixed-point directory).
 */
#include "bench_common.h"
#include "sbw_ctrl.h"
#include "sbw_golden.h"

static unsigned long bticks[SBW_GOLDEN_N];
static sbw_ctrl_state bs;
static double bu_out[SBW_GOLDEN_N];
static int bst_out[SBW_GOLDEN_N];
static int bit_out[SBW_GOLDEN_N];

int main(void)
{
    int k, i;
    sbw_real y[SBW_NY], r[SBW_NR > 0 ? SBW_NR : 1], u[SBW_NU];
    bench_start();
    sbw_ctrl_init(&bs);
    for (k = 0; k < SBW_GOLDEN_N; ++k) {
#ifdef BENCH_GOLDEN_RAW /* a fixed-point directory: golden inputs are raw integers */
        for (i = 0; i < SBW_NY; ++i) { y[i] = sbw_golden_y[k * SBW_NY + i]; }
        for (i = 0; i < SBW_NR; ++i) { r[i] = sbw_golden_r[k * SBW_NR + i]; }
#else
        for (i = 0; i < SBW_NY; ++i) { y[i] = sbw_from_double(sbw_golden_y[k * SBW_NY + i]); }
        for (i = 0; i < SBW_NR; ++i) { r[i] = sbw_from_double(sbw_golden_r[k * SBW_NR + i]); }
#endif
        BENCH_TIME(bticks[k], (void)sbw_ctrl_step(&bs, y, r, u));
        bu_out[k] = (double)u[0];
#ifdef BENCH_GOLDEN_RAW
        bst_out[k] = (int)bs.qp_status;
        bit_out[k] = 0;
#elif defined(SBW_QP_CALLS)
        bst_out[k] = bs.qp_status;
        bit_out[k] = bs.qp_iters;
#else
        bst_out[k] = 0;
        bit_out[k] = 0;
#endif
    }
    bench_print(SBW_GOLDEN_N, bst_out, bit_out, bu_out, bticks);
    return 0;
}
