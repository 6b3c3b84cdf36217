"""A reciprocal without a divide op: Newton–Raphson as program ops (Affine + Mul + Loop).

For a divisor d with the declared range 0 < d_min ≤ d ≤ d_max, :func:`reciprocal_ops` emits

    d_c = clamp(d, d_min, d_max)                 (the identity inside the declared range)
    t   = t₀ = 2 / (d_min + d_max)
    repeat k times:  e = d_c·t;  g = 2 − e;  t ← t·g      (t ← t(2 − d t))

The relative error e_j = 1 − d t_j obeys e_{j+1} = e_j² exactly (in real arithmetic), from
|e₀| ≤ (ρ − 1)/(ρ + 1), ρ = d_max/d_min; so k = ⌈log₂(ln tol / ln e₀,max)⌉ iterations give
|1 − d t| ≤ tol over the whole range (:func:`newton_iterations`; 7 for ρ = 10 and 11 for
ρ = 100 at tol = 1e-9).  The clamp keeps d t₀ < 2 for any input (outside the range Newton would
diverge): a divisor outside [d_min, d_max] gets the reciprocal of the nearest bound, never a
wrong-signed or unbounded value.  In floating point the iteration adds a few roundings per
step (it is self-correcting); in fixed point the result is limited by the formats of t, e, g.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .exceptions import ProgramError
from .program import Affine, Clamp, Loop, Mul

__all__ = ["Reciprocal", "newton_iterations", "reciprocal_ops"]


def newton_iterations(d_min: float, d_max: float, tol: float) -> int:
    """Smallest k with e₀,max^(2^k) ≤ tol, e₀,max = (ρ − 1)/(ρ + 1) (0 when ρ = 1)."""
    if not (0 < d_min <= d_max < math.inf) or not (0 < tol < 1):
        raise ProgramError(f"reciprocal: need 0 < d_min ≤ d_max < inf and 0 < tol < 1, got "
                           f"{d_min}, {d_max}, {tol}")
    e0 = (d_max - d_min) / (d_max + d_min)
    if e0 <= tol:
        return 0
    return max(0, math.ceil(math.log2(math.log(tol) / math.log(e0)) - 1e-12))


@dataclass(frozen=True)
class Reciprocal:
    """The ops computing ``out`` ≈ 1/d, the Newton iteration count, the worst-case initial
    relative error e₀,max and the max |value| of the temporaries (for the fixed-point plan)."""

    ops: tuple[object, ...]
    iters: int
    e0: float
    ranges: dict[str, float]


def reciprocal_ops(out: str, d: str, d_min: float, d_max: float, tol: float = 1e-9,
                   size: int = 1, group: str = "", label: str = "") -> Reciprocal:
    """out ≈ 1/d entrywise for a divisor d of ``size`` entries, each in [d_min, d_max] (module
    doc).  Temporaries are named ``{out}_d``, ``{out}_e``, ``{out}_g``."""
    k = newton_iterations(d_min, d_max, tol)
    dc, e, g = f"{out}_d", f"{out}_e", f"{out}_g"
    lab = label or f"1/{d} (Newton, {k} iterations)"
    t0 = 2.0 / (d_min + d_max)
    ops: list[object] = [Clamp(dc, d, d_min, d_max, group=group, label=lab),
                         Affine(out, (), bias=np.full(size, t0), group=group, label=lab)]
    e0 = (d_max - d_min) / (d_max + d_min)
    ranges = {dc: d_max, out: 1.0 / d_min}
    if k:
        two_minus = Affine(g, ((-np.eye(size), e),), bias=np.full(size, 2.0))
        ops.append(Loop((Mul(e, dc, out), two_minus, Mul(out, out, g)), k, group=group,
                        label=lab))
        ranges.update({e: 1.0 + e0, g: 1.0 + e0})  # e = d t_j, g = 2 − e: |1 − ·| ≤ e₀
    return Reciprocal(tuple(ops), k, e0, ranges)
