"""Controllers from gain files: every reader verifies first, then builds from the file alone.

:func:`trusted_gainfile` is the one gate every command that takes a gain file passes
(``verify``, ``codegen``, ``step``, ``simulate --gains``, ``wordlength --gains``): read (size,
strict JSON, digest, strict structure), verify from first principles
(:func:`sbw_design.design.verify.verify_gainfile`), compare an optional ``--plant`` with the
file's plant, check the file fits the controller; it returns the file and its verification,
whose δ-model (the verifier's own c2δ) the controller is built on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from codegen.program import Program, expand_qp
from mpc_qp.settings import MPCSettings
from sbw_design.control.controllers import build_program, check_names, required_theorem
from sbw_design.design import theorems
from sbw_design.design.gainfile import GainFile, load_gainfile
from sbw_design.design.verify import Verification, verify_gainfile
from sbw_design.errors import InputError, VerificationFailed
from sbw_design.model.plant import first_difference, load_plant

__all__ = ["Trusted", "check_fits", "default_controller", "trusted_gainfile",
           "controller_program", "qp_options"]


@dataclass(frozen=True)
class Trusted:
    """A gain file that passed verification, with the verification (model, numbers)."""

    gainfile: GainFile
    verification: Verification

    @property
    def plant(self) -> Any:
        return self.gainfile.plant


def check_fits(gf: GainFile, theorem: str | None, what: str, T: float | None = None) -> None:
    """Refuse (InputError naming ``--gains``) a gain file that is not of ``theorem`` (None:
    any), which ``what`` needs, or, when ``T`` is given, designed at another sampling period."""
    if theorem is not None and gf.theorem != theorem:
        raise InputError("--gains", f"{what} needs Theorem {theorem} gains, the file has "
                         f"Theorem {gf.theorem}")
    if T is not None and abs(gf.T - T) > 1e-12 * T:
        raise InputError("--gains", f"designed for T = {gf.T}, but --T is {T}")


def default_controller(theorem: str) -> tuple[str, str]:
    """(controller, scheme) a file of ``theorem`` runs by default: the theorem's first use."""
    uses = theorems.get(theorem).uses
    if not uses:
        raise InputError("--controller", f"no controller uses Theorem {theorem} gains")
    return uses[0].controller, uses[0].scheme


def trusted_gainfile(path: Any, *, plant: str | None = None, controller: str | None = None,
                     scheme: str | None = None, T: float | None = None,
                     nothing: str = "nothing written") -> Trusted:
    """Read and verify a gain file; VerificationFailed (exit 4) when it does not verify or
    ``plant`` differs from the file's plant, InputError (exit 2) when it does not fit
    ``controller``/``scheme`` or ``T``."""
    gf, _ = load_gainfile(path)
    if controller is not None:
        check_names(controller, scheme or "5.4")
        check_fits(gf, required_theorem(controller, scheme or "5.4"),
                   f"{controller} (scheme {scheme or '5.4'})", T)
    else:
        check_fits(gf, None, "", T)
    if plant is not None:
        diff = first_difference(load_plant(plant), gf.plant)
        if diff:
            raise VerificationFailed(f"{path}: --plant {plant} is not the gain file's plant "
                                     f"{gf.plant.name!r}: first difference {diff} ({nothing})")
    v = verify_gainfile(gf)
    if not v.holds:
        raise VerificationFailed(f"{path}: Theorem {gf.theorem} gain file does not verify: "
                                 + "; ".join(v.reasons) + f" ({nothing})")
    return Trusted(gf, v)


def qp_options(iters: int, restart: int) -> tuple[int, int | None]:
    """Embedded QP iterations (1…10000) and momentum restart period (0: plain FISTA → None)."""
    if isinstance(iters, bool) or not 1 <= iters <= 10_000:
        raise InputError("--qp-iters", f"must be an integer in 1…10000, got {iters}")
    if not 0 <= restart <= 10_000:
        raise InputError("--qp-restart", f"must lie in 0…10000 (0: plain FISTA), got {restart}")
    return iters, (restart or None)


def controller_program(gains: Any, controller: str | None, scheme: str | None,
                       plant: str | None, settings: MPCSettings, qp_iters: int,
                       qp_restart: int, *, nothing: str = "no code emitted",
                       expand: bool = True) -> tuple[Program, Trusted]:
    """Verified gain file → controller Program (QP expanded into the embedded method, unless
    ``expand`` is False: then the QPSolve op is kept for ``codegen.qp_embed.embed_qp``), built
    on the verifier's δ-model; ``controller``/``scheme`` None: the theorem's default."""
    iters, restart = qp_options(qp_iters, qp_restart)
    if controller is not None:
        check_names(controller, scheme or "5.4")
    tr = trusted_gainfile(gains, plant=plant, controller=controller, scheme=scheme,
                          nothing=nothing)
    if controller is None:
        controller, dflt = default_controller(tr.gainfile.theorem)
        scheme = scheme or dflt
    scheme = scheme or "5.4"
    check_fits(tr.gainfile, required_theorem(controller, scheme),
               f"{controller} (scheme {scheme})")
    prog = build_program(controller, tr.verification.model, dict(tr.gainfile.gains),
                         scheme=scheme, settings=settings)
    return (expand_qp(prog, iters=iters, restart=restart) if expand else prog), tr
