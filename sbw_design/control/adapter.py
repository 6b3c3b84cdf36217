"""Adapter from a controller program to the closed-loop protocol ``step(y, r, tau_a) -> u``."""

from __future__ import annotations

from codegen.floateval import FloatController
from codegen.program import Program


class ProgramController:
    """Adapter from a Program to the closed-loop protocol ``step(y, r, tau_a) -> u``."""

    def __init__(self, program: Program, qp_solver: str = "daqp") -> None:
        self.program = program
        self._fc = FloatController(program, qp_solver=qp_solver)
        self._has_f = "fh" in program.state_names
        self._tau = "tau" in program.input_names
        self.fault_estimate: float | None = 0.0 if self._has_f else None

    @property
    def qp_failures(self) -> int:
        return self._fc.qp_failures

    def reset(self) -> None:
        self._fc.reset()
        self.fault_estimate = 0.0 if self._has_f else None

    def _args(self, y: float, r: float, tau: float) -> tuple[float, ...]:
        return (y, r, tau) if self._tau else (y, r)

    def step(self, y: float, r: float, tau_a_meas: float = 0.0) -> float:
        u = float(self._fc.step(*self._args(y, r, tau_a_meas))[0, 0])
        if self._has_f:
            self.fault_estimate = float(self._fc.value("fh")[0, 0])
        return u

