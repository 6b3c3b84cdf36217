"""Fixed-point numbers: the fxpmath-compatible quantiser, Q formats and the word-length config.

The quantiser semantics and the arithmetic contract are described in :mod:`codegen.fixed`'s
module doc (the public facade of the fixed-point core).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exceptions import FixedPointError

__all__ = [
    "ROUNDINGS",
    "OVERFLOWS",
    "COEF_SCALINGS",
    "COUNTERS",
    "quantize",
    "quantize_int",
    "round_shift",
    "floor_shift",
    "QFormat",
    "FixedConfig",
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
