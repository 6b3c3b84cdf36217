"""Closed-loop runs of the assembled controllers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mpc_qp.settings import MPCSettings
from sbw_design.control.adapter import ProgramController
from sbw_design.control.controllers import build_program
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin
from sbw_design.sim.run import design_gains, run_controller
from tests.conftest import run_cli

T = 0.01


@pytest.fixture(scope="module")
def sbw2_gains():
    p = builtin("sbw2")
    return {"5.1": design_gains("5.1", p, T), "5.2": design_gains("5.2", p, T)}


def _run(ctrl: str, scen: str, gains, scheme: str = "5.4", duration: float = 10.0):
    return run_controller(builtin("sbw2"), ctrl, scen, T=T, duration=duration, scheme=scheme,
                          gains=gains)


def test_fault_free_tracking(sbw2_gains) -> None:
    r = _run("delta-mpc", "none", sbw2_gains["5.2"])
    res = r.result
    amp = np.max(np.abs(res.reference))
    # tracking error well below the reference (RMS), inside the input limits
    assert r.summary["metrics"]["rmse"] < 0.35 * np.sqrt(np.mean(res.reference**2))
    assert np.max(np.abs(res.u)) <= 2.5 + 1e-9
    assert np.max(np.abs(np.diff(res.u))) <= 0.2 + 1e-9
    assert np.max(np.abs(res.delta_f)) > 0.5 * amp  # the wheel really moves


@pytest.mark.parametrize("scen", ["f1", "f3"])
def test_ftc_beats_classic_on_permanent_faults(sbw2_gains, scen: str) -> None:
    ftc = _run("delta-mpc", scen, sbw2_gains["5.2"]).summary["metrics"]["rmse"]
    classic = _run("classic-mpc", scen, sbw2_gains["5.2"]).summary["metrics"]["rmse"]
    assert ftc < classic


def test_delta_and_q_controllers_agree(sbw2_gains) -> None:
    a = _run("delta-mpc", "f1", sbw2_gains["5.2"], duration=3.0).result
    b = _run("q-mpc", "f1", sbw2_gains["5.2"], duration=3.0).result
    np.testing.assert_allclose(a.u, b.u, atol=1e-6)


def test_fault_estimate_converges_on_step_fault(sbw2_gains) -> None:
    """With friction and aligning torque off, f̂ is the fault alone (otherwise the estimator
    also, correctly, absorbs the input-equivalent friction torque F_c/H ≈ 0.033 V)."""
    res = run_controller(builtin("sbw2"), "delta-mpc", "f4-step", T=T, duration=10.0,
                         gains=sbw2_gains["5.2"], friction=False, aligning=False).result
    t, f, fh = res.t, res.fault, res.fault_estimate
    onset = t[np.argmax(np.abs(f) > 0)]
    late = (t > onset + 2.0) & (t < onset + 4.0)
    assert np.abs(f[late]).min() > 0
    # steady estimate within 20 % of the fault two seconds after the step
    assert np.median(np.abs(fh[late] - f[late])) < 0.2 * np.median(np.abs(f[late]))


def test_constraints_hold_every_step(sbw2_gains) -> None:
    for scen in ("f2", "f5"):
        res = _run("delta-mpc", scen, sbw2_gains["5.2"]).result
        assert np.all(np.abs(res.u) <= 2.5 + 1e-9)
        assert np.all(np.abs(np.diff(res.u)) <= 0.2 + 1e-9)


def test_qp_failure_holds_last_move() -> None:
    """A QP failure mid-run (NaN in the parameter) is survived: last move held, counted."""
    p = builtin("sbw2")
    m = c2delta(p, T)
    prog = build_program("classic-mpc", m, {"L": np.array([[50.0], [10.0]])}, scheme="5.3",
                         settings=MPCSettings())
    ctrl = ProgramController(prog, qp_solver="daqp")
    ctrl.reset()
    u = ctrl.step(0.0, 0.05, 0.0)
    assert abs(u) <= 0.2 + 1e-12
    u1 = ctrl.step(np.nan, 0.05, 0.0)  # NaN measurement poisons x̂ after this move ...
    assert ctrl.qp_failures == 0
    u2 = ctrl.step(0.0, 0.05, 0.0)  # ... so the next QP gets NaN in p: QPError -> hold
    assert ctrl.qp_failures == 1 and u2 == pytest.approx(u1) and np.isfinite(u2)


def test_cli_simulate_json_and_outputs(tmp_path) -> None:
    csv, png = tmp_path / "run.csv", tmp_path / "run.png"
    r = run_cli("simulate", "--controller", "delta-mpc", "--scenario", "f1", "--duration", "2",
                "-o", str(csv), "--plot", str(png), "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert set(data) >= {"metrics", "fault_estimation", "constraints", "settings"}
    assert set(data["metrics"]) >= {"mae", "sd", "rmse", "steering_performance"}
    assert data["constraints"]["qp_failures"] == 0
    assert csv.read_text().startswith("t,") and png.stat().st_size > 1000


@pytest.mark.parametrize(("args", "needle"), [
    (["--controller", "nope"], "--controller"),
    (["--scenario", "f99"], "scenario"),
    (["--duration", "0"], "duration"),
    (["--duration", "0.015"], "divide"),
    (["--T", "-1"], "--T"),
    (["--scheme", "9.9"], "--scheme"),
])
def test_cli_simulate_bad_input(tmp_path, args, needle) -> None:
    r = run_cli("simulate", *args, "-o", str(tmp_path / "x.csv"))
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "x.csv").exists()
