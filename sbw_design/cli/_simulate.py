"""``sbw-design simulate``: one closed-loop run with metrics, CSV and thesis-style plot."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from sbw_design.control.controllers import CONTROLLERS, MPCSettings, check_names, required_theorem
from sbw_design.design.gainfile import jsonable, read_gainfile
from sbw_design.errors import InputError
from sbw_design.io import check_output_file
from sbw_design.model.delta import check_T
from sbw_design.model.plant import load_plant
from sbw_design.sim.closedloop import plot_run, write_csv
from sbw_design.sim.run import run_controller

PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def simulate(
    plant: Annotated[str, typer.Option("--plant", help="Built-in name or plant .toml.")] = "sbw2",
    controller: Annotated[str, typer.Option(
        "--controller", help=f"One of: {', '.join(CONTROLLERS)}.")] = "delta-mpc",
    scenario: Annotated[str, typer.Option(
        "--scenario", help="Fault name of the section (none, f1, …) or a fault .toml.")] = "f1",
    section: Annotated[str, typer.Option("--section", help="Thesis section: 5.3|5.4|5.5.")] = "5.4",
    scheme: Annotated[str, typer.Option(
        "--scheme", help="5.3 (Thm 5.1 observer) or 5.4 (Thm 5.2 + FTC law).")] = "5.4",
    T: Annotated[float, typer.Option("--T", help="Sampling period [s].")] = 0.01,
    duration: Annotated[float, typer.Option("--duration", help="Run length [s].")] = 10.0,
    gains: Annotated[Path | None, typer.Option(
        "--gains", help="Gain file; default: design with the repaired LMIs.")] = None,
    Ny: Annotated[int, typer.Option("--Ny")] = 20,
    Nu: Annotated[int, typer.Option("--Nu")] = 4,
    lam: Annotated[float, typer.Option("--lambda")] = 1.0,
    out_csv: Annotated[Path | None,
                       typer.Option("-o", "--out", help="Write the run as CSV.")] = None,
    plot: Annotated[Path | None,
                    typer.Option("--plot", help="Write thesis-style panels (.png, .pdf or "
                                                ".svg).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Run a controller on the SbW plant through a thesis fault scenario."""
    check_names(controller, scheme)
    check_output_file(out_csv, "--out")
    check_output_file(plot, "--plot")
    if plot is not None and plot.suffix.lower() not in PLOT_SUFFIXES:
        raise InputError("--plot", f"suffix must be one of {', '.join(PLOT_SUFFIXES)}, got "
                         f"{str(plot)!r}")
    Tv = check_T(T, "--T")
    if not duration > 0 or duration != duration:
        raise InputError("--duration", f"must be > 0 s, got {duration}")
    settings = MPCSettings(Ny=Ny, Nu=Nu, lam=lam)
    p = load_plant(plant)
    g = None
    if gains is not None:
        gf = read_gainfile(gains)
        need = required_theorem(controller, scheme)
        if need is not None and gf.theorem != need:
            raise InputError("--gains", f"{controller} (scheme {scheme}) needs Theorem {need} "
                             f"gains, the file has Theorem {gf.theorem}")
        if abs(gf.T - Tv) > 1e-12 * Tv:
            raise InputError("--gains", f"designed for T = {gf.T}, but --T is {Tv}")
        g = dict(gf.gains)
    run = run_controller(p, controller, scenario, T=Tv, duration=duration, section=section,
                         scheme=scheme, gains=g, settings=settings)
    if out_csv is not None:
        write_csv(out_csv, run.result)
    if plot is not None:
        plot_run(run.result, plot, title=f"{controller} ({scheme}) on {p.name}, {scenario}, "
                                         f"T = {Tv:g} s")
    s = run.summary
    if as_json:
        typer.echo(json.dumps(jsonable(s)))
        return
    tab = Table(title=f"{controller} (scheme {scheme}) on {p.name}: {scenario} "
                      f"(section {section}), T = {Tv:g} s")
    tab.add_column("metric")
    tab.add_column("value", justify="right")
    for k, v in (*s["metrics"].items(), *s["fault_estimation"].items(),
                 *s["constraints"].items()):
        tab.add_row(k, f"{v:.5g}" if isinstance(v, float) else str(v))
    Console().print(tab)


def register(app: typer.Typer) -> None:
    """Add ``simulate``."""
    app.command("simulate")(simulate)
