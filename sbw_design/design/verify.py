"""Verification of a gain file from first principles: trust the plant and the gains, nothing else.

:func:`verify_gainfile` re-derives the δ-model from the file's continuous plant (c2δ at the
file's T, :mod:`sbw_design.model.delta`), rebuilds the error dynamics from the theorem
registry (:mod:`sbw_design.design.theorems`), and recomputes

* ρ(I + T·A_err) and the decay rate α* the gains actually achieve
  (:func:`lmi.certificate.achieved_decay`: |1 + Tλ|² ≤ 1 − α*T for every error eigenvalue);
* a Lyapunov certificate of its own per block of A_err (:func:`lmi.certificate.lyapunov_matrix`,
  the discrete Lyapunov equation of the decay-shifted loop at α_L = (1 − :data:`DECAY_RTOL`)·α)
  and the theorem's LMIs evaluated at those matrices;
* the derived quantities (Theorem 5.1: f̂/f = κ/(κ + θ));
* for robust theorems (5.3) the robustness claim (docs/formats.md): *for every F_i with
  ‖F_i‖₂ ≤ 1 the error dynamics are δ-stable*. Deterministic part: per block, the Lemma-5.4
  (S-procedure) LMI of the theorem at the recomputed decay-0 Lyapunov matrix, its scalar
  multiplier ε found by :func:`lmi.certificate.best_multiplier`; it holds ⇒ the claim holds for
  all (also time-varying) F. Sampled part: ``design.n_samples`` draws with ``design.seed``
  (half on ‖F_i‖ = 1) must all be δ-stable, and their worst ρ is compared with the file's.

Each claim of the file (stored δ-model, ρ, α*, f̂/f, robustness, design decay) is then checked
against those numbers. The file's ``certificate`` (the solver's record and its Lyapunov
matrices) is reported beside the recomputed values and never used to decide.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lmi import certificate as cert
from lmi.uncertainty import Uncertainty
from sbw_design.design import theorems
from sbw_design.design.gainfile import DELTA_KEYS, SCHEMA, GainFile
from sbw_design.errors import GainFileError, InputError
from sbw_design.model.delta import DeltaModel, c2delta, check_T
from sbw_design.model.plant import BUILTIN_NAMES, builtin, first_difference

__all__ = ["DECAY_RTOL", "CLAIM_RTOL", "Verification", "verify_gainfile", "plant_uncertainty",
           "check_settings", "recomputed_claims"]

#: the verifier certifies decay ≥ (1 − DECAY_RTOL)·α for a file designed with decay α
DECAY_RTOL = 1e-6
#: stored claims (ρ, α*, f̂/f, sampled ρ) must equal the recomputed ones to this relative size
CLAIM_RTOL = 1e-7
#: design.solver values (v1 conversions may not know theirs)
SOLVERS = ("clarabel", "scs", "unknown")
#: how design.decay was chosen
DECAY_RULES = ("given", "default min(30, 0.5/T)", "from the v1 certificate",
               "plant: largest certified decay up to min(0.5/T, 10*omega)")
#: stored δ-model entries must equal c2δ(plant, T) to rtol 1e-9 (scaled by the matrix norm)
DELTA_RTOL = 1e-9


@dataclass(frozen=True)
class Verification:
    """Outcome of :func:`verify_gainfile` (recomputed numbers; ``stored`` for reporting)."""

    holds: bool
    theorem: str
    form: str
    T: float
    model: DeltaModel
    spectral_radius: float
    decay: float
    decay_achieved: float
    margins: dict[str, float]
    derived: dict[str, float]
    robust: dict[str, Any] | None
    lyapunov: dict[str, Any]
    reasons: tuple[str, ...]
    stored: dict[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"holds": self.holds, "theorem": self.theorem, "form": self.form, "T": self.T,
                "spectral_radius": self.spectral_radius, "decay": self.decay,
                "decay_achieved": self.decay_achieved, "margins": dict(self.margins),
                "derived": dict(self.derived),
                "robust": None if self.robust is None else
                {k: v for k, v in self.robust.items() if k != "lyapunov"},
                "reasons": list(self.reasons), "stored": dict(self.stored),
                "notes": list(self.notes)}


def plant_uncertainty(plant: Any) -> Uncertainty:
    """The plant's ``[uncertainty]`` table (E1, M1, E2, M2, E3, M3) or the documented default."""
    n, m, p = plant.A.shape[0], plant.B.shape[1], plant.C.shape[0]
    table = getattr(plant, "uncertainty", None) or {}
    if not table:
        return Uncertainty.default(n, m, p)
    try:
        return Uncertainty.from_mapping(table, n, m, p)
    except ValueError as exc:
        name, _, problem = str(exc).partition(": ")
        raise InputError(name, problem) from exc


def design_uncertainty(gf: GainFile) -> Uncertainty:
    """The uncertainty a robust design was made for: ``design.uncertainty`` (plant-aware
    designs record theirs) or the plant's (:func:`plant_uncertainty`)."""
    table = gf.design.get("uncertainty")
    if not table:
        return plant_uncertainty(gf.plant)
    n, m, p = gf.plant.A.shape[0], gf.plant.B.shape[1], gf.plant.C.shape[0]
    try:
        u = Uncertainty.from_mapping(table, n, m, p)
    except (ValueError, TypeError) as exc:
        name, _, problem = str(exc).partition(": ")
        raise GainFileError(f"design.{name}", problem or "malformed") from exc
    for key, val in u.to_dict().items():
        if not np.all(np.isfinite(np.asarray(val, dtype=float))):
            raise GainFileError(f"design.uncertainty.{key}", "must hold finite numbers")
    return u


def _check_auto_decay(gf: GainFile, spec: theorems.TheoremSpec, decay: float, T: float) -> None:
    """A plant-aware decay must not exceed the target recomputed from the plant."""
    from lmi.scaling import decay_target

    p = gf.plant
    target = decay_target(p.A, p.B, p.C, p.E, T, fault_is_input=spec.fault_through_B)
    if decay > target * (1 + 1e-9):
        raise GainFileError("design.decay", f"decay_rule {DECAY_RULES[3]!r} allows at most "
                                            f"{target:g} at T = {T:g}, got {decay!r}")
    rec = gf.design.get("decay_search") or {}
    if rec and not math.isclose(float(rec.get("target", -1.0)), target, rel_tol=1e-9):
        raise GainFileError("design.decay_search.target", f"must be {target:g} (recomputed "
                                                          "from the plant)")


def check_settings(spec: theorems.TheoremSpec, gf: GainFile) -> float:
    """Refuse meaningless settings (GainFileError naming the field); returns T."""
    T = check_T(gf.T, "T")
    d = gf.design
    decay = d.get("decay")
    if not (isinstance(decay, float | int) and math.isfinite(decay) and decay >= 0):
        raise GainFileError("design.decay", f"must be a finite number >= 0 [1/s], got {decay!r}")
    if not decay * T < 1:
        raise GainFileError("design.decay", f"decay·T = {decay * T:g} must be < 1")
    if d.get("solver") not in SOLVERS:
        raise GainFileError("design.solver", f"must be one of {', '.join(SOLVERS)}, got "
                                             f"{d.get('solver')!r}")
    margin = d.get("margin")
    if margin is not None and not (isinstance(margin, float | int) and 0 < margin < 1):
        raise GainFileError("design.margin", f"must be null or in (0, 1), got {margin!r}")
    if d.get("decay_rule") not in DECAY_RULES:
        raise GainFileError("design.decay_rule", f"must be one of {', '.join(DECAY_RULES)}, "
                                                 f"got {d.get('decay_rule')!r}")
    if d.get("decay_rule") == DECAY_RULES[1] and abs(decay - min(30.0, 0.5 / T)) > 1e-12 * decay:
        raise GainFileError("design.decay", f"decay_rule {DECAY_RULES[1]!r} gives "
                                            f"{min(30.0, 0.5 / T):g} at T = {T:g}, got {decay!r}")
    if d.get("decay_rule") == DECAY_RULES[3]:
        _check_auto_decay(gf, spec, float(decay), T)
    if d.get("operator") not in spec.operators:
        raise GainFileError("design.operator", f"must be one of {', '.join(spec.operators)} "
                                               f"for Theorem {spec.key}, got {d.get('operator')!r}")
    if spec.has_theta:
        th = float(np.asarray(gf.gains["theta"]).ravel()[0])
        if not -2.0 / T < th < 0:
            raise GainFileError("gains.theta", f"θ must lie in (−2/T, 0) = ({-2.0 / T:g}, 0), "
                                               f"got {th:g}")
        if d.get("theta") is None or abs(float(d["theta"]) - th) > 1e-12 * abs(th):
            raise GainFileError("design.theta", f"must equal gains.theta = {th:g}, got "
                                                f"{d.get('theta')!r}")
    elif d.get("theta") is not None:
        raise GainFileError("design.theta", f"Theorem {spec.key} has no θ; must be null")
    if spec.robust:
        u = design_uncertainty(gf)
        if not any(np.any(E @ M) for E, M in ((u.E1, u.M1), (u.E2, u.M2), (u.E3, u.M3))):
            raise GainFileError("plant.uncertainty", "is zero (every E_i M_i = 0): a Theorem "
                                f"{spec.key} file cannot present a zero uncertainty as robust")
    return T


def _delta_reasons(gf: GainFile, model: DeltaModel) -> list[str]:
    out = []
    for key in DELTA_KEYS:
        mine = np.asarray(getattr(model, key))
        stored = gf.delta.get(key)
        if stored is None:
            continue
        stored = np.asarray(stored)
        if stored.shape != mine.shape:
            out.append(f"delta.{key}: shape {stored.shape} differs from c2δ(plant, T) "
                       f"{mine.shape}")
            continue
        tol = DELTA_RTOL * max(1.0, float(np.max(np.abs(mine))))
        bad = np.argwhere(np.abs(stored - mine) > tol)
        if bad.size:
            i, j = (int(v) for v in bad[0])
            out.append(f"delta.{key}[{i}][{j}] = {stored[i, j]!r} differs from c2δ(plant, "
                       f"T = {gf.T:g}) = {mine[i, j]!r} (a T or plant the stored δ-model does "
                       "not match)")
    return out


def _robust_lyapunov(spec: theorems.TheoremSpec, model: DeltaModel, g: Mapping[str, Any],
                     unc: Uncertainty, decay: float) -> dict[str, Any] | None:
    """Lyapunov matrices of the perturbed blocks recomputed from the plant, gains and
    uncertainty (:func:`lmi.certificate.robust_lyapunov_matrix`) and the best Lemma-5.4
    multipliers of the theorem's robust LMIs at them; None when one does not exist."""
    T = model.T
    n, m = np.atleast_2d(model.B).shape
    K, L, H = (np.atleast_2d(np.asarray(g[k], dtype=float)) for k in ("K", "L", "H"))
    Ao, Co = cert.augmented_observer(model.A, model.B, model.C)
    Do = np.block([[unc.E2, np.zeros((n, unc.E3.shape[1]))],
                   [np.zeros((m, unc.E2.shape[1])), unc.E3]])
    Eo = np.vstack([unc.M2, unc.M3]) @ Co
    La = np.vstack([L.reshape(n, -1), H.reshape(m, -1)])
    Ac = model.A - model.B @ K.reshape(m, n)
    X = cert.robust_lyapunov_matrix(Ac, -model.B @ unc.E1, unc.M1, T, decay, "dual")
    P = cert.robust_lyapunov_matrix(Ao - La @ Co, -Do, Eo, T, decay, "primal")
    if X is None or P is None:
        return None
    eK, _ = cert.best_multiplier(lambda e: cert.state_feedback_lmi(
        model.A, model.B, T, K, X, decay, D=-model.B @ unc.E1, M1=unc.M1, eps=e))
    eo, _ = cert.best_multiplier(lambda e: cert.observer_lmi(
        Ao, Co, T, La, P, decay, Do=Do, Eo=Eo, eps=e))
    return {"X": X, "P_o": P, "eps_K": eK, "eps_o": eo}


def _nominal(spec: theorems.TheoremSpec, model: DeltaModel, g: Mapping[str, Any],
             decay: float) -> tuple[dict[str, Any], cert.Certificate | None, list[str]]:
    """Recomputed Lyapunov matrices at α_L and the theorem's LMIs evaluated there."""
    aL = (1.0 - DECAY_RTOL) * decay
    lyap: dict[str, Any] = {}
    for b in spec.blocks(model, g):
        P = cert.lyapunov_matrix(b.A, model.T, aL, b.kind)
        if P is None:
            return {}, None, [f"no Lyapunov matrix certifies decay {aL:.10g} 1/s for the "
                              f"'{b.name}' block (the gains do not achieve design.decay)"]
        lyap[b.name] = P
    c = spec.check(model, g, lyapunov=lyap, decay=aL)
    return lyap, c, [f"recomputed certificate: {r}" for r in c.reasons]


def _close(a: float, b: float, rtol: float = CLAIM_RTOL) -> bool:
    return abs(a - b) <= rtol * max(abs(a), abs(b), 1e-300)


def _claim_reasons(gf: GainFile, rho: float, achieved: float, derived: Mapping[str, float],
                   robust: Mapping[str, Any] | None, *, robust_pending: bool = False,
                   only_robust: bool = False) -> list[str]:
    out, c = [], gf.claims
    scalars = () if only_robust else (("spectral_radius", rho), ("decay_achieved", achieved),
                                      *derived.items())
    for key, val in scalars:
        if key in c and not _close(float(c[key]), float(val)):
            out.append(f"claims.{key}: the file claims {c[key]!r}, recomputed {val!r}")
        elif key not in c and gf.read_as == SCHEMA:
            out.append(f"claims.{key}: missing")
    if robust is not None and gf.read_as == SCHEMA:
        claimed = (c.get("robust") or {}).get("worst_sampled_radius")
        if claimed is None:
            out.append("claims.robust: missing")
        elif not _close(float(claimed), robust["worst_sampled_radius"]):
            out.append(f"claims.robust.worst_sampled_radius: the file claims {claimed!r}, "
                       f"recomputed {robust['worst_sampled_radius']!r}")
    elif robust is None and not robust_pending and not only_robust and "robust" in c:
        out.append(f"claims.robust: Theorem {gf.theorem} makes no robustness claim")
    for key in c:
        if not only_robust and key not in ("spectral_radius", "decay_achieved", "robust",
                                           *derived):
            out.append(f"claims.{key}: Theorem {gf.theorem} makes no such claim")
    return out


def _plant_reasons(gf: GainFile) -> list[str]:
    if gf.plant.name in BUILTIN_NAMES:
        diff = first_difference(gf.plant, builtin(gf.plant.name))
        if diff:
            return [f"plant is named {gf.plant.name!r} (a built-in) but differs from it: {diff}"]
    return []


def _robust(spec: theorems.TheoremSpec, gf: GainFile, model: DeltaModel, g: Mapping[str, Any],
            margins: dict[str, float], reasons: list[str]) -> dict[str, Any]:
    """The robustness claim: deterministic at decay α_L if possible, else at decay 0 (robust
    δ-stability, the claim itself); then the seeded sample. A plant-aware file (one with
    ``design.scaling``) is checked in the unit-free coordinates recomputed from its plant
    (:func:`sbw_design.design.plant_aware.unit_free_view`; a congruence, same claim), where the
    Riccati equations behind the recomputed Lyapunov matrices are well conditioned."""
    unc = design_uncertainty(gf)
    n = int(gf.design.get("n_samples", 200))
    seed = int(gf.design.get("seed", 0))
    if "scaling" in gf.design:
        from sbw_design.design.plant_aware import unit_free_view

        model, g, unc = unit_free_view(spec, gf.plant, model, dict(g), unc)
    proven, rc, lyap = None, None, None
    for decay in ((1.0 - DECAY_RTOL) * float(gf.design["decay"]), 0.0):
        lyap = _robust_lyapunov(spec, model, g, unc, decay)
        rc = spec.check(model, g, lyapunov=lyap, decay=decay, uncertainty=unc,
                        rng=np.random.default_rng(seed), n_samples=n)
        if lyap is not None and not [r for r in rc.reasons if "LMI" in r or "Lyapunov" in r]:
            proven = decay
            break
    assert rc is not None
    margins.update({f"robust:{k}": v for k, v in rc.margins.items() if k != "stability"})
    if proven is None:
        reasons.append("robustness: no Lyapunov matrix recomputed from the plant, gains and "
                       "uncertainty satisfies the Lemma-5.4 LMIs (δ-stability for all "
                       "‖F_i‖ ≤ 1 not proven)")
    worst = rc.robust["worst_radius"] if rc.robust else math.nan
    if not worst < 1:
        reasons.append(f"robustness: a sampled perturbation destabilises (worst ρ = {worst:.6g})")
    return {"delta_stable_for_all_F": proven is not None, "proven_decay": proven,
            "worst_sampled_radius": float(worst), "n_samples": n, "seed": seed,
            "multipliers": {k: lyap[k] for k in ("eps_K", "eps_o") if lyap and k in lyap},
            "lyapunov": lyap if proven is not None else None}


def _stored_report(spec: theorems.TheoremSpec, gf: GainFile, model: DeltaModel,
                   g: Mapping[str, Any]) -> dict[str, Any]:
    """The file's own certificate re-evaluated, for display beside the recomputed values."""
    rec = dict(gf.certificate or {})
    out: dict[str, Any] = {"claims": dict(gf.claims)}
    lyap = rec.get("lyapunov")
    if isinstance(lyap, Mapping) and lyap:
        try:
            arrs = {k: np.asarray(v, dtype=float) for k, v in lyap.items()}
            c = spec.check(model, g, lyapunov=arrs, decay=float(gf.design.get("decay", 0.0)))
            out["stored_lyapunov_recheck"] = {"holds": bool(c.holds),
                                              "reasons": list(c.reasons)}
        except (ValueError, TypeError, KeyError, np.linalg.LinAlgError) as exc:
            out["stored_lyapunov_recheck"] = {"holds": False, "reasons": [str(exc)]}
    return out


def verify_gainfile(gf: GainFile, *, model: DeltaModel | None = None,
                    check_claims: bool = True) -> Verification:
    """Verify ``gf`` from its plant and gains (module docstring).

    ``model``: a δ-model already derived from ``gf.plant`` at ``gf.T`` by the caller (synth's
    self-check of the file it is about to write); None re-derives it (every reader).
    ``check_claims=False`` (``certify``) checks the theorem's requirements only, not the
    stored claims and δ-model. Raises GainFileError for meaningless settings (exit 2).
    """
    spec = theorems.get(gf.theorem)
    T = check_settings(spec, gf)
    model = c2delta(gf.plant, T) if model is None else model
    g = spec.canonical(gf.gains)
    decay = float(gf.design["decay"])
    reasons = _plant_reasons(gf)
    if spec.fault_through_B and not np.allclose(model.E, model.B):
        reasons.append(f"plant.continuous.E: Theorem {spec.key} models the fault through B "
                       "(E must equal B)")
    with np.errstate(all="ignore"):
        A_err = spec.error_matrix(model, g)
    if not np.all(np.isfinite(A_err)):
        reasons.append("gains: the error dynamics overflow (a gain is far too large to be "
                       "represented in the closed loop)")
        return Verification(False, spec.key, gf.form, T, model, math.inf, decay, -math.inf,
                            {}, {}, None, {}, tuple(reasons), {"claims": dict(gf.claims)},
                            gf.notes)
    rho, achieved = cert.delta_radius(A_err, T), cert.achieved_decay(A_err, T)
    margins = {"stability": cert.delta_margin(A_err, T)}
    if not margins["stability"] > 0:
        reasons.append(f"error dynamics not δ-stable: ρ(I + T·A_err) = {rho:.10g} ≥ 1")
    elif achieved < (1.0 - DECAY_RTOL) * decay:
        reasons.append(f"design.decay = {decay:g} 1/s is not achieved: the gains give "
                       f"α* = {achieved:.10g} 1/s")
    lyap, c, why = _nominal(spec, model, g, decay) if margins["stability"] > 0 else ({}, None,
                                                                                   [])
    reasons += why
    if c is not None:
        margins.update({k: v for k, v in c.margins.items() if k != "stability"})
    with np.errstate(all="ignore"):
        try:
            derived = spec.derived(model, g)
        except np.linalg.LinAlgError as exc:
            derived = {}
            reasons.append(f"derived quantities cannot be computed ({exc})")
    if gf.form == "printed":
        why_printed = spec.printed_obstruction(T, gf.certificate.get("settings") or {})
        if why_printed:
            reasons.append(f"form 'printed' cannot hold a certified design: Theorem "
                           f"{spec.key} as printed is {why_printed}")
    if check_claims:
        reasons += _delta_reasons(gf, model)
        reasons += _claim_reasons(gf, rho, achieved, derived, None, robust_pending=spec.robust)
    robust = None
    if spec.robust and not reasons:  # the expensive part only for a file still standing
        robust = _robust(spec, gf, model, g, margins, reasons)
        if check_claims:
            reasons += _claim_reasons(gf, rho, achieved, {}, robust, only_robust=True)
    return Verification(not reasons, spec.key, gf.form, T, model, rho, decay, achieved,
                        margins, derived, robust, lyap, tuple(reasons),
                        _stored_report(spec, gf, model, g), gf.notes)


def recomputed_claims(v: Verification) -> dict[str, Any]:
    """The ``claims`` object an honest file with verification ``v`` carries."""
    out: dict[str, Any] = {"spectral_radius": v.spectral_radius,
                           "decay_achieved": v.decay_achieved, **v.derived}
    if v.robust is not None:
        out["robust"] = {"delta_stable_for_all_F": v.robust["delta_stable_for_all_F"],
                         "worst_sampled_radius": v.robust["worst_sampled_radius"]}
    return out
