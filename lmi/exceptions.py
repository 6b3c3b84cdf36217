"""Typed errors of the ``lmi`` package.

Hierarchy::

    LMIError
    ├── InfeasibleByConstruction   the printed inequality cannot hold (structural proof, no solver)
    ├── Infeasible                 the solver *claims* infeasibility (not a proof by itself)
    │   └── ProvenInfeasible       ... and its dual certificate checked in numpy (lmi.farkas)
    ├── SolverFailed               the solver did not return a usable point (inaccurate, error, ...)
    └── StructureError             an assembled block matrix is not symmetric / badly sized
"""

from __future__ import annotations


class LMIError(Exception):
    """Base class of all errors raised by :mod:`lmi`."""


class InfeasibleByConstruction(LMIError):
    """The inequality as printed is infeasible (or undefined) for structural reasons.

    Attributes
    ----------
    block:
        The block that proves it, e.g. ``"Ω(3,3) = T·B_δᵀP₂B_δ"``.
    equation:
        Thesis equation number, e.g. ``"(5-76)"``.
    reason:
        Why that block makes ``Σ ≺ 0`` impossible.
    """

    def __init__(self, block: str, equation: str, reason: str) -> None:
        self.block = block
        self.equation = equation
        self.reason = reason
        super().__init__(f"infeasible by construction: block {block} of {equation}: {reason}")


class _SolverReport(LMIError):
    """What an SDP solver reported on ``what``: its ``status``, its name and a ``detail``."""

    def __init__(self, what: str, status: str, solver: str, detail: str, message: str) -> None:
        self.what = what
        self.status = status
        self.solver = solver
        self.detail = detail
        super().__init__(message)


class Infeasible(_SolverReport):
    """The SDP solver reported (primal) infeasibility of the assembled LMI.

    A solver's status is not a proof: only :class:`ProvenInfeasible` (certificate checked in
    numpy) and :class:`InfeasibleByConstruction` are. ``detail`` says why the claim could not be
    confirmed (e.g. the certificate check, or an active bound on the decision variables).
    """

    def __init__(self, what: str, status: str, solver: str, detail: str = "") -> None:
        msg = f"infeasible: {what} (solver {solver} status {status!r})"
        super().__init__(what, status, solver, detail, msg + (f": {detail}" if detail else ""))


class ProvenInfeasible(Infeasible):
    """Infeasibility proven by a dual (Farkas-type) certificate checked in numpy.

    ``certificate`` is the :class:`lmi.farkas.FarkasCertificate`; its ``meaning()`` is part of
    the message.
    """

    def __init__(self, what: str, status: str, solver: str, certificate: object) -> None:
        self.certificate = certificate
        super().__init__(what, status, solver, certificate.meaning())  # type: ignore[attr-defined]


class SolverFailed(_SolverReport):
    """The solver did not return a usable point.

    ``optimal_inaccurate`` and ``infeasible_inaccurate`` end up here: an inaccurate status is
    never treated as success (nor as a proof of infeasibility).
    """

    def __init__(self, what: str, status: str, solver: str, detail: str = "") -> None:
        msg = f"solver {solver} failed on {what}: status {status!r}"
        super().__init__(what, status, solver, detail, msg + (f" ({detail})" if detail else ""))


class StructureError(LMIError, ValueError):
    """A block matrix handed to the assembler is not symmetric or its sizes do not match."""
