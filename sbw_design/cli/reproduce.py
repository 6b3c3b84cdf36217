"""``sbw-design reproduce``: the verification report on the built-in default."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

from sbw_design.errors import InputError
from sbw_design.report.build import DEFAULT_DIR, build_report, is_report, section_builders


def reproduce(
    out: Annotated[Path, typer.Option(
        "-o", "--out", help="Output directory (a previous report there is replaced).")
    ] = DEFAULT_DIR,
    quick: Annotated[bool, typer.Option("--quick", help="Shorter runs (about 1 minute).")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace an existing directory that is not a previous report.")] = False,
) -> None:
    """Run every design, simulation, word-length study and code-generation check on the
    built-in default (sbw2, thesis settings) and write index.html, report.md, results.json and
    figures (default ./sbw-report/). The report is built in a temporary directory and swapped in
    when complete."""
    if (out.exists() or out.is_symlink()) and not out.is_dir():
        raise InputError("--out", f"{out} exists and is not a directory")
    if out.exists() and not (force or is_report(out)):
        raise InputError("--out", f"{out} exists and is not a previous report; pass --force to "
                                  "replace it")
    con = Console(stderr=True)
    n = len(section_builders(quick))
    with Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(),
                  console=con, transient=False) as prog:
        task = prog.add_task("starting", total=n)
        done = [-1]

        def step(title: str) -> None:
            done[0] += 1
            prog.update(task, completed=done[0], description=title)

        results = build_report(out, quick=quick, force=True, progress=step)
        prog.update(task, completed=n, description="done")
    fails = [c for c in results["checks"] if not c["passed"]]
    con.print(f"report: {out / 'index.html'}  ({len(results['checks'])} checks, "
              f"{len(fails)} failed, {results['elapsed_s']} s)")
    for c in fails:
        con.print(f"[red]FAIL[/red] {c['claim']}: {c['detail']}")


def register(app: typer.Typer) -> None:
    """Add ``reproduce``."""
    app.command("reproduce")(reproduce)
