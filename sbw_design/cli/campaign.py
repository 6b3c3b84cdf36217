"""``sbw-design campaign SPEC.toml -o DIR``: a Monte Carlo campaign on Dask (docs/campaign.md)."""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from sbw_design.cli import options as opt
from sbw_design.errors import InputError


class RichProgress:
    """Cases done, rate and ETA: a rich progress bar on a terminal, else a line every 10 s."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.bar: Progress | None = None
        self.task: Any = None
        self.total = self.done = 0
        self.t0 = self.last = 0.0

    def _rate(self) -> str:
        from sbw_design.campaign.execute import rate_text

        return rate_text(self.done, time.monotonic() - self.t0)

    def start(self, total: int) -> None:
        self.total, self.done = total, 0
        self.t0 = self.last = time.monotonic()
        if self.console.is_terminal:
            self.bar = Progress(TextColumn("cases"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                                TextColumn("ETA"), TimeRemainingColumn(), console=self.console)
            self.bar.start()
            self.task = self.bar.add_task("cases", total=total, rate="–")

    def advance(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(self.task, advance=n, rate=self._rate())
        elif time.monotonic() - self.last >= 10.0 or self.done >= self.total:
            self.last = time.monotonic()
            el = time.monotonic() - self.t0
            eta = el / self.done * (self.total - self.done) if self.done else float("nan")
            self.console.print(f"cases {self.done}/{self.total}, {self._rate()}, "
                               f"elapsed {el:.0f} s, ETA {eta:.0f} s")

    def stop(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


@dataclass(frozen=True)
class RunArgs:
    """How ``campaign`` runs the cases (each field is the option of the same name)."""

    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Address of a running Dask scheduler (tcp://host:port); default: "
                            "a local cluster.")] = None
    workers: Annotated[int | None, typer.Option(
        "--workers", help="Local worker processes (default: the CPUs); with --scheduler: "
                          "workers to wait for.")] = None
    batch: Annotated[int | None, typer.Option(
        "--batch", help="Cases per Dask task (default: automatic, about 0.5 s of work "
                        "per task).")] = None
    retry_failed: Annotated[bool, typer.Option(
        "--retry-failed", help="Also re-run cases recorded with an error.")] = False
    no_summary: Annotated[bool, typer.Option(
        "--no-summary", help="Skip summary.md/summary.html.")] = False
    flush_seconds: Annotated[float, typer.Option(
        "--flush-seconds", help="Write a results part at least this often [s] (an "
                                "interrupted campaign loses at most this much).")] = 5.0


@opt.option_group(RunArgs, "run")
def campaign(
    spec_path: Annotated[Path, typer.Argument(metavar="SPEC.toml",
                                              help="Campaign spec (docs/formats.md).")],
    out_dir: Annotated[Path, typer.Option("-o", "--out", help="Campaign directory: results, "
                                          "gains, summary (re-run to resume).")],
    run: RunArgs,
) -> None:
    """Run every case of a campaign spec (grid × seeds) on Dask; results in DIR."""
    from sbw_design.campaign.execute import CampaignIncomplete, ExecOptions, run_campaign
    from sbw_design.campaign.spec import read_spec
    from sbw_design.campaign.summary import write_summary

    for flag, v in (("--workers", run.workers), ("--batch", run.batch)):
        if v is not None and v < 1:
            raise InputError(flag, f"must be an integer >= 1, got {v}")
    if not (run.flush_seconds >= 0 and run.flush_seconds < float("inf")):
        raise InputError("--flush-seconds",
                         f"must be a finite number >= 0, got {run.flush_seconds}")
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError("-o", f"{out_dir} exists and is not a directory")
    spec = read_spec(spec_path)
    console = Console(stderr=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    if spec_path.resolve() != (out_dir / "spec.toml").resolve():
        tmp = out_dir / ".spec.toml.tmp"
        shutil.copyfile(spec_path, tmp)
        tmp.replace(out_dir / "spec.toml")
    opts = ExecOptions(scheduler=run.scheduler, workers=run.workers, batch=run.batch,
                       retry_failed=run.retry_failed, flush_seconds=run.flush_seconds)
    outcome = run_campaign(spec, out_dir, opts, progress=RichProgress(console),
                           log=lambda s: console.print(s, markup=False, highlight=False))
    if not run.no_summary:
        md, _ = write_summary(spec, out_dir)
        console.print(f"summary: {md} (and summary.html)", markup=False, highlight=False)
    rate = outcome.ran / outcome.seconds if outcome.seconds > 0 else 0.0
    typer.echo(f"campaign {spec.name}: {outcome.total} cases, {outcome.skipped} already done, "
               f"{outcome.ran} run ({outcome.ok} ok, {outcome.failed} failed, {outcome.lost} "
               f"lost) in {outcome.seconds:.1f} s ({rate:.3g} cases/s)")
    if outcome.lost:
        raise CampaignIncomplete(f"{outcome.lost} cases lost to failed tasks; run the same "
                                 "command again to run them")


def replay_command(out_dir: Path, case_id: str, out_csv: Path | None, plot: Path | None,
                   as_json: bool) -> None:
    """``simulate --case DIR CASE_ID``: re-run the case, print its metrics (table or JSON) and
    whether they equal the stored row; optional CSV and plot."""
    import json

    from rich.table import Table

    from codegen.atomic import Outputs
    from sbw_design.campaign.replay import replay_case
    from sbw_design.cli import options as opt
    from sbw_design.io import figure_bytes, jsonable
    from sbw_design.sim.closedloop import csv_text, run_figure

    opt.output_file(out_csv, "--out")
    opt.output_file(plot, "--plot", opt.PLOT_SUFFIXES)
    rp = replay_case(out_dir, case_id)
    c = rp.case
    title = (f"case {case_id}: {c.controller} ({c.scheme}) on {c.plant}, {c.scenario} "
             f"(section {c.section}), T = {c.T:g} s, seed {c.seed}, engine {c.engine}")
    with Outputs() as out:
        if out_csv is not None:
            out.text(out_csv, csv_text(rp.result))
        if plot is not None:
            out.data(plot, figure_bytes(run_figure(rp.result, title), plot.suffix))
    s = rp.summary
    if as_json:
        typer.echo(json.dumps(jsonable({**s, "case": c.definition(),
                                        "matches_stored": rp.matches})))
        return
    tab = Table(title=title)
    tab.add_column("metric")
    tab.add_column("value", justify="right")
    for k, v in (*s["metrics"].items(), *s["fault_estimation"].items(),
                 *s["constraints"].items()):
        tab.add_row(k, f"{v:.5g}" if isinstance(v, float) else str(v))
    Console().print(tab)
    verdict = {True: "equal to the stored row (bit for bit)", False: "DIFFERENT from the "
               "stored row", None: "no stored ok row to compare"}[rp.matches]
    typer.echo(f"metrics {verdict}")


def register(app: typer.Typer) -> None:
    """Add ``campaign``."""
    app.command("campaign")(campaign)
