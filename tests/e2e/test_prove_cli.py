"""codegen.prove on directories written by the real ``sbw-design codegen`` (thesis sizes:
Ny = 20, Nu = 4, 40 QP iterations)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from codegen.prove import prove
from tests.conftest import run_cli

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(shutil.which("frama-c") is None,
                                 reason="frama-c not installed (Debian package frama-c-base)")]


@pytest.fixture(scope="module")
def gains(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("gains") / "k52.json"
    r = run_cli("synth", "--theorem", "5.2", "--plant", "sbw2", "--T", "0.01", "-o", str(out))
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.parametrize("target", ["c-fixed16", "c-float"])
def test_cli_delta_mpc(tmp_path: Path, gains: Path, target: str) -> None:
    d = tmp_path / target
    qp = ["--qp", "fgm"] if target == "c-float" else []  # the fast-gradient QP
    r = run_cli("codegen", "--gains", str(gains), "--target", target, "-o", str(d), *qp)
    assert r.returncode == 0, r.stderr
    res = prove(d)
    assert res.alarms == [], [(a.file, a.line, a.kind) for a in res.alarms]
    if target == "c-fixed16":
        assert res.verdict == "proven", res.reasons
    else:  # the nominal model's angle has no bound under the declared τ_a range
        assert res.verdict.startswith("not proven")
        assert any("no bound for xn[1]" in x for x in res.reasons), res.reasons


def test_prove_command_exit_codes(tmp_path: Path, gains: Path) -> None:
    """``sbw-design prove``: 0 when proven (pd, c-fixed32), 4 when not (δ-MPC c-float: the
    nominal model's angle), 2 for a directory codegen did not write."""
    d = tmp_path / "pd"
    assert run_cli("codegen", "--gains", str(gains), "--target", "c-fixed32", "--controller",
                   "pd", "-o", str(d)).returncode == 0
    r = run_cli("prove", str(d))
    assert r.returncode == 0 and "proven" in r.stdout and "rerun: cd " in r.stdout, r.stderr
    assert (d / "proof.json").is_file()
    f = tmp_path / "float"
    assert run_cli("codegen", "--gains", str(gains), "--target", "c-float", "-o",
                   str(f)).returncode == 0
    r = run_cli("prove", str(f))
    assert r.returncode == 4 and "not proven" in r.stdout + r.stderr
    r = run_cli("prove", str(tmp_path))
    assert r.returncode == 2 and "not a directory written by sbw-design codegen" in r.stderr
    assert "Traceback" not in r.stderr


def test_cli_exact_qp_alarms_are_float_range_only(tmp_path: Path, gains: Path) -> None:
    """The default c-float directory (exact active-set QP): EVA reaches every statement of
    the step and reports no memory, division or conversion alarm; what it cannot show is that
    the floats of the active-set iteration stay finite (alarms in the solver file only)."""
    d = tmp_path / "exact"
    assert run_cli("codegen", "--gains", str(gains), "--target", "c-float", "-o",
                   str(d)).returncode == 0
    res = prove(d)
    assert res.verdict.startswith("not proven")
    assert res.alarms, "the active-set floats were expected to be out of EVA's reach"
    assert {(a.file, a.kind) for a in res.alarms} == {("sbw_qp0_qp.c", "is_nan_or_infinite")}
