"""The fixed-point plan of a signal × signal product (:class:`codegen.program.Mul`).

Contract (the evaluator :mod:`codegen.fixed_eval` and the C emitter :mod:`codegen.fixed_c_ops`
implement it bit-exactly; notation of :mod:`codegen.fixed`):

``out = a ⊙ b`` with a in Q(Wa, Fa), b in Q(Wb, Fb), out in Q(Wo, Fo):
  1. int64 budget (the rule of Affine's step 1, both factors being signals): while
     (2^(Wa−1) >> da) · (2^(Wb−1) >> db) ≥ 2^62, one bit is dropped from the operand with more
     magnitude bits left (run-time pre-shifts a' = floor_shift(a, da), b' = floor_shift(b, db));
     so two 32-bit signals multiply as 31 × 31 bits, like a 32×32→64 MAC;
  2. product p = a' · b' (exact in int64; a (1,1) operand is broadcast), fraction bits
     Fa − da + Fb − db;
  3. store out = fit(round_shift(p, Fa − da + Fb − db − Fo, mode), Wo) (counted:
     store_overflow), a left shift tested before shifting as in Affine's step 5.

The output format comes from out's range like every signal's; without a given or declared
range the plan takes the product of the operands' ranges, max|a| · max|b| (the interval
product's magnitude, :func:`codegen.ranges.interval_product`).
"""

from __future__ import annotations

from dataclasses import dataclass

from .exceptions import Int64OverflowRisk
from .fixed_core import _LIM, QFormat

__all__ = ["MulPlan", "plan_mul"]


@dataclass(frozen=True, eq=False)
class MulPlan:
    uid: str
    out: str
    a: str
    b: str
    a_q: QFormat
    b_q: QFormat
    out_q: QFormat
    pre_a: int  # da
    pre_b: int  # db
    shift: int  # Fa − da + Fb − db − Fo


def plan_mul(uid: str, out: str, a: str, b: str, a_q: QFormat, b_q: QFormat, out_q: QFormat,
             where: str) -> MulPlan:
    """Pre-shifts and store shift of one fixed-point Mul (module doc, steps 1–3)."""
    ma, mb = a_q.max_abs_int, b_q.max_abs_int
    da = db = 0
    while (ma >> da) * (mb >> db) >= _LIM:
        if (ma >> da).bit_length() >= (mb >> db).bit_length():
            da += 1
        else:
            db += 1
    sh = a_q.frac - da + b_q.frac - db - out_q.frac
    if -sh >= out_q.word:
        raise Int64OverflowRisk(f"{where}: store left shift {-sh} ≥ output word")
    return MulPlan(uid, out, a, b, a_q, b_q, out_q, da, db, sh)
