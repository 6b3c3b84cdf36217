"""The exact dual active-set solver (mpc_qp.active_set) against Clarabel and the KKT conditions.

Tolerances:
* |u_AS − u_DAQP| ≤ 1e-8 V: DAQP (a second, independent active-set solver) ends on the same
  vertex, so both answers are exact up to rounding in cond(H) ≈ 1e6.
* |u_AS − u_Clarabel| ≤ 1e-5 V: Clarabel runs at tol 1e-10 (gap and feasibility); an
  interior-point answer with duality gap g is ‖z − z*‖_H ≲ √g away from the optimum, and with
  a small eigenvalue of H (T = 0.001: H ≈ 2λDᵀD; T = 0.1: cond(H) ≈ 1e6) its move is only good
  to a few 1e-6 (measured 2.5e-6 at T = 0.1 with an active Δu bound); 1e-5 leaves a factor 4.
  The exact optimality of the active-set answer is what the KKT check below establishes.
* the active-set answer is checked *exactly* through its own KKT certificate: stationarity
  ‖Hz + Fp + A_inᵀy‖∞ ≤ 1e-8·(1 + ‖Fp‖∞) (rounding in H, cond(H) ≈ 1e6 at T = 0.1:
  measured 1.6e-10), primal feasibility ≤ 1e-9 (the solver's tol_primal on scaled rows), y ≥ 0
  and complementarity |y_i s_i| ≤ 1e-7·(1 + ‖y‖∞) (measured 6e-9).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpc_qp.active_set import (
    active_set_matrices,
    active_set_solve,
    calibrate_cap,
    with_cap,
    without_chain,
)
from mpc_qp.exceptions import QPParameterError
from mpc_qp.solvers import solve

from .helpers import (
    P_MAX,
    P_MIN,
    TS,
    box_samples,
    check_kkt,
    closed_loop_params,
    motor_delta_qp,
    motor_q_qp,
    random_delta_qp,
)

_DATA: dict = {}


def _data(qp):
    key = id(qp)
    if key not in _DATA:
        _DATA[key] = active_set_matrices(qp)
    return _DATA[key]


def _params():
    """Parameters from a box 20 % wider than P_MIN..P_MAX (u_prev kept feasible)."""
    lo, hi = 1.2 * P_MIN, 1.2 * P_MAX
    lo[2], hi[2] = -2.7, 2.7
    return st.tuples(*[st.floats(float(a), float(b), allow_nan=False) for a, b in zip(lo, hi,
                                                                                   strict=True)])




@pytest.mark.parametrize("T", TS)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p=_params())
def test_delta_mpc_matches_clarabel(T, p):
    qp = motor_delta_qp(T)
    res = active_set_solve(_data(qp), p)
    ref = solve(qp, p, "clarabel")
    assert res.status == "optimal"
    assert abs(res.u - solve(qp, p, "daqp").u) <= 1e-8
    assert abs(res.u - ref.u) <= 1e-5
    assert qp.cost(res.z, p) <= ref.cost + 1e-9 * (1.0 + abs(ref.cost))
    check_kkt(qp, res, p)


@pytest.mark.parametrize("T", TS)
def test_q_mpc_increments_basis(T):
    """z = ΔU (u = z[0] + u_prev, the u rows carry the u_prev shift): same move as δ-MPC."""
    qp, qd = motor_q_qp(T), motor_delta_qp(T, with_tau=False)
    dq, dd = _data(qp), _data(qd)
    rng = np.random.default_rng(1)
    for p in box_samples(rng, 150, P_MIN[:5], P_MAX[:5]):
        rq, rd = active_set_solve(dq, p), active_set_solve(dd, p)
        ref = solve(qp, p, "clarabel")
        assert rq.status == rd.status == "optimal"
        assert abs(rq.u - ref.u) <= 1e-6
        assert abs(rq.u - rd.u) <= 1e-6
        check_kkt(qp, rq, p)


@pytest.mark.parametrize("seed,n", [(3, 3), (7, 4), (11, 4)])
@pytest.mark.parametrize("T", TS)
def test_random_plants(seed, n, T):
    qp = random_delta_qp(seed, n, T)
    d = _data(qp)
    rng = np.random.default_rng(seed)
    active = 0
    for _ in range(120):
        p = np.concatenate([rng.normal(size=n) * 2.0, [rng.uniform(-2.6, 2.6)],
                            [rng.uniform(-5.0, 5.0)], [rng.uniform(-0.2, 0.2)]])
        res = active_set_solve(d, p)
        ref = solve(qp, p, "clarabel")
        assert res.status == "optimal"
        assert abs(res.u - ref.u) <= 1e-6 * (1.0 + abs(ref.u))
        check_kkt(qp, res, p)
        active += bool(res.active)
    assert active >= 30  # the constraints do bind on a good share of the samples


@pytest.mark.parametrize("T", TS)
def test_warm_start_same_answer_fewer_iterations(T):
    """Along a closed loop, warm starts give the cold answer (1e-9 V) in fewer iterations."""
    qp = motor_delta_qp(T)
    d = _data(qp)

    def step(p, warm):
        r = active_set_solve(d, p, warm=warm)
        return r.u, r.active

    P = closed_loop_params(qp, T, 400, seed=5, solve=step)
    prev = None
    cold_it, warm_it = 0, 0
    for p in P:
        rc = active_set_solve(d, p)
        rw = active_set_solve(d, p, warm=prev)  # reuses the previous factor
        rt = active_set_solve(d, p, warm=prev.active if prev else None)  # re-factors W
        assert rc.status == rw.status == rt.status == "optimal"
        assert abs(rc.u - rw.u) <= 1e-9 and abs(rc.u - rt.u) <= 1e-9
        assert rw.iterations == rt.iterations
        cold_it += rc.iterations
        warm_it += rw.iterations
        prev = rw
    assert warm_it <= cold_it


@pytest.mark.parametrize("T", TS)
def test_chain_warm_set_same_answer_no_more_iterations(T):
    """The chain warm set: at most one row per input sample, and along a closed loop and on
    box samples (cold) the answer of the solver without it (1e-9 V) in no more iterations at
    worst."""
    from mpc_qp.active_set_kernel import _chain_set, _params_ep

    qp = motor_delta_qp(T)
    d = _data(qp)
    d0 = without_chain(d)
    P = closed_loop_params(qp, T, 300, seed=9,
                           solve=lambda p, w: (lambda r: (r.u, r.active))(
                               active_set_solve(d, p, warm=w)))
    worst = {"chain": 0, "none": 0}
    for name, data in (("chain", d), ("none", d0)):
        prev = None
        for p in P:
            r = active_set_solve(data, p, warm=prev)
            assert r.status == "optimal"
            assert abs(r.u - active_set_solve(d0, p).u) <= 1e-9
            worst[name] = max(worst[name], r.iterations)
            prev = r
    for p in box_samples(np.random.default_rng(8), 200):
        sample = {int(r): c for c, pair in enumerate(d.chain_rows) for r in pair}
        rows = [r for r, _ in _chain_set(d, *_params_ep(d, p)[:2])]
        assert len({sample[r] for r in rows}) == len(rows)
        rc, rn = active_set_solve(d, p), active_set_solve(d0, p)
        assert rc.status == rn.status
        if rc.status == "optimal":
            assert abs(rc.u - rn.u) <= 1e-9
    assert worst["chain"] <= worst["none"]


def test_warm_start_garbage_is_ignored():
    d = _data(motor_delta_qp(0.01))
    p = np.array([5.0, 1.0, 2.4, -2.0, 0.1, 0.3])
    ref = active_set_solve(d, p)
    bad = [(99, 1), (-1, 1), (0, 7), (0, 1), (0, -1), (5, 1), (5, 1), (1, 1), (2, 1), (3, 1),
           (4, 1), (6, 1)]
    res = active_set_solve(d, p, warm=bad)
    assert res.status == "optimal"
    assert abs(res.u - ref.u) <= 1e-9


@pytest.mark.parametrize("T", TS)
def test_cap_returns_a_feasible_move(T):
    qp = motor_delta_qp(T)
    d = _data(qp)
    rng = np.random.default_rng(2)
    capped = 0
    for p in box_samples(rng, 200):
        full = active_set_solve(d, p)
        res = active_set_solve(d, p, max_iter=1)
        up = p[2]
        lo1, hi1 = max(qp.u_min, up + qp.du_min), min(qp.u_max, up + qp.du_max)
        assert lo1 - 1e-15 <= res.u <= hi1 + 1e-15
        if full.iterations > 1:
            capped += 1
            assert res.status == "cap" and res.iterations == 1 and res.active == ()
            # the held move is feasible for every row of the QP, not only the first move
            assert qp.violation(res.z, p) <= 1e-12
            assert qp.u_from_z(res.z, p) == pytest.approx(res.u, abs=1e-12)
        else:
            assert res.status == "optimal" and res.u == full.u
    assert capped > 20


def test_infeasible_u_prev():
    """u_prev = 3 V > u_max − du_min = 2.7 V: no u/Δu-feasible move; amplitude limit wins."""
    qp = motor_delta_qp(0.01)
    d = _data(qp)
    res = active_set_solve(d, np.array([0.0, 0.0, 3.0, 1.0, 0.0, 0.0]))
    assert res.status == "infeasible"
    assert res.u == qp.u_max


def test_bad_parameters_raise():
    d = _data(motor_delta_qp(0.01))
    with pytest.raises(QPParameterError):
        active_set_solve(d, np.array([np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(QPParameterError):
        active_set_solve(d, np.zeros(5))
    with pytest.raises(QPParameterError):
        active_set_solve(d, np.zeros(6), max_iter=0)
    with pytest.raises(QPParameterError):
        with_cap(d, 0)


def test_calibrate_cap_bounds_the_measured_worst_case():
    qp = motor_delta_qp(0.01)
    d = _data(qp)
    rng = np.random.default_rng(4)
    cap, info = calibrate_cap(d, box_samples(rng, 300))
    assert info["n_probe_cap"] == 0
    assert cap >= 2 * max(info["worst_cold"], info["worst_warm"])
    d2 = with_cap(d, cap)
    for p in box_samples(rng, 100):
        assert active_set_solve(d2, p).status == "optimal"


def test_wholly_wrong_warm_set_is_dropped_in_one_iteration():
    """A warm set whose μ* is negative in every entry (the solution's rows with the sides
    flipped) is dropped at once: without the chain warm set the solve is then the cold solve
    plus one iteration, with the cold answer's bits (one removal per iteration took
    len(W) − 1 iterations more); with it, W is replaced by the chain set in that iteration,
    where the cold solve's first pass puts it too (the same count and bits)."""
    from mpc_qp.active_set_kernel import _add_row, _lam_star, _params_ep, _Work

    dc = _data(motor_delta_qp(0.01))
    assert dc.chain_s.shape[0] == dc.nz  # one row per input sample
    d = without_chain(dc)
    G = d.G.tolist()
    found = 0
    for p in box_samples(np.random.default_rng(7), 200):
        cold = active_set_solve(d, p)
        W = [(r, -s) for r, s in cold.active]
        if len(W) < 3:
            continue
        wk = _Work(d.nz, d.nr, d.sat)
        _, dhi, dlo, _ = _params_ep(d, p)
        if not all(_add_row(wk, G, r, s, 0.0, d.nz, d.eps_dep) for r, s in W):
            continue
        if not all(v < 0.0 for v in _lam_star(wk, dhi, dlo, d.nz, d.eps_dep)[:len(W)]):
            continue
        warm = active_set_solve(d, p, warm=W)
        assert warm.status == cold.status == "optimal"
        assert warm.iterations == cold.iterations + 1
        assert warm.u == cold.u
        cw, cc = active_set_solve(dc, p, warm=W), active_set_solve(dc, p)
        assert (cw.iterations, cw.u) == (cc.iterations, cc.u)
        found += 1
    assert found >= 5


def test_mu_star_after_an_add_matches_a_new_solve():
    """The μ* formed after an add (back substitution with the add's l, t = v_j / D_j) is the
    μ* of a fresh solve on the grown set (1e-9 relative), along greedy adds from W = ∅."""
    from mpc_qp.active_set_kernel import (
        _add_row,
        _lam_added,
        _lam_star,
        _most_violated,
        _params_ep,
        _Work,
    )

    d = _data(motor_delta_qp(0.1))
    G = d.G.tolist()
    checked = 0
    for p in box_samples(np.random.default_rng(3), 50):
        wk = _Work(d.nz, d.nr, d.sat)
        _, dhi, dlo, _ = _params_ep(d, p)
        for _ in range(d.nz):
            lam = _lam_star(wk, dhi, dlo, d.nz, d.eps_dep)
            if any(v < 0.0 for v in lam[:wk.nw]):
                break
            wk.mu[:wk.nw] = lam[:wk.nw]
            row, side, viol = _most_violated(wk, G, dhi, dlo, d.nr, d.tol_primal)
            if row < 0 or not _add_row(wk, G, row, side, 0.0, d.nz, d.eps_dep):
                break
            new = _lam_added(wk, viol, d.nz, d.eps_dep)
            ref = _lam_star(wk, dhi, dlo, d.nz, d.eps_dep)
            assert np.allclose(new, ref, rtol=1e-9, atol=1e-9 * max(1.0, max(map(abs, ref))))
            checked += 1
    assert checked >= 50
