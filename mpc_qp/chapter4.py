"""Chapter 4 condensed shift-operator MPC as a parametric QP (thesis (4-28)…(4-42), (4-46)…(4-50)).

Model (4-7)/(4-46): x(k+1) = A x(k) + B u(k) + d(k), y = C x (SISO: B (n,1), C (1,n)); the
disturbance estimate d̂ (4-8) is held constant over the horizon, as the thesis does.  The
fault-tolerant variant (4-48)…(4-50) is the same problem with B → B·(1 + γ̂) (Ω = (1 + γ̂)G):
build it by passing the reconfigured B.

Prediction (4-28), (4-38)…(4-41), with the errata fixed (W starts at CA; G̃ = G⃖ + G⃗Γ)::

    y = W x(k) + G̃ u_u + Q d̂,      y = [y(k+1) … y(k+Np)],   u_u = [u(k) … u(k+Nc−1)]
    W = [CA; CA²; …; CA^Np]                                  (Np, n)
    G_ji = C A^{j−i} B  (j ≥ i, 1-based; Np × Np lower-triangular Toeplitz)
    G̃ = G[:, :Nc] + G[:, Nc:] Γ,   Γ = [0 … 0 1] repeated Np − Nc times  (input held after Nc)
    Q_ji = C A^{j−i}  (n-wide blocks); with d̂ constant, Q d̂ = Q_hold d̂,  Q_hold = Σ_i Q_ji

Increments (4-30), (4-31): Δu = D u_u + e_u, D lower bidiagonal (1, −1), e_u = [−u(k−1), 0 …].

Cost (4-34) with unit weights generalised by λ (thesis λ = 1)::

    J = Σ_{j=1..Np} (y(k+j) − r(k+j))² + λ Σ_{i=0..Nc−1} Δu(k+i)²

Constraints (4-32), (4-33): u_min ≤ u(k+i) ≤ u_max, Δu_min ≤ Δu(k+i) ≤ Δu_max (i < Nc) and,
optionally, |y(k+j)| ≤ y_max (§4.3.4.1 lists |δ_f| ≤ 45°, the thesis's M has no such rows).

The builder returns a :class:`mpc_qp.condensed.CondensedQP` (objective value = J), so
:func:`mpc_qp.solvers.solve` and the embedded method apply unchanged, with the parameter

    p = [x̂ (n) ; u_prev (1) ; d̂ (n) ; r (1, or Np with ``reference="preview"``)]

(``CondensedQP.Ny`` = Np, ``CondensedQP.Nu`` = Nc − 1: Nc free moves).  ``basis="samples"``:
z = u_u (the thesis's decision variable); ``basis="increments"``: z = Δu.

The printed closed form (4-42) treats every inequality row as active; the stacked ± rows make
M D 𝓗⁻¹(MD)ᵀ singular (:func:`thesis_all_active_matrix` shows it).  :func:`active_set_solution`
is the corrected Lagrange form on a given active set, :func:`unconstrained_solution` the
reference −𝓗⁻¹g.  Plain numpy; no ``sbw_design`` import.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .condensed import CondensedQP
from .exceptions import QPParameterError
from .settings import MPCSettings

__all__ = [
    "Chapter4Prediction",
    "prediction_matrices",
    "predict_outputs",
    "chapter4_mpc",
    "THESIS_SETTINGS",
    "pack_p4",
    "thesis_constraints",
    "thesis_all_active_matrix",
    "unconstrained_solution",
    "active_set_solution",
]

BASES = ("samples", "increments")
REFERENCES = ("constant", "preview")


@dataclass(frozen=True)
class Chapter4Prediction:
    """The matrices of (4-28)…(4-41) (sizes in the field comments; Nc ≤ Np).

    W (Np,n); G (Np,Np) full Toeplitz; G_tilde (Np,Nc) with the input held after Nc;
    Gamma (Np−Nc, Nc) the hold map of the tail inputs; Q (Np, n·Np) the disturbance map;
    Q_hold (Np,n) = Q (1_Np ⊗ I_n) for a d̂ held over the horizon; D (Nc,Nc) first differences.
    """

    W: np.ndarray
    G: np.ndarray
    G_tilde: np.ndarray
    Gamma: np.ndarray
    Q: np.ndarray
    Q_hold: np.ndarray
    D: np.ndarray
    Np: int
    Nc: int


def _siso(A: np.ndarray, B: np.ndarray, C: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    if A.shape != (n, n):
        raise QPParameterError(f"A must be square, got {A.shape}")
    B = np.asarray(B, dtype=float).reshape(n, -1)
    C = np.asarray(C, dtype=float).reshape(-1, n)
    if B.shape[1] != 1 or C.shape[0] != 1:
        raise QPParameterError("the Chapter 4 builder is SISO (B (n,1), C (1,n))")
    for name, M in (("A", A), ("B", B), ("C", C)):
        if not np.all(np.isfinite(M)):
            raise QPParameterError(f"{name} has non-finite entries")
    return A, B, C


def _horizons(Np: int, Nc: int) -> tuple[int, int]:
    """(Np, Nc) validated as the settings they are: Ny = Np, Nu + 1 = Nc free moves."""
    s = MPCSettings(Ny=Np, Nu=Nc - 1)
    return s.Ny, s.Nu + 1


def prediction_matrices(A: Any, B: Any, C: Any, Np: int = 20, Nc: int = 4
                        ) -> Chapter4Prediction:
    """W, G, G̃, Γ, Q, Q_hold and D of (4-28)…(4-41) for x⁺ = A x + B u + d, y = C x."""
    A, B, C = _siso(A, B, C)
    Np, Nc = _horizons(Np, Nc)
    n = A.shape[0]
    CA = [C.copy()]  # CA[j] = C A^j
    for _ in range(Np):
        CA.append(CA[-1] @ A)
    W = np.vstack(CA[1:Np + 1])
    h = np.array([(CA[j] @ B).item() for j in range(Np)])  # Markov parameters C A^j B
    G = np.zeros((Np, Np))
    Q = np.zeros((Np, n * Np))
    for j in range(Np):
        for i in range(j + 1):
            G[j, i] = h[j - i]
            Q[j, n * i:n * (i + 1)] = CA[j - i][0]
    Gamma = np.zeros((Np - Nc, Nc))
    Gamma[:, Nc - 1] = 1.0
    G_tilde = G[:, :Nc] + G[:, Nc:] @ Gamma
    Q_hold = Q @ np.kron(np.ones((Np, 1)), np.eye(n))
    D = np.eye(Nc) - np.eye(Nc, k=-1)
    return Chapter4Prediction(W=W, G=G, G_tilde=G_tilde, Gamma=Gamma, Q=Q, Q_hold=Q_hold, D=D,
                              Np=Np, Nc=Nc)


def predict_outputs(pred: Chapter4Prediction, x: Any, u_u: Any, d_hat: Any) -> np.ndarray:
    """y(k+1 … k+Np) = W x + G̃ u_u + Q d̂ (4-28); ``d_hat`` (n,) held, or (Np, n) per step."""
    x = np.asarray(x, dtype=float).reshape(-1)
    u = np.asarray(u_u, dtype=float).reshape(-1)
    if u.size != pred.Nc:
        raise QPParameterError(f"u_u has {u.size} entries, expected Nc = {pred.Nc}")
    d = np.asarray(d_hat, dtype=float)
    qd = pred.Q_hold @ d.reshape(-1) if d.ndim == 1 else pred.Q @ d.reshape(-1)
    return pred.W @ x + pred.G_tilde @ u + qd


def _layout(n: int, nr: int) -> tuple[tuple[str, int, int], ...]:
    return (("x", 0, n), ("u_prev", n, n + 1), ("d_hat", n + 1, 2 * n + 1),
            ("r", 2 * n + 1, 2 * n + 1 + nr))


def _constraint_rows(pred: Chapter4Prediction, Cy: np.ndarray, Ee: np.ndarray,
                     bounds: tuple[float, float, float, float], y_max: float | None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[str, ...]]:
    """Rows of A_U U ≤ b0 + S_U p in the sample basis U = u_u, with their labels."""
    u_min, u_max, du_min, du_max = bounds
    Nc, Np, D = pred.Nc, pred.Np, pred.D
    npar = Cy.shape[1]
    eye = np.eye(Nc)
    A_rows = [eye, -eye, D, -D]
    b_rows = [np.full((Nc, 1), u_max), np.full((Nc, 1), -u_min),
              np.full((Nc, 1), du_max), np.full((Nc, 1), -du_min)]
    S_rows = [np.zeros((Nc, npar)), np.zeros((Nc, npar)), -Ee, Ee]
    labels = [f"{kind}[{i}]" for kind in ("u_max", "u_min", "du_max", "du_min")
              for i in range(Nc)]
    if y_max is not None:
        if not y_max > 0:
            raise QPParameterError(f"y_max must be > 0, got {y_max}")
        A_rows += [pred.G_tilde, -pred.G_tilde]
        b_rows += [np.full((Np, 1), y_max), np.full((Np, 1), y_max)]
        S_rows += [-Cy, Cy]
        labels += [f"y_max[{j}]" for j in range(1, Np + 1)]
        labels += [f"y_min[{j}]" for j in range(1, Np + 1)]
    return np.vstack(A_rows), np.vstack(b_rows), np.vstack(S_rows), tuple(labels)




#: §4.3.4.1: Np = 20, Nc = 4 (Nu = 3), λ = 1, |u| ≤ 5 V, |Δu| ≤ 0.2 V per sample
THESIS_SETTINGS = MPCSettings(Ny=20, Nu=3, lam=1.0, u_max=5.0, du_max=0.2)


def chapter4_mpc(A: Any, B: Any, C: Any, settings: MPCSettings = THESIS_SETTINGS, *,
                 basis: str = "samples", reference: str = "constant",
                 T: float = float("nan")) -> CondensedQP:
    """The Chapter 4 MPC (4-28)…(4-41) as a CondensedQP (objective value = J of (4-34)).

    ``A`` (n,n), ``B`` (n,1), ``C`` (1,n): the ZOH shift model at period T [s] (T only recorded);
    pass B·(1 + γ̂) for the reconfigured model (4-46)/(4-48).  ``settings``: Ny = Np, Nu + 1 =
    Nc free moves, λ, limits in the input's units, optional ``y_max`` [output units].
    ``reference``: "constant" (r held over the horizon, one p entry) or "preview"
    (r(k+1…k+Np), Np entries).  ``basis``: "samples" (z = u_u) or "increments" (z = Δu).
    """
    if basis not in BASES:
        raise QPParameterError(f"basis must be one of {BASES}, got {basis!r}")
    if reference not in REFERENCES:
        raise QPParameterError(f"reference must be one of {REFERENCES}, got {reference!r}")
    lam = settings.lam
    pred = prediction_matrices(A, B, C, settings.Ny, settings.Nu + 1)
    n = pred.W.shape[1]
    Np, Nc = pred.Np, pred.Nc
    nr = 1 if reference == "constant" else Np
    lay = _layout(n, nr)
    npar = lay[-1][2]
    Cy = np.zeros((Np, npar))  # y = G̃ U + Cy p
    Cy[:, :n] = pred.W
    Cy[:, n + 1:2 * n + 1] = pred.Q_hold
    Cc = Cy.copy()  # y − r
    Cc[:, 2 * n + 1:] = -np.ones((Np, 1)) if nr == 1 else -np.eye(Np)
    Ee = np.zeros((Nc, npar))
    Ee[0, n] = -1.0
    Gt, D = pred.G_tilde, pred.D
    HU = 2.0 * (Gt.T @ Gt + lam * D.T @ D)
    FU = 2.0 * (Gt.T @ Cc + lam * D.T @ Ee)
    Y0 = 2.0 * (Cc.T @ Cc + lam * Ee.T @ Ee)
    bounds = (settings.u_min, settings.u_max, settings.du_min, settings.du_max)
    AU, b0, SU, labels = _constraint_rows(pred, Cy, Ee, bounds, settings.y_max)
    Mp = np.zeros((Nc, npar))
    if basis == "samples":
        Mz = np.eye(Nc)
    else:
        Mz = np.tril(np.ones((Nc, Nc)))  # D⁻¹
        Mp[:, n] = 1.0
    H = Mz.T @ HU @ Mz
    Y = Y0 + Mp.T @ HU @ Mp + FU.T @ Mp + Mp.T @ FU
    return CondensedQP(
        H=0.5 * (H + H.T), F=Mz.T @ (FU + HU @ Mp), Y=0.5 * (Y + Y.T), A_in=AU @ Mz, b0=b0,
        S=SU - AU @ Mp, u_z=Mz[:1].copy(), u_p=Mp[:1].copy(), U_z=Mz, U_p=Mp,
        dU_z=D @ Mz, dU_p=D @ Mp + Ee, p_layout=lay, row_labels=labels, operator="q-ch4",
        basis=basis, T=float(T), settings=settings, output_weight="samples", uses_fault=False,
        pred=None)


def pack_p4(qp: CondensedQP, x: Any, u_prev: float, d_hat: Any, r: Any) -> np.ndarray:
    """p = [x̂; u_prev; d̂; r] for a :func:`chapter4_mpc` QP; ``r`` scalar or (Np,) preview."""
    n = qp.slice_of("x").stop
    nr = qp.slice_of("r").stop - qp.slice_of("r").start
    xs = np.asarray(x, dtype=float).reshape(-1)
    ds = np.asarray(d_hat, dtype=float).reshape(-1)
    rs = np.asarray(r, dtype=float).reshape(-1)
    if xs.size != n or ds.size != n:
        raise QPParameterError(f"x and d_hat need {n} entries, got {xs.size}, {ds.size}")
    if rs.size != nr:
        raise QPParameterError(f"r needs {nr} entries, got {rs.size}")
    return qp.check_p(np.concatenate([xs, [float(u_prev)], ds, rs]))


def thesis_constraints(Nc: int, u_prev: float, u_min: float, u_max: float, du_min: float,
                       du_max: float) -> tuple[np.ndarray, np.ndarray]:
    """(M, γ) of (4-35)/(4-36) with the (4-33) sign typos fixed: M Δu ≤ γ, Δu = [Δu(k) …].

    M = [−D⁻¹; D⁻¹; −I; I] (4Nc × Nc),
    γ = [−𝒰_min − D⁻¹e_u; 𝒰_max + D⁻¹e_u; −Δ𝒰_min; Δ𝒰_max],  e_u = [−u(k−1), 0, …].
    """
    Dinv = np.tril(np.ones((Nc, Nc)))
    e_u = np.zeros((Nc, 1))
    e_u[0, 0] = -float(u_prev)
    one = np.ones((Nc, 1))
    M = np.vstack([-Dinv, Dinv, -np.eye(Nc), np.eye(Nc)])
    gam = np.vstack([-u_min * one - Dinv @ e_u, u_max * one + Dinv @ e_u,
                     -du_min * one, du_max * one])
    return M, gam


def thesis_all_active_matrix(qp: CondensedQP) -> np.ndarray:
    """M D 𝓗⁻¹ (M D)ᵀ of (4-42) in the u_u variables, every row of (4-35) taken as active.

    Its rank is at most Nc (4Nc rows), so the inversion (4-42) prints is impossible.
    ``qp`` must be in the samples basis.
    """
    if qp.basis != "samples":
        raise QPParameterError("thesis_all_active_matrix needs basis='samples' (z = u_u)")
    Nc = qp.Nu + 1
    M, _ = thesis_constraints(Nc, 0.0, -1.0, 1.0, -1.0, 1.0)
    D = np.eye(Nc) - np.eye(Nc, k=-1)
    MD = M @ D
    return MD @ np.linalg.solve(qp.H, MD.T)


def unconstrained_solution(qp: CondensedQP, p: Any) -> np.ndarray:
    """z* = −𝓗⁻¹ g(p), g = F p: the minimiser without constraints, (nz, 1)."""
    return -np.linalg.solve(qp.H, qp.q(p))


def active_set_solution(qp: CondensedQP, p: Any, active: Sequence[int]
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The corrected Lagrange closed form (4-42) on the rows ``active`` of A_in z ≤ b(p).

    Solves min ½zᵀ𝓗z + gᵀz s.t. A_a z = b_a:  λ* = −(A_a𝓗⁻¹A_aᵀ)⁻¹(b_a + A_a𝓗⁻¹g),
    z* = −𝓗⁻¹(g + A_aᵀλ*).  Returns (z*, λ*); λ* ≥ 0 and A z* ≤ b certify optimality.
    Raises QPParameterError if the active rows are linearly dependent.
    """
    idx = np.asarray(list(active), dtype=int)
    g = qp.q(p)
    z0 = -np.linalg.solve(qp.H, g)
    if idx.size == 0:
        return z0, np.zeros((0, 1))
    Aa = qp.A_in[idx]
    ba = qp.b(p)[idx]
    HiA = np.linalg.solve(qp.H, Aa.T)
    K = Aa @ HiA
    if np.linalg.matrix_rank(K) < idx.size:
        raise QPParameterError("active rows are linearly dependent (A_a 𝓗⁻¹ A_aᵀ singular)")
    lam = np.linalg.solve(K, Aa @ z0 - ba)
    return z0 - HiA @ lam, lam
