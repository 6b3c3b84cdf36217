"""Vehicle (bicycle + Dugoff), (3-1) and the driver / steering-wheel reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sbw_design.errors import InputError
from sbw_design.model.driver import ConstantReference, Driver, SteeringWheel, driver_for_section
from sbw_design.model.vehicle import (
    aligning_torque,
    bicycle_derivative,
    dugoff_force,
    linear_bicycle,
    passenger_car,
)


@pytest.mark.parametrize("V", [12.0, 20.0])
def test_linear_bicycle_steady_yaw_gain_matches_textbook_formula(V: float) -> None:
    veh = passenger_car(V, tyre="linear")
    m, L, lf, lr, Cf, Cr = 1573.0, 2.68, 1.10, 1.58, 2 * 80000.0, 2 * 80000.0
    Kus = m / L * (lr / Cf - lf / Cr)  # understeer gradient [rad/(m/s²)], axle stiffnesses
    gain = V / (L + Kus * V * V)  # r_ss / δ_f
    A, B = linear_bicycle(veh)
    x_ss = -np.linalg.solve(A, B)[:, 0]
    assert x_ss[1] == pytest.approx(gain, rel=1e-10)
    # and the nonlinear derivative with a linear tyre agrees at small angles
    d = 1e-4
    db, dr = bicycle_derivative(x_ss[0] * d, x_ss[1] * d, d, veh)
    assert abs(db) < 1e-9 and abs(dr) < 1e-9


def test_dugoff_force_linear_region_saturation_and_sign() -> None:
    C, Fz, mu = 80000.0, 4000.0, 0.9
    a_small = 1e-4
    assert dugoff_force(a_small, C, Fz, mu) == pytest.approx(-C * math.tan(a_small))
    assert dugoff_force(-0.5, C, Fz, mu) > 0  # opposes the slip
    big = dugoff_force(np.array([1.0, 1.2]), C, Fz, mu)
    # λ → 0: F → μ F_z (full sliding) from below
    assert np.all(np.abs(big) <= mu * Fz + 1e-9) and abs(big[1]) > 0.9 * mu * Fz
    # continuity at λ = 1: |tan α| = μ Fz / (2C)
    ta = mu * Fz / (2 * C)
    a1 = math.atan(ta)
    assert dugoff_force(a1 * (1 - 1e-9), C, Fz, mu) == pytest.approx(
        dugoff_force(a1 * (1 + 1e-9), C, Fz, mu), rel=1e-6)
    assert dugoff_force(0.0, C, Fz, mu) == 0.0


def test_aligning_torque_formula_3_1() -> None:
    veh = passenger_car(20.0)
    beta, r, d = 0.01, 0.05, 0.03
    expected = -(0.030 + 0.015) * 80000.0 * (beta + 1.10 * r / 20.0 - d)
    assert aligning_torque(beta, r, d, veh) == pytest.approx(expected)
    assert aligning_torque(0.0, 0.0, 0.02, veh) > 0  # restoring for δ_f > 0


def test_vehicle_validation_names_field() -> None:
    with pytest.raises(InputError, match="vehicle.V"):
        passenger_car(0.0)
    with pytest.raises(InputError, match="vehicle.tyre"):
        passenger_car(20.0, tyre="magic")
    with pytest.raises(InputError, match="vehicle.t_p"):
        passenger_car(20.0, t_p=-1.0)


def test_driver_exact_solution_matches_solve_ivp() -> None:
    drv = Driver(amplitude=16.0, omega=1.0, wheel=SteeringWheel(ratio=16.0))
    J, bb, kp, kd = 0.04, 0.2, 3.6, 1.5
    t = np.linspace(0, 10, 101)
    sol = solve_ivp(lambda t, s: [s[1], (16 * math.sin(t) - kp * s[0] - (bb + kd) * s[1]) / J],
                    (0, 10), [0.0, 0.0], t_eval=t, rtol=1e-11, atol=1e-12, method="LSODA")
    th, om = drv.hand_wheel(t)
    np.testing.assert_allclose(th, sol.y[0], atol=1e-7)
    np.testing.assert_allclose(om, sol.y[1], atol=1e-6)
    np.testing.assert_allclose(drv.reference(t), sol.y[0] / 16.0, atol=1e-8)


def test_driver_reference_is_physically_sensible() -> None:
    t = np.linspace(0, 10, 2001)
    d54 = driver_for_section("5.4")
    th, _ = d54.hand_wheel(t)
    assert np.max(np.abs(th)) < math.radians(900)  # hand-wheel range of §4.2
    ref = d54.reference(t)
    assert 0.02 < np.max(np.abs(ref)) < math.radians(45)
    # quasi-steady lateral acceleration of the reference stays in the linear tyre range
    veh = passenger_car(20.0)
    ay = 20.0 ** 2 * np.max(np.abs(ref)) / (veh.L + veh.understeer_gradient * 400.0)
    assert ay < 5.0
    d55 = driver_for_section("5.5")
    assert d55.amplitude == 1.6 and d55.wheel.ratio == 16.0


def test_driver_validation_and_constant_reference() -> None:
    with pytest.raises(InputError, match="steering_wheel.ratio"):
        SteeringWheel(ratio=0.0)
    with pytest.raises(InputError, match="driver.omega"):
        Driver(omega=-1.0)
    np.testing.assert_array_equal(ConstantReference(0.2).reference([0.0, 1.0]), [0.2, 0.2])
