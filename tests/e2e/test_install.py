"""A non-editable install works on its own: ``pip install .`` into a fresh virtual environment
(no editable link, no PYTHONPATH), then ``sbw-design reproduce --quick`` from an unrelated
directory writes a report with every section and the assumptions."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _env() -> dict[str, str]:
    """The environment less anything that would point Python at the source tree."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("VIRTUAL_ENV", "PYTHON"))}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if ".venv" not in p)
    return {**env, "MPLBACKEND": "Agg"}


def test_installed_package_reproduces_from_an_unrelated_directory(tmp_path: Path) -> None:
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, env=_env())
    r = subprocess.run([str(venv / "bin" / "pip"), "install", "-q", "-c",
                        str(ROOT / "constraints.txt"), str(ROOT)], capture_output=True,
                       text=True, env=_env(), timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    where = subprocess.run([str(venv / "bin" / "python"), "-c",
                            "import sbw_design, codegen; print(sbw_design.__file__); "
                            "print(codegen.__file__)"], cwd=elsewhere, capture_output=True,
                           text=True, env=_env(), check=True).stdout.split()
    assert all(str(venv) in w for w in where), where  # the installed copy, not the checkout
    out = tmp_path / "r"
    r = subprocess.run([str(venv / "bin" / "sbw-design"), "reproduce", "--quick", "-o",
                        str(out)], cwd=elsewhere, capture_output=True, text=True, env=_env(),
                       timeout=1800)
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    res = json.loads((out / "results.json").read_text())
    from sbw_design.report.registry import sections

    assert list(res["sections"]) == [s.id for s in sections(True)]
    assert not [s for s, v in res["sections"].items() if v.get("errors")]
    errata = res["sections"]["errata"]["data"]
    assert errata["n_assumptions"] > 0 and errata["n_errata"] > 0
    md = (out / "report.md").read_text()
    assert "Assumptions:" in md and "## Thesis errata and our assumptions" in md
    assert not list(elsewhere.iterdir())  # nothing written where it was run
