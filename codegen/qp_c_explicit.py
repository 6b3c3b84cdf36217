"""C of the explicit law for :mod:`codegen.qp_c`: box test, search tree, affine law.

The statement-by-statement twin of :func:`mpc_qp.explicit.explicit_eval`: a node names two
rows a, b of the law table (the laws, then the bound pseudo-laws of the first-move box) and
tests (K_a − K_b)·p ≤ k_b − k_a, so no plane is stored; the values are the tree's, so the
arithmetic is the same; the move is clamped to the tree's first-move box, ``tree.move``.
:func:`explicit_source` returns the C text appended to the solver.
"""

from __future__ import annotations

from collections.abc import Callable
from string import Template

import numpy as np

from mpc_qp.explicit import ExplicitTree
from mpc_qp.explicit_tables import Reduction, child_value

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

/* explicit law: box test, search tree, affine law (twin of mpc_qp.explicit.explicit_eval).
 * Node word w = c0 | c1 << EX_BC | q << (2 EX_BC): the children c < EX_NN nodes, else the
 * leaf of law c - EX_NN; q the node's pair, whose plane is (K_a - K_b) p <= k_b - k_a between
 * rows a, b of the law table (laws, then pseudo-laws: the bounds of the first-move box). */
#include <stdint.h>
#define ${P}EX_NN ${NN}
#define ${P}EX_NL ${NL}
#define ${P}EX_DEPTH ${DEPTH}
#define ${P}EX_ROOT ${ROOT}
#define ${P}EX_BC ${BC}
${TABLES}
int ${P}explicit_eval(const ${P}real *p, ${P}real *u_out)
{
    int k, d, code, law, a, b;
    ${WORD} w;
    const ${P}real *ka;
    const ${P}real *kb;
    ${P}real acc${MOVE_DECL}${FOLD_DECL};
    if (p == 0 || u_out == 0) { return ${P}EX_OUTSIDE; }
    *u_out = ${P}ZERO;
    for (k = 0; k < ${P}NP; ++k) {
        if (!(p[k] >= ${P}PMIN[k] && p[k] <= ${P}PMAX[k])) { return ${P}EX_OUTSIDE; }
    }
${FOLD}    code = ${P}EX_ROOT;
    for (d = 0; d < ${P}EX_DEPTH; ++d) {
        if (code >= ${P}EX_NN) { break; }
        w = ${P}NODE[code];
        k = (int)(w >> (2 * ${P}EX_BC));
        a = ${P}PAIR[k][0];
        b = ${P}PAIR[k][1];
        ka = ${P}LAW_K[a];
        kb = ${P}LAW_K[b];
${NODE_SUM}        code = (acc <= ${P}LAW_K0[b] - ${P}LAW_K0[a])
            ? (int)(w & ((${WORD})${CMASK}))
            : (int)((w >> ${P}EX_BC) & ((${WORD})${CMASK}));
    }
    if (code < ${P}EX_NN) { return ${P}EX_NO_REGION; }
    law = code - ${P}EX_NN;
    if (law >= ${P}EX_NL) { return ${P}EX_NO_REGION; }
    ka = ${P}LAW_K[law];
${LAW_SUM}    acc = acc + ${P}LAW_K0[law];
${MOVE}    *u_out = acc;
    return ${P}EX_OK;
}
""")


def _sum(xs: list[str], term: str, indent: str) -> str:
    """acc = Σ_t term(t, x_t) unrolled (the twin's ``_sum``, same order; 0 if no term)."""
    if not xs:
        return f"{indent}acc = 0;\n"
    lines = [f"{indent}acc = {term.format(t=0, x=xs[0])};\n"]
    lines += [f"{indent}acc = acc + {term.format(t=t, x=x)};\n" for t, x in
              enumerate(xs) if t > 0]
    return "".join(lines)


def _fold(red: Reduction, P: str) -> tuple[list[str], str, str]:
    """(the C expression of each q_t, the fold statements, their declaration): q_t is p[i]
    itself unless a column folds into it (twin: Reduction.q)."""
    xs = [f"p[{i}]" for i in red.keep]
    lines = []
    for f, (t, j, _) in enumerate(red.fold):
        lines.append(f"    x{t} = {xs[t]} + {P}EX_FOLD[{f}] * p[{j}];\n")
        xs[t] = f"x{t}"
    names = sorted({f"x{t}" for t, _, _ in red.fold})
    return xs, "".join(lines), "".join(f", {n}" for n in names)


def _ints(name: str, arr: np.ndarray, ctype: str) -> str:
    """``static const`` integer table (1-D, or rows of a 2-D array in braces)."""
    a = np.asarray(arr, dtype=np.uint64)
    if a.ndim == 1:
        body = ",\n    ".join(", ".join(f"{int(v)}u" for v in a[i:i + 8])
                              for i in range(0, a.size, 8))
        return f"static const {ctype} {name}[{a.size}] = {{\n    {body}\n}};\n"
    rows = ",\n    ".join("{" + ", ".join(str(int(v)) for v in row) + "}" for row in a)
    return f"static const {ctype} {name}[{a.shape[0]}][{a.shape[1]}] = {{\n    {rows}\n}};\n"


def _explicit_tables(tree: ExplicitTree, P: str, real: str, npar: int,
                     _table: Callable[..., str]) -> dict[str, str]:
    nn = tree.n_nodes
    nw = tree.node_words()
    word = "uint32_t" if nw.word_bytes == 4 else "uint64_t"
    words = np.array(nw.words if nn else (0,), dtype=np.uint64)
    pairs = nw.pairs if nn else np.zeros((1, 2), dtype=np.int64)
    red = tree.columns
    K, k0 = tree.pair_K[:, list(red.keep)], tree.pair_k  # the laws, then the pseudo-laws
    if not K.shape[1]:  # no gain column: constant laws (one zero column keeps C valid)
        K = np.zeros((K.shape[0], 1))
    if not K.shape[0]:
        K, k0 = np.zeros((1, K.shape[1])), np.zeros(1)
    tabs = "".join([
        _table(f"{P}PMIN", tree.p_min, f"{P}real", real),
        _table(f"{P}PMAX", tree.p_max, f"{P}real", real),
        _ints(f"{P}NODE", words, word),
        _ints(f"{P}PAIR", pairs, "uint8_t" if nw.pair_bytes == 1 else "uint16_t"),
        _table(f"{P}LAW_K", K, f"{P}real", real),
        _table(f"{P}LAW_K0", k0, f"{P}real", real),
    ])
    if red.fold:
        tabs += _table(f"{P}EX_FOLD", np.array([c for _, _, c in red.fold]), f"{P}real", real)
    xs, fold, fold_decl = _fold(red, P)
    mv = tree.move
    move, decl = "", ""
    if mv is not None:
        tabs += f"#define {P}EX_IUP {int(mv.i_uprev)}\n" + _table(
            f"{P}EX_MOVE", np.array([mv.du_min, mv.du_max, mv.u_min, mv.u_max]), f"{P}real",
            real)
        move, decl = _MOVE.substitute(P=P), ", up, lo, hi"
    return {"P": P, "NN": str(nn), "NL": str(tree.n_laws), "DEPTH": str(tree.depth),
            "ROOT": str(child_value(int(tree.root), nn)), "BC": str(nw.bc),
            "WORD": word, "CMASK": f"{(1 << nw.bc) - 1}u",
            "TABLES": tabs, "MOVE": move, "MOVE_DECL": decl,
            "FOLD": fold, "FOLD_DECL": fold_decl,
            "NODE_SUM": _sum(xs, "(ka[{t}] - kb[{t}]) * {x}", "        "),
            "LAW_SUM": _sum(xs, "ka[{t}] * {x}", "    ")}


def explicit_source(tree: ExplicitTree, P: str, real: str, npar: int,
                    table: Callable[..., str]) -> str:
    """The explicit evaluator ``P explicit_eval`` with its tables (``table``: the emitter's
    ``static const`` table writer)."""
    return _EXPLICIT.substitute(**_explicit_tables(tree, P, real, npar, table))
