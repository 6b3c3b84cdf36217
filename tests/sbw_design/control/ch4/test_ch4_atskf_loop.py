"""The FDI-MPC closed loop (§4.3) on the ATSKF controller program against the same loop on
atskf.py: float64 (same trajectory to rounding), the bit-true c-fixed32 evaluator (a stated
gap), the divisor ranges, refusals, and the ``--fdi`` switch of ``sbw-design simulate``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sbw_design.control.ch4.atskf_loop import ProgramATSKF, covariance_bounds
from sbw_design.control.ch4.fdi_mpc import FDIMPC, FDIMPCSettings, conventional_settings
from sbw_design.errors import InputError
from sbw_design.model.plant import sbw2
from sbw_design.sim.closedloop import simulate_loop
from sbw_design.sim.faults import scenario
from tests.conftest import run_cli

T, DURATION = 0.01, 6.0


def _loop(s: FDIMPCSettings):
    p = sbw2()
    c = FDIMPC(p, T, s)
    return simulate_loop(p, c, scenario("f1", "4.3"), T=T, duration=DURATION), c


@pytest.fixture(scope="module")
def python_loop():
    return _loop(FDIMPCSettings())


@pytest.fixture(scope="module")
def program_loop():
    return _loop(FDIMPCSettings(fdi="program"))


def _gaps(a, b) -> dict[str, float]:
    (ra, ca), (rb, cb) = a, b
    return {"delta_f": float(np.max(np.abs(np.subtract(ra.delta_f, rb.delta_f)))),
            "u": float(np.max(np.abs(np.subtract(ra.u, rb.u)))),
            "gamma": float(np.max(np.abs(np.subtract(ca.log.gamma, cb.log.gamma))))}


def test_float_program_loop_equals_python_loop(python_loop, program_loop):
    """§4.3 f1 (50 % effectiveness over 3…4 s), 6 s: δ_f within 1e-12 rad (seen: 8e-17, peak
    0.031 rad), u within 1e-10 V (3e-15), γ̂ within 1e-10 (9e-15); the alarm log is the same
    at every sample and the alarm is raised after the fault onset."""
    g = _gaps(python_loop, program_loop)
    assert g["delta_f"] <= 1e-12 and g["u"] <= 1e-10 and g["gamma"] <= 1e-10, g
    (_, cp), (_, cq) = python_loop, program_loop
    assert cq.log.alarm == cp.log.alarm and any(cq.log.alarm)
    assert cq.alarm_time == cp.alarm_time and 3.0 <= cq.alarm_time < 3.2
    assert np.max(np.abs(np.subtract(cq.log.h, cp.log.h))) <= 1e-9 * max(cp.log.h)
    assert isinstance(cq.observer.filter, ProgramATSKF)


def test_thesis_filter_without_known_torque_on_the_program():
    """known_torque=False (no w input: the thesis filter): the program loop equals the Python
    loop as well."""
    g = _gaps(_loop(FDIMPCSettings(known_torque=False)),
              _loop(FDIMPCSettings(known_torque=False, fdi="program")))
    assert g["delta_f"] <= 1e-12 and g["u"] <= 1e-10 and g["gamma"] <= 1e-10, g


def test_divisor_ranges_held_on_the_loop(program_loop):
    """S̃ and S_γ of the whole run stay inside the ranges from the u ≡ u_max run, which are
    at least the run's peaks (so the margin covers the loop; no 1/d_max substitution)."""
    f = program_loop[1].observer.filter
    assert 0 < f.peaks["S"] <= f.bounds.S[1] / 2 and 0 < f.peaks["Sg"] <= f.bounds.S_gamma[1] / 2


def test_fixed32_program_loop_stays_close(program_loop, python_loop):
    """The bit-true c-fixed32 filter (floor rounding; signal ranges 2 × the float64 loop's) in
    the loop: δ_f within 5e-5 rad of the Python loop (seen 1.0e-5), u within 2e-3 V (3.4e-4),
    γ̂ within 0.02 (5.2e-3), no overflow, the alarm at the same sample."""
    rng = program_loop[1].observer.filter.float_ranges()
    fx = _loop(FDIMPCSettings(fdi="program", fdi_target="c-fixed32", fdi_ranges=rng))
    g = _gaps(python_loop, fx)
    assert g["delta_f"] <= 5e-5 and g["u"] <= 2e-3 and g["gamma"] <= 0.02, g
    assert fx[1].alarm_time == python_loop[1].alarm_time
    assert fx[1].observer.filter.overflows == 0


def test_covariance_bounds_do_not_depend_on_y():
    from sbw_design.control.ch4.atskf import ATSKFModel
    from sbw_design.control.ch4.atskf_program import reference_bounds
    from sbw_design.control.ch4.fdi_mpc import DEFAULT_FILTER

    m = ATSKFModel.from_plant(sbw2(), T, known_torque=True)
    b = covariance_bounds(m, DEFAULT_FILTER, 5.0, n=200)
    rng = np.random.default_rng(0)
    b2 = reference_bounds(m, DEFAULT_FILTER, rng.normal(size=(200, 1)), np.full((200, 1), 5.0),
                          rng.normal(size=(200, 1)))
    assert b.S == b2.S and b.S_gamma == b2.S_gamma and b.P_diag == b2.P_diag


def test_refusals():
    with pytest.raises(InputError, match="fdi"):
        FDIMPCSettings(fdi="c")
    with pytest.raises(InputError, match="fdi='program'"):
        FDIMPCSettings(fdi_target="c-fixed32")
    with pytest.raises(InputError, match="ranges"):
        FDIMPC(sbw2(), T, FDIMPCSettings(fdi="program", fdi_target="c-fixed32"))
    with pytest.raises(InputError, match="estimate_bias"):  # the comparator's plain KF
        FDIMPC(sbw2(), T, conventional_settings(FDIMPCSettings(fdi="program")))


def test_cli_fdi_switch():
    """``--fdi program`` gives the same metrics as ``--fdi python`` to 1e-9 and records the
    choice; another controller refuses the switch (exit 2)."""
    out = {}
    for fdi in ("python", "program"):
        r = run_cli("simulate", "--section", "4.3", "--controller", "atskf-mpc", "--duration",
                    "4", "--fdi", fdi, "--json")
        assert r.returncode == 0, r.stderr
        out[fdi] = json.loads(r.stdout)
    assert out["program"]["settings"]["fdi"] == "program"
    for k, v in out["python"]["metrics"].items():
        if isinstance(v, float):
            assert abs(out["program"]["metrics"][k] - v) <= 1e-9 * max(1.0, abs(v)), k
    assert (out["program"]["fault_estimation"]["detection_time"]
            == out["python"]["fault_estimation"]["detection_time"])
    r = run_cli("simulate", "--controller", "ch4-mpc", "--section", "4.3", "--duration", "1",
                "--fdi", "program")
    assert r.returncode == 2 and "--fdi" in r.stderr and "Traceback" not in r.stderr
