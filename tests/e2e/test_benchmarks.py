"""benchmarks/run.py: the JSON schema of a smoke run and the fxpmath peer's integers.

No timing assertions (performance numbers go to reports/benchmarks.md): the smoke run
(``--quick --smoke``: 1 repeat, tiny sizes) checks that every case runs and reports
the documented fields, and that the fixed-point case found the fxpmath peer's raw integers equal
to :class:`codegen.fixed.FixedController`'s. The peer itself is checked against the evaluator on
a small controller under several rounding/overflow configurations, and the comparison is shown
to detect a difference.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from codegen.fixed import FixedConfig, FixedController, plan_fixed
from codegen.program import Affine, Assign, Clamp, Input, Integrate, Program, State

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from benchmarks.fxpmath_peer import FxpPeer  # noqa: E402
from benchmarks.run import fixed_equal  # noqa: E402

REQUIRED = ("case", "ours", "peer", "peer_value", "unit", "speedup")
MACHINE = ("cpu", "cores", "python", "numpy", "cvxpy", "clarabel", "osqp", "daqp", "casadi",
           "gcc")
CASE_PREFIXES = ("lmi_theorem52", "qp_step", "controller_step_instructions/c-double-fgm",
                 "controller_step_instructions/c-fixed16-fgm",
                 "controller_step_instructions/c-fixed16-explicit",
                 "controller_step_m4/c-fixed16-explicit", "fixed_point_eval", "simulate_")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "benchmarks.md"
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick",
                        "--smoke", "--json", "-o", str(out)], capture_output=True, text=True,
                       timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout), out


def test_json_schema(smoke):
    data, _ = smoke
    assert set(data) >= {"machine", "results"}
    for k in MACHINE:
        assert k in data["machine"], k
    assert isinstance(data["machine"]["cores"], int)
    cases = [r["case"] for r in data["results"]]
    for pre in CASE_PREFIXES:
        assert any(c.startswith(pre) for c in cases), (pre, cases)
    for r in data["results"]:
        for k in REQUIRED:
            assert k in r, (r["case"], k)
        assert isinstance(r["unit"], str) and r["unit"]
        assert isinstance(r["met"], (bool, type(None)))
        assert isinstance(r["includes"], str) and r["includes"]
        for k in ("ours", "peer_value", "speedup"):
            assert r[k] is None or isinstance(r[k], (int, float)), (r["case"], k)
        if r["peer"] is None:
            assert r["peer_value"] is None and r["speedup"] is None
        if r["unit"] in ("s", "s/step") and r["speedup"] is not None:
            assert r["speedup"] == pytest.approx(r["peer_value"] / r["ours"], rel=1e-9)


def test_smoke_cases_measured_something(smoke):
    data, _ = smoke
    by = {r["case"]: r for r in data["results"]}
    assert by["lmi_theorem52"]["details"]["certificate_clarabel"]["holds"]
    fgm, exact = by["qp_step/fgm"], by["qp_step/active-set"]
    assert fgm["ours"] > 0 and fgm["peer_value"] > 0 and exact["ours"] > 0
    # the C that was timed computes what the Python reference computes
    assert fgm["details"]["c_move_vs_python_embedded_max_abs_u"] < 1e-9
    assert fgm["details"]["c_whole_step_vs_python_reference_max_abs_u"] < 1e-9
    assert exact["details"]["max_abs_u_vs_clarabel"] < 1e-6
    dbl = by["controller_step_instructions/c-double-fgm"]
    assert dbl["ours"] is None or dbl["ours"] > 100
    m4 = by["controller_step_m4/c-fixed16-explicit"]
    assert m4["ours"] > 100 and m4["details"]["median"] <= m4["ours"]
    sim = next(r for c, r in by.items() if c.startswith("simulate_"))
    assert sim["details"]["max_abs_u_difference"] < 1e-3


def test_fixed_point_case_checked_integers_equal(smoke):
    data, _ = smoke
    fx = next(r for r in data["results"] if r["case"] == "fixed_point_eval")
    assert fx["details"]["integers_equal"] is True, fx["details"]["mismatches"]
    assert fx["details"]["signal_comparisons"] > 0
    assert fx["speedup"] is not None


def test_report_written(smoke):
    _, out = smoke
    text = out.read_text(encoding="utf-8")
    assert "| case | ours | peer |" in text and "## Machine" in text
    assert "fixed_point_eval" in text


def _small_program() -> Program:
    """Observer-like δ loop: affine with bias, clamp, integrate, assign (2 states)."""
    T = 0.01
    A = np.array([[-3.0, 1.5], [0.7, -0.2]])
    B = np.array([[2.0], [-1.0]])
    ops = (Affine("e", ((np.eye(1), "y"), (-np.array([[1.0, 0.3]]), "x"))),
           Affine("dx", ((A, "x"), (B, "u_prev"), (np.array([[0.8], [0.1]]), "e")),
                  bias=np.array([[0.05], [-0.02]])),
           Integrate("x", "dx", T),
           Affine("u_raw", ((np.array([[-1.2, 0.4]]), "x"), (np.array([[3.0]]), "e"))),
           Clamp("u", "u_raw", -0.5, 0.5),
           Assign("u_prev", "u"))
    return Program(inputs=(Input("y", 1, 1.0),),
                   states=(State("x", np.zeros((2, 1)), 2.0),
                           State("u_prev", np.zeros((1, 1)), 0.5)),
                   ops=ops, outputs=("u",), T=T, operator="delta",
                   ranges={"e": 3.0, "dx": 10.0, "u_raw": 6.0, "u": 0.5})


@pytest.mark.parametrize("cfg", [FixedConfig(16), FixedConfig(12, rounding="around"),
                                 FixedConfig.all_at(8, overflow="wrap", margin_bits=0),
                                 FixedConfig.all_at(10, rounding="trunc"),
                                 FixedConfig(8, rounding="ceil")],
                         ids=["16", "12-around", "8-wrap", "10-trunc", "8-ceil"])
def test_fxpmath_peer_equals_evaluator(cfg):
    prog = _small_program()
    plan = plan_fixed(prog, cfg)
    rng = np.random.default_rng(3)
    ys = np.repeat(rng.uniform(-1.2, 1.2, 12), 3)  # beyond the range: input saturation too
    eq = fixed_equal(plan, {"y": ys.reshape(-1, 1)}, len(ys))
    assert eq["equal"], eq["mismatches"]
    assert eq["signals_compared"] >= 5 * len(ys)


def test_comparison_detects_a_difference():
    prog = _small_program()
    a, b = plan_fixed(prog, FixedConfig(12)), plan_fixed(prog, FixedConfig(12, rounding="ceil"))
    ours, peer = FixedController(a), FxpPeer(b)
    ys = np.linspace(-0.9, 0.9, 20)
    diff = [not np.array_equal(ours.step_raw(y=y), peer.step_raw(y=y)) for y in ys]
    assert any(diff)
