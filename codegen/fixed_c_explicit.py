"""Integer C of the fixed-point explicit law (:class:`codegen.fixed_explicit.ExplicitPlan`).

Statement for statement :func:`codegen.fixed_explicit.explicit_fixed_step`: clip p onto the
box (status 1), walk the tree with one exact int64 inner product per node, then one affine law
limited to the rate box around u_prev (or hold u_prev: status 2), fit and limit u; the status
goes to ``s->qp_status``.  Tables are ``static const`` arrays of the narrowest type holding
their integers (planes and gains int32 at c-fixed16: the products are 32×32→64
multiply-accumulates, SMLAL on a Cortex-M4).
"""

from __future__ import annotations

import numpy as np

from .fixed_c_ops import _ctype, _Emit, _fit, _lit, _rshift, _sig
from .fixed_explicit import ExplicitPlan

__all__ = ["emit_explicit", "table_bytes", "STATUS_MEMBER"]

#: state member of the generated C holding the last explicit-law status
STATUS_MEMBER = ("    int32_t qp_status; /* explicit law: 0 ok, 1 outside the box (p clipped), "
                 "2 no region (u_prev held) */\n")


def _bits(a: np.ndarray) -> int:
    """Two's complement bits holding every entry of ``a``."""
    m = int(np.max(np.abs(a.astype(object)))) if a.size else 0
    return m.bit_length() + 1


def _index_type(n: int) -> str:
    return "int16_t" if n < (1 << 15) else "int32_t"


def _types(p: ExplicitPlan) -> dict[str, str]:
    nn = max(p.node_next.shape[0], p.n_laws + 1)
    return {"box": _ctype(p.in_q.word), "h": _ctype(_bits(p.plane_h)), "c": "int64_t",
            "k": _ctype(_bits(p.law_K)), "k0": "int64_t", "idx": _index_type(nn),
            "sh": "int8_t"}


def table_bytes(p: ExplicitPlan) -> int:
    """Bytes of the tables :func:`emit_explicit` writes."""
    size = {"int8_t": 1, "int16_t": 2, "int32_t": 4, "int64_t": 8}
    t = _types(p)
    n = {"box": p.lo.size + p.hi.size, "h": p.plane_h.size, "c": p.plane_c.size,
         "k": p.law_K.size, "k0": p.law_k.size,
         "idx": p.node_plane.size + p.node_next.size, "sh": p.law_shift.size}
    return sum(size[t[k]] * v for k, v in n.items())


def _tables(e: _Emit, p: ExplicitPlan) -> dict[str, str]:
    t = _types(p)
    w = f"op {p.uid}: explicit law"
    return {
        "lo": e.const(t["box"], p.lo, f"{w}: box lower bounds of {p.inp} in {p.in_q}"),
        "hi": e.const(t["box"], p.hi, f"{w}: box upper bounds of {p.inp} in {p.in_q}"),
        "h": e.const(t["h"], p.plane_h, f"{w}: node hyperplanes h, {p.coef_bits} significant "
                                        "bits per row, row-major"),
        "c": e.const(t["c"], p.plane_c, f"{w}: thresholds floor(c 2^(F_q + Fp))"),
        "np": e.const(t["idx"], p.node_plane, f"{w}: node -> hyperplane"),
        "nx": e.const(t["idx"], p.node_next, f"{w}: node -> children (< 0: leaf -law-1)"),
        "k": e.const(t["k"], p.law_K, f"{w}: law gains, row-major"),
        "k0": e.const(t["k0"], p.law_k, f"{w}: law offsets"),
        "sh": e.const(t["sh"], p.law_shift, f"{w}: law store shifts F_l + Fp - Fu"),
    }


def emit_explicit(e: _Emit, p: ExplicitPlan, ind: str, overflow: str) -> None:
    """Append the C of one explicit-law op to ``e`` (indent ``ind``)."""
    n = p.lo.size
    k = _tables(e, p)
    pt = _ctype(p.in_q.word)
    ot = _ctype(p.out_q.word)
    law_v = f"sbw_rshr(a, (int){k['sh']}[law])"  # shifts ≥ 1 (checked by the plan)
    hold = _rshift(f"(int64_t)pc[{p.i_uprev}]", p.hold_shift)
    head = (f"op {p.uid}: {p.out} = explicit law of {p.inp} ({p.in_q} -> {p.out_q}), "
            f"{p.plane_h.shape[0]} planes, {p.n_laws} laws, depth {p.depth}")
    e.code.append(f"""{ind}{{ /* {head} */
{ind}    {pt} pc[{n}];
{ind}    int code = {p.root}, d, law, st = 0;
{ind}    int64_t a, up;
{ind}    for (i = 0; i < {n}; ++i) {{
{ind}        {pt} v = {_sig(p.inp)}[i];
{ind}        if (v < {k['lo']}[i]) {{ v = {k['lo']}[i]; st = 1; }}
{ind}        else if (v > {k['hi']}[i]) {{ v = {k['hi']}[i]; st = 1; }}
{ind}        pc[i] = v;
{ind}    }}
{ind}    for (d = 0; d < {p.depth} && code >= 0; ++d) {{
{ind}        int q = {k['np']}[code];
{ind}        a = 0;
{ind}        for (i = 0; i < {n}; ++i) a += (int64_t){k['h']}[q * {n} + i] * (int64_t)pc[i];
{ind}        code = {k['nx']}[2 * code + (a <= {k['c']}[q] ? 0 : 1)];
{ind}    }}
{ind}    law = -code - 1;
{ind}    up = {hold};
{ind}    if (law < 0 || law >= {p.n_laws}) {{  /* code >= 0: depth exhausted */
{ind}        st = 2;
{ind}        a = up;
{ind}    }} else {{
{ind}        a = {k['k0']}[law];
{ind}        for (i = 0; i < {n}; ++i) a += (int64_t){k['k']}[law * {n} + i] * (int64_t)pc[i];
{ind}        a = {law_v};
{ind}        if (a < up + {_lit(p.du_lo, 'int64_t')}) a = up + {_lit(p.du_lo, 'int64_t')};
{ind}        if (a > up + {_lit(p.du_hi, 'int64_t')}) a = up + {_lit(p.du_hi, 'int64_t')};
{ind}    }}
{ind}    a = {_fit('a', p.out_q, overflow)};
{ind}    if (a < {_lit(p.u_lo, 'int64_t')}) a = {_lit(p.u_lo, 'int64_t')};
{ind}    if (a > {_lit(p.u_hi, 'int64_t')}) a = {_lit(p.u_hi, 'int64_t')};
{ind}    {_sig(p.out)}[0] = ({ot})a;
{ind}    s->qp_status = st;
{ind}}}
""")
