"""Solver-independent certificates of the Theorem 5.1–5.3 designs (plain numpy).

Every check here re-derives its matrices from the gains; nothing is taken from the solver except,
optionally, the Lyapunov matrices at which the assembled LMI is re-evaluated.

Error-dynamics contract (a gain file's gains substituted into these give the certified
dynamics). A_δ, B_δ, C_δ, E_δ are the δ-model matrices at sampling period T (s):

* Theorem 5.1, observer (5-3), corrected error system::

      A_err = [[A_δ − L C_δ, E_δ], [Γ C_δ, θ I]]

* Theorem 5.2, observer (5-40) + FTC law (5-41), fault gain G::

      A_err = [[A_δ − B_δK, −B_δK, −B_δ], [0, A_δ − L C_δ, B_δ], [0, −G C_δ, 0]]

* Theorem 5.3, (5-87)–(5-95): the same with H; with gain perturbations
  ΔK = E1F1M1, ΔL = E2F2M2, ΔH = E3F3M3 (Theorem-5.3 labelling) the gains become K+ΔK, L+ΔL, H+ΔH.

δ-stability: ρ := max |1 + Tλ| over λ ∈ eig(A_err) < 1, i.e. the spectral radius of I + T·A_err.
It is computed as sqrt(1 + T(2 Re λ + T|λ|²)) to avoid the cancellation in 1 + Tλ at small T.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from lmi.core import max_eig, min_eig, scaled_max_eig
from lmi.uncertainty import Uncertainty

# --------------------------------------------------------------------------- δ-stability


def delta_radius(A: np.ndarray, T: float) -> float:
    """Spectral radius of I + T·A (dimensionless), computed without cancellation."""
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    s = 1.0 + T * (2.0 * lam.real + T * np.abs(lam) ** 2)
    return float(np.sqrt(np.max(np.maximum(s, 0.0))))


def delta_margin(A: np.ndarray, T: float) -> float:
    """1 − ρ(I + T·A), computed as −T(2Reλ + T|λ|²)/(1 + ρ_λ) for the worst λ."""
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    d = T * (2.0 * lam.real + T * np.abs(lam) ** 2)  # ρ_λ² − 1
    rho = np.sqrt(np.maximum(1.0 + d, 0.0))
    return float(np.min(-d / (1.0 + rho)))


def achieved_decay(A: np.ndarray, T: float) -> float:
    """Largest α [1/s] with |1 + Tλ|² ≤ 1 − αT for every eigenvalue λ of A:
    α* = min_λ −(2 Re λ + T|λ|²) = (1 − ρ²)/T, computed without the cancellation in 1 − ρ²."""
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    return float(np.min(-(2.0 * lam.real + T * np.abs(lam) ** 2)))


def lyapunov_matrix(A: np.ndarray, T: float, decay: float = 0.0, kind: str = "primal"
                    ) -> np.ndarray | None:
    """A Lyapunov matrix of the δ-system δe = A e with decay α, recomputed from A alone.

    With Ã = (I + T A)/√(1 − αT) (the decay-shifted closed loop in shift form), the δ-Lyapunov
    inequality AᵀP + PA + T AᵀPA ≺ −αP is ÃᵀPÃ − P ≺ 0. ``kind="primal"`` returns the P ⪰ I
    solving ÃᵀPÃ − P + I = 0 (observer LMIs); ``"dual"`` the X solving ÃXÃᵀ − X + I = 0
    (X = P⁻¹ of the state-feedback LMIs). None when ρ(Ã) ≥ 1 (no such matrix exists) or the
    solution is not finite and symmetric positive definite.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    k = A.shape[0]
    if not (np.all(np.isfinite(A)) and 0.0 <= decay * T < 1.0):
        return None
    At = (np.eye(k) + T * A) / np.sqrt(1.0 - decay * T)
    if np.max(np.abs(np.linalg.eigvals(At))) >= 1.0:
        return None
    a = At.T if kind == "primal" else At
    with np.errstate(all="ignore"):
        try:
            P = scipy.linalg.solve_discrete_lyapunov(a, np.eye(k))
        except (np.linalg.LinAlgError, ValueError):
            return None
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)) or np.linalg.eigvalsh(P).min() <= 0:
        return None
    return P


def robust_lyapunov_matrix(A: np.ndarray, D: np.ndarray, E: np.ndarray, T: float,
                           decay: float = 0.0, kind: str = "primal",
                           etas: tuple[float, ...] = (1e-4, 1e-6, 1e-8)) -> np.ndarray | None:
    """A Lyapunov matrix of δe = (A + D F E) e for every ‖F‖₂ ≤ 1 with decay α, from A, D, E.

    In shift form Ã = (I + TA)/√(1 − αT), D̃ = T D/√(1 − αT): by the bounded real lemma (a
    single full block F, for which the S-procedure of Lemma 5.4 is lossless) such a matrix
    exists iff ‖E (zI − Ã)⁻¹ D̃‖∞ < 1, and then the stabilising solution of the Riccati
    equation ÃᵀPÃ − P + ÃᵀPD̃(I − D̃ᵀPD̃)⁻¹D̃ᵀPÃ + (1 + η)EᵀE + η‖E‖²I = 0 (``kind="primal"``;
    ``"dual"``: the same for the transposed system, X = P⁻¹ form) satisfies the Lemma-5.4 LMI
    strictly. Tried for each η in ``etas`` (a larger η gives a larger margin); None when no
    solution with P ≻ 0 and I − D̃ᵀPD̃ ≻ 0 exists (robustness not proven).
    """
    A, D, E = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, D, E))
    k = A.shape[0]
    if not (np.all(np.isfinite(A)) and 0.0 <= decay * T < 1.0):
        return None
    s = np.sqrt(1.0 - decay * T)
    At, Dt = (np.eye(k) + T * A) / s, T * D / s
    a, b, c = (At, Dt, E) if kind == "primal" else (At.T, E.T, Dt.T)
    for eta in etas:
        q = (1.0 + eta) * c.T @ c + eta * max(np.linalg.norm(c, 2) ** 2, 1e-300) * np.eye(k)
        with np.errstate(all="ignore"):
            try:
                P = scipy.linalg.solve_discrete_are(a, b, q, -np.eye(b.shape[1]))
            except (np.linalg.LinAlgError, ValueError):
                continue
        P = 0.5 * (P + P.T)
        if not np.all(np.isfinite(P)) or np.linalg.eigvalsh(P).min() <= 0:
            continue
        if np.linalg.eigvalsh(np.eye(b.shape[1]) - b.T @ P @ b).min() <= 0:
            continue
        return P if kind == "primal" else P
    return None


def best_multiplier(lmi_of_eps, lo: float = 1e-12, hi: float = 1e12, grid: int = 49,
                    refine: int = 40) -> tuple[float, float]:
    """(ε, max eig) minimising the Jacobi-scaled max eigenvalue of the Lemma-5.4 LMI
    ``lmi_of_eps(ε)`` over ε > 0: a log grid on [lo, hi], then golden-section refinement of
    log ε around the best grid point. Deterministic; the multiplier of the S-procedure is a
    scalar, so this is a complete search up to the grid's resolution."""
    logs = np.linspace(np.log(lo), np.log(hi), grid)
    vals = [scaled_max_eig(lmi_of_eps(float(np.exp(t)))) for t in logs]
    i = int(np.argmin(vals))
    a, b = logs[max(i - 1, 0)], logs[min(i + 1, grid - 1)]
    g = (np.sqrt(5.0) - 1.0) / 2.0
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = scaled_max_eig(lmi_of_eps(float(np.exp(c)))), scaled_max_eig(
        lmi_of_eps(float(np.exp(d))))
    for _ in range(refine):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = scaled_max_eig(lmi_of_eps(float(np.exp(c))))
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = scaled_max_eig(lmi_of_eps(float(np.exp(d))))
    best = min((vals[i], logs[i]), (fc, c), (fd, d))
    return float(np.exp(best[1])), float(best[0])


# --------------------------------------------------------------------------- error matrices


def _c(x: Any, rows: int | None = None) -> np.ndarray:
    a = np.atleast_2d(np.asarray(x, dtype=float))
    if rows is not None and a.shape[0] != rows and a.shape[1] == rows and 1 in a.shape:
        a = a.reshape(rows, -1)
    return a


def error_matrix_51(Ad, Cd, Ed, L, Gamma, theta) -> np.ndarray:
    """A_err of Theorem 5.1: [[A_δ − L C_δ, E_δ], [Γ C_δ, θ I]] (sizes n+q)."""
    Ad, Cd, Ed = _c(Ad), _c(Cd), _c(Ed)
    n, q = Ad.shape[0], Ed.shape[1]
    L, Gamma = _c(L, n), _c(Gamma, q)
    return np.block([[Ad - L @ Cd, Ed], [Gamma @ Cd, float(theta) * np.eye(q)]])


def error_matrix_52(Ad, Bd, Cd, K, L, G) -> np.ndarray:
    """A_err of Theorem 5.2 / 5.3 (state order e_x, e_e, e_f; sizes n, n, m)."""
    Ad, Bd, Cd = _c(Ad), _c(Bd), _c(Cd)
    n, m = Bd.shape
    K, L, G = _c(K), _c(L, n), _c(G, m)
    Z = np.zeros
    return np.block([
        [Ad - Bd @ K, -Bd @ K, -Bd],
        [Z((n, n)), Ad - L @ Cd, Bd],
        [Z((m, n)), -G @ Cd, Z((m, m))],
    ])


def fault_estimate_dc_gain_51(Ad, Cd, Ed, L, Gamma, theta) -> float:
    """Steady-state f̂/f of the Theorem 5.1 observer (5-3) for a constant scalar fault.

    δe_x = (A_δ − L C) e_x + E (f − f̂), δf̂ = θ f̂ − Γ C e_x at rest gives
    f̂/f = κ/(κ + θ), κ = −Γ C (A_δ − L C)⁻¹ E: with the leak θ < 0 the
    estimate of a constant fault is biased unless |κ| ≫ |θ|. Dimensionless.
    """
    Ad, Cd, Ed = _c(Ad), _c(Cd), _c(Ed)
    n = Ad.shape[0]
    L, G = _c(L, n), _c(Gamma)
    th = float(np.asarray(theta, dtype=float).ravel()[0])
    kappa = float((-G @ Cd @ np.linalg.solve(Ad - L @ Cd, Ed)).ravel()[0])
    return kappa / (kappa + th)


# --------------------------------------------------------------------------- LMIs in numpy


def state_feedback_lmi(A, B, T, K, X, decay=0.0, D=None, M1=None, eps=None) -> np.ndarray:
    """The repaired δ state-feedback LMI (dual form) evaluated at K, X (numpy).

    S = (A − BK)X;  [[S + Sᵀ + αX, √T S], [√T Sᵀ, −X]]  (≺ 0 ⇔ (A−BK)X(A−BK)ᵀ·T + ... ≺ −αX).
    Robust version (Lemma 5.4, ΔA = D F M1): (1,1) += ε D Dᵀ and a border
    [M1 X, √T M1 X] with −ε I.
    """
    A, B, K, X = _c(A), _c(B), _c(K), _c(X)
    sT = np.sqrt(T)
    S = (A - B @ K) @ X
    M = np.block([[S + S.T + decay * X, sT * S], [sT * S.T, -X]])
    if D is not None:
        D, M1 = _c(D), _c(M1)
        n = A.shape[0]
        add = np.zeros_like(M)
        add[:n, :n] = eps * D @ D.T
        Ecal = np.hstack([M1 @ X, sT * M1 @ X])
        r = M1.shape[0]
        M = np.block([[M + add, Ecal.T], [Ecal, -eps * np.eye(r)]])
    return M


def observer_lmi(Ao, Co, T, La, P, decay=0.0, Do=None, Eo=None, eps=None) -> np.ndarray:
    """The repaired δ observer LMI (primal, balanced √T form) evaluated at L_a, P (numpy).

    Ŝ = P(A_o − L_a C_o);  [[Ŝ + Ŝᵀ + αP, √T Ŝᵀ], [√T Ŝ, −P]].
    Robust version (ΔL_a = D_o F E_o): (1,1) += ε E_oᵀE_o, border [−D_oᵀP, −√T D_oᵀP], −ε I.
    """
    Ao, Co, La, P = _c(Ao), _c(Co), _c(La), _c(P)
    sT = np.sqrt(T)
    S = P @ (Ao - La @ Co)
    M = np.block([[S + S.T + decay * P, sT * S.T], [sT * S, -P]])
    if Do is not None:
        Do, Eo = _c(Do), _c(Eo)
        k = Ao.shape[0]
        add = np.zeros_like(M)
        add[:k, :k] = eps * Eo.T @ Eo
        V = np.hstack([-Do.T @ P, -sT * Do.T @ P])
        r = Do.shape[1]
        M = np.block([[M + add, V.T], [V, -eps * np.eye(r)]])
    return M


def augmented_observer(Ad, Bd_or_Ed, Cd, theta: float | None = None):
    """(A_o, C_o) of the augmented observer: A_o = [[A_δ, E], [0, θI]], C_o = [C_δ, 0].

    θ = None means θ = 0 (Theorems 5.2/5.3, δf̂ = G(y − ŷ)).
    """
    Ad, E, Cd = _c(Ad), _c(Bd_or_Ed), _c(Cd)
    n, q = E.shape
    th = 0.0 if theta is None else float(theta)
    Ao = np.block([[Ad, E], [np.zeros((q, n)), th * np.eye(q)]])
    Co = np.hstack([Cd, np.zeros((Cd.shape[0], q))])
    return Ao, Co


# --------------------------------------------------------------------------- certificate


@dataclass(frozen=True)
class Certificate:
    """Result of a solver-independent check.

    Attributes
    ----------
    theorem: "5.1", "5.2" or "5.3".
    holds: all checks passed.
    spectral_radius: ρ(I + T·A_err) of the nominal error dynamics (dimensionless).
    margins: named margins, positive = satisfied: ``stability`` = 1 − ρ; ``lmi:<name>`` = −max eig
        of the assembled LMI at the recovered point after symmetric Jacobi scaling
        (:func:`lmi.core.scaled_max_eig`: same sign, relative size, no round-off from the
        matrix norm); ``lyapunov:<name>`` = min eig of a Lyapunov matrix; ``robust_sampled`` =
        1 − worst sampled ρ (Theorem 5.3).
    lmi_max_eig: largest unscaled eigenvalue over all assembled LMIs checked (None if none was
        checked); informational, ``holds`` uses the scaled test.
    robust: Theorem 5.3 sampling summary (n_samples, worst_radius, seed info) or None.
    reasons: human-readable reasons when ``holds`` is false.
    """

    theorem: str
    holds: bool
    spectral_radius: float
    margins: dict[str, float]
    lmi_max_eig: float | None = None
    robust: dict[str, Any] | None = None
    reasons: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        return {
            "theorem": self.theorem,
            "holds": bool(self.holds),
            "spectral_radius": self.spectral_radius,
            "margins": dict(self.margins),
            "lmi_max_eig": self.lmi_max_eig,
            "robust": self.robust,
            "reasons": list(self.reasons),
        }


def _finish(theorem, A_err, T, lmis, lyaps, robust=None, extra_reasons=()) -> Certificate:
    margins: dict[str, float] = {}
    reasons = list(extra_reasons)
    if not np.all(np.isfinite(A_err)):
        reasons.append("error dynamics contain non-finite entries")
        return Certificate(theorem, False, float("inf"), margins, None, robust, tuple(reasons))
    rho = delta_radius(A_err, T)
    margins["stability"] = delta_margin(A_err, T)
    if not margins["stability"] > 0:
        reasons.append(f"error dynamics not δ-stable: ρ(I + T·A_err) = {rho:.6g} ≥ 1")
    worst = None
    for name, M in lmis.items():
        e = scaled_max_eig(M)  # sign of λ_max(M), computed on the Jacobi-scaled matrix
        margins[f"lmi:{name}"] = -e
        raw = max_eig(M)
        worst = raw if worst is None else max(worst, raw)
        if not e < 0:
            reasons.append(f"LMI '{name}' not negative definite at the recovered point "
                           f"(max eig of the Jacobi-scaled matrix {e:.3g}, unscaled {raw:.3g})")
    for name, P in lyaps.items():
        e = min_eig(P)
        margins[f"lyapunov:{name}"] = e
        if not e > 0:
            reasons.append(f"Lyapunov matrix '{name}' not positive definite (min eig {e:.3g})")
    if robust is not None:
        margins["robust_sampled"] = 1.0 - robust["worst_radius"]
        if not robust["worst_radius"] < 1:
            reasons.append(f"sampled perturbation destabilises: worst ρ = "
                           f"{robust['worst_radius']:.6g}")
    return Certificate(theorem, not reasons, rho, margins, worst, robust, tuple(reasons))


def generic_certificate(theorem: str, A_err: np.ndarray, T: float,
                        lmis: dict[str, np.ndarray], lyaps: dict[str, np.ndarray],
                        robust: dict[str, Any] | None = None) -> Certificate:
    """Certificate of any error matrix with its assembled LMIs and Lyapunov matrices (the
    check behind the Theorem 5.1–5.3 functions; a new theorem's spec builds on it)."""
    return _finish(theorem, A_err, T, lmis, lyaps, robust)


def check_theorem51(Ad, Cd, Ed, T, L, Gamma, theta, *, lyapunov=None, decay=0.0
                    ) -> Certificate:
    """Certificate of a Theorem 5.1 design (observer (5-3), gains L, Γ, θ).

    ``lyapunov={"P_o": P}`` (optional) re-evaluates the repaired observer LMI at the recovered
    point Y = P·L_a, L_a = [L; −Γ], with decay ``decay`` (1/s).
    """
    A_err = error_matrix_51(Ad, Cd, Ed, L, Gamma, theta)
    lmis, lyaps = {}, {}
    if lyapunov and "P_o" in lyapunov:
        Ao, Co = augmented_observer(Ad, Ed, Cd, theta)
        n, q = _c(Ad).shape[0], _c(Ed).shape[1]
        La = np.vstack([_c(L, n), -_c(Gamma, q)])
        P = _c(lyapunov["P_o"])
        lmis["observer"] = observer_lmi(Ao, Co, T, La, P, decay)
        lyaps["P_o"] = P
    return _finish("5.1", A_err, T, lmis, lyaps)


def check_theorem52(Ad, Bd, Cd, T, K, L, G, *, lyapunov=None, decay=0.0) -> Certificate:
    """Certificate of a Theorem 5.2 design (observer (5-40), FTC law (5-41), gains K, L, G).

    ``lyapunov={"X": X, "P_o": P}`` (optional) re-evaluates the repaired controller and observer
    LMIs at the recovered gains.
    """
    A_err = error_matrix_52(Ad, Bd, Cd, K, L, G)
    lmis, lyaps = {}, {}
    n, m = _c(Bd).shape
    if lyapunov and "X" in lyapunov:
        X = _c(lyapunov["X"])
        lmis["controller"] = state_feedback_lmi(Ad, Bd, T, K, X, decay)
        lyaps["X"] = X
    if lyapunov and "P_o" in lyapunov:
        Ao, Co = augmented_observer(Ad, Bd, Cd)
        La = np.vstack([_c(L, n), _c(G, m)])
        P = _c(lyapunov["P_o"])
        lmis["observer"] = observer_lmi(Ao, Co, T, La, P, decay)
        lyaps["P_o"] = P
    return _finish("5.2", A_err, T, lmis, lyaps)


def check_theorem53(Ad, Bd, Cd, T, K, L, H, *, uncertainty: Uncertainty | None = None,
                    lyapunov=None, decay=0.0, rng: np.random.Generator | None = None,
                    n_samples: int = 200) -> Certificate:
    """Certificate of a Theorem 5.3 design (non-fragile observer (5-87), FTC law (5-89)).

    Nominal δ-stability of A_err; if ``uncertainty`` is given, δ-stability of the perturbed
    error dynamics for ``n_samples`` draws of F1, F2, F3 on the unit ball (half on the sphere),
    using ``rng`` (required then: randomness is passed in). ``lyapunov={"X", "P_o", "eps_K",
    "eps_o"}`` re-evaluates the robust LMIs (Lemma 5.4 form) at the recovered point.
    """
    Ad, Bd, Cd = _c(Ad), _c(Bd), _c(Cd)
    n, m = Bd.shape
    K, L, H = _c(K), _c(L, n), _c(H, m)
    A_err = error_matrix_52(Ad, Bd, Cd, K, L, H)
    lmis, lyaps = {}, {}
    robust = None
    if uncertainty is not None:
        if rng is None:
            raise ValueError("check_theorem53: pass rng (np.random.Generator) to sample F_i")
        u = uncertainty
        worst = 0.0
        for k in range(n_samples):
            dK, dL, dH = u.sample(rng, boundary=(k % 2 == 0))
            worst = max(worst, delta_radius(error_matrix_52(Ad, Bd, Cd, K + dK, L + dL, H + dH),
                                            T))
        robust = {"n_samples": n_samples, "worst_radius": worst}
        if lyapunov and "X" in lyapunov:
            X = _c(lyapunov["X"])
            lmis["controller_robust"] = state_feedback_lmi(
                Ad, Bd, T, K, X, decay, D=-Bd @ u.E1, M1=u.M1, eps=float(lyapunov["eps_K"]))
            lyaps["X"] = X
        if lyapunov and "P_o" in lyapunov:
            Ao, Co = augmented_observer(Ad, Bd, Cd)
            La = np.vstack([L, H])
            P = _c(lyapunov["P_o"])
            Do = np.block([[u.E2, np.zeros((n, u.E3.shape[1]))],
                           [np.zeros((m, u.E2.shape[1])), u.E3]])
            Eo = np.vstack([u.M2, u.M3]) @ Co
            lmis["observer_robust"] = observer_lmi(Ao, Co, T, La, P, decay, Do=Do, Eo=Eo,
                                                   eps=float(lyapunov["eps_o"]))
            lyaps["P_o"] = P
    elif lyapunov:
        if "X" in lyapunov:
            X = _c(lyapunov["X"])
            lmis["controller"] = state_feedback_lmi(Ad, Bd, T, K, X, decay)
            lyaps["X"] = X
        if "P_o" in lyapunov:
            Ao, Co = augmented_observer(Ad, Bd, Cd)
            P = _c(lyapunov["P_o"])
            lmis["observer"] = observer_lmi(Ao, Co, T, np.vstack([L, H]), P, decay)
            lyaps["P_o"] = P
    return _finish("5.3", A_err, T, lmis, lyaps, robust)
