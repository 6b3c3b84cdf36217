"""Adapter from a controller program's evaluator to the closed-loop protocol
``reset()``, ``step(y, r, tau_a) -> u`` [V], with ``fault_estimate`` and ``qp_failures``
(:func:`sbw_design.sim.closedloop.simulate_loop`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from codegen.floateval import FloatController
from codegen.program import Program

__all__ = ["LoopController", "ProgramController"]


class LoopController:
    """Any program evaluator (float64 :class:`~codegen.floateval.FloatController` or
    bit-true :class:`~codegen.fixed.FixedController`) as a closed-loop controller. The fault
    estimate is the program's state ``fh`` when it has one; τ_a is fed when it is an input."""

    def __init__(self, evaluator: Any) -> None:
        self.evaluator = evaluator
        prog = evaluator.program
        self.program = prog
        self._has_f = "fh" in prog.state_names
        self._tau = "tau" in prog.input_names
        self.fault_estimate: float | None = 0.0 if self._has_f else None

    @property
    def qp_failures(self) -> int:
        return int(getattr(self.evaluator, "qp_failures", 0))

    @property
    def counters(self) -> dict[str, int]:
        """Fixed-point counters (empty for a float evaluator)."""
        return dict(getattr(self.evaluator, "counters", {}))

    def reset(self) -> None:
        self.evaluator.reset()
        self.fault_estimate = 0.0 if self._has_f else None

    def step(self, y: float, r: float, tau_a_meas: float = 0.0) -> float:
        args = (y, r, tau_a_meas) if self._tau else (y, r)
        u = float(np.asarray(self.evaluator.step(*args)).reshape(-1)[0])
        if self._has_f:
            self.fault_estimate = float(np.asarray(self.evaluator.value("fh")).reshape(-1)[0])
        return u


def ProgramController(program: Program, qp_solver: str = "daqp") -> LoopController:  # noqa: N802
    """A program run in float64 with its QP solved by a reference solver (the simulation's
    controller)."""
    return LoopController(FloatController(program, qp_solver=qp_solver))
