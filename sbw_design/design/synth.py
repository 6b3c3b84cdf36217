"""Plant + theorem + form + T -> certified gain file (the application side of :mod:`lmi`).

:func:`design` runs one LMI synthesis (Theorems 5.1–5.3, ``printed`` or ``repaired`` form) on
the δ-model of a plant and packs the gains, the numpy certificate and the solver report into a
:class:`~sbw_design.design.gainfile.GainFile`. :func:`verify_gainfile` re-derives the
δ-model from the
file's continuous plant and re-runs the certificate. :func:`sweep` runs one design over many
T, reusing the compiled CVXPY problem (Parameters) where the form allows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from types import SimpleNamespace
from typing import Any

import numpy as np

from lmi import theorem51, theorem52, theorem53
from lmi.certificate import (
    Certificate,
    check_theorem51,
    check_theorem52,
    check_theorem53,
    fault_estimate_dc_gain_51,
)
from lmi.core import Design
from lmi.exceptions import InfeasibleByConstruction, LMIError
from lmi.uncertainty import Uncertainty
from sbw_design.design.gainfile import GainFile, inputs_sha256
from sbw_design.errors import InputError, SbwError
from sbw_design.model.delta import c2delta, check_T

THEOREMS = ("5.1", "5.2", "5.3")
FORMS = ("repaired", "printed")
GAIN_NAMES = {"5.1": ("L", "Gamma", "theta"), "5.2": ("K", "L", "G"), "5.3": ("K", "L", "H")}
#: f̂_ss/f below which a Theorem 5.1 design is reported as biased (spec ch5-thm51.md §7)
BIAS_WARN = 0.9


def default_decay(T: float) -> float:
    """Default decay rate α [1/s] of the repaired LMIs: min(30, 0.5/T).

    The repaired forms certify |1 + Tλ|² ≤ 1 − αT for every error eigenvalue. α = 1 gives gains
    too slow to track (the observer barely corrects); α = min(30, 0.5/T) is an error-decay time
    constant of ~33 ms, capped so that αT ≤ 0.5 at coarse sampling.
    """
    return float(min(30.0, 0.5 / T))


class DesignInfeasible(SbwError):
    """No certified design: infeasible (by construction or solver) or solver failure (exit 3)."""

    exit_code = 3


@dataclass(frozen=True)
class DesignOptions:
    """Options of one synthesis; defaults are the documented project defaults.

    solver: "clarabel" | "scs"; decay: α (1/s), certified |1+Tλ|² ≤ 1 − αT (None:
    :func:`default_decay` of the design's T); theta: θ of
    Theorem 5.1 (thesis −1.1); operator: "delta" | "shift" (5.1/5.2 repaired only); margin:
    strictness margin (None = solver default); seed: seed of the Theorem 5.3 F-sampling;
    n_samples: number of F draws.
    """

    solver: str = "clarabel"
    decay: float | None = None
    theta: float = theorem51.THETA_THESIS
    operator: str = "delta"
    margin: float | None = None
    seed: int = 0
    n_samples: int = 200

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _validate(theorem: str, form: str, T: float, opts: DesignOptions) -> float:
    if theorem not in THEOREMS:
        raise InputError("theorem", f"must be one of {', '.join(THEOREMS)}, got {theorem!r}")
    if form not in FORMS:
        raise InputError("form", f"must be one of {', '.join(FORMS)}, got {form!r}")
    T = check_T(T)
    if opts.solver.lower() not in ("clarabel", "scs"):
        raise InputError("solver", f"must be clarabel or scs, got {opts.solver!r}")
    if opts.decay is not None and not (np.isfinite(opts.decay) and opts.decay >= 0
                                       and opts.decay * T < 1):
        raise InputError("decay", f"needs 0 <= decay and decay*T < 1, got {opts.decay}")
    if opts.operator not in ("delta", "shift"):
        raise InputError("operator", f"must be delta or shift, got {opts.operator!r}")
    if opts.operator == "shift" and (form != "repaired" or theorem == "5.3"):
        raise InputError("operator", "shift is available for the repaired 5.1 and 5.2 forms")
    if theorem == "5.1" and not (-2.0 / T < opts.theta < 0):
        raise InputError("theta", f"must lie in (-2/T, 0), got {opts.theta}")
    return T


def plant_uncertainty(plant: Any) -> Uncertainty:
    """The plant's ``[uncertainty]`` table (E1, M1, E2, M2, E3, M3) or the documented default."""
    n, m, p = plant.A.shape[0], plant.B.shape[1], plant.C.shape[0]
    table = getattr(plant, "uncertainty", None) or {}
    if not table:
        return Uncertainty.default(n, m, p)
    try:
        return Uncertainty.from_mapping(table, n, m, p)
    except ValueError as exc:
        field, _, problem = str(exc).partition(": ")
        raise InputError(field, problem) from exc


def resolved(opts: DesignOptions, T: float) -> DesignOptions:
    """``opts`` with ``decay=None`` replaced by :func:`default_decay` at T (bad T left to
    validation)."""
    if opts.decay is not None:
        return opts
    try:
        return replace(opts, decay=default_decay(float(T)))
    except (TypeError, ValueError, ZeroDivisionError):
        return replace(opts, decay=1.0)


def _raise_design_error(exc: LMIError, theorem: str, form: str) -> None:
    if isinstance(exc, InfeasibleByConstruction):
        raise DesignInfeasible(
            f"Theorem {theorem} ({form}) is {exc}") from exc
    raise DesignInfeasible(f"Theorem {theorem} ({form}): {exc}") from exc


def synthesize(plant: Any, theorem: str, form: str, T: float,
               options: DesignOptions | None = None) -> Design:
    """Run one synthesis on ``plant`` at T (s); returns the :class:`lmi.core.Design`.

    Raises :class:`InputError` (exit 2) on bad input and :class:`DesignInfeasible` (exit 3) when
    the LMI is infeasible by construction, infeasible, or the solver fails.
    """
    opts = resolved(options or DesignOptions(), T)
    T = _validate(theorem, form, T, opts)
    dm = c2delta(plant, T)
    kw: dict[str, Any] = {"solver": opts.solver.lower(), "margin": opts.margin}
    try:
        if theorem == "5.1":
            if form == "printed":
                return theorem51.printed(dm.A, dm.B, dm.C, dm.E, T, theta=opts.theta, **kw)
            return theorem51.repaired(dm.A, dm.B, dm.C, dm.E, T, theta=opts.theta,
                                      decay=opts.decay, operator=opts.operator, **kw)
        if not np.allclose(dm.E, dm.B):
            raise InputError("E", f"Theorem {theorem} models the fault through B (E must equal B)")
        if theorem == "5.2":
            if form == "printed":
                return theorem52.printed(dm.A, dm.B, dm.C, None, T, **kw)
            return theorem52.repaired(dm.A, dm.B, dm.C, None, T, decay=opts.decay,
                                      operator=opts.operator, **kw)
        unc = plant_uncertainty(plant)
        if form == "printed":
            return theorem53.printed(dm.A, dm.B, dm.C, None, T, uncertainty=unc, **kw)
        return theorem53.repaired(dm.A, dm.B, dm.C, None, T, uncertainty=unc, decay=opts.decay,
                                  rng=np.random.default_rng(opts.seed),
                                  n_samples=opts.n_samples, **kw)
    except LMIError as exc:
        _raise_design_error(exc, theorem, form)
        raise  # pragma: no cover


def certificate_record(d: Design) -> dict[str, Any]:
    """The gain file's ``certificate`` object: holds, margins, ρ, solver, status, times, P's."""
    rec = d.certificate.to_dict()
    rec.update({
        "solver": d.solver[0].solver if d.solver else None,
        "status": [s.status for s in d.solver],
        "solve_time": float(sum(s.solve_time for s in d.solver)),
        "wall_time": d.solve_time,
        "solves": [s.to_dict() for s in d.solver],
        "operator": d.operator,
        "lyapunov": {k: (np.asarray(v).tolist() if np.ndim(v) else float(v))
                     for k, v in d.lyapunov.items()},
        "settings": d.settings,
    })
    return rec


def design(plant: Any, theorem: str, form: str, T: float,
           options: DesignOptions | None = None) -> GainFile:
    """Synthesise and pack into a :class:`GainFile` (raises as :func:`synthesize`)."""
    opts = resolved(options or DesignOptions(), T)
    d = synthesize(plant, theorem, form, T, opts)
    dm = c2delta(plant, d.T)
    cont = {"A": plant.A, "B": plant.B, "C": plant.C, "E": plant.E}
    cert = certificate_record(d)
    if theorem == "5.1":
        cert["fault_estimate_dc_gain"] = fault_estimate_dc_gain_51(
            dm.A, dm.C, dm.E, d.gains["L"], d.gains["Gamma"], d.gains["theta"])
    return GainFile(
        theorem=theorem, form=form, T=d.T, plant_name=plant.name, continuous=cont,
        delta={"A": dm.A, "B": dm.B, "C": dm.C, "E": dm.E},
        gains={k: np.atleast_2d(d.gains[k]) for k in GAIN_NAMES[theorem]},
        certificate=cert,
        provenance={"options": opts.to_dict(),
                    "inputs_sha256": inputs_sha256(cont, d.T, opts.to_dict())},
    )


def printed_obstruction(theorem: str, T: float, settings: dict[str, Any]) -> str | None:
    """Why the printed form of ``theorem`` is infeasible by construction at T (None if it is
    not): the structural checks of lmi.theorem51/52/53 (5.1 with the file's ε₃, else the
    thesis's)."""
    try:
        if theorem == "5.1":
            eps = settings.get("eps") or theorem51.EPS_THESIS
            theorem51.structural_check(T, float(eps[2]))
        elif theorem == "5.2":
            theorem52.structural_check(T)
        else:
            theorem53.structural_check(T)
    except InfeasibleByConstruction as exc:
        return str(exc)
    return None


def verify_gainfile(gf: GainFile, *, seed: int = 0, n_samples: int = 200) -> Certificate:
    """Re-derive the δ-model from ``gf.continuous`` at ``gf.T`` and re-run the certificate.

    Uses the Lyapunov matrices stored in the file (if any) to re-evaluate the assembled LMIs at
    the file's gains; Theorem 5.3 also samples F_i (``seed``) with the stored uncertainty (or
    the default). A stored δ-model that differs from the re-derived one is a failure reason.
    """
    if gf.theorem not in THEOREMS:
        raise InputError("theorem", f"unknown theorem {gf.theorem!r}")
    for name in GAIN_NAMES[gf.theorem]:
        if name not in gf.gains:
            raise InputError(f"gains.{name}", "missing")
    c = gf.continuous
    E = c.get("E", c["B"])
    dm = c2delta(SimpleNamespace(A=c["A"], B=c["B"], C=c["C"], E=E), gf.T)
    rec = dict(gf.certificate or {})
    lyap = rec.get("lyapunov") or None
    settings = rec.get("settings") or {}
    decay = float(settings.get("decay", 0.0)) if lyap else 0.0
    g = gf.gains
    try:
        if gf.theorem == "5.1":
            cert = check_theorem51(dm.A, dm.C, dm.E, gf.T, g["L"], g["Gamma"],
                                   float(np.asarray(g["theta"]).ravel()[0]),
                                   lyapunov=lyap if lyap and "P_o" in lyap else None, decay=decay)
        elif gf.theorem == "5.2":
            cert = check_theorem52(dm.A, dm.B, dm.C, gf.T, g["K"], g["L"], g["G"],
                                   lyapunov=lyap, decay=decay)
        else:
            n, m, p = dm.A.shape[0], dm.B.shape[1], dm.C.shape[0]
            unc_d = settings.get("uncertainty")
            unc = (Uncertainty.from_mapping(unc_d, n, m, p) if unc_d
                   else Uncertainty.default(n, m, p))
            cert = check_theorem53(dm.A, dm.B, dm.C, gf.T, g["K"], g["L"], g["H"],
                                   uncertainty=unc, lyapunov=lyap, decay=decay,
                                   rng=np.random.default_rng(seed), n_samples=n_samples)
    except ValueError as exc:
        raise InputError("gains", str(exc)) from exc
    reasons = list(cert.reasons)
    if gf.form == "printed":
        why = printed_obstruction(gf.theorem, gf.T, settings)
        if why:
            reasons.append(f"form 'printed' cannot hold a certified design: Theorem "
                           f"{gf.theorem} as printed is {why}")
    for key in ("A", "B", "C"):
        stored = gf.delta.get(key) if gf.delta else None
        if stored is not None and (np.shape(stored) != np.shape(getattr(dm, key)) or not
                                   np.allclose(stored, getattr(dm, key), rtol=1e-9, atol=1e-12)):
            reasons.append(f"stored delta.{key} differs from c2delta(continuous, T)")
    if reasons != list(cert.reasons):
        cert = Certificate(cert.theorem, False, cert.spectral_radius, cert.margins,
                           cert.lmi_max_eig, cert.robust, tuple(reasons))
    return cert


def sweep(plant: Any, theorem: str, form: str, Ts: Sequence[float],
          options: DesignOptions | None = None) -> list[dict[str, Any]]:
    """One design per T; rows {T, status, holds, spectral_radius, margins, gain norms, time}.

    For the repaired forms the CVXPY problem is compiled once per decay rate (``decay=None``:
    :func:`default_decay` of each T) and re-solved with new Parameter
    values (A_δ, B_δ, √T·A_δ, ... change with T); each re-solve is a cold Clarabel start
    (:func:`lmi.core.solve`), so a row equals the fresh :func:`synthesize` design at that T.
    Failures are rows, not exceptions.
    """
    opts = options or DesignOptions()
    Ts = [_validate(theorem, form, T, resolved(opts, T)) for T in Ts]
    rows: list[dict[str, Any]] = []
    m = plant.B.shape[1]
    kw = {"solver": opts.solver.lower(), "margin": opts.margin}
    cache: dict[float, Any] = {}  # one compiled problem per decay rate

    def compiled_for(decay: float) -> Any:
        if form != "repaired":
            return None
        if decay not in cache:
            if theorem == "5.1":
                cache[decay] = theorem51.Repaired51(plant.C, plant.E.shape[1], theta=opts.theta,
                                                    decay=decay, operator=opts.operator, **kw)
            elif theorem == "5.2":
                cache[decay] = theorem52.Repaired52(plant.C, m, decay=decay,
                                                    operator=opts.operator, **kw)
            else:
                cache[decay] = theorem53.Repaired53(plant.C, m,
                                                    uncertainty=plant_uncertainty(plant),
                                                    decay=decay, **kw)
        return cache[decay]

    for T in Ts:
        compiled = compiled_for(resolved(opts, T).decay)
        row: dict[str, Any] = {"T": T}
        try:
            if compiled is None:
                d = synthesize(plant, theorem, form, T, opts)
            else:
                dm = c2delta(plant, T)
                try:
                    if theorem == "5.1":
                        d = compiled.design(dm.A, dm.C, dm.E, T)
                    elif theorem == "5.2":
                        d = compiled.design(dm.A, dm.B, dm.C, T)
                    else:
                        d = compiled.design(dm.A, dm.B, dm.C, T,
                                            rng=np.random.default_rng(opts.seed),
                                            n_samples=opts.n_samples)
                except LMIError as exc:
                    _raise_design_error(exc, theorem, form)
            row.update({
                "decay": resolved(opts, T).decay,
                "status": "certified" if d.certificate.holds else "not certified",
                "holds": d.certificate.holds,
                "spectral_radius": d.certificate.spectral_radius,
                "margins": d.certificate.margins,
                "gain_norms": {k: float(np.linalg.norm(v)) for k, v in d.gains.items()},
                "time": d.solve_time,
            })
        except DesignInfeasible as exc:
            row.update({"status": "infeasible/failed", "holds": False, "message": str(exc)})
        rows.append(row)
    return rows
