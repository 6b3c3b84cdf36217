"""Small H-polytope helpers for the explicit MPC (LPs with HiGHS, vertices with Qhull).

The LPs (thousands per law, each with a few dozen rows in 5–8 unknowns) go to HiGHS through
its own Python API (``highspy``), which costs about a quarter of ``scipy.optimize.linprog``'s
call overhead on these sizes.

A polytope is {x : A x ≤ b} with A (m, n), b (m,).  Rows are expected normalised
(‖a_i‖₂ = 1) so that slacks and radii are Euclidean distances in the coordinates used
(the explicit MPC works in parameter coordinates scaled to the box [−1, 1]^n).
"""

from __future__ import annotations

from dataclasses import dataclass

import highspy
import numpy as np
from scipy.spatial import HalfspaceIntersection, QhullError

__all__ = ["Chebyshev", "chebyshev", "normalise", "vertices", "feasible_with_equalities"]


@dataclass(frozen=True)
class Chebyshev:
    """Largest inscribed ball: centre (n,) and radius (≤ 0 or −inf: no interior)."""

    center: np.ndarray
    radius: float


def normalise(A: np.ndarray, b: np.ndarray, tiny: float = 1e-12
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows scaled to unit norm; rows with ‖a‖ ≤ tiny are returned as a boolean mask ``zero``.

    Returns (A_n, b_n, zero); a zero row with b < 0 makes the set empty, with b ≥ 0 it is void.
    """
    nrm = np.linalg.norm(A, axis=1)
    zero = nrm <= tiny
    s = np.where(zero, 1.0, nrm)
    return A / s[:, None], b / s, zero


def chebyshev(A: np.ndarray, b: np.ndarray, r_max: float = 10.0) -> Chebyshev:
    """Chebyshev ball of {A x ≤ b} (rows unit norm): max r s.t. A x + r ≤ b, r ≤ r_max.

    Zero rows are handled exactly (b < 0: empty).  Returns radius −inf when the LP fails.
    """
    An, bn, zero = normalise(A, b)
    n = A.shape[1]
    if np.any(bn[zero] < 0):
        return Chebyshev(np.zeros(n), -np.inf)
    An, bn = An[~zero], bn[~zero]
    c = np.zeros(n + 1)
    c[-1] = -1.0
    Aub = np.hstack([An, np.ones((An.shape[0], 1))])
    upper = np.full(n + 1, np.inf)
    upper[-1] = r_max
    x = _lp(c, Aub, bn, np.zeros((0, n + 1)), np.zeros(0), upper)
    if x is None:
        return Chebyshev(np.zeros(n), -np.inf)
    return Chebyshev(x[:n], float(x[-1]))


def vertices(A: np.ndarray, b: np.ndarray, center: np.ndarray, tol: float = 1e-7
             ) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices (nv, n) and the facet rows of {A x ≤ b} (Qhull "qhalf"; rows unit norm).

    ``center`` must be strictly interior.  Qhull is retried with joggled input ("QJ") when it
    reports a precision error.  A row is kept as a facet when at least n vertices lie within
    ``tol`` of it: keeping a redundant row is harmless, dropping a facet is not, hence the
    generous tolerance.  Returns None if Qhull fails or a vertex violates a row by > tol.
    """
    hs = np.hstack([A, -b[:, None]])
    for opts in (None, "QJ"):
        try:
            with np.errstate(divide="ignore", invalid="ignore"):  # rows through the centre
                h = HalfspaceIntersection(hs, np.asarray(center, dtype=float),
                                          qhull_options=opts)
        except (QhullError, ValueError):
            continue
        V = np.asarray(h.intersections)
        if V.ndim != 2 or V.shape[0] <= A.shape[1] or not np.all(np.isfinite(V)):
            continue
        s = V @ A.T - b[None, :]
        if s.max() > tol:
            continue
        keep = np.flatnonzero((s >= -tol).sum(axis=0) >= A.shape[1])
        return V, keep
    return None


def feasible_with_equalities(Aeq: np.ndarray, beq: np.ndarray, Aub: np.ndarray,
                             bub: np.ndarray) -> bool:
    """Is {x : Aeq x = beq, Aub x ≤ bub} non-empty?  (HiGHS LP, zero objective.)"""
    n = Aub.shape[1] if Aub.size else Aeq.shape[1]
    return _lp(np.zeros(n), Aub.reshape(-1, n), bub.reshape(-1), Aeq.reshape(-1, n),
               beq.reshape(-1), np.full(n, np.inf)) is not None


def _lp(c: np.ndarray, Aub: np.ndarray, bub: np.ndarray, Aeq: np.ndarray, beq: np.ndarray,
        upper: np.ndarray) -> np.ndarray | None:
    """min cᵀx s.t. Aub x ≤ bub, Aeq x = beq, x ≤ upper (x otherwise free), by HiGHS.

    Returns the optimal x, or None if HiGHS does not report an optimum (infeasible,
    unbounded or failed).  The rows go to HiGHS dense, row-wise."""
    inf = highspy.kHighsInf
    A = np.vstack([Aub, Aeq]).astype(float)
    nr, nc = A.shape
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = nc, nr
    lp.col_cost_ = np.asarray(c, dtype=float)
    lp.col_lower_ = np.full(nc, -inf)
    lp.col_upper_ = np.where(np.isfinite(upper), upper, inf)
    lp.row_lower_ = np.concatenate([np.full(Aub.shape[0], -inf), beq])
    lp.row_upper_ = np.concatenate([bub, beq]).astype(float)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = np.arange(0, nr * nc + 1, nc, dtype=np.int32)
    lp.a_matrix_.index_ = np.tile(np.arange(nc, dtype=np.int32), nr)
    lp.a_matrix_.value_ = A.reshape(-1)
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.passModel(lp)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.asarray(h.getSolution().col_value, dtype=float)
