"""Controller programs from gain files: the one check that a gain file fits a controller, and
the program ``codegen``, ``step`` and the studies run (QP expanded for the embedded targets)."""

from __future__ import annotations

from typing import Any

import numpy as np

from codegen.program import Program, expand_qp
from mpc_qp.settings import MPCSettings
from sbw_design.control.controllers import build_program, check_names, required_theorem
from sbw_design.design.gainfile import GainFile, read_gainfile
from sbw_design.design.synth import verify_gainfile
from sbw_design.errors import InputError, VerificationFailed
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import BUILTIN_NAMES, builtin, load_plant

__all__ = ["check_fits", "plant_of", "verified_gainfile", "controller_program", "qp_options"]


def check_fits(gf: GainFile, theorem: str | None, what: str, T: float | None = None) -> None:
    """Refuse (InputError naming ``--gains``) a gain file that is not of ``theorem`` (None:
    any), which ``what`` needs, or, when ``T`` is given, designed at another sampling period."""
    if theorem is not None and gf.theorem != theorem:
        raise InputError("--gains", f"{what} needs Theorem {theorem} gains, the file has "
                         f"Theorem {gf.theorem}")
    if T is not None and abs(gf.T - T) > 1e-12 * T:
        raise InputError("--gains", f"designed for T = {gf.T}, but --T is {T}")


def plant_of(gf: GainFile, plant: str | None) -> Any:
    """The plant of the gain file (its built-in name, or ``plant``), checked against it."""
    name = plant or gf.plant_name
    if plant is None and name not in BUILTIN_NAMES:
        raise InputError("--plant", f"the gain file's plant {gf.plant_name!r} is not built in; "
                         "give --plant NAME|FILE.toml")
    p = builtin(name) if plant is None else load_plant(plant)
    for key in ("A", "B", "C"):
        mine = np.asarray(getattr(p, key), dtype=float)
        theirs = np.asarray(gf.continuous[key], dtype=float)
        if mine.shape != theirs.shape or not np.allclose(mine, theirs, rtol=1e-9, atol=1e-12):
            raise InputError("--plant", f"plant {p.name!r} differs from the gain file's "
                             f"continuous {key}")
    return p


def verified_gainfile(path: Any, controller: str | None = None, scheme: str = "5.4", *,
                      nothing: str = "nothing written") -> GainFile:
    """Read a gain file, check it fits ``controller`` (if given) and verify it;
    VerificationFailed (exit 4) when its certificate does not hold."""
    gf = read_gainfile(path)
    if controller is not None:
        check_names(controller, scheme)
        check_fits(gf, required_theorem(controller, scheme), f"{controller} (scheme {scheme})")
    cert = verify_gainfile(gf)
    if not cert.holds:
        raise VerificationFailed(f"{path}: certificate of Theorem {gf.theorem} does not hold: "
                                 + "; ".join(cert.reasons) + f" ({nothing})")
    return gf


def qp_options(iters: int, restart: int) -> tuple[int, int | None]:
    """Embedded QP iterations (≥ 1) and momentum restart period (0: plain FISTA → None)."""
    if isinstance(iters, bool) or iters < 1:
        raise InputError("--qp-iters", f"must be an integer ≥ 1, got {iters}")
    if restart < 0:
        raise InputError("--qp-restart", f"must be ≥ 0 (0: plain FISTA), got {restart}")
    return iters, (restart or None)


def controller_program(gains: Any, controller: str, scheme: str, plant: str | None,
                       settings: MPCSettings, qp_iters: int, qp_restart: int, *,
                       nothing: str = "no code emitted") -> Program:
    """Verified gain file → controller Program with the QP expanded into the embedded method.

    Raises InputError (exit 2) for bad options and VerificationFailed (exit 4) when the
    certificate of the gain file does not hold (the message ends with ``(nothing)``).
    """
    check_names(controller, scheme)
    iters, restart = qp_options(qp_iters, qp_restart)
    gf = verified_gainfile(gains, controller, scheme, nothing=nothing)
    model = c2delta(plant_of(gf, plant), gf.T)
    prog = build_program(controller, model, dict(gf.gains), scheme=scheme, settings=settings)
    return expand_qp(prog, iters=iters, restart=restart)
