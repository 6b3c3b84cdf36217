/* bench_qp.c -- one QP solve per parameter vector, each call timed on its own.
 *
 * Built by benchmarks/qp_peers.py against one solver:
 *   -DBENCH_OURS      the generated solver (prefix b_), BENCH_MODE 0 cold / 1 warm / 2 explicit
 *   -DBENCH_STDIN     (host, ours) the parameter sequence is read from stdin instead
 *   -DBENCH_DAQP      DAQP's C (csrc/ of its source distribution, fetched at benchmark time):
 *                     setup once, then per call f = F p, bounds = b0 + S p, daqp_update_ldp,
 *                     daqp_solve, u = u_z x + u_p p (BENCH_MODE 0: working set cleared first)
 * bench_data.h (generated) holds the parameter sequence and, for DAQP, the QP data.
 * Host: callgrind counts the instructions of each bench_call (--toggle-collect, --dump-after).
 * Cortex-M4 (-DBENCH_M4): SysTick around each call, a calibration loop of known length
 * converts ticks to instructions under qemu -icount shift=0.
 * Prints "calib ticks instructions" (M4), then one line per call: status iterations u ticks.
 */
#include <stdio.h>
#include <stdlib.h>
#include "bench_common.h"
#include "bench_data.h"

#ifdef BENCH_DAQP
#include "api.h"
typedef c_float breal;
static DAQPWorkspace bw;
static DAQPProblem bq;
static c_float bf[BNZ], bbu[BNR], bbl[BNR], bx[BNZ];
#else
#include "b_qp.h"
typedef b_real breal;
#endif

#if defined(BENCH_DAQP) && defined(BENCH_M4)
/* heap bytes DAQP allocates (linked with -Wl,--wrap=malloc,--wrap=calloc) */
static unsigned long bheap;
void *__real_malloc(size_t n);
void *__real_calloc(size_t n, size_t m);
void *__wrap_malloc(size_t n) { bheap += n; return __real_malloc(n); }
void *__wrap_calloc(size_t n, size_t m) { bheap += n * m; return __real_calloc(n, m); }
#endif

#ifdef BENCH_STDIN
static breal bench_P[BN][BNP]; /* read from stdin: BN rows of BNP numbers */
#endif

static double bu_out[BN];
static int bst_out[BN];
static int bit_out[BN];

static unsigned long bticks[BN];
#ifdef BENCH_M4
void sbw_semihost_exit(int code); /* startup_m4.c */
#endif

#ifdef BENCH_DAQP
static void bench_setup(void)
{
    int i;
    bq.n = BNZ;
    bq.m = BNR;
    bq.ms = 0;
    bq.H = (c_float *)BH;
    bq.f = bf;
    bq.A = (c_float *)BA;
    bq.bupper = bbu;
    bq.blower = bbl;
    bq.sense = NULL;
    for (i = 0; i < BNR; ++i) { bbu[i] = BBU0[i]; bbl[i] = BBL0[i]; }
    for (i = 0; i < BNZ; ++i) { bf[i] = 0; }
    bw.settings = NULL;
    if (setup_daqp(&bq, &bw, NULL) < 0) {
        printf("daqp setup failed\n");
#ifdef BENCH_M4
        sbw_semihost_exit(3);
#else
        exit(3);
#endif
    }
}
#endif

__attribute__((noinline)) void bench_call(int i)
{
    const breal *p = bench_P[i];
#ifdef BENCH_DAQP
    DAQPResult res;
    int j, k;
    c_float acc, u;
    for (j = 0; j < BNZ; ++j) {
        acc = 0;
        for (k = 0; k < BNP; ++k) { acc += BF[j][k] * p[k]; }
        bf[j] = acc;
    }
    for (j = 0; j < BNR; ++j) {
        acc = 0;
        for (k = 0; k < BNP; ++k) { acc += BS[j][k] * p[k]; }
        bbu[j] = BBU0[j] + acc;
        bbl[j] = (BBL0[j] > -DAQP_INF) ? BBL0[j] + acc : BBL0[j];
    }
    if (BENCH_MODE == 0) {
        for (j = 0; j < bw.n_active; ++j) { bw.sense[bw.WS[j]] &= ~1; }
        reset_daqp_workspace(&bw);
    }
    res.x = bx;
    res.lam = NULL;
    daqp_update_ldp(DAQP_UPDATE_v + DAQP_UPDATE_d, &bw, &bq);
    daqp_solve(&res, &bw);
    u = 0;
    for (j = 0; j < BNZ; ++j) { u += BUZ[j] * bx[j]; }
    for (k = 0; k < BNP; ++k) { u += BUP[k] * p[k]; }
    bu_out[i] = u;
    bst_out[i] = res.exitflag;
    bit_out[i] = res.iter;
#else
    breal u = 0;
    int it = 0;
#if BENCH_MODE == 2
    bst_out[i] = b_explicit_eval(p, &u);
    if (bst_out[i] != b_EX_OK) { bst_out[i] = 10 + b_qp_solve(p, &u, &it); }
#else
    if (BENCH_MODE == 0) { b_qp_reset(); }
    bst_out[i] = b_qp_solve(p, &u, &it);
#endif
    bu_out[i] = u;
    bit_out[i] = it;
#endif
}

int main(void)
{
    int i;
    bench_start();
#ifdef BENCH_STDIN
    {
        int k;
        double v;
        for (i = 0; i < BN; ++i) {
            for (k = 0; k < BNP; ++k) {
                if (scanf("%lf", &v) != 1) { return 2; }
                bench_P[i][k] = (breal)v;
            }
        }
    }
#endif
#ifdef BENCH_DAQP
    bench_setup();
#ifdef BENCH_M4
    printf("heap %lu\n", bheap);
#endif
#endif
    for (i = 0; i < BN; ++i) {
        BENCH_TIME(bticks[i], bench_call(i));
    }
    bench_print(BN, bst_out, bit_out, bu_out, bticks);
    return 0;
}
