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
    else:  # the fast gradient's last move: EVA cannot carry its hull bound on un_prev
        assert res.verdict.startswith("not proven")
        assert any("box invariance not shown for un_prev" in x for x in res.reasons), res.reasons
        assert not any("no bound for" in x for x in res.reasons), res.reasons


@pytest.mark.parametrize("target", ["c-double", "c-float"])
def test_cli_delta_mpc_exact_qp_float_is_proven(tmp_path: Path, gains: Path, target: str) -> None:
    """The default float directory (exact active-set QP, thesis sizes): 0 alarms, every
    statement of the step reached, the box shown invariant (the nominal model and observer by
    their declared limits) and the QP work storage shown to stay in its set; the proof states
    the input ranges, the state box and the limits it assumed."""
    d = tmp_path / target
    assert run_cli("codegen", "--gains", str(gains), "--target", target, "-o",
                   str(d)).returncode == 0
    res = prove(d)
    assert res.alarms == [], [(a.file, a.line, a.kind, a.property) for a in res.alarms]
    assert res.verdict == "proven", res.reasons
    assert res.step_coverage == 1.0 and res.seconds < 120
    assert res.checks and all(c["shown"] for c in res.checks)
    a = res.assumptions
    assert {ch["channel"] for ch in a["inputs"]} == {"y[0]", "r[0]", "tau[0]"}
    assert all(b["source"] == "bound" for b in a["state_box"])
    assert set(a["state_limits"]) == {"xn", "xh", "fh"}
    assert a["qp_work_storage"] and "sbw_qp0_" in a["qp_work_storage"][0]
    assert any("declared state limits" in c and "QP work-storage" in c for c in res.claims)
    # the box of a limited state is its limit (rounded outward), by construction
    box = {b["state"]: b for b in a["state_box"]}
    hi = a["state_limits"]["xn"]["hi"][1]
    assert hi <= box["xn[1]"]["hi"] <= hi * (1 + 1e-5)


def test_prove_command_exit_codes(tmp_path: Path, gains: Path) -> None:
    """``sbw-design prove``: 0 when proven (pd, c-fixed32), 4 when not (δ-MPC c-float with
    the fast-gradient QP), 2 for a directory codegen did not write."""
    d = tmp_path / "pd"
    assert run_cli("codegen", "--gains", str(gains), "--target", "c-fixed32", "--controller",
                   "pd", "-o", str(d)).returncode == 0
    r = run_cli("prove", str(d))
    assert r.returncode == 0 and "proven" in r.stdout and "rerun: cd " in r.stdout, r.stderr
    assert (d / "proof.json").is_file()
    f = tmp_path / "float"
    assert run_cli("codegen", "--gains", str(gains), "--target", "c-float", "--qp", "fgm", "-o",
                   str(f)).returncode == 0
    r = run_cli("prove", str(f))
    assert r.returncode == 4 and "not proven" in r.stdout + r.stderr
    r = run_cli("prove", str(tmp_path))
    assert r.returncode == 2 and "not a directory written by sbw-design codegen" in r.stderr
    assert "Traceback" not in r.stderr


def test_injected_nonfinite_in_the_qp_solver_is_reported_at_its_line(tmp_path: Path,
                                                                      gains: Path) -> None:
    """The proof of the exact-QP directory can fail: an unguarded division inserted into the
    generated solver is reported at its line."""
    d = tmp_path / "bug"
    assert run_cli("codegen", "--gains", str(gains), "--target", "c-double", "-o",
                   str(d)).returncode == 0
    qp = d / "sbw_qp0_qp.c"
    src = qp.read_text(encoding="utf-8").splitlines()
    at = next(i for i, s in enumerate(src) if "m = w->mu[0] + amin" in s)  # the dual step
    src.insert(at, "    m = w->mu[0] / (w->mu[0] - lam[0]);")
    qp.write_text("\n".join(src) + "\n", encoding="utf-8")
    res = prove(d)
    assert res.verdict.startswith("not proven"), res.verdict
    hits = [a for a in res.alarms if a.file == "sbw_qp0_qp.c" and a.line == at + 1]
    assert hits and {a.kind for a in hits} <= {"is_nan_or_infinite"}, [
        (a.file, a.line, a.kind) for a in res.alarms]
