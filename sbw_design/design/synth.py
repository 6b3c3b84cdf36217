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
from typing import Any

import numpy as np

from lmi import theorem51
from lmi.certificate import augmented_observer
from lmi.core import Design
from lmi.diagnosis import diagnose
from lmi.exceptions import InfeasibleByConstruction, LMIError, ProvenInfeasible
from sbw_design.design import plant_aware, theorems
from sbw_design.design.gainfile import GainFile, inputs_sha256
from sbw_design.design.verify import (
    Verification,
    plant_uncertainty,
    recomputed_claims,
    verify_gainfile,
)
from sbw_design.errors import InputError, SbwError
from sbw_design.model.delta import DeltaModel, c2delta, check_T

__all__ = ["FORMS", "BIAS_WARN", "DesignInfeasible", "DesignUndecided", "DesignOptions",
           "default_decay",
           "synthesize", "design", "design_verified", "verify_gainfile", "sweep",
           "plant_uncertainty", "printed_obstruction", "certificate_record", "resolved",
           "gain_names"]

FORMS = ("repaired", "printed")
#: f̂_ss/f below which a Theorem 5.1 design is reported as biased
BIAS_WARN = 0.9


def gain_names(theorem: str) -> tuple[str, ...]:
    """The gains a theorem's gain file carries (registry)."""
    return theorems.get(theorem).gain_names


def default_decay(T: float) -> float:
    """Thesis-setting decay rate α [1/s] of the repaired LMIs: min(30, 0.5/T) (the default of
    ``DesignOptions(auto=False)``, used by the report and the thesis runs; ``sbw-design synth``
    defaults to the plant-aware search of :mod:`sbw_design.design.plant_aware`).

    The repaired forms certify |1 + Tλ|² ≤ 1 − αT for every error eigenvalue. α = 1 gives gains
    too slow to track (the observer barely corrects); α = min(30, 0.5/T) is an error-decay time
    constant of ~33 ms, capped so that αT ≤ 0.5 at coarse sampling.
    """
    return float(min(30.0, 0.5 / T))


class DesignInfeasible(SbwError):
    """No certified design, *proven*: a structural proof or a numpy-checked dual certificate
    (exit 3). :class:`DesignUndecided` (exit 5) is the subclass for "no design found, nothing
    proven"."""

    exit_code = 3


class DesignUndecided(DesignInfeasible):
    """No certified design and no proof of infeasibility: the solver failed, ended inaccurate,
    claimed infeasibility without a certificate that checks out, or a bound on the decision
    variables was active (exit 5). The message carries a diagnosis and what to try;
    ``diagnosis`` holds it as :class:`lmi.diagnosis.Diagnosis` (None if unavailable)."""

    exit_code = 5
    diagnosis: Any = None


@dataclass(frozen=True)
class DesignOptions:
    """Options of one synthesis; defaults are the documented project defaults.

    solver: "clarabel" | "scs"; decay: α (1/s), certified |1+Tλ|² ≤ 1 − αT (None:
    :func:`default_decay` of the design's T); theta: θ of
    Theorem 5.1 (thesis −1.1); operator: "delta" | "shift" (5.1/5.2 repaired only); margin:
    strictness margin (None = solver default); seed: seed of the Theorem 5.3 F-sampling;
    n_samples: number of F draws; auto: plant-aware defaults for the repaired forms
    (:mod:`sbw_design.design.plant_aware`: unit-free coordinates, ``decay=None`` = the largest
    certified decay up to min(0.5/T, 10·ω), relative Theorem 5.3 uncertainty).
    """

    solver: str = "clarabel"
    decay: float | None = None
    theta: float = theorem51.THETA_THESIS
    operator: str = "delta"
    margin: float | None = None
    seed: int = 0
    n_samples: int = 200
    auto: bool = False

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _validate(theorem: str, form: str, T: float, opts: DesignOptions
              ) -> tuple[theorems.TheoremSpec, float]:
    spec = theorems.get(theorem)
    if form not in spec.forms:
        raise InputError("form", f"must be one of {', '.join(spec.forms)}, got {form!r}")
    T = check_T(T)
    if not isinstance(opts.solver, str) or opts.solver.lower() not in ("clarabel", "scs"):
        raise InputError("solver", f"must be clarabel or scs, got {opts.solver!r}")
    if opts.decay is not None and not (np.isfinite(opts.decay) and opts.decay >= 0
                                       and opts.decay * T < 1):
        raise InputError("decay", f"needs 0 <= decay and decay*T < 1, got {opts.decay}")
    if opts.operator not in ("delta", "shift"):
        raise InputError("operator", f"must be delta or shift, got {opts.operator!r}")
    if opts.operator != "delta" and (form != "repaired" or opts.operator not in spec.operators):
        raise InputError("operator", f"{opts.operator} is not available for Theorem {theorem} "
                                     f"({form}); operators: {', '.join(spec.operators)}")
    if spec.has_theta and not (np.isfinite(opts.theta) and -2.0 / T < opts.theta < 0):
        raise InputError("theta", f"must lie in (-2/T, 0), got {opts.theta}")
    if isinstance(opts.seed, bool) or not isinstance(opts.seed, int) or opts.seed < 0:
        raise InputError("seed", f"must be an integer >= 0, got {opts.seed!r}")
    if isinstance(opts.n_samples, bool) or not 0 <= opts.n_samples <= 100_000:
        raise InputError("n_samples", f"must lie in 0…100000, got {opts.n_samples!r}")
    return spec, T


def resolved(opts: DesignOptions, T: float) -> DesignOptions:
    """``opts`` with ``decay=None`` replaced by :func:`default_decay` at T (bad T left to
    validation)."""
    if opts.decay is not None or opts.auto:
        return opts
    try:
        return replace(opts, decay=default_decay(float(T)))
    except (TypeError, ValueError, ZeroDivisionError):
        return replace(opts, decay=1.0)


def _raise_design_error(exc: LMIError, theorem: str, form: str, dm: Any = None,
                        decay: float | None = None) -> None:
    """Map an LMI error to exit 3 (proven: structure or checked certificate) or exit 5."""
    if isinstance(exc, InfeasibleByConstruction):
        raise DesignInfeasible(
            f"Theorem {theorem} ({form}) is {exc}") from exc
    if isinstance(exc, ProvenInfeasible):
        raise DesignInfeasible(f"Theorem {theorem} ({form}) proven {exc}") from exc
    diag, d = "", None
    if dm is not None:
        try:
            d = diagnosis(theorem, dm, float(decay or 0.0))
            diag = " Diagnosis: " + d.text()
        except (ValueError, np.linalg.LinAlgError):  # pragma: no cover - diagnosis is best effort
            diag = ""
    err = DesignUndecided(f"Theorem {theorem} ({form}) undecided (no certified design, "
                          f"nothing proven): {exc}.{diag}")
    err.diagnosis = d
    raise err from exc


def diagnosis(theorem: str, dm: Any, decay: float, theta: float = theorem51.THETA_THESIS
              ) -> Any:
    """:class:`lmi.diagnosis.Diagnosis` of a theorem's controller/observer pairs at ``decay``."""
    spec = theorems.get(theorem)
    if spec.has_theta:
        Ao, Co = augmented_observer(dm.A, dm.E, dm.C, theta)
        return diagnose(dm.A, None, Ao, Co, dm.T, decay)
    Ao, Co = augmented_observer(dm.A, dm.B, dm.C)
    return diagnose(dm.A, dm.B, Ao, Co, dm.T, decay)


def _args(spec: theorems.TheoremSpec, plant: Any, opts: DesignOptions) -> theorems.SynthArgs:
    return theorems.SynthArgs(solver=opts.solver.lower(), margin=opts.margin,
                              decay=float(opts.decay if opts.decay is not None else 1.0),
                              theta=opts.theta, operator=opts.operator, seed=opts.seed,
                              n_samples=opts.n_samples,
                              uncertainty=plant_uncertainty(plant) if spec.robust else None)


def _synthesize(plant: Any, theorem: str, form: str, T: float, opts: DesignOptions
                ) -> tuple[Design, DeltaModel]:
    opts = resolved(opts, T)
    spec, T = _validate(theorem, form, T, opts)
    dm = c2delta(plant, T)
    if spec.fault_through_B and not np.allclose(dm.E, dm.B):
        raise InputError("E", f"Theorem {theorem} models the fault through B (E must equal B)")
    args = _args(spec, plant, opts)
    if opts.auto and form == "repaired":
        return _synthesize_auto(plant, spec, T, opts, dm, args), dm
    try:
        fn = spec.synth_printed if form == "printed" else spec.synth_repaired
        return fn(dm, T, args), dm
    except LMIError as exc:
        _raise_design_error(exc, theorem, form, dm, opts.decay)
        raise  # pragma: no cover


def _synthesize_auto(plant: Any, spec: theorems.TheoremSpec, T: float, opts: DesignOptions,
                     dm: DeltaModel, args: theorems.SynthArgs) -> Design:
    """The plant-aware repaired design (:mod:`sbw_design.design.plant_aware`)."""
    s = plant_aware.scaling_of(spec, plant)
    table = plant_uncertainty(plant) if spec.robust and getattr(plant, "uncertainty", None) \
        else None
    target, omega = plant_aware.target_of(spec, plant, T)

    def run(alpha: float, strict: bool = True) -> Design:
        return plant_aware.trial(spec, dm, T, s, replace(args, decay=alpha), table, strict)

    try:
        if opts.decay is not None:  # a failing certificate is refused by the caller (exit 4)
            return run(float(opts.decay), strict=False)
        d, tried = plant_aware.search(run, target)
    except LMIError as exc:
        _raise_design_error(exc, spec.key, "repaired", dm,
                            opts.decay if opts.decay is not None else 0.0)
        raise  # pragma: no cover
    search = {"target": target, "omega": omega, "tried": tried}
    return replace(d, settings={**d.settings, "decay_search": search})


def synthesize(plant: Any, theorem: str, form: str, T: float,
               options: DesignOptions | None = None) -> Design:
    """Run one synthesis on ``plant`` at T (s); returns the :class:`lmi.core.Design`.

    Raises :class:`InputError` (exit 2) on bad input and :class:`DesignInfeasible` (exit 3) when
    the LMI is infeasible by construction, infeasible, or the solver fails.
    """
    return _synthesize(plant, theorem, form, T, options or DesignOptions())[0]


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


def _decay_rule(options: DesignOptions | None) -> str:
    if options is not None and options.decay is not None:
        return "given"
    if options is not None and options.auto:
        return plant_aware.RULE_AUTO
    return "default min(30, 0.5/T)"


def design_verified(plant: Any, theorem: str, form: str, T: float,
                    options: DesignOptions | None = None) -> tuple[GainFile, Verification]:
    """Synthesise, pack into a v2 :class:`GainFile` whose claims are the verifier's numbers,
    and self-check it with the design's own δ-model (c2δ runs once). Raises as
    :func:`synthesize`."""
    opts = resolved(options or DesignOptions(), T)
    d, dm = _synthesize(plant, theorem, form, T, opts)
    spec = theorems.get(theorem)
    cert = certificate_record(d)
    cert.update(spec.derived(dm, spec.canonical(d.gains)))
    design_settings = {"decay": float(d.settings.get("decay", 0.0)),
                       "decay_rule": _decay_rule(options),
                       "theta": float(opts.theta) if spec.has_theta else None,
                       "operator": d.operator, "solver": opts.solver.lower(),
                       "margin": d.settings.get("margin", opts.margin), "seed": opts.seed,
                       "n_samples": opts.n_samples}
    if "scaling" in d.settings:  # a plant-aware design records how it was made
        for key in ("decay_search", "scaling", "uncertainty"):
            if key in d.settings:
                design_settings[key] = d.settings[key]
    cont = {k: getattr(plant, k) for k in ("A", "B", "C", "E", "Bt")}
    gf = GainFile(
        theorem=theorem, form=form, T=d.T, plant=plant,
        gains={k: np.atleast_2d(d.gains[k]) for k in spec.gain_names}, design=design_settings,
        delta={k: getattr(dm, k) for k in ("A", "B", "C", "E", "Bt")}, certificate=cert,
        provenance={"inputs_sha256": inputs_sha256(cont, d.T, opts.to_dict())})
    v = verify_gainfile(gf, model=dm, check_claims=False)
    return replace(gf, claims=recomputed_claims(v)), v


def design(plant: Any, theorem: str, form: str, T: float,
           options: DesignOptions | None = None) -> GainFile:
    """Synthesise and pack into a :class:`GainFile` (raises as :func:`synthesize`)."""
    return design_verified(plant, theorem, form, T, options)[0]


def printed_obstruction(theorem: str, T: float, settings: dict[str, Any]) -> str | None:
    """Why the printed form of ``theorem`` is infeasible by construction at T (None if it is
    not): the theorem's structural check (registry)."""
    return theorems.get(theorem).printed_obstruction(T, settings)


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
    spec = theorems.get(theorem)
    Ts = [_validate(theorem, form, T, resolved(opts, T))[1] for T in Ts]
    rows: list[dict[str, Any]] = []
    cache: dict[float, Any] = {}  # one compiled problem per decay rate

    def compiled_for(decay: float) -> Any:
        if form != "repaired" or spec.compile_repaired is None or opts.auto:
            return None
        if decay not in cache:
            cache[decay] = spec.compile_repaired(plant,
                                                 _args(spec, plant, replace(opts, decay=decay)))
        return cache[decay]

    for T in Ts:
        ropts = resolved(opts, T)
        compiled = compiled_for(ropts.decay)
        row: dict[str, Any] = {"T": T}
        try:
            if compiled is None:
                d = synthesize(plant, theorem, form, T, opts)
            else:
                try:
                    d = spec.design_compiled(compiled, c2delta(plant, T), T,
                                             _args(spec, plant, ropts))
                except LMIError as exc:
                    _raise_design_error(exc, theorem, form, c2delta(plant, T), ropts.decay)
            row.update({
                "decay": float(d.settings.get("decay", ropts.decay or 0.0)),
                "status": "certified" if d.certificate.holds else "not certified",
                "holds": d.certificate.holds,
                "spectral_radius": d.certificate.spectral_radius,
                "margins": d.certificate.margins,
                "gain_norms": {k: float(np.linalg.norm(v)) for k, v in d.gains.items()},
                "time": d.solve_time,
            })
        except DesignUndecided as exc:
            row.update({"status": "undecided", "holds": False, "message": str(exc)})
        except DesignInfeasible as exc:
            row.update({"status": "infeasible", "holds": False, "message": str(exc)})
        rows.append(row)
    return rows
