"""Peer of the ``fixed_point_eval`` benchmark: a :class:`codegen.fixed.FixedPlan` run by fxpmath.

:class:`FxpPeer` evaluates the *same* plan as :class:`codegen.fixed.FixedController` (same Q
formats, shifts, raw constants and op order: the arithmetic contract in the module docstring of
:mod:`codegen.fixed`), but every quantised operation goes through fxpmath ``Fxp`` objects, as a
fxpmath user would write the controller:

* inputs and initial states: ``Fxp(value, True, W, F, rounding=..., overflow=...)``;
* products: ``Fxp.dot`` (matrix terms) and ``Fxp * Fxp`` (scheduled scalar terms, the
  integrator's T·rate), fxpmath's exact raw-integer arithmetic with its own word growth;
* every re-quantisation (operand pre-shift, product alignment to the accumulator, the store
  into a signal's format, the Clamp/Assign format change, the integrator increment):
  ``Fxp(x_fxp, True, W, F, rounding=..., overflow=...)``;
* accumulator sums: ``Fxp + Fxp``; the accumulator fit: ``Fxp(acc, True, Wa, Fa, overflow=...)``.

fxpmath converts an Fxp into another format through float64 (``raw · 2^ΔF``), which is exact
while |raw · 2^ΔF| < 2^53; a conversion beyond that raises :class:`PeerPrecisionError` instead of
silently differing (the benchmark uses the default 16-bit configuration, well inside it). Only
all-fixed plans are supported (no float-domain ops). The benchmark checks that the raw output
integers equal ``FixedController.step_raw`` before it reports a speed ratio.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from fxpmath import Fxp

from codegen import fixed as fx

__all__ = ["FxpPeer", "PeerPrecisionError", "PeerUnsupported"]

_EXACT = float(2**53)


class PeerUnsupported(ValueError):
    """The plan uses something the fxpmath peer does not evaluate (float-domain ops)."""


class PeerPrecisionError(ArithmeticError):
    """A format conversion would go through float64 beyond 2^53 (fxpmath would round)."""


def _raw(val: np.ndarray, word: int, frac: int) -> Fxp:
    x = Fxp(None, True, int(word), int(frac))
    x.set_val(np.asarray(val, dtype=np.int64), raw=True)
    return x


def _width(bound: int) -> int:
    """Word (bits incl. sign) holding every integer of magnitude ≤ bound, capped to int64."""
    return int(min(max(2, int(bound).bit_length() + 1), 63))


class FxpPeer:
    """fxpmath evaluator of a :class:`FixedPlan`: ``reset()``, ``step_raw(**inputs)``."""

    def __init__(self, plan: fx.FixedPlan) -> None:
        if any(isinstance(p, fx.FloatOpPlan) for p in plan.flat):
            raise PeerUnsupported("FxpPeer evaluates all-fixed plans only (quantize_groups=None)")
        self.plan = plan
        self.program = plan.program
        cfg = plan.config
        self.rounding, self.overflow = cfg.rounding, cfg.overflow
        self.env: dict[str, Fxp] = {}
        self._it = [0]
        self.reset()

    # ---- fxpmath conversions ------------------------------------------------------------
    def _to(self, x: Fxp, word: int, frac: int, rounding: str, overflow: str) -> Fxp:
        """Re-quantise ``x`` into Q(word, frac) with fxpmath (exactness guarded)."""
        scaled = np.abs(np.asarray(x.val, dtype=object)).max() * 2.0 ** (frac - x.n_frac)
        if float(scaled) >= _EXACT:
            raise PeerPrecisionError(
                f"conversion Q{x.n_word}.{x.n_frac} -> Q{word}.{frac} beyond 2^53")
        return Fxp(x, True, int(word), int(frac), rounding=rounding, overflow=overflow)

    def _fmt(self, name: str) -> fx.QFormat:
        return self.plan.formats[name]

    # ---- running ------------------------------------------------------------------------
    def reset(self) -> None:
        """Initial states quantised into their formats (config rounding, saturate)."""
        self.env = {}
        for s in self.program.states:
            q = self._fmt(s.name)
            self.env[s.name] = Fxp(np.asarray(s.init, dtype=float), True, q.word, q.frac,
                                   rounding=self.rounding, overflow="saturate")

    def step_raw(self, **inputs: Any) -> np.ndarray | tuple[np.ndarray, ...]:
        """One step; the raw int64 integers of the output(s) ((n,1) arrays)."""
        self._set_inputs(inputs)
        self._run(self.plan.ops)
        outs = [np.asarray(self.env[o].val, dtype=np.int64).reshape(-1, 1)
                for o in self.program.outputs]
        return outs[0] if len(outs) == 1 else tuple(outs)

    def _set_inputs(self, inputs: Mapping[str, Any]) -> None:
        for x in self.program.inputs:
            q = self._fmt(x.name)
            v = np.asarray(inputs[x.name], dtype=float).reshape(-1, 1)
            self.env[x.name] = Fxp(v, True, q.word, q.frac, rounding=self.rounding,
                                   overflow=self.overflow)

    def _run(self, ops: Any) -> None:
        for p in ops:
            if isinstance(p, tuple):  # ("loop", uid, iters, body)
                _, _, iters, body = p
                self._it.append(0)
                for k in range(iters):
                    self._it[-1] = k
                    self._run(body)
                self._it.pop()
            elif isinstance(p, fx.AffinePlan):
                self._affine(p)
            elif isinstance(p, fx.ClampPlan):
                self._clamp(p)
            elif isinstance(p, fx.AssignPlan):
                q = p.out_q
                self.env[p.out] = self._to(self.env[p.inp], q.word, q.frac, self.rounding,
                                           self.overflow)
            elif isinstance(p, fx.IntegratePlan):
                self._integrate(p)
            else:  # pragma: no cover - rejected in __init__
                raise PeerUnsupported(f"plan op {p!r}")

    def _affine(self, p: fx.AffinePlan) -> None:
        aq, oq = p.acc_q, p.out_q
        n_out = self.program.sizes[p.out]
        if p.bias_acc is not None:
            b = np.asarray(p.bias_acc, dtype=np.int64).reshape(n_out, 1)
            acc = _raw(b, _width(int(np.abs(b).max())), aq.frac)
        else:
            acc = _raw(np.zeros((n_out, 1), dtype=np.int64), 2, aq.frac)
        for t in p.terms:
            x = self.env[t.input]
            iq = t.in_q
            if t.pre_shift:  # drop operand bits: floor to frac − d
                x = self._to(x, iq.word - t.pre_shift, iq.frac - t.pre_shift, "floor",
                             "saturate")
            cq = t.coef_q
            if t.scheduled:
                beta = _raw(np.array(t.coef[self._it[-1]], dtype=np.int64), cq.word, cq.frac)
                pr = beta * x
                row = int(np.abs(t.coef).max())
            else:
                M = _raw(t.coef, cq.word, cq.frac)
                pr = M.dot(x)
                row = int(np.abs(t.coef).sum(axis=1).max())
            s = t.align_shift
            tb = row * (iq.max_abs_int >> t.pre_shift)
            tb = tb >> s if s >= 0 else tb << -s
            a = self._to(pr, _width(tb), aq.frac, "floor", "saturate")
            acc = acc + a
        acc = self._to(acc, aq.word, aq.frac, "floor", self.overflow)
        self.env[p.out] = self._to(acc, oq.word, oq.frac, self.rounding, self.overflow)

    def _clamp(self, p: fx.ClampPlan) -> None:
        q = p.out_q
        v = self._to(self.env[p.inp], q.word, q.frac, self.rounding, self.overflow)
        c = np.minimum(np.maximum(np.asarray(v.val, dtype=np.int64), p.lo), p.hi)
        self.env[p.out] = _raw(c, q.word, q.frac)

    def _integrate(self, p: fx.IntegratePlan) -> None:
        r = self.env[p.rate]
        rq, sq, tq = p.rate_q, p.state_q, p.T_q
        if p.pre_shift:
            r = self._to(r, rq.word - p.pre_shift, rq.frac - p.pre_shift, "floor", "saturate")
        prod = _raw(np.array(p.T_int, dtype=np.int64), tq.word, tq.frac) * r
        ib = abs(p.T_int) * (rq.max_abs_int >> p.pre_shift)
        ib = ib >> p.shift if p.shift >= 0 else ib << -p.shift
        inc = self._to(prod, _width(ib), sq.frac, self.rounding, "saturate")
        total = self.env[p.state] + inc
        self.env[p.state] = self._to(total, sq.word, sq.frac, "floor", self.overflow)
