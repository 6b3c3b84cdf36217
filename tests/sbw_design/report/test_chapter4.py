"""The Chapter 4 report section: every ordering it checks holds in the thesis's own tables
(read from the data file), it computes and renders on a short plan, and its outcomes agree
with closed loops run here independently of the section's helpers."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sbw_design.io import jsonable
from sbw_design.report.compute import Context, merge
from sbw_design.report.doc import Document, SectionDoc, Table
from sbw_design.report.figures import draw_all
from sbw_design.report.render_md import to_markdown
from sbw_design.report.sections import chapter4 as c4
from sbw_design.report.sections import chapter4_checks as chk
from sbw_design.sim.faults import fault
from sbw_design.thesis.load import table


def _mid(v: float | tuple[float, float] | None) -> float:
    return float(np.mean(v)) if isinstance(v, tuple) else float(v)


def _thesis_43_rows(tid: str) -> list[dict]:
    onset = fault(c4.SCENARIOS_43[tid], "4.3").onset
    rows = []
    for a, t in chk.thesis_43(tid).items():
        for ctrl, key in (("atskf-mpc", "fdi"), ("ch4-mpc", "conv")):
            v = t[key]
            rows.append({"amplitude": a, "controller": ctrl, "mae": v["MAE"], "sd": v["SD"],
                         "onset": onset, "alarm": v["time"] if ctrl == "atskf-mpc" else None,
                         "dpp": _mid(v["DPP"]) if v["DPP"] is not None else math.nan})
    return rows


def _sweep_rows(tid: str) -> list[dict]:
    return [{"optimizer": "cpso", "Np": k[0], "Nc": k[1], "particles": k[2], "mae": v["MAE"],
             "sd": v["SD"]} for k, v in chk.thesis_sweep(tid).items()]


def test_every_checked_ordering_holds_in_the_thesis_tables() -> None:
    """Fed the thesis's own numbers, every ordering check passes: a FAIL in the report is a
    difference between our runs and the thesis, never a misread claim."""
    rows = {tid: _thesis_43_rows(tid) for tid in c4.SCENARIOS_43}
    checks = chk.checks_43(rows, [])
    assert len(checks) == 3 * 3 + 2 + 1
    swarms = [{"optimizer": c4.SWARMS[lab], "seed": 0, "mae": v["MAE"], "sd": v["SD"],
               "min_rel_gap": 0.0} for lab, v in chk.thesis_swarms().items()]
    checks += chk.checks_44(swarms, {"mae": 0.0})
    checks += chk.checks_45(_sweep_rows("4-5")) + chk.checks_46(_sweep_rows("4-6"))
    t47 = {k: {"mae": v["MAE"], "sd": v["SD"]} for k, v in chk.thesis_47().items()}
    checks += chk.checks_47({"mpc": t47["MPC"], "smpc": t47["SMPC"],
                             "smpc_cpso": t47["SMPC-CPSO"]})
    failed = [c.claim for c in checks if not c.passed]
    assert failed == [], failed
    assert table("4-4").row_names()[2].startswith("SMPC-CPSO")  # the labels SWARMS maps


def test_full_plan_is_every_printed_row() -> None:
    full, quick = c4.plan(False), c4.plan(True)
    assert len(full.horizons) == len(table("4-5").row_names())
    assert len(full.particles) == len(table("4-6").row_names())
    assert full.amplitudes == tuple(float(r.split(" / ")[-1].split()[0])
                                   for r in table("4-1").row_names())
    assert set(quick.horizons) < set(full.horizons) and c4.NOMINAL in quick.horizons
    assert quick.duration_44 < full.duration_44


TINY = c4.Plan(amplitudes=(16.0,), duration_43=6.0, duration_44=4.0, seeds=(0,),
               horizons=((4, 4, 10), (20, 4, 10), (24, 4, 10)), particles=(2, 6, 10))


@pytest.fixture(scope="module")
def tiny():
    """Every part of the section on a short plan and three of the swarms, in this process
    (designs: Theorem 5.2); the plan and swarms stay patched while the module's tests
    render."""
    from types import SimpleNamespace

    from sbw_design.model.plant import builtin
    from sbw_design.sim.run import design_gains

    mp = pytest.MonkeyPatch()
    mp.setattr(c4, "plan", lambda quick: TINY)
    mp.setattr(c4, "SWARMS", {k: c4.SWARMS[k] for k in ("SMPC-PSO", "SMPC-CPSO", "SMPC-HCLPSO")})
    try:
        ctx = Context(quick=True)
        g = design_gains("5.2", builtin("sbw2"), 0.01)
        inputs: dict = {"designs:5.2": {"sbw2@0.01": SimpleNamespace(gains=g)}}
        for t in c4.shared_tasks(True):
            inputs[t.name] = t.fn(ctx, inputs)
        m = merge([p.fn(ctx, inputs) for p in c4.parts(True)])
        yield json.loads(json.dumps(jsonable({"data": m.data, "figures": m.figures,
                                              "checks": [c.to_dict(c4.ID) for c in m.checks]})))
    finally:
        mp.undo()


def test_section_computes_and_renders(tiny, tmp_path: Path) -> None:
    assert tiny["checks"] and all(c["status"] in ("PASS", "FAIL") for c in tiny["checks"])
    blocks = c4.render(tiny["data"])
    doc = Document("t", (), Table(("a",), ()), (), (), Table(("a",), ()),
                   (SectionDoc(c4.ID, c4.TITLE, tuple(blocks)),))
    md = to_markdown(doc)
    for tid in ("4-1", "4-2", "4-3", "4-4", "4-5", "4-6", "4-7"):
        assert f"Table {tid}" in md
    assert "Chapter 5 δ-FTC" in md and "chapter4_ch5.png" in md
    # every failed check is explained where it fails
    for c in tiny["checks"]:
        if c["status"] == "FAIL":
            assert f"FAIL explained — {c['claim']}" in md, c["claim"]
    assert "not explained" not in md.lower()
    # thesis values come from the data file: Table 4-2's FDI MAE at 16 sin t is printed
    t42 = table("4-2")
    assert t42.cell(t42.row_names()[1], t42.col_names()[0]) in md
    (png,) = draw_all(tiny["figures"], tmp_path)
    assert png.stat().st_size > 10_000


def test_orderings_agree_with_independent_runs(tiny) -> None:
    """Table 4-2 (FDI-MPC vs MPC without FDI) and Table 4-7 (exact-QP SMPC vs FDI-MPC), run
    here with the controllers and numpy directly, give the section's numbers and outcomes."""
    from sbw_design.control.ch4.fdi_mpc import FDIMPC, conventional_settings
    from sbw_design.control.ch4.smpc import SMPC, SMPCSettings
    from sbw_design.model.plant import builtin
    from sbw_design.sim.closedloop import simulate_loop
    from sbw_design.sim.faults import scenario

    p = builtin("sbw2")
    sc = scenario("f2", "4.3", driver_amplitude=16.0)
    mae = {}
    for name, ctl in (("atskf-mpc", FDIMPC(p, 0.01)),
                      ("ch4-mpc", FDIMPC(p, 0.01, conventional_settings()))):
        r = simulate_loop(p, ctl, sc, T=0.01, duration=TINY.duration_43)
        mae[name] = float(np.mean(np.abs(r.reference - r.delta_f)))
    ours = {r["controller"]: r["mae"] for r in tiny["data"]["t43"]["4-2"]}
    assert ours == pytest.approx(mae, rel=1e-12)
    by = {c["claim"]: c for c in tiny["checks"]}
    claim = ("Table 4-2: FDI-MPC has a lower MAE than MPC without FDI at every driver torque")
    assert by[claim]["passed"] == (mae["atskf-mpc"] < mae["ch4-mpc"])
    smpc = SMPC(p, 0.01, replace(SMPCSettings(), optimizer="qp"))
    r = simulate_loop(p, smpc, "f1", T=0.01, duration=TINY.duration_44, section="4.4")
    e = r.reference - r.delta_f
    t47 = tiny["data"]["t47"]
    assert t47["smpc"]["mae"] == pytest.approx(float(np.mean(np.abs(e))), rel=1e-12)
    assert t47["smpc"]["sd"] == pytest.approx(float(np.std(e)), rel=1e-12)
    ok = t47["smpc"]["mae"] < t47["mpc"]["mae"] and t47["smpc"]["sd"] < t47["mpc"]["sd"]
    assert by["Table 4-7: SMPC beats MPC in MAE and SD (Case III)"]["passed"] == ok


def _significant(tok: str) -> int:
    return len(tok.split("e")[0].replace(".", "").lstrip("0"))


def test_design_note_copies_no_chapter4_table_number() -> None:
    """docs/chapter4.md refers to the report for Tables 4-1 … 4-7 instead of retyping them:
    no number of three or more significant digits printed in those tables appears in it."""
    import re

    from sbw_design.thesis.load import all_tables

    num = r"\d+(?:\.\d+)?(?:e-?\d+)?"
    printed = {float(tok) for t in all_tables() if t.id.startswith("4-")
               for row in t.cells for cell in row for tok in re.findall(num, cell)
               if _significant(tok) >= 3}
    doc = (Path(__file__).resolve().parents[3] / "docs" / "chapter4.md").read_text()
    hits = [m.group() for m in re.finditer(rf"(?<![\w.]){num}", doc)
            if _significant(m.group()) >= 3 and float(m.group()) in printed]
    assert hits == []
    assert "#chapter4" in doc and "codegen" in doc
