"""Frama-C EVA proofs of generated C (codegen.prove) on small fixture programs.

Fixed-point targets: 0 alarms over an unbounded run with every raw input, full coverage of the
step, verdict "proven".  Float targets: 0 alarms for one step from the state box; the PD
controller's box is shown invariant ("proven"); the fixture δ-MPC has no declared state limits
(unlike the sbw_design controllers: tests/e2e/test_prove_cli.py), so its box is not, and its
verdict must say so.
The check can fail: a generated file with an injected signed overflow, and one with an
out-of-bounds index, are reported at their line.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from codegen.build import emit_float_c
from codegen.fixed_c import emit_fixed_c
from codegen.prove import PROOF_FILE, prove

from .fixtures import QP_ITERS, expanded

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(shutil.which("frama-c") is None,
                                 reason="frama-c not installed (Debian package frama-c-base)")]

FIXED = ("c-fixed16", "c-fixed32")
FLOAT = ("c-double", "c-float")
CASES = ([(t, c) for t in FIXED for c in ("delta-mpc-5.4", "delta-mpc-5.3", "minimax", "pd")]
         + [(t, c) for t in FLOAT for c in ("delta-mpc-5.4", "pd")])


def _emit(name: str, target: str, out: Path) -> Path:
    prog = expanded(name)
    if target in FIXED:
        return emit_fixed_c(prog, None, None, out, target, n_vectors=20, qp_iters=QP_ITERS)
    return emit_float_c(prog, out, target, n_vectors=20, qp_iters=QP_ITERS)


@pytest.mark.parametrize(("target", "name"), CASES)
def test_generated_code_has_no_alarm(tmp_path: Path, target: str, name: str) -> None:
    d = _emit(name, target, tmp_path / "c")
    res = prove(d)
    assert not res.verdict.startswith("error"), res.log_tail
    assert res.alarms == [], [(a.file, a.line, a.kind, a.property) for a in res.alarms]
    assert res.seconds < 120, f"{target} {name}: {res.seconds} s"
    on_disk = json.loads((d / PROOF_FILE).read_text(encoding="utf-8"))
    assert on_disk["verdict"] == res.verdict and on_disk["command"].startswith("cd ")
    assert on_disk["analyser"].startswith("Frama-C ")
    if target in FIXED:
        assert res.verdict == "proven", res.reasons
        assert res.step_coverage == 1.0
        assert all(ch["raw_min"] < 0 < ch["raw_max"] for ch in res.assumptions["inputs"])
    elif name == "pd":
        assert res.verdict == "proven", res.reasons
        assert any("invariant" in c for c in res.claims)
    else:  # without declared limits the observer and nominal-model box is not one-step
        # invariant: never claimed
        assert res.verdict.startswith("not proven"), res.verdict
        assert any("box invariance not shown" in r for r in res.reasons)
        assert any("outputs are finite" in c for c in res.claims)


def _inject(d: Path, line_text: str) -> int:
    """Insert ``line_text`` before the step's ``return 0;``; returns its line number."""
    src = (d / "sbw_ctrl.c").read_text(encoding="utf-8").splitlines()
    start = next(i for i, s in enumerate(src) if s.startswith("int sbw_ctrl_step("))
    ret = next(i for i in range(start, len(src)) if src[i].strip() == "return 0;")
    src.insert(ret, line_text)
    (d / "sbw_ctrl.c").write_text("\n".join(src) + "\n", encoding="utf-8")
    return ret + 1


@pytest.mark.parametrize(("bug", "kinds"), [
    ("    { volatile int32_t sbw_bug = (int32_t)y[0] * 70000; (void)sbw_bug; }",
     {"signed_overflow"}),
    ("    s->v_e[y[0] & 1] = 0;", {"index_bound", "mem_access"}),
])
def test_injected_bug_is_reported_at_its_line(tmp_path: Path, bug: str, kinds: set[str]) -> None:
    d = _emit("pd", "c-fixed16", tmp_path / "c")
    line = _inject(d, bug)
    res = prove(d)
    assert res.verdict.startswith("not proven"), res.verdict
    hits = [a for a in res.alarms if a.file == "sbw_ctrl.c" and a.line == line]
    assert hits and {a.kind for a in hits} <= kinds, [
        (a.file, a.line, a.kind) for a in res.alarms]
