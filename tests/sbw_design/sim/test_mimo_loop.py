"""Controller programs and the closed loop on a 2-input 2-output plant (two motors, one rack).

Independent references: python-control's ZOH discretisation for the simulator's linear model;
a CVXPY forward-simulation MPC for the program's first move; the fault the test injects for
the fault estimate.
"""

from __future__ import annotations

from pathlib import Path

import control
import cvxpy as cp
import numpy as np
import pytest

from mpc_qp.settings import MPCSettings
from sbw_design.control.adapter import ProgramController
from sbw_design.control.controllers import build_program
from sbw_design.errors import InputError
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import Plant, load_plant
from sbw_design.model.plantsim import build_plantsim
from sbw_design.sim.closedloop import csv_text, simulate_loop
from sbw_design.sim.faults import Fault, Term, scenario
from sbw_design.sim.run import design_gains

T = 0.01
PLANT_TOML = Path(__file__).resolve().parents[3] / "examples" / "two_motor_rack.toml"
SET = MPCSettings(Ny=10, Nu=2, lam=0.5, u_max=(2.5, 2.0), du_max=(0.2, 0.15))


@pytest.fixture(scope="module")
def plant() -> Plant:
    return load_plant(str(PLANT_TOML))


@pytest.fixture(scope="module")
def gains(plant):
    return {th: design_gains(th, plant, T) for th in ("5.1", "5.2")}


def test_example_plant_is_two_by_two(plant):
    assert plant.B.shape == (4, 2) and plant.C.shape == (2, 4) and plant.E.shape == (4, 2)


def test_linear_plant_without_load_input_equals_python_control(plant):
    """No declared load input: the simulator is the plant's own linear model (exact ZOH)."""
    bare = Plant.create("bare", plant.A, plant.B, plant.C)
    sim = build_plantsim(bare, T, vehicle=None, friction=False)
    assert sim.vehicle is None
    rng = np.random.default_rng(0)
    N = 60
    U = rng.uniform(-1.0, 1.0, size=(N, 2))
    sysd = control.c2d(control.ss(plant.A, plant.B, plant.C, np.zeros((2, 2))), T, "zoh")
    x = np.zeros(4)
    s = sim.initial()
    for k in range(N):
        np.testing.assert_allclose(sim.outputs(s), sysd.C @ x, atol=1e-10)
        s, _ = sim.step(s, U[k])
        x = sysd.A @ x + sysd.B @ U[k]


def _cvx_first_move(model, s: MPCSettings, x0, u_prev, r, f, tau):
    """δ-MPC re-posed with the shift model (A_q = I + T A_δ …) by forward simulation."""
    q = model.shift()
    U = cp.Variable((s.Nu + 1, 2))
    x, J, prev, cons = x0, 0, u_prev, []
    for j in range(s.Ny + 1):
        J = J + cp.sum_squares(q.C @ x - r)
        if j < s.Ny:
            x = q.A @ x + q.B @ U[min(j, s.Nu)] + q.E @ f + q.Bt @ tau
    for j in range(s.Nu + 1):
        du = U[j] - prev
        J = J + s.lam * cp.sum_squares(du)
        cons += [cp.abs(U[j]) <= np.array(s.u_max), cp.abs(du) <= np.array(s.du_max)]
        prev = U[j]
    cp.Problem(cp.Minimize(J), cons).solve(solver=cp.CLARABEL)
    return U.value[0]


def test_scheme53_program_first_move_equals_cvxpy(plant, gains):
    """At reset x̂ = 0, f̂ = 0, u_prev = 0: the first move is the MPC of p = [0; 0; r; 0; τ]."""
    model = c2delta(plant, T)
    prog = build_program("delta-mpc", model, gains["5.1"], scheme="5.3", settings=SET)
    assert prog.sizes["y"] == 2 and prog.sizes["u"] == 2 and prog.sizes["fh"] == 2
    ctrl = ProgramController(prog, qp_solver="clarabel")
    ctrl.reset()
    r, tau = np.array([0.3, 0.3]), 5.0
    u = ctrl.step(np.zeros(2), r, tau)
    ref = _cvx_first_move(model, SET, np.zeros(4), np.zeros(2), r, np.zeros(2), np.array([tau]))
    np.testing.assert_allclose(u, ref, atol=1e-5)
    assert np.any(np.isclose(np.abs(u), SET.du_max, atol=1e-6))  # per-input Δu limit binds


@pytest.mark.parametrize("channel", [0, 1])
def test_scheme54_estimates_the_fault_on_its_channel(plant, gains, channel):
    """An additive step of 0.3 V on one actuator: f̂ of that channel converges to it, the
    other channel's estimate stays near zero, and the steering angle still tracks (friction
    off: Coulomb friction on the road-wheel half looks exactly like a fault of actuator 1)."""
    flt = Fault("step", additive=(Term("step", amplitude=0.3, start=0.5),), channel=channel)
    sc = scenario("none", "5.4")
    from dataclasses import replace

    sc = replace(sc, fault=flt)
    prog = build_program("delta-mpc", c2delta(plant, T), gains["5.2"], scheme="5.4",
                         settings=SET)
    ctrl = ProgramController(prog)
    res = simulate_loop(plant, ctrl, sc, T=T, duration=3.0, friction=False)
    assert res.inputs.shape == (300, 2) and res.outputs.shape == (300, 2)
    assert res.fault_channel == channel
    late = res.t > 2.0
    # the recorded estimate is the faulted channel's: it converges to the injected 0.3 V
    assert np.mean(np.abs(res.fault_estimate[late] - 0.3)) < 0.03
    assert abs(ctrl.fault_estimate[1 - channel]) < 0.03
    assert np.max(np.abs(res.reference[late] - res.delta_f[late])) < 0.05
    header = csv_text(res).splitlines()[0].split(",")
    assert header[-4:] == ["u1", "u2", "y1", "y2"]


def test_fault_channel_out_of_range_is_refused(plant, gains):
    prog = build_program("delta-mpc", c2delta(plant, T), gains["5.2"], settings=SET)
    sc = scenario("f1", "5.4", channel=2)
    with pytest.raises(InputError, match="actuator 2"):
        simulate_loop(plant, ProgramController(prog), sc, T=T, duration=0.1)


def test_pd_needs_square_plant(plant):
    p3 = Plant.create("wide", plant.A, np.hstack([plant.B, plant.B[:, :1]]), plant.C)
    with pytest.raises(InputError, match="m = p"):
        build_program("pd", c2delta(p3, T), None)


@pytest.mark.parametrize("scheme,theorem", [("5.3", "5.1"), ("5.4", "5.2")])
def test_delta_and_shift_realisations_agree(plant, gains, scheme, theorem):
    """δ-MPC and q-MPC programs are the same controller in exact arithmetic: over 40 steps
    of the same inputs their moves agree to rounding."""
    model = c2delta(plant, T)
    progs = [build_program(c, model, gains[theorem], scheme=scheme, settings=SET)
             for c in ("delta-mpc", "q-mpc")]
    ctrls = [ProgramController(p, qp_solver="clarabel") for p in progs]
    rng = np.random.default_rng(2)
    for c in ctrls:
        c.reset()
    for k in range(40):
        y = 0.05 * np.sin(0.2 * k) + rng.normal(0, 1e-3, 2)
        u = [c.step(y, np.array([0.1, 0.1]), 3.0) for c in ctrls]
        np.testing.assert_allclose(u[0], u[1], atol=1e-6)


def test_fault_file_names_its_channel(tmp_path):
    from sbw_design.sim.faults import fault_from_dict, load_fault

    p = tmp_path / "f.toml"
    p.write_text('name = "m2"\nchannel = 1\n[[additive]]\nshape = "step"\namplitude = 0.1\n')
    f = load_fault(p)
    assert f.channel == 1 and f.to_dict()["channel"] == 1
    step = [{"shape": "step", "amplitude": 0.1}]
    assert fault_from_dict({"name": "a", "additive": step}).channel == 0
    for bad in (-1, 1.5, True, "1"):
        with pytest.raises(InputError, match="channel"):
            fault_from_dict({"name": "a", "channel": bad, "additive": step})


def test_per_input_settings_round_trip():
    s = MPCSettings(u_max=(2.5, 2.0), du_max=0.2, u_min=(-1.0, -2.0))
    d = s.to_dict()
    assert d["u_max"] == [2.5, 2.0] and d["du_min"] == -0.2
    assert MPCSettings.from_dict(d) == s
    np.testing.assert_array_equal(s.vector("du_max", 2), [0.2, 0.2])
    with pytest.raises(Exception, match="u_min"):
        MPCSettings(u_max=(1.0, 2.0), u_min=(0.0, 3.0))
