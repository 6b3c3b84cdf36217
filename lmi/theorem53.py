"""Theorem 5.3 (thesis §5.5): non-fragile observer (5-87) + FTC law (5-89), inequality (5-96).

Observer and law, with norm-bounded gain excursions (Theorem-5.3 labelling, lmi.uncertainty)::

    δx̂_f = A_δx̂_f + B_δu_f + B_δf̂ + (L + ΔL)(y_f − ŷ_f),   δf̂ = (H + ΔH)(y_f − ŷ_f)
    u_f = (K + ΔK)(x − x̂_f) + u_n − f̂,     ΔK = E1F1M1, ΔL = E2F2M2, ΔH = E3F3M3, ‖F_i‖ ≤ 1

Error dynamics: the Theorem 5.2 matrix with (K + ΔK, L + ΔL, H + ΔH) in place of (K, L, G).
Gains returned: ``K`` (m×n), ``L`` (n×p), ``H`` (m×p).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from lmi.certificate import augmented_observer, check_theorem53
from lmi.core import SYM, Design, block_matrix, posdef, solve_strict
from lmi.exceptions import Infeasible, InfeasibleByConstruction, ProvenInfeasible, SolverFailed
from lmi.synthesis import ObserverProblem, StateFeedbackProblem, dual_coords, primal_coords
from lmi.theorem52 import _arrays, printed_setup
from lmi.uncertainty import Uncertainty

#: Seed of the default generator used for the sampled robustness check.
DEFAULT_SEED = 0


def structural_check(T: float, G_delta: np.ndarray | None = None) -> None:
    """Raise :class:`InfeasibleByConstruction`: (5-96) has a zero diagonal block.

    Slot 3 of Σ(1,1) (the e_f diagonal) is exactly 0, because P = diag(P₁, P₂, P₃) is
    block-diagonal and Ā_δ(3,3) = 0; a matrix with a zero diagonal block is never ≺ 0. Also
    slot 16 (the disturbance diagonal of Σ(5,5)) is +T·G_δᵀP₂G_δ ⪰ 0.
    """
    extra = ""
    if G_delta is not None and np.any(np.asarray(G_delta) != 0):
        extra = "; slot 16 of Σ(5,5) = T·G_δᵀP₂G_δ ⪰ 0 is a second obstruction"
    raise InfeasibleByConstruction(
        "Σ(1,1) slot 3 (e_f diagonal) = 0", "(5-96)",
        "the diagonal block is identically 0 (block-diagonal P with Ā_δ(3,3) = 0), so Σ ≺ 0 is "
        f"impossible for every T > 0, K, L, H and ε{extra}")


def printed(Ad, Bd, Cd, Ed, T, *, K=None, uncertainty: Uncertainty | None = None,
            eps: tuple[float, float, float] = (0.1, 0.1, 0.1), check_structure: bool = True,
            solver: str = "clarabel", margin: float | None = None) -> Design:
    """Theorem 5.3 as printed, (5-96).

    With ``check_structure`` (default) raises :class:`InfeasibleByConstruction`
    (:func:`structural_check`). With ``check_structure=False`` it asks the solver for the
    principal sub-matrix of Σ on slots 2–6 of Σ(1,1) (e_s, e_f and the three −TX, −TP₂, −TP₃
    Schur slots, derived entries of (5-97), K and ε₁…ε₃ fixed so it is an LMI in
    X, P₂, P₃, L̄, H̃): Σ ≺ 0 implies every principal sub-matrix ≺ 0, so infeasibility of this
    LMI proves infeasibility of (5-96). The solver minimises λ_max of that sub-matrix over
    bounded variables (:func:`lmi.core.solve_strict`); expected outcome
    :class:`~lmi.exceptions.Infeasible` with min λ_max ≥ 0 (the e_f slot is 0); it never
    returns a certified design.
    """
    A, B, C, mg, K = printed_setup(Ad, Bd, Cd, Ed, T, K, solver, margin,
                                   structural_check if check_structure else None)
    (n, m), p = B.shape, C.shape[0]
    q = m
    u = uncertainty or Uncertainty.default(n, m, p)
    Pi = float(sum(eps))
    X = cp.Variable((n, n), symmetric=True, name="X")
    P2 = cp.Variable((n, n), symmetric=True, name="P2")
    P3 = cp.Variable((q, q), symmetric=True, name="P3")
    Lb = cp.Variable((p, n), name="L_bar")
    Ht = cp.Variable((p, q), name="H_tilde")
    unc = Pi * (u.M1.T @ u.M1 + C.T @ u.M2.T @ u.M2 @ C + C.T @ u.M3.T @ u.M3 @ C)
    O22 = A.T @ P2 + P2 @ A - C.T @ Lb - Lb.T @ C + unc
    # Written after the congruence diag(I, I, T^-½I, T^-½I, T^-½I) (the −TX, −TP₂, −TP₃ slots
    # become −X, −P₂, −P₃ and their borders √T·(…)): the same inequality, better scaled.
    sT = np.sqrt(T)
    M = block_matrix([
        [O22, -C.T @ Ht + P2 @ B, -sT * (K.T @ B.T), sT * (A.T @ P2) - sT * (C.T @ Lb),
         -sT * (C.T @ Ht)],
        [SYM, np.zeros((q, q)), -sT * B.T, sT * (B.T @ P2), np.zeros((q, q))],
        [SYM, SYM, -X, 0, 0],
        [SYM, SYM, SYM, -P2, 0],
        [SYM, SYM, SYM, SYM, -P3],
    ], name="(5-96) slots 2-6")
    info = solve_strict(M, [posdef(V, mg) for V in (X, P2, P3)], (X, P2, P3, Lb, Ht), solver,
                        "Theorem 5.3 printed (5-96), slots 2-6", mg)
    L = np.linalg.solve(P2.value, Lb.value.T)
    H = np.linalg.solve(P3.value, Ht.value.T)
    cert = check_theorem53(A, B, C, T, K, L, H)
    return Design("5.3", "printed", "delta", float(T), {"K": K, "L": L, "H": H}, cert, (info,),
                  {}, {"eps": list(eps), "margin": mg})


def _observer_uncertainty(u: Uncertainty, n: int, m: int, Co: np.ndarray):
    Do = np.block([[u.E2, np.zeros((n, u.E3.shape[1]))],
                   [np.zeros((m, u.E2.shape[1])), u.E3]])
    Eo = np.vstack([u.M2, u.M3]) @ Co
    return Do, Eo


#: Robust solves per LMI at most (see :func:`_iterate`).
MAX_COORD_ITER = 3


def _iterate(solve_in, problem, coords_of, lyap0):
    """Solve in the coordinates of ``lyap0``; after "optimal_inaccurate", re-solve (fresh, from
    scratch) in the coordinates of the inaccurate point's Lyapunov matrix, which is closer to
    the solution's. Returns (result, number of solves). Only an "optimal" solve is returned;
    any other failure, or inaccuracy after :data:`MAX_COORD_ITER` solves, raises.
    """
    lyap = lyap0
    for it in range(1, MAX_COORD_ITER + 1):
        try:
            return solve_in(coords_of(lyap)), it
        except SolverFailed as exc:
            nxt = problem.current_lyapunov()
            if exc.status != "optimal_inaccurate" or it == MAX_COORD_ITER or nxt is None:
                raise
            if np.linalg.eigvalsh(nxt).min() <= 0:
                raise
            lyap = nxt
    raise AssertionError("unreachable")  # pragma: no cover


class Repaired53:
    """Compiled repaired Theorem 5.3 design for given sizes and uncertainty (reused across T).

    Two stages per LMI (see :func:`repaired`): the nominal Theorem 5.2 LMI, then the robust LMI
    in the coordinates where the nominal Lyapunov matrix is the identity.
    """

    def __init__(self, Cd, m: int, *, uncertainty: Uncertainty | None = None,
                 decay: float = 1.0, solver: str = "clarabel", margin: float | None = None
                 ) -> None:
        Cd = np.atleast_2d(np.asarray(Cd, dtype=float))
        self.n, self.m, self.p = Cd.shape[1], m, Cd.shape[0]
        self.u = uncertainty or Uncertainty.default(self.n, m, self.p)
        self.u.validate(self.n, m, self.p)
        self.decay = decay
        self.sf0 = StateFeedbackProblem(self.n, m, decay=decay, solver=solver, margin=margin)
        self.sf = StateFeedbackProblem(self.n, m, decay=decay, robust_M1=self.u.M1,
                                       solver=solver, margin=margin)
        Co = np.hstack([Cd, np.zeros((self.p, m))])
        self.obs0 = ObserverProblem(self.n + m, self.p, Co, decay=decay, solver=solver,
                                    margin=margin)
        self.obs = ObserverProblem(self.n + m, self.p, Co, decay=decay,
                                   robust=_observer_uncertainty(self.u, self.n, m, Co),
                                   solver=solver, margin=margin)
        self._obs_scaled_args = (self.n + m, self.p, Co, decay,
                                 _observer_uncertainty(self.u, self.n, m, Co), solver, margin)
        self.obs_scaled: ObserverProblem | None = None

    def _robust_observer(self, Ao: np.ndarray, T: float, P0: np.ndarray):
        """The robust observer stage; if it fails, once more with the multiplier cap on the
        balanced factors (``eps_cap="scaled"``, compiled on first use)."""
        try:
            return _iterate(lambda W: self.obs.solve(Ao, T, coords=W), self.obs, primal_coords,
                            P0)
        except (SolverFailed, Infeasible) as first:
            if isinstance(first, ProvenInfeasible):
                raise
            if self.obs_scaled is None:
                k, p, Co, decay, rob, solver, margin = self._obs_scaled_args
                self.obs_scaled = ObserverProblem(k, p, Co, decay=decay, robust=rob,
                                                  solver=solver, margin=margin,
                                                  eps_cap="scaled")
            ob = self.obs_scaled
            ob.decay = self.obs.decay
            try:
                return _iterate(lambda W: ob.solve(Ao, T, coords=W), ob, primal_coords, P0)
            except (SolverFailed, Infeasible):
                raise first from None

    def design(self, Ad, Bd, Cd, T: float, *, rng: np.random.Generator | None = None,
               n_samples: int = 200) -> Design:
        Ad, Bd, Cd = _arrays(Ad, Bd, Cd)
        _, lyK0, infoK0 = self.sf0.solve(Ad, Bd, T)
        (K, lyK, infoK), itK = _iterate(
            lambda W: self.sf.solve(Ad, Bd, T, robust_D=-Bd @ self.u.E1, coords=W),
            self.sf, dual_coords, lyK0["X"])
        Ao, _ = augmented_observer(Ad, Bd, Cd)
        _, lyO0, infoO0 = self.obs0.solve(Ao, T)
        (La, lyO, infoO), itO = self._robust_observer(Ao, T, lyO0["P_o"])
        L, H = La[: self.n], La[self.n:]
        lyap = {**lyK, **lyO}
        rng = rng if rng is not None else np.random.default_rng(DEFAULT_SEED)
        cert = check_theorem53(Ad, Bd, Cd, T, K, L, H, uncertainty=self.u, lyapunov=lyap,
                               decay=self.decay, rng=rng, n_samples=n_samples)
        return Design("5.3", "repaired", "delta", float(T), {"K": K, "L": L, "H": H}, cert,
                      (infoK0, infoK, infoO0, infoO), lyap,
                      {"decay": self.decay, "margin": self.sf.margin,
                       "uncertainty": self.u.to_dict(), "n_samples": n_samples,
                       "coordinate_iterations": {"controller": itK, "observer": itO}})


def repaired(Ad, Bd, Cd, Ed, T, *, uncertainty: Uncertainty | None = None, decay: float = 1.0,
             solver: str = "clarabel", margin: float | None = None,
             rng: np.random.Generator | None = None, n_samples: int = 200) -> Design:
    """Repaired Theorem 5.3 ("T5.3-R"): robust, true LMIs.

    Departures from the thesis: (i) K is designed first (removes the bilinear K·X of F5), from
    the δ state-feedback LMI made robust to ΔK = E1F1M1 by Lemma 5.4 with ε_K a decision
    variable: ΔA = −B_δE1·F1·M1 enters as (1,1) += ε_K B_δE1E1ᵀB_δᵀ and a border
    [M1X, √T M1X | −ε_K I]; (ii) (L, H) come from the augmented-observer LMI with a full P_o on
    [e_s; e_f] (fixes F1: the printed block-diagonal P has a zero e_f diagonal), robust to
    [ΔL; ΔH] = diag(E2, E3)·diag(F2, F3)·[M2; M3]C_o by Lemma 5.4 (ε_o a decision variable);
    (iii) no disturbance block (fixes F2: the printed slot 16 is ⪰ 0): the result certifies
    robust δ-stability, |1 + Tλ|² ≤ 1 − αT for every admissible F (also time-varying: a common
    quadratic Lyapunov function per block), not an H∞ bound on w. A_err stays block
    upper-triangular under every F, so the two certificates cover it.
    Numerics (no change of the inequalities): each robust LMI is solved in the coordinates
    where the Lyapunov matrix of the nominal (Theorem 5.2) LMI at the same T and α is the
    identity (:func:`lmi.synthesis.primal_coords` / :func:`~lmi.synthesis.dual_coords`), with
    the uncertainty factors rescaled to equal norms. Solved in balanced coordinates instead, the
    sbw6 robust observer LMI ends "optimal_inaccurate" (cond(P_o) ≈ 1e4–1e5 there); in the
    nominal-Lyapunov coordinates cond(P̃_o) ≲ 60. The normalisation I ⪯ P̃ ⪯ tI and the
    objective ‖Z̃‖_F + μt refer to those coordinates, so the gains are not the minimisers of
    the balanced-coordinate objective (both are certified; only the tie-break differs).
    Four solves per design (nominal and robust, controller and observer), all must be
    "optimal". The certificate also samples ``n_samples`` draws of F_i with ``rng`` (default
    ``np.random.default_rng(DEFAULT_SEED)``). ``uncertainty`` defaults to
    :meth:`Uncertainty.default` (‖ΔK‖, ‖ΔL‖, ‖ΔH‖ ≤ 0.01). δ operator only.
    """
    Ad, Bd, Cd = _arrays(Ad, Bd, Cd, Ed)
    return Repaired53(Cd, Bd.shape[1], uncertainty=uncertainty, decay=decay, solver=solver,
                      margin=margin).design(Ad, Bd, Cd, T, rng=rng, n_samples=n_samples)
