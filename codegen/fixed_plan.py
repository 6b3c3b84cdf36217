"""The fixed-point range plan: every Q format, shift and bound of a program under a config.

:func:`plan_fixed` chooses the formats (step 1 of the arithmetic contract in
:mod:`codegen.fixed`'s module doc) and verifies every int64 bound at plan time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .exceptions import FixedPointError, Int64OverflowRisk
from .fixed_core import _LIM, _MAX, FixedConfig, QFormat, round_shift
from .fixed_explicit import ExplicitPlan, plan_explicit
from .fixed_mul import MulPlan, plan_mul
from .fixed_step import StepPlan, plan_step
from .program import Affine, Assign, Clamp, Integrate, Loop, Mul, Program, QPSolve, Step

__all__ = [
    "FixedPlan",
    "AffinePlan",
    "TermPlan",
    "ClampPlan",
    "AssignPlan",
    "IntegratePlan",
    "FloatOpPlan",
    "plan_fixed",
]

@dataclass(frozen=True, eq=False)
class TermPlan:
    """One Affine term: ``coef`` raw ints (2-D matrix, or 1-D schedule) in ``coef_q``."""

    input: str
    coef: np.ndarray
    coef_q: QFormat
    in_q: QFormat
    pre_shift: int
    align_shift: int
    scheduled: bool
    coef_exp: int = 0  # block exponent: value = raw · 2^−(coef_q.frac + coef_exp)


@dataclass(frozen=True, eq=False)
class AffinePlan:
    uid: str
    out: str
    terms: tuple[TermPlan, ...]
    bias_acc: np.ndarray | None  # bias already aligned to the accumulator (raw ints, (n,1))
    bias_q: QFormat | None
    bias_raw: np.ndarray | None
    acc_q: QFormat
    out_q: QFormat
    store_shift: int  # Fa − Fout


@dataclass(frozen=True, eq=False)
class ClampPlan:
    uid: str
    out: str
    inp: str
    in_q: QFormat
    out_q: QFormat
    shift: int  # Fin − Fout
    lo: np.ndarray
    hi: np.ndarray


@dataclass(frozen=True, eq=False)
class AssignPlan:
    uid: str
    out: str
    inp: str
    in_q: QFormat
    out_q: QFormat
    shift: int


@dataclass(frozen=True, eq=False)
class IntegratePlan:
    uid: str
    state: str
    rate: str
    T_int: int
    T_q: QFormat
    rate_q: QFormat
    state_q: QFormat
    pre_shift: int
    shift: int  # Ft + Fr − d − Fs
    T_exp: int = 0  # block exponent: T = T_int · 2^−(T_q.frac + T_exp)


@dataclass(frozen=True, eq=False)
class FloatOpPlan:
    uid: str
    op: Any


@dataclass(frozen=True, eq=False)
class FixedPlan:
    """Everything the integer evaluator and the fixed-point C emitter need.

    ``formats``: signal → QFormat; ``domain``: signal → "fixed" | "float";
    ``ops``: the program's op tree with every primitive op replaced by its plan
    (Loops kept as ``("loop", uid, iters, body_plans)`` tuples); ``flat``: primitive plans in order.
    """

    program: Program
    config: FixedConfig
    formats: Mapping[str, QFormat]
    domain: Mapping[str, str]
    ops: tuple[Any, ...]
    flat: tuple[Any, ...]
    ranges: Mapping[str, float] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        """JSON-able summary (formats, shifts, raw constants) for emitters and reports."""
        def q(f: QFormat | None) -> Any:
            return None if f is None else {"word": f.word, "frac": f.frac, "signed": f.signed}

        ops = []
        for p in self.flat:
            d: dict[str, Any] = {"uid": p.uid, "kind": type(p).__name__}
            if isinstance(p, AffinePlan):
                d.update(out=p.out, acc_q=q(p.acc_q), out_q=q(p.out_q),
                         store_shift=p.store_shift,
                         bias_acc=None if p.bias_acc is None else p.bias_acc.ravel().tolist(),
                         terms=[{"input": t.input, "coef": t.coef.tolist(),
                                 "coef_q": q(t.coef_q), "in_q": q(t.in_q),
                                 "pre_shift": t.pre_shift, "align_shift": t.align_shift,
                                 "scheduled": t.scheduled, "coef_exp": t.coef_exp}
                                for t in p.terms])
            elif isinstance(p, ClampPlan):
                d.update(out=p.out, inp=p.inp, in_q=q(p.in_q), out_q=q(p.out_q), shift=p.shift,
                         lo=p.lo.ravel().tolist(), hi=p.hi.ravel().tolist())
            elif isinstance(p, AssignPlan):
                d.update(out=p.out, inp=p.inp, in_q=q(p.in_q), out_q=q(p.out_q), shift=p.shift)
            elif isinstance(p, IntegratePlan):
                d.update(state=p.state, rate=p.rate, T_int=p.T_int, T_q=q(p.T_q),
                         rate_q=q(p.rate_q), state_q=q(p.state_q), pre_shift=p.pre_shift,
                         shift=p.shift, T_exp=p.T_exp)
            elif isinstance(p, MulPlan):
                d.update(out=p.out, a=p.a, b=p.b, a_q=q(p.a_q), b_q=q(p.b_q), out_q=q(p.out_q),
                         pre_a=p.pre_a, pre_b=p.pre_b, shift=p.shift)
            elif isinstance(p, StepPlan):
                d.update(out=p.out, inp=p.inp, in_q=q(p.in_q), out_q=q(p.out_q),
                         threshold=p.threshold, t_raw=p.t_raw, one=p.one)
            elif isinstance(p, ExplicitPlan):
                d.update(out=p.out, inp=p.inp, in_q=q(p.in_q), out_q=q(p.out_q),
                         planes=int(p.plane_h.shape[0]), laws=p.n_laws, depth=p.depth,
                         coef_bits=p.coef_bits, table_bytes=p.table_bytes())
            else:
                d.update(float_op=type(p.op).__name__)
            ops.append(d)
        c = self.config
        return {
            "config": {"word": c.word, "signal_word": c.signal_word, "state_word": c.state_word,
                       "acc_word": c.acc_word, "io_word": c.io_word,
                       "coef_scaling": c.coef_scaling,
                       "rounding": c.rounding, "overflow": c.overflow,
                       "quantize_groups": None if c.quantize_groups is None
                       else sorted(c.quantize_groups)},
            "signals": {n: {"q": q(f), "domain": self.domain[n]}
                        for n, f in self.formats.items()},
            "ops": ops,
        }


def _const_q(M: np.ndarray, cfg: FixedConfig) -> tuple[np.ndarray, QFormat]:
    qf = QFormat.for_range(float(np.max(np.abs(M))), cfg.word, min_int_bits=cfg.min_int_bits)
    return qf.to_int(M, cfg.rounding, "saturate"), qf


def _norm_q(max_abs: float, word: int) -> tuple[QFormat, int]:
    """Normalised (block floating point) format of constants with max |value| ``max_abs``:
    integer bits from the value alone (no ``min_int_bits`` floor), returned as a valid QFormat
    (frac ≤ word) and a block exponent e ≥ 0, total fraction bits frac + e (module doc)."""
    if max_abs == 0.0:
        return QFormat.for_range(0.0, word), 0
    return _frac_q(word - (math.frexp(max_abs)[1] + 1), word)


def _frac_q(F: int, word: int) -> tuple[QFormat, int]:
    """Total fraction bits F as (QFormat(word, min(F, word)), block exponent F − frac)."""
    base = min(F, word)
    return QFormat(word, base), F - base


def _const_blocks(M: np.ndarray, cfg: FixedConfig,
                  in_loop: bool) -> list[tuple[np.ndarray, QFormat, int]]:
    """Coefficient blocks of one term: [(raw ints, format, block exponent)].

    "matrix" scaling: one block, :func:`_const_q`.  "element" scaling: outside Loops every
    non-zero coefficient gets its normalised format (:func:`_norm_q` of its own magnitude) and
    the coefficients sharing one format form one block (the other entries 0), so a term becomes
    one sub-term per distinct format; inside a Loop body, and for schedules, one normalised
    format per matrix.
    """
    if cfg.coef_scaling == "matrix":
        Mi, q = _const_q(M, cfg)
        return [(Mi, q, 0)]
    a = np.abs(M)
    if in_loop or M.ndim == 1 or not np.any(a):
        q, e = _norm_q(float(np.max(a)) if a.size else 0.0, cfg.word)
        return [(q.to_int(np.ldexp(M, e), cfg.rounding, "saturate"), q, e)]
    F = np.where(a > 0, cfg.word - (np.frexp(a)[1] + 1), np.iinfo(np.int64).min)
    out = []
    for f in sorted({int(v) for v in F[a > 0]}):
        q, e = _frac_q(f, cfg.word)
        Mb = np.where(F == f, M, 0.0)
        out.append((q.to_int(np.ldexp(Mb, e), cfg.rounding, "saturate"), q, e))
    return out


def _reduce(Mi: np.ndarray, cq: QFormat, in_q: QFormat, rounding: str,
            what: str) -> tuple[np.ndarray, QFormat, int]:
    """Keep every product row sum below 2^62 (module doc, step 1).

    While max_row Σ_j |M_ij| · 2^(Wx−1−d) ≥ 2^62, drop one bit from the wider factor: the
    coefficient (re-quantised at plan time to frac − 1 with the config's rounding) or the operand
    (run-time pre-shift d += 1).  Returns (coefficients, their format, d).
    """
    dc = d = 0
    M = Mi
    xb = in_q.max_abs_int.bit_length() - 1  # operand magnitude bits (2^(Wx−1))

    def rowsum(A: np.ndarray) -> int:
        a = np.abs(A.astype(object))
        return int(a.max()) if A.ndim == 1 else int(a.sum(axis=1).max())

    while rowsum(M) << max(xb - d, 0) >= _LIM:
        cbits = int(np.max(np.abs(M))).bit_length()
        if cbits > xb - d and cbits > 1:
            dc += 1
            M = round_shift(Mi, dc, rounding)
        elif xb - d > 0:
            d += 1
        else:
            raise Int64OverflowRisk(f"{what}: product cannot be kept below 2^62")
    if dc:
        if cq.word - dc < 2:
            raise Int64OverflowRisk(f"{what}: coefficient reduced below 2 bits")
        cq = QFormat(cq.word - dc, cq.frac - dc, cq.signed)
    return M.astype(np.int64), cq, d


def _signal_ranges(program: Program, ranges: Mapping[str, float] | None) -> dict[str, float]:
    """max |value| per signal: ``ranges`` first, then the program's declared ranges, then
    (a Mul's output) the product of its operands' ranges (:mod:`codegen.fixed_mul`); a Step's
    output at least 1 (its values are 0 and 1, also when a run never saw a 1)."""
    rng: dict[str, float] = {}
    muls: dict[str, tuple[str, str]] = {}
    steps = {f.op.out for f in program.flat() if isinstance(f.op, Step)}
    for f in program.flat():
        if isinstance(f.op, Mul):
            muls.setdefault(f.op.out, (f.op.a, f.op.b))
    for n in program.signals:
        v = None if ranges is None else ranges.get(n)
        if v is None:
            v = program.declared_range(n)
        if v is None and n in muls and all(x in rng for x in muls[n]):
            v = rng[muls[n][0]] * rng[muls[n][1]]
        if n in steps:  # 0 or 1: at least 1, whatever a run saw
            v = max(1.0, 0.0 if v is None else float(v))
        if v is None:
            raise FixedPointError(f"signal {n!r} has no range: pass ranges= (from a float run) "
                                  f"or declare max_abs")
        v = float(v)
        if not (math.isfinite(v) and v >= 0):
            raise FixedPointError(f"range of {n!r} must be finite ≥ 0, got {v}")
        rng[n] = v
    return rng


def _signal_formats(program: Program, cfg: FixedConfig,
                    rng: Mapping[str, float]) -> dict[str, QFormat]:
    """The Q format of every signal (state, signal or I/O word; ``margin_bits`` of headroom)."""
    formats: dict[str, QFormat] = {}
    io = set(program.input_names) | set(program.outputs)
    for n in program.signals:
        w = cfg.state_word if program.is_state(n) else cfg.signal_word
        if cfg.io_word is not None and n in io:
            w = cfg.io_word
        formats[n] = QFormat.for_range(rng[n] * 2.0**cfg.margin_bits, w)
    return formats


def _domains(program: Program, flat: Sequence[Any],
             is_fixed: Mapping[str, bool]) -> dict[str, str]:
    """"fixed" or "float" per signal (inputs float; others from their writers' groups)."""
    domain: dict[str, str] = {n: "float" for n in program.input_names}
    writers: dict[str, set[bool]] = {}
    for f in flat:
        for n in f.op.writes:
            writers.setdefault(n, set()).add(is_fixed[f.uid])
    for n in program.signals:
        if program.is_input(n):
            continue
        kinds = writers.get(n, {True})
        if len(kinds) > 1:
            raise FixedPointError(f"signal {n!r} is written by both fixed-point and float ops; "
                                  f"put its writers in the same group")
        domain[n] = "fixed" if kinds.pop() else "float"
    return domain


def _affine_terms(op: Affine, n_out: int, formats: Mapping[str, QFormat], cfg: FixedConfig,
                  in_loop: bool, where: str) -> tuple[list[tuple[Any, ...]], np.ndarray]:
    """Reduced coefficient blocks of every term and the per-row bound of their sum."""
    pre = []
    bound = np.zeros(n_out)
    for M, name in op.terms:
        in_q = formats[name]
        for Mi, cq, ce in _const_blocks(M, cfg, in_loop):
            Mi, cq, d = _reduce(Mi, cq, in_q, cfg.rounding, f"{where} term {name}")
            Mr = np.ldexp(Mi.astype(float), -(cq.frac + ce))
            xmax = math.ldexp(float(in_q.max_abs_int), -in_q.frac)
            if M.ndim == 1:
                bound += float(np.max(np.abs(Mr))) * xmax
                row = int(np.max(np.abs(Mi)))
            else:
                bound += np.abs(Mr).sum(axis=1) * xmax
                row = int(np.max(np.abs(Mi).sum(axis=1)))
            pre.append((Mi, cq, in_q, name, row, M.ndim == 1, d, ce))
    return pre, bound


def _plan_affine(uid: str, op: Affine, program: Program, formats: Mapping[str, QFormat],
                 cfg: FixedConfig, in_loop: bool, where: str) -> AffinePlan:
    """Accumulator format, alignment shifts and store shift of one fixed-point Affine op."""
    out_q = formats[op.out]
    pre, bound = _affine_terms(op, program.sizes[op.out], formats, cfg, in_loop, where)
    bias_raw = bias_q = None
    if op.bias is not None:
        bias_raw, bias_q = _const_q(op.bias, cfg)
        bound += np.abs(bias_q.to_float(bias_raw))[:, 0]
    acc_q = QFormat.for_range(float(np.max(bound)) if bound.size else 0.0, cfg.acc_word)
    # bits of the accumulator below every operand's LSB are always 0: drop them (same
    # value range, same results; smaller alignment shifts), not below the output's frac
    fine = [cq.frac + ce + in_q.frac - d for _, cq, in_q, _, _, _, d, ce in pre]
    if bias_q is not None:
        fine.append(bias_q.frac)
    drop = acc_q.frac - max(max(fine, default=acc_q.frac), min(acc_q.frac, out_q.frac))
    drop = min(drop, acc_q.word - 2)
    if drop > 0:
        acc_q = QFormat(acc_q.word - drop, acc_q.frac - drop)
    Fa = acc_q.frac
    terms = []
    total = 0
    for Mi, cq, in_q, name, row, sch, d, ce in pre:
        s = cq.frac + ce + in_q.frac - d - Fa
        tb = row * (in_q.max_abs_int >> d)
        tb = tb >> s if s >= 0 else tb << -s
        if tb >= _LIM:
            raise Int64OverflowRisk(f"{where} term {name}: aligned product ≥ 2^62")
        total += tb
        terms.append(TermPlan(name, Mi, cq, in_q, d, s, sch, ce))
    bias_acc = None
    if bias_raw is not None:
        bias_acc = round_shift(bias_raw, bias_q.frac - Fa, cfg.rounding)
        total += int(np.max(np.abs(bias_acc)))
    if total >= _MAX:
        raise Int64OverflowRisk(f"{where}: accumulator sum bound ≥ 2^63")
    sh = Fa - out_q.frac
    if -sh >= out_q.word:
        raise Int64OverflowRisk(f"{where}: store left shift {-sh} ≥ output word")
    return AffinePlan(uid, op.out, tuple(terms), bias_acc, bias_q, bias_raw, acc_q, out_q, sh)


def _plan_move(uid: str, op: Clamp | Assign, program: Program,
               formats: Mapping[str, QFormat], where: str) -> ClampPlan | AssignPlan:
    """Shift (and inward-rounded bounds) of one fixed-point Clamp or Assign op."""
    in_q, out_q = formats[op.inp], formats[op.out]
    sh = in_q.frac - out_q.frac
    if -sh >= out_q.word:
        raise Int64OverflowRisk(f"{where}: left shift {-sh} ≥ output word")
    if isinstance(op, Assign):
        return AssignPlan(uid, op.out, op.inp, in_q, out_q, sh)
    n = program.sizes[op.out]
    # bounds rounded inward: the represented limits never exceed the float limits
    lo = out_q.to_int(np.broadcast_to(op.lo, (n, 1)), "ceil", "saturate")
    hi = out_q.to_int(np.broadcast_to(op.hi, (n, 1)), "floor", "saturate")
    return ClampPlan(uid, op.out, op.inp, in_q, out_q, sh, lo, hi)


def _plan_integrate(uid: str, op: Integrate, formats: Mapping[str, QFormat], cfg: FixedConfig,
                    in_loop: bool, where: str) -> IntegratePlan:
    """Step format and shifts of one fixed-point Integrate op."""
    ((Ti, tq, te),) = _const_blocks(np.array([[op.T]]), cfg, in_loop)
    rq, sq = formats[op.rate], formats[op.state]
    Ti, tq, d = _reduce(Ti, tq, rq, cfg.rounding, f"{where} T·rate")
    Tint = int(Ti[0, 0])
    s = tq.frac + te + rq.frac - d - sq.frac
    ib = abs(Tint) * (rq.max_abs_int >> d)
    ib = ib >> s if s >= 0 else ib << -s
    if ib + sq.max_abs_int >= _MAX:
        raise Int64OverflowRisk(f"{where}: state + increment bound ≥ 2^63")
    return IntegratePlan(uid, op.state, op.rate, Tint, tq, rq, sq, d, s, te)


def _plan_op(f: Any, program: Program, formats: Mapping[str, QFormat], cfg: FixedConfig,
             is_fixed: Mapping[str, bool]) -> Any:
    """The plan of one flat op (a FloatOpPlan outside the quantised groups)."""
    op, uid = f.op, f.uid
    if not is_fixed[uid]:
        return FloatOpPlan(uid, op)
    where = f"op {uid} ({type(op).__name__} {op.label or ''})".rstrip()
    in_loop = f.loop is not None
    if isinstance(op, Affine):
        return _plan_affine(uid, op, program, formats, cfg, in_loop, where)
    if isinstance(op, (Clamp, Assign)):
        return _plan_move(uid, op, program, formats, where)
    if isinstance(op, Integrate):
        return _plan_integrate(uid, op, formats, cfg, in_loop, where)
    if isinstance(op, Mul):
        return plan_mul(uid, op.out, op.a, op.b, formats[op.a], formats[op.b],
                        formats[op.out], where)
    if isinstance(op, Step):
        return plan_step(uid, op.out, op.inp, op.threshold, formats[op.inp], formats[op.out],
                         where)
    if isinstance(op, QPSolve) and getattr(op.solver, "tree", None) is not None:
        return plan_explicit(uid, op, formats[op.p], formats[op.out], cfg)
    if isinstance(op, QPSolve):
        raise FixedPointError(f"{where}: a QP runs in fixed point as the explicit law "
                              f"(codegen.qp_embed.embed_qp 'explicit') or expanded "
                              f"(codegen.program.expand_qp)")
    raise FixedPointError(f"{where}: unknown op")  # pragma: no cover


def plan_fixed(program: Program, config: FixedConfig,
               ranges: Mapping[str, float] | None = None) -> FixedPlan:
    """Choose every Q format and shift of ``program`` under ``config`` (module doc).

    ``ranges``: max |value| per signal (e.g. ``run_float(...).ranges`` or
    ``FloatController(track_ranges=True).ranges()``); missing entries fall back to the
    program's declared ranges; a signal without any range raises FixedPointError.
    """
    cfg = config
    rng = _signal_ranges(program, ranges)
    formats = _signal_formats(program, cfg, rng)
    groups = cfg.quantize_groups
    flat = list(program.flat())
    is_fixed = {f.uid: (groups is None or f.group in groups) for f in flat}
    domain = _domains(program, flat, is_fixed)
    flat_plans: list[Any] = []
    by_uid = {f.uid: f for f in flat}

    def build(ops: Sequence[Any], prefix: str) -> tuple[Any, ...]:
        out = []
        for i, op in enumerate(ops):
            uid = f"{prefix}{i}"
            if isinstance(op, Loop):
                out.append(("loop", uid, op.iters, build(op.body, uid + ".")))
            else:
                p = _plan_op(by_uid[uid], program, formats, cfg, is_fixed)
                flat_plans.append(p)
                out.append(p)
        return tuple(out)

    tree = build(program.ops, "")
    return FixedPlan(program, cfg, formats, domain, tree, tuple(flat_plans), rng)
