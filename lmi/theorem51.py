"""Theorem 5.1 (thesis §5.3): δ-domain fault-estimation observer (5-3), LMI (5-5).

Observer (5-3)::

    δx̂ = A_δx̂ + B_δu + E_δf̂ + L(y − ŷ),   δf̂ = θf̂ − Γ(y − ŷ)

Error dynamics (corrected (5-4), docs/errata.md), e = [e_x; e_f]::

    δe = A_err e + [0; I]φ,   A_err = [[A_δ − LC_δ, E_δ], [ΓC_δ, θI]],   φ = δf − θf.

Gains returned: ``L`` (n×p), ``Gamma`` (q×p), ``theta`` (1×1).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from lmi.certificate import augmented_observer, check_theorem51
from lmi.core import (
    SYM,
    Design,
    block_matrix,
    model_arrays,
    negdef,
    posdef,
    solve,
    strict_margin,
)
from lmi.exceptions import InfeasibleByConstruction
from lmi.synthesis import ObserverProblem

THETA_THESIS = -1.1
EPS_THESIS = (0.1, 0.1, -100.0)  # ε₁, ε₂, ε₃ of §5.3.3 (ε₃ = −100 violates Lemma 5.2)


def structural_check(T: float, eps3: float) -> None:
    """Raise :class:`InfeasibleByConstruction` if printed (5-5) is undefined or infeasible.

    Block (3,3) of (5-5) is −1/[T(1 + Tε₃)]I: undefined when 1 + Tε₃ = 0 (the thesis's own
    point T = 0.01, ε₃ = −100) and positive (hence Σ ≺ 0 impossible) when 1 + Tε₃ < 0.
    """
    s = 1.0 + T * eps3
    if abs(s) <= 1e-12:
        raise InfeasibleByConstruction(
            "(3,3) = −1/[T(1+Tε₃)]", "(5-5)",
            f"1 + Tε₃ = 0 at T = {T:g}, ε₃ = {eps3:g}: the diagonal entry is −1/0, so the LMI "
            "is undefined (and ε₃ < 0 violates Lemma 5.2 anyway)")
    if s < 0:
        raise InfeasibleByConstruction(
            "(3,3) = −1/[T(1+Tε₃)]", "(5-5)",
            f"1 + Tε₃ = {s:g} < 0 at T = {T:g}, ε₃ = {eps3:g}: the diagonal block equals "
            f"{-1.0 / (T * s):g}·I ≻ 0, so Σ ≺ 0 is impossible")


def printed(Ad, Bd, Cd, Ed, T, *, theta: float = THETA_THESIS,
            eps: tuple[float, float, float] = EPS_THESIS, solver: str = "clarabel",
            margin: float | None = None) -> Design:
    """Theorem 5.1 as printed, (5-5), with only the fixes needed to make it a symmetric matrix.

    Runs :func:`structural_check` first (raises :class:`InfeasibleByConstruction`). Otherwise
    solves the printed 5×5 block LMI of §3.1) in (H ≻ 0, H̃, Γ)
    with L = H⁻¹H̃. Fixes applied, because :func:`lmi.core.block_matrix` refuses the literal
    matrix: (1,1) uses HA_δ (the printed (A_δH − H̃C)ᵀ + (HA_δ − H̃C) is not symmetric); (1,3)
    and (1,5) are transposed to fit the upper triangle. Kept as printed: (1,2) = T(HA_δ − H̃C)
    (no transpose), (3,3) = −1/[T(1+Tε₃)], the spurious (4,4) = −T, Σ(1,5) without T·E_δᵀHA_δ
    and with +T·E_δᵀH̃C, Σ(5,5) with every sign flipped. ``Bd`` is unused (observer only).

    The returned design carries the numpy certificate (δ-stability of A_err), which such points
    often fail: the printed form is unsound.
    Raises :class:`~lmi.exceptions.Infeasible` / :class:`~lmi.exceptions.SolverFailed`.
    """
    Ad, Cd, Ed = model_arrays(Ad, C=Cd, E=Ed)
    eps1, eps2, eps3 = (float(e) for e in eps)
    structural_check(T, eps3)
    mg = strict_margin(solver, margin)
    n, q, p = Ad.shape[0], Ed.shape[1], Cd.shape[0]
    H = cp.Variable((n, n), symmetric=True, name="H")
    Ht = cp.Variable((n, p), name="H_tilde")
    Gam = cp.Variable((q, p), name="Gamma")
    th = float(theta)
    HA = H @ Ad - Ht @ Cd
    s15 = (Ed.T @ H + Gam @ Cd + T * (Ed.T @ Ht @ Cd) + T * th * (Gam @ Cd)).T
    s55 = (-2 * th - T * th**2 - eps1 - eps2 * T**2 * th**2) * np.eye(q) - T * (Ed.T @ H @ Ed)
    M = block_matrix([
        [HA.T + HA, T * HA, (Gam @ Cd).T, np.zeros((n, q)), s15],
        [SYM, -T * H, 0, 0, 0],
        [SYM, SYM, (-1.0 / (T * (1 + T * eps3))) * np.eye(q), 0, 0],
        [SYM, SYM, SYM, -T * np.eye(q), 0],
        [SYM, SYM, SYM, SYM, s55],
    ], name="(5-5) as printed")
    prob = cp.Problem(cp.Minimize(0), [negdef(M, mg), posdef(H, mg)])
    info = solve(prob, solver, "Theorem 5.1 printed LMI (5-5)", mg)
    Hv = 0.5 * (H.value + H.value.T)
    L = np.linalg.solve(Hv, Ht.value)
    G = np.atleast_2d(Gam.value)
    P_thesis = np.block([[Hv, np.zeros((n, q))], [np.zeros((q, n)), np.eye(q)]])
    cert = check_theorem51(Ad, Cd, Ed, T, L, G, th, lyapunov=None)
    return Design("5.1", "printed", "delta", float(T),
                  {"L": L, "Gamma": G, "theta": np.array([[th]])}, cert, (info,),
                  {"P_thesis": P_thesis},
                  {"theta": th, "eps": [eps1, eps2, eps3], "margin": mg,
                   "sound": eps3 > 0})


class Repaired51:
    """Compiled repaired Theorem 5.1 design for sizes (n, q, p) (reused across T).

    See :func:`repaired`.
    """

    def __init__(self, Cd, q: int, *, theta: float = THETA_THESIS, decay: float = 1.0,
                 operator: str = "delta", solver: str = "clarabel", margin: float | None = None
                 ) -> None:
        Cd = np.atleast_2d(np.asarray(Cd, dtype=float))
        self.n, self.q, self.p = Cd.shape[1], q, Cd.shape[0]
        self.theta, self.decay, self.operator, self.solver = float(theta), decay, operator, solver
        Co = np.hstack([Cd, np.zeros((self.p, q))])
        self.obs = ObserverProblem(self.n + q, self.p, Co, decay=decay, operator=operator,
                                   solver=solver, margin=margin)

    def design(self, Ad, Cd, Ed, T: float) -> Design:
        Ad, Cd, Ed = model_arrays(Ad, C=Cd, E=Ed)
        if not (-2.0 / T < self.theta < 0.0):
            raise ValueError(f"theta must lie in (−2/T, 0) = ({-2.0 / T:g}, 0), got {self.theta}")
        Ao, _ = augmented_observer(Ad, Ed, Cd, self.theta)
        La, lyap, info = self.obs.solve(Ao, T)
        n = self.n
        L, Gamma = La[:n], -La[n:]
        cert = check_theorem51(Ad, Cd, Ed, T, L, Gamma, self.theta, lyapunov=lyap,
                               decay=self.decay)
        return Design("5.1", "repaired", self.operator, float(T),
                      {"L": L, "Gamma": Gamma, "theta": np.array([[self.theta]])}, cert,
                      (info,), lyap,
                      {"theta": self.theta, "decay": self.decay, "margin": self.obs.margin})


def repaired(Ad, Bd, Cd, Ed, T, *, theta: float = THETA_THESIS, decay: float = 1.0,
             operator: str = "delta", solver: str = "clarabel", margin: float | None = None
             ) -> Design:
    """Repaired Theorem 5.1 ("R2"): same observer (5-3), true LMI.

    Departures from the thesis: the Lyapunov function is a full V = eᵀP_oe on e = [e_x; e_f]
    instead of e_xᵀHe_x + e_fᵀe_f (whose fixed weight on e_f caps the certified decay near 2|θ|
    and never rewards Γ); no Young/ε terms: the LMI is the exact δ-Lyapunov inequality

        A_errᵀP_o + P_oA_err + T·A_errᵀP_oA_err ≺ −αP_o   (α = ``decay``, 1/s),

    written with Y = P_oL_a, L_a = [L; −Γ] and the √T-balanced Schur block (lmi.synthesis).
    θ (``theta``) is fixed (thesis: −1.1, must lie in (−2/T, 0)). The objective
    min ‖Y‖_F + μλ_max(P_o), P_o ⪰ I, picks a unique, T-consistent gain. It certifies
    |1 + Tλ|² ≤ 1 − αT for every eigenvalue of A_err, i.e. δ-exponential stability of the error
    system for φ = 0 (ultimate boundedness otherwise). ``operator="shift"`` writes the same
    design with A_q = I + TA_δ (for the conditioning comparison). ``Bd`` is unused.
    """
    Ad, Cd, Ed = model_arrays(Ad, C=Cd, E=Ed)
    return Repaired51(Cd, Ed.shape[1], theta=theta, decay=decay, operator=operator,
                      solver=solver, margin=margin).design(Ad, Cd, Ed, T)
