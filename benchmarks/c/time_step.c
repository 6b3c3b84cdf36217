/* time_step.c -- wall-clock timing of the generated controller step (benchmarks/run.py).
 *
 * Built with -O2 against a generated output directory (sbw_ctrl.c + its companions) and a
 * time_inputs.h written by run.py:
 *   #define TI_N <steps>   const double ti_y[TI_N * SBW_NY], ti_r[TI_N * SBW_NR]
 * Usage: time_step STEPS REPEATS
 *   Each repeat: sbw_ctrl_init, then STEPS calls of sbw_ctrl_step cycling through the
 *   inputs (converted with sbw_from_double beforehand, outside the timed region), timed with
 *   clock_gettime(CLOCK_MONOTONIC).  Prints one JSON object: per-repeat ns/step and the
 *   outputs u of the first TI_N steps of the first repeat (for the equality check).
 * With REPEATS = 0 it only runs STEPS steps once, untimed (the callgrind run).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "sbw_ctrl.h"
#include "time_inputs.h"

static sbw_ctrl_state st;
static sbw_real yq[TI_N * SBW_NY];
static sbw_real rq[TI_N * SBW_NR];
static double u_first[TI_N * SBW_NU];

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    long steps = argc > 1 ? atol(argv[1]) : 1000;
    long reps = argc > 2 ? atol(argv[2]) : 5;
    long k, rep;
    int i, fails = 0;
    volatile double sink = 0.0;
    sbw_real u[SBW_NU];

    for (k = 0; k < TI_N * SBW_NY; ++k) yq[k] = sbw_from_double(ti_y[k]);
    for (k = 0; k < TI_N * SBW_NR; ++k) rq[k] = sbw_from_double(ti_r[k]);
    if (reps == 0) {
        sbw_ctrl_init(&st);
        for (k = 0; k < steps; ++k) {
            long j = k % TI_N;
            fails += sbw_ctrl_step(&st, &yq[j * SBW_NY], &rq[j * SBW_NR], u) != 0;
            sink += sbw_to_double(u[0]);
        }
        printf("{\"steps\": %ld, \"fails\": %d}\n", steps, fails);
        return 0;
    }
    printf("{\"ns_per_step\": [");
    for (rep = 0; rep < reps; ++rep) {
        double t0, t1;
        sbw_ctrl_init(&st);
        t0 = now_ns();
        for (k = 0; k < steps; ++k) {
            long j = k % TI_N;
            fails += sbw_ctrl_step(&st, &yq[j * SBW_NY], &rq[j * SBW_NR], u) != 0;
            if (rep == 0 && k < TI_N)
                for (i = 0; i < SBW_NU; ++i) u_first[k * SBW_NU + i] = sbw_to_double(u[i]);
            sink += sbw_to_double(u[0]);
        }
        t1 = now_ns();
        printf("%s%.3f", rep ? ", " : "", (t1 - t0) / (double)steps);
    }
    printf("], \"fails\": %d, \"u\": [", fails);
    for (k = 0; k < TI_N * SBW_NU && k < steps * SBW_NU; ++k)
        printf("%s%.17g", k ? ", " : "", u_first[k]);
    printf("], \"sink\": %.3g}\n", (double)sink);
    return 0;
}
