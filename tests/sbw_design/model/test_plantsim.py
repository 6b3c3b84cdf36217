"""Plant simulator: exact ZOH vs analytic solutions, stick-slip friction, τ_a, nonlinear check."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sbw_design.errors import InputError
from sbw_design.model.plant import builtin
from sbw_design.model.plantsim import build_plantsim
from sbw_design.model.vehicle import aligning_torque, bicycle_derivative, passenger_car

J, b, H, FC = 2.55, 12.80, 86.0, 2.8  # thesis (3-7), (3-3), (3-8), typed here independently
a = b / J


def _analytic(v0: float, d0: float, torque: float, t: float) -> tuple[float, float]:
    """J v̇ + b v = torque (constant): exact rate and angle after t."""
    e = math.exp(-a * t)
    vinf = torque / b
    v = vinf + (v0 - vinf) * e
    d = d0 + vinf * t + (v0 - vinf) * (1 - e) / a
    return v, d


@pytest.mark.parametrize("T", [0.001, 0.01, 0.1])
def test_zoh_matches_analytic_piecewise_constant_input(T: float) -> None:
    sim = build_plantsim(builtin("sbw2"), T, None, friction=False)
    s = sim.initial()
    rng = np.random.default_rng(1)
    v, d = 0.0, 0.0
    for _ in range(int(round(1.0 / T))):
        u = float(rng.uniform(-2.5, 2.5))
        s, _ = sim.step(s, u)
        v, d = _analytic(v, d, H * u, T)
    assert sim.rate(s) == pytest.approx(v, rel=1e-9, abs=1e-12)
    assert sim.output(s) == pytest.approx(d, rel=1e-9, abs=1e-12)


def test_additive_fault_enters_like_input_for_sbw2() -> None:
    sim = build_plantsim(builtin("sbw2"), 0.01, None, friction=False)
    s1, _ = sim.step(sim.initial(), 0.3, f=0.2)
    s2, _ = sim.step(sim.initial(), 0.5)
    np.testing.assert_allclose(s1.z, s2.z, rtol=1e-12)


def test_sbw6_zoh_matches_solve_ivp() -> None:
    p = builtin("sbw6")
    sim = build_plantsim(p, 0.005, None, friction=False)
    s = sim.initial()
    x = np.zeros(p.n)
    for k in range(100):
        u = 0.5 * math.sin(0.2 * k)
        s, _ = sim.step(s, u)
        sol = solve_ivp(lambda t, x, u=u: p.A @ x + p.B[:, 0] * u, (0, 0.005), x,
                        rtol=1e-11, atol=1e-13, method="DOP853")
        x = sol.y[:, -1]
    np.testing.assert_allclose(s.z, x, rtol=1e-6, atol=1e-9)


def test_stick_below_breakaway_torque_wheel_does_not_move() -> None:
    sim = build_plantsim(builtin("sbw2"), 0.01, None)
    u = 0.9 * FC / H  # motor torque below Coulomb friction
    s = sim.initial()
    for _ in range(300):
        s, tf = sim.step(s, u)
        assert s.stuck
        assert tf == pytest.approx(H * u)  # friction balances the motor exactly
    assert sim.rate(s) == 0.0  # the stuck projection sets the rate to exactly zero
    # The angle is propagated through Φ z + Γ w with the hold torque cancelling the motor
    # torque, so it moves only by the rounding of that cancellation: a few ulp of the
    # O(T²·H·u/J) ≈ 1e-4 rad terms per sample. 1e-15 rad after 300 samples is a bound on that
    # round-off (seen: 3e-19, CPU-dependent) and 12 orders below an encoder's resolution.
    assert abs(sim.output(s)) <= 1e-15


def test_breakaway_slip_matches_analytic_with_constant_friction() -> None:
    T = 0.01
    sim = build_plantsim(builtin("sbw2"), T, None)
    u = 0.2  # H u = 17.2 N·m > F_c
    s = sim.initial()
    v, d = 0.0, 0.0
    for _ in range(100):
        s, tf = sim.step(s, u)
        v, d = _analytic(v, d, H * u - FC, T)
        assert tf == pytest.approx(FC)
    assert not s.stuck
    assert sim.rate(s) == pytest.approx(v, rel=1e-9)
    assert sim.output(s) == pytest.approx(d, rel=1e-9)
    # negative direction: friction opposes the motion
    s, tf = sim.step(sim.initial(), -u)
    assert tf == pytest.approx(-FC)
    assert sim.rate(s) < 0


def test_coasting_wheel_stops_and_stays_stopped_without_chatter() -> None:
    T = 0.001
    sim = build_plantsim(builtin("sbw2"), T, None)
    v0 = 0.5
    s = sim.initial(x0=[v0, 0.0])
    rates = []
    for _ in range(1000):
        s, _ = sim.step(s, 0.0)
        rates.append(sim.rate(s))
    t_stop = math.log(1 + b * v0 / FC) / a
    d_stop = (v0 + FC / b) * (1 - math.exp(-a * t_stop)) / a - FC / b * t_stop
    k_stop = next(i for i, r in enumerate(rates) if r == 0.0)
    assert abs((k_stop + 1) * T - t_stop) <= 2 * T
    assert all(r == 0.0 for r in rates[k_stop:])  # exactly at rest, no sign chattering
    assert all(r >= 0.0 for r in rates)
    assert sim.output(s) == pytest.approx(d_stop, abs=2 * T * 1e-3 + 1e-6)


def test_aligning_torque_is_restoring_and_centres_the_wheel() -> None:
    veh = passenger_car(20.0)
    sim = build_plantsim(builtin("sbw2"), 0.001, veh, friction=False)
    s = sim.initial(x0=[0.0, 0.05])
    # (3-1) at β = r = 0: τ_a = (t_p + t_m) C_αf δ_f > 0 for δ_f > 0 (restoring in (3-10))
    assert sim.aligning_torque(s) == pytest.approx((0.030 + 0.015) * 80000.0 * 0.05)
    for _ in range(3000):
        s, _ = sim.step(s, 0.0)
    assert abs(sim.output(s)) < 0.005  # returned towards zero (thesis §3.5.2)


def test_friction_and_aligning_switches() -> None:
    veh = passenger_car(20.0)
    p = builtin("sbw2")
    on = build_plantsim(p, 0.01, veh)
    off = build_plantsim(p, 0.01, veh, aligning=False)
    s = on.initial(x0=[0.0, 0.05])
    assert on.aligning_torque(s) > 0 and off.aligning_torque(off.initial(x0=[0.0, 0.05])) == 0
    assert build_plantsim(p, 0.01, veh, friction=False).friction == 0.0
    assert on.friction == FC


def _reference_nonlinear(veh, u_seq, T, tau_mode_linear=True):
    """Independent full nonlinear ODE (vehicle module functions + scipy) for x=[v, δ, β, r]."""

    def rhs(t, z, u):
        v, d, beta, r = z
        ta = aligning_torque(beta, r, d, veh)
        db, dr = bicycle_derivative(beta, r, d, veh)
        return [(H * u - b * v - ta) / J, v, db, dr]

    z = np.zeros(4)
    out = []
    for u in u_seq:
        sol = solve_ivp(rhs, (0, T), z, args=(u,), rtol=1e-10, atol=1e-12, method="LSODA")
        z = sol.y[:, -1]
        out.append(z.copy())
    return np.array(out)


@pytest.mark.parametrize("mu,aligning", [(0.9, "linear"), (0.25, "tyre")])
def test_coupled_nonlinear_matches_solve_ivp(mu: float, aligning: str) -> None:
    T = 0.01
    veh = passenger_car(20.0, mu=mu, aligning=aligning)
    sim = build_plantsim(builtin("sbw2"), T, veh, friction=False)  # default h = 1 ms
    u_seq = [1.2 * math.sin(2 * math.pi * 0.5 * k * T) + 0.3 for k in range(150)]
    ref = _reference_nonlinear(veh, u_seq, T)
    s = sim.initial()
    got = []
    for u in u_seq:
        s, _ = sim.step(s, u)
        got.append(s.z.copy())
    got = np.array(got)
    scale = np.max(np.abs(ref), axis=0)
    err = np.max(np.abs(got - ref), axis=0) / scale
    assert np.all(err < 3e-3), err
    if mu < 0.5:  # the low-μ case must actually exercise Dugoff saturation
        af = ref[:, 2] + veh.lf * ref[:, 3] / veh.V - ref[:, 1]
        lam = veh.mu * veh.Fz_f / (2 * veh.C_f * np.abs(np.tan(af)) + 1e-300)
        assert np.any(lam < 1)


def test_bad_inputs_name_the_field() -> None:
    p = builtin("sbw2")
    with pytest.raises(InputError, match="^T"):
        build_plantsim(p, 0.0)
    with pytest.raises(InputError, match="h_max"):
        build_plantsim(p, 0.01, h_max=-1)
    with pytest.raises(InputError, match="substeps"):
        build_plantsim(p, 0.01, substeps=0)
    with pytest.raises(InputError, match="x0"):
        build_plantsim(p, 0.01).initial(x0=[1.0, 2.0, 3.0])
