"""Plant-aware defaults of the repaired designs: unit-free coordinates, decay search, relative
uncertainty (``DesignOptions(auto=True)``, the default of ``sbw-design synth``).

1. **Coordinates.** The δ-model is designed in the unit-free coordinates of
   :func:`lmi.scaling.unit_free` (diagonal state/input/output/fault scalings computed from
   the continuous plant) and the gains and Lyapunov matrices are mapped back
   (a gain a = G b becomes Dₐ⁻¹G̃D_b; a congruence of every LMI, so the certificate is
   re-checked in the user's coordinates). The same physical plant in other units gives the
   same closed loop.
2. **Decay.** Without ``decay``, the largest certified decay α ≤ α_target = min(0.5/T, 10·ω)
   (:func:`lmi.scaling.decay_target`, ω the plant's own time scale) on the grid
   α_target·4⁻ᵏ (k = 0…5), then 0, refined by three geometric bisection steps between the
   first certified grid point and the one above it. Every trial is a full certified design;
   the gain file records the target, ω and every trial (``design.decay_search``).
3. **Uncertainty (Theorem 5.3).** Without a plant ``[uncertainty]`` table, multiplicative
   excursions ΔK = σF₁K̃₀, ΔL = σL̃₀F₂, ΔH = σG̃₀F₃ (σ = 0.01, :func:`lmi.uncertainty.relative`)
   of the nominal Theorem 5.2 gains K̃₀, L̃₀, G̃₀ at the same decay; recorded in the gain file
   in the user's units (``design.uncertainty``), which the verifier uses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from lmi import theorem52
from lmi.core import Design
from lmi.exceptions import LMIError, SolverFailed
from lmi.scaling import Scaling, decay_target, time_scale, unit_free
from lmi.uncertainty import Uncertainty, relative
from sbw_design.design import theorems

#: decay_rule of a plant-aware default decay
RULE_AUTO = "plant: largest certified decay up to min(0.5/T, 10*omega)"
#: grid steps below the target (factor 4 each) before trying decay 0, and bisection steps
GRID_STEPS, BISECT_STEPS = 5, 3
#: signals a gain maps (to, from)
GAIN_SIGNALS = {"K": ("u", "x"), "L": ("x", "y"), "G": ("f", "y"), "H": ("f", "y"),
                "Gamma": ("f", "y")}


@dataclass(frozen=True)
class Model:
    """A δ-model (A, B, C, E at T [s]) as the theorem registry reads it."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    T: float


def scaling_of(spec: theorems.TheoremSpec, plant: Any) -> Scaling:
    """Unit-free scalings of the continuous plant (fault in input units for 5.2/5.3)."""
    return unit_free(plant.A, plant.B, plant.C, plant.E, fault_is_input=spec.fault_through_B)


def target_of(spec: theorems.TheoremSpec, plant: Any, T: float) -> tuple[float, float]:
    """(α_target [1/s], ω [1/s]) of the plant at T."""
    kw = {"fault_is_input": spec.fault_through_B}
    return (decay_target(plant.A, plant.B, plant.C, plant.E, T, **kw),
            time_scale(plant.A, plant.B, plant.C, plant.E, **kw))


def _unc_map(u: Uncertainty, s: Scaling, back: bool) -> Uncertainty:
    """Uncertainty of the user's units → unit-free (``back=False``) or the reverse."""
    def r(d: np.ndarray, X: np.ndarray) -> np.ndarray:  # rows
        return X / d[:, None] if back else X * d[:, None]

    def c(d: np.ndarray, X: np.ndarray) -> np.ndarray:  # columns
        return X * d[None, :] if back else X / d[None, :]

    return Uncertainty(r(s.du, u.E1), c(s.dx, u.M1), r(s.dx, u.E2), c(s.dy, u.M2),
                       r(s.df, u.E3), c(s.dy, u.M3))


def unit_free_view(spec: theorems.TheoremSpec, plant: Any, dm: Any, gains: dict[str, Any],
                   unc: Uncertainty | None) -> tuple[Model, dict[str, np.ndarray],
                                                     Uncertainty | None]:
    """The δ-model, gains and uncertainty in the unit-free coordinates recomputed from the
    plant (every LMI of the design is a congruence of its form in these coordinates)."""
    s = scaling_of(spec, plant)
    A, B, C, E = s.plant(*(np.atleast_2d(np.asarray(getattr(dm, k), dtype=float))
                           for k in "ABCE"))
    g = {k: (s.gain_to(v, *GAIN_SIGNALS[k]) if k in GAIN_SIGNALS else np.atleast_2d(v))
         for k, v in gains.items()}
    return Model(A, B, C, E, dm.T), g, None if unc is None else _unc_map(unc, s, back=False)


def _back(s: Scaling, gains: dict[str, Any], lyap: dict[str, Any]
          ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    g = {k: (s.gain_back(v, *GAIN_SIGNALS[k]) if k in GAIN_SIGNALS else np.atleast_2d(v))
         for k, v in gains.items()}
    ly: dict[str, Any] = {}
    for k, v in lyap.items():
        if k == "X":
            ly[k] = s.dual_back(np.asarray(v))
        elif k == "P_o":  # on e_x (a plain observer) or [e_x; e_f] (augmented)
            P = np.asarray(v)
            ly[k] = s.primal_back(P, "x" if P.shape[0] == s.dx.size else "xf")
        else:
            ly[k] = v
    return g, ly


def _uncertainty(spec: theorems.TheoremSpec, ms: Model, T: float, decay: float,
                 table: Uncertainty | None, s: Scaling, a: theorems.SynthArgs
                 ) -> Uncertainty | None:
    if not spec.robust:
        return None
    if table is not None:
        return _unc_map(table, s, back=False)
    nom = theorem52.repaired(ms.A, ms.B, ms.C, None, T, decay=decay, **a.kw)
    return relative(nom.gains["K"], nom.gains["L"], nom.gains["G"])


def trial(spec: theorems.TheoremSpec, dm: Any, T: float, s: Scaling, a: theorems.SynthArgs,
          table: Uncertainty | None, strict: bool = True) -> Design:
    """One design at decay ``a.decay`` in unit-free coordinates, mapped back and re-certified in
    the user's coordinates. Raises LMIError; with ``strict`` also when the certificate fails
    (else the design is returned with its failing certificate, for the caller to refuse)."""
    A, B, C, E = s.plant(*(np.atleast_2d(np.asarray(getattr(dm, k), dtype=float))
                           for k in "ABCE"))
    ms = Model(A, B, C, E, T)
    u_s = _uncertainty(spec, ms, T, a.decay, table, s, a)
    d = spec.synth_repaired(ms, T, replace(a, uncertainty=u_s))
    gains, lyap = _back(s, dict(d.gains), dict(d.lyapunov))
    u = None if u_s is None else _unc_map(u_s, s, back=True)
    cert = spec.check(dm, gains, lyapunov=lyap, decay=a.decay, uncertainty=u,
                      rng=np.random.default_rng(a.seed), n_samples=a.n_samples)
    if strict and not cert.holds:
        raise SolverFailed(f"Theorem {spec.key} design", "certificate_failed", "numpy",
                           "; ".join(cert.reasons))
    if strict and u is not None and not _verifier_proves_robustness(spec, ms, s, gains, u):
        raise SolverFailed(f"Theorem {spec.key} design", "robustness_not_reproducible", "numpy",
                           "the verifier's Riccati-based Lyapunov matrices do not prove the "
                           "robustness of these gains (a gain file would not verify)")
    settings = {**d.settings, "decay": float(a.decay), "scaling": s.to_dict()}
    if u is not None:
        settings["uncertainty"] = u.to_dict()
        settings["uncertainty_rule"] = ("plant table" if table is not None else
                                        "relative: 0.01 x the nominal gains (multiplicative)")
    return replace(d, gains=gains, lyapunov=lyap, certificate=cert, settings=settings)


def _verifier_proves_robustness(spec: theorems.TheoremSpec, ms: Model, s: Scaling,
                                gains: dict[str, Any], u: Uncertainty) -> bool:
    """The gain-file verifier's deterministic robustness proof (decay 0, in the unit-free
    coordinates ``ms`` of scaling ``s``) succeeds for these gains: only such designs are
    offered, so every written file verifies."""
    from sbw_design.design.verify import _robust_lyapunov

    g = {k: (s.gain_to(v, *GAIN_SIGNALS[k]) if k in GAIN_SIGNALS else np.atleast_2d(v))
         for k, v in gains.items()}
    return _robust_lyapunov(spec, ms, g, _unc_map(u, s, back=False), 0.0) is not None


def search(run: Callable[[float], Design], target: float
           ) -> tuple[Design, list[list[Any]]]:
    """Largest certified decay ≤ ``target`` (module docstring, step 2); (design, trials).

    Raises the error of the last trial (decay 0) when nothing certifies.
    """
    tried: list[list[Any]] = []

    def attempt(alpha: float) -> Design | LMIError:
        try:
            d = run(alpha)
            tried.append([float(alpha), "certified"])
            return d
        except LMIError as exc:
            tried.append([float(alpha), type(exc).__name__])
            return exc

    grid = [target / 4.0 ** k for k in range(GRID_STEPS + 1)] + [0.0]
    best, above = None, None
    for i, alpha in enumerate(grid):
        out = attempt(alpha)
        if isinstance(out, Design):
            best, above = (alpha, out), (grid[i - 1] if i > 0 else None)
            break
        last = out
    if best is None:
        raise last
    if above is not None and best[0] > 0:
        lo, hi = best[0], above
        for _ in range(BISECT_STEPS):
            mid = float(np.sqrt(lo * hi))
            out = attempt(mid)
            if isinstance(out, Design):
                best, lo = (mid, out), mid
            else:
                hi = mid
    return best[1], tried
