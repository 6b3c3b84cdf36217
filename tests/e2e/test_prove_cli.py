"""codegen.prove on directories written by the real ``sbw-design codegen`` (thesis sizes:
Ny = 20, Nu = 4, 40 QP iterations)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from codegen.meta import META_FILE
from codegen.prove import ProofResult, prove
from tests.conftest import run_cli

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(shutil.which("frama-c") is None,
                                 reason="frama-c not installed (Debian package frama-c-base)")]


def _synth(tmp_path_factory: pytest.TempPathFactory, theorem: str) -> Path:
    """A gain file of ``theorem`` for sbw2 at T = 0.01 s (``sbw-design synth``)."""
    out = tmp_path_factory.mktemp("gains") / f"k{theorem.replace('.', '')}.json"
    r = run_cli("synth", "--theorem", theorem, "--plant", "sbw2", "--T", "0.01", "-o", str(out))
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def gains(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _synth(tmp_path_factory, "5.2")


@pytest.fixture(scope="module")
def gains53(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Theorem 5.3 gains (K, L, H): what the minimax controller reads."""
    return _synth(tmp_path_factory, "5.3")


#: controller → the states its float C limits in place (sbw_design.control.limits)
LIMITED = {"q-mpc": {"xn", "xh", "fh"}, "minimax": {"xn", "xh", "fh"}, "classic-mpc": {"xh"}}


@pytest.mark.parametrize("target", ["c-float", "c-fixed16", "c-fixed32"])
@pytest.mark.parametrize("controller", ["minimax"])
def test_cli_other_mpc_controllers_are_proven(tmp_path: Path, gains: Path, gains53: Path,
                                              controller: str, target: str) -> None:
    """Minimax (Theorem 5.3 gains) with each target's default QP realisation: 0 alarms, every
    statement of the step reached, under 2 min (c-double, the same C in double, is proven in
    the benchmarks' prove_time rows); on c-float (exact active-set QP)
    the box is shown invariant with the declared limits of the nominal model and observer
    named in the claim and the QP work storage shown to stay in its set, and the proof states
    the input ranges, the state box (a limited state's box is its limit) and the limits it
    assumed.
    δ-MPC, q-MPC, classic MPC (whose claim names only the observer, update ρ(|M|) = 1.1) and
    PD are proven on all four targets by the report the README's first command writes, and
    tests/e2e/test_readme.py holds each of those proofs (verdict, alarms, coverage, claims)
    to the committed report's."""
    res = _codegen_prove(tmp_path / f"{controller}-{target}", gains, gains53, controller,
                         target)
    assert res.controller.startswith(controller)
    assert res.alarms == [], [(a.file, a.line, a.kind, a.property) for a in res.alarms]
    assert res.verdict == "proven", res.reasons
    assert res.step_coverage == 1.0 and res.seconds < 120
    if target.startswith("c-fixed"):
        return
    a = res.assumptions
    assert all(b["source"] == "bound" for b in a["state_box"])
    assert set(a["state_limits"]) == LIMITED[controller]
    assert res.checks and all(c["shown"] for c in res.checks)
    assert {ch["channel"] for ch in a["inputs"]} == {"y[0]", "r[0]", "tau[0]"}
    assert a["qp_work_storage"] and "sbw_qp0_" in a["qp_work_storage"][0]
    assert any("declared state limits" in c and "QP work-storage" in c
               for c in res.claims), res.claims
    # the box of a limited state is its limit (rounded outward), by construction
    box = {b["state"]: b for b in a["state_box"]}
    hi = a["state_limits"]["xn"]["hi"][1]
    assert hi <= box["xn[1]"]["hi"] <= hi * (1 + 1e-5)


#: the explicit law's parameter box for sbw2, p = [x; u_prev; r; f̂; τ_a] (about the box the
#: fixed-point targets take by default: 4 × a float run's largest |x|, declared ranges else)
EXPLICIT_BOX = "-27:27,-3.6:3.6,-2.5:2.5,-0.8:0.8,-1:1,-400:400"


def _codegen_prove(d: Path, gains: Path, gains53: Path, controller: str, target: str,
                   *qp: str) -> ProofResult:
    """``sbw-design codegen`` of ``controller`` for ``target`` (extra ``qp`` options) into
    ``d``, then the proof of the directory."""
    g = gains53 if controller == "minimax" else gains
    r = run_cli("codegen", "--gains", str(g), "--target", target, "--controller", controller,
                "-o", str(d), *qp)
    assert r.returncode == 0, r.stderr
    return prove(d)


#: the explicit law's C is one template for every controller and both float types (only the
#: surrounding program, proven with its default QP by the report or above, the real type and
#: the box differ): δ-MPC on c-float; the others prove the same way (docs/mpc.md)
EXPLICIT_CASES = [("delta-mpc", "c-float")]


@pytest.mark.parametrize(("controller", "target"), EXPLICIT_CASES)
def test_cli_explicit_qp_float_is_proven(tmp_path: Path, gains: Path, gains53: Path,
                                         controller: str, target: str) -> None:
    """``--qp explicit`` on the float targets: the law's move is clamped to the first-move
    box in the C (and its twin), so the move, and with it un_prev, stays in its box; outside
    the law's box the rolled online solver serves the step (its storage joins the
    induction)."""
    d = tmp_path / target
    res = _codegen_prove(d, gains, gains53, controller, target, "--qp", "explicit",
                         "--qp-box", EXPLICIT_BOX)
    assert "EX_MOVE" in (d / "sbw_qp0_qp.c").read_text(encoding="utf-8")
    assert res.alarms == [], [(a.file, a.line, a.kind, a.property) for a in res.alarms]
    assert res.verdict == "proven", res.reasons
    assert res.step_coverage == 1.0 and res.seconds < 120
    assert set(res.assumptions["state_limits"]) == LIMITED.get(controller, {"xn", "xh", "fh"})


@pytest.mark.parametrize(("controller", "target"), [
    ("delta-mpc", "c-double"), ("delta-mpc", "c-float"), ("delta-mpc", "c-fixed16"),
    ("minimax", "c-float")])
def test_cli_fast_gradient_is_proven(tmp_path: Path, gains: Path, gains53: Path,
                                     controller: str, target: str) -> None:
    """``--qp fgm``: the last move u = clamp(u_prev + du, u_min, u_max) keeps un_prev in its
    box (EVA's intervals cannot see that u_prev + du lies between u_prev and u1).  The fast
    gradient's C is one template; δ-MPC on three targets and minimax (its own QP form) cover
    it, and the q-MPC and classic MPC programs are proven with their default QP."""
    res = _codegen_prove(tmp_path / target, gains, gains53, controller, target, "--qp", "fgm")
    assert res.alarms == [], [(a.file, a.line, a.kind) for a in res.alarms]
    assert res.verdict == "proven", res.reasons
    assert res.step_coverage == 1.0 and res.seconds < 120


def test_prove_command_exit_codes(tmp_path: Path, gains: Path) -> None:
    """``sbw-design prove``: 0 when proven (pd, c-fixed32), 4 when not (δ-MPC c-float whose
    metadata's box for un_prev was shrunk below the move range), 2 for a directory codegen
    did not write."""
    d = tmp_path / "pd"
    assert run_cli("codegen", "--gains", str(gains), "--target", "c-fixed32", "--controller",
                   "pd", "-o", str(d)).returncode == 0
    r = run_cli("prove", str(d))
    assert r.returncode == 0 and "proven" in r.stdout and "rerun: cd " in r.stdout, r.stderr
    assert (d / "proof.json").is_file()
    f = tmp_path / "float"
    assert run_cli("codegen", "--gains", str(gains), "--target", "c-float", "--qp", "fgm", "-o",
                   str(f)).returncode == 0
    meta = json.loads((f / META_FILE).read_text(encoding="utf-8"))
    box = meta["state_box"]["states"]["un_prev"]
    box["lo"], box["hi"] = [0.1 * v for v in box["lo"]], [0.1 * v for v in box["hi"]]
    (f / META_FILE).write_text(json.dumps(meta), encoding="utf-8")
    r = run_cli("prove", str(f))
    assert r.returncode == 4 and "not proven" in r.stdout + r.stderr
    assert "box invariance not shown for un_prev" in r.stdout + r.stderr
    r = run_cli("prove", str(tmp_path))
    assert r.returncode == 2 and "not a directory written by sbw-design codegen" in r.stderr
    assert "Traceback" not in r.stderr


def test_injected_nonfinite_in_the_qp_solver_is_reported_at_its_line(tmp_path: Path,
                                                                      gains: Path) -> None:
    """The proof of the exact-QP directory can fail: an unguarded division inserted into the
    generated solver is reported at its line (a short horizon, Ny = 6, Nu = 1: the same
    solver template, a fifth of the analysis time)."""
    d = tmp_path / "bug"
    assert run_cli("codegen", "--gains", str(gains), "--target", "c-double", "--Ny", "6",
                   "--Nu", "1", "-o", str(d)).returncode == 0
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
