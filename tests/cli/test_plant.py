"""`sbw-design plant show` through the real console script, including every bad-input class."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin
from tests.conftest import run_cli
from tests.sbw_design.model.test_plant import TOML_OK


def test_show_json_with_T() -> None:
    r = run_cli("plant", "show", "sbw2", "--T", "0.01", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert set(data) >= {"name", "states", "inputs", "outputs", "A", "B", "C", "E", "delta",
                         "shift"}
    d = c2delta(builtin("sbw2"), 0.01)
    np.testing.assert_allclose(data["delta"]["A"], d.A)
    np.testing.assert_allclose(data["shift"]["A"], np.eye(2) + 0.01 * d.A)
    assert data["delta"]["T"] == 0.01


def test_show_table_mentions_conditioning() -> None:
    r = run_cli("plant", "show", "sbw6", "--T", "0.001")
    assert r.returncode == 0, r.stderr
    assert "conditioning" in r.stdout and "front_wheel_angle" in r.stdout


def test_python_dash_m() -> None:
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "sbw_design", "plant", "show", "sbw2", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["name"] == "sbw2"


def _bad(tmp_path, text: str) -> str:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    return str(f)


@pytest.mark.parametrize(
    ("make_args", "needle"),
    [
        (lambda tp: ["plant", "show", "nosuchplant"], "sbw2, sbw6"),
        (lambda tp: ["plant", "show", _bad(tp, "name = [")], "malformed TOML"),
        (lambda tp: ["plant", "show", _bad(tp, TOML_OK.replace("C = [[0.0, 1.0]]", ""))],
         "continuous.C"),
        (lambda tp: ["plant", "show", _bad(tp, TOML_OK.replace("-5.02", "nan"))], "continuous.A"),
        (lambda tp: ["plant", "show", _bad(tp, TOML_OK.replace("33.7", "-inf"))], "continuous.B"),
        (lambda tp: ["plant", "show", _bad(tp, TOML_OK.replace("[[33.7], [0.0]]", "[[33.7]]"))],
         "continuous.B"),
        (lambda tp: ["plant", "show", "sbw2", "--T", "0"], "--T"),
        (lambda tp: ["plant", "show", "sbw2", "--T", "-0.1"], "--T"),
        (lambda tp: ["plant", "show", "sbw2", "--T", "inf"], "--T"),
        (lambda tp: ["plant", "show", "sbw2", "--T", "nan"], "--T"),
        (lambda tp: ["plant", "show", str(tp / "missing.toml")], "not found"),
    ],
)
def test_bad_input_exit_2_one_line(tmp_path, make_args, needle: str) -> None:
    r = run_cli(*make_args(tmp_path), cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert r.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) in ([], ["bad.toml"])
