"""The chain warm set of the emitted QP solver (codegen.qp_c): the C twin of
``mpc_qp.active_set_kernel._chain_set`` / ``_switch_chain``.

A first pass of the solver that does not end optimal (some μ* < 0 on the kept working set, or
a violated row) replaces the working set by the rows where the unconstrained optimum's input
samples, clipped one after the other to the amplitude and rate limits, bind (``P_switch_chain``),
unless the working set is that set already.  Plain bounded loops (it runs at most once a call);
the same operations in the same order as the Python twin, so the same bits in double.
"""

from __future__ import annotations

from collections.abc import Callable
from string import Template

import numpy as np

from mpc_qp.active_set import ActiveSetData

__all__ = ["chain_source", "drop_source"]

_SWITCH = Template("""\
/* replace W by the chain warm set (mu = 0) unless it is W already: per sample c (input q), the
 * unconstrained sample ((dhi - DHI0) * CHK on its u row) clipped to [max(UMIN, s + DUMIN),
 * min(UMAX, s + DUMAX)], s the previous clipped sample of that input (u_prev first); where
 * the clip binds, the u row (its bound the tighter) or the du row of that sample, on that
 * side; with grow a non-empty W within that set is kept as well.  1 if W was replaced (its
 * leading entries shared with the set kept). */
static int ${P}switch_chain(const ${P}real *p, const ${P}real *dhi, int grow)
{
    ${P}work *w = &${P}wk;
    int want[${P}NR];
    int crow[${P}NCH];
    int cside[${P}NCH];
    ${P}real prev[${P}NM];
    ${P}real acc, ua, ub, lo, hi;
    int c, k, q, same, keep;
    int m = 0;
    int n = ${P}nw();
    for (k = 0; k < ${P}NR; ++k) { want[k] = 0; }
    for (c = 0; c < ${P}NCH; ++c) {
        crow[c] = 0;
        cside[c] = 1;
    }
    for (q = 0; q < ${P}NM; ++q) { prev[q] = p[${P}IUP + q]; }
    for (c = 0; c < ${P}NCH; ++c) {
        q = c % ${P}NM;
        k = ${P}CHR[c][0];
        acc = (dhi[k] - ${P}DHI0[k]) * ${P}CHK[c];
        ua = prev[q] + ${P}DUMIN[q];
        ub = prev[q] + ${P}DUMAX[q];
        lo = (${P}UMIN[q] > ua) ? ${P}UMIN[q] : ua;
        hi = (${P}UMAX[q] < ub) ? ${P}UMAX[q] : ub;
        if (acc > hi) {
            acc = hi;
            crow[m] = (${P}UMAX[q] <= ub) ? ${P}CHR[c][0] : ${P}CHR[c][1];
            cside[m] = 1;
            want[crow[m]] = 1;
            m = m + 1;
        } else if (acc < lo) {
            acc = lo;
            crow[m] = (${P}UMIN[q] >= ua) ? ${P}CHR[c][0] : ${P}CHR[c][1];
            cside[m] = -1;
            want[crow[m]] = -1;
            m = m + 1;
        }
        prev[q] = acc;
    }
    same = (m == n) || (grow && n > 0);
    for (k = 0; k < n; ++k) {
        if (want[w->wr[k]] != w->wsd[k]) { same = 0; }
    }
    if (same) { return 0; }
    /* the leading entries W shares with the set keep their factor rows (mu = 0) */
    for (keep = 0; keep < n && keep < m; ++keep) {
        if (w->wr[keep] != crow[keep] || w->wsd[keep] != cside[keep]) { break; }
        w->mu[keep] = ${P}ZERO;
    }
    for (k = keep; k < n; ++k) { w->inw[w->wr[k]] = 0; }
    w->nw = keep;
    for (k = keep; k < m; ++k) { (void)${P}add_row(crow[k], cside[k], ${P}ZERO); }
    return 1;
}
""")

_NO_CHAIN = Template("""\
/* no chain warm set for this QP (its rows are not the u/du rows of every sample) */
static int ${P}switch_chain(const ${P}real *p, const ${P}real *dhi, int grow)
{
    (void)p;
    (void)dhi;
    (void)grow;
    return 0;
}
""")


def chain_source(data: ActiveSetData, P: str, real: str,
                 table: Callable[[str, np.ndarray, str, str], str]) -> str:
    """The C text (tables and ``P_switch_chain``) for ``data``; ``table`` is
    codegen.qp_c's table emitter (name, array, C type, real)."""
    nch = int(data.chain_s.shape[0])
    if nch == 0:
        return _NO_CHAIN.substitute(P=P)
    tabs = (f"#define {P}NCH {nch}\n" + table(f"{P}CHK", data.chain_k, f"{P}real", real)
            + table(f"{P}CHR", data.chain_rows, "int", real))
    return tabs + _SWITCH.substitute(P=P)


def drop_source(data: ActiveSetData, P: str) -> str:
    """The removal after a blocking dual step: with the chain warm set only the blocking entry
    (a wholly wrong warm set is replaced by the chain set instead); without it every entry
    with lam < 0 and mu = 0 (they block at the same step), last first."""
    if data.chain_s.shape[0] > 0:
        return f"            {P}remove_row(blk);\n"
    return ("            /* every entry with lam < 0 and mu = 0 blocks (blk is one): drop them, "
            "last first */\n"
            f"            for (i = {P}nw() - 1; i >= 0; --i) {{\n"
            f"                if (lam[i] < {P}ZERO && w->mu[i] == {P}ZERO) "
            f"{{ {P}remove_row(i); }}\n"
            "            }\n")
