"""LMI plumbing shared by Theorems 5.1–5.3: symmetric block assembly, strictness, solving.

Three rules are enforced here so that no theorem module can get them wrong:

1. **Symmetric assembly.** CVXPY's ``M << 0`` constrains only the symmetric part
   ½(M + Mᵀ) (cvxpy/cvxpy#674), so a mistyped block silently changes the inequality.
   :func:`block_matrix` refuses a block matrix whose diagonal blocks are not symmetric or whose
   explicitly given lower blocks are not the transposes of their mirrors. Symmetry of an
   affine CVXPY expression is checked by evaluating it at random points of its variables and
   parameters (an affine map that is symmetric at two generic points is symmetric everywhere,
   with probability one).
2. **Strictness margin.** ``Σ ≺ 0`` is imposed as ``Σ ⪯ −margin·I`` with a margin that must
   exceed the solver's feasibility tolerance by at least :data:`MARGIN_FACTOR` (dkpy's rule);
   otherwise a "feasible" point is not a certificate.
3. **Honest statuses.** Only ``optimal`` is success. ``optimal_inaccurate`` /
   ``infeasible_inaccurate`` raise :class:`~lmi.exceptions.SolverFailed`; ``infeasible``
   raises :class:`~lmi.exceptions.ProvenInfeasible` when the solver's dual certificate checks
   out in numpy (:mod:`lmi.farkas`), else plain :class:`~lmi.exceptions.Infeasible` (a claim,
   not a proof). A bound on the decision variables that is active at the optimum is reported
   as :class:`~lmi.exceptions.SolverFailed` (status ``"bound_active"``), never as infeasibility.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from lmi.exceptions import Infeasible, ProvenInfeasible, SolverFailed, StructureError
from lmi.farkas import check_certificate

#: Marker for a lower-triangular block that is the transpose of its mirror (the thesis's "∗").
SYM = "*"

#: The strictness margin must be at least this many times the solver's feasibility tolerance.
MARGIN_FACTOR = 10.0


@dataclass(frozen=True)
class SolverSpec:
    """A solver and the tolerances used with it.

    ``tol`` is the solver's feasibility tolerance; ``margin`` the default strictness margin
    (``Σ ⪯ −margin·I``), which must satisfy ``margin ≥ MARGIN_FACTOR · tol``.
    """

    name: str
    tol: float
    margin: float
    options: dict[str, Any] = field(default_factory=dict)


SOLVERS: dict[str, SolverSpec] = {
    "clarabel": SolverSpec(
        "CLARABEL",
        tol=1e-8,
        margin=1e-6,
        options={"tol_feas": 1e-8, "tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "max_iter": 400},
    ),
    "scs": SolverSpec(
        "SCS",
        tol=1e-6,
        margin=1e-4,
        options={"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iters": 200_000},
    ),
}


def solver_spec(solver: str) -> SolverSpec:
    """Return the :class:`SolverSpec` for ``"clarabel"`` (default) or ``"scs"``."""
    key = solver.lower()
    if key not in SOLVERS:
        raise ValueError(f"solver must be one of {sorted(SOLVERS)}, got {solver!r}")
    return SOLVERS[key]


def strict_margin(solver: str, margin: float | None = None) -> float:
    """The strictness margin to use with ``solver``; refuses one not above its tolerance."""
    spec = solver_spec(solver)
    m = spec.margin if margin is None else float(margin)
    if not m >= MARGIN_FACTOR * spec.tol:
        raise ValueError(
            f"strictness margin {m:g} must be >= {MARGIN_FACTOR:g} x the {spec.name} feasibility "
            f"tolerance {spec.tol:g}"
        )
    return m


@dataclass(frozen=True)
class SolverInfo:
    """What the solver did: name, status, times (s), iterations and the margin used."""

    solver: str
    status: str
    solve_time: float
    wall_time: float
    iterations: int | None
    margin: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "solver": self.solver,
            "status": self.status,
            "solve_time": self.solve_time,
            "wall_time": self.wall_time,
            "iterations": self.iterations,
            "margin": self.margin,
        }


# --------------------------------------------------------------------------- assembly


def _leaves(expr: cp.Expression) -> list[Any]:
    return list(expr.variables()) + list(expr.parameters())


def _random_value(leaf: Any, rng: np.random.Generator) -> np.ndarray:
    shape = leaf.shape
    v = rng.standard_normal(shape) if shape else np.asarray(rng.standard_normal())
    attrs = getattr(leaf, "attributes", {})
    if attrs.get("symmetric") or attrs.get("PSD") or attrs.get("NSD"):
        v = v + v.T
        if attrs.get("PSD"):
            v = v @ v.T
        if attrs.get("NSD"):
            v = -(v @ v.T)
    if attrs.get("nonneg") or attrs.get("pos"):
        v = np.abs(v) + 0.1
    if attrs.get("nonpos") or attrs.get("neg"):
        v = -np.abs(v) - 0.1
    return v


def _values_at_random_points(exprs: Sequence[Any], npoints: int = 2) -> list[list[np.ndarray]]:
    """Evaluate ``exprs`` at ``npoints`` random points of all their leaves; restores values."""
    leaves: dict[int, Any] = {}
    for e in exprs:
        if isinstance(e, cp.Expression):
            for leaf in _leaves(e):
                leaves[leaf.id] = leaf
    saved = {k: leaf.value for k, leaf in leaves.items()}
    rng = np.random.default_rng(20240601)
    out: list[list[np.ndarray]] = []
    try:
        for _ in range(npoints):
            for leaf in leaves.values():
                leaf.value = _random_value(leaf, rng)
            out.append([np.atleast_2d(np.asarray(e.value if isinstance(e, cp.Expression) else e,
                                                 dtype=float)) for e in exprs])
    finally:
        for k, leaf in leaves.items():
            try:
                leaf.value = saved[k]
            except ValueError:  # pragma: no cover - value was None and cannot be restored
                pass
    return out


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    scale = 1.0 + max(float(np.max(np.abs(a), initial=0.0)), float(np.max(np.abs(b), initial=0.0)))
    return bool(np.max(np.abs(a - b), initial=0.0) <= 1e-9 * scale)


def assert_symmetric(expr: Any, name: str = "matrix") -> None:
    """Raise :class:`StructureError` unless the affine expression ``expr`` is symmetric."""
    if not isinstance(expr, cp.Expression):
        a = np.atleast_2d(np.asarray(expr, dtype=float))
        if a.shape[0] != a.shape[1] or not _close(a, a.T):
            raise StructureError(f"{name} is not symmetric")
        return
    if len(expr.shape) != 2 or expr.shape[0] != expr.shape[1]:
        raise StructureError(f"{name} is not square: shape {expr.shape}")
    for (v,) in _values_at_random_points([expr]):
        if not _close(v, v.T):
            gap = float(np.abs(v - v.T).max())
            raise StructureError(f"{name} is not symmetric (max |M - Mᵀ| = {gap:.3g})")


def _shape(b: Any) -> tuple[int, int] | None:
    if isinstance(b, str) or b is None:
        return None
    if isinstance(b, cp.Expression):
        s = b.shape
    else:
        a = np.asarray(b)
        if a.ndim == 0:
            return None if float(a) == 0.0 else (1, 1)
        s = a.shape
    if len(s) == 0:
        return (1, 1)
    if len(s) == 1:
        raise StructureError(f"block with 1-D shape {s}: use 2-D arrays")
    return (int(s[0]), int(s[1]))


def _as2d(b: Any) -> Any:
    if isinstance(b, cp.Expression):
        return b if len(b.shape) == 2 else cp.reshape(b, (1, 1), order="F")
    return np.atleast_2d(np.asarray(b, dtype=float))


def block_matrix(rows: Sequence[Sequence[Any]], name: str = "LMI") -> cp.Expression:
    """Assemble a symmetric block matrix from CVXPY expressions and arrays.

    ``rows`` is a square list of lists. Diagonal blocks must be given and symmetric.
    Above the diagonal, ``0`` (or ``None``) is a zero block. Below the diagonal, :data:`SYM`
    (``"*"``) or ``None`` means "transpose of the mirror block"; an explicitly given lower block
    must equal the transpose of its mirror. Anything else raises :class:`StructureError`.

    Returns the assembled (symmetric) CVXPY expression.
    """
    k = len(rows)
    if any(len(r) != k for r in rows):
        raise StructureError(f"{name}: block layout is not square")
    sizes: list[int] = []
    for i in range(k):
        s = _shape(rows[i][i])
        if s is None or s[0] != s[1]:
            raise StructureError(f"{name}: diagonal block ({i + 1},{i + 1}) missing or not square")
        sizes.append(s[0])
    grid: list[list[Any]] = [[None] * k for _ in range(k)]
    for i in range(k):
        for j in range(k):
            b = rows[i][j]
            if j < i and (b is None or (isinstance(b, str) and b == SYM)):
                continue
            if isinstance(b, str):
                raise StructureError(f"{name}: '{b}' above the diagonal at ({i + 1},{j + 1})")
            s = _shape(b)
            if s is None:
                grid[i][j] = np.zeros((sizes[i], sizes[j]))
                continue
            if s != (sizes[i], sizes[j]):
                raise StructureError(
                    f"{name}: block ({i + 1},{j + 1}) has shape {s}, expected "
                    f"{(sizes[i], sizes[j])}"
                )
            grid[i][j] = _as2d(b)
    for i in range(k):
        for j in range(i):
            if grid[i][j] is None:
                grid[i][j] = grid[j][i].T
    # diagonal symmetry
    for i in range(k):
        assert_symmetric(grid[i][i], f"{name}: diagonal block ({i + 1},{i + 1})")
    # explicitly given lower blocks must mirror
    for i in range(k):
        for j in range(i):
            b = rows[i][j]
            if b is None or (isinstance(b, str) and b == SYM):
                continue
            lo, up = grid[i][j], grid[j][i]
            pairs = _values_at_random_points([lo, up])
            for vlo, vup in pairs:
                if vlo.shape != vup.T.shape or not _close(vlo, vup.T):
                    raise StructureError(
                        f"{name}: block ({i + 1},{j + 1}) is not the transpose of ({j + 1},{i + 1})"
                    )
    return cp.bmat(grid)


def negdef(M: cp.Expression, margin: float) -> cp.Constraint:
    """The constraint ``M ⪯ −margin·I`` (strict ``M ≺ 0`` with an explicit margin)."""
    return M << -margin * np.eye(M.shape[0])


def posdef(M: cp.Expression, margin: float) -> cp.Constraint:
    """The constraint ``M ⪰ margin·I``."""
    return M >> margin * np.eye(M.shape[0])


# --------------------------------------------------------------------------- solving


def solve(problem: cp.Problem, solver: str, what: str, margin: float) -> SolverInfo:
    """Solve ``problem`` with ``solver`` ("clarabel" or "scs"); typed errors on failure.

    Raises :class:`Infeasible` on a primal-infeasibility certificate, :class:`SolverFailed` on any
    other non-``optimal`` status (including ``optimal_inaccurate``) or a solver exception.
    """
    spec = solver_spec(solver)
    t0 = time.perf_counter()
    try:
        problem.solve(solver=spec.name, warm_start=False, **spec.options)
    except cp.error.SolverError as exc:
        raise SolverFailed(what, "solver_error", spec.name, str(exc)) from exc
    wall = time.perf_counter() - t0
    status = str(problem.status)
    stats = problem.solver_stats
    info = SolverInfo(
        solver=spec.name,
        status=status,
        solve_time=float(stats.solve_time) if stats and stats.solve_time is not None else wall,
        wall_time=wall,
        iterations=int(stats.num_iters) if stats and stats.num_iters is not None else None,
        margin=margin,
    )
    if status == cp.OPTIMAL:
        return info
    if status == cp.INFEASIBLE:
        cert = check_certificate(problem)
        if cert is not None and cert.proven:
            raise ProvenInfeasible(what, status, spec.name, cert)
        raise Infeasible(what, status, spec.name, "not proven: " + (
            cert.meaning() if cert is not None else "no dual certificate to check"))
    raise SolverFailed(what, status, spec.name)


def solve_strict(M: cp.Expression, constraints: Sequence[cp.Constraint], box: Sequence[Any],
                 solver: str, what: str, margin: float, bound: float = 1e3) -> SolverInfo:
    """Decide ``M ⪯ −margin·I`` by minimising s = λ_max(M) (a well-posed optimisation).

    Pure feasibility problems whose infeasibility is only ``margin`` deep (a printed LMI with a
    zero diagonal block) are near-degenerate for interior-point solvers: Clarabel then ends
    with a numerical error instead of a certificate. Here the solver minimises s subject to
    ``M ⪯ sI``, ``constraints`` and ``‖V‖ ≤ bound`` for every V in ``box`` (spectral norm for
    symmetric V, Frobenius otherwise; makes the minimum attained). If s* ≥ −margin no point
    (in the box) satisfies the strict LMI: :class:`Infeasible` (status ``"min_lambda_max"``).
    Otherwise the variables hold a point with M ⪯ s*I ≺ −margin·I. When s* ≥ −margin but the
    box is active (its duals are not zero, :func:`bound_price`), the outcome is
    :class:`SolverFailed` (status ``"bound_active"``): a bound is never a proof.
    """
    sv = cp.Variable(name="lambda_max")
    cons = [M << sv * np.eye(M.shape[0]), *constraints]
    bounds = []
    for V in box:
        if V.is_symmetric():
            bounds.append(V << bound * np.eye(V.shape[0]))
        else:
            bounds.append(cp.norm(V, "fro") <= bound)
    info = solve(cp.Problem(cp.Minimize(sv), cons + bounds), solver, what, margin)
    s_opt = float(sv.value)
    if s_opt >= -margin:
        price = bound_price(bounds, bound)
        if not price < BOUND_PRICE_TOL * max(1.0, abs(s_opt)):
            raise SolverFailed(what, "bound_active", info.solver,
                               f"min λ_max = {s_opt:.3g} ≥ −margin {margin:g} only inside the "
                               f"box |V| ≤ {bound:g}, whose multipliers are not zero (bound·Σ"
                               f"|dual| = {price:.3g}): not a proof of infeasibility")
        raise Infeasible(f"{what}: min λ_max = {s_opt:.3g} ≥ −margin {margin:g} (variables "
                         f"bounded by {bound:g}, bound inactive: price {price:.2g})",
                         "min_lambda_max", info.solver)
    return info


#: bound·Σ|dual of the box| below this (relative to |min λ_max|) counts as an inactive bound
BOUND_PRICE_TOL = 1e-6


def bound_price(bounds: Sequence[cp.Constraint], bound: float) -> float:
    """bound · Σ (trace or value of the bound constraints' duals): how much the optimum of
    :func:`solve_strict` could fall if the box |V| ≤ bound were removed (first order; exactly 0
    when the box is inactive, by complementary slackness)."""
    total = 0.0
    for c in bounds:
        d = c.dual_value
        if d is None:
            return float("inf")
        total += float(np.trace(np.atleast_2d(d))) if np.ndim(d) == 2 else float(np.sum(d))
    return bound * abs(total)


# --------------------------------------------------------------------------- numpy helpers


def max_eig(M: np.ndarray) -> float:
    """Largest eigenvalue of a symmetric numpy matrix (refuses a non-symmetric one)."""
    M = np.asarray(M, dtype=float)
    if not _close(M, M.T):
        raise StructureError("max_eig: matrix is not symmetric")
    return float(np.linalg.eigvalsh(0.5 * (M + M.T)).max())


def scaled_max_eig(M: np.ndarray) -> float:
    """Largest eigenvalue of D·M·D, D = diag(|M_ii|)^(-1/2) (symmetric Jacobi scaling).

    A diagonal congruence keeps the inertia (Sylvester), so ``scaled_max_eig(M) < 0`` ⇔
    M ≺ 0; but the eigenvalues of the scaled matrix are computed to an absolute accuracy of
    ~1e-16 instead of ~1e-16·‖M‖, which matters for graded matrices (sbw6's LMIs in the
    original coordinates have entries from 1e-2 to 1e8). The value is a relative margin:
    −1 ≤ −λ_max < … for a negative definite M with unit-size scaled diagonal.
    """
    M = np.asarray(M, dtype=float)
    if not _close(M, M.T):
        raise StructureError("scaled_max_eig: matrix is not symmetric")
    d = np.abs(np.diag(M))
    d = np.where(d > 0, d, 1.0) ** -0.5
    S = 0.5 * (M + M.T) * d[:, None] * d[None, :]
    return float(np.linalg.eigvalsh(S).max())


def min_eig(M: np.ndarray) -> float:
    """Smallest eigenvalue of a symmetric numpy matrix (refuses a non-symmetric one)."""
    M = np.asarray(M, dtype=float)
    if not _close(M, M.T):
        raise StructureError("min_eig: matrix is not symmetric")
    return float(np.linalg.eigvalsh(0.5 * (M + M.T)).min())


# --------------------------------------------------------------------------- result


@dataclass(frozen=True)
class Design:
    """A synthesised design: gains, their certificate and what the solver did.

    Attributes
    ----------
    theorem: "5.1" | "5.2" | "5.3".
    form: "printed" | "repaired".
    operator: "delta" | "shift" (the operator the LMI was written in; gains are always
        δ-domain gains, e.g. L_δ = L_q/T).
    T: sampling period (s).
    gains: {"L", "Gamma", "theta"} (5.1), {"K", "L", "G"} (5.2), {"K", "L", "H"} (5.3);
        2-D float arrays.
    certificate: :class:`lmi.certificate.Certificate` from the numpy re-check.
    solver: one :class:`SolverInfo` per LMI solved (in order).
    lyapunov: the Lyapunov matrices / multipliers at the solution ("X", "P_o", "eps_K", ...).
    settings: the fixed parameters of the form (decay, theta, margins, uncertainty, ...).
    """

    theorem: str
    form: str
    operator: str
    T: float
    gains: dict[str, np.ndarray]
    certificate: Any
    solver: tuple[SolverInfo, ...]
    lyapunov: dict[str, Any]
    settings: dict[str, Any]

    @property
    def solve_time(self) -> float:
        """Total wall time of the solves (s), CVXPY compilation included."""
        return float(sum(s.wall_time for s in self.solver))


def model_arrays(A: Any, **named: Any) -> tuple[np.ndarray, ...]:
    """``A`` and the named matrices as 2-D float arrays, checked against n = A's order: B and
    E (n rows), C (n columns). ValueError naming every shape when they do not fit."""
    arrs = {"A": np.atleast_2d(np.asarray(A, dtype=float))}
    arrs.update({k: np.atleast_2d(np.asarray(v, dtype=float)) for k, v in named.items()})
    n = arrs["A"].shape[0]
    ok = arrs["A"].shape == (n, n) and all(
        (v.shape[1] if k.startswith("C") else v.shape[0]) == n
        for k, v in arrs.items() if k != "A")
    if not ok:
        raise ValueError("shapes " + ", ".join(f"{k} {v.shape}" for k, v in arrs.items())
                         + " do not fit")
    return tuple(arrs.values())

