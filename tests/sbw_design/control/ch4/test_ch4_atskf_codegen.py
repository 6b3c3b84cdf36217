"""The ATSKF fault-detection component as generated C from a plant: the recorded §4.3 run, the
float64 and bit-true programs against atskf.py on it, and ``sbw-design codegen --component
atskf`` (its C passes ``make test`` on golden vectors of the run) with its refusals."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from sbw_design.control.ch4.atskf_codegen import atskf_component
from sbw_design.model.plant import sbw2
from tests.conftest import run_cli


@pytest.fixture(scope="module")
def component():
    return atskf_component(sbw2(), 0.01)


def test_the_program_reproduces_the_recorded_filter(component):
    """599 updates of the §4.3 f1 loop (6 s): float64 program γ̂ within 1e-12 of atskf.py
    (seen 1.6e-15), x̂ within 1e-12, the alarm at every sample equal, raised after the fault
    at 3 s and latched."""
    c = component
    assert c.inputs["y"].shape == c.inputs["u"].shape == c.inputs["w"].shape == (599, 1)
    assert c.gaps["gamma"] <= 1e-12 and c.gaps["xhat"] <= 1e-12 and c.gaps["alarm_mismatches"] == 0
    al = c.reference["alarm"]
    k = int(np.argmax(al))
    assert 299 <= k < 320 and np.all(al[k:] == 1.0) and np.all(al[:k] == 0.0)


@pytest.mark.parametrize(("target", "g_tol"), [("c-fixed32", 0.01), ("c-fixed16", 0.03)])
def test_bit_true_component_alarm_equals_reference(component, target, g_tol):
    """The golden outputs of the fixed targets (ranges 2 × the float64 run): no overflow, the
    alarm equal to atskf.py's at every sample, γ̂ within 0.01 / 0.03 (seen 4.8e-3, 1.4e-2)."""
    from codegen.fixed import plan_fixed
    from codegen.fixed_c import target_config
    from codegen.fixed_eval import run_fixed
    from codegen.floateval import run_float

    c = component
    rng = {k: 2.0 * v for k, v in run_float(c.program, c.inputs).ranges.items()}
    r = run_fixed(plan_fixed(c.program, target_config(target), rng), c.inputs, log=False)
    assert r.counters["overflows"] == 0
    np.testing.assert_array_equal(r.outputs["alarm"][:, 0], c.reference["alarm"])
    assert np.max(np.abs(r.outputs["gamma"][:, 0] - c.reference["gamma"])) <= g_tol


@pytest.mark.parametrize("target", ["c-double", "c-fixed32"])
def test_cli_component_c_passes_its_golden_vectors(target, tmp_path):
    d = tmp_path / "atskf"
    r = run_cli("codegen", "--component", "atskf", "--plant", "sbw2", "--T", "0.01",
                "--target", target, "-o", str(d), "--vectors", "599")
    assert r.returncode == 0, r.stderr
    assert "0 alarm mismatches in 599 samples" in r.stdout
    m = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert m.returncode == 0 and m.stdout.count("PASS") == 2, m.stdout + m.stderr
    assert "599 steps" in m.stdout


@pytest.mark.parametrize(("args", "flag"), [
    (("--component", "kalman"), "--component"),
    (("--component", "atskf", "--gains", "g.json"), "--component"),
    (("--T", "0.01"), "--T"),
    ((), "--gains"),
])
def test_cli_component_refusals(args, flag, tmp_path):
    r = run_cli("codegen", "--target", "c-double", "-o", str(tmp_path / "o"), *args)
    assert r.returncode == 2 and flag in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()
