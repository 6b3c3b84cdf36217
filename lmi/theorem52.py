"""Theorem 5.2 (thesis §5.4): observer (5-40) + FTC law (5-41), LMI (5-76).

Observer and law::

    δx̂_f = A_δx̂_f + B_δu_f + B_δf̂ + L(y_f − ŷ_f),   δf̂ = G(y_f − ŷ_f)
    u_f = K(x − x̂_f) + u − f̂

Error dynamics (the contract, e = [e_x; e_e; e_f], w exogenous)::

    A_err = [[A_δ − B_δK, −B_δK, −B_δ], [0, A_δ − LC_δ, B_δ], [0, −GC_δ, 0]]

Gains returned: ``K`` (m×n), ``L`` (n×p), ``G`` (m×p). The fault enters through B_δ
(thesis: E_δ = B_δ), so ``Ed`` must be None or equal to ``Bd``.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from lmi.certificate import augmented_observer, check_theorem52
from lmi.core import (
    SYM,
    Design,
    SolverInfo,
    block_matrix,
    model_arrays,
    posdef,
    solve_strict,
    strict_margin,
)
from lmi.exceptions import InfeasibleByConstruction
from lmi.synthesis import ObserverProblem, StateFeedbackProblem


def _arrays(Ad, Bd, Cd, Ed=None):
    Ad, Bd, Cd = model_arrays(Ad, B=Bd, C=Cd)
    if Ed is not None and not np.allclose(np.asarray(Ed, dtype=float), Bd, rtol=1e-12, atol=0):
        raise ValueError("Theorems 5.2/5.3 model the fault through B_δ: Ed must equal Bd")
    return Ad, Bd, Cd


def printed_setup(Ad, Bd, Cd, Ed, T, K, solver: str, margin: float | None, check=None):
    """The start both printed theorems share: the arrays (E_δ must equal B_δ), ``check(T)``
    (their structural check, None: skipped), the strict margin of ``solver`` and K (default:
    the repaired state-feedback step).  Returns Ad, Bd, Cd, margin, K."""
    Ad, Bd, Cd = _arrays(Ad, Bd, Cd, Ed)
    if check is not None:
        check(T)
    mg = strict_margin(solver, margin)
    if K is None:
        K, _, _ = StateFeedbackProblem(*Bd.shape, solver=solver).solve(Ad, Bd, T)
    return Ad, Bd, Cd, mg, np.atleast_2d(np.asarray(K, dtype=float))


def structural_check(T: float) -> None:
    """Raise :class:`InfeasibleByConstruction`: printed (5-76) has diagonal blocks ⪰ 0.

    Ω(3,3) = T·B_δᵀP₂B_δ ⪰ 0 (≻ 0 if B_δ ≠ 0) and Ω(4,4) = (T+2)P₄ + TP₂ ≻ 0 for every
    P₂, P₄ ≻ 0; Σ ≺ 0 needs every diagonal block ≺ 0, so (5-76) is infeasible for every T > 0
    and every K.
    """
    if T > 0:
        raise InfeasibleByConstruction(
            "Ω(3,3) = T·B_δᵀP₂B_δ", "(5-76)",
            "this diagonal block is ⪰ 0 for every P₂ ≻ 0 (and Ω(4,4) = (T+2)P₄ + TP₂ ≻ 0), but "
            "Σ ≺ 0 requires every diagonal block ≺ 0: infeasible for every T > 0 and every K")


def printed(Ad, Bd, Cd, Ed, T, *, K=None, tau24: float = 1.0, check_structure: bool = True,
            solver: str = "clarabel", margin: float | None = None) -> Design:
    """Theorem 5.2 as printed, (5-76), as reconstructed in docs/errata.md.

    With ``check_structure`` (default) this raises :class:`InfeasibleByConstruction` (see
    :func:`structural_check`) without calling a solver. With ``check_structure=False`` it
    assembles the full 13-block Σ (block rows e_x, e_e, e_f, w and the nine auxiliary blocks
    −X, −X, −X, −X, −TX, −TX, −TP₂, −TP₃, −TX) with K fixed (the inequality is bilinear in
    K·X; default K from the repaired state-feedback step), variables X, P₂, P₃, P₄ ≻ 0, L̄, Ḡ
    (L = P₂⁻¹L̄ᵀ, G = P₃⁻¹Ḡᵀ), Ω(2,4) = P₂ + τ₂₄(A_δᵀP₂ − C_δᵀL̄) with τ₂₄ = ``tau24``
    (printed: 1), and asks the solver; expected outcome :class:`~lmi.exceptions.Infeasible`.
    """
    A, B, C, mg, K = printed_setup(Ad, Bd, Cd, Ed, T, K, solver, margin,
                                   structural_check if check_structure else None)
    (n, m), p = B.shape, C.shape[0]
    X = cp.Variable((n, n), symmetric=True, name="X")
    P2 = cp.Variable((n, n), symmetric=True, name="P2")
    P3 = cp.Variable((m, m), symmetric=True, name="P3")
    P4 = cp.Variable((n, n), symmetric=True, name="P4")
    Lb = cp.Variable((p, n), name="L_bar")
    Gb = cp.Variable((p, m), name="G_bar")
    AK = A - B @ K
    BK = B @ K
    O11 = X @ AK.T + AK @ X
    O22 = P2 @ A + A.T @ P2 - Lb.T @ C - C.T @ Lb
    O23 = -C.T @ Gb + P2 @ B + T * (A.T @ P2 @ B) - T * (C.T @ Lb @ B)
    O24 = P2 + tau24 * (A.T @ P2 - C.T @ Lb)
    O33 = T * (B.T @ P2 @ B)
    O34 = T * (B.T @ P2)
    O44 = (T + 2) * P4 + T * P2
    Zn = np.zeros((n, n))
    # Σ(1,2): rows e_x, e_e, e_f, w; columns a1..a9 (sizes n,n,n,n,n,n,n,m,n)
    G11 = T * (X @ AK.T)
    G72 = T * (A.T @ P2 - C.T @ Lb)
    G82 = T * (C.T @ Gb)
    rows12 = [
        [G11, Zn, Zn, Zn, G11, Zn, Zn, np.zeros((n, m)), Zn],
        [Zn, -BK.T, T * BK.T, Zn, Zn, T * BK.T, G72, G82, Zn],
        [np.zeros((m, n)), -B.T, np.zeros((m, n)), B.T, np.zeros((m, n)), np.zeros((m, n)),
         np.zeros((m, n)), np.zeros((m, m)), T * B.T],
        [Zn, Zn, Zn, Zn, Zn, Zn, Zn, np.zeros((n, m)), Zn],
    ]
    diag22 = [-X, -X, -X, -X, -T * X, -T * X, -T * P2, -T * P3, -T * X]
    s11 = [
        [O11, -BK, -B, Zn],
        [SYM, O22, O23, O24],
        [SYM, SYM, O33, O34],
        [SYM, SYM, SYM, O44],
    ]
    k = 13
    rows: list[list] = [[0] * k for _ in range(k)]
    for i in range(4):
        for j in range(4):
            rows[i][j] = s11[i][j]
        for j in range(9):
            rows[i][4 + j] = rows12[i][j]
    for a in range(9):
        rows[4 + a][4 + a] = diag22[a]
    for i in range(k):
        for j in range(i):
            rows[i][j] = SYM
    Sigma = block_matrix(rows, name="(5-76) as printed")
    info = solve_strict(Sigma, [posdef(V, mg) for V in (X, P2, P3, P4)],
                        (X, P2, P3, P4, Lb, Gb), solver, "Theorem 5.2 printed LMI (5-76)", mg)
    P2v, P3v = P2.value, P3.value
    L = np.linalg.solve(P2v, Lb.value.T)
    G = np.linalg.solve(P3v, Gb.value.T)
    cert = check_theorem52(A, B, C, T, K, L, G)
    return Design("5.2", "printed", "delta", float(T), {"K": K, "L": L, "G": G}, cert, (info,),
                  {"X": X.value, "P2": P2v, "P3": P3v, "P4": P4.value},
                  {"tau24": tau24, "margin": mg})


class Repaired52:
    """Compiled repaired Theorem 5.2 design for sizes (n, m, p), reusable across T.

    See :func:`repaired`. ``design`` only updates CVXPY Parameters, so a T sweep compiles
    each of the two LMIs once.
    """

    def __init__(self, Cd, m: int, *, decay: float = 1.0, operator: str = "delta",
                 solver: str = "clarabel", margin: float | None = None) -> None:
        Cd = np.atleast_2d(np.asarray(Cd, dtype=float))
        self.n, self.m, self.p = Cd.shape[1], m, Cd.shape[0]
        self.decay, self.operator = decay, operator
        self.sf = StateFeedbackProblem(self.n, m, decay=decay, operator=operator, solver=solver,
                                       margin=margin)
        Co = np.hstack([Cd, np.zeros((self.p, m))])
        self.obs = ObserverProblem(self.n + m, self.p, Co, decay=decay, operator=operator,
                                   solver=solver, margin=margin)

    def design(self, Ad, Bd, Cd, T: float) -> Design:
        Ad, Bd, Cd = _arrays(Ad, Bd, Cd)
        K, lyK, infoK = self.sf.solve(Ad, Bd, T)
        Ao, _ = augmented_observer(Ad, Bd, Cd)
        La, lyO, infoO = self.obs.solve(Ao, T)
        L, G = La[: self.n], La[self.n:]
        lyap = {**lyK, **lyO}
        cert = check_theorem52(Ad, Bd, Cd, T, K, L, G, lyapunov=lyap, decay=self.decay)
        infos: tuple[SolverInfo, ...] = (infoK, infoO)
        return Design("5.2", "repaired", self.operator, float(T), {"K": K, "L": L, "G": G}, cert,
                      infos, lyap, {"decay": self.decay, "margin": self.sf.margin})


def repaired(Ad, Bd, Cd, Ed, T, *, decay: float = 1.0, operator: str = "delta",
             solver: str = "clarabel", margin: float | None = None) -> Design:
    """Repaired Theorem 5.2: two true LMIs, same structure.

    Departures from the thesis: (i) w is an exogenous input (the printed δw = w row makes the
    augmented system unstable for every gain), so the error state is [e_x; e_e; e_f];
    (ii) the bilinear K·X coupling is removed by designing K first from the δ state-feedback
    LMI (X = P₁⁻¹, Y = KX)::

        (A_δ − B_δK)X + X(·)ᵀ + T(A_δ − B_δK)X(·)ᵀ ≺ −αX,

    then (L, G) from the augmented-observer LMI with a full P_o on [e_e; e_f] (the printed
    block-diagonal P forces Ω(3,3) = T·B_δᵀP₂B_δ ⪰ 0)::

        A_oᵀ... : (A_o − L_aC_o)ᵀP_o + P_o(·) + T(·)ᵀP_o(·) ≺ −αP_o,
        A_o = [[A_δ, B_δ], [0, 0]], C_o = [C_δ, 0], L_a = [L; G], Z = P_oL_a.

    A_err is block upper-triangular, so its spectrum is the union of the two certified
    spectra: |1 + Tλ|² ≤ 1 − αT (α = ``decay``, 1/s) for every eigenvalue. No ε's (the printed
    ε₁…ε₅ do not occur in (5-76)). Both LMIs use the √T-balanced Schur form; the objective
    min ‖Y‖_F (‖Z‖_F) + μλ_max gives unique gains. ``operator="shift"`` writes the same two
    LMIs with A_q = I + TA_δ, B_q = TB_δ (conditioning comparison).
    """
    Ad, Bd, Cd = _arrays(Ad, Bd, Cd, Ed)
    return Repaired52(Cd, Bd.shape[1], decay=decay, operator=operator, solver=solver,
                      margin=margin).design(Ad, Bd, Cd, T)
