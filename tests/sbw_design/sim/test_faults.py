"""Thesis fault scenarios against their printed formulas; TOML user faults; A variation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sbw_design.errors import InputError
from sbw_design.model.plant import builtin
from sbw_design.sim.faults import (
    disturbance,
    fault,
    fault_from_dict,
    load_fault,
    scenario,
    scenario_names,
    vary_A,
)

T = 0.01
t = np.arange(0, 1501) * T  # sample grid 0 … 15 s


def _on(t0: float, t1: float = math.inf) -> np.ndarray:
    return (t >= t0 - 1e-9) & (t <= t1 + 1e-9)


def _pulses(times, amp):
    k = np.rint(t / T).astype(int)
    return np.where(np.isin(k, [round(x / T) for x in times]), amp, 0.0)


# formula of each printed scenario, written from the thesis (§4.3, §5.3–§5.5):
# (additive f(t), effectiveness ρ(t))
PRINTED = {
    ("4.3", "f1"): (0 * t, np.where(_on(3, 4), 0.5, 1.0)),
    ("4.3", "f2"): (0 * t, np.where(_on(3.7), 0.5, 1.0)),
    ("4.3", "f3"): (0 * t, np.where(t < 5, 1.0, np.where(t > 10, 0.2, 1 - 0.8 * (t - 5) / 5))),
    ("4.4", "f1"): (0 * t, np.where(_on(3, 7), 0.6, 1.0)),
    ("5.3", "f1"): (np.where(_on(4, 5), 0.05, 0.0), 1 + 0 * t),
    ("5.3", "f2"): (np.where(_on(5), 0.01 + 0.02 * np.sin(t), 0.0), 1 + 0 * t),
    ("5.3", "f3"): (0 * t, np.maximum(1 - 0.08 * t, 0.0)),
    ("5.4", "f1"): (np.where(_on(4, 8), 0.02, 0.0), 1 + 0 * t),
    ("5.4", "f2"): (np.where(_on(5), 0.01 + 0.02 * np.sin(t), 0.0), 1 + 0 * t),
    ("5.4", "f3"): (0 * t, np.maximum(1 - 0.08 * t, 0.0)),
    ("5.4", "f4"): (_pulses([3], 0.05), 1 + 0 * t),
    ("5.4", "f4-step"): (np.where(_on(3), 0.05, 0.0), 1 + 0 * t),
    ("5.4", "f5"): (_pulses(range(1, 8), 0.1), 1 + 0 * t),
    ("5.5", "f1"): (_pulses([5], 0.04), 1 + 0 * t),
    ("5.5", "f2"): (np.where(_on(4, 7), 0.02, 0.0), 1 + 0 * t),
    ("5.5", "f3"): (0 * t, np.maximum(1 - 0.08 * t, 0.0)),
    ("5.5", "f4"): (np.where(_on(3), 0.05 * np.sin(t), 0.0), 1 + 0 * t),
    ("5.5", "f5"): (_pulses(range(1, 9), 0.1), 1 + 0 * t),
    ("5.5", "table5-3"): (np.where(_on(5), 0.2 * np.sin(t), 0.0), 1 + 0 * t),
}


@pytest.mark.parametrize("key", sorted(PRINTED))
def test_scenario_matches_printed_definition(key) -> None:
    sec, name = key
    f = fault(name, section=sec)
    add, rho = PRINTED[key]
    np.testing.assert_allclose(f.additive_fault(t, T), add, atol=1e-12)
    np.testing.assert_allclose(f.effectiveness_factor(t, T), rho, atol=1e-12)


def test_spot_values_and_equivalent_additive() -> None:
    f3 = fault("f3", "5.4")
    assert f3.effectiveness_factor(10.0) == pytest.approx(0.2)  # "20 % at t = 10 s"
    assert f3.equivalent_additive(5.0, 1.5) == pytest.approx(-0.08 * 5.0 * 1.5)  # −0.08 t u
    f1 = fault("f1", "5.5")
    assert f1.additive_fault(5.0, T) == 0.04 and f1.additive_fault(5.01, T) == 0.0
    assert fault("f1", "5.3").kind == "additive" and f3.kind == "multiplicative"
    assert fault("none", "5.4").kind == "none" and math.isinf(fault("none").onset)
    assert fault("f2", "5.4").onset == 5.0 and fault("f5", "5.4").onset == 1.0
    f2_44 = fault("f2", "4.4").effectiveness_factor(np.linspace(10, 14, 401))
    assert np.all(f2_44 <= 1.0) and np.all(f2_44 >= 0.5 - 1e-12)


def test_default_section_and_scenario_settings() -> None:
    assert fault("f1").additive_fault(6.0) == pytest.approx(0.02)  # §5.4's f1
    s = scenario("f3")
    assert (s.section, s.V, s.duration, s.u_limit, s.du_limit) == ("5.4", 20.0, 10.0, 2.5, 0.2)
    assert scenario("f1", "5.5").V == 12.0
    assert scenario("f1", "5.5").reference.amplitude == 1.6
    s = scenario("table5-3", "5.5", a_variation=0.25)
    assert s.a_variation == 0.25 and s.reference.value == 0.2 and s.disturbance.name == "v"
    assert set(scenario_names("5.4")) >= {"none", "f1", "f2", "f3", "f4", "f5"}


def test_disturbances() -> None:
    w1, w2, v = disturbance("w1"), disturbance("w2"), disturbance("v")
    np.testing.assert_allclose(w1(t), np.where(_on(3.5), 0.1, 0.0))
    np.testing.assert_allclose(w2(t), np.where(_on(6.5), 0.1 * np.sin(2 * t), 0.0))
    np.testing.assert_allclose(v(t), np.where(_on(8), 0.05 * np.sin(t), 0.0))
    assert scenario("f3", disturbance_name="w1+w2").disturbance(7.0) == pytest.approx(
        0.1 + 0.1 * math.sin(14.0))


def test_vary_A_modes() -> None:
    p = builtin("sbw2")
    A = p.A
    all_ = vary_A(p, 0.15, "all").A
    np.testing.assert_allclose(all_, 1.15 * A)
    dyn = vary_A(p, 0.15).A
    assert dyn[0, 0] == pytest.approx(1.15 * A[0, 0]) and dyn[1, 0] == 1.0
    assert vary_A(p, 0.0) is p


def test_unknown_names_are_input_errors() -> None:
    with pytest.raises(InputError, match="^scenario"):
        fault("f9", "5.4")
    with pytest.raises(InputError, match="^section"):
        scenario("f1", section="6.1")
    with pytest.raises(InputError, match="^disturbance"):
        disturbance("w3")
    with pytest.raises(InputError, match="^a_variation"):
        scenario("f1", a_variation=-2)


TOML = """
name = "my-fault"
description = "bias plus a ramped loss"
[[additive]]
shape = "step"
amplitude = 0.03
start = 2.0
end = 4.0
[[additive]]
shape = "pulse"
amplitude = 0.1
times = [6.0]
[[effectiveness]]
shape = "ramp"
amplitude = -0.5
start = 5.0
end = 7.0
"""


def test_toml_user_fault(tmp_path: Path) -> None:
    p = tmp_path / "f.toml"
    p.write_text(TOML)
    f = load_fault(p)
    assert f.name == "my-fault" and f.kind == "mixed"
    add = f.additive_fault(t, T)
    np.testing.assert_allclose(add, np.where(_on(2, 4), 0.03, 0.0) + _pulses([6.0], 0.1))
    rho = f.effectiveness_factor(t, T)
    np.testing.assert_allclose(rho, 1 - 0.5 * np.clip((t - 5) / 2, 0, 1))
    s = scenario(str(p), section="5.4")
    assert s.fault.name == "my-fault" and s.V == 20.0
    # round trip through the dict form
    g = fault_from_dict(f.to_dict())
    np.testing.assert_allclose(g.additive_fault(t, T), add)


@pytest.mark.parametrize("data,field", [
    ({"additive": [{"shape": "step", "amplitude": 1}]}, "name"),
    ({"name": "x"}, "additive"),
    ({"name": "x", "additive": [{"shape": "wobble"}]}, "additive[0].shape"),
    ({"name": "x", "additive": [{"shape": "step"}]}, "additive[0].amplitude"),
    ({"name": "x", "additive": [{"shape": "step", "amplitude": "big"}]}, "additive[0].amplitude"),
    ({"name": "x", "additive": [{"shape": "step", "amplitude": 1, "colour": 2}]},
     "additive[0].colour"),
    ({"name": "x", "effectiveness": [{"shape": "ramp", "amplitude": -1, "start": 5, "end": 4}]},
     "effectiveness[0].end"),
    ({"name": "x", "additive": [{"shape": "pulse", "amplitude": 1, "times": []}]},
     "additive[0].times"),
    ({"name": "x", "extra": 1, "additive": []}, "extra"),
])
def test_toml_errors_name_the_field(data, field) -> None:
    with pytest.raises(InputError) as exc:
        fault_from_dict(data)
    assert exc.value.field == field


def test_toml_file_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        load_fault(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = ")
    with pytest.raises(InputError, match="malformed"):
        load_fault(bad)
