"""lmi.core and lmi.certificate: symmetric assembly, margins, statuses, independent checks."""

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg

from lmi.certificate import delta_radius, error_matrix_52, observer_lmi, state_feedback_lmi
from lmi.core import SYM, block_matrix, negdef, scaled_max_eig, solve, solve_strict, strict_margin
from lmi.exceptions import Infeasible, StructureError


def test_block_matrix_refuses_nonsymmetric_diagonal_block():
    X = cp.Variable((2, 2), symmetric=True)
    A = np.array([[1.0, 2.0], [0.0, 1.0]])
    with pytest.raises(StructureError, match="not symmetric"):
        block_matrix([[X @ A + A @ X, X], [SYM, -X]])  # A X is not Aᵀ X
    M = block_matrix([[X @ A + A.T @ X, X], [SYM, -X]])
    assert M.shape == (4, 4)


def test_block_matrix_refuses_wrong_mirror_and_sizes():
    X = cp.Variable((2, 2), symmetric=True)
    A = np.array([[1.0, 2.0], [0.0, 1.0]])
    with pytest.raises(StructureError, match="transpose"):
        block_matrix([[X, X @ A], [X @ A, -X]])
    with pytest.raises(StructureError, match="shape"):
        block_matrix([[X, np.ones((2, 3))], [SYM, -X]])


def test_margin_must_exceed_solver_tolerance():
    with pytest.raises(ValueError):
        strict_margin("clarabel", 1e-9)
    with pytest.raises(ValueError):
        strict_margin("scs", 1e-6)
    assert strict_margin("clarabel") >= 10 * 1e-8


def test_infeasible_status_is_typed():
    x = cp.Variable((1, 1), symmetric=True)
    prob = cp.Problem(cp.Minimize(0), [negdef(block_matrix([[x]]), 1e-6), x >= 1])
    with pytest.raises(Infeasible):
        solve(prob, "clarabel", "toy", 1e-6)


def test_delta_radius_matches_eigs_of_I_plus_TA():
    rng = np.random.default_rng(1)
    for T in (0.1, 1e-3):
        A = rng.standard_normal((4, 4))
        direct = np.max(np.abs(np.linalg.eigvals(np.eye(4) + T * A)))
        assert delta_radius(A, T) == pytest.approx(direct, rel=1e-12)


def test_numpy_lmis_are_delta_lyapunov_by_schur():
    """Schur complement of the assembled LMIs = the δ-Lyapunov inequality (independent algebra)."""
    rng = np.random.default_rng(2)
    n, m, T, a = 3, 1, 0.05, 0.7
    A, B, K = rng.standard_normal((n, n)), rng.standard_normal((n, m)), rng.standard_normal((m, n))
    X = np.eye(n) + 0.1 * np.diag([1.0, 2.0, 3.0])
    M = state_feedback_lmi(A, B, T, K, X, a)
    AK = A - B @ K
    schur = M[:n, :n] - M[:n, n:] @ np.linalg.solve(M[n:, n:], M[n:, :n])
    assert np.allclose(schur, AK @ X + X @ AK.T + T * AK @ X @ AK.T + a * X)
    C = rng.standard_normal((1, n))
    La = rng.standard_normal((n, 1))
    P = scipy.linalg.expm(0.1 * (lambda S: S + S.T)(rng.standard_normal((n, n))))
    M = observer_lmi(A, C, T, La, P, a)
    Acl = A - La @ C
    schur = M[:n, :n] - M[:n, n:] @ np.linalg.solve(M[n:, n:], M[n:, :n])
    assert np.allclose(schur, Acl.T @ P + P @ Acl + T * Acl.T @ P @ Acl + a * P)


def test_error_matrix_52_from_simulated_errors():
    """A_err reproduces one δ step of plant + observer + FTC law written out independently."""
    rng = np.random.default_rng(3)
    n, m = 2, 1
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    C = rng.standard_normal((1, n))
    K, L, G = rng.standard_normal((m, n)), rng.standard_normal((n, 1)), rng.standard_normal((m, 1))
    x, xf, xh = (rng.standard_normal((n, 1)) for _ in range(3))
    f, fh, u = rng.standard_normal((m, 1)), rng.standard_normal((m, 1)), rng.standard_normal((m, 1))
    uf = K @ (x - xh) + u - fh
    dx = A @ x + B @ u                       # nominal (5-38)
    dxf = A @ xf + B @ uf + B @ f            # faulty (5-39), w = 0
    dxh = A @ xh + B @ uf + B @ fh + L @ (C @ xf - C @ xh)   # (5-40)
    dfh = G @ (C @ xf - C @ xh)
    e = np.vstack([x - xf, xf - xh, f - fh])
    de = np.vstack([dx - dxf, dxf - dxh, -dfh])   # δf = 0
    assert np.allclose(error_matrix_52(A, B, C, K, L, G) @ e, de)


def test_scaled_max_eig_keeps_sign_and_is_congruence_invariant():
    """Jacobi scaling: same inertia as M (Sylvester), independent of a diagonal congruence."""
    rng = np.random.default_rng(7)
    R = rng.standard_normal((5, 5))
    N = -(R @ R.T) - 0.05 * np.eye(5)  # ≺ 0, moderate condition number
    lam = np.linalg.eigvalsh(N).max()
    D = np.diag([1e-5, 1e-2, 1.0, 1e3, 1e6])  # graded: entries of M from ~1e-10 to ~1e12
    M = D @ N @ D
    # same value for N and for the graded M (the scaling only depends on the diagonal)
    assert scaled_max_eig(M) == pytest.approx(scaled_max_eig(N), rel=1e-9, abs=1e-12)
    assert scaled_max_eig(M) < 0 and lam < 0
    Mp = M.copy()
    Mp[2, 2] = -Mp[2, 2]  # one positive diagonal entry: indefinite
    assert scaled_max_eig(Mp) > 0


def test_solve_strict_decides_by_min_lambda_max():
    X = cp.Variable((2, 2), symmetric=True)
    zero_block = block_matrix([[-X, 0], [SYM, np.zeros((1, 1))]])  # a zero diagonal block
    with pytest.raises(Infeasible, match="min λ_max"):
        solve_strict(zero_block, [X >> np.eye(2)], (X,), "clarabel", "toy", 1e-6)
    info = solve_strict(block_matrix([[-X]]), [X >> np.eye(2)], (X,), "clarabel", "toy", 1e-6)
    assert info.status == "optimal" and np.linalg.eigvalsh(-X.value).max() < -1e-6
