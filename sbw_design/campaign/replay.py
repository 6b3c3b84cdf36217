"""Re-run one campaign case exactly (``sbw-design simulate --case DIR CASE_ID``).

The case is rebuilt from the ``definition`` column of its result row (or, for a case without
a row, from the campaign's spec ``DIR/spec.toml`` with the paths recorded in
``DIR/campaign.json``), its gains are the campaign's gain file (``DIR/gains/``, verified
again), and it runs through the same :func:`sbw_design.campaign.runner.simulate_case`, so the
metrics equal the stored ones bit for bit (:attr:`Replay.matches`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from sbw_design.campaign.case import CaseDef, case_from_definition, enumerate_cases
from sbw_design.campaign.designs import design_all
from sbw_design.campaign.runner import metrics_row, resources_for, simulate_case
from sbw_design.campaign.spec import spec_from_dict
from sbw_design.campaign.store import read_results
from sbw_design.errors import InputError
from sbw_design.io import read_toml
from sbw_design.sim.closedloop import RunResult, summarize

__all__ = ["Replay", "find_case", "replay_case"]


@dataclass(frozen=True)
class Replay:
    """A replayed case: its definition, the run, its summary, the stored row (None when the
    case has no row yet) and whether every stored metric is reproduced exactly."""

    case: CaseDef
    result: RunResult
    summary: dict[str, Any]
    stored: dict[str, Any] | None
    matches: bool | None


def _from_spec(out: Path, case_id: str) -> CaseDef | None:
    manifest = out / "campaign.json"
    spec_file = out / "spec.toml"
    if not (manifest.is_file() and spec_file.is_file()):
        return None
    data = json.loads(manifest.read_text(encoding="utf-8"))
    files = data.get("spec", {}).get("plant_files", {}) | data.get("spec", {}).get(
        "scenario_files", {})
    raw = read_toml(spec_file, "--case", "campaign spec")
    for where in (raw, raw.get("grid", {})):
        for key in ("plant", "scenario"):
            v = where.get(key)
            if isinstance(v, str) and v in files:
                where[key] = files[v][0]
            elif isinstance(v, list):
                where[key] = [files[x][0] if isinstance(x, str) and x in files else x
                              for x in v]
    for c in enumerate_cases(spec_from_dict(raw, base=out)):
        if c.case_id == case_id:
            return c
    return None


def find_case(out_dir: str | Path, case_id: str) -> tuple[CaseDef, dict[str, Any] | None]:
    """The case ``case_id`` of the campaign in DIR and its stored row (InputError naming
    ``--case`` when DIR is no campaign or the id is unknown)."""
    out = Path(out_dir)
    if not out.is_dir():
        raise InputError("--case", f"{out} is not a campaign directory")
    df = read_results(out)
    hit = df[df["case_id"] == case_id]
    if len(hit):
        row = hit.iloc[0].to_dict()
        return case_from_definition(json.loads(row["definition"])), row
    case = _from_spec(out, case_id)
    if case is None:
        raise InputError("--case", f"no case {case_id!r} in the campaign {out}")
    return case, None


def _val(x: Any) -> float:
    return math.nan if x is None or x is pd.NA else float(x)


def _same(a: Any, b: Any) -> bool:
    """Equal floats, or both missing (None/NA/NaN)."""
    fa, fb = _val(a), _val(b)
    return (math.isnan(fa) and math.isnan(fb)) or fa == fb


def replay_case(out_dir: str | Path, case_id: str) -> Replay:
    """Re-run the case with the campaign's gains; compare with its stored row."""
    case, row = find_case(out_dir, case_id)
    designs = design_all([case], out_dir)
    run, _ = simulate_case(case, resources_for(case, designs))
    summ = summarize(run)
    summ["settings"].update({"case_id": case_id, "controller": case.controller,
                             "engine": case.engine, "qp": case.qp, "seed": case.seed})
    matches = None
    if row is not None and row.get("status") == "ok":
        got = metrics_row(summ)
        keys = ("mae", "rmse", "sd", "fe_rmse", "detection_delay", "u_max_abs", "du_max_abs")
        matches = all(_same(got[k], row[k]) for k in keys)
    return Replay(case, run, summ, row, matches)
