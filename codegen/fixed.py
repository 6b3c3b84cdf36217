"""Fixed-point core: fxpmath-compatible quantiser, Q formats and a bit-true integer evaluator.

Quantiser (thesis §5.4 word-length protocol)
----------------------------------------------------------------
``quantize(x, word, frac, signed, rounding, overflow)`` returns the represented values of
x in two's complement Q(word, frac), with fxpmath's semantics (fxpmath 0.4.10
``Fxp.set_val``): raw = R(x · 2^frac) with R one of

    trunc, fix : toward zero          floor : toward −∞          ceil : toward +∞
    around     : to nearest, ties to even (numpy ``around``)

then overflow ``saturate`` (clip raw to [−2^(w−1), 2^(w−1)−1], or [0, 2^w−1] unsigned) or
``wrap`` (raw mod 2^w into the same range); value = raw · 2^−frac.  Valid formats: 2 ≤ word ≤ 64
(unsigned ≤ 63), −256 ≤ frac ≤ word.  Known fxpmath deviations we do *not* copy: at word = 64
fxpmath takes an object path that skips rounding (always truncates), and it does the same for a
whole array as soon as one element has |x| ≥ 2^64; with ``wrap`` it mangles values with
|x·2^frac| ≥ 2^63.  NaN is refused; ±inf saturates (refused with ``wrap``).

``QFormat.for_range(max_abs, word)`` is the per-matrix scaling of the protocol: integer bits
I = ⌊log₂ max_abs⌋ + 1 + 1 (sign), at least ``min_int_bits`` (default 1: the sign), and
frac = word − I.  This equals the protocol's I = max(0, ⌈log₂ max|v|⌉) + 1 except at exact powers of
two, where one more integer bit is taken so that the extreme value is representable.

Integer evaluator: the arithmetic contract (what the fixed-point C emitter must replicate)
------------------------------------------------------------------------------------------
All integers are held in int64 and every bound below is verified when the plan is built
(:class:`Int64OverflowRisk` otherwise): products and matrix-row sums stay below 2^62, every other
intermediate value (accumulator sums, shifted values, state + increment) below 2^63.
Notation: a value with Q format (W, F) is the integer v meaning v · 2^−F.

``floor_shift(v, k)`` (k ≥ 0) is ⌊v / 2^k⌋ (an arithmetic right shift; in C write
``v >= 0 ? v >> k : ~(~v >> k)`` to avoid implementation-defined shifts of negative values);
``round_shift(v, k, mode)`` rounds v / 2^k with the configured mode (floor as above; ceil =
−⌊−v/2^k⌋; trunc/fix = toward zero; around = nearest, ties to even); for k < 0 both are the exact
left shift v · 2^−k.  ``fit(v, W)`` brings v into [−2^(W−1), 2^(W−1)−1]: saturate (clip) or wrap
(two's complement modulo 2^W), per ``overflow``; every out-of-range event is counted.

Constants.  ``coef_scaling = "matrix"`` (default, the thesis protocol): every coefficient
matrix, bias, schedule and Integrate T is quantised on its own with ``QFormat.for_range(max|M|,
W)`` (W = ``word``), rounding mode of the config, saturate.  ``coef_scaling = "element"`` (block
floating point, for the C targets): every non-zero coefficient m of a term *outside* a Loop gets
the normalised total fraction F = W − (⌊log₂|m|⌋ + 2) (for_range's integer bits from |m| alone,
no ``min_int_bits`` floor, so F may exceed W: small entries keep W significant bits); the
entries of one term sharing one F form one block, and the term is planned as one sub-term per
block (same input, the other entries 0: exact), in the order of increasing F; Integrate T is
one such element; a term inside a Loop body and a schedule get one normalised F from their
max |M|; biases stay per matrix.  A block is stored as raw W-bit integers in the valid format
Q(W, min(F, W)) with a *block exponent* e = F − min(F, W) ≥ 0 (``TermPlan.coef_exp``,
``IntegratePlan.T_exp``; 0 for "matrix"): value = raw · 2^−(frac + e), and every shift below
uses the total frac + e.  Clamp bounds are quantised into the format of the Clamp's output,
rounded inward (lower bound ceil, upper bound floor, whatever the config's rounding) so a
clamped value never exceeds the float limit (±inf → the format's extremes).

Signals.  Every signal has a format Q(Ws, Fs) from its range m: ``for_range(m · 2^margin_bits,
Ws)``, Ws = ``state_word`` for states, ``signal_word`` for inputs and temporaries, except that
the program's inputs and outputs take ``io_word`` when it is given (e.g. 16-bit I/O words with
32-bit internal signals).

Affine ``out = Σ_i M_i x_i + b`` (accumulator Q(Wa, Fa), Wa = ``acc_word``):
  1. int64 budget: if max_row Σ_j |M_ij| · 2^(Wx−1) ≥ 2^62 (only when W + Wx ≳ 62), bits are
     dropped one at a time from the wider factor until it holds: from the coefficients at plan
     time (re-quantised, frac − 1, config rounding; the plan holds the reduced integers and
     format) or from the operand at run time, x'_i = floor_shift(x_i, d_i) (``pre_shift``);
     so 64-bit configurations multiply two ~31-bit factors, like a 32×32→64 MAC;
  2. product p_i = M_i x'_i: exact integer matrix–vector product (frac Fm_i + Fx_i − d_i,
     Fm_i the coefficients' total fraction bits frac + e, e the block exponent);
     a schedule term is β_k · x'_i elementwise;
  3. alignment a_i = floor_shift(p_i, Fm_i + Fx_i − d_i − Fa) (products enter the accumulator
     truncated to its LSB, like a DSP keeping the high part of a product);
  4. acc = fit(Σ_i a_i + b_a, Wa), b_a = round_shift(b_int, Fb − Fa, mode) (counted: acc_overflow);
     Fa = Wa − I_a with I_a from the worst-case bound B = max_row Σ_i Σ_j |M_ij| X_j + |b|,
     X_j = 2^(Wx−1−Fx) the largest magnitude of x's format: the accumulator cannot overflow
     while its operands are in range; then, when Fa exceeds the finest operand fraction
     F* = max(max_i(Fm_i + Fx_i − d_i), Fb), Fa and Wa are both lowered by
     Fa − max(F*, min(Fa, Fout)) bits (the dropped bits would always be 0: same value range,
     same results, smaller alignment shifts in C);
  5. store out = fit(round_shift(acc, Fa − Fout, mode), Wout) (counted: store_overflow); when
     Fa < Fout the left shift is done after saturating/wrapping acc to the Wout − (Fout − Fa)
     bit range, which equals fitting the exact shifted value (and cannot overflow int64).
Clamp ``out = min(max(inp, lo), hi)``: v = fit(round_shift(inp, Fin − Fout, mode), Wout)
  (store_overflow), then min/max with the integer bounds (counted: clamp_active).
Assign ``out ← inp``: v = fit(round_shift(inp, Fin − Fout, mode), Wout) (store_overflow).
Integrate ``s ← s + T·r``: r' = floor_shift(r, d) (T_int and d as in step 1);
  inc = round_shift(T_int · r', Ft + Fr − d − Fs, mode) (Ft: T's total fraction bits);
  counted ``underflow`` per element where inc = 0 but r ≠ 0; s = fit(s + inc, Ws) (store_overflow).
Inputs and float→fixed boundaries: quantize into the signal's format (mode of the config,
  saturate/wrap; counted: input_overflow).  Fixed→float boundaries: v · 2^−F (exact below 2^53).

Mixed precision: ``quantize_groups`` selects which op groups run in integers; the other ops run
in float64.  A signal written by both kinds of ops is refused (FixedPointError).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .exceptions import FixedPointError, InputsError, Int64OverflowRisk
from .floateval import as_input_sequence, loop_closure
from .program import Affine, Assign, Clamp, Integrate, Loop, Program

__all__ = [
    "ROUNDINGS",
    "OVERFLOWS",
    "COEF_SCALINGS",
    "quantize",
    "quantize_int",
    "round_shift",
    "floor_shift",
    "QFormat",
    "FixedConfig",
    "FixedPlan",
    "AffinePlan",
    "TermPlan",
    "ClampPlan",
    "AssignPlan",
    "IntegratePlan",
    "FloatOpPlan",
    "plan_fixed",
    "FixedController",
    "FixedRun",
    "run_fixed",
    "COUNTERS",
]

ROUNDINGS = ("trunc", "floor", "around", "ceil", "fix")
OVERFLOWS = ("saturate", "wrap")
COEF_SCALINGS = ("matrix", "element")
COUNTERS = ("acc_overflow", "store_overflow", "input_overflow", "underflow", "clamp_active")
_LIM = 1 << 62  # products and row sums stay below this
_MAX = 1 << 63  # every intermediate magnitude stays below this (int64)


def _check_int(v: Any, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise FixedPointError(f"{what} must be an integer, got {v!r}")
    return int(v)


def _check_format(word: Any, frac: Any, signed: bool) -> tuple[int, int]:
    w = _check_int(word, "word")
    f = _check_int(frac, "frac")
    wmax = 64 if signed else 63
    if not 2 <= w <= wmax:
        raise FixedPointError(f"word = {w} outside 2…{wmax} bits")
    if f > w:
        raise FixedPointError(f"frac = {f} > word = {w}")
    if f < -256:
        raise FixedPointError(f"frac = {f} < −256")
    return w, f


def _check_modes(rounding: str, overflow: str) -> None:
    if rounding not in ROUNDINGS:
        raise FixedPointError(f"rounding {rounding!r}: choose one of {', '.join(ROUNDINGS)}")
    if overflow not in OVERFLOWS:
        raise FixedPointError(f"overflow {overflow!r}: choose one of {', '.join(OVERFLOWS)}")


_ROUND_F = {"trunc": np.trunc, "fix": np.fix, "floor": np.floor, "ceil": np.ceil,
            "around": np.around}


def quantize_int(x: Any, word: int, frac: int, signed: bool = True, rounding: str = "floor",
                 overflow: str = "saturate") -> np.ndarray:
    """Raw two's-complement integers (int64 array) of x in Q(word, frac); see module doc."""
    w, f = _check_format(word, frac, signed)
    _check_modes(rounding, overflow)
    a = np.asarray(x, dtype=float)
    if np.isnan(a).any():
        raise FixedPointError("quantize: NaN value")
    if overflow == "wrap" and np.isinf(a).any():
        raise FixedPointError("quantize: ±inf cannot wrap")
    r = _ROUND_F[rounding](np.ldexp(a, f))
    lo = -(1 << (w - 1)) if signed else 0
    hi = (1 << (w - 1)) - 1 if signed else (1 << w) - 1
    top = 2.0 ** (w - 1) if signed else 2.0**w  # = hi + 1, exact
    if overflow == "saturate":
        over = r >= top  # r is integer-valued, so r > hi ⇔ r ≥ hi + 1
        under = r < lo
        safe = np.where(over | under, 0.0, r).astype(np.int64)
        return np.where(over, np.int64(hi), np.where(under, np.int64(lo), safe)).astype(np.int64)
    # wrap
    big = (r >= 2.0**63) | (r < -(2.0**63))
    safe = np.where(big, 0.0, r).astype(np.int64)
    out = _wrap(safe, w, signed)
    if big.any():
        flat_r = np.atleast_1d(r)
        flat_o = np.atleast_1d(out).copy()
        bflat = np.atleast_1d(big)
        m = 1 << w
        for idx in np.flatnonzero(bflat.ravel()):
            v = int(flat_r.ravel()[idx]) % m
            if signed and v >= (1 << (w - 1)):
                v -= m
            flat_o.ravel()[idx] = v
        out = flat_o.reshape(np.shape(out))
    return out


def _wrap(v: np.ndarray, w: int, signed: bool) -> np.ndarray:
    """Two's complement wrap of int64 values into w bits."""
    if w >= 64:
        return v
    m = np.int64((1 << w) - 1)
    u = v & m
    if signed:
        half = np.int64(1 << (w - 1))
        u = np.where(u >= half, u | ~m, u)  # sign-extend (~m = −2^w)
    return u.astype(np.int64)


def quantize(x: Any, word: int, frac: int, signed: bool = True, rounding: str = "floor",
             overflow: str = "saturate") -> np.ndarray:
    """Represented values (float64) of x in Q(word, frac), fxpmath semantics (module doc)."""
    raw = quantize_int(x, word, frac, signed, rounding, overflow)
    return np.ldexp(raw.astype(float), -frac)


def floor_shift(v: np.ndarray, k: int) -> np.ndarray:
    """⌊v / 2^k⌋ for k ≥ 0, exact left shift v·2^−k for k < 0 (int64, |v| < 2^62)."""
    if k == 0:
        return v
    if k < 0:
        return v << np.int64(-k)
    if k > 62:
        return np.where(v < 0, np.int64(-1), np.int64(0)) if k > 124 else \
            (v >> np.int64(62)) >> np.int64(k - 62)
    return v >> np.int64(k)


def round_shift(v: np.ndarray, k: int, rounding: str) -> np.ndarray:
    """v / 2^k rounded with ``rounding`` (k ≥ 0), or the exact left shift (k < 0)."""
    if k <= 0:
        return floor_shift(v, k)
    if rounding == "floor":
        return floor_shift(v, k)
    if rounding == "ceil":
        return -floor_shift(-v, k)
    if rounding in ("trunc", "fix"):
        return np.where(v < 0, -floor_shift(-v, k), floor_shift(v, k))
    if rounding == "around":
        if k > 62:
            return np.zeros_like(v)  # |v| < 2^62 < half an LSB
        q = v >> np.int64(k)
        rem = v & np.int64((1 << k) - 1)
        half = np.int64(1 << (k - 1))
        inc = (rem > half) | ((rem == half) & ((q & 1) == 1))
        return q + inc.astype(np.int64)
    raise FixedPointError(f"rounding {rounding!r}")


@dataclass(frozen=True)
class QFormat:
    """Two's complement Q format: ``word`` bits of which ``frac`` are fraction bits."""

    word: int
    frac: int
    signed: bool = True

    def __post_init__(self) -> None:
        w, f = _check_format(self.word, self.frac, self.signed)
        object.__setattr__(self, "word", w)
        object.__setattr__(self, "frac", f)
        object.__setattr__(self, "signed", bool(self.signed))

    @property
    def int_bits(self) -> int:
        """Integer bits including the sign bit (may be ≤ 0 or > word)."""
        return self.word - self.frac

    @property
    def min_int(self) -> int:
        return -(1 << (self.word - 1)) if self.signed else 0

    @property
    def max_int(self) -> int:
        return (1 << (self.word - 1)) - 1 if self.signed else (1 << self.word) - 1

    @property
    def lsb(self) -> float:
        return math.ldexp(1.0, -self.frac)

    @property
    def max_value(self) -> float:
        return math.ldexp(float(self.max_int), -self.frac)

    @property
    def min_value(self) -> float:
        return math.ldexp(float(self.min_int), -self.frac)

    @property
    def max_abs_int(self) -> int:
        """Largest |raw| the format holds (2^(w−1) signed)."""
        return max(-self.min_int, self.max_int)

    def quantize(self, x: Any, rounding: str = "floor", overflow: str = "saturate") -> np.ndarray:
        return quantize(x, self.word, self.frac, self.signed, rounding, overflow)

    def to_int(self, x: Any, rounding: str = "floor", overflow: str = "saturate") -> np.ndarray:
        return quantize_int(x, self.word, self.frac, self.signed, rounding, overflow)

    def to_float(self, raw: Any) -> np.ndarray:
        return np.ldexp(np.asarray(raw, dtype=np.int64).astype(float), -self.frac)

    @classmethod
    def for_range(cls, max_abs: float, word: int, signed: bool = True,
                  min_int_bits: int | None = None) -> QFormat:
        """Per-matrix scaling: integer bits from max |value| (module doc), rest fraction."""
        w = _check_int(word, "word")
        m = float(max_abs)
        if not (math.isfinite(m) and m >= 0):
            raise FixedPointError(f"for_range: max_abs must be finite ≥ 0, got {max_abs!r}")
        lo_bits = (1 if signed else 0) if min_int_bits is None else int(min_int_bits)
        if m == 0.0:
            ib = lo_bits
        else:
            e = math.frexp(m)[1]  # m = mant·2^e, mant ∈ [0.5, 1): ⌊log₂ m⌋ = e − 1
            ib = max(lo_bits, e + (1 if signed else 0))
        return cls(w, w - ib, signed)

    def __str__(self) -> str:
        return f"{'s' if self.signed else 'u'}{self.word}.{self.frac}"


# --------------------------------------------------------------------------------------------
# configuration and plan
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FixedConfig:
    """Word lengths and modes of a fixed-point realisation.

    ``word``: W, the coefficient word (every constant); ``signal_word`` (inputs, temporaries),
    ``state_word`` and ``acc_word`` default to min(2W, 62) (an MCU with double-width states and
    MAC accumulator); :meth:`all_at` puts everything at W.  ``quantize_groups``: op groups run in
    integers (None: all ops).  ``margin_bits``: headroom above the signal ranges.
    ``min_int_bits``: for_range policy of the constants (1 = the protocol's sign bit; 0 allows
    frac = word for constants below 0.5).  ``io_word``: word of the program's inputs and
    outputs (None: ``signal_word``, ``state_word`` for an output that is a state).
    ``coef_scaling``: "matrix" (one format per coefficient matrix, the thesis protocol) or
    "element" (block floating point: every coefficient its own normalised exponent, module doc).
    """

    word: int
    signal_word: int | None = None
    state_word: int | None = None
    acc_word: int | None = None
    rounding: str = "floor"
    overflow: str = "saturate"
    quantize_groups: frozenset[str] | None = None
    margin_bits: int = 1
    min_int_bits: int = 1
    io_word: int | None = None
    coef_scaling: str = "matrix"

    def __post_init__(self) -> None:
        w = _check_int(self.word, "word")
        if not 2 <= w <= 64:
            raise FixedPointError(f"word = {w} outside 2…64 bits")
        d = min(2 * w, 62)
        for name in ("signal_word", "state_word", "acc_word"):
            v = getattr(self, name)
            v = d if v is None else _check_int(v, name)
            if not 2 <= v <= 62:
                raise FixedPointError(f"{name} = {v} outside 2…62 bits (int64 evaluator)")
            object.__setattr__(self, name, v)
        if self.io_word is not None:
            v = _check_int(self.io_word, "io_word")
            if not 2 <= v <= 62:
                raise FixedPointError(f"io_word = {v} outside 2…62 bits (int64 evaluator)")
            object.__setattr__(self, "io_word", v)
        if self.coef_scaling not in COEF_SCALINGS:
            raise FixedPointError(f"coef_scaling {self.coef_scaling!r}: choose one of "
                                  f"{', '.join(COEF_SCALINGS)}")
        _check_modes(self.rounding, self.overflow)
        if self.quantize_groups is not None:
            object.__setattr__(self, "quantize_groups", frozenset(self.quantize_groups))
        if _check_int(self.margin_bits, "margin_bits") < 0:
            raise FixedPointError("margin_bits must be ≥ 0")
        if _check_int(self.min_int_bits, "min_int_bits") < 0:
            raise FixedPointError("min_int_bits must be ≥ 0")

    @classmethod
    def all_at(cls, word: int, **kw: Any) -> FixedConfig:
        """Coefficients, signals, states and accumulators all at ``word`` bits."""
        return cls(word, signal_word=word, state_word=word, acc_word=word, **kw)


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


def plan_fixed(program: Program, config: FixedConfig,
               ranges: Mapping[str, float] | None = None) -> FixedPlan:
    """Choose every Q format and shift of ``program`` under ``config`` (module doc).

    ``ranges``: max |value| per signal (e.g. ``run_float(...).ranges`` or
    ``FloatController(track_ranges=True).ranges()``); missing entries fall back to the
    program's declared ranges; a signal without any range raises FixedPointError.
    """
    cfg = config
    rng: dict[str, float] = {}
    for n in program.signals:
        v = None if ranges is None else ranges.get(n)
        if v is None:
            v = program.declared_range(n)
        if v is None:
            raise FixedPointError(f"signal {n!r} has no range: pass ranges= (from a float run) "
                                  f"or declare max_abs")
        v = float(v)
        if not (math.isfinite(v) and v >= 0):
            raise FixedPointError(f"range of {n!r} must be finite ≥ 0, got {v}")
        rng[n] = v
    formats: dict[str, QFormat] = {}
    io = set(program.input_names) | set(program.outputs)
    for n in program.signals:
        w = cfg.state_word if program.is_state(n) else cfg.signal_word
        if cfg.io_word is not None and n in io:
            w = cfg.io_word
        formats[n] = QFormat.for_range(rng[n] * 2.0**cfg.margin_bits, w)

    groups = cfg.quantize_groups
    flat = list(program.flat())
    is_fixed = {f.uid: (groups is None or f.group in groups) for f in flat}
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

    def plan_op(f: Any) -> Any:
        op, uid = f.op, f.uid
        if not is_fixed[uid]:
            return FloatOpPlan(uid, op)
        where = f"op {uid} ({type(op).__name__} {op.label or ''})".rstrip()
        if isinstance(op, Affine):
            out_q = formats[op.out]
            n_out = program.sizes[op.out]
            pre = []
            bound = np.zeros(n_out)
            for M, name in op.terms:
                in_q = formats[name]
                for Mi, cq, ce in _const_blocks(M, cfg, f.loop is not None):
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
            return AffinePlan(uid, op.out, tuple(terms), bias_acc, bias_q, bias_raw, acc_q,
                              out_q, sh)
        if isinstance(op, (Clamp, Assign)):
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
        if isinstance(op, Integrate):
            ((Ti, tq, te),) = _const_blocks(np.array([[op.T]]), cfg, f.loop is not None)
            rq, sq = formats[op.rate], formats[op.state]
            Ti, tq, d = _reduce(Ti, tq, rq, cfg.rounding, f"{where} T·rate")
            Tint = int(Ti[0, 0])
            s = tq.frac + te + rq.frac - d - sq.frac
            ib = abs(Tint) * (rq.max_abs_int >> d)
            ib = ib >> s if s >= 0 else ib << -s
            if ib + sq.max_abs_int >= _MAX:
                raise Int64OverflowRisk(f"{where}: state + increment bound ≥ 2^63")
            return IntegratePlan(uid, op.state, op.rate, Tint, tq, rq, sq, d, s, te)
        raise FixedPointError(f"{where}: unknown op")  # pragma: no cover

    flat_plans: list[Any] = []
    by_uid = {f.uid: f for f in flat}

    def build(ops: Sequence[Any], prefix: str) -> tuple[Any, ...]:
        out = []
        for i, op in enumerate(ops):
            uid = f"{prefix}{i}"
            if isinstance(op, Loop):
                out.append(("loop", uid, op.iters, build(op.body, uid + ".")))
            else:
                p = plan_op(by_uid[uid])
                flat_plans.append(p)
                out.append(p)
        return tuple(out)

    tree = build(program.ops, "")
    return FixedPlan(program, cfg, formats, domain, tree, tuple(flat_plans), rng)


# --------------------------------------------------------------------------------------------
# evaluator
# --------------------------------------------------------------------------------------------


@dataclass
class _Counts:
    arr: np.ndarray  # (n_ops, len(COUNTERS))


class FixedController:
    """Compiled integer evaluator of a :class:`FixedPlan` (``reset()``, ``step(...)``).

    ``step`` returns the output(s) as float arrays (represented values); ``step_raw`` the raw
    integers of fixed-domain outputs.  ``log=True`` records, per step, every op execution as
    ``(uid, iteration, signal, values, qformat_or_None)`` (raw int64 values for fixed ops,
    plus ``"<out>#acc"`` accumulator entries of Affine ops) in ``self.log``.
    """

    def __init__(self, plan: FixedPlan, log: bool = False) -> None:
        self.plan = plan
        prog = plan.program
        self.program = prog
        self._names = list(prog.signals)
        self._slot = {n: i for i, n in enumerate(self._names)}
        n = len(self._names)
        self._F: list[Any] = [None] * n  # float-domain values
        self._I: list[Any] = [None] * n  # fixed-domain raw ints
        self._it: list[int] = [0]
        self._log_on = log
        self.log: list[list[tuple[Any, ...]]] = []
        self._cur: list[tuple[Any, ...]] = []
        self._uids = [p.uid for p in plan.flat]
        self._uidx = {u: i for i, u in enumerate(self._uids)}
        self._cnt = np.zeros((len(self._uids) + 1, len(COUNTERS)), dtype=np.int64)
        cfg = plan.config
        self._rounding, self._overflow = cfg.rounding, cfg.overflow
        # inputs needing conversion to ints (read by fixed ops)
        fixed_reads: set[str] = set()
        for p in plan.flat:
            if not isinstance(p, FloatOpPlan):
                fixed_reads.update(_plan_reads(p))
        self._in = [(self._slot[x], prog.sizes[x], plan.formats[x], x in fixed_reads)
                    for x in prog.input_names]
        self._ops = self._compile(plan.ops)
        self._outs = [(self._slot[o], plan.domain[o], plan.formats[o]) for o in prog.outputs]
        self.reset()

    # ---- helpers ------------------------------------------------------------------------
    def _fit(self, v: np.ndarray, q: QFormat, k: int, c: int) -> np.ndarray:
        # fast path: one abs + one reduction (|v| ≤ max is sufficient for signed formats)
        if q.signed and np.abs(v).max() <= q.max_int:
            return v
        lo, hi = q.min_int, q.max_int
        if v.max() > hi or v.min() < lo:
            self._cnt[k, c] += int(np.count_nonzero((v > hi) | (v < lo)))
            if self._overflow == "saturate":
                return np.clip(v, lo, hi)
            return _wrap(v, q.word, q.signed)
        return v

    def _store(self, v: np.ndarray, sh: int, q: QFormat, k: int) -> np.ndarray:
        """fit(round_shift(v, sh), q); a left shift (sh < 0) tests the range *before* shifting,
        which gives the same result as shifting in unbounded integers and then fitting."""
        if sh >= 0:
            if sh and self._rounding == "floor" and sh <= 62:
                return self._fit(v >> sh, q, k, 1)
            return self._fit(round_shift(v, sh, self._rounding), q, k, 1)
        ls = -sh
        hi = q.max_int >> ls
        lo = -((-q.min_int) >> ls)
        if np.abs(v).max() <= hi:
            return v << ls
        if v.max() > hi or v.min() < lo:
            over, under = v > hi, v < lo
            self._cnt[k, 1] += int(np.count_nonzero(over | under))
            if self._overflow == "saturate":
                inside = np.where(over | under, 0, v) << ls
                return np.where(over, q.max_int, np.where(under, q.min_int, inside))
            return _wrap(v, q.word - ls, q.signed) << ls
        return v << ls

    def _get_int(self, name: str) -> Callable[[], np.ndarray]:
        s = self._slot[name]
        I, F = self._I, self._F
        if self.plan.domain[name] == "fixed" or self.program.is_input(name):
            return lambda: I[s]
        q = self.plan.formats[name]
        k = len(self._uids)  # boundary conversions counted on the extra row
        rnd, ovf = self._rounding, self._overflow

        def conv() -> np.ndarray:
            v = F[s]
            raw = q.to_int(v, rnd, ovf)
            over = (v > q.max_value) | (v < q.min_value)
            if over.any():
                self._cnt[k, 2] += int(np.count_nonzero(over))
            return raw
        return conv

    def _get_float(self, name: str) -> Callable[[], np.ndarray]:
        s = self._slot[name]
        I, F = self._I, self._F
        if self.plan.domain[name] == "float" or self.program.is_input(name):
            return lambda: F[s]
        fr = -self.plan.formats[name].frac
        return lambda: np.ldexp(I[s].astype(float), fr)

    # ---- compilation --------------------------------------------------------------------
    def _compile(self, ops: Sequence[Any]) -> list[Callable[[], None]]:
        out: list[Callable[[], None]] = []
        for p in ops:
            if isinstance(p, tuple):  # loop
                _, uid, iters, body_plans = p
                out.append(loop_closure(self._compile(body_plans), iters, self._it))
            elif isinstance(p, FloatOpPlan):
                out.append(self._compile_float(p))
            else:
                out.append(self._compile_fixed(p))
        return out

    def _logger(self, uid: str, name: str, q: QFormat | None) -> Callable[[np.ndarray], None]:
        cur_ref = self
        it = self._it

        def lg(v: np.ndarray) -> None:
            cur_ref._cur.append((uid, it[-1] if len(it) > 1 else -1, name,
                                 v[:, 0].copy(), q))
        return lg

    def _compile_fixed(self, p: Any) -> Callable[[], None]:
        I = self._I
        k = self._uidx[p.uid]
        rnd = self._rounding
        fit = self._fit
        store = self._store
        it = self._it
        if isinstance(p, AffinePlan):
            o = self._slot[p.out]
            terms = [(self._get_int(t.input), t.coef, t.pre_shift, t.align_shift, t.scheduled)
                     for t in p.terms]
            bias = p.bias_acc
            aq, oq, sh = p.acc_q, p.out_q, p.store_shift
            lg = self._logger(p.uid, p.out, oq) if self._log_on else None
            lga = self._logger(p.uid, p.out + "#acc", aq) if self._log_on else None
            n_out = self.program.sizes[p.out]
            zero = np.zeros((n_out, 1), dtype=np.int64)

            def f() -> None:
                acc = bias if bias is not None else zero
                for get, M, d, s, sch in terms:
                    x = get()
                    if d:
                        x = x >> d
                    pr = M[it[-1]] * x if sch else M @ x
                    if s > 0:
                        pr = pr >> s if s <= 62 else floor_shift(pr, s)
                    elif s < 0:
                        pr = pr << -s
                    acc = acc + pr
                acc = fit(acc, aq, k, 0)
                v = store(acc, sh, oq, k)
                I[o] = v
                if lg is not None:
                    lga(acc)
                    lg(v)
            return f
        if isinstance(p, (ClampPlan, AssignPlan)):
            o = self._slot[p.out]
            get = self._get_int(p.inp)
            oq, sh = p.out_q, p.shift
            lg = self._logger(p.uid, p.out, oq) if self._log_on else None
            if isinstance(p, AssignPlan):
                def f() -> None:
                    v = store(get(), sh, oq, k)
                    I[o] = v
                    if lg is not None:
                        lg(v)
                return f
            lo, hi = p.lo, p.hi
            cnt = self._cnt

            def f() -> None:
                v = store(get(), sh, oq, k)
                c = np.minimum(np.maximum(v, lo), hi)
                nchg = np.count_nonzero(c != v)
                if nchg:
                    cnt[k, 4] += nchg
                I[o] = c
                if lg is not None:
                    lg(c)
            return f
        if isinstance(p, IntegratePlan):
            st = self._slot[p.state]
            get = self._get_int(p.rate)
            Tint, d, s, sq = np.int64(p.T_int), p.pre_shift, p.shift, p.state_q
            lg = self._logger(p.uid, p.state, sq) if self._log_on else None
            cnt = self._cnt

            def f() -> None:
                r = get()
                x = r >> d if d else r
                inc = round_shift(Tint * x, s, rnd)
                und = np.count_nonzero((inc == 0) & (r != 0))
                if und:
                    cnt[k, 3] += und
                v = fit(I[st] + inc, sq, k, 1)
                I[st] = v
                if lg is not None:
                    lg(v)
            return f
        raise FixedPointError(f"unknown plan {p!r}")  # pragma: no cover

    def _compile_float(self, p: FloatOpPlan) -> Callable[[], None]:
        op, F, it = p.op, self._F, self._it
        slot = self._slot
        lg = self._logger(p.uid, op.writes[0], None) if self._log_on else None
        if isinstance(op, Affine):
            o = slot[op.out]
            terms = [(self._get_float(n), M, M.ndim == 1) for M, n in op.terms]
            bias = op.bias

            def f() -> None:
                acc = bias
                for get, M, sch in terms:
                    v = M[it[-1]] * get() if sch else M @ get()
                    acc = v if acc is None else acc + v
                F[o] = acc
                if lg is not None:
                    lg(acc)
            return f
        if isinstance(op, Clamp):
            o, get, lo, hi = slot[op.out], self._get_float(op.inp), op.lo, op.hi

            def f() -> None:
                F[o] = np.minimum(np.maximum(get(), lo), hi)
                if lg is not None:
                    lg(F[o])
            return f
        if isinstance(op, Assign):
            o, get = slot[op.out], self._get_float(op.inp)

            def f() -> None:
                F[o] = get()
                if lg is not None:
                    lg(F[o])
            return f
        if isinstance(op, Integrate):
            s, get, T = slot[op.state], self._get_float(op.rate), op.T

            def f() -> None:
                F[s] = F[s] + T * get()
                if lg is not None:
                    lg(F[s])
            return f
        raise FixedPointError(f"unknown op {op!r}")  # pragma: no cover

    # ---- running ------------------------------------------------------------------------
    def reset(self) -> None:
        """Initial states (quantised into their formats for fixed-domain states); counters 0."""
        for i in range(len(self._names)):
            self._F[i] = None
            self._I[i] = None
        for s in self.program.states:
            j = self._slot[s.name]
            if self.plan.domain[s.name] == "fixed":
                self._I[j] = self.plan.formats[s.name].to_int(s.init, self._rounding, "saturate")
            else:
                self._F[j] = s.init.copy()
        self._cnt[:] = 0
        self.log = []

    def _set_inputs(self, args: tuple[Any, ...], kwargs: Mapping[str, Any]) -> None:
        names = self.program.input_names
        if len(args) > len(names):
            raise InputsError(f"step: {len(args)} positional inputs, program has {len(names)}")
        given = dict(zip(names, args, strict=False))
        for k2, v in kwargs.items():
            if not self.program.is_input(k2) or k2 in given:
                raise InputsError(f"step: unknown or repeated input {k2!r}")
            given[k2] = v
        kb = len(self._uids)
        for name, (s, n, q, conv) in zip(names, self._in, strict=True):
            if name not in given:
                raise InputsError(f"step: missing input {name!r}")
            v = np.asarray(given[name], dtype=float).reshape(-1, 1)
            if v.shape[0] != n or not np.all(np.isfinite(v)):
                raise InputsError(f"step: input {name!r} must be {n} finite values")
            self._F[s] = v
            if conv:
                over = (v > q.max_value) | (v < q.min_value)
                if over.any():
                    self._cnt[kb, 2] += int(np.count_nonzero(over))
                self._I[s] = q.to_int(v, self._rounding, self._overflow)

    def step(self, *args: Any, **kwargs: Any) -> Any:
        """One step; output(s) as represented float values ((n,1) or a tuple)."""
        self._run(args, kwargs)
        vals = []
        for s, dom, q in self._outs:
            vals.append(self._F[s] if dom == "float" else q.to_float(self._I[s]))
        return vals[0] if len(vals) == 1 else tuple(vals)

    def step_raw(self, *args: Any, **kwargs: Any) -> Any:
        """One step; raw integers of the output(s) (float arrays for float-domain outputs)."""
        self._run(args, kwargs)
        vals = [self._F[s] if dom == "float" else self._I[s] for s, dom, _ in self._outs]
        return vals[0] if len(vals) == 1 else tuple(vals)

    def _run(self, args: tuple[Any, ...], kwargs: Mapping[str, Any]) -> None:
        self._set_inputs(args, kwargs)
        if self._log_on:
            self._cur = []
            for name, (s, _, q, conv) in zip(self.program.input_names, self._in, strict=True):
                self._cur.append(("in", -1, name, self._I[s][:, 0].copy() if conv
                                  else self._F[s][:, 0].copy(), q if conv else None))
        for f in self._ops:
            f()
        if self._log_on:
            self.log.append(self._cur)

    def value(self, name: str) -> np.ndarray:
        """Current represented (float) value of a signal."""
        s = self._slot[name]
        if self.plan.domain.get(name) == "fixed":
            return self.plan.formats[name].to_float(self._I[s]) if self._I[s] is not None \
                else None  # type: ignore[return-value]
        return self._F[s]

    def raw(self, name: str) -> np.ndarray:
        """Current raw integer value of a fixed-domain signal."""
        return self._I[self._slot[name]]

    @property
    def counters(self) -> dict[str, int]:
        """Totals since reset: acc_overflow, store_overflow, input_overflow, underflow,
        clamp_active, plus ``overflows`` (the sum of the three overflow kinds)."""
        tot = self._cnt.sum(axis=0)
        d = {c: int(v) for c, v in zip(COUNTERS, tot, strict=True)}
        d["overflows"] = d["acc_overflow"] + d["store_overflow"] + d["input_overflow"]
        return d

    def counters_by_op(self) -> dict[str, dict[str, int]]:
        """Per-op counters (uid → counts; "boundary" for input/float→fixed conversions)."""
        out = {}
        for i, u in enumerate(self._uids + ["boundary"]):
            row = self._cnt[i]
            if row.any():
                out[u] = {c: int(v) for c, v in zip(COUNTERS, row, strict=True)}
        return out


def _plan_reads(p: Any) -> tuple[str, ...]:
    if isinstance(p, AffinePlan):
        return tuple(t.input for t in p.terms)
    if isinstance(p, (ClampPlan, AssignPlan)):
        return (p.inp,)
    if isinstance(p, IntegratePlan):
        return (p.rate, p.state)
    return ()


@dataclass(frozen=True)
class FixedRun:
    """Result of :func:`run_fixed`: outputs (represented values, (N, n) per name), raw output
    integers, counters, the per-step bit-true log (if asked) and the plan."""

    outputs: dict[str, np.ndarray]
    raw_outputs: dict[str, np.ndarray]
    counters: dict[str, int]
    log: list[list[tuple[Any, ...]]]
    plan: FixedPlan


def run_fixed(plan: FixedPlan, inputs: Mapping[str, Any] | Iterable[Mapping[str, Any]],
              log: bool = True) -> FixedRun:
    """Run ``plan`` from the initial states over an input sequence (open loop)."""
    prog = plan.program
    N, seq = as_input_sequence(prog, inputs)  # type: ignore[arg-type]
    ctl = FixedController(plan, log=log)
    outs = {o: np.zeros((N, prog.sizes[o])) for o in prog.outputs}
    raws = {o: np.zeros((N, prog.sizes[o]), dtype=np.int64 if plan.domain[o] == "fixed"
                        else float) for o in prog.outputs}
    names = prog.input_names
    for k in range(N):
        ctl._run((), {n: seq[n][k] for n in names})
        for o in prog.outputs:
            s = ctl._slot[o]
            if plan.domain[o] == "fixed":
                raws[o][k] = ctl._I[s][:, 0]
                outs[o][k] = plan.formats[o].to_float(ctl._I[s])[:, 0]
            else:
                raws[o][k] = ctl._F[s][:, 0]
                outs[o][k] = ctl._F[s][:, 0]
    return FixedRun(outs, raws, ctl.counters, ctl.log, plan)
