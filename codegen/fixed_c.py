"""Integer-only C99 for a controller program, bit-exact with :class:`codegen.fixed.FixedController`.

:func:`emit_fixed_c` writes a self-checking output directory (like
:func:`codegen.build.emit_float_c`, atomically): ``sbw_ctrl.h`` (the stable API),
``sbw_ctrl.c`` (init + step: integers only), ``sbw_io.c`` (``sbw_from_double`` /
``sbw_to_double``, the only floating point, kept out of the step's translation unit),
``sbw_golden.c/.h`` (integer inputs and the integer outputs of the Python evaluator on the
*same* :class:`~codegen.fixed.FixedPlan`), ``test_main.c`` (golden harness, exact comparison;
on the host it also replays "y r …" rows from a file or stdin), ``startup_m4.c`` +
``mps2_an386.ld``, ``sbw_meta.json`` (channels and their Q formats, :mod:`codegen.meta`) and a
``Makefile`` (``make test`` = host + address/undefined sanitizer build,
``make mcu-test`` = Cortex-M4 (no FPU, ``-mfloat-abi=soft``) under qemu ``-M mps2-an386``,
``make size``).

Targets and their configurations (:func:`target_config`)
--------------------------------------------------------
``c-fixed16``: ``FixedConfig(16, signal_word=32, state_word=32, acc_word=62, io_word=16,
coef_scaling="element")`` -- what one would put on a Cortex-M4 (a 32-bit core with a
32×32→64 MAC, SMLAL): 16-bit coefficients in flash (``int16_t`` tables, each coefficient with
its own normalised block exponent outside the QP loop, :mod:`codegen.fixed`), 16-bit I/O words
(``sbw_real`` = ``int16_t``), 32-bit internal signals and states, 62-bit accumulators (held in
``int64_t``).  The earlier all-16-bit datapath (``FixedConfig(16, signal_word=16)``, one I/O
format) was bit-exact but useless: max |u − u_float| = 1.45 V on a 300-step golden-input
sequence of the δ-MPC FTC (sbw2, T = 0.01, 40 QP iterations, restart 10; |u| ≤ 2.5 V), of
which ~0.35 V came from per-matrix 16-bit coefficients (the τ_a column of the QP's Gp, ~1e-3
next to entries ~1, kept 7 significant bits) and the rest from 16-bit internal signals (the
QP parameter vector p mixes angles with τ_a's 400 N·m) and the shared I/O format.  This
configuration: 6.9e-3 V on the same sequence, 5.7e-3 … 2.2e-2 V over five golden-input seeds
(floor rounding: its bias accumulates in the states and the dual iteration);
``target_config("c-fixed16", rounding="around")`` gives 2.3e-3 … 3.6e-3 V for ~33 % more
Cortex-M4 instructions (61.7 k vs 46.5 k per step; coefficient rounding alone is not it).
``c-fixed32``: ``FixedConfig(32, signal_word=32)`` -- 32-bit coefficients and signals
(``sbw_real`` = ``int32_t``), states and accumulators at 62 bits (held in ``int64_t``);
3.2e-5 V on that sequence, ≤ 6.8e-5 V over the five seeds (per-element scaling measured no
better there).
Any other :class:`~codegen.fixed.FixedConfig` is accepted (rounding, overflow, margin, …) as long
as every input/output format fits ``sbw_real`` and every op runs in integers
(``quantize_groups`` covers the whole program: no floating point in the step).

I/O Q formats (one per channel)
-------------------------------
Every input and output has its own Q format (from its own range: y, r 0.8 rad → s16.14, τ_a
400 N·m → s16.5, u → s16.12 at c-fixed16), and the C step takes and returns raw integers of
those formats, exactly as the evaluator holds them.  ``sbw_ctrl.h`` lists the channels
(input channels: the y entries, then the r entries = the other inputs in program order, r and
τ_a for the δ-MPC; output channels: the entries of u) with ``SBW_IN_WORD_k``/``SBW_IN_FRAC_k``,
``SBW_OUT_WORD_k``/``SBW_OUT_FRAC_k``, and ``sbw_io.c`` converts per channel:
``sbw_in_from_double(ch, v)`` quantises like :func:`codegen.fixed.quantize_int` (config
rounding and overflow; NaN → 0, ±inf saturate), ``sbw_out_to_double(ch, v)`` is exact; the
issue's one-argument ``sbw_from_double(v)`` / ``sbw_to_double(v)`` remain, as input channel 0
(y) and output channel 0 (u).  So ``sbw_out_to_double(0, step(sbw_in_from_double(k, ·)…))``
equals ``FixedController.step`` on the same doubles (what ``sbw-design step`` runs).  The
harness replays rows "y r [tau]" (a row of two numbers has tau = 0).  (Before: all channels
shared one format set by τ_a's range: angle LSB 2^-5 rad at 16 bits.)

Arithmetic (the contract of :mod:`codegen.fixed`, written without undefined behaviour)
--------------------------------------------------------------------------------------
Every intermediate is an ``int64_t`` whose bound the plan has verified (products and row sums
< 2^62, other values < 2^63), so no signed overflow.  ``floor_shift(v, k)`` is
``v >= 0 ? v >> k : ~(~v >> k)`` (never a right shift of a negative value); exact left shifts
(negative shift counts of the contract) are multiplications by the constant 2^k; two's
complement wrap goes through ``uint64_t`` (defined modulo 2^64); ``around`` takes the remainder
from the ``uint64_t`` bits.  Signals are stored in the narrowest of int16/int32/int64 holding
their word.  An Affine computes all rows into a local int64 accumulator before storing (it may
write one of its own inputs).  Products: term matrices with at most ``UNROLL_NNZ`` non-zeros
are unrolled over their non-zeros (the δ-MPC's 10×10 dual Hessian included: measured 34 k → 22 k
host instructions per step at 20 QP iterations, +1.3 KiB flash), denser ones are row loops over a
``static const`` table;
a pre-shifted operand (``pre_shift`` > 0) is shifted once into a local buffer of the narrowest
type that holds it (int32 when it fits, so the Cortex-M4 multiplies with SMLAL).

Cheap wins (same integers; δ-MPC FTC, 40 QP iterations, restart 10, per step, host callgrind
-O2 / Cortex-M4 qemu -icount -Os / M4 flash of sbw_ctrl.o + sbw_io.o): unrolled coefficients are
C literals (``LITERAL_COEFS``: no table load per product; the QP's ±identity terms fold into
shifts); an Affine whose terms are all elementwise (schedules, diagonal matrices: the QP's
w = (1+β)y − βy_old and y = t − s) is one fused loop (``FUSE_ELEMENTWISE``); a saturating
Clamp clamps the exact shifted value directly (its bounds lie inside the output format, so the
saturation is implied); the plan drops accumulator bits below every operand's LSB (smaller
alignment shifts, :mod:`codegen.fixed`); saturation to int32 is one 64-bit add and compare
(``sbw_sat32``).  c-fixed16 (new config): 43.5 k / 69.8 k → 35.0 k / 46.5 k instructions,
5.96 → 5.19 kB flash; c-fixed32: 44.7 k / 76.3 k → 37.6 k / 52.2 k, 6.60 → 5.87 kB.  M4 -O2
instead of -Os: 44.3 k, 5.8 kB (not taken).  Still above the issue's 20 000: 40 iterations of
the 10-row dual (4 000 48-bit MACs, SMLAL) plus ~30 saturating 64-bit stores per iteration;
``int32`` products are not possible with 32-bit signals and 16-bit coefficients (48-bit
products), and 16-bit QP signals cost the accuracy (1.0 V, module doc above).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import write_directory
from .build import golden_inputs, template
from .exceptions import FixedPointError, ProgramError
from .fixed import (
    AffinePlan,
    AssignPlan,
    ClampPlan,
    FixedConfig,
    FixedController,
    FixedPlan,
    FloatOpPlan,
    IntegratePlan,
    QFormat,
    plan_fixed,
)
from .floateval import FloatController
from .meta import META_FILE, dump, fixed_meta
from .program import Program, QPSolve, expand_qp

__all__ = ["TARGETS", "UNROLL_NNZ", "RANGE_STEPS", "RANGE_SEED", "target_config",
           "fill_ranges", "fixed_c_plan", "emit_fixed_c", "golden_fixed", "FixedGolden"]

#: target -> width of sbw_real (bits)
TARGETS = {"c-fixed16": 16, "c-fixed32": 32}
#: term matrices with at most this many non-zeros are unrolled
UNROLL_NNZ = 128
#: unrolled coefficients are C literals (not a table): no load per product, and powers of two
#: (the QP's identity terms) become shifts
LITERAL_COEFS = True
#: elementwise Affines (schedules, diagonal terms) are one fused loop (module doc)
FUSE_ELEMENTWISE = True
#: signals without a given or declared range get the max |value| of a float run over
#: ``golden_inputs(program, RANGE_STEPS, RANGE_SEED)`` (deterministic, so the CLI's ``step``
#: reproduces the plan)
RANGE_STEPS = 500
RANGE_SEED = 20260101
#: keyword arguments of the targets' FixedConfig (module doc)
_TARGET_CONFIGS: dict[str, dict[str, Any]] = {
    "c-fixed16": {"word": 16, "signal_word": 32, "state_word": 32, "acc_word": 62,
                  "io_word": 16, "coef_scaling": "element"},
    "c-fixed32": {"word": 32, "signal_word": 32},
}
_TEMPLATES = {"test_main.c": "fixed_test_main.c", "startup_m4.c": "startup_m4.c",
              "mps2_an386.ld": "mps2_an386.ld"}


def target_config(target: str, **kw: Any) -> FixedConfig:
    """The FixedConfig of a target (module doc); ``kw`` overrides (rounding, overflow, …)."""
    if target not in TARGETS:
        raise ProgramError(f"fixed_c: target must be one of {', '.join(TARGETS)}, "
                           f"got {target!r}")
    return FixedConfig(**{**_TARGET_CONFIGS[target], **kw})


def fill_ranges(program: Program, ranges: Mapping[str, float] | None) -> dict[str, float]:
    """max |value| of every signal: ``ranges`` entry, else the declared range, else a float run
    of the (expanded) program over ``golden_inputs(program, RANGE_STEPS, RANGE_SEED)``."""
    given = dict(ranges or {})
    out: dict[str, float] = {}
    missing = []
    for n in program.signals:
        v = given.get(n)
        if v is None:
            v = program.declared_range(n)
        if v is None:
            missing.append(n)
        else:
            out[n] = float(v)
    if missing:
        fc = FloatController(program, track_ranges=True)
        seq = golden_inputs(program, RANGE_STEPS, RANGE_SEED)
        for k in range(RANGE_STEPS):
            fc.step(**{x: seq[x][k] for x in program.input_names})
        fr = fc.ranges()
        for n in missing:
            out[n] = float(fr[n])
    return out


def _io_names(program: Program) -> list[str]:
    return list(program.input_names) + [o for o in program.outputs
                                        if o not in program.input_names]


def fixed_c_plan(program: Program, config: FixedConfig | None,
                 ranges: Mapping[str, float] | None, target: str = "c-fixed16",
                 qp_iters: int | None = None) -> FixedPlan:
    """The plan :func:`emit_fixed_c` emits (QP expanded, ranges filled, per-channel I/O).

    ``config`` None → :func:`target_config`. Raises FixedPointError when the I/O formats do not
    fit ``sbw_real`` or some op would run in float.
    """
    if target not in TARGETS:
        raise ProgramError(f"fixed_c: target must be one of {', '.join(TARGETS)}, "
                           f"got {target!r}")
    cfg = target_config(target) if config is None else config
    if not isinstance(cfg, FixedConfig):
        raise FixedPointError(f"fixed_c: config must be a FixedConfig, got {cfg!r}")
    if any(isinstance(op, QPSolve) for op in program.ops):
        program = expand_qp(program, iters=qp_iters)
    if "y" not in program.input_names:
        raise ProgramError("fixed_c: the program needs an input named 'y'")
    plan = plan_fixed(program, cfg, fill_ranges(program, ranges))
    width = TARGETS[target]
    wide = [f"{n}={plan.formats[n]}" for n in _io_names(program) if plan.formats[n].word > width]
    if wide:
        raise FixedPointError(
            f"fixed_c: {target}: I/O format(s) {', '.join(wide)} wider than the {width}-bit "
            f"sbw_real; use io_word (or signal_word) ≤ {width} "
            f"(e.g. codegen.fixed_c.target_config({target!r}))")
    floats = [p.uid for p in plan.flat if isinstance(p, FloatOpPlan)]
    if floats:
        raise FixedPointError(f"fixed_c: ops {', '.join(floats)} would run in floating point; "
                              "the C step is integer-only (quantize_groups must cover them)")
    return plan


# --------------------------------------------------------------------------------------------
# C text helpers
# --------------------------------------------------------------------------------------------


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


def _rshift(expr: str, k: int) -> str:
    """round_shift(expr, k) with the config's mode (k may be ≤ 0: exact left shift)."""
    if k == 0:
        return expr
    if k < 0:
        return f"({expr}) * {_p2(-k)}"
    return f"sbw_rshr({expr}, {k})"


def _fshift(expr: str, k: int) -> str:
    if k == 0:
        return expr
    if k < 0:
        return f"({expr}) * {_p2(-k)}"
    return f"sbw_fshr({expr}, {k})"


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
        for b, cmp, what, skip in ((lo, "<", "lower", p.out_q.min_int),
                                   (hi, ">", "upper", p.out_q.max_int)):
            if not direct and np.all(b == skip):  # at the format's extreme: v is inside
                continue
            bs = (_lit(b[0], "int64_t") if np.all(b == b[0]) else
                  e.const(bt, b, f"op {p.uid}: {what} bounds in {p.out_q}") + "[i]")
            c.append(f"{ind}    if (v {cmp} {bs}) v = {bs};\n")
    c.append(f"{ind}    {_sig(p.out)}[i] = ({ot})v;\n{ind}}}\n")


def _emit_integrate(e: _Emit, p: IntegratePlan, ind: str) -> None:
    prog, ovf = e.plan.program, e.plan.config.overflow
    n = prog.sizes[p.state]
    st = _ctype(p.state_q.word)
    r = _fshift(f"(int64_t){_sig(p.rate)}[i]", p.pre_shift)
    inc = _rshift(f"{_lit(p.T_int, 'int64_t')} * {r}", p.shift)
    e.code.append(
        f"{ind}/* op {p.uid}: {p.state} += T*{p.rate}, T = {p.T_int} in {p.T_q}, rate "
        f"{p.rate_q} >> {p.pre_shift}, state {p.state_q} */\n"
        f"{ind}for (i = 0; i < {n}; ++i) {{\n"
        f"{ind}    int64_t inc = {inc};\n"
        f"{ind}    {_sig(p.state)}[i] = ({st}){_fit(f'(int64_t){_sig(p.state)}[i] + inc', p.state_q, ovf)};\n"  # noqa: E501
        f"{ind}}}\n")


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
        else:  # pragma: no cover - fixed_c_plan refuses float ops
            raise FixedPointError(f"fixed_c: cannot emit {p!r}")


def _loop_depth(ops: tuple[Any, ...]) -> int:
    d = 0
    for p in ops:
        if isinstance(p, tuple):
            d = max(d, 1 + _loop_depth(p[3]))
    return d


def _io_split(program: Program) -> tuple[list[str], list[str]]:
    return ([n for n in program.input_names if n == "y"],
            [n for n in program.input_names if n != "y"])


def _channels(plan: FixedPlan) -> tuple[list[tuple[str, QFormat]], list[tuple[str, QFormat]]]:
    """(label, Q format) of every input channel (y entries, then r entries in program order)
    and every output channel (the entries of the outputs)."""
    prog = plan.program
    ys, rs = _io_split(prog)

    def chans(names: list[str]) -> list[tuple[str, QFormat]]:
        return [(f"{n}[{i}]", plan.formats[n]) for n in names for i in range(prog.sizes[n])]
    return chans(ys + rs), chans(list(prog.outputs))


def _sources(plan: FixedPlan, target: str) -> dict[str, str]:
    prog, cfg = plan.program, plan.config
    width = TARGETS[target]
    real = f"int{width}_t"
    ys, rs = _io_split(prog)
    in_ch, out_ch = _channels(plan)
    n_y = sum(prog.sizes[n] for n in ys)
    n_r = sum(prog.sizes[n] for n in rs)
    n_u = sum(prog.sizes[n] for n in prog.outputs)
    e = _Emit(plan, [], [])
    _emit_ops(e, plan.ops, 0, None)
    depth = _loop_depth(plan.ops)
    members = []
    for n in prog.signals:
        q = plan.formats[n]
        kind = "state" if prog.is_state(n) else "input" if prog.is_input(n) else "temporary"
        members.append(f"    {_ctype(q.word)} v_{n}[{prog.sizes[n]}]; /* {kind}, {q} */\n")
    r_doc = ", ".join(f"{n}[{prog.sizes[n]}]" for n in rs) or "(none)"
    h = f"""/* sbw_ctrl.h -- generated by codegen.fixed_c (target {target});
 * controller "{prog.name}", T = {prog.T!r} s, {prog.operator} realisation.  Do not edit.
 *
 * Integer-only realisation, bit-exact with codegen.fixed.FixedController on the same plan:
 *   word {cfg.word} (coefficients), signals {cfg.signal_word}, states {cfg.state_word},
 *   accumulators {cfg.acc_word} bits; rounding "{cfg.rounding}", overflow "{cfg.overflow}".
 * Stable API, identical for every target:
 *   sbw_ctrl_init(s)           reset to the declared initial states
 *   sbw_ctrl_step(s, y, r, u)  one controller step; returns 0
 *     y : SBW_NY = {n_y} measured output(s): y [rad] (front-wheel angle)
 *     r : SBW_NR = {n_r} reference inputs, in this order: {r_doc}
 *     u : SBW_NU = {n_u} output(s): {", ".join(prog.outputs)} [V]
 *   every y, r, u value is a raw integer of its channel's Q format (value = raw * 2^-frac):
@CHANNELS@ *   sbw_in_from_double(ch, v) / sbw_out_to_double(ch, v) convert channel ch (input
 *   channels: y then r entries, as in sbw_ctrl_step; rounding "{cfg.rounding}", overflow
 *   "{cfg.overflow}"; NaN -> 0, +-inf saturate; a bad ch gives 0); the issue's one-argument
 *   sbw_from_double(v) / sbw_to_double(v) are input channel 0 (y) and output channel 0 (u).
 * No heap, no recursion, no floating point in init/step, bounded loops.
 */
#ifndef SBW_CTRL_H
#define SBW_CTRL_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {{
#endif

typedef {real} sbw_real;

#define SBW_NY {n_y}
#define SBW_NR {n_r}
#define SBW_NU {n_u}
#define SBW_NIN (SBW_NY + SBW_NR)
@CHMACROS@
typedef struct {{
{"".join(members)}}} sbw_ctrl_state;

void     sbw_ctrl_init(sbw_ctrl_state *s);
int      sbw_ctrl_step(sbw_ctrl_state *s, const sbw_real *y, const sbw_real *r, sbw_real *u);
sbw_real sbw_from_double(double v);   /* input channel 0 (y) */
double   sbw_to_double(sbw_real v);   /* output channel 0 (u) */
sbw_real sbw_in_from_double(int ch, double v);
double   sbw_out_to_double(int ch, sbw_real v);

#ifdef __cplusplus
}}
#endif

#endif /* SBW_CTRL_H */
"""
    h = h.replace("@CHANNELS@", "".join(
        f" *     {kind} {i}: {lab} {q}\n" for kind, chans in (("in ", in_ch), ("out", out_ch))
        for i, (lab, q) in enumerate(chans)))
    h = h.replace("@CHMACROS@", "".join(
        f"#define SBW_{kind}_WORD_{i} {q.word}\n#define SBW_{kind}_FRAC_{i} {q.frac}\n"
        for kind, chans in (("IN", in_ch), ("OUT", out_ch)) for i, (_, q) in enumerate(chans)))
    init = []
    for st in prog.states:
        q = plan.formats[st.name]
        raw = q.to_int(st.init, cfg.rounding, "saturate").reshape(-1)
        for i, v in enumerate(raw):
            if v:
                init.append(f"    s->v_{st.name}[{i}] = {_lit(v, _ctype(q.word))};\n")
    io_in = []
    pos = 0
    for n in ys:
        io_in.append(f"    for (i = 0; i < {prog.sizes[n]}; ++i) {_sig(n)}[i] = "
                     f"({_ctype(plan.formats[n].word)})y[{pos} + i];\n")
        pos += prog.sizes[n]
    pos = 0
    for n in rs:
        io_in.append(f"    for (i = 0; i < {prog.sizes[n]}; ++i) {_sig(n)}[i] = "
                     f"({_ctype(plan.formats[n].word)})r[{pos} + i];\n")
        pos += prog.sizes[n]
    io_out = []
    pos = 0
    for o in prog.outputs:
        io_out.append(f"    for (i = 0; i < {prog.sizes[o]}; ++i) u[{pos} + i] = "
                      f"(sbw_real){_sig(o)}[i];\n")
        pos += prog.sizes[o]
    kdecl = "".join(f"    int k{d};\n" for d in range(depth))
    helpers = _HELPERS.replace("@ROUNDING@", cfg.rounding).replace("@RSHR@",
                                                                    _RSHR[cfg.rounding])
    c = (f"""/* sbw_ctrl.c -- generated by codegen.fixed_c (target {target});
 * controller "{prog.name}".
 * Integer-only C99 from the codegen.fixed plan (arithmetic contract: codegen/fixed.py module
 * docstring).  Every intermediate is int64_t with a bound verified at plan time.  Do not edit.
 */
#include <string.h>
#include "sbw_ctrl.h"
""" + helpers + "\n" + "".join(e.consts) + """
void sbw_ctrl_init(sbw_ctrl_state *s)
{
    memset(s, 0, sizeof *s);
""" + "".join(init) + """}

int sbw_ctrl_step(sbw_ctrl_state *s, const sbw_real *y, const sbw_real *r, sbw_real *u)
{
    int i""" + (", j" if e.uses_j else "") + """;
""" + kdecl + "".join(io_in) + "".join(e.code) + "".join(io_out)
        + "    return 0;\n}\n")
    rnd = {"floor": "floor(x)", "ceil": "ceil(x)", "trunc": "trunc(x)", "fix": "trunc(x)",
           "around": "sbw_round_even(x)"}[cfg.rounding]
    if cfg.overflow == "saturate":
        ovf = ("    if (r >= hi + 1.0) return (sbw_real)hi;\n"
               "    if (r < lo) return (sbw_real)lo;\n"
               "    return (sbw_real)r;\n")
    else:
        ovf = ("    if (isinf(x)) return (sbw_real)(x > 0 ? hi : lo);\n"
               "    r = fmod(r, m);\n"
               "    if (r < 0.0) r += m;\n"
               "    if (r >= hi + 1.0) r -= m;\n"
               "    return (sbw_real)r;\n")
    round_even = ("" if cfg.rounding != "around" else
                  "static double sbw_round_even(double x)\n{\n    double f = floor(x), d = x - f;\n"
                  "    if (d > 0.5) return f + 1.0;\n    if (d < 0.5) return f;\n"
                  "    return fmod(f, 2.0) == 0.0 ? f : f + 1.0;\n}\n\n")

    def tab(name: str, vals: list[int]) -> str:
        return f"static const int {name}[{len(vals)}] = {{{', '.join(map(str, vals))}}};\n"
    chans = "".join(f" *   {kind} {i}: {lab} {q}\n" for kind, cs in (("in ", in_ch),
                                                                   ("out", out_ch))
                    for i, (lab, q) in enumerate(cs))
    io = f"""/* sbw_io.c -- generated by codegen.fixed_c (target {target}): conversions
 * between double and the Q format of each I/O channel (codegen.fixed.quantize_int:
 * rounding "{cfg.rounding}", overflow "{cfg.overflow}"; NaN -> 0, +-inf saturate):
{chans} * Not used by sbw_ctrl_step. */
#include <math.h>
#include "sbw_ctrl.h"

""" + tab("sbw_in_word", [q.word for _, q in in_ch]) \
        + tab("sbw_in_frac", [q.frac for _, q in in_ch]) \
        + tab("sbw_out_frac", [q.frac for _, q in out_ch]) + f"""
{round_even}/* quantize_int(v, word, frac) into sbw_real (word <= its width) */
static sbw_real sbw_quantize(double v, int word, int frac)
{{
    double x, r, m = ldexp(1.0, word), hi = ldexp(1.0, word - 1) - 1.0, lo = -ldexp(1.0, word - 1);
    (void)m;
    if (isnan(v)) return 0;
    x = ldexp(v, frac);
    r = {rnd};
{ovf}}}

sbw_real sbw_in_from_double(int ch, double v)
{{
    if (ch < 0 || ch >= SBW_NIN) return 0;
    return sbw_quantize(v, sbw_in_word[ch], sbw_in_frac[ch]);
}}

double sbw_out_to_double(int ch, sbw_real v)
{{
    if (ch < 0 || ch >= SBW_NU) return 0.0;
    return ldexp((double)v, -sbw_out_frac[ch]);
}}

sbw_real sbw_from_double(double v)
{{
    return sbw_in_from_double(0, v);
}}

double sbw_to_double(sbw_real v)
{{
    return sbw_out_to_double(0, v);
}}
"""
    return {"sbw_ctrl.h": h, "sbw_ctrl.c": c, "sbw_io.c": io}


# --------------------------------------------------------------------------------------------
# golden vectors
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FixedGolden:
    """Raw I/O integers of a golden run: y (N, NY), r (N, NR), u (N, NU)."""

    y: np.ndarray
    r: np.ndarray
    u: np.ndarray


def golden_fixed(plan: FixedPlan, seq: Mapping[str, np.ndarray]) -> FixedGolden:
    """Quantise ``seq`` (name -> (N, size) doubles) into its channel format and run the evaluator.

    The evaluator is fed the represented values of the raw inputs, which it quantises back to
    the same integers (exact), so the C gets exactly the evaluator's inputs.
    """
    prog, cfg = plan.program, plan.config
    names = prog.input_names
    fm = plan.formats
    raw = {n: fm[n].to_int(np.asarray(seq[n], dtype=float), cfg.rounding, cfg.overflow)
           for n in names}
    N = next(iter(raw.values())).shape[0]
    fc = FixedController(plan)
    outs = []
    for k in range(N):
        res = fc.step_raw(**{n: fm[n].to_float(raw[n][k]) for n in names})
        res = res if isinstance(res, tuple) else (res,)
        outs.append(np.concatenate([np.asarray(o, dtype=np.int64).reshape(-1) for o in res]))
    ys, rs = _io_split(prog)
    y = np.hstack([raw[n].reshape(N, -1) for n in ys])
    r = np.hstack([raw[n].reshape(N, -1) for n in rs]) if rs else np.zeros((N, 1), np.int64)
    return FixedGolden(y, r, np.array(outs, dtype=np.int64))


def _golden_files(g: FixedGolden, target: str, real: str) -> tuple[str, str]:
    n = g.y.shape[0]
    h = (f"/* sbw_golden.h -- golden vectors from codegen.fixed.FixedController (bit-true), "
         f"target {target}: raw I/O integers, compared exactly. */\n"
         "#ifndef SBW_GOLDEN_H\n#define SBW_GOLDEN_H\n#include \"sbw_ctrl.h\"\n"
         f"#define SBW_GOLDEN_N {n}\n#define SBW_TARGET \"{target}\"\n"
         "extern const sbw_real sbw_golden_y[];\nextern const sbw_real sbw_golden_r[];\n"
         "extern const sbw_real sbw_golden_u[];\n#endif\n")

    def arr(name: str, a: np.ndarray) -> str:
        return _table(real, name, a, 12).replace("static const", "const")

    c = ("/* sbw_golden.c -- per step: inputs y, r (other inputs in program order) and the "
         "evaluator's outputs u, raw integers of the I/O Q format. */\n"
         "#include \"sbw_golden.h\"\n" + arr("sbw_golden_y", g.y) + arr("sbw_golden_r", g.r)
         + arr("sbw_golden_u", g.u))
    return h, c


# --------------------------------------------------------------------------------------------
# output directory
# --------------------------------------------------------------------------------------------


def emit_fixed_c(program: Program, config: FixedConfig | None,
                 ranges: Mapping[str, float] | None, out_dir: str | os.PathLike[str],
                 target: str = "c-fixed16", n_vectors: int = 200, seed: int = 0,
                 qp_iters: int | None = None) -> Path:
    """Write the fixed-point C output directory for ``target``; returns its path.

    ``config`` None → :func:`target_config` (target); ``ranges`` (max |value| per signal, e.g.
    ``run_float(...).ranges``) may be partial or None (:func:`fill_ranges`); a QPSolve is
    expanded with ``qp_iters``.  The plan is :func:`fixed_c_plan`; golden vectors are
    ``n_vectors`` steps of ``golden_inputs(program, n_vectors, seed)`` through the evaluator.
    """
    if int(n_vectors) != n_vectors or n_vectors < 1:
        raise ProgramError(f"emit_fixed_c: n_vectors must be an integer ≥ 1, got {n_vectors!r}")
    plan = fixed_c_plan(program, config, ranges, target, qp_iters)
    files = _sources(plan, target)
    seq = golden_inputs(plan.program, int(n_vectors), seed)
    g = golden_fixed(plan, seq)
    real = f"int{TARGETS[target]}_t"
    files["sbw_golden.h"], files["sbw_golden.c"] = _golden_files(g, target, real)
    for dst, src in _TEMPLATES.items():
        files[dst] = template(src)
    files["Makefile"] = template("fixed_Makefile.in").replace("@TARGET@", target)
    files[META_FILE] = dump(fixed_meta(plan.program, target, real, dict(plan.formats)))
    return write_directory(files, out_dir)
