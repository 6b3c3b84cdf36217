"""C text of the fixed-point ops: integer helpers, Affine/Clamp/Assign/Integrate/Mul/Step
emitters.

The arithmetic is the contract of :mod:`codegen.fixed` (bit-exact with
:class:`codegen.fixed.FixedController`); :mod:`codegen.fixed_c` assembles the files.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exceptions import FixedPointError
from .fixed_core import QFormat
from .fixed_explicit import ExplicitPlan
from .fixed_mul import MulPlan
from .fixed_plan import AffinePlan, AssignPlan, ClampPlan, FixedPlan, IntegratePlan
from .fixed_step import StepPlan

__all__ = ["UNROLL_NNZ", "LITERAL_COEFS", "FUSE_ELEMENTWISE"]

#: term matrices with at most this many non-zeros are unrolled
UNROLL_NNZ = 128
#: unrolled coefficients are C literals (not a table): no load per product, and powers of two
#: (the QP's identity terms) become shifts
LITERAL_COEFS = True
#: elementwise Affines (schedules, diagonal terms) are one fused loop (module doc)
FUSE_ELEMENTWISE = True

def _ctype(word: int) -> str:
    return "int16_t" if word <= 16 else "int32_t" if word <= 32 else "int64_t"


def _lit(v: int, ctype: str) -> str:
    v = int(v)
    if ctype == "int64_t":
        if v == -(1 << 63):
            return "(-INT64_C(9223372036854775807) - 1)"
        return f"INT64_C({v})"
    if ctype == "int32_t" and v == -(1 << 31):
        return "(-2147483647 - 1)"
    return str(v)


def _table(ctype: str, name: str, vals: Any, per_line: int = 8) -> str:
    vals = [int(v) for v in np.asarray(vals).reshape(-1)] or [0]
    lines = ["    " + ", ".join(_lit(v, ctype) for v in vals[i:i + per_line])
             for i in range(0, len(vals), per_line)]
    return f"static const {ctype} {name}[{len(vals)}] = {{\n" + ",\n".join(lines) + "\n};\n"


def _p2(k: int) -> str:
    return f"((int64_t)1 << {k})"


def _shift_call(expr: str, k: int, fn: str) -> str:
    """``fn(expr, k)`` for k > 0, ``expr`` for k = 0, an exact left shift (a product) for k < 0."""
    if k == 0:
        return expr
    if k < 0:
        return f"({expr}) * {_p2(-k)}"
    return f"{fn}({expr}, {k})"


def _rshift(expr: str, k: int) -> str:
    """round_shift(expr, k) with the config's mode (k may be ≤ 0: exact left shift)."""
    return _shift_call(expr, k, "sbw_rshr")


def _fshift(expr: str, k: int) -> str:
    """floor_shift(expr, k) (k may be ≤ 0: exact left shift)."""
    return _shift_call(expr, k, "sbw_fshr")


def _fit(expr: str, q: QFormat, overflow: str) -> str:
    if overflow == "saturate" and q.signed and q.word == 32:
        return f"sbw_sat32({expr})"
    if overflow == "saturate":
        return f"sbw_sat({expr}, {_lit(q.min_int, 'int64_t')}, {_lit(q.max_int, 'int64_t')})"
    return f"sbw_wrap({expr}, {q.word})"


def _store(expr: str, sh: int, q: QFormat, overflow: str) -> str:
    """fit(round_shift(v, sh), q) as FixedController._store (left shifts tested before)."""
    if sh >= 0:
        return _fit(_rshift(expr, sh), q, overflow)
    ls = -sh
    if overflow == "saturate":
        hi = q.max_int >> ls
        lo = -((-q.min_int) >> ls)
        return (f"sbw_satl({expr}, {_lit(lo, 'int64_t')}, {_lit(hi, 'int64_t')}, "
                f"{_lit(q.min_int, 'int64_t')}, {_lit(q.max_int, 'int64_t')}, {_p2(ls)})")
    return f"sbw_wrap({expr}, {q.word - ls}) * {_p2(ls)}"


_HELPERS = r"""
/* floor(v / 2^k), k >= 0, without shifting a negative value */
static inline int64_t sbw_fshr(int64_t v, int k)
{
    if (k >= 63) return v < 0 ? -1 : 0;
    return v >= 0 ? (v >> k) : ~((~v) >> k);
}

/* round(v / 2^k), k > 0, rounding mode "@ROUNDING@" (codegen.fixed.round_shift) */
static inline int64_t sbw_rshr(int64_t v, int k)
{
@RSHR@
}

static inline int64_t sbw_sat(int64_t v, int64_t lo, int64_t hi)
{
    return v > hi ? hi : (v < lo ? lo : v);
}

/* saturate v to the int32_t range (one 64-bit add and compare in the common case).  The
 * in-range result is rebuilt from t (the compiler folds it back to v) so that an interval
 * analysis sees it inside the int32_t range, and the caller's (int32_t) cast is exact. */
static inline int64_t sbw_sat32(int64_t v)
{
    uint64_t t = (uint64_t)v + UINT64_C(0x80000000);
    if (t > UINT64_C(0xFFFFFFFF))
        return v < 0 ? -INT64_C(2147483648) : INT64_C(2147483647);
    return (int64_t)t - INT64_C(0x80000000);
}

/* saturate the exact value v * p (p = 2^ls) into [mn, mx]: v is tested against [lo, hi] */
static inline int64_t sbw_satl(int64_t v, int64_t lo, int64_t hi, int64_t mn, int64_t mx, int64_t p)
{
    return v > hi ? mx : (v < lo ? mn : v * p);
}

/* two's complement wrap of v into w bits (1 <= w <= 62) */
static inline int64_t sbw_wrap(int64_t v, int w)
{
    uint64_t m = ((uint64_t)1 << w) - 1u, h = (uint64_t)1 << (w - 1), u = (uint64_t)v & m;
    return u >= h ? (int64_t)(u - h) - (int64_t)h : (int64_t)u;
}
"""

_RSHR = {
    "floor": "    return sbw_fshr(v, k);",
    "ceil": "    return -sbw_fshr(-v, k);",
    "trunc": "    return v < 0 ? -sbw_fshr(-v, k) : sbw_fshr(v, k);",
    "fix": "    return v < 0 ? -sbw_fshr(-v, k) : sbw_fshr(v, k);",
    "around": """    /* ties to even, no branches: rem + (q odd) > half  <=>  rem > half, or
     * a tie (rem == half) with q odd */
    uint64_t rem, half;
    int64_t q;
    if (k > 62) return 0;
    q = sbw_fshr(v, k);
    rem = (uint64_t)v & (((uint64_t)1 << k) - 1u);
    half = (uint64_t)1 << (k - 1);
    return q + (int64_t)(rem + ((uint64_t)q & 1u) > half);""",
}


@dataclass
class _Emit:
    plan: FixedPlan
    consts: list[str]
    code: list[str]
    n_const: int = 0
    #: some emitted loop uses the inner index j (it is declared only then: no unused variable)
    uses_j: bool = False

    def const(self, ctype: str, vals: Any, what: str) -> str:
        name = f"sbw_k{self.n_const}"
        self.n_const += 1
        self.consts.append(f"/* {what} */\n" + _table(ctype, name, vals))
        return name


def _sig(name: str) -> str:
    return f"s->v_{name}"


def _acc_bound(p: AffinePlan) -> int:
    """Integer bound of |Σ a_i + b| (before fit): when it is ≤ the accumulator's max_int the
    fit is the identity and is left out of the C (the result is the same integer)."""
    total = 0 if p.bias_acc is None else int(np.max(np.abs(p.bias_acc)))
    for t in p.terms:
        xm = t.in_q.max_abs_int
        if t.pre_shift:
            xm = max(1, xm >> t.pre_shift)
        a = np.abs(np.asarray(t.coef).astype(object))
        row = int(a.max()) if t.scheduled else int(a.sum(axis=1).max())
        pb = row * xm
        s = t.align_shift
        total += -(-pb >> s) if s > 0 else pb << -s  # ceil for s > 0: floor of a negative
    return total


def _coef(v: int) -> str:
    """A coefficient as a C literal (int64_t): the compiler folds powers of two into shifts."""
    return f"(int64_t){v}" if abs(v) < (1 << 31) else _lit(v, "int64_t")


def _elementwise(p: AffinePlan, n: int, sizes: Mapping[str, int]) -> bool:
    """Every term reads only entry i of its input for output entry i (schedules, diagonal
    matrices): the op is one fused loop over i (it may then also write one of its inputs)."""
    for t in p.terms:
        if t.scheduled:
            continue
        M = np.asarray(t.coef)
        if M.shape != (n, n) or sizes[t.input] != n or np.count_nonzero(M - np.diag(np.diag(M))):
            return False
    return True


def _emit_fused(e: _Emit, p: AffinePlan, ind: str, kvar: str | None) -> None:
    """An elementwise Affine as one loop: a = bias + Σ terms, fit, store (module doc)."""
    prog, ovf = e.plan.program, e.plan.config.overflow
    n = prog.sizes[p.out]
    c = e.code
    c.append(f"{ind}/* op {p.uid}: {p.out} = elementwise affine, acc {p.acc_q}, out {p.out_q} */\n"
             f"{ind}for (i = 0; i < {n}; ++i) {{\n")
    if p.bias_acc is not None:
        b = p.bias_acc.reshape(-1)
        bs = (_lit(b[0], "int64_t") if np.all(b == b[0]) else
              e.const("int64_t", b, f"op {p.uid}: bias aligned to acc {p.acc_q}") + "[i]")
        c.append(f"{ind}    int64_t a = {bs};\n")
    else:
        c.append(f"{ind}    int64_t a = 0;\n")
    for ti, t in enumerate(p.terms):
        x = _fshift(f"(int64_t){_sig(t.input)}[i]", t.pre_shift)
        what = (f"op {p.uid} term {ti}: coefficients of {t.input} in {t.coef_q}"
                f"{f' x 2^-{t.coef_exp}' if t.coef_exp else ''}, operand {t.in_q} >> "
                f"{t.pre_shift}, align >> {t.align_shift}")
        ct = _ctype(t.coef_q.word)
        if t.scheduled:
            k = e.const(ct, t.coef, what + " (schedule)") + f"[{kvar}]"
            k = f"(int64_t){k}"
        else:
            d = np.diag(np.asarray(t.coef, dtype=np.int64))
            if not np.any(d):
                continue
            k = (_coef(int(d[0])) if np.all(d == d[0]) else
                 "(int64_t)" + e.const(ct, d, what + ", diagonal") + "[i]")
        c.append(f"{ind}    a += {_fshift(f'{k} * {x}', t.align_shift)};\n")
    ot = _ctype(p.out_q.word)
    if _acc_bound(p) > p.acc_q.max_int:
        c.append(f"{ind}    a = {_fit('a', p.acc_q, ovf)};\n")
    c.append(f"{ind}    {_sig(p.out)}[i] = ({ot}){_store('a', p.store_shift, p.out_q, ovf)};\n"
             f"{ind}}}\n")


def _emit_affine(e: _Emit, p: AffinePlan, ind: str, kvar: str | None) -> None:
    prog, ovf = e.plan.program, e.plan.config.overflow
    n = prog.sizes[p.out]
    if FUSE_ELEMENTWISE and _elementwise(p, n, prog.sizes):
        _emit_fused(e, p, ind, kvar)
        return
    c = e.code
    c.append(f"{ind}{{ /* op {p.uid}: {p.out} = affine, acc {p.acc_q}, out {p.out_q} */\n")
    c.append(f"{ind}    int64_t acc[{n}];\n")
    if p.bias_acc is not None:
        b = e.const("int64_t", p.bias_acc, f"op {p.uid}: bias aligned to acc {p.acc_q}")
        c.append(f"{ind}    for (i = 0; i < {n}; ++i) acc[i] = {b}[i];\n")
    else:
        c.append(f"{ind}    for (i = 0; i < {n}; ++i) acc[i] = 0;\n")
    for ti, t in enumerate(p.terms):
        ni = prog.sizes[t.input]
        src = _sig(t.input)
        xs = src
        if t.pre_shift:
            xt = _ctype(t.in_q.word - t.pre_shift)
            xs = f"xs{ti}"
            e.uses_j = True
            c.append(f"{ind}    {{\n{ind}    {xt} {xs}[{ni}];\n"
                     f"{ind}    for (j = 0; j < {ni}; ++j) {xs}[j] = ({xt})"
                     f"sbw_fshr({src}[j], {t.pre_shift});\n")
        ct = _ctype(t.coef_q.word)
        what = (f"op {p.uid} term {ti}: coefficients of {t.input} in {t.coef_q}"
                f"{f' x 2^-{t.coef_exp}' if t.coef_exp else ''}, operand {t.in_q} >> "
                f"{t.pre_shift}, align >> {t.align_shift}")
        if t.scheduled:
            k = e.const(ct, t.coef, what + " (schedule)")
            c.append(f"{ind}    for (i = 0; i < {n}; ++i) acc[i] += "
                     + _fshift(f"(int64_t){k}[{kvar}] * (int64_t){xs}[i]", t.align_shift)
                     + ";\n")
        else:
            M = np.asarray(t.coef, dtype=np.int64)
            nnz = int(np.count_nonzero(M))
            if nnz <= UNROLL_NNZ:
                rows, cols = np.nonzero(M)
                vals = M[rows, cols]
                if LITERAL_COEFS:
                    e.code.append(f"{ind}    /* {what}: literals */\n")
                    kv = [_coef(int(v)) for v in vals]
                else:
                    k = e.const(ct, vals, what + f", non-zeros of {M.shape[0]}x{M.shape[1]}")
                    kv = [f"(int64_t){k}[{m}]" for m in range(nnz)]
                for i in range(n):
                    idx = [m for m in range(nnz) if rows[m] == i]
                    if not idx:
                        continue
                    terms = " + ".join(f"{kv[m]} * (int64_t){xs}[{cols[m]}]" for m in idx)
                    expr = terms if len(idx) == 1 else f"({terms})"
                    c.append(f"{ind}    acc[{i}] += {_fshift(expr, t.align_shift)};\n")
            else:
                k = e.const(ct, M, what + f", dense {M.shape[0]}x{M.shape[1]}")
                e.uses_j = True
                c.append(f"{ind}    for (i = 0; i < {n}; ++i) {{\n"
                         f"{ind}        int64_t pr = 0;\n"
                         f"{ind}        for (j = 0; j < {ni}; ++j) pr += (int64_t){k}"
                         f"[i * {ni} + j] * (int64_t){xs}[j];\n"
                         f"{ind}        acc[i] += {_fshift('pr', t.align_shift)};\n"
                         f"{ind}    }}\n")
        if t.pre_shift:
            c.append(f"{ind}    }}\n")
    ot = _ctype(p.out_q.word)
    a = "acc[i]" if _acc_bound(p) <= p.acc_q.max_int else _fit("acc[i]", p.acc_q, ovf)
    c.append(f"{ind}    for (i = 0; i < {n}; ++i) {{\n"
             f"{ind}        int64_t a = {a};\n"
             f"{ind}        {_sig(p.out)}[i] = ({ot}){_store('a', p.store_shift, p.out_q, ovf)};\n"
             f"{ind}    }}\n{ind}}}\n")


def _emit_copy(e: _Emit, p: ClampPlan | AssignPlan, ind: str) -> None:
    prog, ovf = e.plan.program, e.plan.config.overflow
    n = prog.sizes[p.out]
    ot = _ctype(p.out_q.word)
    v = f"(int64_t){_sig(p.inp)}[i]"
    # saturate + clamp onto [lo, hi] ⊆ the output format = the clamp of the exact shifted
    # value alone (lo, hi are quantised into the format), when that value fits int64
    direct = (isinstance(p, ClampPlan) and ovf == "saturate"
              and p.in_q.word - 1 + max(-p.shift, 0) <= 62)
    if direct:
        v = _rshift(v, p.shift)
    elif not (p.shift == 0 and p.in_q.word <= p.out_q.word):  # else the store is the identity
        v = _store(v, p.shift, p.out_q, ovf)
    c = e.code
    kind = "clamp" if isinstance(p, ClampPlan) else "assign"
    c.append(f"{ind}/* op {p.uid}: {p.out} = {kind}({p.inp}), {p.in_q} -> {p.out_q} */\n"
             f"{ind}for (i = 0; i < {n}; ++i) {{\n{ind}    int64_t v = {v};\n")
    if isinstance(p, ClampPlan):
        lo = np.broadcast_to(p.lo, (n, 1)).reshape(-1)
        hi = np.broadcast_to(p.hi, (n, 1)).reshape(-1)
        bt = _ctype(p.out_q.word)
        # v is inside the output format (stored, or copied unshifted from a format inside it):
        # a bound at the format's extreme cannot bind (and would be dead code)
        inside = not direct or (p.shift == 0 and p.in_q.word <= p.out_q.word)
        for b, cmp, what, skip in ((lo, "<", "lower", p.out_q.min_int),
                                   (hi, ">", "upper", p.out_q.max_int)):
            if inside and np.all(b == skip):
                continue
            bs = (_lit(b[0], "int64_t") if np.all(b == b[0]) else
                  e.const(bt, b, f"op {p.uid}: {what} bounds in {p.out_q}") + "[i]")
            c.append(f"{ind}    if (v {cmp} {bs}) v = {bs};\n")
    c.append(f"{ind}    {_sig(p.out)}[i] = ({ot})v;\n{ind}}}\n")


def _entrywise(ind: str, comment: str, n: int, tmp: str, expr: str, store: str) -> str:
    """``for i < n: int64_t tmp = expr; store;`` under a comment (Integrate, Mul)."""
    return (f"{ind}/* {comment} */\n{ind}for (i = 0; i < {n}; ++i) {{\n"
            f"{ind}    int64_t {tmp} = {expr};\n{ind}    {store};\n{ind}}}\n")


def _emit_integrate(e: _Emit, p: IntegratePlan, ind: str) -> None:
    prog, ovf = e.plan.program, e.plan.config.overflow
    st = _ctype(p.state_q.word)
    r = _fshift(f"(int64_t){_sig(p.rate)}[i]", p.pre_shift)
    inc = _rshift(f"{_lit(p.T_int, 'int64_t')} * {r}", p.shift)
    fit = _fit(f"(int64_t){_sig(p.state)}[i] + inc", p.state_q, ovf)
    e.code.append(_entrywise(
        ind, f"op {p.uid}: {p.state} += T*{p.rate}, T = {p.T_int} in {p.T_q}, rate "
        f"{p.rate_q} >> {p.pre_shift}, state {p.state_q}", prog.sizes[p.state], "inc", inc,
        f"{_sig(p.state)}[i] = ({st}){fit}"))


def _emit_mul(e: _Emit, p: MulPlan, ind: str) -> None:
    """out[i] = store(fshr(a[i], da) · fshr(b[i], db)) (:mod:`codegen.fixed_mul`); a (1,1)
    operand is read at index 0.  Entry i reads only entry i (or 0): out may alias a or b."""
    prog, ovf = e.plan.program, e.plan.config.overflow
    ix = {x: "0" if prog.sizes[x] == 1 else "i" for x in (p.a, p.b)}
    a = _fshift(f"(int64_t){_sig(p.a)}[{ix[p.a]}]", p.pre_a)
    b = _fshift(f"(int64_t){_sig(p.b)}[{ix[p.b]}]", p.pre_b)
    e.code.append(_entrywise(
        ind, f"op {p.uid}: {p.out} = {p.a} * {p.b}, {p.a_q} >> {p.pre_a} x {p.b_q} >> "
        f"{p.pre_b} -> {p.out_q}", prog.sizes[p.out], "pr", f"({a}) * ({b})",
        f"{_sig(p.out)}[i] = ({_ctype(p.out_q.word)}){_store('pr', p.shift, p.out_q, ovf)}"))


def _emit_step(e: _Emit, p: StepPlan, ind: str) -> None:
    """out[i] = inp[i] >= t_raw ? 2^Fo : 0 (:mod:`codegen.fixed_step`; t_raw = ⌈t 2^Fi⌉)."""
    n = e.plan.program.sizes[p.out]
    e.code.append(
        f"{ind}/* op {p.uid}: {p.out} = ({p.inp} >= {p.threshold!r}), threshold "
        f"ceil-quantised into {p.in_q} */\n{ind}for (i = 0; i < {n}; ++i) {{\n"
        f"{ind}    {_sig(p.out)}[i] = ({_ctype(p.out_q.word)})(((int64_t){_sig(p.inp)}[i] >= "
        f"{_lit(p.t_raw, 'int64_t')}) ? {p.one} : 0);\n{ind}}}\n")


def _emit_ops(e: _Emit, ops: tuple[Any, ...], depth: int, kvar: str | None) -> None:
    ind = "    " * (depth + 1)
    for p in ops:
        if isinstance(p, tuple):
            _, uid, iters, body = p
            kv = f"k{depth}"
            e.code.append(f"{ind}/* loop {uid}: {iters} iterations */\n"
                          f"{ind}for ({kv} = 0; {kv} < {iters}; ++{kv}) {{\n")
            _emit_ops(e, body, depth + 1, kv)
            e.code.append(f"{ind}}}\n")
        elif isinstance(p, AffinePlan):
            _emit_affine(e, p, ind, kvar)
        elif isinstance(p, (ClampPlan, AssignPlan)):
            _emit_copy(e, p, ind)
        elif isinstance(p, IntegratePlan):
            _emit_integrate(e, p, ind)
        elif isinstance(p, MulPlan):
            _emit_mul(e, p, ind)
        elif isinstance(p, StepPlan):
            _emit_step(e, p, ind)
        elif isinstance(p, ExplicitPlan):
            from .fixed_c_explicit import emit_explicit

            emit_explicit(e, p, ind, e.plan.config.overflow)
        else:  # pragma: no cover - fixed_c_plan refuses float ops
            raise FixedPointError(f"fixed_c: cannot emit {p!r}")


def _loop_depth(ops: tuple[Any, ...]) -> int:
    d = 0
    for p in ops:
        if isinstance(p, tuple):
            d = max(d, 1 + _loop_depth(p[3]))
    return d
