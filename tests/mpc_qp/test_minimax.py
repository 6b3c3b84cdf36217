"""Minimax δ-MPC (§5.5): printed (best case) ≤ nominal ≤ worst case; exactness by brute force."""

from __future__ import annotations

from itertools import product

import numpy as np
import pytest

from mpc_qp.condensed import pack_p
from mpc_qp.minimax import (
    conservatism,
    minimax_problem,
    nominal,
    printed,
    tightened,
    worst_case,
    worst_cost,
)
from mpc_qp.settings import MPCSettings
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin


def _mp(Ny, Nu, T=0.01, y_max=None, w_max=0.5):
    dm = c2delta(builtin("sbw2"), T)
    # disturbance: the load torque channel Bt (N·m), box ±w_max
    return minimax_problem(dm.A, dm.B, dm.C, dm.Bt, T,
                           MPCSettings(Ny=Ny, Nu=Nu, y_max=y_max), w_max=w_max, Ed=dm.E)


def _brute_J(mp, U, p):
    """Independent brute force: simulate each vertex disturbance through H_w explicitly."""
    qp = mp.qp
    pc = qp.check_p(p)
    best = -np.inf
    y0 = qp.pred.Gu @ U + qp.pred.Cc @ pc
    du = qp.pred.D @ U + qp.pred.Ee @ pc
    for v in product([-1.0, 1.0], repeat=mp.Hw.shape[1]):
        y = y0 + mp.Hw @ (np.array(v).reshape(-1, 1) * mp.w_max)
        best = max(best, float(np.sum(y**2) + qp.lam * np.sum(du**2)))
    return best


SCEN = [([0.0, 0.0], 0.0, 0.2, 0.05), ([0.5, 0.05], 2.45, 1.5, 0.05),
        ([3.0, 0.3], -2.4, -0.8, -0.1)]


@pytest.mark.parametrize("scen", SCEN)
def test_order_and_exactness_small_horizon(scen):
    mp = _mp(Ny=4, Nu=2, w_max=0.5)
    p = pack_p(mp.qp, *scen)
    pr, nom = printed(mp, p), nominal(mp, p)
    wv = worst_case(mp, p, method="vertex")
    wc = worst_case(mp, p, method="cutting_plane")
    assert pr.cost <= nom.cost + 1e-6
    assert wv.cost >= nom.cost - 1e-6 and wv.cost >= pr.cost - 1e-6
    assert abs(wv.cost - wc.cost) <= 1e-5 * max(1.0, wv.cost)
    # brute force: the reported worst-case cost is the true max over the vertices at U*
    assert abs(_brute_J(mp, wv.U, p) - wv.cost) <= 1e-5 * max(1.0, wv.cost)
    # and no interior disturbance exceeds the vertex maximum (convexity in w)
    rng = np.random.default_rng(0)
    for _ in range(200):
        w = rng.uniform(-mp.w_max, mp.w_max, size=(mp.Hw.shape[1], 1))
        qp, pc = mp.qp, mp.qp.check_p(p)
        J = float(np.sum((qp.pred.Gu @ wv.U + qp.pred.Cc @ pc + mp.Hw @ w) ** 2)
                  + qp.lam * np.sum((qp.pred.D @ wv.U + qp.pred.Ee @ pc) ** 2))
        assert J <= wv.cost + 1e-6
    # minimax optimality: random feasible perturbations of U* are never better (brute force)
    for _ in range(30):
        U = wv.U + rng.normal(size=wv.U.shape) * 0.02
        if mp.qp.violation(U, p) > 0:
            continue
        assert _brute_J(mp, U, p) >= wv.cost - 1e-6
    # the nominal move's worst case is not better than the minimax optimum
    assert worst_cost(mp, nom.U, p)[0] >= wv.cost - 1e-6


def test_thesis_horizon_vertex_vs_cutting_plane():
    mp = _mp(Ny=6, Nu=2, w_max=1.0)  # thesis Ny = 6: 2^6 effective vertices
    p = pack_p(mp.qp, [1.0, 0.1], 0.5, 0.6, 0.02)
    wv = worst_case(mp, p, method="vertex")
    wc = worst_case(mp, p, method="cutting_plane")
    assert wv.n_vertices == 64
    assert abs(wv.cost - wc.cost) <= 1e-5 * max(1.0, wv.cost)
    assert wc.n_vertices < 64
    assert abs(wv.u - wc.u) < 1e-4


def test_tightened_is_robustly_feasible_and_conservatism_measured():
    mp = _mp(Ny=6, Nu=2, w_max=1.0, y_max=0.4)
    qt = tightened(mp)
    assert np.all(qt.b0 <= mp.qp.b0 + 1e-15) and np.any(qt.b0 < mp.qp.b0)
    p = pack_p(mp.qp, [0.0, 0.0], 0.0, 0.5, 0.0)
    from mpc_qp.solvers import solve

    sol = solve(qt, p)
    U = qt.u_sequence(sol.z, p)
    # every vertex disturbance keeps |y| <= y_max (brute force)
    y0 = mp.qp.pred.Gu @ U + mp.qp.pred.Cy @ mp.qp.check_p(p)
    for v in product([-1.0, 1.0], repeat=mp.Hw.shape[1]):
        y = y0 + mp.Hw @ np.array(v).reshape(-1, 1) * mp.w_max
        assert np.all(np.abs(y[1:]) <= 0.4 + 1e-7)
    c = conservatism(mp, p)
    print(c)
    assert c["excess"] >= -1e-6 * max(1.0, c["J_wc_opt"])
    assert c["J_printed"] <= c["J_nominal"] + 1e-6 <= c["J_wc_opt"] + 2e-6
