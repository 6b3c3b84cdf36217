"""Condensed δ-/q-/classic MPC QPs and their solvers.

Independent references: the plant is discretised here with scipy's expm (not sbw_design.model.delta)
and the MPC is re-posed in CVXPY over output samples by simulating the model forward.
"""

from __future__ import annotations

from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpc_qp.condensed import classic_mpc, delta_mpc, pack_p, q_mpc
from mpc_qp.coordinates import conditioning, raw_delta, thesis_delta_prediction
from mpc_qp.exceptions import QPError, QPInfeasible, QPParameterError
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import (
    choose_iters,
    embedded_bound,
    embedded_matrices,
    embedded_solve,
    solve,
)
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin

TS = (0.1, 0.01, 0.001)
NY, NU, LAM, UMAX, DUMAX = 20, 4, 1.0, 2.5, 0.2
SET = MPCSettings(Ny=NY, Nu=NU, lam=LAM, u_max=UMAX, du_max=DUMAX)


def _zoh(plant, T):
    """Independent ZOH (one block expm per input), returns A_q, B_q, E_q, Bt_q."""
    A = np.asarray(plant.A, float)
    n = A.shape[0]
    ins = np.hstack([plant.B, plant.E, plant.Bt])
    M = sl.expm(np.block([[A, ins], [np.zeros((3, n + 3))]]) * T)
    return M[:n, :n], M[:n, n:n + 1], M[:n, n + 1:n + 2], M[:n, n + 2:n + 3]


def _random_p(qp, rng, scale_x, active: bool):
    n = qp.slice_of("x").stop
    x = rng.normal(size=n) * scale_x * (3.0 if active else 0.01)
    # large tracking errors (and u_prev near a limit) make the u / Δu limits bind even over a
    # 20 ms horizon (T = 1e-3) on the slow sbw6 chain
    sgn = rng.choice([-1.0, 1.0])
    u_prev = sgn * rng.uniform(2.2, 2.68) if active else rng.uniform(-0.01, 0.01)
    r = sgn * rng.uniform(2.0, 20.0) if active else rng.uniform(-3e-3, 3e-3)
    f = rng.uniform(-0.1, 0.1) if active else 0.0
    return pack_p(qp, x, u_prev, r, f)


def _active(qp, sol, p, tol=1e-7):
    return bool(np.any(qp.A_in @ sol.z - qp.b(p) > -tol))


@pytest.fixture(scope="module")
def plants():
    return {"sbw2": builtin("sbw2"), "sbw6": builtin("sbw6")}


def _state_scale(plant):
    # steady state per unit input: gives a state scale that makes outputs O(1)
    return np.ones(plant.A.shape[0]) * 0.2


# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["sbw2", "sbw6"])
@pytest.mark.parametrize("T", TS)
def test_delta_and_q_moves_equal(plants, name, T):
    plant = plants[name]
    dm = c2delta(plant, T)
    sm = dm.shift()
    qd = delta_mpc(dm.A, dm.B, dm.C, dm.E, T, SET)
    qq = q_mpc(sm.A, sm.B, sm.C, sm.E, SET, T=T)
    rng = np.random.default_rng(4)
    n_active = n_free = 0
    for k in range(16):
        p = _random_p(qd, rng, _state_scale(plant), active=k % 2 == 0)
        try:
            sd = solve(qd, p, "clarabel")
            sq = solve(qq, p, "clarabel")
        except QPInfeasible:
            continue
        assert abs(sd.u - sq.u) < 1e-6
        assert np.max(np.abs(sd.u_sequence - sq.u_sequence)) < 1e-5
        if _active(qq, sq, p):
            n_active += 1
        else:
            n_free += 1
    assert n_active >= 3 and n_free >= 3, (n_active, n_free)


def _cvxpy_reference(plant, T, p_parts, *, use_fault=True, y_max=None, with_tau=False):
    """Pose the MPC over output samples by simulating the ZOH model forward in CVXPY."""
    Aq, Bq, Eq, Btq = _zoh(plant, T)
    x0, u_prev, r, f, tau = p_parts
    U = cp.Variable(NU + 1)
    x = x0.reshape(-1)
    cost = 0
    cons = [cp.abs(U) <= UMAX]
    du = [U[0] - u_prev] + [U[j] - U[j - 1] for j in range(1, NU + 1)]
    cons += [cp.abs(d) <= DUMAX for d in du]
    C = np.asarray(plant.C, float).reshape(-1)
    fe = f if use_fault else 0.0
    for j in range(NY + 1):
        y = C @ x
        cost += cp.square(y - r)
        if y_max is not None and j >= 1:
            cons += [cp.abs(y) <= y_max]
        if j < NY:
            uj = U[min(j, NU)]
            x = Aq @ x + Bq[:, 0] * uj + Eq[:, 0] * fe + (Btq[:, 0] * tau if with_tau else 0)
    cost += LAM * cp.sum_squares(cp.hstack(du))
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL)
    if prob.status == "infeasible":
        return None, None
    assert prob.status == "optimal"
    return U.value, prob.value


@pytest.mark.parametrize("T", TS)
@pytest.mark.parametrize("builder", ["delta", "delta_raw", "q", "classic", "delta_ymax",
                                     "delta_tau"])
def test_builders_match_independent_cvxpy(plants, T, builder):
    plant = plants["sbw2"]
    dm = c2delta(plant, T)
    sm = dm.shift()
    y_max = 0.5 if builder == "delta_ymax" else None
    with_tau = builder == "delta_tau"
    if builder in ("delta", "delta_ymax", "delta_tau"):
        qp = delta_mpc(dm.A, dm.B, dm.C, dm.E, T, replace(SET, y_max=y_max),
                       Bt=dm.Bt if with_tau else None)
    elif builder == "delta_raw":
        if T < 0.1:
            pytest.skip("raw δ coordinates are only solvable at T = 0.1 (cond 2e12); "
                        "raw_delta is for the word-length study")
        qp, _ = raw_delta(delta_mpc(dm.A, dm.B, dm.C, dm.E, T, SET))
    elif builder == "q":
        qp = q_mpc(sm.A, sm.B, sm.C, sm.E, SET, T=T)
    else:
        qp = classic_mpc(dm.A, dm.B, dm.C, T, SET, Ed=dm.E)
    rng = np.random.default_rng(11)
    n_ok = 0
    for k in range(3):
        x0 = rng.normal(size=2) * [2.0, 0.2] * (k > 0)
        parts = (x0, [0.0, 2.45, -2.4][k], [0.2, 1.5, -0.8][k], [0.05, 0.05, -0.1][k],
                 0.7 if with_tau else 0.0)
        p = pack_p(qp, x0, parts[1], parts[2], parts[3], parts[4] if with_tau else None)
        Uref, Jref = _cvxpy_reference(plant, T, parts, use_fault=builder != "classic",
                                      y_max=y_max, with_tau=with_tau)
        if Uref is None:  # the independent problem is infeasible: ours must say so
            with pytest.raises(QPInfeasible):
                solve(qp, p, "clarabel")
            continue
        n_ok += 1
        sol = solve(qp, p, "clarabel")
        assert np.max(np.abs(sol.u_sequence[:, 0] - Uref)) < 2e-5
        assert abs(sol.cost - Jref) <= 1e-6 * max(1.0, abs(Jref))
    assert n_ok >= 1


def test_thesis_scenarios_known_move():
    """Scenario A at T = 0.01 (correct unconstrained move 0.165229)."""
    plant = builtin("sbw2")
    dm = c2delta(plant, 0.01)
    qp = delta_mpc(dm.A, dm.B, dm.C, dm.B, 0.01, SET)
    sol = solve(qp, pack_p(qp, [0, 0], 0.0, 0.2, 0.05), "clarabel")
    assert abs(sol.u - 0.165229) < 1e-6


@pytest.mark.parametrize("solver", ["clarabel", "osqp", "daqp", "embedded"])
@pytest.mark.parametrize("T", TS)
def test_constraints_never_violated(plants, T, solver):
    plant = plants["sbw2"]
    Aq, Bq, Eq, _ = _zoh(plant, T)
    dm = c2delta(plant, T)
    qp = delta_mpc(dm.A, dm.B, dm.C, dm.E, T, SET)
    emb = embedded_matrices(qp, 300)
    rng = np.random.default_rng(7)
    for _ in range(12):
        p = _random_p(qp, rng, np.array([2.0, 0.3]), active=True)
        try:
            sol = solve(qp, p, solver, embedded=emb)
        except QPInfeasible:
            continue
        u_prev = p[2, 0]
        if solver == "embedded":  # only the applied move is guaranteed (final clamp)
            assert abs(sol.u) <= UMAX + 1e-12
            assert abs(sol.u - u_prev) <= DUMAX + 1e-12
            continue
        U = sol.u_sequence[:, 0]
        dU = np.diff(np.concatenate([[u_prev], U]))
        assert np.all(np.abs(U) <= UMAX + 1e-6)
        assert np.all(np.abs(dU) <= DUMAX + 1e-6)
        assert np.allclose(dU, sol.du_sequence[:, 0], atol=1e-9)


def test_reference_solvers_agree(plants):
    for T in TS:
        dm = c2delta(plants["sbw6"], T)
        qp = delta_mpc(dm.A, dm.B, dm.C, dm.E, T, SET)
        rng = np.random.default_rng(3)
        for _ in range(4):
            p = _random_p(qp, rng, np.full(6, 0.3), active=True)
            try:
                us = [solve(qp, p, s).u for s in ("clarabel", "osqp", "daqp")]
            except QPInfeasible:
                continue
            assert np.ptp(us) < 1e-5


def test_typed_errors():
    plant = builtin("sbw2")
    dm = c2delta(plant, 0.01)
    qp = delta_mpc(dm.A, dm.B, dm.C, dm.E, 0.01, SET)
    p = pack_p(qp, [0, 0], 0.0, 0.2, 0.0)
    bad = p.copy()
    bad[1, 0] = np.nan
    for s in ("clarabel", "osqp", "daqp", "embedded"):
        with pytest.raises(QPParameterError, match=r"x\[1\]"):
            solve(qp, bad, s)
    with pytest.raises(QPParameterError):
        solve(qp, p[:-1], "clarabel")
    infeasible = pack_p(qp, [0, 0], 4.0, 0.2, 0.0)  # |u_prev| = 4 > 2.5 + 5*0.2 unreachable
    for s in ("clarabel", "osqp", "daqp"):
        with pytest.raises(QPError):
            solve(qp, infeasible, s)


# ---- embedded method ------------------------------------------------------------------------

_EMB = {}


def _emb_setup(T):
    if T not in _EMB:
        dm = c2delta(builtin("sbw2"), T)
        qp = delta_mpc(dm.A, dm.B, dm.C, dm.E, T, SET)
        # plain FISTA (restart=None): the a-priori bound embedded_bound holds only there
        _EMB[T] = (qp, embedded_matrices(qp, 300, restart=None),
                   embedded_matrices(qp, 40, restart=None))
    return _EMB[T]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x1=st.floats(-3, 3), x2=st.floats(-0.5, 0.5), up=st.floats(-2.4, 2.4),
       r=st.floats(-1, 1), f=st.floats(-0.1, 0.1), T=st.sampled_from([0.01, 0.001]))
def test_embedded_within_stated_tolerance(x1, x2, up, r, f, T):
    """Stated tolerance (docs/mpc.md): 300 iterations, |u − u*| ≤ 1e-4 at T ≤ 0.01, and the
    a-priori FGM bound σ_u·2√L‖ŷ*‖/(k+1) holds at every k (checked at k = 40 and 300)."""
    qp, emb, emb40 = _emb_setup(T)
    p = pack_p(qp, [x1, x2], up, r, f)
    try:
        ref = solve(qp, p, "clarabel", tol=1e-11)
    except QPInfeasible:
        return
    u = embedded_solve(emb, p)
    assert abs(u - ref.u) <= 1e-4
    R = float(np.linalg.norm(ref.dual[:, 0] / emb.row_scale))
    slack = 1e-7  # Clarabel's own inaccuracy
    assert abs(u - ref.u) <= embedded_bound(emb, R) + slack
    assert abs(embedded_solve(emb40, p) - ref.u) <= embedded_bound(emb40, R) + slack


def test_embedded_random_qp_bound():
    """Random (non-MPC) strictly convex QPs in the same CondensedQP form: bound holds."""
    rng = np.random.default_rng(5)
    dm = c2delta(builtin("sbw2"), 0.01)
    base = delta_mpc(dm.A, dm.B, dm.C, dm.E, 0.01, MPCSettings(Ny=6, Nu=2))
    from dataclasses import replace
    for _ in range(5):
        Mh = rng.normal(size=(base.nz, base.nz))
        H = Mh @ Mh.T + 0.5 * np.eye(base.nz)
        F = rng.normal(size=base.F.shape)
        qp = replace(base, H=H, F=F)
        emb = embedded_matrices(qp, 60, restart=None)  # plain FISTA: embedded_bound
        p = pack_p(qp, rng.normal(size=2), rng.uniform(-2, 2), rng.normal(), 0.0)
        try:
            ref = solve(qp, p, "clarabel", tol=1e-11)
        except QPInfeasible:
            continue
        R = float(np.linalg.norm(ref.dual[:, 0] / emb.row_scale))
        assert abs(embedded_solve(emb, p) - ref.u) <= embedded_bound(emb, R) + 1e-7


def test_choose_iters_meets_bound():
    qp, _, _ = _emb_setup(0.001)
    rng = np.random.default_rng(2)
    ps = [_random_p(qp, rng, np.array([2.0, 0.3]), active=True) for _ in range(6)]
    k, info = choose_iters(qp, ps, eps_u=1e-3)
    assert info["bound_at_k"] <= 1e-3 and info["n_samples"] >= 1
    emb = embedded_matrices(qp, k, restart=None)  # the bound choose_iters uses is plain FISTA's
    for p in ps:
        try:
            ref = solve(qp, p)
        except QPInfeasible:
            continue
        assert abs(embedded_solve(emb, p) - ref.u) <= 1e-3


# ---- identities and conditioning ------------------------------------------------------------


def test_identities_against_literal_thesis_matrices():
    """Γ_Ny W = Φ and Γ_Ny G̃ Γ_Nu⁻¹ = Θ S at T = 0.1, float64, rel 1e-6."""
    T = 0.1
    dm = c2delta(builtin("sbw2"), T)
    th = thesis_delta_prediction(dm.A, dm.B, dm.C, dm.E, T, NY, NU)
    qp = delta_mpc(dm.A, dm.B, dm.C, dm.E, T, SET, basis="samples")
    Phi = qp.pred.Cy[:, :2]
    lhs = th["Gamma_Ny"] @ th["W"]
    assert np.max(np.abs(lhs - Phi)) <= 1e-6 * np.max(np.abs(Phi))
    Gs = th["Gamma_Ny"] @ th["G_tilde"] @ np.linalg.inv(th["Gamma_Nu"])
    assert np.max(np.abs(Gs - qp.pred.Gu)) <= 1e-6 * np.max(np.abs(qp.pred.Gu))


def test_conditioning_delta_vs_q_report(capsys):
    rows = []
    for T in TS:
        dm = c2delta(builtin("sbw2"), T)
        c = conditioning(delta_mpc(dm.A, dm.B, dm.C, dm.E, T, SET))
        rows.append(c)
        print(f"T={T}: " + ", ".join(f"{k}={v:.3g}" for k, v in c.items()))
    # raw δ coordinates blow up like T^-2Nu (saturating in float64); samples stay small
    assert rows[0]["H_raw_delta"] > 1e10
    assert rows[1]["H_raw_delta"] > 1e4 * rows[0]["H_raw_delta"]
    assert rows[2]["H_raw_delta"] > rows[1]["H_raw_delta"]
    assert all(r["H_samples"] < 1e3 for r in rows)
    assert all(r["H_scaled_delta"] < 1e7 for r in rows)
