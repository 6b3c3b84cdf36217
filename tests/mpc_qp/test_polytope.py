"""mpc_qp.polytope: the Chebyshev ball and the feasibility LP against closed forms and
against scipy's linprog (another interface to another HiGHS build)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from mpc_qp.polytope import chebyshev, feasible_with_equalities


def _box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = lo.size
    return np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([hi, -lo])


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 7), st.integers(0, 2**31 - 1))
def test_chebyshev_of_a_box_is_its_half_width(n: int, seed: int) -> None:
    """A box's inscribed radius is its smallest half-width, its centre inside the box at
    that distance from every face."""
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-3, 1, n)
    hi = lo + rng.uniform(0.1, 4, n)
    A, b = _box(lo, hi)
    ball = chebyshev(A, b)
    r = 0.5 * float((hi - lo).min())
    assert abs(ball.radius - r) <= 1e-9
    assert np.all(A @ ball.center + ball.radius <= b + 1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 6), st.integers(6, 30), st.integers(0, 2**31 - 1))
def test_chebyshev_radius_equals_linprog(n: int, m: int, seed: int) -> None:
    """Random polytopes around the origin (and their shifts out of reach): the same optimal
    radius as scipy's linprog; −inf where the set is empty."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, n))
    A /= np.linalg.norm(A, axis=1)[:, None]
    b = rng.uniform(-0.3, 1.0, m)
    ref = linprog(np.r_[np.zeros(n), -1.0], A_ub=np.hstack([A, np.ones((m, 1))]), b_ub=b,
                  bounds=[(None, None)] * n + [(None, 10.0)], method="highs")
    ball = chebyshev(A, b)
    if ref.status == 0 and ref.x[-1] > 1e-9:
        assert abs(ball.radius - ref.x[-1]) <= 1e-8
        assert np.all(A @ ball.center + ball.radius <= b + 1e-8)
    elif ref.status == 0:
        assert ball.radius <= 1e-8  # no interior
    else:
        assert ball.radius == -np.inf


def test_empty_and_zero_rows() -> None:
    """x ≤ −1 and −x ≤ −1 (x ≥ 1) is empty; a zero row with b < 0 empties any set."""
    assert chebyshev(np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0])).radius <= 0
    assert chebyshev(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([-1.0, 1.0])).radius == -np.inf


def test_feasible_with_equalities() -> None:
    """The unit box cut by x₀ + x₁ = c meets it exactly for |c| ≤ 2; no inequality rows."""
    A, b = _box(-np.ones(2), np.ones(2))
    Aeq = np.array([[1.0, 1.0]])
    for c, want in ((0.0, True), (1.99, True), (2.01, False), (-2.5, False)):
        assert feasible_with_equalities(Aeq, np.array([c]), A, b) is want, c
    assert feasible_with_equalities(Aeq, np.array([3.0]), np.zeros((0, 2)), np.zeros(0))
    both = np.array([[1.0, 1.0], [1.0, 1.0]])
    assert not feasible_with_equalities(both, np.array([0.0, 1.0]), A, b)
