"""Solve a CondensedQP: Clarabel / OSQP / DAQP reference solves and one embedded method.

Reference solves (``solve(qp, p, solver=...)``) work on a Jacobi-scaled copy (z = d ⊙ z',
d_i = 1/√H_ii; constraint rows normalised to unit 2-norm), which makes the raw-δ QP as easy
for the solver as the sample-basis one; the answer is checked for finiteness and for
feasibility (max violation ≤ ``feas_tol``) before it is returned.  Anything else raises
:class:`QPError` -- never a silently wrong move.

Embedded method (``embedded_matrices`` / ``embedded_solve``): dual fast gradient projection
(Nesterov / FISTA on the dual of the condensed QP, Patrinos & Bemporad style) with diagonal
row scaling of the constraints, on the *two-sided* rows: the nc one-sided rows come in pairs
(u_max/u_min, Δu_max/Δu_min: a row and its negation with opposite p-shift), so the dual has
nr = nc/2 entries and each is projected onto a box (a quarter of the work of the nc-row form
per iteration).  With the precomputed constants

    c   = g0 + Gp p                                  (nr)
    y₀ = y₋₁ = 0
    for k = 0 … iters−1:   w = y_k + β_k (y_k − y_{k−1});   t = Gm w − c;
                           y_{k+1} = t − clamp(t, lo, hi)
    u   = clamp(Ku_p p + Ku_y y, max(u_min, u_prev+du_min), min(u_max, u_prev+du_max))

it is a fixed sequence of matrix–vector products, additions and max/min clamps: no
allocation, no data-dependent branching, so it maps 1:1 onto a controller program / C.
The y step is the proximal gradient step of the dual f(y) = ½yᵀMy + yᵀc + σ(y) (σ the
support function of the row box, prox by Moreau: v − Π(v)); y = ŷ_upper − ŷ_lower.
Gm = I − M/L with M = Â H⁻¹ Âᵀ the dual Hessian of the row-scaled upper rows Â = diag(rs) A
(rs_i = 1/√(A H⁻¹ Aᵀ)_ii, so diag M = 1) and L = λ_max(M); hi = rs⊙b0_upper/L,
lo = −rs⊙b0_lower/L (−inf for an unpaired row), Gp = rs⊙(S_upper − A Z0)/L, g0 = 0;
Z0 = −H⁻¹F is the unconstrained solution map; Ku_p = u_z Z0 + u_p, Ku_y = −u_z H⁻¹Âᵀ.
``restart`` = R resets the momentum every R iterations (β schedule only): on these QPs the
dual restricted to the range of M is well conditioned (κ ≈ 2.6 at T = 0.01, 35 at T = 0.1 on
sbw2), so the restarted method converges linearly, far faster than the 1/k² of plain FISTA.

Iteration count.  For FGM on the dual, d* − d(y_k) ≤ 2L‖y*‖²/(k+1)², and the primal iterate
satisfies ‖z_k − z*‖_H² ≤ 2(d* − d(y_k)), hence

    |u_k − u*| ≤ σ_u · 2√L ‖y*‖ / (k+1),        σ_u = √(u_z H⁻¹ u_zᵀ)

(the final clamp onto an interval that contains u* can only reduce the error).  ``choose_iters``
takes R ≥ max ‖y*‖ over a set of sample parameters (Clarabel multipliers, scaled rows, times a
safety factor) and returns the smallest k with the bound ≤ ε_u.  The bound is a worst case;
the measured error is usually orders of magnitude smaller (see docs/mpc.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .condensed import CondensedQP
from .exceptions import QPError, QPInfeasible, QPParameterError, QPSolverFailed

__all__ = [
    "QPSolution",
    "solve",
    "EmbeddedData",
    "embedded_matrices",
    "embedded_solve",
    "embedded_bound",
    "DEFAULT_ITERS",
    "DEFAULT_RESTART",
    "choose_iters",
    "SOLVERS",
]

SOLVERS = ("clarabel", "osqp", "daqp", "embedded")


@dataclass(frozen=True)
class QPSolution:
    """Result of one solve.  z in the qp's basis; u = u(t_k) (a float for one input, the (m,)
    array for m inputs); sequences (Nu+1, m), row j the inputs at t_{k+j}."""

    z: np.ndarray
    u: float | np.ndarray
    u_sequence: np.ndarray
    du_sequence: np.ndarray
    cost: float
    status: str
    solver: str
    iterations: int
    dual: np.ndarray | None = None  # multipliers of A_in z ≤ b (unscaled rows), if known


def _scaled(qp: CondensedQP, p: np.ndarray):
    d = 1.0 / np.sqrt(np.maximum(np.diag(qp.H), np.finfo(float).tiny))
    Hs = d[:, None] * qp.H * d[None, :]
    Hs = 0.5 * (Hs + Hs.T)
    qs = d[:, None] * (qp.F @ p)
    As = qp.A_in * d[None, :]
    rn = np.linalg.norm(As, axis=1)
    rn[rn == 0] = 1.0
    As = As / rn[:, None]
    bs = qp.b(p) / rn[:, None]
    return d, Hs, qs, As, bs, rn


def _finish(qp: CondensedQP, p: np.ndarray, z: np.ndarray, status: str, solver: str,
            iters: int, feas_tol: float, dual: np.ndarray | None = None) -> QPSolution:
    z = np.asarray(z, dtype=float).reshape(-1, 1)
    if not np.all(np.isfinite(z)):
        raise QPSolverFailed(f"{solver}: non-finite solution (status {status})")
    viol = qp.violation(z, p)
    scale = max(1.0, float(np.max(np.abs(qp.b(p)))))
    if viol > feas_tol * scale:
        raise QPSolverFailed(f"{solver}: solution violates constraints by {viol:.3g} "
                             f"(status {status})")
    return QPSolution(z=z, u=qp.u_from_z(z, p), u_sequence=qp.u_sequence(z, p),
                      du_sequence=qp.du_sequence(z, p), cost=qp.cost(z, p), status=status,
                      solver=solver, iterations=int(iters), dual=dual)


def _clarabel(qp, p, tol, feas_tol):
    import clarabel

    d, Hs, qs, As, bs, rn = _scaled(qp, p)
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = tol
    st.tol_gap_rel = tol
    st.tol_feas = tol
    st.max_iter = 200
    solver = clarabel.DefaultSolver(sp.csc_matrix(np.triu(Hs)), qs[:, 0], sp.csc_matrix(As),
                                    bs[:, 0], [clarabel.NonnegativeConeT(As.shape[0])], st)
    sol = solver.solve()
    status = str(sol.status).split(".")[-1]
    if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
        raise QPInfeasible(f"clarabel: QP infeasible ({status})")
    if status not in ("Solved", "AlmostSolved"):
        raise QPSolverFailed(f"clarabel: {status}")
    z = d[:, None] * np.asarray(sol.x).reshape(-1, 1)
    dual = np.asarray(sol.z).reshape(-1, 1) / rn[:, None]
    return _finish(qp, p, z, status, "clarabel", sol.iterations, feas_tol, dual)


def _osqp(qp, p, tol, feas_tol):
    import osqp

    d, Hs, qs, As, bs, rn = _scaled(qp, p)
    prob = osqp.OSQP()
    prob.setup(sp.csc_matrix(np.triu(Hs)), qs[:, 0], sp.csc_matrix(As),
               np.full(As.shape[0], -np.inf), bs[:, 0], verbose=False, eps_abs=tol,
               eps_rel=tol, max_iter=200000, polishing=False)
    res = prob.solve(raise_error=False)
    status = str(res.info.status)
    sv = res.info.status_val
    S = osqp.SolverStatus
    if sv in (S.OSQP_PRIMAL_INFEASIBLE, S.OSQP_PRIMAL_INFEASIBLE_INACCURATE):
        raise QPInfeasible(f"osqp: QP infeasible ({status})")
    if sv not in (S.OSQP_SOLVED, S.OSQP_SOLVED_INACCURATE):
        raise QPSolverFailed(f"osqp: {status}")
    z = d[:, None] * np.asarray(res.x).reshape(-1, 1)
    dual = np.asarray(res.y).reshape(-1, 1) / rn[:, None]
    return _finish(qp, p, z, status, "osqp", res.info.iter, feas_tol, dual)


def _daqp(qp, p, tol, feas_tol):
    import daqp

    d, Hs, qs, As, bs, rn = _scaled(qp, p)
    A = np.ascontiguousarray(As)
    x, _fval, flag, info = daqp.solve(np.ascontiguousarray(Hs), np.ascontiguousarray(qs[:, 0]),
                                      A, np.ascontiguousarray(bs[:, 0]),
                                      np.full(A.shape[0], -1e30), np.zeros(A.shape[0],
                                                                             dtype=np.intc))
    if flag in (-1,):
        raise QPInfeasible(f"daqp: QP infeasible (exitflag {flag})")
    if flag not in (1, 2):
        raise QPSolverFailed(f"daqp: exitflag {flag}")
    z = d[:, None] * np.asarray(x).reshape(-1, 1)
    lam = info.get("lam") if isinstance(info, dict) else None
    dual = None if lam is None else np.asarray(lam).reshape(-1, 1) / rn[:, None]
    return _finish(qp, p, z, f"exitflag {flag}", "daqp", info.get("iterations", 0)
                   if isinstance(info, dict) else 0, feas_tol, dual)


def solve(qp: CondensedQP, p, solver: str = "clarabel", *, tol: float = 1e-10,
          feas_tol: float = 1e-6, embedded: EmbeddedData | None = None) -> QPSolution:
    """Solve ``qp`` at parameter p with a reference solver or the embedded method.

    Raises QPParameterError (bad/NaN p), QPInfeasible, QPSolverFailed.  ``feas_tol`` is the
    accepted constraint violation relative to max(1, ‖b(p)‖_∞).  ``embedded``: precomputed
    EmbeddedData (else built with the default iteration count).
    """
    pc = qp.check_p(p)
    if solver == "clarabel":
        return _clarabel(qp, pc, tol, feas_tol)
    if solver == "osqp":
        return _osqp(qp, pc, tol, feas_tol)
    if solver == "daqp":
        return _daqp(qp, pc, tol, feas_tol)
    if solver == "embedded":
        data = embedded if embedded is not None else embedded_matrices(qp)
        u, z, y = embedded_solve(data, pc, return_all=True)
        seq = qp.u_sequence(z, pc)
        return QPSolution(z=z, u=u, u_sequence=seq, du_sequence=qp.du_sequence(z, pc),
                          cost=qp.cost(z, pc), status=f"fixed {data.iters} iterations",
                          solver="embedded", iterations=data.iters, dual=y)
    raise QPParameterError(f"unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")


# --------------------------------------------------------------------------------------------
# embedded dual fast gradient projection
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EmbeddedData:
    """Constant data of the embedded dual FGM (all float64 arrays; quantise as you like).

    The nc one-sided rows of ``A_in z ≤ b0 + S p`` are grouped into nr two-sided rows
    lo_j ≤ â_j z − ê_j p ≤ hi_j (a row and its negation with opposite p-shift form one pair;
    an unpaired row gets lo = −inf).  Gm (nr,nr), g0 (nr,1), Gp (nr,np): dual step
    t = Gm w − (g0 + Gp p), y⁺ = t − clamp(t, lo, hi); beta (iters,): momentum schedule;
    Ku_p (m,np), Ku_y (m,nr): u = Ku_p p + Ku_y y; Zp (nz,np), Zy (nz,nr): z = Zp p + Zy y;
    clamp: u clamped to [max(u_min, u_prev+du_min), min(u_max, u_prev+du_max)] with
    u_prev = p[i_uprev : i_uprev+m] (per input; the limits are floats for m = 1, (m,) arrays
    otherwise); L: Lipschitz constant of the scaled dual gradient; row_scale (nc,):
    scale of every one-sided row (a pair shares it); rows (nr, 2): one-sided row indices of
    each two-sided row (upper, lower; −1 = none); restart: momentum restart period (None:
    plain FISTA, for which :func:`embedded_bound` holds).
    """

    Gm: np.ndarray
    g0: np.ndarray
    Gp: np.ndarray
    beta: np.ndarray
    Ku_p: np.ndarray
    Ku_y: np.ndarray
    Zp: np.ndarray
    Zy: np.ndarray
    i_uprev: int
    u_min: float | np.ndarray
    u_max: float | np.ndarray
    du_min: float | np.ndarray
    du_max: float | np.ndarray
    L: float
    sigma_u: float
    row_scale: np.ndarray
    iters: int
    lo: np.ndarray
    hi: np.ndarray
    rows: np.ndarray
    restart: int | None = None
    m: int = 1


def _limits(qp: CondensedQP) -> dict[str, float | np.ndarray]:
    """u_min, u_max, du_min, du_max of ``qp``: floats for one input, (m,) arrays otherwise."""
    out: dict[str, float | np.ndarray] = {}
    for name in ("u_min", "u_max", "du_min", "du_max"):
        v = qp.settings.vector(name, qp.m)
        out[name] = float(v[0]) if qp.m == 1 else v
    return out


#: The embedded method's defaults, the one place they are set (codegen.program.expand_qp, the
#: ``sbw-design codegen``/``step`` CLI, the word-length study's ``--law embedded`` and
#: benchmarks/run.py use them): 40 iterations with a momentum restart every 10.  Measured on
#: the δ-MPC FTC (sbw2, Ny = 20, Nu = 4; reports/qp-benchmarks.md, c-float controller on its
#: golden inputs against the exact QP): move within 1.2e-5 V at T = 0.01 and 3.1e-5 V at
#: T = 0.001; at T = 0.1 up to 0.19 V when the Δu limits bind with large multipliers (give
#: more iterations there).  Plain FISTA (restart None, for
#: which :func:`embedded_bound` holds) needs ~300 iterations for |u − u*| ≤ 1e-4 at T ≤ 0.01.
DEFAULT_ITERS = 40
DEFAULT_RESTART = 10


def _fista_betas(iters: int, restart: int | None = None) -> np.ndarray:
    """FISTA momentum β_k = (t_k − 1)/t_{k+1}; with ``restart`` R, t is reset every R steps."""
    t = 1.0
    out = np.zeros(iters)
    for k in range(iters):
        if restart is not None and k % restart == 0:
            t = 1.0
        t_next = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t * t))
        out[k] = (t - 1.0) / t_next
        t = t_next
    return out


def _pair_rows(qp: CondensedQP) -> list[tuple[int, int]]:
    """(upper, lower) one-sided row pairs with A_l = −A_u and S_l = −S_u (lower −1: unpaired)."""
    A, S = qp.A_in, qp.S
    used: set[int] = set()
    out = []
    for i in range(A.shape[0]):
        if i in used:
            continue
        used.add(i)
        mate = -1
        for j in range(i + 1, A.shape[0]):
            if j not in used and np.array_equal(A[j], -A[i]) and np.array_equal(S[j], -S[i]):
                mate = j
                used.add(j)
                break
        out.append((i, mate))
    return out


def embedded_matrices(qp: CondensedQP, iters: int = DEFAULT_ITERS,
                      restart: int | None = DEFAULT_RESTART) -> EmbeddedData:
    """Precompute the constants of the embedded dual FGM for ``qp`` (see module docstring).

    ``restart``: reset the FISTA momentum every ``restart`` iterations (default
    ``DEFAULT_RESTART``; None: plain FISTA, needed for :func:`embedded_bound`; fixed-period restart:
    linear convergence on the well-conditioned two-sided dual, far fewer iterations for a
    given accuracy; no a-priori bound, the accuracy is measured against Clarabel).
    """
    if iters < 1:
        raise QPParameterError("iters must be >= 1")
    if restart is not None and (int(restart) != restart or restart < 1):
        raise QPParameterError(f"restart must be an integer >= 1 or None, got {restart!r}")
    Hinv = np.linalg.inv(qp.H)
    Hinv = 0.5 * (Hinv + Hinv.T)
    Z0 = -Hinv @ qp.F
    pairs = _pair_rows(qp)
    iu = np.array([i for i, _ in pairs])
    A = qp.A_in[iu]
    M0 = A @ Hinv @ A.T
    rs = 1.0 / np.sqrt(np.maximum(np.diag(M0), np.finfo(float).tiny))
    As = rs[:, None] * A
    M = As @ Hinv @ As.T
    M = 0.5 * (M + M.T)
    L = float(np.max(np.linalg.eigvalsh(M)))
    Gm = np.eye(len(pairs)) - M / L
    hi = rs[:, None] * qp.b0[iu] / L
    lo = np.array([[-rs[k] * qp.b0[j, 0] / L if j >= 0 else -np.inf]
                   for k, (_, j) in enumerate(pairs)])
    # t = Gm w + Â z0(p)/L − ê p/L;  z0(p) = Z0 p, ê = row-scaled S of the upper rows
    Gp = rs[:, None] * (qp.S[iu] - A @ Z0) / L
    g0 = np.zeros((len(pairs), 1))
    Zy = -Hinv @ As.T  # z = Z0 p − H⁻¹Âᵀŷ
    Ku_p = qp.u_z @ Z0 + qp.u_p
    Ku_y = qp.u_z @ Zy
    sigma_u = float(np.sqrt(np.max(np.linalg.eigvalsh(qp.u_z @ Hinv @ qp.u_z.T))))
    row_scale = np.empty(qp.nc)
    for k, (i, j) in enumerate(pairs):
        row_scale[i] = rs[k]
        if j >= 0:
            row_scale[j] = rs[k]
    return EmbeddedData(Gm=Gm, g0=g0, Gp=Gp, beta=_fista_betas(iters, restart), Ku_p=Ku_p,
                        Ku_y=Ku_y, Zp=Z0, Zy=Zy, i_uprev=qp.slice_of("u_prev").start,
                        **_limits(qp), m=qp.m, L=L, sigma_u=sigma_u, row_scale=row_scale,
                        iters=iters, lo=lo, hi=hi,
                        rows=np.array(pairs, dtype=int).reshape(-1, 2), restart=restart)


def embedded_solve(data: EmbeddedData, p: np.ndarray, return_all: bool = False):
    """Run the fixed-iteration dual FGM with the constants only (plain numpy, no branching).

    y is the FISTA iterate for the two-sided dual min_ŷ ½ŷᵀMŷ + ŷᵀc(p) + σ(ŷ) (σ: support
    function of [lo, hi]), an estimate of the multipliers ŷ = ŷ_upper − ŷ_lower of the
    row-scaled constraints.  Returns u (float; (m,) array for m inputs), or (u, z, y) with
    ``return_all`` (y as nc
    one-sided multipliers ≥ 0 of the *unscaled* rows A_in z ≤ b).  NaN in p is *not* checked
    here (the wrapper ``solve`` does; a fixed-point target checks its inputs before the op).
    """
    p = np.asarray(p, dtype=float).reshape(-1, 1)
    c = data.g0 + data.Gp @ p
    y = np.zeros_like(c)
    y_old = np.zeros_like(c)
    for k in range(data.iters):
        w = y + data.beta[k] * (y - y_old)
        y_old = y
        t = data.Gm @ w - c
        y = t - np.minimum(np.maximum(t, data.lo), data.hi)
    u = (data.Ku_p @ p + data.Ku_y @ y)[:, 0]
    u_prev = p[data.i_uprev:data.i_uprev + data.m, 0]
    lo = np.maximum(data.u_min, u_prev + data.du_min)
    hi = np.minimum(data.u_max, u_prev + data.du_max)
    u = np.minimum(np.maximum(u, lo), hi)
    u = float(u[0]) if data.m == 1 else u
    if return_all:
        z = data.Zp @ p + data.Zy @ y
        dual = np.zeros((data.row_scale.shape[0], 1))
        for k, (i, j) in enumerate(data.rows):
            dual[i, 0] = max(y[k, 0], 0.0) * data.row_scale[i]
            if j >= 0:
                dual[j, 0] = max(-y[k, 0], 0.0) * data.row_scale[j]
        return u, z, dual
    return u


def embedded_bound(data: EmbeddedData, R: float, iters: int | None = None) -> float:
    """A-priori bound on |u_k − u*| after ``iters`` FGM steps when ‖ŷ*‖ ≤ R (scaled rows).

    ŷ* are the multipliers of the row-scaled QP (rows of A multiplied by ``row_scale``); the
    norm of the nc one-sided multipliers bounds that of the two-sided ones.  Only for plain
    FISTA (``restart`` None): a restarted schedule has no such bound (QPParameterError).
    """
    if data.restart is not None:
        raise QPParameterError("embedded_bound: no a-priori bound for a restarted schedule")
    k = data.iters if iters is None else iters
    return data.sigma_u * 2.0 * np.sqrt(data.L) * R / (k + 1)


def choose_iters(qp: CondensedQP, p_samples, eps_u: float = 1e-3, safety: float = 2.0,
                 max_iters: int = 100000) -> tuple[int, dict]:
    """Smallest k with the FGM bound σ_u·2√L·R/(k+1) ≤ eps_u, R = safety·max‖ŷ*‖.

    ŷ* (multipliers of the row-scaled QP) come from Clarabel solves at ``p_samples``
    (iterable of p vectors; infeasible samples are skipped).  Returns (k, info) with info
    {"R", "L", "sigma_u", "n_samples", "bound_at_k"}.
    """
    data = embedded_matrices(qp, 1)
    R = 0.0
    n_ok = 0
    for p in p_samples:
        try:
            sol = solve(qp, p, "clarabel")
        except QPError:
            continue
        n_ok += 1
        yhat = sol.dual[:, 0] / data.row_scale  # multipliers of rows scaled by row_scale
        R = max(R, float(np.linalg.norm(yhat)))
    R *= safety
    k = int(np.ceil(data.sigma_u * 2.0 * np.sqrt(data.L) * R / eps_u)) - 1
    k = max(1, min(k, max_iters))
    info = {"R": R, "L": data.L, "sigma_u": data.sigma_u, "n_samples": n_ok,
            "bound_at_k": data.sigma_u * 2.0 * np.sqrt(data.L) * R / (k + 1)}
    return k, info
