"""Frama-C hooks of the generated exact QP solver (compiled under ``__FRAMAC__`` only).

The solver of :mod:`codegen.qp_c` keeps a static work storage between calls (the factor of
the working set that the warm start reuses).  :mod:`codegen.prove`'s float driver proves one
controller step from a box of states; for the induction over steps to cover this storage too,
the driver calls ``P_prove_havoc()`` before the step (the storage set to any content the
solver can leave in it) and ``P_prove_check()`` after it (ACSL assertions that the content is
in that set again).  The set: working-set size in [0, NZ], stamp in [0, 30000], row indices in
[0, NR), signs and membership flags in their ranges, every stored real within the solver's
saturation ±SAT (multipliers and pivots ≥ 0) — what the saturated iterates of
:mod:`mpc_qp.active_set_kernel` guarantee by construction.
"""

from __future__ import annotations

from string import Template

__all__ = ["prove_hooks"]

#: Frama-C only (``__FRAMAC__``): the work storage kept between calls set to any content the
#: solver can leave in it, and the check that a call leaves it so (codegen.prove's driver)
_PROVE = Template("""
#ifdef __FRAMAC__
#include "__fc_builtin.h"
/* any content the solver can leave in its work storage: indices in range, signs +-1 (0 before
 * the first store), every stored real within its saturation (mu, D >= 0) */
void ${P}prove_havoc(void)
{
    ${P}work *w = &${P}wk;
    int i, k;
    w->nw = Frama_C_interval(0, ${P}NZ);
    w->stamp = Frama_C_interval(0, 30000);
    for (i = 0; i < ${P}NR; ++i) { w->inw[i] = Frama_C_interval(0, 1); }
    for (i = 0; i < ${P}NZ; ++i) {
        w->wr[i] = Frama_C_interval(0, ${P}NR - 1);
        w->wsd[i] = Frama_C_interval(-1, 1);
        w->mu[i] = ${INTERVAL}(${P}ZERO, ${P}SAT);
        w->D[i] = ${INTERVAL}(${P}ZERO, ${P}SAT);
        w->y[i] = ${INTERVAL}(-${P}SAT, ${P}SAT);
        w->l[i] = ${INTERVAL}(-${P}SAT, ${P}SAT);
        for (k = 0; k < ${P}NZ; ++k) { w->L[i][k] = ${INTERVAL}(-${P}SAT, ${P}SAT); }
    }
}

/* the work storage after a call is again in the set of prove_havoc */
void ${P}prove_check(void)
{
    const ${P}work *w = &${P}wk;
    int i, k;
    /*@ assert ${P}nw_ok: 0 <= ${P}wk.nw <= ${P}NZ; */
    /*@ assert ${P}stamp_ok: 0 <= ${P}wk.stamp <= 30000; */
    for (i = 0; i < ${P}NR; ++i) {
        /*@ assert ${P}inw_ok: 0 <= w->inw[i] <= 1; */
    }
    for (i = 0; i < ${P}NZ; ++i) {
        /*@ assert ${P}wr_ok: 0 <= w->wr[i] < ${P}NR; */
        /*@ assert ${P}wsd_ok: -1 <= w->wsd[i] <= 1; */
        /*@ assert ${P}mu_ok: 0 <= w->mu[i] <= ${P}SAT; */
        /*@ assert ${P}d_ok: 0 <= w->D[i] <= ${P}SAT; */
        /*@ assert ${P}y_ok: -${P}SAT <= w->y[i] <= ${P}SAT; */
        /*@ assert ${P}l_ok: -${P}SAT <= w->l[i] <= ${P}SAT; */
        for (k = 0; k < ${P}NZ; ++k) {
            /*@ assert ${P}L_ok: -${P}SAT <= w->L[i][k] <= ${P}SAT; */
        }
    }
}
#endif
""")


def prove_hooks(P: str, real: str) -> str:
    """The C text of ``P_prove_havoc`` and ``P_prove_check`` for a solver of type ``real``."""
    interval = "Frama_C_float_interval" if real == "float" else "Frama_C_double_interval"
    return _PROVE.substitute(P=P, INTERVAL=interval)
