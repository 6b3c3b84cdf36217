@DOC@
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "sbw_ctrl.h"
#include "sbw_golden.h"

static sbw_ctrl_state sbw_state;

#if defined(__arm__)
#include "m4_timing.h"
#endif

#ifdef SBW_HOST_IO
static int sbw_rows(FILE *f)
{
    char line[1024];
    double v[SBW_NY + SBW_NR + 2];
    sbw_real y[SBW_NY], r[SBW_NR + 1], u[SBW_NU]; /* +1: no zero-size array when SBW_NR = 0 */
    int i, n, row = 0;

    sbw_ctrl_init(&sbw_state);
    while (fgets(line, sizeof line, f) != NULL) {
        char *p = line, *end;
        ++row;
        while (*p == ' ' || *p == '\t') ++p;
        if (*p == '#' || *p == '\n' || *p == '\r' || *p == '\0') continue;
        for (n = 0; n < SBW_NY + SBW_NR; ++n) {
            while (*p == ' ' || *p == '\t' || *p == ',') ++p;
            v[n] = strtod(p, &end);
            if (end == p) break;
            p = end;
        }
        while (*p == ' ' || *p == '\t' || *p == ',' || *p == '\n' || *p == '\r') ++p;
        if (*p != '\0' || (n != SBW_NY + SBW_NR && n != 2 * SBW_NY)) {
            fprintf(stderr, "row %d: expected %d or %d numbers\n", row, 2 * SBW_NY,
                    SBW_NY + SBW_NR);
            return 2;
        }
        for (i = n; i < SBW_NY + SBW_NR; ++i) v[i] = 0.0;
@ROWS_IN@
        if (sbw_ctrl_step(&sbw_state, y, r, u) != 0) return 1;
@ROWS_OUT@
        printf("\n");
    }
    return 0;
}
#endif

static int sbw_golden_run(void)
{
    sbw_real y[SBW_NY], r[SBW_NR + 1], u[SBW_NU]; /* +1: no zero-size array when SBW_NR = 0 */
@RUN_DECL@
    int k, i, rc, fails = 0;
#if defined(__arm__)
    unsigned long step_ticks = 0ul, t0;
    sbw_timer_start();
#endif

    sbw_ctrl_init(&sbw_state);
    for (k = 0; k < SBW_GOLDEN_N; ++k) {
@GOLDEN_IN@
#if defined(__arm__)
        t0 = sbw_ticks();
        rc = sbw_ctrl_step(&sbw_state, y, r, u);
        step_ticks += sbw_elapsed(t0, sbw_ticks());
#else
        rc = sbw_ctrl_step(&sbw_state, y, r, u);
#endif
        if (rc != 0) {
            printf("step %d: sbw_ctrl_step returned %d\n", k, rc);
            ++fails;
            continue;
        }
        for (i = 0; i < SBW_NU; ++i) {
@COMPARE@
        }
    }
@SUMMARY@
#if defined(__arm__)
    printf("sbw timing: steps %d step_ticks %lu calib_ticks %lu calib_instructions %lu\n",
           SBW_GOLDEN_N, step_ticks, sbw_calibrate(), 2ul * SBW_CALIB_LOOPS);
#endif
    return fails ? 1 : 0;
}

#ifdef SBW_HOST_IO
int main(int argc, char **argv)
{
    if (argc > 1) {
        int rc;
        FILE *f = strcmp(argv[1], "-") == 0 ? stdin : fopen(argv[1], "r");
        if (f == NULL) {
            fprintf(stderr, "cannot open %s\n", argv[1]);
            return 2;
        }
        rc = sbw_rows(f);
        if (f != stdin) fclose(f);
        return rc;
    }
    return sbw_golden_run();
}
#else
int main(void)
{
    return sbw_golden_run();
}
#endif
