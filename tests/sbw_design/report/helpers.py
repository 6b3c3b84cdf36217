"""Test helpers of the report tests: toy tasks for the scheduler (module level, so worker
processes can import them), a PATH without some tools, and the checks of a whole written
report (used on the report the README's first command writes)."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from sbw_design.report.build import SCHEMA
from sbw_design.report.compute import Computed, Context
from sbw_design.report.registry import sections
from sbw_design.report.render import markdown_of


def square(ctx: Context, inputs: Mapping[str, Any]) -> int:
    """A shared value."""
    return 7 * 7


def uses_square(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """A part that needs ``square`` and draws from the seeded generator."""
    return Computed({"v": inputs["square"] + 1, "draw": float(ctx.rng(3).normal())})


def boom(ctx: Context, inputs: Mapping[str, Any]) -> int:
    """A shared task that fails."""
    raise RuntimeError("boom")


def path_without(hidden: Iterable[str], where: Path) -> str:
    """A PATH of one directory holding links to every program on the current PATH except
    ``hidden`` (as on a machine where those are not installed)."""
    hidden = set(hidden)
    where.mkdir(parents=True, exist_ok=True)
    for d in os.environ.get("PATH", "").split(os.pathsep):
        if not d or not os.path.isdir(d):
            continue
        for name in os.listdir(d):
            src, dst = Path(d) / name, where / name
            if name in hidden or dst.exists() or not os.access(src, os.X_OK):
                continue
            dst.symlink_to(src)
    return str(where)


def check_report(out: Path, *, quick: bool) -> dict[str, Any]:
    """A written report is whole: every file, every section without errors, failed checks
    shown as failed, self-contained HTML, the Markdown re-rendered from results.json alone."""
    for name in ("index.html", "report.md", "results.json", "plant_bode.png", "poles_thm51.png",
                 "freq_thm52.png", "fig5_5.png", "wordlength_sweep.png"):
        assert (out / name).is_file(), name
    res = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert res["schema"] == SCHEMA and res["quick"] is quick
    assert list(res["sections"]) == [s.id for s in sections(quick)]
    assert not [s for s, v in res["sections"].items() if v.get("errors")]
    errata = res["sections"]["errata"]["data"]
    assert errata["n_assumptions"] > 0 and errata["n_errata"] > 0
    html = (out / "index.html").read_text(encoding="utf-8")
    assert html.count('class="fail"') == res["summary"]["fail"]  # failures shown, never hidden
    assert "http://" not in html and "https://" not in html  # self-contained
    md = (out / "report.md").read_text(encoding="utf-8")
    assert markdown_of(res) == md
    assert "Assumptions:" in md and "## Thesis errata and our assumptions" in md
    return res


def check_committed_is_current(fresh: dict[str, Any], committed_dir: Path) -> None:
    """The committed report was written by this code: same schema, version, sections, the
    same claims with the same outcomes (PASS, FAIL, SKIPPED) as a fresh full run, and the same
    proofs of the generated C: each program's verdict, alarms, step coverage and stated
    claims (which name the state limits the proof assumed).  Numbers may differ in solve
    timings."""
    committed = json.loads((committed_dir / "results.json").read_text(encoding="utf-8"))
    assert committed["quick"] is False
    for key in ("schema", "tool_version"):
        assert committed[key] == fresh[key], key
    assert list(committed["sections"]) == list(fresh["sections"])
    outcome = {c["claim"]: c["status"] for c in fresh["checks"]}
    assert {c["claim"]: c["status"] for c in committed["checks"]} == outcome
    proofs = fresh["sections"]["prove"]["data"]
    assert proofs and all(p["verdict"] == "proven" and p["alarms"] == []
                          and p["step_coverage"] == 1.0 for p in proofs.values()), proofs
    keep = ("verdict", "alarms", "step_coverage", "claims")
    assert ({k: {f: p[f] for f in keep} for k, p in committed["sections"]["prove"]["data"].items()}
            == {k: {f: p[f] for f in keep} for k, p in proofs.items()})
