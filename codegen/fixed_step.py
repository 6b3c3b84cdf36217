"""The fixed-point plan of a threshold test (:class:`codegen.program.Step`).

Contract (the evaluator :mod:`codegen.fixed_eval` and the C emitter :mod:`codegen.fixed_c_ops`
implement it bit-exactly; notation of :mod:`codegen.fixed`):

``out = 1 where inp ≥ t else 0`` with inp in Q(Wi, Fi), out in Q(Wo, Fo):
  1. the threshold is quantised *once, at plan time* into inp's format with **ceil** rounding,
     t_raw = ⌈t · 2^Fi⌉, then limited to [min_int, max_int + 1] of that format (a threshold
     above the format's range gives t_raw = max_int + 1: the test is never true; one at or
     below its minimum gives min_int: always true);
  2. out_raw = (inp_raw ≥ t_raw) ? 2^Fo : 0 (a C ternary on int64).

For an integer inp_raw, inp_raw ≥ ⌈t 2^Fi⌉ ⇔ inp_raw ≥ t 2^Fi ⇔ inp_raw 2^−Fi ≥ t: the
integer test is the *exact* test of the represented value against the real threshold (no
rounding error in the comparison itself; any difference from float64 comes from the
quantisation of inp).  At equality (t representable in Q(Wi, Fi) and the value equal to it)
the output is 1, as in float64.  Floor rounding of t would instead raise the alarm for values
up to one LSB below t.

The output range is [0, 1]: the plan takes max |out| = max(1, any given or declared range)
(a range measured on a run that never raised the test would be 0); 1 must be representable in
out's format (checked).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .exceptions import FixedPointError, Int64OverflowRisk
from .fixed_core import _MAX, QFormat

__all__ = ["StepPlan", "plan_step", "step_threshold_raw"]


@dataclass(frozen=True, eq=False)
class StepPlan:
    uid: str
    out: str
    inp: str
    in_q: QFormat
    out_q: QFormat
    threshold: float
    t_raw: int  # ⌈t · 2^Fi⌉ limited to [min_int, max_int + 1]
    one: int  # 2^Fo


def step_threshold_raw(t: float, q: QFormat) -> int:
    """⌈t · 2^frac⌉ limited to [min_int, max_int + 1] of ``q`` (module doc, step 1; exact:
    t · 2^frac is a float times a power of two)."""
    v = math.ceil(math.ldexp(float(t), q.frac))
    return min(max(v, q.min_int), q.max_int + 1)


def plan_step(uid: str, out: str, inp: str, threshold: float, in_q: QFormat, out_q: QFormat,
              where: str) -> StepPlan:
    """Raw threshold and raw 1 of one fixed-point Step (module doc)."""
    t_raw = step_threshold_raw(threshold, in_q)
    if t_raw >= _MAX:
        raise Int64OverflowRisk(f"{where}: threshold beyond int64")
    if out_q.frac < 0 or (1 << out_q.frac) > out_q.max_int:
        raise FixedPointError(f"{where}: 1 is not representable in {out_q} (range of {out!r} "
                              f"must be ≥ 1)")
    return StepPlan(uid, out, inp, in_q, out_q, float(threshold), t_raw, 1 << out_q.frac)
