"""``sbw-design reproduce``: the verification report on the built-in default."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    SpinnerColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from sbw_design.errors import InputError
from sbw_design.report.build import DEFAULT_DIR, compute_results, is_report, write_report
from sbw_design.report.compute import Progress as RunProgress
from sbw_design.report.compute import default_workers


def _section_of(quick: bool) -> tuple[dict[str, str], dict[str, int]]:
    """Task name -> section id (parts only) and the number of parts per section."""
    from sbw_design.report.registry import sections

    owner, n = {}, {}
    for s in sections(quick):
        n[s.id] = len(s.parts)
        owner.update({p.name: s.id for p in s.parts})
    return owner, n


def reproduce(
    out: Annotated[Path, typer.Option(
        "-o", "--out", help="Output directory (a previous report there is replaced).")
    ] = DEFAULT_DIR,
    quick: Annotated[bool, typer.Option(
        "--quick", help="Shorter runs (about half the work of the full report).")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace an existing directory that is not a previous report.")] = False,
    workers: Annotated[int, typer.Option(
        "--workers", help="Worker processes (default: one per core); the results do not "
                          "depend on it.")] = 0,
) -> None:
    """Run every design, simulation, word-length study, code-generation and proof check on the
    built-in default (sbw2, thesis settings) and write index.html, report.md, results.json and
    figures (default ./sbw-report/). Independent sections run in parallel processes; the report
    is built in a temporary directory and swapped in when complete."""
    if (out.exists() or out.is_symlink()) and not out.is_dir():
        raise InputError("--out", f"{out} exists and is not a directory")
    if out.exists() and not (force or is_report(out)):
        raise InputError("--out", f"{out} exists and is not a previous report; pass --force to "
                                  "replace it")
    if workers < 0:
        raise InputError("--workers", f"must be ≥ 1 (0: one per core), got {workers}")
    n_workers = workers or default_workers()
    con = Console(stderr=True)
    owner, n_parts = _section_of(quick)
    finished: dict[str, int] = dict.fromkeys(n_parts, 0)
    with Progress(SpinnerColumn(), TextColumn("[bold]{task.fields[sections]}[/bold] sections"),
                  BarColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                  TextColumn("ETA"), TimeRemainingColumn(), console=con,
                  transient=False) as prog:
        task = prog.add_task("starting", total=1.0, sections=f"0/{len(n_parts)}")

        def step(p: RunProgress) -> None:
            if p.finished in owner:
                finished[owner[p.finished]] += 1
            done = sum(finished[s] == n_parts[s] for s in n_parts)
            running = ", ".join(p.running) or "-"
            prog.update(task, total=p.weight_total, completed=p.weight_done,
                        sections=f"{done}/{len(n_parts)}", description=f"running: {running}")

        results = compute_results(quick=quick, workers=n_workers, progress=step)
        prog.update(task, description="drawing figures, writing the report")
        write_report(results, out)
        prog.update(task, description="done")
    s, t = results["summary"], results["timing"]
    con.print(f"report: {out / 'index.html'}  ({s['total']} checks: {s['pass']} passed, "
              f"{s['fail']} failed, {s['skipped']} skipped; {t['wall_s']:.0f} s on "
              f"{t['workers']} workers + {t['render_s']:.0f} s figures and rendering)")
    for c in results["checks"]:
        if c["status"] == "FAIL":
            con.print(f"[red]FAIL[/red] {c['claim']}: {c['detail']}")
        elif c["status"] == "SKIPPED":
            con.print(f"[yellow]SKIPPED[/yellow] {c['claim']}: {c['detail']} ({c['install']})")


def register(app: typer.Typer) -> None:
    """Add ``reproduce``."""
    app.command("reproduce")(reproduce)
