"""Chapter 4 condensed MPC (mpc_qp.chapter4): prediction, cost, constraints, closed forms."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from mpc_qp.chapter4 import (
    THESIS_SETTINGS,
    active_set_solution,
    chapter4_mpc,
    pack_p4,
    predict_outputs,
    prediction_matrices,
    thesis_all_active_matrix,
    thesis_constraints,
    unconstrained_solution,
)
from mpc_qp.condensed import q_mpc
from mpc_qp.exceptions import QPParameterError
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import embedded_matrices, solve


def _sbw2(T: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZOH of ẋ = [[-b/J, 0], [1, 0]] x + [H/J, 0]ᵀ u (thesis (3-10)), by one block exponential."""
    Ac = np.array([[-12.8 / 2.55, 0.0], [1.0, 0.0]])
    Bc = np.array([[86.0 / 2.55], [0.0]])
    M = expm(np.block([[Ac, Bc], [np.zeros((1, 3))]]) * T)
    return M[:2, :2], M[:2, 2:], np.array([[0.0, 1.0]])


def _random_model(rng: np.random.Generator, n: int = 3):
    A = rng.normal(size=(n, n))
    A *= 0.95 / max(abs(np.linalg.eigvals(A)))
    return A, rng.normal(size=(n, 1)), rng.normal(size=(1, n))


def _simulate(A, B, C, x0, u_u, d, Np):
    """y(k+1 … k+Np) by stepping x⁺ = A x + B u + d with u held after Nc."""
    x = np.asarray(x0, float).reshape(-1, 1)
    ys = []
    Nc = len(u_u)
    for j in range(Np):
        dj = d if np.ndim(d) == 1 else d[j]
        x = A @ x + B * u_u[min(j, Nc - 1)] + np.asarray(dj, float).reshape(-1, 1)
        ys.append((C @ x).item())
    return np.array(ys)


@pytest.mark.parametrize("Np,Nc", [(20, 4), (8, 8), (6, 1), (12, 5)])
def test_prediction_matches_step_by_step_simulation(Np, Nc):
    rng = np.random.default_rng(Np * 100 + Nc)
    A, B, C = _random_model(rng)
    pred = prediction_matrices(A, B, C, Np, Nc)
    x0, u_u, d = rng.normal(size=3), rng.normal(size=Nc), rng.normal(size=3)
    np.testing.assert_allclose(predict_outputs(pred, x0, u_u, d),
                               _simulate(A, B, C, x0, u_u, d, Np), rtol=1e-12, atol=1e-12)
    d_var = rng.normal(size=(Np, 3))  # a d̂ that varies over the horizon goes through Q
    np.testing.assert_allclose(predict_outputs(pred, x0, u_u, d_var),
                               _simulate(A, B, C, x0, u_u, d_var, Np), rtol=1e-12, atol=1e-12)


def test_g_tilde_is_first_columns_plus_summed_tail():
    """G̃ = G⃖ + G⃗Γ (erratum: the thesis prints a minus): the held input sums the tail columns."""
    A, B, C = _sbw2()
    pred = prediction_matrices(A, B, C, 20, 4)
    np.testing.assert_array_equal(pred.G_tilde[:, :3], pred.G[:, :3])
    np.testing.assert_allclose(pred.G_tilde[:, 3], pred.G[:, 3:].sum(axis=1), rtol=1e-14)
    assert pred.Gamma.shape == (16, 4)
    np.testing.assert_allclose(pred.W[0], (C @ A)[0])  # W starts at CA (erratum)
    np.testing.assert_allclose(pred.G[0, 0], (C @ B).item())


@pytest.mark.parametrize("basis", ["samples", "increments"])
@pytest.mark.parametrize("reference", ["constant", "preview"])
def test_cost_equals_simulated_objective(basis, reference):
    rng = np.random.default_rng(7)
    A, B, C = _random_model(rng)
    Np, Nc, lam = 15, 4, 0.7
    qp = chapter4_mpc(A, B, C, MPCSettings(Ny=Np, Nu=Nc - 1, lam=lam), basis=basis,
                      reference=reference)
    x0, d, u_prev = rng.normal(size=3), rng.normal(size=3), 0.3
    r = rng.normal() if reference == "constant" else rng.normal(size=Np)
    p = pack_p4(qp, x0, u_prev, d, r)
    for _ in range(5):
        z = rng.normal(size=(Nc, 1))
        u_u = qp.u_sequence(z, p)[:, 0]
        y = _simulate(A, B, C, x0, u_u, d, Np)
        du = np.diff(np.concatenate([[u_prev], u_u]))
        J = np.sum((y - r) ** 2) + lam * np.sum(du**2)
        assert qp.cost(z, p) == pytest.approx(J, rel=1e-10, abs=1e-10)
        np.testing.assert_allclose(qp.du_sequence(z, p)[:, 0], du, atol=1e-12)
    assert qp.u_from_z(z, p) == pytest.approx(u_u[0])


def test_constraint_rows_match_thesis_form_and_box_limits():
    rng = np.random.default_rng(3)
    A, B, C = _sbw2()
    qp = chapter4_mpc(A, B, C, THESIS_SETTINGS)
    p = pack_p4(qp, [0.1, 0.02], 4.9, [0.0, 0.0], 0.05)
    M, gam = thesis_constraints(4, 4.9, -5.0, 5.0, -0.2, 0.2)
    for _ in range(200):
        z = rng.uniform(4.5, 5.3, size=(4, 1))
        ours = bool(np.all(qp.A_in @ z <= qp.b(p) + 1e-12))
        du = qp.du_sequence(z, p)
        thesis = bool(np.all(M @ du <= gam + 1e-12))
        box = bool(np.all(np.abs(z) <= 5.0 + 1e-12) and np.all(np.abs(du) <= 0.2 + 1e-12))
        assert ours == thesis == box


def test_same_problem_as_q_mpc_without_disturbance():
    """With d̂ = 0 and r constant the Chapter 4 QP is the project's q-MPC (Ny = Np, Nu = Nc−1)."""
    A, B, C = _sbw2()
    ours = chapter4_mpc(A, B, C, MPCSettings(Ny=20, Nu=3), basis="increments")
    ref = q_mpc(A, B, C, B, MPCSettings(Ny=20, Nu=3), basis="increments")
    np.testing.assert_allclose(ours.H, ref.H, rtol=1e-12)
    np.testing.assert_allclose(ours.F[:, :3], ref.F[:, :3], rtol=1e-12, atol=1e-12)  # x, u_prev
    np.testing.assert_allclose(ours.F[:, 5], ref.F[:, 3], rtol=1e-12)  # r
    np.testing.assert_allclose(ours.A_in, ref.A_in)


@pytest.mark.parametrize("solver", ["clarabel", "daqp", "osqp"])
def test_unconstrained_solution_when_no_constraint_binds(solver):
    A, B, C = _sbw2()
    qp = chapter4_mpc(A, B, C, THESIS_SETTINGS)
    p = pack_p4(qp, [0.0, 0.0], 0.0, [0.0, 0.0], 0.002)
    z0 = unconstrained_solution(qp, p)
    assert qp.violation(z0, p) < 0
    sol = solve(qp, p, solver, tol=1e-10)
    np.testing.assert_allclose(sol.z, z0, atol=1e-5)


def test_constrained_solution_respects_limits_and_active_set_closed_form():
    A, B, C = _sbw2()
    qp = chapter4_mpc(A, B, C, THESIS_SETTINGS)
    p = pack_p4(qp, [0.0, 0.0], 4.9, [0.0, 0.0], 0.5)  # large step: Δu and u limits bind
    sol = solve(qp, p, "clarabel", tol=1e-11)
    assert np.all(np.abs(sol.u_sequence) <= 5.0 + 1e-7)
    assert np.all(np.abs(sol.du_sequence) <= 0.2 + 1e-7)
    slack = (qp.b(p) - qp.A_in @ sol.z)[:, 0]
    active = np.flatnonzero(slack < 1e-7)
    assert active.size >= 1
    z, lam = active_set_solution(qp, p, active)
    np.testing.assert_allclose(z, sol.z, atol=1e-6)
    assert np.all(lam >= -1e-8)
    assert qp.violation(z, p) <= 1e-9


def test_thesis_closed_form_matrix_is_singular():
    """(4-42) inverts M D 𝓗⁻¹ (MD)ᵀ with all 4Nc rows: its rank is Nc (erratum E4-04)."""
    A, B, C = _sbw2()
    qp = chapter4_mpc(A, B, C, THESIS_SETTINGS)
    K = thesis_all_active_matrix(qp)
    assert K.shape == (16, 16)
    assert np.linalg.matrix_rank(K) == 4


def test_reconfigured_model_scales_the_input_columns():
    A, B, C = _sbw2()
    p1 = prediction_matrices(A, B, C, 20, 4)
    p2 = prediction_matrices(A, 0.5 * B, C, 20, 4)  # Ω = (1 + γ̂) G with γ̂ = −0.5 (4-48)
    np.testing.assert_allclose(p2.G_tilde, 0.5 * p1.G_tilde, rtol=1e-14)
    np.testing.assert_array_equal(p2.W, p1.W)
    np.testing.assert_array_equal(p2.Q_hold, p1.Q_hold)


def test_output_rows_bound_the_prediction():
    A, B, C = _sbw2()
    qp = chapter4_mpc(A, B, C, replace(THESIS_SETTINGS, y_max=0.05))
    assert len(qp.row_labels) == 16 + 40 and qp.row_labels[-1] == "y_min[20]"
    p = pack_p4(qp, [0.0, 0.04], 0.0, [0.0, 0.0], 0.3)
    sol = solve(qp, p, "clarabel")
    pred = prediction_matrices(A, B, C, 20, 4)
    y = predict_outputs(pred, [0.0, 0.04], sol.u_sequence[:, 0], [0.0, 0.0])
    assert np.max(y) <= 0.05 + 1e-6


def test_embedded_method_runs_on_the_chapter4_qp():
    A, B, C = _sbw2()
    qp = chapter4_mpc(A, B, C, THESIS_SETTINGS, basis="increments")
    data = embedded_matrices(qp, iters=200)
    p = pack_p4(qp, [0.0, 0.0], 0.0, [0.0, 0.0], 0.2)
    ref = solve(qp, p, "clarabel")
    emb = solve(qp, p, "embedded", embedded=data)
    assert emb.u == pytest.approx(ref.u, abs=1e-4)


@pytest.mark.parametrize("make", [
    lambda A, B, C: chapter4_mpc(A, B, C, MPCSettings(Ny=3, Nu=3)),
    lambda A, B, C: chapter4_mpc(A, B, C, MPCSettings(Ny=0)),
    lambda A, B, C: chapter4_mpc(A, B, C, basis="raw"),
    lambda A, B, C: chapter4_mpc(A, B, C, reference="ramp"),
    lambda A, B, C: chapter4_mpc(A, B, C, MPCSettings(u_max=-1.0)),
    lambda A, B, C: chapter4_mpc(A, B, C, MPCSettings(lam=-1.0)),
    lambda A, B, C: prediction_matrices(A, B, C, 3, 4)])
def test_bad_arguments_raise(make):
    A, B, C = _sbw2()
    with pytest.raises(QPParameterError):
        make(A, B, C)


def test_mimo_and_bad_p_rejected():
    A, B, C = _sbw2()
    with pytest.raises(QPParameterError):
        prediction_matrices(A, np.hstack([B, B]), C)
    qp = chapter4_mpc(A, B, C)
    with pytest.raises(QPParameterError):
        pack_p4(qp, [0.0, 0.0], 0.0, [0.0], 0.0)
    with pytest.raises(QPParameterError):
        pack_p4(qp, [0.0, np.nan], 0.0, [0.0, 0.0], 0.0)
