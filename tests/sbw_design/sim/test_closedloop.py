"""Generic closed loop: tracking with a test PD controller, fault injection, I/O, bad inputs."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest

from sbw_design.errors import InputError
from sbw_design.io import save_figure
from sbw_design.model.plant import builtin
from sbw_design.sim.closedloop import CSV_COLUMNS, csv_text, run_figure, simulate_loop, summarize
from sbw_design.sim.faults import scenario


class PDTest:
    """Test-only PD on the tracking error with τ_a feed-forward (τ_a/H), thesis-style API."""

    def __init__(self, T: float, kp: float = 40.0, kd: float = 2.0, H: float = 86.0) -> None:
        self.T, self.kp, self.kd, self.H = T, kp, kd, H

    def reset(self) -> None:
        self.e_prev: float | None = None

    def step(self, y: float, r: float, tau_a_meas: float) -> float:
        e = r - y
        de = 0.0 if self.e_prev is None else (e - self.e_prev) / self.T
        self.e_prev = e
        return self.kp * e + self.kd * de + tau_a_meas / self.H


class ConstantU:
    def __init__(self, u: float) -> None:
        self.u = u
        self.calls = 0

    def reset(self) -> None:
        self.calls = 0

    def step(self, y, r, tau_a_meas):
        self.calls += 1
        return self.u


@pytest.mark.parametrize("T", [0.01, 0.001])
def test_fault_free_tracking_well_inside_limits(T: float) -> None:
    res = simulate_loop(builtin("sbw2"), PDTest(T), "none", T, 10.0)
    amp = np.max(np.abs(res.reference))
    m = summarize(res)
    assert m["metrics"]["rmse"] < 0.05 * amp
    assert 95.0 < m["metrics"]["steering_performance"] < 105.0
    assert m["constraints"]["u_max_abs"] < 0.6 * 2.5  # well inside |u| ≤ 2.5 V
    assert np.max(np.abs(res.tau_a)) > 10.0  # the aligning torque is really acting
    assert res.t.shape == res.u.shape == (round(10.0 / T),)
    np.testing.assert_allclose(res.du, np.diff(res.u, prepend=0.0))


def test_loop_timing_matches_analytic_open_loop() -> None:
    # y_k is sampled before u_k is applied: constant u, no friction, no vehicle → analytic
    T, u = 0.01, 0.1
    res = simulate_loop(builtin("sbw2"), ConstantU(u), "none", T, 1.0, vehicle=None,
                        friction=False)
    J, b, H = 2.55, 12.8, 86.0
    a = b / J
    t = res.t
    d = H * u / b * (t - (1 - np.exp(-a * t)) / a)
    np.testing.assert_allclose(res.delta_f, d, rtol=1e-9, atol=1e-14)
    assert res.delta_f[0] == 0.0 and np.all(res.tau_a == 0.0)


def test_faults_are_injected_as_defined() -> None:
    T = 0.01
    base = simulate_loop(builtin("sbw2"), PDTest(T), "none", T, 10.0)
    res = simulate_loop(builtin("sbw2"), PDTest(T), "f3", T, 10.0)
    np.testing.assert_allclose(res.effectiveness, np.maximum(1 - 0.08 * res.t, 0))
    np.testing.assert_allclose(res.fault, -0.08 * res.t * res.u, atol=1e-12)  # −0.08 t·u
    assert summarize(res)["metrics"]["rmse"] > 3 * summarize(base)["metrics"]["rmse"]
    add = simulate_loop(builtin("sbw2"), ConstantU(0.0), "f1", T, 10.0, vehicle=None,
                        friction=False)
    # f₁ = 0.02 V on [4, 8] through E = B: the wheel only moves from t = 4 s on
    assert np.all(add.delta_f[add.t <= 4.0 + 1e-9] == 0.0) and add.delta_f[-1] > 0
    np.testing.assert_allclose(add.fault, np.where((add.t >= 4 - 1e-9) & (add.t <= 8 + 1e-9),
                                                    0.02, 0.0))


class EstimatingController(PDTest):
    """Reports a (fake, test-only) fault estimate and a QP-failure counter."""

    def reset(self) -> None:
        super().reset()
        self.fault_estimate = None
        self.qp_failures = 0
        self.k = 0

    def step(self, y, r, tau_a_meas):
        u = super().step(y, r, tau_a_meas)
        self.k += 1
        self.fault_estimate = 0.02 if 4.05 <= self.k * self.T <= 8.0 else 0.0
        if self.k % 100 == 0:
            self.qp_failures += 1
        return u


def test_fault_estimate_and_counters_are_collected() -> None:
    T = 0.01
    res = simulate_loop(builtin("sbw2"), EstimatingController(T), "f1", T, 10.0)
    assert res.has_estimate and res.qp_failures == 10
    s = summarize(res)
    assert s["fault_estimation"]["detection_time"] == pytest.approx(4.04, abs=1e-9)
    assert s["fault_estimation"]["rmse"] < 0.01
    assert set(s) == {"metrics", "fault_estimation", "constraints", "settings"}
    assert s["constraints"]["qp_failures"] == 10
    no_est = summarize(simulate_loop(builtin("sbw2"), PDTest(T), "f1", T, 1.0))
    assert no_est["fault_estimation"]["rmse"] is None


class NaNSometimes(PDTest):
    def step(self, y, r, tau_a_meas):
        u = super().step(y, r, tau_a_meas)
        return math.nan if abs(r) > 0.02 and y < 0.021 and y > 0.02 else u


def test_nonfinite_u_is_held_and_counted() -> None:
    res = simulate_loop(builtin("sbw2"), NaNSometimes(0.01), "none", 0.01, 10.0)
    assert np.all(np.isfinite(res.u)) and res.nonfinite_u >= 1


def test_a_variation_disturbance_and_seeded_noise() -> None:
    T = 0.01
    sc = scenario("table5-3", "5.5", a_variation=0.25)
    r25 = simulate_loop(builtin("sbw2"), PDTest(T), sc, T, 10.0)
    r0 = simulate_loop(builtin("sbw2"), PDTest(T), dataclasses.replace(sc, a_variation=0.0),
                       T, 10.0)
    assert np.all(r25.reference == 0.2)
    assert not np.allclose(r25.delta_f, r0.delta_f)
    assert r25.disturbance[r25.t >= 8.5].any() and not r25.disturbance[r25.t < 8].any()
    noisy = dataclasses.replace(scenario("none"), output_noise_mean=0.01, output_noise_sd=0.01)
    a = simulate_loop(builtin("sbw2"), PDTest(T), noisy, T, 2.0, seed=7)
    b = simulate_loop(builtin("sbw2"), PDTest(T), noisy, T, 2.0, seed=7)
    c = simulate_loop(builtin("sbw2"), PDTest(T), noisy, T, 2.0, seed=8)
    np.testing.assert_array_equal(a.u, b.u)
    assert not np.array_equal(a.u, c.u)


def test_sbw6_runs_in_the_same_loop() -> None:
    res = simulate_loop(builtin("sbw6"), PDTest(0.001, kp=5.0, kd=0.0), "none", 0.001, 3.0)
    assert np.all(np.isfinite(res.delta_f)) and summarize(res)["constraints"]["u_max_abs"] < 2.5


@pytest.mark.parametrize("kwargs,field", [
    ({"duration": 0.0}, "duration"),
    ({"duration": -1.0}, "duration"),
    ({"T": 0.03, "duration": 1.0}, "T"),
    ({"T": 0.0}, "T"),
    ({"scenario": "f9"}, "scenario"),
    ({"section": "7"}, "section"),
    ({"seed": "x"}, "seed"),
    ({"vehicle": "bus"}, "vehicle"),
])
def test_bad_inputs_name_the_field(kwargs, field) -> None:
    args = {"scenario": "f1", "T": 0.01, "duration": 1.0}
    args.update(kwargs)
    sc = args.pop("scenario")
    with pytest.raises(InputError) as exc:
        simulate_loop(builtin("sbw2"), PDTest(0.01), sc, **args)
    assert exc.value.field == field


def test_controller_protocol_is_checked() -> None:
    with pytest.raises(InputError) as exc:
        simulate_loop(builtin("sbw2"), object(), "none", 0.01, 1.0)
    assert exc.value.field == "controller"


def test_csv_and_plot(tmp_path: Path) -> None:
    res = simulate_loop(builtin("sbw2"), EstimatingController(0.01), "f1", 0.01, 2.0)
    rows = list(csv.reader(io.StringIO(csv_text(res))))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 1 + 200
    assert float(rows[51][CSV_COLUMNS.index("delta_f")]) == res.delta_f[50]
    png = save_figure(run_figure(res), tmp_path / "run.png")
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
