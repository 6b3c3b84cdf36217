"""The exact dual active-set solver and its C on plants with two inputs.

Plants: the two-motor rack of examples/two_motor_rack.toml (4 states, 2 inputs, 2 outputs,
one load-torque input; read with tomllib here) and a seeded random stable 3-state plant with
2 inputs and 2 outputs, both discretised with scipy's expm (``helpers.zoh_delta``), δ-MPC with
limits per input (asymmetric u limits on the rack).  References: DAQP (|u − u*| ≤ 1e-8 V),
Clarabel (1e-5 V), the KKT conditions of A_in z ≤ b, an independent numpy construction of the
cap move (the unconstrained optimum H⁻¹(−F p) mapped to its first move, clipped per input),
and the compiled C (gcc, ASan/UBSan): double to 1e-12 V with equal statuses and iteration
counts, float to 1e-5 V of the double twin.
"""

from __future__ import annotations

import shutil
import tomllib
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from codegen.qp_c import emit_qp_c
from mpc_qp.active_set import STATUS_CODES, active_set_matrices, active_set_solve
from mpc_qp.condensed import CondensedQP, delta_mpc, q_mpc
from mpc_qp.exceptions import QPParameterError
from mpc_qp.explicit import explicit_mpc
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import solve

from . import c_harness
from .helpers import check_kkt, zoh_delta

T = 0.01
RACK = Path(__file__).resolve().parents[2] / "examples" / "two_motor_rack.toml"
RACK_SET = MPCSettings(Ny=10, Nu=3, lam=0.5, u_max=(2.5, 1.0), u_min=(-2.0, -1.0),
                       du_max=(0.2, 0.05))
RAND_SET = MPCSettings(Ny=8, Nu=2, lam=1.0, u_max=(1.5, 2.0), du_max=(0.1, 0.3))
needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")


@cache
def rack_qp() -> CondensedQP:
    c = tomllib.loads(RACK.read_text())["continuous"]
    A, B, C, Bt = (np.array(c[k], float) for k in ("A", "B", "C", "Bt"))
    Ad, G = zoh_delta(A, np.hstack([B, Bt]), T)
    return delta_mpc(Ad, G[:, :2], C, G[:, :2], T, RACK_SET, Bt=G[:, 2:])


@cache
def random_qp() -> CondensedQP:
    rng = np.random.default_rng(5)
    V = rng.normal(size=(3, 3)) + 2.0 * np.eye(3)
    A = V @ np.diag(-rng.uniform(0.5, 6.0, 3)) @ np.linalg.inv(V)
    B, C = rng.normal(size=(3, 2)), rng.normal(size=(2, 3))
    Ad, Bd = zoh_delta(A, B, T)
    return delta_mpc(Ad, Bd, C, Bd, T, RAND_SET)


QPS = {"rack": rack_qp, "random": random_qp}


def _samples(qp: CondensedQP, count: int, seed: int) -> np.ndarray:
    """Parameters p = [x; u_prev; r; f̂; (τ_a)] with u_prev inside each input's limits."""
    rng = np.random.default_rng(seed)
    s = qp.settings
    out = rng.normal(size=(count, qp.np_)) * 0.5
    lo, hi = s.vector("u_min", qp.m), s.vector("u_max", qp.m)
    sl_u, sl_r, sl_f = qp.slice_of("u_prev"), qp.slice_of("r"), qp.slice_of("f_hat")
    out[:, sl_u] = rng.uniform(0.9 * lo, 0.9 * hi, size=(count, qp.m))
    out[:, sl_r] = rng.uniform(-3.0, 3.0, size=(count, qp.n_out))
    out[:, sl_f] = rng.uniform(-0.2, 0.2, size=(count, sl_f.stop - sl_f.start))
    return out




@pytest.mark.parametrize("name", QPS)
def test_twin_matches_daqp_clarabel_and_kkt(name):
    qp = QPS[name]()
    d = active_set_matrices(qp)
    assert d.m == 2 and d.ku.shape == (2, d.nr) and d.Zhold.shape == (d.nz, 2)
    n_act = n_two = 0
    for p in _samples(qp, 120, 1):
        res = active_set_solve(d, p)
        assert res.status == "optimal" and res.u.shape == (2,)
        assert np.max(np.abs(res.u - solve(qp, p, "daqp").u)) <= 1e-8
        assert np.max(np.abs(res.u - solve(qp, p, "clarabel").u)) <= 1e-5
        check_kkt(qp, res, p)
        n_act += bool(res.active)
        n_two += len({int(d.first_input[r]) for r, _ in res.active if d.first_kind[r]}) == 2
    assert n_act >= 40 and n_two >= 5  # constraints bind, on both inputs' first move too


def test_increment_basis_gives_the_same_move():
    """q-MPC in increments (z = ΔU, the u rows carry u_prev) on the rack: the δ-MPC move and
    DAQP's to 1e-8 V."""
    c = tomllib.loads(RACK.read_text())["continuous"]
    A, B, C, Bt = (np.array(c[k], float) for k in ("A", "B", "C", "Bt"))
    Ad, G = zoh_delta(A, np.hstack([B, Bt]), T)
    qq = q_mpc(np.eye(4) + T * Ad, T * G[:, :2], C, T * G[:, :2], RACK_SET, T=T,
               Bt=T * G[:, 2:])
    dq, dd = active_set_matrices(qq), active_set_matrices(rack_qp())
    assert int(np.count_nonzero(dq.first_kind)) == 4
    for p in _samples(qq, 60, 9):
        rq = active_set_solve(dq, p)
        assert rq.status == "optimal"
        assert np.max(np.abs(rq.u - solve(qq, p, "daqp").u)) <= 1e-8
        assert np.max(np.abs(rq.u - active_set_solve(dd, p).u)) <= 1e-8
        check_kkt(qq, rq, p)


def test_first_move_rows_of_each_input_are_found():
    d = active_set_matrices(rack_qp())
    kinds = {(int(k), int(i)) for k, i in zip(d.first_kind, d.first_input, strict=True) if k}
    assert kinds == {(1, 0), (1, 1), (2, 0), (2, 1)}
    np.testing.assert_array_equal(d.u_min, [-2.0, -1.0])
    np.testing.assert_array_equal(d.du_max, [0.2, 0.05])


@pytest.mark.parametrize("name", QPS)
def test_warm_chain_equals_cold(name):
    qp = QPS[name]()
    d = active_set_matrices(qp)
    P = _samples(qp, 80, 2)
    P[1:] = 0.9 * P[:-1] + 0.1 * P[1:]  # a slowly varying parameter trajectory
    prev = None
    for p in P:
        cold, warm = active_set_solve(d, p), active_set_solve(d, p, warm=prev)
        assert warm.status == cold.status == "optimal"
        assert np.max(np.abs(warm.u - cold.u)) <= 1e-9
        prev = warm


@pytest.mark.parametrize("name", QPS)
def test_cap_path_is_the_clipped_unconstrained_move_and_feasible(name):
    qp = QPS[name]()
    d = active_set_matrices(qp)
    s = qp.settings
    lo, hi = s.vector("u_min", 2), s.vector("u_max", 2)
    dlo, dhi = s.vector("du_min", 2), s.vector("du_max", 2)
    n_cap = 0
    for p in _samples(qp, 60, 3):
        res = active_set_solve(d, p, max_iter=1)
        if res.status != "cap":
            continue
        n_cap += 1
        pc = p.reshape(-1, 1)
        up = p[qp.slice_of("u_prev")]
        u0 = qp.first_move(np.linalg.solve(qp.H, -qp.F @ pc), pc)
        ref = np.clip(u0, np.maximum(lo, up + dlo), np.minimum(hi, up + dhi))
        np.testing.assert_allclose(res.u, ref, rtol=0, atol=1e-9)
        assert qp.violation(res.z, pc) <= 1e-9  # the held move meets every u/Δu row
        np.testing.assert_allclose(qp.first_move(res.z, pc), res.u, rtol=0, atol=1e-9)
    assert n_cap >= 20


def test_infeasible_u_prev_gives_a_move_in_the_amplitude_box():
    qp = rack_qp()
    d = active_set_matrices(qp)
    p = _samples(qp, 1, 4)[0]
    p[qp.slice_of("u_prev")] = [0.0, 1.2]  # input 2: 1.2 − 0.05 > u_max = 1.0
    res = active_set_solve(d, p)
    assert res.status == "infeasible"
    assert -2.0 <= res.u[0] <= 2.5 and res.u[1] == pytest.approx(1.0, abs=1e-15)


def test_explicit_law_refuses_two_inputs_clearly():
    qp = random_qp()
    lo, hi = -np.ones(qp.np_), np.ones(qp.np_)
    with pytest.raises(QPParameterError, match="one input"):
        explicit_mpc(qp, lo, hi)


@pytest.fixture(scope="module")
def c_builds(tmp_path_factory):
    out = {}
    for name, f in QPS.items():
        d = active_set_matrices(f())
        wd = tmp_path_factory.mktemp(f"qp_mimo_{name}")
        for real in ("double", "float"):
            out[name, real] = c_harness.build(emit_qp_c(d, prefix="mq_", real=real), "mq_",
                                              wd / real, f"h_{real}")
        out[name, "cap"] = c_harness.build(emit_qp_c(d, prefix="mq_", real="double",
                                                     max_iter=1), "mq_", wd / "cap", "h_cap")
    return out


@needs_gcc
@pytest.mark.parametrize("name", QPS)
@pytest.mark.parametrize("mode", [0, 1])
def test_double_c_equals_twin(c_builds, name, mode):
    qp = QPS[name]()
    d = active_set_matrices(qp)
    P = _samples(qp, 200, 6)
    P[1:] = 0.8 * P[:-1] + 0.2 * P[1:]
    c = c_harness.run(c_builds[name, "double"], P, mode)
    prev = None
    for p, (st, it, u) in zip(P, c, strict=True):
        r = active_set_solve(d, p, warm=prev if mode == 1 else None)
        prev = r
        assert (st, it) == (STATUS_CODES[r.status], r.iterations)
        assert np.max(np.abs(u - r.u)) <= 1e-12


@needs_gcc
@pytest.mark.parametrize("name", QPS)
def test_float_c_within_1e_5_of_twin(c_builds, name):
    qp = QPS[name]()
    d = active_set_matrices(qp)
    P = _samples(qp, 200, 7)
    c = c_harness.run(c_builds[name, "float"], P, 0)
    for p, (st, _, u) in zip(P, c, strict=True):
        r = active_set_solve(d, p)
        assert st == STATUS_CODES[r.status] == 0
        assert np.max(np.abs(u - r.u)) <= 1e-5


@needs_gcc
@pytest.mark.parametrize("name", QPS)
def test_cap_c_equals_twin(c_builds, name):
    qp = QPS[name]()
    d = active_set_matrices(qp)
    P = _samples(qp, 60, 8)
    P[0, qp.slice_of("u_prev")] = [0.0, 2.5]  # input 2: u_prev − du_max > u_max (infeasible)
    c = c_harness.run(c_builds[name, "cap"], P, 0)
    n_cap = 0
    for p, (st, it, u) in zip(P, c, strict=True):
        r = active_set_solve(d, p, max_iter=1)
        assert (st, it) == (STATUS_CODES[r.status], r.iterations)
        assert np.max(np.abs(u - r.u)) <= 1e-12
        n_cap += r.status == "cap"
    assert c[0][0] == STATUS_CODES["infeasible"] and n_cap >= 20
