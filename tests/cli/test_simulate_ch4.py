"""``sbw-design simulate`` with the Chapter 4 controllers (§4.3 ATSKF + reconfigured MPC,
§4.4 SMPC with a seeded swarm), and their refusal by ``codegen``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sbw_design.control.ch4.factory import CH4_CONTROLLERS
from tests.conftest import run_cli


def _run(*args: str) -> dict:
    r = run_cli("simulate", *args, "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_atskf_mpc_detects_the_section_43_fault() -> None:
    s = _run("--controller", "atskf-mpc", "--scenario", "f1", "--duration", "6")
    assert s["settings"]["section"] == "4.3"
    fe = s["fault_estimation"]
    assert fe["detection_time"] is not None and not fe["false_alarm"]
    assert s["constraints"]["du_max_abs"] <= 0.2 + 1e-9


def test_smpc_cpso_is_reproducible_by_seed() -> None:
    a = _run("--controller", "smpc-cpso", "--duration", "2", "--seed", "3")
    b = _run("--controller", "smpc-cpso", "--duration", "2", "--seed", "3")
    c = _run("--controller", "smpc-cpso", "--duration", "2", "--seed", "4")
    assert a["metrics"] == b["metrics"]
    assert a["metrics"]["rmse"] != c["metrics"]["rmse"]
    assert a["settings"]["section"] == "4.4"


@pytest.fixture(scope="module")
def gains(tmp_path_factory) -> Path:
    g = tmp_path_factory.mktemp("gains") / "k52.json"
    assert run_cli("synth", "--theorem", "5.2", "--T", "0.01", "-o", str(g)).returncode == 0
    return g


@pytest.mark.parametrize("controller", sorted(CH4_CONTROLLERS))
def test_codegen_refuses_a_chapter4_controller(controller, gains, tmp_path) -> None:
    """Chapter 4 controllers run in Python only: codegen says so and writes nothing."""
    r = run_cli("codegen", "--gains", str(gains), "--target", "c-double", "--controller",
                controller, "-o", str(tmp_path / "c"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{controller} is a Chapter 4 closed-loop object, not a controller program" in r.stderr
    assert "sbw-design simulate" in r.stderr
    assert not (tmp_path / "c").exists()
