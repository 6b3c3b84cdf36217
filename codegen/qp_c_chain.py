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
    int c, k, same, keep;
${Q_VAR}
    int m = 0;
    int n = ${P}nw();
    for (k = 0; k < ${P}NR; ++k) { want[k] = 0; }
    for (c = 0; c < ${P}NCH; ++c) {
        crow[c] = 0;
        cside[c] = 1;
    }
    for (c = 0; c < ${P}NM; ++c) { prev[c] = p[${P}IUP + c]; }
${SAMPLES}    same = (m == n) || (grow && n > 0);
${SAME}    if (same) { return 0; }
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


_SAMPLE = """\
        acc = (dhi[${R0}] - ${P}DHI0[${R0}]) * ${P}CHK[${C}];
        ua = prev[${Q}] + ${P}DUMIN[${Q}];
        ub = prev[${Q}] + ${P}DUMAX[${Q}];
        lo = (${P}UMIN[${Q}] > ua) ? ${P}UMIN[${Q}] : ua;
        hi = (${P}UMAX[${Q}] < ub) ? ${P}UMAX[${Q}] : ub;
        if (acc > hi) {
            acc = hi;
            crow[m] = (${P}UMAX[${Q}] <= ub) ? ${R0} : ${R1};
            cside[m] = 1;
            want[crow[m]] = 1;
            m = m + 1;
        } else if (acc < lo) {
            acc = lo;
            crow[m] = (${P}UMIN[${Q}] >= ua) ? ${R0} : ${R1};
            cside[m] = -1;
            want[crow[m]] = -1;
            m = m + 1;
        }
        prev[${Q}] = acc;
"""


def _samples(data: ActiveSetData, P: str, rolled: bool) -> dict[str, str]:
    """The clip of the samples c = 0 … NCH−1 (input q = c mod NM) and the test that W is the
    set: a loop (rolled) or written out, sample c with its rows and input as literals, each
    entry k of W under ``if (n > k)`` (the same statements in the same order)."""
    same = "        if (want[w->wr[{k}]] != w->wsd[{k}]) {{ same = 0; }}\n"
    if rolled:
        body = Template(_SAMPLE).substitute(P=P, R0=f"{P}CHR[c][0]", R1=f"{P}CHR[c][1]",
                                            C="c", Q="q")
        return {"SAMPLES": (f"    for (c = 0; c < {P}NCH; ++c) {{\n        q = c % {P}NM;\n"
                            f"{body}    }}\n"),
                "SAME": f"    for (k = 0; k < n; ++k) {{\n{same.format(k='k')}    }}\n",
                "Q_VAR": "    int q;\n"}
    m, rows = data.m, data.chain_rows
    text = "".join(f"    /* sample {c} */\n    {{\n"
                   + Template(_SAMPLE).substitute(P=P, R0=int(rows[c][0]), R1=int(rows[c][1]),
                                                  C=c, Q=c % m) + "    }\n"
                   for c in range(rows.shape[0]))
    checks = "".join(f"    if (n > {k}) {{\n{same.format(k=k)}    }}\n" for k in range(data.nz))
    return {"SAMPLES": text, "SAME": checks, "Q_VAR": ""}


def chain_source(data: ActiveSetData, P: str, real: str,
                 table: Callable[[str, np.ndarray, str, str], str],
                 rolled: bool = False) -> str:
    """The C text (tables and ``P_switch_chain``) for ``data``; ``table`` is
    codegen.qp_c's table emitter (name, array, C type, real); ``rolled``: its loops as loops
    (beside an explicit law) or written out (codegen.qp_c_unroll)."""
    nch = int(data.chain_s.shape[0])
    if nch == 0:
        return _NO_CHAIN.substitute(P=P)
    tabs = (f"#define {P}NCH {nch}\n" + table(f"{P}CHK", data.chain_k, f"{P}real", real)
            + (table(f"{P}CHR", data.chain_rows, "int", real) if rolled else ""))
    return tabs + _SWITCH.substitute(P=P, **_samples(data, P, rolled))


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
