"""The ATSKF *program* (:mod:`sbw_design.control.ch4.atskf_program`) run as the Chapter 4 filter.

:class:`ProgramATSKF` has the interface of :class:`sbw_design.control.ch4.atskf.ATSKF`
(``reset()``, ``step(y, u_prev, w_prev)``, ``state``), so the
:class:`~sbw_design.control.ch4.atskf.EffectivenessObserver` front end (known torque, friction
estimate, d̂ (4-8)) and the FDI-MPC (:mod:`sbw_design.control.ch4.fdi_mpc`) run on it
unchanged.  γ̂ (4-13), x̂ (4-27), h (4-43) and the latched alarm (4-45) come from the program,
evaluated by :class:`codegen.floateval.FloatController` (float64) or, with ``target``, by the
bit-true :class:`codegen.fixed.FixedController` of a fixed-point target.

* The first sample has no u(k−1): atskf.py absorbs y(0) into the prior (a measurement update
  only), and the program is built from that state, as the program tests do; from sample 1 on
  every update is the program's.
* Divisor ranges (the program's Newton reciprocals need declared ranges of S̃ and S_γ):
  :func:`covariance_bounds`.  The covariances depend on u only (E(k) = B diag u(k)), not on y or
  w, so they are measured on a run of atskf.py with the constant input u ≡ u_max (the largest
  |U| = |A σ + B u| the filter can see, σ being a filtered u), times ``margin``.  A run whose
  divisors leave the ranges gets 1/d_max > 1/d (docs/chapter4.md §8); :attr:`ProgramATSKF.peaks`
  records the largest S̃ and S_γ the program met so a test can check the ranges held.
* Fixed point needs every signal's range (``ranges``, e.g. 2 × a float64 run with
  ``track_ranges``: :meth:`ProgramATSKF.float_ranges`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sbw_design.errors import InputError

from .atskf import ATSKFModel, ATSKFSettings, atskf_step, initial_state
from .atskf_program import ATSKFBounds, atskf_program, reference_bounds

__all__ = ["ProgramATSKF", "ProgramFilterState", "covariance_bounds"]

_OUTPUTS = ("gamma", "xhat", "h", "alarm", "S", "Sg")


def covariance_bounds(model: ATSKFModel, s: ATSKFSettings, u_max: float, n: int = 500,
                      margin: float = 2.0) -> ATSKFBounds:
    """:func:`reference_bounds` on n samples of atskf.py with u ≡ u_max, y ≡ 0, w ≡ 0 (the
    covariances, hence S̃ and S_γ, depend on u only; module doc)."""
    ys = np.zeros((n, model.p))
    us = np.full((n, model.m), float(u_max))
    ws = np.zeros((n, model.Bw.shape[1])) if model.Bw.shape[1] else None
    return reference_bounds(model, s, ys, us, ws, margin)


@dataclass(frozen=True)
class ProgramFilterState:
    """What the Chapter 4 controllers read from a filter update: x̂(k|k) (n,), γ̂(k|k) (1,),
    h(k) (1,) and the latched alarm; ``F_hat`` = 1 + γ̂ as in ATSKFState."""

    x_hat: np.ndarray
    gamma: np.ndarray
    h: np.ndarray
    alarm: bool

    @property
    def F_hat(self) -> np.ndarray:
        return 1.0 + self.gamma


class ProgramATSKF:
    """The scalar-γ ATSKF program as a step-wise filter (module doc).

    ``u_max``/``y_max``/``w_max``: the input ranges (the divisor bounds and the fixed-point
    I/O formats); ``target`` None (float64) or a fixed-point target ("c-fixed32",
    "c-fixed16") with ``ranges`` (max |value| per signal) and ``rounding``.
    """

    def __init__(self, model: ATSKFModel, settings: ATSKFSettings, *, u_max: float = 5.0,
                 y_max: float = 1.0, w_max: float = 500.0, target: str | None = None,
                 ranges: Mapping[str, float] | None = None, rounding: str = "floor",
                 bounds: ATSKFBounds | None = None) -> None:
        if target is not None and ranges is None:
            raise InputError("ranges", f"the fixed-point target {target} needs signal ranges "
                                       f"(ProgramATSKF.float_ranges of a float64 run)")
        self.model, self.settings = model, settings
        self.bounds = bounds or covariance_bounds(model, settings, u_max)
        self._io = {"u_max": u_max, "y_max": y_max, "w_max": w_max}
        self.target, self.ranges, self.rounding = target, ranges, rounding
        atskf_program(model, settings, self.bounds, hypothesis=True)  # refuses what it cannot be
        self.reset()

    def reset(self, x0: Any = None) -> None:
        """Back to the prior; the program is built at the first update."""
        self.state: Any = initial_state(self.model, self.settings, x0)
        self._ctl: Any = None
        self.program: Any = None
        self.peaks = {"S": 0.0, "Sg": 0.0}

    def _build(self, start: Any) -> None:
        from codegen.floateval import FloatController

        self.program = atskf_program(self.model, self.settings, self.bounds, start,
                                     hypothesis=True, outputs=_OUTPUTS, **self._io)
        if self.target is None:
            self._ctl = FloatController(self.program, track_ranges=True)
            return
        from codegen.fixed import FixedController, plan_fixed
        from codegen.fixed_c import target_config

        cfg = target_config(self.target, rounding=self.rounding)
        self._ctl = FixedController(plan_fixed(self.program, cfg, self.ranges))

    def step(self, y: Any, u_prev: Any = None, w_prev: Any = None) -> Any:
        """Absorb y(k) after u(k−1) (and w(k−1)); returns the new state (module doc)."""
        if self._ctl is None and u_prev is None:
            self.state = atskf_step(self.model, self.settings, self.state, y)
            self._build(self.state)
            return self.state
        if u_prev is None:
            raise InputError("u_prev", "the program filter needs u(k−1) after the first sample")
        if self._ctl is None:
            self._build(self.state)
        kw = {"y": np.asarray(y, float).reshape(-1), "u": np.asarray(u_prev, float).reshape(-1)}
        if self.model.Bw.shape[1]:
            kw["w"] = (np.zeros(self.model.Bw.shape[1]) if w_prev is None
                       else np.asarray(w_prev, float).reshape(-1))
        g, xh, h, al, S, Sg = self._ctl.step(**kw)
        c = float(self.program.meta["scaling"]["c"])
        self.peaks = {"S": max(self.peaks["S"], c * float(S[0, 0])),
                      "Sg": max(self.peaks["Sg"], c * float(Sg[0, 0]))}
        self.state = ProgramFilterState(xh[:, 0].copy(), g[:, 0].copy(), h[:, 0].copy(),
                                        bool(al[0, 0] >= 0.5))
        return self.state

    @property
    def overflows(self) -> int:
        """Overflow count of the bit-true evaluator (0 for float64 or before the first step)."""
        if self.target is None or self._ctl is None:
            return 0
        return int(self._ctl.counters["overflows"])

    def float_ranges(self, factor: float = 2.0) -> dict[str, float]:
        """factor × the max |value| of every signal over the float64 run so far (for
        ``ranges`` of a fixed-point target)."""
        if self.target is not None or self._ctl is None:
            raise InputError("float_ranges", "needs a float64 program filter that has run")
        return {n: factor * v for n, v in self._ctl.ranges().items()}
