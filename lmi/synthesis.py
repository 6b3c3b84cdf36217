"""Compiled CVXPY problems shared by the repaired Theorem 5.1–5.3 designs.

Two true LMIs, each compiled once and re-solved with new CVXPY Parameters when T (and with it
A_δ, B_δ) changes, which is what a T sweep needs (DPP: every parameter enters affinely, each
product is parameter × variable):

* :class:`StateFeedbackProblem`: K for A_δ − B_δK (dual form, X = P⁻¹ ≻ 0, Y = KX).
  δ operator, balanced √T Schur form (cond stays O(1) as T → 0)::

      S = A X − B Y,   [[S + Sᵀ + αX, √T S], [√T Sᵀ, −X]] ≺ 0
      ⇔ (A−BK)X + X(A−BK)ᵀ + T(A−BK)X(A−BK)ᵀ ≺ −αX  ⇒  |1 + Tλ|² < 1 − αT.

  Optional robustness to ΔA = D F M1 (‖F‖ ≤ 1, here D = −B_δE1: ΔK = E1F1M1) by Lemma 5.4:
  (1,1) += ε D Dᵀ, border [M1X, √T M1X] with −εI (ε a decision variable).
  Shift operator: [[−(1−αT)X, S_q], [S_qᵀ, −X]] ≺ 0 with S_q = A_qX − B_qY.
* :class:`ObserverProblem`: L_a for A_o − L_aC_o (primal form, P ≻ 0 full, Z = P L_a)::

      Ŝ = P A_o − Z C_o,   [[Ŝ + Ŝᵀ + αP, √T Ŝᵀ], [√T Ŝ, −P]] ≺ 0.

  Optional robustness to ΔL_a = D_o F E_o by Lemma 5.4: (1,1) += ε E_oᵀE_o, border
  [−D_oᵀP, −√T D_oᵀP] with −εI. Shift: [[−(1−αT)P, Ŝ_qᵀ], [Ŝ_q, −P]] ≺ 0, Ŝ_q = PA_q − Z_qC_o,
  L_a = P⁻¹Z_q/T.

Normalisation and objective (for unique, well-conditioned gains): I ⪯ X ⪯ tI, I ⪯ P ⪯ tI,
minimise ‖Y‖_F + μt (resp. ‖Z‖_F + μt, ‖Z_q‖_F/T + μt), μ = :data:`COND_WEIGHT`.

Numerical scaling (δ operator; none changes the set of certified gains):

1. *Balanced states* (:func:`balancing`): x = diag(s)x̃, a diagonal congruence. The
   normalisation and objective above are evaluated in these coordinates (they select one
   point of the same feasible set).
2. *Time scale* ω = ‖Ã‖₂ (1/s, :func:`time_scale`): the LMIs are written for Â = Ã/ω,
   B̂ = B̃/ω, T̂ = ωT, α̂ = α/ω (dimensionless), i.e. the congruence diag(I/√ω, I[, √ω^{±1}I]).
   Unscaled, sbw6 (ω ≈ 280 at T = 1e-4) puts entries ~ω·λ_max(P) on the (1,1) block next to
   a margin of 1e-6 on the solution's scale, and Clarabel's relative tolerances then end
   "optimal_inaccurate" (or "optimal" at a point that fails the numpy re-check). In scaled form
   K = YX⁻¹ is unchanged, L_a = ω·P⁻¹Ẑ, ε_K = ε̂_K/ω, ε_o = ωε̂_o; the observer objective is
   divided by ω (‖Ẑ‖_F + (μ/ω)t), which has the same minimiser: step 2 changes nothing but
   the numerics.
3. *Given coordinates* (``coords=W`` of :meth:`StateFeedbackProblem.solve` /
   :meth:`ObserverProblem.solve`, replaces 1.): e.g. those in which a nominal solution's
   Lyapunov matrix is I (Theorem 5.3's robust stage). The robust uncertainty factors are
   rescaled to equal norms (:func:`_split`; ΔA = DFE is unchanged, ε is mapped back).

The strictness margin is ``Σ̂ ⪯ −margin·t·I`` (t ≥ 1 the bound λ_max(X) ≤ t, see
:func:`_negdef_scaled`) on the scaled matrix, i.e. a congruence of a margin of the same
order in the unscaled LMI. CVXPY's warm start is off (:func:`lmi.core.solve`): its Clarabel data
update would keep the equilibration of the previous T.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import scipy.linalg

from lmi.core import SYM, SolverInfo, block_matrix, solve, strict_margin
from lmi.exceptions import Infeasible, ProvenInfeasible, SolverFailed
from lmi.placement import place

OPERATORS = ("delta", "shift")

#: Weight μ of λ_max(X) (resp. λ_max(P)) in the objective: without it the infimum of ‖Y‖_F over
#: X ⪰ I is approached only as one eigenvalue of X → ∞ and the solver ends "inaccurate".
COND_WEIGHT = 1e-1


def _check_operator(operator: str) -> None:
    if operator not in OPERATORS:
        raise ValueError(f"operator must be one of {OPERATORS}, got {operator!r}")


def _check_decay(decay: float, T: float) -> None:
    if decay < 0 or not np.isfinite(decay):
        raise ValueError(f"decay must be finite and >= 0, got {decay}")
    if decay * T >= 1:
        raise ValueError(f"decay·T must be < 1 (|1+Tλ|² < 1 − αT), got {decay}·{T}")


def balancing(A: np.ndarray) -> np.ndarray:
    """Diagonal state scaling s (powers of 2) that balances A (scipy ``matrix_balance``).

    Every problem is solved in the coordinates x = diag(s) x̃ and its gains and Lyapunov
    matrices are mapped back, so callers see the original coordinates only. This is a
    congruence of the LMI, so feasibility is unchanged; it fixes the scaling of stiff plants
    (sbw6 has entries up to 3e4).
    """
    _, (scale, _perm) = scipy.linalg.matrix_balance(np.asarray(A, dtype=float), permute=False,
                                                    separate=True)
    return np.asarray(scale, dtype=float)


def _coords(W: np.ndarray | None, n: int) -> tuple[np.ndarray, np.ndarray]:
    if W is None:
        return np.eye(n), np.eye(n)
    W = np.asarray(W, dtype=float)
    if W.shape != (n, n):
        raise ValueError(f"coords must be {n}×{n}, got {W.shape}")
    return W, np.linalg.inv(W)


def primal_coords(P: np.ndarray) -> np.ndarray:
    """W with WᵀPW = I (P ≻ 0 a primal Lyapunov matrix, e.g. a nominal observer's P_o).

    In the coordinates e = W ẽ that Lyapunov matrix is the identity (W = L⁻ᵀ, P = LLᵀ).
    """
    Lc = np.linalg.cholesky(0.5 * (P + P.T))
    return np.linalg.inv(Lc).T


def dual_coords(X: np.ndarray) -> np.ndarray:
    """W with W⁻¹XW⁻ᵀ = I (X = P⁻¹ ≻ 0 of the dual state-feedback LMI): W = chol(X)."""
    return np.linalg.cholesky(0.5 * (X + X.T))


def _split(D: np.ndarray, E: np.ndarray) -> float:
    """c with ‖D/c‖_F = ‖cE‖_F: rescales the factors of ΔA = DFE without changing ΔA.

    The Lemma-5.4 multiplier ε then is O(‖P‖) instead of ~‖D‖/‖E‖ (sbw6: 1e-3), which
    keeps the ε row of the robust LMI on the scale of the others.
    """
    nd, ne = float(np.linalg.norm(D)), float(np.linalg.norm(E))
    return float(np.sqrt(nd / ne)) if nd > 0 and ne > 0 else 1.0


def _negdef_scaled(M: cp.Expression, margin: float, t: cp.Variable) -> cp.Constraint:
    """M ⪯ −margin·t·I: the strictness margin on the scale t = λ_max bound of X (or P).

    The solver's residuals are relative to the size of its variables (~t), so a fixed margin
    is unreachable once cond(P) is large (sbw6 at α = 30: t ≈ 7e4, absolute residual ~1e-3 ≫
    1e-6). Since t ≥ 1 this is at least as strict as M ⪯ −margin·I.
    """
    return M << -margin * t * np.eye(M.shape[0])


def with_placement_fallback(solve_in, coords, place_coords):
    """``solve_in(coords)``; if that fails with ``coords=None`` (SolverFailed, or an
    "infeasible" whose certificate did not check out), ``solve_in(W)`` once more in the
    coordinates W = ``place_coords()`` where a pole-placement Lyapunov matrix is the identity
    (:mod:`lmi.placement`; a congruence, so the same feasible gains). Also after a checked
    certificate: its radius argument (:mod:`lmi.farkas`) is coordinate-bound, and a solution
    found in the other coordinates wins. A failure of the retry raises the first error (the
    retry's if it is a proof).
    """
    try:
        return solve_in(coords)
    except (SolverFailed, Infeasible) as first:
        if coords is not None:
            raise
        W = place_coords()
        if W is None:
            raise
        try:
            return solve_in(W)
        except ProvenInfeasible:
            raise
        except (SolverFailed, Infeasible):
            raise first from None


def time_scale(A_bal: np.ndarray) -> float:
    """ω = ‖Ã‖₂ (1/s), the time scale the δ LMIs are normalised by (floor 1e-6)."""
    return float(max(np.linalg.norm(np.asarray(A_bal, dtype=float), 2), 1e-6))


class StateFeedbackProblem:
    """Compiled δ (or shift) state-feedback LMI for sizes (n, m); see module docstring.

    ``robust_M1`` (r×n) enables the Lemma-5.4 robust term; its D = −B_δE1 is passed to
    :meth:`solve` as ``robust_D`` because it changes with T.
    """

    def __init__(self, n: int, m: int, *, decay: float = 1.0, operator: str = "delta",
                 robust_M1: np.ndarray | None = None, solver: str = "clarabel",
                 margin: float | None = None) -> None:
        _check_operator(operator)
        self.n, self.m, self.decay, self.operator = n, m, float(decay), operator
        self.solver = solver
        self.margin = strict_margin(solver, margin)
        self.robust = robust_M1 is not None
        X = cp.Variable((n, n), symmetric=True, name="X")
        Y = cp.Variable((m, n), name="Y")
        self.X, self.Y = X, Y
        self.p_A = cp.Parameter((n, n), name="A")
        self.p_B = cp.Parameter((n, m), name="B")
        self.eps = None
        if operator == "delta":
            self.p_sA = cp.Parameter((n, n), name="sqrtT_A")
            self.p_sB = cp.Parameter((n, m), name="sqrtT_B")
            self.p_alpha = cp.Parameter(nonneg=True, name="alpha_hat")
            S = self.p_A @ X - self.p_B @ Y  # p_A = Â = Ã/ω, p_B = B̂ = B̃/ω
            sS = self.p_sA @ X - self.p_sB @ Y  # √T̂ Ŝ, T̂ = ωT
            d11 = S + S.T + self.p_alpha * X
            if self.robust:
                self.M1 = np.atleast_2d(np.asarray(robust_M1, dtype=float))
                r = self.M1.shape[0]
                self.eps = cp.Variable(nonneg=True, name="eps_K")
                self.p_DDt = cp.Parameter((n, n), PSD=True, name="DDt")
                self.p_M1 = cp.Parameter((r, n), name="M1")
                self.p_sM1 = cp.Parameter((r, n), name="sqrtT_M1")
                E1 = self.p_M1 @ X
                E2 = self.p_sM1 @ X
                M = block_matrix([
                    [d11 + self.eps * self.p_DDt, sS, E1.T],
                    [SYM, -X, E2.T],
                    [SYM, SYM, -self.eps * np.eye(r)],
                ], name="state-feedback LMI (robust)")
            else:
                M = block_matrix([[d11, sS], [SYM, -X]], name="state-feedback LMI")
        else:
            if robust_M1 is not None:
                raise ValueError("robust state-feedback LMI is implemented for operator='delta'")
            self.p_c = cp.Parameter(nonneg=True, name="one_minus_alphaT")
            Sq = self.p_A @ X - self.p_B @ Y  # here p_A = A_q, p_B = B_q
            M = block_matrix([[-self.p_c * X, Sq], [SYM, -X]], name="shift state-feedback LMI")
        t = cp.Variable(nonneg=True, name="t_X")
        cons = [_negdef_scaled(M, self.margin, t), X >> np.eye(n), X << t * np.eye(n)]
        self.M = M
        self.problem = cp.Problem(cp.Minimize(cp.norm(Y, "fro") + COND_WEIGHT * t), cons)

    def solve(self, A: np.ndarray, B: np.ndarray, T: float,
              robust_D: np.ndarray | None = None, coords: np.ndarray | None = None
              ) -> tuple[np.ndarray, dict, SolverInfo]:
        """Solve for the δ-model (A, B) at T; returns K, {"X", ["eps_K"]}, SolverInfo.

        ``coords`` (n×n, invertible) solves in the coordinates x = W x̃ instead of balanced ones; see
        :func:`dual_coords`. The returned K, X are in the original coordinates. Without
        ``coords``, a solve that ends inaccurate or with an unconfirmed "infeasible" is
        repeated once in pole-placement coordinates (:func:`with_placement_fallback`).
        """
        def place_coords() -> np.ndarray | None:
            if self.operator != "delta":
                return None
            pl = place(A, B, T, self.decay, "dual")
            return None if pl is None or pl.lyapunov is None else dual_coords(pl.lyapunov)

        return with_placement_fallback(
            lambda W: self._solve(A, B, T, robust_D=robust_D, coords=W), coords, place_coords)

    def _solve(self, A: np.ndarray, B: np.ndarray, T: float,
               robust_D: np.ndarray | None = None, coords: np.ndarray | None = None
               ) -> tuple[np.ndarray, dict, SolverInfo]:
        _check_decay(self.decay, T)
        W, Wi = _coords(coords, self.n)
        A = Wi @ np.asarray(A, dtype=float) @ W
        B = Wi @ np.asarray(B, dtype=float)
        # x = S x̃, S = diag(s): Ã = S⁻¹AS, B̃ = S⁻¹B (not on top of given coordinates)
        s = balancing(A) if coords is None else np.ones(self.n)
        self._last = (W, s)
        A = A * (1.0 / s)[:, None] * s[None, :]
        B = B / s[:, None]
        w, c = 1.0, 1.0
        if self.operator == "delta":
            w = time_scale(A)  # Â = Ã/ω, B̂ = B̃/ω, T̂ = ωT, α̂ = α/ω; K unchanged
            A, B = A / w, B / w
            sT = np.sqrt(T * w)
            self.p_A.value, self.p_B.value = A, B
            self.p_sA.value, self.p_sB.value = sT * A, sT * B
            self.p_alpha.value = self.decay / w
            if self.robust:
                if robust_D is None:
                    raise ValueError("robust problem: pass robust_D = −B_δ E1")
                D = (Wi @ np.asarray(robust_D, dtype=float)) / s[:, None] / w  # D̂ = D̃/ω
                M1 = (self.M1 @ W) * s[None, :]
                c = _split(D, M1)  # DFM1 = (D/c)F(cM1): balanced factors, ε̂ ~ O(1)
                D, M1 = D / c, c * M1
                DDt = D @ D.T
                self.p_DDt.value = 0.5 * (DDt + DDt.T)
                self.p_M1.value = M1
                self.p_sM1.value = sT * M1
        else:
            self.p_A.value = np.eye(self.n) + T * A
            self.p_B.value = T * B
            self.p_c.value = 1.0 - self.decay * T
        what = f"{'robust ' if self.robust else ''}state-feedback LMI ({self.operator})"
        info = solve(self.problem, self.solver, what, self.margin)
        Xt = np.asarray(self.X.value)
        Kt = np.linalg.solve(Xt.T, np.asarray(self.Y.value).T).T  # K̃ = Y X̃⁻¹
        K = (Kt / s[None, :]) @ Wi  # K = K̃ S⁻¹ W⁻¹
        X = self.current_lyapunov()
        extra = {"X": X}
        if self.eps is not None:
            extra["eps_K"] = float(self.eps.value) / (w * c * c)  # ε_K = ε̂_K/(ωc²)
        return K, extra, info


    def current_lyapunov(self) -> np.ndarray | None:
        """X (original coordinates) at the solver's last point, also after a failed solve.

        Used to iterate the solving coordinates (:func:`dual_coords`) after an
        "optimal_inaccurate" end; never a certificate by itself.
        """
        if self.X.value is None or not hasattr(self, "_last"):
            return None
        W, s = self._last
        X = W @ (s[:, None] * np.asarray(self.X.value) * s[None, :]) @ W.T  # X = W S X̃ S Wᵀ
        return 0.5 * (X + X.T)


class ObserverProblem:
    """Compiled δ (or shift) augmented-observer LMI for A_o (k×k), C_o (p×k).

    ``robust=(D_o, E_o)`` (k×r, r×k, constant) enables the Lemma-5.4 robust term. Its
    multiplier is capped to keep the optimum attained: ``eps_cap="absolute"`` ε_o ≤ t (the
    original form), ``"scaled"`` ε̂_o ≤ t on the multiplier of the norm-balanced factors
    (:func:`_split`), which is O(t) whatever ‖D_o‖/‖E_o‖ is (the absolute cap cuts off every
    solution once ‖D_o‖ ≫ ‖E_o‖, e.g. an uncertainty relative to large gains).
    """

    def __init__(self, k: int, p: int, C_o: np.ndarray, *, decay: float = 1.0,
                 operator: str = "delta", robust: tuple[np.ndarray, np.ndarray] | None = None,
                 solver: str = "clarabel", margin: float | None = None,
                 eps_cap: str = "absolute") -> None:
        _check_operator(operator)
        if eps_cap not in ("absolute", "scaled"):
            raise ValueError(f"eps_cap must be 'absolute' or 'scaled', got {eps_cap!r}")
        self.k, self.p, self.decay, self.operator = k, p, float(decay), operator
        self.solver = solver
        self.margin = strict_margin(solver, margin)
        self.Co = np.atleast_2d(np.asarray(C_o, dtype=float))
        self.p_C = cp.Parameter((p, k), name="C_o")
        Co = self.p_C
        P = cp.Variable((k, k), symmetric=True, name="P_o")
        Z = cp.Variable((k, p), name="Z")
        t = cp.Variable(nonneg=True, name="t_P")
        self.P, self.Z = P, Z
        self.p_A = cp.Parameter((k, k), name="A_o")
        self.eps = None
        extra_cons: list[cp.Constraint] = []
        if operator == "delta":
            self.p_sA = cp.Parameter((k, k), name="sqrtT_A_o")
            self.p_sC = cp.Parameter((p, k), name="sqrtT_C_o")
            self.p_alpha = cp.Parameter(nonneg=True, name="alpha_hat")
            self.p_tw = cp.Parameter(nonneg=True, name="mu_over_omega")
            S = P @ self.p_A - Z @ Co  # p_A = Â_o = Ã_o/ω, Z = Ẑ = P L̃_a/ω
            sS = P @ self.p_sA - Z @ self.p_sC  # √T̂ Ŝ, T̂ = ωT
            d11 = S + S.T + self.p_alpha * P
            if robust is not None:
                self.Do = np.atleast_2d(np.asarray(robust[0], dtype=float))
                self.Eo = np.atleast_2d(np.asarray(robust[1], dtype=float))
                r = self.Do.shape[1]
                self.eps = cp.Variable(nonneg=True, name="eps_o")  # ε̂_o = ε_o/ω
                self.p_w = cp.Parameter(nonneg=True, name="omega")
                self.p_DoT = cp.Parameter((r, k), name="DoT")  # D̂_oᵀ = D̃_oᵀ/ω
                self.p_sDoT = cp.Parameter((r, k), name="sqrtT_DoT")
                self.p_EtE = cp.Parameter((k, k), PSD=True, name="EoT_Eo")
                V1 = -(self.p_DoT @ P)
                V2 = -(self.p_sDoT @ P)
                M = block_matrix([
                    [d11 + self.eps * self.p_EtE, sS.T, V1.T],
                    [SYM, -P, V2.T],
                    [SYM, SYM, -self.eps * np.eye(r)],
                ], name="observer LMI (robust)")
                # ε_o ≤ t keeps the multiplier on the scale of P (attained optimum)
                extra_cons.append((self.p_w * self.eps if eps_cap == "absolute" else self.eps)
                                  <= t)
            else:
                M = block_matrix([[d11, sS.T], [SYM, -P]], name="observer LMI")
            # (‖Z‖_F + μt)/ω with Z = ωẐ: same minimiser
            obj = cp.norm(Z, "fro") + self.p_tw * t
        else:
            if robust is not None:
                raise ValueError("robust observer LMI is implemented for operator='delta'")
            self.p_c = cp.Parameter(nonneg=True, name="one_minus_alphaT")
            self.p_invT = cp.Parameter(nonneg=True, name="invT")
            Sq = P @ self.p_A - Z @ Co  # p_A = A_q,o ; Z = Z_q = P L_q
            M = block_matrix([[-self.p_c * P, Sq.T], [SYM, -P]], name="shift observer LMI")
            obj = self.p_invT * cp.norm(Z, "fro") + COND_WEIGHT * t
        self.M = M
        cons = [_negdef_scaled(M, self.margin, t), P >> np.eye(k), P << t * np.eye(k),
                *extra_cons]
        self.problem = cp.Problem(cp.Minimize(obj), cons)

    def solve(self, A_o: np.ndarray, T: float, coords: np.ndarray | None = None
              ) -> tuple[np.ndarray, dict, SolverInfo]:
        """Solve for A_o at T; returns the δ-domain gain L_a, {"P_o", ["eps_o"]}, SolverInfo.

        ``coords`` (k×k, invertible) solves in the coordinates e = W ẽ instead of balanced ones; see
        :func:`primal_coords`. The returned L_a, P_o are in the original coordinates. Without
        ``coords``, a failed solve is repeated once in pole-placement coordinates
        (:func:`with_placement_fallback`).
        """
        def place_coords() -> np.ndarray | None:
            if self.operator != "delta":
                return None
            pl = place(np.asarray(A_o, dtype=float).T, self.Co.T, T, self.decay, "primal")
            return None if pl is None or pl.lyapunov is None else primal_coords(pl.lyapunov)

        return with_placement_fallback(lambda W: self._solve(A_o, T, coords=W), coords,
                                       place_coords)

    def _solve(self, A_o: np.ndarray, T: float, coords: np.ndarray | None = None
               ) -> tuple[np.ndarray, dict, SolverInfo]:
        _check_decay(self.decay, T)
        W, Wi = _coords(coords, self.k)
        A_o = Wi @ np.asarray(A_o, dtype=float) @ W
        # e = S ẽ: Ã_o = S⁻¹A_oS, C̃_o = C_oS, L_a = S L̃_a, P = S⁻¹P̃S⁻¹ (not on top of coords)
        s = balancing(A_o) if coords is None else np.ones(self.k)
        self._last = (W, Wi, s)
        A_o = A_o * (1.0 / s)[:, None] * s[None, :]
        Co = (self.Co @ W) * s[None, :]
        self.p_C.value = Co
        w, c = 1.0, 1.0
        if self.operator == "delta":
            w = time_scale(A_o)  # Â_o = Ã_o/ω, T̂ = ωT, α̂ = α/ω, L̃_a = ω P̃⁻¹Ẑ
            A_o = A_o / w
            sT = np.sqrt(T * w)
            self.p_A.value = A_o
            self.p_sA.value = sT * A_o
            self.p_sC.value = sT * Co
            self.p_alpha.value = self.decay / w
            self.p_tw.value = COND_WEIGHT / w
            if self.eps is not None:
                Do = (Wi @ self.Do) / s[:, None] / w
                Eo = (self.Eo @ W) * s[None, :]
                c = _split(Do, Eo)  # D_oFE_o = (D_o/c)F(cE_o): balanced factors
                Do, Eo = Do / c, c * Eo
                self.p_w.value = w * c * c  # ε_o = ωc²ε̂_o
                self.p_DoT.value = Do.T
                self.p_sDoT.value = sT * Do.T
                EtE = Eo.T @ Eo
                self.p_EtE.value = 0.5 * (EtE + EtE.T)
        else:
            self.p_A.value = np.eye(self.k) + T * A_o
            self.p_c.value = 1.0 - self.decay * T
            self.p_invT.value = 1.0 / T
        what = f"{'robust ' if self.eps is not None else ''}observer LMI ({self.operator})"
        info = solve(self.problem, self.solver, what, self.margin)
        Pt = np.asarray(self.P.value)
        Pt = 0.5 * (Pt + Pt.T)
        La = W @ ((w * s)[:, None] * np.linalg.solve(Pt, np.asarray(self.Z.value)))
        if self.operator == "shift":
            La = La / T
        extra = {"P_o": self.current_lyapunov()}
        if self.eps is not None:
            extra["eps_o"] = float(self.eps.value) * w * c * c  # ε_o = ωc²ε̂_o
        return La, extra, info

    def current_lyapunov(self) -> np.ndarray | None:
        """P_o (original coordinates) at the solver's last point, also after a failed solve.

        Used to iterate the solving coordinates (:func:`primal_coords`) after an
        "optimal_inaccurate" end; never a certificate by itself.
        """
        if self.P.value is None or not hasattr(self, "_last"):
            return None
        W, Wi, s = self._last
        Pt = 0.5 * (np.asarray(self.P.value) + np.asarray(self.P.value).T)
        P = Wi.T @ (Pt / s[:, None] / s[None, :]) @ Wi
        return 0.5 * (P + P.T)
