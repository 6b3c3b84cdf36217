"""The fixed-length loops of the emitted QP solver (codegen.qp_c) written out statement by
statement, in the operation order of the Python twin (mpc_qp.active_set_kernel)."""

from __future__ import annotations

__all__ = ["acc_a", "scan", "unrolled"]


def unrolled(P: str, npar: int, m: int) -> dict[str, str]:
    """The fixed-length sums over p written out (same operation order as the loops of the
    Python twin: acc = 0, then acc = acc + c_k p_k for k = 0 … np−1; the unconstrained first
    move uunc_i = KUP[i]·p for each input i = 0 … m−1), and the range test."""
    ep = "".join(f"        acc = acc + {P}E[j][{k}] * p[{k}];\n" for k in range(npar))
    kup = "".join(
        f"    acc = {P}ZERO;\n"
        + "".join(f"    acc = acc + {P}KUP[{i}][{k}] * p[{k}];\n" for k in range(npar))
        + f"    uunc[{i}] = acc;\n" for i in range(m))
    chk = " && ".join(f"p[{k}] >= -{P}PLIM && p[{k}] <= {P}PLIM" for k in range(npar))
    return {"EP": ep, "KUPS": kup, "PCHECK": chk}


def acc_a(P: str, nr: int, nz: int) -> str:
    """a = Σ_i y_i Ĝ[r_i, :] written out: entry i (under ``if (n > i)``, i = 0 … nz−1 in
    order) adds y_i Ĝ[r_i, j] to each a_j, one statement per row, as the loops."""
    rows = "".join(f"        a[{j}] = a[{j}] + yi * g[{j}];\n" for j in range(nr))
    return "".join(
        f"    if (n > {i}) {{\n"
        f"        yi = (w->wsd[{i}] > 0) ? w->mu[{i}] : -w->mu[{i}];\n"
        f"        g = {P}G[w->wr[{i}]];\n{rows}    }}\n" for i in range(nz))


def rank_one(P: str, nz: int) -> str:
    """remove_row's rank-one update written out: column j = 0 … nz−2 under ``if (k <= j &&
    n > j)``, its rows r = j+1 … under ``if (n > r)`` (the loops' statements in order)."""
    out = []
    for j in range(nz - 1):
        rows = "".join(
            f"        if (n > {r}) {{\n"
            f"            v[{r}] = {P}sat(v[{r}] - pj * w->L[{r}][{j}]);\n"
            f"            w->L[{r}][{j}] = {P}sat(w->L[{r}][{j}] + beta * v[{r}]);\n"
            "        }\n" for r in range(j + 1, nz - 1))
        out.append(
            f"    if (k <= {j} && n > {j}) {{\n"
            f"        pj = v[{j}];\n"
            f"        dn = w->D[{j}] + alpha * pj * pj;\n"
            f"        beta = (dn > {P}EPS_DEP) ? {P}sat(pj * alpha / dn) : {P}ZERO;\n"
            f"        alpha = (dn > {P}EPS_DEP) ? {P}sat(w->D[{j}] * alpha / dn) : alpha;\n"
            f"        w->D[{j}] = {P}sat(dn);\n{rows}    }}\n")
    return "".join(out)


def scan(nr: int) -> str:
    """The most-violated scan over the rows j = 0 … nr−1 written out, one comparison with the
    best so far per row: the larger side v = max(vhi, vlo) (the lower side only if strictly
    larger), taken if v > best.  The twin's two tests (upper side first, then the lower side
    against the updated best, a strictly larger violation wins) pick the same (row, side)."""
    return "".join(
        f"    if (!w->inw[{j}]) {{\n        vhi = -a[{j}] - dhi[{j}];\n"
        f"        vlo = dlo[{j}] + a[{j}];\n"
        "        lw = vlo > vhi;\n"
        "        vhi = lw ? vlo : vhi;\n"
        f"        if (vhi > best) {{ best = vhi; rb = {j}; sb = lw ? -1 : 1; }}\n    }}\n"
        for j in range(nr))


def back_solve(P: str, nz: int, n: str, x: str, init: str) -> str:
    """Lᵀ x = b written out for i = nz−1 … 0: x_i = sat(b_i − Σ_{k>i} L[k][i] x_k), entry i
    under ``if (n > i)``, each term under ``if (n > k)`` (the loop's terms, k = i+1 … n−1 in
    order); ``init`` is b_i with ``{i}`` for the index."""
    return "".join(
        f"    if ({n} > {i}) {{\n        acc = {init.format(i=i)};\n"
        + "".join(f"        if ({n} > {k}) {{ acc = acc - w->L[{k}][{i}] * {x}[{k}]; }}\n"
                  for k in range(i + 1, nz))
        + f"        {x}[{i}] = {P}sat(acc);\n    }}\n" for i in range(nz - 1, -1, -1))


def lam_solves(P: str, nz: int) -> dict[str, str]:
    """The two triangular solves of lam_star written out for i = 0 … nz−1 (each entry under
    ``if (n > i)``, each term of the back solve under ``if (n > k)``): the loops' terms in the
    loops' order (k = 0 … i−1 forward, k = i+1 … n−1 backward), so the same bits; and the
    back solves c = L⁻ᵀ l of lam_added (over the m entries before the appended one) and of
    null_step."""
    fwd = "".join(
        f"    if (n > {i}) {{\n"
        f"        acc = (w->wsd[{i}] > 0) ? -dhi[w->wr[{i}]] : dlo[w->wr[{i}]];\n"
        + "".join(f"        acc = acc - w->L[{i}][{k}] * x[{k}];\n" for k in range(i))
        + f"        x[{i}] = {P}sat(acc);\n    }}\n" for i in range(nz))
    return {"LAM_FWD": fwd, "LAM_BACK": back_solve(P, nz, "n", "x", "x[{i}]"),
            "ADDED_BACK": back_solve(P, nz - 1, "m", "c", "w->l[{i}]"),
            "NULL_BACK": back_solve(P, nz, "n", "c", "w->l[{i}]")}


def add_solve(P: str, nz: int) -> str:
    """The forward solve L y = ĝ of add_row written out for i = 0 … nz−1 (under ``if (n >
    i)``; terms k = 0 … i−1 in the loop's order), with y_i and l_i = y_i / D_i stored."""
    return "".join(
        f"    if (n > {i}) {{\n"
        f"        acc = {P}gram(w->wr[{i}], w->wsd[{i}], row, side);\n"
        + "".join(f"        acc = acc - w->L[{i}][{k}] * w->y[{k}];\n" for k in range(i))
        + f"        acc = {P}sat(acc);\n        w->y[{i}] = acc;\n"
        f"        w->l[{i}] = (w->D[{i}] > {P}EPS_DEP) ? {P}sat(acc / w->D[{i}]) : {P}ZERO;\n"
        "    }\n" for i in range(nz))


def guarded(nz: int, n: str, body: str, indent: str = "    ") -> str:
    """``for (i = 0; i < n; ++i) { body }`` written out for i = 0 … nz−1, each copy under
    ``if (n > i)`` (``{i}`` in ``body`` is the index): the loop's statements in its order."""
    return "".join(f"{indent}if ({n} > {i}) {{ {body.replace('{i}', str(i))} }}\n"
                   for i in range(nz))


def short_loops(P: str, nz: int) -> dict[str, str]:
    """The short loops over the working set written out (``guarded``): the dual step's ratio
    test and step, the μ = max(μ*, 0) copy, lam_added's step and
    add_row's pivot and new factor row."""
    ratio = (f"if (lam[{{i}}] < {P}ZERO) {{ den = w->mu[{{i}}] - lam[{{i}}]; "
             f"r = (den > {P}DEN_MIN) ? {P}clamp(w->mu[{{i}}] / den, {P}ZERO, {P}ONE) : "
             f"{P}ZERO; if (blk < 0 || r < amin || (r == amin && lam[{{i}}] < lam[blk])) "
             "{ blk = {i}; amin = r; } }")
    step = (f"m = w->mu[{{i}}] + amin * (lam[{{i}}] - w->mu[{{i}}]); "
            f"w->mu[{{i}}] = (m > {P}ZERO) ? {P}sat(m) : {P}ZERO;")
    return {
        "DS_RATIO": guarded(nz, "n", ratio),
        "DS_STEP": guarded(nz, "n", step),
        "MU_COPY": guarded(nz, "n", f"w->mu[{{i}}] = (lam[{{i}}] > {P}ZERO) ? lam[{{i}}] : "
                                     f"{P}ZERO;", "        "),
        "ADDED_STEP": guarded(nz - 1, "m", f"x[{{i}}] = {P}sat(w->mu[{{i}}] - t * c[{{i}}]);"),
        "ADD_DN": guarded(nz, "n", "dn = dn - w->l[{i}] * w->y[{i}];"),
        "ADD_COPY": guarded(nz, "n", "w->L[n][{i}] = w->l[{i}];"),
    }
