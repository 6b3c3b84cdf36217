"""The thesis's δ coordinates of a condensed QP (§5.2): the raw δ basis z = [δ⁰u … δ^{Nu}u]
the word-length study quantises, the condition numbers of H in every basis, and the literal
matrices of (5-19)…(5-34), for comparisons only (they reach 1e37 at T = 0.01).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .condensed import CondensedQP, _diff_matrix, _model, binomial_matrix
from .exceptions import QPParameterError

__all__ = ["raw_delta", "conditioning", "thesis_delta_prediction"]


def raw_delta(qp: CondensedQP) -> tuple[CondensedQP, np.ndarray]:
    """The same QP in the thesis's raw δ coordinates z_raw = u_u = [δ⁰u … δ^{Nu}u].

    Returns (qp_raw, scale) with z_scaled = scale ⊙ z_raw, scale_i = T^i.  Works for any basis
    whose U_p = 0 (all δ bases and "samples"); this is the coordinate system the word-length
    study quantises.  Expect cond(H_raw) ~ T^{-2Nu}.
    """
    if not np.isfinite(qp.T):
        raise QPParameterError("raw δ coordinates need the sample time T")
    if np.any(qp.U_p != 0):
        raise QPParameterError("raw_delta needs a basis with U_p = 0 (not increments)")
    G = np.kron(binomial_matrix(qp.Nu, qp.T), np.eye(qp.m))
    Mz = np.linalg.solve(qp.U_z, G)  # z_old = Mz z_raw  (U = U_z z_old = Γ z_raw)
    H = Mz.T @ qp.H @ Mz
    raw = replace(qp, H=0.5 * (H + H.T), F=Mz.T @ qp.F, A_in=qp.A_in @ Mz, u_z=qp.u_z @ Mz,
                  U_z=G, dU_z=qp.dU_z @ Mz, basis="raw")
    scale = np.repeat([qp.T**i for i in range(qp.Nu + 1)], qp.m)
    return raw, scale


def _cond(H: np.ndarray) -> float:
    s = np.linalg.svd(H, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def conditioning(qp: CondensedQP) -> dict[str, float]:
    """Condition numbers of H in several coordinates (2-norm, via SVD of the float matrix).

    Keys: "H" (this qp's basis), "H_samples" (z = U), "H_increments" (z = ΔU),
    "H_scaled_delta" (z_i = T^i δ^i u) and "H_raw_delta" (z = u_u, thesis), each obtained from
    the sample-basis Hessian by the exact change of variables (Γ_Nu built analytically).
    Note cond(H_raw) in float64 saturates near 1e16–1e17 (the smallest singular values are
    lost), so values above ~1e15 are lower bounds.
    """
    N1, Im = qp.Nu + 1, np.eye(qp.m)
    HU = np.linalg.solve(qp.U_z.T, np.linalg.solve(qp.U_z.T, qp.H.T).T)  # U_z^{-T} H U_z^{-1}
    HU = 0.5 * (HU + HU.T)
    out = {"H": _cond(qp.H), "H_samples": _cond(HU)}
    L = np.linalg.inv(_diff_matrix(N1, qp.m))
    out["H_increments"] = _cond(L.T @ HU @ L)
    Gs = np.kron(binomial_matrix(qp.Nu), Im)
    out["H_scaled_delta"] = _cond(Gs.T @ HU @ Gs)
    if np.isfinite(qp.T):
        G = np.kron(binomial_matrix(qp.Nu, qp.T), Im)
        Hraw = G.T @ HU @ G
        out["H_raw_delta"] = _cond(Hraw)
    return out


def thesis_delta_prediction(Ad, Bd, Cd, Ed, T: float, Ny: int, Nu: int) -> dict[str, np.ndarray]:
    """The literal thesis matrices of (5-19)…(5-34) in raw δ coordinates (ill-conditioned).

    Returns W ((Ny+1)×n), G ((Ny+1)×Ny), Q, Gamma_Ny, Gamma_Nu, Gamma_f (order Ny−1),
    P_hold = Γ⃗_yy⁻¹(Γ̄ − Γ⃖_yu), G_tilde = G⃖ + G⃗ P_hold.  For comparisons and the
    word-length study only -- at T = 0.01 entries reach 1e37; never solve with these.
    """
    Ad, Bd, Cd, Ed, _ = _model(Ad, Bd, Cd, Ed)
    W = np.vstack([Cd @ np.linalg.matrix_power(Ad, j) for j in range(Ny + 1)])
    G = np.zeros((Ny + 1, Ny))
    Q = np.zeros((Ny + 1, Ny))
    for j in range(1, Ny + 1):
        for i in range(j):
            Apow = np.linalg.matrix_power(Ad, j - 1 - i)
            G[j, i] = (Cd @ Apow @ Bd)[0, 0]
            if Ed is not None:
                Q[j, i] = (Cd @ Apow @ Ed)[0, 0]
    GNy1 = binomial_matrix(Ny - 1, T)  # rows/cols 0..Ny-1 of the input δ-powers
    gamma_u = GNy1[Nu, : Nu + 1]
    tail = list(range(Nu + 1, Ny))
    G_yu = GNy1[np.ix_(tail, list(range(Nu + 1)))]
    G_yy = GNy1[np.ix_(tail, tail)]
    Gbar = np.tile(gamma_u, (len(tail), 1))
    P_hold = np.linalg.solve(G_yy, Gbar - G_yu) if tail else np.zeros((0, Nu + 1))
    G_tilde = G[:, : Nu + 1] + (G[:, Nu + 1:] @ P_hold if tail else 0.0)
    return {"W": W, "G": G, "Q": Q, "Gamma_Ny": binomial_matrix(Ny, T),
            "Gamma_Nu": binomial_matrix(Nu, T), "Gamma_f": GNy1, "P_hold": P_hold,
            "G_tilde": G_tilde}
