"""Typed errors of the mpc_qp package.

The controller layer catches :class:`QPError` and decides the fallback (hold the last feasible
move) -- a QP routine never returns a silently wrong move.
"""

from __future__ import annotations


class QPError(Exception):
    """Base error: bad parameter vector, infeasible QP or solver failure."""


class QPParameterError(QPError, ValueError):
    """The parameter vector p has the wrong shape or contains NaN/inf."""


class QPInfeasible(QPError):
    """The solver certified (primal) infeasibility of the QP at this parameter."""


class QPSolverFailed(QPError):
    """The solver stopped without a solution it vouches for (max iterations, numerics...)."""


class ExplicitTooLarge(QPParameterError):
    """The explicit law over the requested box has more critical regions than allowed."""


class SettingsError(QPParameterError):
    """An MPC setting is out of range (names the field, e.g. ``Nu``)."""

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"{field}: {problem}")
