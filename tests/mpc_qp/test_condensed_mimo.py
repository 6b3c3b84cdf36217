"""Condensed δ-/q-/classic MPC and minimax on 2-input 2-output plants.

Independent reference: the plant is discretised here with scipy's expm and the MPC is re-posed in
CVXPY by simulating the shift model forward sample by sample (inputs held after t_{k+Nu}),
with one limit per input on u and Δu.
"""

from __future__ import annotations

from itertools import product

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg as sl

from mpc_qp.condensed import classic_mpc, delta_mpc, pack_p, q_mpc
from mpc_qp.exceptions import QPParameterError
from mpc_qp.minimax import minimax_problem, nominal, worst_case, worst_cost
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import solve

T = 0.01
SET = MPCSettings(Ny=12, Nu=3, lam=0.5, u_max=(2.5, 1.0), du_max=(0.2, 0.05))


def _plant():
    """Two motors driving one rack (rate, angle), a second output measuring the motor-2 shaft
    through a compliance, plus one load input; continuous A, B (4×2), C (2×4), E = B, Bt."""
    A = np.array([[-5.0, -30.0, 2.0, 0.0],
                  [1.0, 0.0, 0.0, 0.0],
                  [4.0, 0.0, -40.0, -300.0],
                  [0.0, 0.0, 1.0, 0.0]])
    B = np.array([[30.0, 0.0], [0.0, 0.0], [0.0, 60.0], [0.0, 0.0]])
    C = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.3, 0.0, 1.0]])
    Bt = np.array([[-0.4], [0.0], [0.0], [0.0]])
    return A, B, C, B.copy(), Bt


def _zoh(A, ins, T):
    n, k = A.shape[0], ins.shape[1]
    M = sl.expm(np.block([[A, ins], [np.zeros((k, n + k))]]) * T)
    return M[:n, :n], M[:n, n:]


def _delta(A, B, C, E, Bt):
    Aq, G = _zoh(A, np.hstack([B, E, Bt]), T)
    n, m = B.shape
    Ad = (Aq - np.eye(n)) / T
    return Ad, G[:, :m] / T, C, G[:, m:2 * m] / T, G[:, 2 * m:] / T, Aq, G


def _cvx(Aq, Bq, Eq, Btq, C, s: MPCSettings, x0, u_prev, r, f, tau):
    """min Σ_j ‖C x_j − r‖² + λ Σ_j ‖Δu_j‖² by forward simulation; returns (u0, J, U)."""
    m = Bq.shape[1]
    U = cp.Variable((s.Nu + 1, m))
    x = x0
    J = 0
    for j in range(s.Ny + 1):
        J = J + cp.sum_squares(C @ x - r)
        uj = U[min(j, s.Nu)]
        if j < s.Ny:
            x = Aq @ x + Bq @ uj + Eq @ f + Btq @ tau
    prev = u_prev
    cons = []
    for j in range(s.Nu + 1):
        du = U[j] - prev
        J = J + s.lam * cp.sum_squares(du)
        cons += [U[j] <= np.array(s.u_max), U[j] >= np.array(s.u_min),
                 du <= np.array(s.du_max), du >= np.array(s.du_min)]
        prev = U[j]
    prob = cp.Problem(cp.Minimize(J), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal"
    return U.value[0], prob.value, U.value


def _params(rng, active: bool):
    x0 = rng.normal(size=4) * (0.5 if active else 0.01)
    u_prev = rng.uniform(-0.9, 0.9, size=2) if active else rng.uniform(-0.01, 0.01, size=2)
    r = rng.uniform(-0.5, 0.5, size=2) if active else rng.uniform(-1e-3, 1e-3, size=2)
    f = rng.uniform(-0.1, 0.1, size=2)
    tau = rng.uniform(-1.0, 1.0, size=1)
    return x0, u_prev, r, f, tau


@pytest.fixture(scope="module")
def model():
    A, B, C, E, Bt = _plant()
    Ad, Bd, Cd, Ed, Btd, Aq, G = _delta(A, B, C, E, Bt)
    m = B.shape[1]
    qps = {
        "delta": delta_mpc(Ad, Bd, Cd, Ed, T, SET, Bt=Btd),
        "delta-samples": delta_mpc(Ad, Bd, Cd, Ed, T, SET, Bt=Btd, basis="samples"),
        "q": q_mpc(Aq, G[:, :m], C, G[:, m:2 * m], SET, T=T, Bt=G[:, 2 * m:]),
        "classic": classic_mpc(Ad, Bd, Cd, T, SET, Ed=Ed, Bt=Btd),
    }
    return Aq, G, C, qps


def test_layout_sized_from_the_plant(model):
    _, _, _, qps = model
    qp = qps["delta"]
    assert [(n, b - a) for n, a, b in qp.p_layout] == [
        ("x", 4), ("u_prev", 2), ("r", 2), ("f_hat", 2), ("tau_a", 1)]
    assert qp.nz == 2 * (SET.Nu + 1) and qp.m == 2 and qp.n_out == 2
    assert qp.nc == 4 * 2 * (SET.Nu + 1)
    with pytest.raises(QPParameterError, match="u_prev has 3 entries"):
        pack_p(qp, np.zeros(4), [0, 0, 0], [0, 0])
    # a scalar is broadcast to its slice
    p = pack_p(qp, np.zeros(4), 0.1, 0.2, 0.0, 0.5)
    np.testing.assert_array_equal(p[4:8, 0], [0.1, 0.1, 0.2, 0.2])


@pytest.mark.parametrize("active", [False, True])
@pytest.mark.parametrize("name", ["delta", "delta-samples", "q", "classic"])
def test_mimo_qp_equals_cvxpy(model, name, active):
    Aq, G, C, qps = model
    qp = qps[name]
    m = 2
    Bq, Eq, Btq = G[:, :m], G[:, m:2 * m], G[:, 2 * m:]
    rng = np.random.default_rng(7 if active else 3)
    n_bind = 0
    for _ in range(4):
        x0, u_prev, r, f, tau = _params(rng, active)
        f_ref = np.zeros(2) if name == "classic" else f
        u0, Jref, Uref = _cvx(Aq, Bq, Eq, Btq, C, SET, x0, u_prev, r, f_ref, tau)
        p = pack_p(qp, x0, u_prev, r, f, tau)
        sol = solve(qp, p, "clarabel")
        np.testing.assert_allclose(sol.u, u0, atol=2e-5)
        np.testing.assert_allclose(sol.u_sequence, Uref, atol=2e-5)
        assert sol.u_sequence.shape == (SET.Nu + 1, 2)
        assert sol.cost == pytest.approx(Jref, rel=1e-5, abs=1e-8)
        # per-input limits hold, and in the active set some bind
        assert np.all(np.abs(sol.u_sequence) <= np.array(SET.u_max) + 1e-7)
        assert np.all(np.abs(sol.du_sequence) <= np.array(SET.du_max) + 1e-7)
        n_bind += int(np.any(np.isclose(np.abs(sol.du_sequence), SET.du_max, atol=1e-6)))
    if active:
        assert n_bind >= 2


def test_siso_limit_vector_of_length_one_is_a_scalar():
    s = MPCSettings(u_max=[2.5], du_max=(0.2,))
    assert s.u_max == 2.5 and s.du_max == 0.2 and s.u_min == -2.5


def test_limit_vector_of_wrong_size_is_refused(model):
    Aq, G, C, _ = model
    with pytest.raises(Exception, match="u_max"):
        q_mpc(Aq, G[:, :2], C, None, MPCSettings(u_max=(1.0, 2.0, 3.0)))


def _minimax(w_max=0.3):
    A, B, C, E, Bt = _plant()
    Ad, Bd, Cd, Ed, Btd, Aq, G = _delta(A, B, C, E, Bt)
    s = MPCSettings(Ny=4, Nu=1, lam=0.5, u_max=(2.5, 1.0), du_max=(0.2, 0.05))
    return minimax_problem(Ad, Bd, Cd, Btd, T, s, w_max=w_max, Ed=Ed), Aq, G, C, s


def _sim_worst(Aq, G, C, s, U, x0, u_prev, r, f, w_max):
    """Independent worst case: simulate every vertex disturbance sequence w ∈ {±w_max}^Ny."""
    m = 2
    U = U.reshape(s.Nu + 1, m)
    best = -np.inf
    du = np.diff(np.vstack([u_prev, U]), axis=0)
    Jdu = s.lam * float(np.sum(du ** 2))
    for v in product([-1.0, 1.0], repeat=s.Ny):
        x, J = x0.copy(), 0.0
        for j in range(s.Ny + 1):
            J += float(np.sum((C @ x - r) ** 2))
            if j < s.Ny:
                x = Aq @ x + G[:, :m] @ U[min(j, s.Nu)] + G[:, m:2 * m] @ f \
                    + G[:, 2 * m:] @ np.array([v[j] * w_max])
        best = max(best, J)
    return best + Jdu


def test_mimo_minimax_against_simulated_vertices():
    mp, Aq, G, C, s = _minimax()
    rng = np.random.default_rng(11)
    x0, u_prev, r, f, _ = _params(rng, True)
    p = pack_p(mp.qp, x0, u_prev, r, f)
    nom = nominal(mp, p)
    assert nom.U.shape == (2 * (s.Nu + 1), 1) and nom.u.shape == (2,)
    Jw_nom, _ = worst_cost(mp, nom.U, p)
    assert Jw_nom == pytest.approx(_sim_worst(Aq, G, C, s, nom.U, x0, u_prev, r, f, 0.3),
                                   rel=1e-9)
    wc = worst_case(mp, p)
    wv = worst_case(mp, p, method="vertex")
    assert wc.cost == pytest.approx(wv.cost, rel=1e-5)
    assert wc.cost == pytest.approx(_sim_worst(Aq, G, C, s, wc.U, x0, u_prev, r, f, 0.3),
                                    rel=1e-6)
    assert wc.cost <= Jw_nom * (1 + 1e-7)
    Us = wc.U.reshape(s.Nu + 1, 2)
    assert np.all(np.abs(Us) <= np.array(s.u_max) + 1e-7)
    assert np.all(np.abs(np.diff(np.vstack([u_prev, Us]), axis=0))
                  <= np.array(s.du_max) + 1e-7)


def test_embedded_method_clamps_per_input_and_converges(model):
    """The embedded dual fast gradient method on the 2×2 QP: its move lies inside each input's
    own limits and converges to the reference solution (many iterations)."""
    from mpc_qp.solvers import embedded_matrices, embedded_solve

    _, _, _, qps = model
    qp = qps["delta"]
    data = embedded_matrices(qp, 3000)
    assert data.m == 2 and data.Ku_p.shape == (2, qp.np_)
    rng = np.random.default_rng(5)
    for _ in range(3):
        x0, u_prev, r, f, tau = _params(rng, True)
        p = pack_p(qp, x0, u_prev, r, f, tau)
        u = embedded_solve(data, p)
        ref = solve(qp, p, "clarabel").u
        assert u.shape == (2,)
        np.testing.assert_allclose(u, ref, atol=1e-4)
        assert np.all(np.abs(u - u_prev) <= np.array(SET.du_max) + 1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_plants_delta_and_q_equal_cvxpy(seed):
    """Random 3-state 2-input 2-output plants (stable or not, seeded): δ-MPC (scaled basis)
    and q-MPC (increments) both equal the CVXPY forward simulation, one limit per input."""
    rng = np.random.default_rng(100 + seed)
    n = 3
    A = rng.normal(size=(n, n)) * 3.0
    B = rng.normal(size=(n, 2)) * 5.0
    C = rng.normal(size=(2, n))
    E = rng.normal(size=(n, 1))  # one fault column: f̂ has one entry
    Aq, G = _zoh(A, np.hstack([B, E]), T)
    Ad, Bd, Ed = (Aq - np.eye(n)) / T, G[:, :2] / T, G[:, 2:] / T
    s = MPCSettings(Ny=10, Nu=2, lam=0.3, u_max=(1.0, 0.5), du_max=(0.1, 0.3))
    qd = delta_mpc(Ad, Bd, C, Ed, T, s)
    qq = q_mpc(Aq, G[:, :2], C, G[:, 2:], s, T=T)
    assert qd.slice_of("f_hat").stop - qd.slice_of("f_hat").start == 1
    x0, u_prev = rng.normal(size=n) * 0.3, rng.uniform(-0.3, 0.3, size=2)
    r, f = rng.uniform(-1, 1, size=2), rng.uniform(-0.2, 0.2, size=1)
    u0, Jref, Uref = _cvx(Aq, G[:, :2], G[:, 2:], np.zeros((n, 1)), C, s, x0, u_prev, r, f,
                          np.zeros(1))
    for qp in (qd, qq):
        sol = solve(qp, pack_p(qp, x0, u_prev, r, f), "clarabel")
        np.testing.assert_allclose(sol.u_sequence, Uref, atol=5e-5)
        assert sol.cost == pytest.approx(Jref, rel=1e-5, abs=1e-8)
