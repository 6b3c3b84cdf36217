"""codegen.laws and codegen.linearize on fixture programs built here (no sbw_design).

References: the unconstrained move against Clarabel where no constraint is active, the
prediction law against the unconstrained law, the Jacobian against central finite differences
of the float evaluator, and the closed-loop matrix against an explicit block formula.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sl

from codegen.floateval import FloatController
from codegen.laws import prediction_law, prediction_matrices, unconstrained_law
from codegen.linearize import closed_loop_matrix, controller_jacobian, read_gains
from codegen.program import Affine, Input, Integrate, Program, QPSolve, State
from mpc_qp.condensed import binomial_matrix, delta_mpc
from mpc_qp.settings import MPCSettings

T = 0.01
A = np.array([[-12.8 / 2.55, 0.0], [1.0, 0.0]])
B = np.array([[86 / 2.55], [0.0]])
C = np.array([[0.0, 1.0]])


def _delta_model(T: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH δ-model from one block exponential (independent of the product's c2delta)."""
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2:] = A * T, B * T
    E = sl.expm(M)
    return (E[:2, :2] - np.eye(2)) / T, E[:2, 2:] / T


def _observer_mpc() -> tuple[Program, object, np.ndarray, np.ndarray]:
    """δ observer x̂ ← x̂ + T(A x̂ + B u + L e) feeding a δ-MPC on p = [x̂; u_prev; r; f̂]."""
    Ad, Bd = _delta_model(T)
    qp = delta_mpc(Ad, Bd, C, Bd, T, MPCSettings(Ny=10, Nu=3))
    L = np.array([[40.0], [25.0]])
    n_p = qp.np_
    P = np.zeros((n_p, 2))
    P[:2] = np.eye(2)
    Pu, Pr = np.zeros((n_p, 1)), np.zeros((n_p, 1))
    Pu[2, 0], Pr[3, 0] = 1.0, 1.0
    ops = (Affine("e", ((np.eye(1), "y"), (-C, "xh"))),
           Affine("p", ((P, "xh"), (Pu, "u_prev"), (Pr, "r"))),
           QPSolve("u", "p", qp, hold="u_prev"),
           Affine("dxh", ((Ad, "xh"), (Bd, "u"), (L, "e"))),
           Integrate("xh", "dxh", T),
           Affine("u_prev", ((np.eye(1), "u"),)))
    prog = Program((Input("y", 1, 1.0), Input("r", 1, 1.0)),
                   (State("xh", np.zeros((2, 1))), State("u_prev", np.zeros((1, 1)), 2.5)),
                   ops, ("u",), T, "delta", meta={"gain_terms": {"L": ("dxh", "e", 1.0, 0.0)}})
    return prog, qp, Ad, Bd


def test_unconstrained_law_equals_qp_where_no_constraint_binds() -> None:
    prog, qp, _, _ = _observer_mpc()
    law = unconstrained_law(prog)
    assert not any(isinstance(op, QPSolve) for op in law.ops)
    a, b = FloatController(prog, qp_solver="clarabel"), FloatController(law)
    rng = np.random.default_rng(1)
    for _ in range(30):  # small signals: |u|, |Δu| well inside 2.5 V, 0.2 V
        y, r = rng.uniform(-1e-3, 1e-3, size=2)
        ua, ub = float(a.step(y, r)[0, 0]), float(b.step(y, r)[0, 0])
        assert abs(ua - ub) <= 1e-7


def test_prediction_law_equals_unconstrained_law() -> None:
    prog, qp, Ad, Bd = _observer_mpc()
    W, K, Ke = prediction_matrices(qp, Ad, C, {"f_hat": Bd}, "delta")
    assert np.allclose(binomial_matrix(qp.Ny, T) @ W, qp.pred.Cc, atol=1e-12)
    a = FloatController(unconstrained_law(prog))
    b = FloatController(prediction_law(prog, Ad, C, {"f_hat": Bd}))
    for y, r in ((0.01, 0.02), (-0.2, 0.1), (0.5, -0.5)):
        assert abs(float(a.step(y, r)[0, 0]) - float(b.step(y, r)[0, 0])) <= 1e-9


def test_jacobian_matches_finite_differences() -> None:
    prog, *_ = _observer_mpc()
    law = unconstrained_law(prog)
    S, U, names = controller_jacobian(law, None)
    assert names == ["xh", "u_prev", "y", "r"]
    h = 1e-7  # inside every clamp around the origin

    def step(z: np.ndarray) -> tuple[np.ndarray, float]:
        start = replace(law, states=(State("xh", z[:2].reshape(2, 1)),
                                     State("u_prev", z[2:3].reshape(1, 1), 2.5)))
        fc = FloatController(start)
        u = float(fc.step(z[3], z[4])[0, 0])
        return np.concatenate([fc.value("xh").ravel(), fc.value("u_prev").ravel()]), u

    for j in range(5):
        e = np.zeros(5)
        e[j] = h
        (sp, up), (sm, um) = step(e), step(-e)
        np.testing.assert_allclose((sp - sm) / (2 * h), S[:, j], rtol=1e-5, atol=1e-6)
        assert abs((up - um) / (2 * h) - U[0, j]) <= 1e-5 * max(1.0, abs(U[0, j]))


def test_closed_loop_matrix_block_formula_and_read_gains() -> None:
    prog, *_ = _observer_mpc()
    law = unconstrained_law(prog)
    Ad, Bd = _delta_model(T)
    Aq, Bq = np.eye(2) + T * Ad, T * Bd
    S, U, _ = controller_jacobian(law, None)
    Ss, Sy, Us, Uy = S[:, :3], S[:, 3:4], U[:, :3], U[:, 3:4]
    want = np.block([[Aq + Bq @ Uy @ C, Bq @ Us], [Sy @ C, Ss]])
    np.testing.assert_allclose(closed_loop_matrix(law, Aq, Bq, C), want, rtol=1e-12, atol=1e-12)
    assert read_gains(law)["L"] == pytest.approx(np.array([[40.0], [25.0]]))
