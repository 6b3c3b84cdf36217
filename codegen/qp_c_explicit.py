"""C of the explicit law for :mod:`codegen.qp_c`: box test, search tree, affine law.

The statement-by-statement twin of :func:`mpc_qp.explicit.explicit_eval` (the node
hyperplanes are stored once each and indexed from the nodes; the values are the tree's, so the
arithmetic is the same; the move is clamped to the tree's first-move box, ``tree.move``).
:func:`explicit_source` returns the C text appended to the solver.
"""

from __future__ import annotations

from collections.abc import Callable
from string import Template

import numpy as np

from mpc_qp.explicit import ExplicitTree

__all__ = ["explicit_source"]

#: the law's move clamped to the first-move box (twin of mpc_qp.explicit.MoveBox.clamp);
#: EX_MOVE = [du_min, du_max, u_min, u_max]
_MOVE = Template("""\
    up = p[${P}EX_IUP];
    lo = up + ${P}EX_MOVE[0];
    hi = up + ${P}EX_MOVE[1];
    acc = (acc < lo) ? lo : acc;
    acc = (acc > hi) ? hi : acc;
    acc = (acc < ${P}EX_MOVE[2]) ? ${P}EX_MOVE[2] : acc;
    acc = (acc > ${P}EX_MOVE[3]) ? ${P}EX_MOVE[3] : acc;
""")

_EXPLICIT = Template("""\

/* explicit law: box test, search tree, affine law (twin of mpc_qp.explicit.explicit_eval) */
#define ${P}EX_NN ${NN}
#define ${P}EX_NL ${NL}
#define ${P}EX_DEPTH ${DEPTH}
#define ${P}EX_ROOT ${ROOT}
${TABLES}
int ${P}explicit_eval(const ${P}real *p, ${P}real *u_out)
{
    int k, d, code, law, q;
    ${P}real acc${MOVE_DECL};
    if (p == 0 || u_out == 0) { return ${P}EX_OUTSIDE; }
    *u_out = ${P}ZERO;
    for (k = 0; k < ${P}NP; ++k) {
        if (!(p[k] >= ${P}PMIN[k] && p[k] <= ${P}PMAX[k])) { return ${P}EX_OUTSIDE; }
    }
    code = ${P}EX_ROOT;
    for (d = 0; d < ${P}EX_DEPTH; ++d) {
        if (code < 0 || code >= ${P}EX_NN) { break; }
        q = ${P}NODE_PLANE[code];
        acc = ${P}ZERO;
        for (k = 0; k < ${P}NP; ++k) { acc = acc + ${P}PLANE_H[q][k] * p[k]; }
        code = ${P}NODE_NEXT[code][(acc <= ${P}PLANE_C[q]) ? 0 : 1];
    }
    if (code >= 0) { return ${P}EX_NO_REGION; }
    law = -code - 1;
    if (law >= ${P}EX_NL) { return ${P}EX_NO_REGION; }
    acc = ${P}ZERO;
    for (k = 0; k < ${P}NP; ++k) { acc = acc + ${P}LAW_K[law][k] * p[k]; }
    acc = acc + ${P}LAW_K0[law];
${MOVE}    *u_out = acc;
    return ${P}EX_OK;
}
""")



def _explicit_tables(tree: ExplicitTree, P: str, real: str, npar: int,
                     _table: Callable[..., str]) -> dict[str, str]:
    nn = tree.n_nodes
    H = tree.node_h if nn else np.zeros((1, npar))
    c = tree.node_c if nn else np.zeros(1)
    nxt = tree.node_next if nn else np.full((1, 2), -1)
    itype = "short" if max(nn, tree.n_laws + 1) < 32000 else "int"  # nodes ≥ planes
    K = tree.law_K if tree.n_laws else np.zeros((1, npar))
    k0 = tree.law_k if tree.n_laws else np.zeros(1)
    # the node hyperplanes, each distinct (h, c) stored once (nodes share region facets)
    planes, which = np.unique(np.hstack([H, c.reshape(-1, 1)]), axis=0, return_inverse=True)
    tabs = "".join([
        _table(f"{P}PMIN", tree.p_min, f"{P}real", real),
        _table(f"{P}PMAX", tree.p_max, f"{P}real", real),
        _table(f"{P}PLANE_H", planes[:, :-1], f"{P}real", real),
        _table(f"{P}PLANE_C", planes[:, -1], f"{P}real", real),
        _table(f"{P}NODE_PLANE", np.asarray(which).reshape(-1), itype, real),
        _table(f"{P}NODE_NEXT", nxt, itype, real),
        _table(f"{P}LAW_K", K, f"{P}real", real),
        _table(f"{P}LAW_K0", k0, f"{P}real", real),
    ])
    mv = tree.move
    move, decl = "", ""
    if mv is not None:
        tabs += f"#define {P}EX_IUP {int(mv.i_uprev)}\n" + _table(
            f"{P}EX_MOVE", np.array([mv.du_min, mv.du_max, mv.u_min, mv.u_max]), f"{P}real",
            real)
        move, decl = _MOVE.substitute(P=P), ", up, lo, hi"
    return {"P": P, "NN": str(max(nn, 1) if nn else 0), "NL": str(tree.n_laws),
            "DEPTH": str(tree.depth), "ROOT": str(int(tree.root)), "TABLES": tabs,
            "MOVE": move, "MOVE_DECL": decl}



def explicit_source(tree: ExplicitTree, P: str, real: str, npar: int,
                    table: Callable[..., str]) -> str:
    """The explicit evaluator ``P explicit_eval`` with its tables (``table``: the emitter's
    ``static const`` table writer)."""
    return _EXPLICIT.substitute(**_explicit_tables(tree, P, real, npar, table))
