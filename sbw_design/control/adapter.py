"""Adapter from a controller program's evaluator to the closed-loop protocol
``reset()``, ``step(y, r, tau_a) -> u`` [V] (vectors for a MIMO plant), with
``fault_estimate`` and ``qp_failures`` (:func:`sbw_design.sim.closedloop.simulate_loop`)."""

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

    def step(self, y: Any, r: Any, tau_a_meas: Any = 0.0) -> float | np.ndarray:
        """One sample: y, r (p numbers; floats for p = 1), τ_a [N·m] → u [V] (a float for
        one input, the m-vector otherwise); the fault estimate likewise."""
        args = (y, r, tau_a_meas) if self._tau else (y, r)
        u = np.asarray(self.evaluator.step(*args), dtype=float).reshape(-1)
        if self._has_f:
            fh = np.asarray(self.evaluator.value("fh"), dtype=float).reshape(-1)
            self.fault_estimate = float(fh[0]) if fh.size == 1 else fh.copy()
        return float(u[0]) if u.size == 1 else u.copy()


def ProgramController(program: Program, qp_solver: str = "daqp") -> LoopController:  # noqa: N802
    """A program run in float64 with its QP solved by a reference solver (the simulation's
    controller)."""
    return LoopController(FloatController(program, qp_solver=qp_solver))
