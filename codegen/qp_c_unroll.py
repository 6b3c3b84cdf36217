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


def acc_a(P: str, nr: int) -> str:
    """a += y_i Ĝ[r_i, :] written out over the nr rows (one statement per row, as the loop)."""
    return "".join(f"        a[{j}] = a[{j}] + yi * g[{j}];\n" for j in range(nr))


def scan(nr: int) -> str:
    """The most-violated scan over the rows j = 0 … nr−1 written out (same tests, same order:
    the upper side before the lower side, a strictly larger violation wins)."""
    return "".join(
        f"    if (!w->inw[{j}]) {{\n        vhi = -a[{j}] - dhi[{j}];\n"
        f"        vlo = dlo[{j}] + a[{j}];\n"
        f"        if (vhi > best) {{ best = vhi; rb = {j}; sb = 1; }}\n"
        f"        if (vlo > best) {{ best = vlo; rb = {j}; sb = -1; }}\n    }}\n"
        for j in range(nr))
