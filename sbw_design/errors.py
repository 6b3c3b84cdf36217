"""Typed errors of the domain layer; the CLI maps them to exit codes.

Exit codes (ARCHITECTURE.md): 2 bad input, 3 infeasible design, 4 verification failed.
"""

from __future__ import annotations


class SbwError(Exception):
    """Base class of sbw_design errors."""

    exit_code = 1


class InputError(SbwError, ValueError):
    """Bad user input: names the field and what is wrong (exit 2)."""

    exit_code = 2

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"{field}: {problem}")


class PlantError(InputError):
    """A plant specification is malformed (exit 2)."""


class GainFileError(InputError):
    """A gain file is malformed or inconsistent (exit 2)."""


class VerificationFailed(SbwError):
    """A certificate does not hold (exit 4)."""

    exit_code = 4


class QPFailed(SbwError):
    """An MPC QP could not be solved: exit 3 when infeasible, 4 on a solver failure."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code
