"""Minimax δ-MPC of thesis §5.5 (5-105…5-130) with a box-bounded disturbance.

Model: the δ-model of ``delta_mpc`` plus a disturbance w through G_δ, δx = … + G_δ w, with
|w(t_{k+j})| ≤ w_max sampled like the input (ZOH).  Over the horizon the output samples are

    𝒴 = G_u U + C_y p + H_w w,       w = [w(t_k) … w(t_{k+Ny−1})]   (Ny·q entries)

(q = columns of G_δ, every entry boxed by w_max; m inputs and p outputs as in ``delta_mpc``,
all vectors stacked sample-major, J uses Euclidean norms)

(the thesis counts Ny+1 disturbance samples; w(t_{k+Ny}) cannot affect y(t_k…t_{k+Ny}), so
the exact maximisation needs 2^Ny vertices, 64 for Ny = 6, instead of the thesis's 128) and

    J(U, w) = ‖G_u U + C_c p + H_w w‖² + λ ‖D U + e_u‖²        (5-112 with Γ_y = Γᵀ Γ).

- ``printed``: the thesis's QCQP (5-129)/(5-130) minimises over u **and** w jointly, i.e. the
  best case min_{U,w} J.  Kept, labelled as such (with the cost that follows from (5-126);
  the printed A_g drops H_w and D, see docs/errata.md).
- ``worst_case``: the true min_U max_{w∈box} J.  J is convex in w, so the max is at a vertex.
  ``method="vertex"``: epigraph over all 2^Ny vertices (Clarabel via CVXPY).
  ``method="cutting_plane"``: exact constraint generation -- solve the epigraph over a small
  vertex set, find the truly worst vertex for the current U by exact enumeration (cheap
  vectorised arithmetic, no optimisation), add it, repeat until the worst vertex is already in
  the set.  Finite and exact; the QCQP stays small (typically 2–6 vertices) so it scales to
  Ny ≈ 20 where the full epigraph has 10⁶ cones.
- ``tightened``: a code-generatable QP: the nominal QP (w = 0) with the optional output limits
  |y| ≤ y_max tightened by the worst-case disturbance response w_max‖(H_w)_j‖₁ (robust
  feasibility exact, since y is affine in w).  With input-only constraints (the thesis) the
  tightening is empty and the QP is the nominal one; its conservatism is measured by
  ``conservatism``: worst-case cost of its move vs the min-max optimum.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from itertools import product

import cvxpy as cp
import numpy as np

from .condensed import CondensedQP, delta_mpc
from .exceptions import QPInfeasible, QPParameterError, QPSolverFailed
from .settings import MPCSettings

__all__ = [
    "MinimaxProblem",
    "MinimaxSolution",
    "minimax_problem",
    "printed",
    "worst_case",
    "worst_cost",
    "nominal",
    "tightened",
    "conservatism",
]


@dataclass(frozen=True)
class MinimaxProblem:
    """Nominal δ-MPC QP (sample basis) plus the disturbance response H_w ((Ny+1)p × Ny q)."""

    qp: CondensedQP
    Hw: np.ndarray
    w_max: float


@dataclass(frozen=True)
class MinimaxSolution:
    """u = u(t_k) (float for m = 1, (m,) array otherwise); U ((Nu+1)m, 1) input samples
    stacked sample-major; cost = objective at the optimum; w the maximising (worst_case) or
    minimising (printed) disturbance; n_vertices used."""

    u: float | np.ndarray
    U: np.ndarray
    cost: float
    w: np.ndarray
    status: str
    method: str
    n_vertices: int


def minimax_problem(Ad, Bd, Cd, Gd, T: float, settings: MPCSettings | None = None, *,
                    w_max: float, Ed=None, Bt=None) -> MinimaxProblem:
    """Build the §5.5 problem: δ-model (Ad, Bd, Cd, Ed), disturbance input Gd (n,q), T [s];
    ``settings`` default: the thesis's §5.5 horizons Ny = 6, Nu = 2 with the §5.3 limits
    (per-input vectors allowed, :class:`MPCSettings`)."""
    if not w_max >= 0:
        raise QPParameterError("w_max must be >= 0")
    settings = settings or MPCSettings(Ny=6, Nu=2)
    Ny = settings.Ny
    qp = delta_mpc(Ad, Bd, Cd, Ed, T, settings, Bt=Bt, basis="samples")
    Ad = np.atleast_2d(np.asarray(Ad, float))
    n = Ad.shape[0]
    Gd = np.asarray(Gd, float)
    Gd = Gd.reshape(n, -1) if Gd.ndim < 2 or Gd.shape[0] == n else Gd.T
    Cd = np.atleast_2d(np.asarray(Cd, float))
    po, nq = Cd.shape[0], Gd.shape[1]
    h = np.zeros((Ny, po, nq))  # h_k = C A_q^k (T G_δ), δ-form recursion
    v = T * Gd
    for k in range(Ny):
        h[k] = Cd @ v
        v = v + T * (Ad @ v)
    Hw = np.zeros((Ny + 1, po, Ny, nq))
    for j in range(1, Ny + 1):
        for i in range(j):
            Hw[j, :, i, :] = h[j - 1 - i]
    return MinimaxProblem(qp=qp, Hw=Hw.reshape((Ny + 1) * po, Ny * nq), w_max=float(w_max))


def _parts(mp: MinimaxProblem, p):
    qp = mp.qp
    pc = qp.check_p(p)
    pr = qp.pred
    c = (pr.Cc @ pc)[:, 0]
    e = (pr.Ee @ pc)[:, 0]
    return qp, pc, pr, c, e


def _u_cons(qp: CondensedQP, pc, U, mp: MinimaxProblem | None, robust: bool):
    nu_rows = 4 * (qp.Nu + 1) * qp.m
    cons = [qp.A_in[:nu_rows] @ U <= qp.b(pc)[:nu_rows, 0]]
    if qp.y_max is not None:
        po = qp.n_out
        yfree = qp.pred.Gu[po:] @ U + (qp.pred.Cy[po:] @ pc)[:, 0]
        margin = mp.w_max * np.abs(mp.Hw[po:]).sum(axis=1) if (robust and mp) else 0.0
        ym = np.tile(qp.settings.vector("y_max", po), qp.Ny)
        cons += [yfree <= ym - margin, -yfree <= ym - margin]
    return cons


def _move(qp: CondensedQP, U: np.ndarray) -> float | np.ndarray:
    """u(t_k) from the stacked samples: float for m = 1, (m,) array otherwise."""
    u = U[: qp.m, 0].copy()
    return float(u[0]) if u.size == 1 else u


def _solve(prob: cp.Problem, what: str) -> None:
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise QPSolverFailed(f"{what}: {exc}") from exc
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        raise QPInfeasible(f"{what}: infeasible")
    if prob.status not in ("optimal", "optimal_inaccurate"):
        raise QPSolverFailed(f"{what}: status {prob.status}")


def _J(pr, lam, U, c, e, w, Hw):
    return float(np.sum((pr.Gu @ U + c + Hw @ w) ** 2) + lam * np.sum((pr.D @ U + e) ** 2))


def worst_cost(mp: MinimaxProblem, U, p, chunk_bits: int = 14) -> tuple[float, np.ndarray]:
    """Exact max_{w∈box} J(U, w) by enumerating the 2^Ny vertices (vectorised, chunked)."""
    qp, pc, pr, c, e = _parts(mp, p)
    U = np.asarray(U, float).reshape(-1)
    a = pr.Gu @ U + c
    base = qp.lam * float(np.sum((pr.D @ U + e) ** 2))
    M = mp.Hw * mp.w_max
    nw = M.shape[1]
    if nw > 26:
        raise QPParameterError("exact vertex enumeration limited to Ny <= 26")
    kb = min(chunk_bits, nw)
    low = np.array(list(product([-1.0, 1.0], repeat=kb)))  # (2^kb, kb)
    best, best_w = -np.inf, None
    low_part = low @ M[:, nw - kb:].T  # (2^kb, Ny+1)
    for hi in product([-1.0, 1.0], repeat=nw - kb):
        off = a + (M[:, : nw - kb] @ np.array(hi) if nw - kb else 0.0)
        vals = np.sum((off[None, :] + low_part) ** 2, axis=1)
        i = int(np.argmax(vals))
        if vals[i] > best:
            best = float(vals[i])
            best_w = np.concatenate([np.array(hi), low[i]]) * mp.w_max
    return best + base, best_w.reshape(-1, 1)


def nominal(mp: MinimaxProblem, p) -> MinimaxSolution:
    """min_U J(U, 0) (the nominal MPC, w = 0)."""
    qp, pc, pr, c, e = _parts(mp, p)
    U = cp.Variable((qp.Nu + 1) * qp.m)
    obj = cp.sum_squares(pr.Gu @ U + c) + qp.lam * cp.sum_squares(pr.D @ U + e)
    prob = cp.Problem(cp.Minimize(obj), _u_cons(qp, pc, U, mp, robust=False))
    _solve(prob, "nominal")
    Uv = U.value.reshape(-1, 1)
    return MinimaxSolution(u=_move(qp, Uv), U=Uv, cost=float(prob.value),
                           w=np.zeros((mp.Hw.shape[1], 1)), status=prob.status,
                           method="nominal", n_vertices=0)


def printed(mp: MinimaxProblem, p) -> MinimaxSolution:
    """The thesis's (5-129)/(5-130): min over U and w jointly -- the BEST case, not minimax."""
    qp, pc, pr, c, e = _parts(mp, p)
    U = cp.Variable((qp.Nu + 1) * qp.m)
    w = cp.Variable(mp.Hw.shape[1])
    th = cp.Variable()
    J = cp.sum_squares(pr.Gu @ U + c + mp.Hw @ w) + qp.lam * cp.sum_squares(pr.D @ U + e)
    cons = _u_cons(qp, pc, U, mp, robust=False) + [cp.abs(w) <= mp.w_max, J <= th]
    prob = cp.Problem(cp.Minimize(th), cons)  # epigraph form (5-129), η = [0 … 0 1] (5-130)
    _solve(prob, "printed")
    Uv = U.value.reshape(-1, 1)
    return MinimaxSolution(u=_move(qp, Uv), U=Uv, cost=float(prob.value),
                           w=w.value.reshape(-1, 1), status=prob.status,
                           method="printed (best case)", n_vertices=0)


def _epigraph(mp, p, vertices, robust=True):
    qp, pc, pr, c, e = _parts(mp, p)
    U = cp.Variable((qp.Nu + 1) * qp.m)
    t = cp.Variable()
    du = qp.lam * cp.sum_squares(pr.D @ U + e)
    cons = _u_cons(qp, pc, U, mp, robust=robust)
    for wv in vertices:
        cons.append(cp.sum_squares(pr.Gu @ U + (c + mp.Hw @ wv)) + du <= t)
    prob = cp.Problem(cp.Minimize(t), cons)
    _solve(prob, "worst_case")
    return U.value.reshape(-1, 1), float(prob.value), prob.status


def worst_case(mp: MinimaxProblem, p, method: str = "cutting_plane", max_rounds: int = 200,
               rtol: float = 1e-7) -> MinimaxSolution:
    """True min_U max_{|w|≤w_max} J (exact).  method: "vertex" | "cutting_plane"."""
    nw = mp.Hw.shape[1]
    if method == "vertex":
        if nw > 12:
            raise QPParameterError("vertex epigraph limited to Ny <= 12; use cutting_plane")
        verts = [np.array(v) * mp.w_max for v in product([-1.0, 1.0], repeat=nw)]
        U, t, status = _epigraph(mp, p, verts)
        Jw, w = worst_cost(mp, U, p)
        return MinimaxSolution(u=_move(mp.qp, U), U=U, cost=t, w=w, status=status,
                               method="vertex", n_vertices=len(verts))
    if method != "cutting_plane":
        raise QPParameterError(f"unknown method {method!r}")
    start = nominal(mp, p)
    _, w0 = worst_cost(mp, start.U, p)
    verts = [w0[:, 0]]
    for _ in range(max_rounds):
        U, t, status = _epigraph(mp, p, verts)
        Jw, w = worst_cost(mp, U, p)
        if Jw <= t + rtol * max(1.0, abs(t)):
            return MinimaxSolution(u=_move(mp.qp, U), U=U, cost=Jw, w=w, status=status,
                                   method="cutting_plane", n_vertices=len(verts))
        verts.append(w[:, 0])
    raise QPSolverFailed(f"cutting plane did not converge in {max_rounds} rounds")


def tightened(mp: MinimaxProblem) -> CondensedQP:
    """Nominal QP with output limits tightened by w_max‖(H_w)_j‖₁ (same p layout, z = U)."""
    qp = mp.qp
    if qp.y_max is None:
        return qp
    margin = mp.w_max * np.abs(mp.Hw[qp.n_out:]).sum(axis=1)  # one per output row j = 1..Ny
    b0 = qp.b0.copy()
    k = margin.size  # the y rows are the last 2·Ny·p rows: y_max block, then y_min block
    b0[-2 * k:, 0] -= np.concatenate([margin, margin])
    return replace(qp, b0=b0)


def conservatism(mp: MinimaxProblem, p, solver: str = "clarabel") -> dict[str, float]:
    """Worst-case cost of the tightened QP's move vs the exact min-max optimum.

    Returns {"J_wc_opt", "J_wc_tightened", "excess", "rel_excess", "J_nominal", "J_printed"}.
    """
    from .solvers import solve

    qt = tightened(mp)
    sol = solve(qt, p, solver)
    Jt, _ = worst_cost(mp, qt.u_sequence(sol.z, p), p)
    wc = worst_case(mp, p)
    return {"J_wc_opt": wc.cost, "J_wc_tightened": Jt, "excess": Jt - wc.cost,
            "rel_excess": (Jt - wc.cost) / max(abs(wc.cost), 1e-12),
            "J_nominal": nominal(mp, p).cost, "J_printed": printed(mp, p).cost}
