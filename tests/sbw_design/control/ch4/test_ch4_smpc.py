"""Sliding-mode predictive control (thesis §4.4): SMC matrices, prediction, QP, closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_qp.solvers import solve
from sbw_design.control.ch4.atskf import one_step_disturbance
from sbw_design.control.ch4.pso import SwarmSettings, minimize
from sbw_design.control.ch4.smpc import (
    SMPC,
    SMPCSettings,
    equivalent_control,
    gain_margin,
    penalty_objective,
    smc_eigenvalues,
    smc_matrices,
    smpc_prediction,
    smpc_qp,
)
from sbw_design.errors import InputError
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import sbw2
from sbw_design.sim.closedloop import simulate_loop
from sbw_design.sim.faults import scenario
from sbw_design.sim.metrics import mae
from sbw_design.thesis.load import settings as thesis_settings

PLANT = sbw2()


def _q(T: float = 0.01):
    q = c2delta(PLANT, T).shift()
    return q.A, q.B, q.C


@pytest.mark.parametrize("T,lam2", [(0.001, -0.99833), (0.01, -0.98341), (0.1, -0.84619)])
def test_smc_eigenvalues_listed_by_the_extraction(T, lam2):
    """eig U = {G/(G+K_I) = 1/3, tr A − CAB/CB}, eig V = {1, 0} (G = 10, K_I = 20)."""
    A, B, C = _q(T)
    eU, eV = smc_eigenvalues(A, B, C, 10.0, 20.0)
    assert eU[0] == pytest.approx(1 / 3, abs=1e-9)
    assert eU[1].real == pytest.approx(lam2, abs=5e-6)
    assert eU[1].real == pytest.approx(np.trace(A) - (C @ A @ B).item() / (C @ B).item())
    np.testing.assert_allclose(np.real(eV), [1.0, 0.0], atol=1e-12)


def test_closed_form_of_U_and_independence_of_F_hat():
    """U = A − B(CB)⁻¹CA + (G/Ω) B(CB)⁻¹C (the sign the thesis prints is wrong, E4-11)."""
    A, B, C = _q()
    U, _ = smc_matrices(A, B, C, 10.0, 20.0, F_hat=1.0)
    cb = (C @ B).item()
    np.testing.assert_allclose(U, A - B @ (C @ A) / cb + (10 / 30) * B @ C / cb, atol=1e-12)
    U2, V2 = smc_matrices(A, B, C, 10.0, 20.0, F_hat=0.6)
    np.testing.assert_allclose(U2, U, atol=1e-12)


def test_thesis_gains_come_from_the_settings():
    th = thesis_settings("4.4")
    s = SMPCSettings()
    assert (s.G, s.K_I, s.Np, s.Nc, s.up_max, s.dup_max) == (th.other["G"], th.other["K_I"],
                                                              th.Ny, th.Nu, th.u_max, th.du_max)


def _closed_loop_surface(U_p, F=0.7, reaching="increment", steps=None):
    """Simulate x⁺ = A x + B F u + d with u = u_eq + u_p (u_p held after Nc), constant d and r."""
    A, B, C = _q()
    G, K = 10.0, 20.0
    d = np.array([0.002, 1e-5])
    r = 0.05
    x_prev, u_prev = np.zeros(2), 0.0
    x = A @ x_prev + d  # first step with u = 0 so that d̂ = d from then on
    psi, s_list, e_list = 0.0, [], []
    for j in range(steps or len(U_p) + 16):
        e = (C @ x).item() - r
        psi += e
        s = G * e + K * psi
        s_list.append(s)
        e_list.append(e)
        d_hat = one_step_disturbance(A, B, x, x_prev, u_prev, F)
        u = equivalent_control(A, B, C, G, K, x, d_hat, psi, s, r, F, reaching)
        u += U_p[min(j, len(U_p) - 1)] if len(U_p) else 0.0
        x_prev, u_prev = x, u
        x = A @ x + B[:, 0] * F * u + d
    return np.array(s_list), np.array(e_list)


def test_equivalent_control_holds_the_surface_and_contracts_the_error():
    s, e = _closed_loop_surface([], steps=12)
    np.testing.assert_allclose(s[1:], s[0], rtol=1e-9)  # Δs = 0 reading
    np.testing.assert_allclose(e[2:] / e[1:-1], 1 / 3, rtol=1e-6)  # e(k+1) = (G/Ω) e(k)
    s_lit, _ = _closed_loop_surface([], reaching="literal", steps=6)
    np.testing.assert_allclose(s_lit[1:], 0.0, atol=1e-9)  # printed (4-60): s(k+1) = 0


def test_prediction_matrices_match_the_simulated_surface():
    """(4-66)/(4-67): S = Λ s(k) + Φ U_p (ζ = 0 for a constant d), u_p held after Nc."""
    U_p = np.array([0.3, -0.1, 0.05, 0.2])
    F = 0.7
    s, _ = _closed_loop_surface(U_p, F=F, steps=21)
    A, B, C = _q()
    pred = smpc_prediction(A, B, C, 10.0, 20.0, F, Np=20, Nc=4)
    np.testing.assert_allclose(pred.Lam[:, 0] * s[0] + pred.Phi @ U_p, s[1:], rtol=1e-9,
                               atol=1e-12)
    assert pred.Phi[19, 3] == pytest.approx(17 * pred.gain)  # (j − m + 1) ΩCBF̂ at j = p


def test_qp_cost_and_limits():
    A, B, C = _q()
    pred = smpc_prediction(A, B, C, 10.0, 20.0, 0.8, 20, 4)
    qp = smpc_qp(pred, lam=0.5, up_max=2.5, dup_max=0.2)
    rng = np.random.default_rng(0)
    p = np.array([0.4, 2.4, 0.01])
    for _ in range(5):
        z = rng.uniform(-0.2, 0.2, size=4)
        Up = 2.4 + np.cumsum(z)
        S = pred.Lam[:, 0] * 0.4 + pred.Phi @ Up + 0.01 * np.arange(1, 21)
        assert qp.cost(z, p) == pytest.approx(S @ S + 0.5 * z @ z, rel=1e-10)
        feasible = bool(np.all(np.abs(Up) <= 2.5) and np.all(np.abs(z) <= 0.2))
        assert (qp.violation(z, p) <= 1e-12) == feasible
    sol = solve(qp, p, "clarabel")
    assert np.all(np.abs(sol.u_sequence) <= 2.5 + 1e-7)


@pytest.mark.parametrize("method", ["cpso", "pso", "hclpso"])
def test_swarm_on_the_penalty_form_approaches_the_qp_optimum(method):
    A, B, C = _q()
    qp = smpc_qp(smpc_prediction(A, B, C, 10.0, 20.0, 1.0, 20, 4))
    p = np.array([-1.5, 2.3, 0.0])  # the u_p ≤ 2.5 limit binds
    opt = solve(qp, p, "clarabel", tol=1e-11)
    assert np.max(opt.u_sequence) == pytest.approx(2.5, abs=1e-6)
    f = penalty_objective(qp, p, 1e6)
    z = opt.z[:, 0]
    assert f(z[None, :])[0] == pytest.approx(opt.cost, rel=1e-9)
    bad = z + 0.05
    viol = np.sum(np.maximum(0.0, qp.A_in @ bad - qp.b(p)[:, 0]))
    assert viol > 0.1  # infeasible points pay δ·violation
    assert f(bad[None, :])[0] == pytest.approx(qp.cost(bad, p) + 1e6 * viol, rel=1e-12)
    res = minimize(method, f, -0.2 * np.ones(4), 0.2 * np.ones(4), np.random.default_rng(1),
                   SwarmSettings(iterations=300))
    assert res.f - opt.cost <= 1e-3 * opt.cost
    assert qp.violation(res.x, p) <= 1e-6


def test_gain_margin_of_the_thesis_design_is_tiny():
    """u_eq cancels the sampling zero (eig U ≈ −0.983): an actuator 0.6 % stronger than the
    model (F/F̂ > κ_crit) makes U unstable."""
    A, B, C = _q()
    k = gain_margin(A, B, C, 10.0, 20.0)
    assert 1.004 < k < 1.008
    A1, B1, C1 = _q(0.1)
    assert gain_margin(A1, B1, C1, 10.0, 20.0) > 1.05


@pytest.fixture(scope="module")
def cpso_runs():
    sc = scenario("f1", "4.4")  # F = 0.6 on [3, 7] s, τ_d = 16 sin t
    s = SMPCSettings(optimizer="cpso", swarm=SwarmSettings(iterations=15))
    a = SMPC(PLANT, 0.01, s, rng=np.random.default_rng(5))
    b = SMPC(PLANT, 0.01, s, rng=np.random.default_rng(5))
    c = SMPC(PLANT, 0.01, s, rng=np.random.default_rng(6))
    ra, rb, rc = (simulate_loop(PLANT, x, sc, duration=4.0) for x in (a, b, c))
    return a, ra, rb, rc


def test_seeded_closed_loop_is_reproducible(cpso_runs):
    a, ra, rb, rc = cpso_runs
    np.testing.assert_array_equal(ra.u, rb.u)
    assert not np.array_equal(ra.u, rc.u)
    again = simulate_loop(PLANT, a, scenario("f1", "4.4"), duration=4.0)  # reset restores rng
    np.testing.assert_array_equal(again.u, ra.u)


def test_closed_loop_respects_the_actuator_limits(cpso_runs):
    _, ra, _, rc = cpso_runs
    for r in (ra, rc):
        assert np.max(np.abs(r.u)) <= 5.0 + 1e-12
        assert np.max(np.abs(np.diff(r.u, prepend=0.0))) <= 0.2 + 1e-12
    assert np.max(np.abs(ra.reference - ra.delta_f)) < 5e-3


def test_exact_qp_smpc_tracks_through_the_fault_and_logs_the_gap():
    sc = scenario("f1", "4.4")
    c = SMPC(PLANT, 0.01, SMPCSettings(optimizer="qp"))
    res = simulate_loop(PLANT, c, sc, duration=8.0)
    assert mae(res.reference - res.delta_f) < 1e-3
    assert np.max(np.abs(np.diff(res.u, prepend=0.0))) <= 0.2 + 1e-12
    assert min(c.log.F_model[350:700]) > 0.45 and max(c.log.F_model[350:700]) < 0.75
    assert np.max(np.abs(c.log.u_p)) <= 2.5
    cmp = SMPC(PLANT, 0.01, SMPCSettings(optimizer="cpso", compare_qp=True,
                                         swarm=SwarmSettings(iterations=15)))
    simulate_loop(PLANT, cmp, sc, duration=1.0)
    g = cmp.gap_summary()
    assert g["median_gap"] >= -1e-9 and g["max_violation"] <= 1e-6


@pytest.mark.parametrize("kw", [dict(optimizer="epso"), dict(preview="x"), dict(zeta="x"),
                                dict(reaching="x"), dict(G=0.0)])
def test_bad_settings(kw):
    with pytest.raises(InputError):
        SMPCSettings(**kw)
