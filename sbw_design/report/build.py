"""``sbw-design reproduce``: compute every section, then write the report.

:func:`compute_results` runs the task graph (:mod:`sbw_design.report.compute`,
:mod:`sbw_design.report.registry`) and returns the results.json mapping (schema
``sbw-design/report/v2``: plain data only). :func:`write_report` then draws the figures from
that mapping and renders ``report.md`` and ``index.html`` from it, in a temporary directory
swapped into place only when complete, so an interrupted run leaves the previous report intact.
"""

from __future__ import annotations

import json
import platform
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from codegen.atomic import staged_directory
from sbw_design.design.gainfile import tool_version
from sbw_design.io import jsonable
from sbw_design.report.checks import TOOLS, counts
from sbw_design.report.compute import (
    Computed,
    Context,
    Progress,
    TaskResult,
    default_workers,
    failed_part,
    merge,
    run_tasks,
)

__all__ = ["DEFAULT_DIR", "SCHEMA", "compute_results", "write_report", "build_report",
           "is_report", "load_results"]

DEFAULT_DIR = Path("sbw-report")
SCHEMA = "sbw-design/report/v2"


def is_report(path: Path) -> bool:
    """True when ``path`` is a directory holding a report this tool wrote (its results.json)."""
    try:
        data = json.loads((path / "results.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and str(data.get("schema", "")).startswith("sbw-design/report/")


def load_results(path: Path) -> dict[str, Any]:
    """The results.json of a report directory."""
    return json.loads((Path(path) / "results.json").read_text(encoding="utf-8"))


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, bool | int | float | str)


def json_text(obj: Any, level: int = 0) -> str:
    """``obj`` as JSON, one key per line, lists of plain values (signals, table rows) on one
    line each, so the committed file stays readable and its diffs short."""
    pad, inner = " " * level, " " * (level + 1)
    if isinstance(obj, dict) and obj:
        items = [f"{inner}{json.dumps(str(k), ensure_ascii=False)}: {json_text(v, level + 1)}"
                 for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list) and obj and not all(_scalar(v) for v in obj):
        return "[\n" + ",\n".join(inner + json_text(v, level + 1) for v in obj) + "\n" + pad + "]"
    return json.dumps(obj, ensure_ascii=False)


def _section(sdef: Any, done: Mapping[str, TaskResult]) -> dict[str, Any]:
    """One section's stored form from its parts' results."""
    parts: list[Computed] = []
    errors: dict[str, str] = {}
    for p in sdef.parts:
        r = done[p.name]
        if r.error:
            errors[p.name] = r.error
            parts.append(failed_part(f"{sdef.title} / {p.name}", f"#{sdef.id}", r.error))
            parts[-1] = Computed({}, parts[-1].checks)
        else:
            parts.append(r.value)
    m = merge(parts)
    sec: dict[str, Any] = {"title": sdef.title, "data": m.data, "figures": m.figures,
                           "checks": [c.to_dict(sdef.id) for c in m.checks],
                           "parts": [p.name for p in sdef.parts]}
    if errors:
        sec["errors"] = errors
    return sec


def _timing(sdefs: list[Any], done: Mapping[str, TaskResult], workers: int,
            wall: float) -> dict[str, Any]:
    part_names = {p.name for s in sdefs for p in s.parts}
    return {"workers": workers, "wall_s": round(wall, 2),
            "compute_s": round(sum(r.seconds for r in done.values()), 2),
            "cpu_s": round(sum(r.cpu for r in done.values()), 2),
            "sections": {s.id: round(sum(done[p.name].seconds for p in s.parts), 2)
                         for s in sdefs},
            "sections_cpu": {s.id: round(sum(done[p.name].cpu for p in s.parts), 2)
                             for s in sdefs},
            "shared": {n: round(r.seconds, 2) for n, r in done.items() if n not in part_names},
            "tasks": {n: {"seconds": round(r.seconds, 2), "cpu": round(r.cpu, 2),
                          "start": round(r.start, 2), "end": round(r.end, 2)}
                      for n, r in done.items()}}


def compute_results(*, quick: bool = False, workers: int | None = None,
                    only: tuple[str, ...] | None = None, seed: int = 20261213,
                    progress: Callable[[Progress], None] | None = None) -> dict[str, Any]:
    """Run the sections (all, or the ids in ``only``) and return the results.json mapping
    (JSON-normalised: what a saved results.json reads back as)."""
    from sbw_design.report.registry import tasks

    workers = workers or default_workers()
    sdefs, graph = tasks(quick, only)
    work = tempfile.mkdtemp(prefix="sbw-report-work-")
    t0 = time.perf_counter()
    try:
        done = run_tasks(Context(quick=quick, seed=seed, work=work), graph, workers=workers,
                         progress=progress)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    wall = time.perf_counter() - t0
    sections = {s.id: _section(s, done) for s in sdefs}
    checks = [c for s in sections.values() for c in s.pop("checks")]
    results = {"schema": SCHEMA, "quick": quick, "tool_version": tool_version(), "seed": seed,
               "summary": counts(checks), "checks": checks, "sections": sections,
               "tools": {n: t.present() for n, t in TOOLS.items()},
               "python": platform.python_version(),
               "timing": _timing(sdefs, done, workers, wall)}
    return json.loads(json.dumps(jsonable(results)))


def write_report(results: dict[str, Any], out_dir: Path) -> Path:
    """Draw the figures and render report.md and index.html from ``results``, then write
    them with results.json atomically into ``out_dir`` (a previous report there is replaced);
    the drawing and rendering time is added to ``results["timing"]["render_s"]``."""
    from sbw_design.report.figures import draw_all
    from sbw_design.report.render import html_of, markdown_of

    t0 = time.perf_counter()
    with staged_directory(out_dir, replace=True) as tmp:
        figures = {n: f for s in results["sections"].values() for n, f in s["figures"].items()}
        draw_all(figures, tmp)
        (tmp / "report.md").write_text(markdown_of(results), encoding="utf-8")
        (tmp / "index.html").write_text(html_of(results), encoding="utf-8")
        results["timing"]["render_s"] = round(time.perf_counter() - t0, 2)
        (tmp / "results.json").write_text(json_text(results) + "\n", encoding="utf-8")
    return out_dir


def build_report(out_dir: Path, *, quick: bool = False, workers: int | None = None,
                 progress: Callable[[Progress], None] | None = None) -> dict[str, Any]:
    """Compute every section and write the report into ``out_dir``; returns the results.
    (Whether ``out_dir`` may be replaced is the caller's decision: see ``cli/reproduce``.)"""
    results = compute_results(quick=quick, workers=workers, progress=progress)
    write_report(results, out_dir)
    return results
