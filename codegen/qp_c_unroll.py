"""The fixed-length loops of the emitted QP solver (codegen.qp_c), in the operation order of
the Python twin (mpc_qp.active_set_kernel), in two forms.

Written out (``rolled=False``): statement by statement, each copy under the guard of its
index (``if (n > i)``), no loop overhead; :func:`codegen.qp_c.emit_qp_c` emits this fast form
when the online solver is the whole controller.  Rolled (``rolled=True``): plain ``for``
loops bounded by a constant or by n, m clamped to [0, NZ], the same statements in the same
order over the same indices (lam_star's D⁻¹ scaling inside its back solve, see
:func:`lam_solves`), so the same bits in double; emitted beside an explicit law,
where the solver is only the fallback outside the law's box and its flash matters more than
its speed.  Each helper returns either text; :func:`loop_vars` declares the loop variables
that only the rolled form uses."""

from __future__ import annotations

from mpc_qp.active_set import ActiveSetData
from mpc_qp.active_set_kernel import u_rows_from_du, uunc_from_ep

__all__ = ["acc_a", "add_solve", "bound_rows", "lam_solves", "loop_vars", "param_loops",
           "rank_one", "scan", "shift", "short_loops", "tail_loops"]


def loop_vars(rolled: bool) -> dict[str, str]:
    """Declarations of the rolled loops' index variables per C function (none written out;
    remove_row and qp_solve_ws reuse indices they declare anyway)."""
    names = {"ADD_VARS": "i, k", "LAM_VARS": "k", "MV_VARS": "i, j", "ADDED_VARS": "k",
             "DS_VARS": "i", "RM_VARS": "i, c", "SS_VARS": "i"}
    return {"NULL_VARS": "    int k;\n",
            **{key: f"    int {v};\n" if rolled else "" for key, v in names.items()}}


def param_loops(P: str, npar: int, m: int, rolled: bool = False) -> dict[str, str]:
    """The fixed-length sums over p (acc = 0, then acc = acc + c_k p_k for k = 0 … np−1; the
    unconstrained first move uunc_i = KUP[i]·p for each input i = 0 … m−1), and the range
    test ``ok`` (every −PLIM ≤ p_k ≤ PLIM; false on NaN).  Rolled: k is ``i``, the input
    ``q``."""
    if rolled:
        ep = f"        for (i = 0; i < {P}NP; ++i) {{ acc = acc + {P}E[j][i] * p[i]; }}\n"
        kup = (f"    for (q = 0; q < {P}NM; ++q) {{\n        acc = {P}ZERO;\n"
               f"        for (i = 0; i < {P}NP; ++i) {{ acc = acc + {P}KUP[q][i] * p[i]; }}\n"
               "        uunc[q] = acc;\n    }\n")
        chk = (f"    ok = 1;\n    for (i = 0; i < {P}NP; ++i) {{\n"
               f"        ok = ok && p[i] >= -{P}PLIM && p[i] <= {P}PLIM;\n    }}\n")
        return {"EP": ep, "KUPS": kup, "PCHECK": chk}
    ep = "".join(f"        acc = acc + {P}E[j][{k}] * p[{k}];\n" for k in range(npar))
    kup = "".join(
        f"    acc = {P}ZERO;\n"
        + "".join(f"    acc = acc + {P}KUP[{i}][{k}] * p[{k}];\n" for k in range(npar))
        + f"    uunc[{i}] = acc;\n" for i in range(m))
    chk = " && ".join(f"p[{k}] >= -{P}PLIM && p[{k}] <= {P}PLIM" for k in range(npar))
    return {"EP": ep, "KUPS": kup, "PCHECK": f"    ok = {chk};\n"}


def acc_a(P: str, data: ActiveSetData, rolled: bool = False) -> str:
    """a = Σ_i y_i Ĝ[r_i, :]: entry i (i = 0 … n−1 in order) adds y_i Ĝ[r_i, j] to each a_j
    (j = 0 … nr−1).  Written out: entry i under ``if (n > i)``, one statement per row.  With
    ``data.sum_k`` the u rows are then set from the Δu rows (the twin's _u_rows_from_du: per
    sample c, cum += a[du]·SUMK[c][0], a[u] = cum·SUMK[c][1], statements with the rows as
    literals); written out, the u rows' sums, overwritten there, are left out."""
    nr, nz, rows = data.nr, data.nz, data.chain_rows
    pre = u_rows_from_du(data)
    head = ("        yi = (w->wsd[{i}] > 0) ? w->mu[{i}] : -w->mu[{i}];\n"
            f"        g = {P}G[w->wr[{{i}}]];\n")
    decl = f"    {P}real cum[{P}NM];\n" if pre else ""  # ends the declarations
    if rolled:
        out = decl + (f"    for (i = 0; i < n; ++i) {{\n{head.format(i='i')}"
                      f"        for (j = 0; j < {P}NR; ++j) {{ a[j] = a[j] + yi * g[j]; }}\n"
                      "    }\n")
    else:
        out = decl + _acc_written(head, nr, nz, {int(r) for r in rows[:, 0]} if pre else set(),
                                  P)
    if pre:  # the prefix sums written out in either form (a few statements per sample)
        out += "".join(f"    cum[{q}] = {P}ZERO;\n" for q in range(data.m))
        for c in range(rows.shape[0]):
            q = c % data.m
            out += (f"    cum[{q}] = cum[{q}] + a[{int(rows[c][1])}] * {P}SUMK[{c}][0];\n"
                    f"    a[{int(rows[c][0])}] = cum[{q}] * {P}SUMK[{c}][1];\n")
    return out


def _acc_written(head: str, nr: int, nz: int, skip: set[int], P: str) -> str:
    """acc_a written out over the rows not in ``skip``: entry 0 stores a = y_0 Ĝ[r_0, :]
    (0 + x is x) and an empty W stores zeros (no memset of a), entries 1 … nz−1 add."""
    rows = [j for j in range(nr) if j not in skip]
    first = "".join(f"        a[{j}] = yi * g[{j}];\n" for j in rows)
    zero = "".join(f"        a[{j}] = {P}ZERO;\n" for j in rows)
    body = "".join(f"        a[{j}] = a[{j}] + yi * g[{j}];\n" for j in rows)
    return (f"    if (n > 0) {{\n{head.format(i=0)}{first}    }} else {{\n{zero}    }}\n"
            + "".join(f"    if (n > {i}) {{\n{head.format(i=i)}{body}    }}\n"
                      for i in range(1, nz)))


def rank_one(P: str, nz: int, rolled: bool = False) -> str:
    """remove_row's rank-one update over the columns j = k … n−1 (n after the decrement, at
    most nz−1) and in each the rows r = j+1 … n−1.  Written out: column j = 0 … nz−2 under
    ``if (k <= j && n > j)``, its rows r = j+1 … nz−2 under ``if (n > r)``.  Rolled: j is
    ``i``, r is ``c`` (remove_row's own indices)."""
    col = (f"        pj = v[{{j}}];\n        dn = w->D[{{j}}] + alpha * pj * pj;\n"
           f"        beta = (dn > {P}EPS_DEP) ? {P}sat(pj * alpha / dn) : {P}ZERO;\n"
           f"        alpha = (dn > {P}EPS_DEP) ? {P}cap(w->D[{{j}}] * alpha / dn, {P}SAT)"
           " : alpha;\n"
           f"        w->D[{{j}}] = {P}cap(dn, {P}SAT);\n")
    row = (f"v[{{r}}] = {P}sat(v[{{r}}] - pj * w->L[{{r}}][{{j}}]);\n"
           f"{{ind}}w->L[{{r}}][{{j}}] = {P}sat(w->L[{{r}}][{{j}}] + beta * v[{{r}}]);\n")
    if rolled:
        return (f"    for (i = k; i < n; ++i) {{\n{col.format(j='i')}"
                "        for (c = i + 1; c < n; ++c) {\n"
                f"            {row.format(r='c', j='i', ind='            ')}        }}\n    }}\n")
    out = []
    for j in range(nz - 1):
        rows = "".join(f"        if (n > {r}) {{\n            "
                       f"{row.format(r=r, j=j, ind='            ')}        }}\n"
                       for r in range(j + 1, nz - 1))
        out.append(f"    if (k <= {j} && n > {j}) {{\n{col.format(j=j)}{rows}    }}\n")
    return "".join(out)


def shift(P: str, nz: int, rolled: bool = False) -> str:
    """remove_row's start: v = the column k of L below the diagonal (v_{i−1} = L[i][k], i = k+1
    … n−1), then the entries i = k … n−2 take entry i+1's row, side, multiplier, pivot and its
    factor row without column k (columns c < k as they are, c ≥ k from c + 1).  Written out:
    v_{i−1} under ``if (k < i && n > i)``, entry i under ``if (k <= i && n - 1 > i)`` with each
    column c < i taken from c or c + 1 as c < k or not (the same copies)."""
    if rolled:
        return ("    for (i = k + 1; i < n; ++i) { v[i - 1] = w->L[i][k]; }\n"
                "    alpha = w->D[k];\n    w->inw[w->wr[k]] = 0;\n"
                "    for (i = k; i < n - 1; ++i) {\n"
                "        w->wr[i] = w->wr[i + 1];\n        w->wsd[i] = w->wsd[i + 1];\n"
                "        w->mu[i] = w->mu[i + 1];\n        w->D[i] = w->D[i + 1];\n"
                "        for (c = 0; c < k; ++c) { w->L[i][c] = w->L[i + 1][c]; }\n"
                "        for (c = k; c < i; ++c) { w->L[i][c] = w->L[i + 1][c + 1]; }\n    }\n")
    col = "".join(f"    if (k < {i} && n > {i}) {{ v[{i - 1}] = w->L[{i}][k]; }}\n"
                  for i in range(1, nz))
    ent = []
    for i in range(nz - 1):
        cols = "".join(f"        w->L[{i}][{c}] = (k > {c}) ? w->L[{i + 1}][{c}] : "
                       f"w->L[{i + 1}][{c + 1}];\n" for c in range(i))
        ent.append(f"    if (k <= {i} && n - 1 > {i}) {{\n"
                   f"        w->wr[{i}] = w->wr[{i + 1}];\n        w->wsd[{i}] = w->wsd[{i + 1}];\n"
                   f"        w->mu[{i}] = w->mu[{i + 1}];\n        w->D[{i}] = w->D[{i + 1}];\n"
                   f"{cols}    }}\n")
    return (col + "    alpha = w->D[k];\n    w->inw[w->wr[k]] = 0;\n" + "".join(ent))


def scan(P: str, nr: int, rolled: bool = False) -> str:
    """The most-violated scan over the rows j = 0 … nr−1, one comparison with the best so far
    per row: the larger side v = max(vhi, vlo) (the lower side only if strictly larger),
    taken if v > best.  The twin's two tests (upper side first, then the lower side against
    the updated best, a strictly larger violation wins) pick the same (row, side)."""
    body = ("    if (!w->inw[{j}]) {{\n        vhi = -a[{j}] - dhi[{j}];\n"
            "        vlo = dlo[{j}] + a[{j}];\n        lw = vlo > vhi;\n"
            "        vhi = lw ? vlo : vhi;\n"
            "        if (vhi > best) {{ best = vhi; rb = {j}; sb = lw ? -1 : 1; }}\n    }}\n")
    if rolled:
        inner = "".join("    " + ln + "\n" for ln in body.format(j="j").splitlines())
        return f"    for (j = 0; j < {P}NR; ++j) {{\n{inner}    }}\n"
    return "".join(body.format(j=j) for j in range(nr))


def back_solve(P: str, nz: int, n: str, x: str, init: str, rolled: bool = False) -> str:
    """Lᵀ x = b for i = n−1 … 0: x_i = sat(b_i − Σ_{k>i} L[k][i] x_k), the terms k = i+1 …
    n−1 in order; ``init`` is b_i with ``{i}`` for the index.  Written out for i = nz−1 … 0:
    entry i under ``if (n > i)``, each term under ``if (n > k)``."""
    if rolled:
        return (f"    for (i = {n} - 1; i >= 0; --i) {{\n        acc = {init.format(i='i')};\n"
                f"        for (k = i + 1; k < {n}; ++k) {{ acc = acc - w->L[k][i] * {x}[k]; }}\n"
                f"        {x}[i] = {P}sat(acc);\n    }}\n")
    return "".join(
        f"    if ({n} > {i}) {{\n        acc = {init.format(i=i)};\n"
        + "".join(f"        if ({n} > {k}) {{ acc = acc - w->L[{k}][{i}] * {x}[{k}]; }}\n"
                  for k in range(i + 1, nz))
        + f"        {x}[{i}] = {P}sat(acc);\n    }}\n" for i in range(nz - 1, -1, -1))


def fwd_solve(nz: int, init: str, x: str, tail: str, rolled: bool = False) -> str:
    """L y = b for i = 0 … n−1: acc = b_i − Σ_{k<i} L[i][k] x_k (terms k = 0 … i−1 in
    order), then the statements ``tail``; ``init`` and ``tail`` with ``{i}`` for the index.
    Written out for i = 0 … nz−1, entry i under ``if (n > i)``."""
    if rolled:
        return (f"    for (i = 0; i < n; ++i) {{\n        acc = {init.format(i='i')};\n"
                f"        for (k = 0; k < i; ++k) {{ acc = acc - w->L[i][k] * {x}[k]; }}\n"
                f"{tail.format(i='i')}    }}\n")
    return "".join(
        f"    if (n > {i}) {{\n        acc = {init.format(i=i)};\n"
        + "".join(f"        acc = acc - w->L[{i}][{k}] * {x}[{k}];\n" for k in range(i))
        + f"{tail.format(i=i)}    }}\n" for i in range(nz))


def lam_solves(P: str, nz: int, rolled: bool = False) -> dict[str, str]:
    """The two triangular solves of lam_star, forward and back with the D⁻¹ scaling between
    (not saturated: the back solve saturates each entry), and the back solves c = L⁻ᵀ l of
    lam_added (over the m entries before the appended one) and of null_step.  Entry i is
    scaled into acc as it starts its back-solve step (it reads only x_i of the forward solve
    and D_i: the same operands, the same bits as the twin's scaling loop before the back
    solve): x then never holds an unsaturated value, which Frama-C's EVA cannot follow
    through the rolled loops, and the written-out form saves the loop."""
    fwd = fwd_solve(nz, "(w->wsd[{i}] > 0) ? -dhi[w->wr[{i}]] : dlo[w->wr[{i}]]", "x",
                    f"        x[{{i}}] = {P}sat(acc);\n", rolled)
    scaled = f"(w->D[{{i}}] > {P}EPS_DEP) ? x[{{i}}] / w->D[{{i}}] : {P}ZERO"
    back = back_solve(P, nz, "n", "x", scaled, rolled)
    return {"LAM_FWD": fwd, "LAM_BACK": back,
            "ADDED_BACK": back_solve(P, nz - 1, "m", "c", "w->l[{i}]", rolled),
            "NULL_BACK": back_solve(P, nz, "n", "c", "w->l[{i}]", True)}


def add_solve(P: str, nz: int, rolled: bool = False) -> str:
    """The forward solve L y = ĝ of add_row, with y_i and l_i = y_i / D_i stored."""
    tail = (f"        acc = {P}sat(acc);\n        w->y[{{i}}] = acc;\n"
            f"        w->l[{{i}}] = (w->D[{{i}}] > {P}EPS_DEP) ? {P}sat(acc / w->D[{{i}}]) : "
            f"{P}ZERO;\n")
    return fwd_solve(nz, f"{P}gram(w->wr[{{i}}], w->wsd[{{i}}], row, side)", "w->y", tail,
                     rolled)


def guarded(nz: int, n: str, body: str, indent: str = "    ", rolled: bool = False) -> str:
    """``for (i = 0; i < n; ++i) { body }`` (``{i}`` in ``body`` is the index); written out
    for i = 0 … nz−1, each copy under ``if (n > i)``: the loop's statements in its order."""
    if rolled:
        return f"{indent}for (i = 0; i < {n}; ++i) {{ {body.replace('{i}', 'i')} }}\n"
    return "".join(f"{indent}if ({n} > {i}) {{ {body.replace('{i}', str(i))} }}\n"
                   for i in range(nz))


def short_loops(P: str, nz: int, rolled: bool = False) -> dict[str, str]:
    """The short loops over the working set (``guarded``): the dual step's ratio test and
    step, the μ = max(μ*, 0) copy, the first pass's test for a μ* < 0, lam_added's step and
    add_row's pivot and new factor row."""
    ratio = (f"if (lam[{{i}}] < {P}ZERO) {{ den = w->mu[{{i}}] - lam[{{i}}]; "
             f"r = (den > {P}DEN_MIN) ? {P}cap(w->mu[{{i}}] / den, {P}ONE) : "
             f"{P}ZERO; if (blk < 0 || r < amin || (r == amin && lam[{{i}}] < lam[blk])) "
             "{ blk = {i}; amin = r; } }")
    step = (f"m = w->mu[{{i}}] + amin * (lam[{{i}}] - w->mu[{{i}}]); "
            f"w->mu[{{i}}] = (m > {P}ZERO) ? {P}cap(m, {P}SAT) : {P}ZERO;")
    mu = f"w->mu[{{i}}] = (lam[{{i}}] > {P}ZERO) ? lam[{{i}}] : {P}ZERO;"
    return {
        "DS_RATIO": guarded(nz, "n", ratio, rolled=rolled),
        "DS_STEP": guarded(nz, "n", step, rolled=rolled),
        "MU_COPY": guarded(nz, "n", mu, "        ", rolled),
        "ANY_NEG": guarded(nz, "n", f"neg = (lam[{{i}}] < {P}ZERO) ? 1 : neg;", rolled=rolled),
        "ADDED_STEP": guarded(nz - 1, "m", f"x[{{i}}] = {P}sat(w->mu[{{i}}] - t * c[{{i}}]);",
                              rolled=rolled),
        "ADD_DN": guarded(nz, "n", "dn = dn - w->l[{i}] * w->y[{i}];", rolled=rolled),
        "ADD_COPY": guarded(nz, "n", "w->L[n][{i}] = w->l[{i}];", rolled=rolled),
    }


def tail_loops(P: str, nz: int, rolled: bool = False) -> dict[str, str]:
    """The loops over the working set outside the iteration (``guarded``): the test that the
    caller's set is the kept one, the optimal move's sum over W (input q) and its first-move
    rows, and the copy of W into the caller's set (every entry: W's, then row 0 side +1)."""
    same = (f"if (ws->row[{{i}}] != {P}wk.wr[{{i}}] || ws->side[{{i}}] != {P}wk.wsd[{{i}}]) "
            "{ return 0; }")
    msum = (f"t = w->mu[{{i}}] * {P}KU[q][w->wr[{{i}}]]; "
            "acc = (w->wsd[{i}] > 0) ? acc - t : acc + t;")
    first = (f"k = {P}FIRST_KIND[w->wr[{{i}}]]; q = {P}FIRST_IN[w->wr[{{i}}]]; "
             f"if (k == 1) {{{{ u[q] = (w->wsd[{{i}}] > 0) ? {P}UMAX[q] : {P}UMIN[q]; }}}} "
             "if (k == 2) {{ u[q] = (w->wsd[{i}] > 0) ? b[q] : a[q]; }}")
    copy = ("ws->row[{i}] = (n0 > {i}) ? w->wr[{i}] : 0; "
            "ws->side[{i}] = (n0 > {i}) ? w->wsd[{i}] : 1;")
    if rolled:
        cp = f"    for (i = 0; i < {P}NZ; ++i) {{ {copy.replace('{i}', 'i')} }}\n"
    else:
        cp = "".join(f"    {copy.replace('{i}', str(i))}\n" for i in range(nz))
    return {"SAME_SET": guarded(nz, "n", same, rolled=rolled),
            "MOVE_SUM": guarded(nz, "n", msum, "        ", rolled),
            "MOVE_FIRST": guarded(nz, "n", first.replace("{{", "{").replace("}}", "}"),
                                  rolled=rolled),
            "WS_COPY": cp}


def bound_rows(P: str, data: ActiveSetData, rolled: bool = False) -> dict[str, str]:
    """dhi = DHI0 + E p, dlo = DLO0 + E p, the twin's order: without ``data.ep_src`` a loop
    over the rows j, each summed over p (``param_loops``' EP); with it (a block of its own)
    the rows summed over p one after the other, their E p kept in ep, then each derived row
    j as A·ep[ra] + B·ep[rb] (or B·p[kp]), A, B = EPC[j], and the unconstrained first move
    uunc_q = ep[u row of sample q]·CHK[q] (``uunc_from_ep``: in place of param_loops' KUPS,
    which it empties)."""
    tail = (f"        dhi[j] = {P}DHI0[j] + acc;\n        dlo[j] = {P}DLO0[j] + acc;\n")
    ep = param_loops(P, data.np_, data.m, rolled)["EP"]
    src = data.ep_src
    if src.shape[0] == 0:
        return {"EP_ROWS": (f"    for (j = 0; j < {P}NR; ++j) {{\n        acc = {P}ZERO;\n"
                            f"{ep}{tail}    }}\n")}
    plain = [j for j in range(data.nr) if src[j][0] < 0]
    out = []
    for j in plain:
        out.append(f"    j = {j};\n    acc = {P}ZERO;\n{ep}        ep[j] = acc;\n{tail}")
    for j in range(data.nr):
        ra, rb, kp = (int(v) for v in src[j])
        if ra < 0:
            continue
        second = f"ep[{rb}]" if rb >= 0 else f"p[{kp}]"
        out.append(f"    j = {j};\n    acc = {P}EPC[{j}][0] * ep[{ra}];\n"
                   f"    acc = acc + {P}EPC[{j}][1] * {second};\n{tail}")
    own = uunc_from_ep(data)
    kups = "".join(f"    uunc[{q}] = ep[{int(data.chain_rows[q][0])}] * {P}CHK[{q}];\n"
                   for q in range(data.m)) if own else ""
    rows = {"EP_ROWS": (f"    {{\n    {P}real ep[{P}NR];\n"
                        f"    for (j = 0; j < {P}NR; ++j) {{ ep[j] = {P}ZERO; }}\n"
                        + "".join(out) + kups + "    }\n")}
    return {**rows, "KUPS": ""} if own else rows
