"""Small H-polytope helpers for the explicit MPC (LPs with HiGHS, vertices with Qhull).

A polytope is {x : A x ≤ b} with A (m, n), b (m,).  Rows are expected normalised
(‖a_i‖₂ = 1) so that slacks and radii are Euclidean distances in the coordinates used
(the explicit MPC works in parameter coordinates scaled to the box [−1, 1]^n).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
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
    bounds = [(None, None)] * n + [(None, r_max)]
    res = linprog(c, A_ub=Aub, b_ub=bn, bounds=bounds, method="highs")
    if res.status != 0:
        return Chebyshev(np.zeros(n), -np.inf)
    return Chebyshev(np.asarray(res.x[:n]), float(res.x[-1]))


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
    res = linprog(np.zeros(n), A_ub=Aub if Aub.size else None, b_ub=bub if Aub.size else None,
                  A_eq=Aeq if Aeq.size else None, b_eq=beq if Aeq.size else None,
                  bounds=[(None, None)] * n, method="highs")
    return res.status == 0
