"""``sbw-design simulate``: one closed-loop run with metrics, CSV and thesis-style plot."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from codegen.atomic import Outputs
from sbw_design.cli import options as opt
from sbw_design.control.assemble import check_fits, default_controller, trusted_gainfile
from sbw_design.control.ch4.factory import CH4_CONTROLLERS
from sbw_design.control.controllers import check_names, required_theorem
from sbw_design.errors import InputError
from sbw_design.io import figure_bytes, jsonable
from sbw_design.model.delta import check_T
from sbw_design.model.plant import Plant, load_plant
from sbw_design.sim.closedloop import csv_text, run_figure
from sbw_design.sim.faults import Scenario
from sbw_design.sim.faults import scenario as make_scenario
from sbw_design.sim.run import run_controller


def simulate(
    plant: Annotated[str | None, typer.Option(
        "--plant", help="Built-in plant (sbw2, sbw6) or a plant .toml file (default sbw2; with "
                        "--gains the file's plant, and a different --plant is refused).")] = None,
    controller: Annotated[str | None, typer.Option(
        "--controller", help="delta-mpc, q-mpc, classic-mpc, minimax or pd (default delta-mpc; "
                             "with --gains the first controller of the file's theorem); "
                             "Chapter 4: atskf-mpc, ch4-mpc (section 4.3), smpc-cpso, smpc-qp "
                             "(section 4.4).")] = None,
    scenario: Annotated[str, typer.Option(
        "--scenario", help="Fault name of the section (none, f1, …) or a fault .toml.")] = "f1",
    fault_channel: Annotated[int | None, typer.Option(
        "--fault-channel", help="Actuator the fault hits, counted from 0 (default: the fault "
                                "file's 'channel', else 0, the first).")] = None,
    section: Annotated[str | None, typer.Option(
        "--section", help="Thesis section of the scenario: 4.3|4.4|5.3|5.4|5.5 (default 5.4, a "
                          "Chapter 4 controller's own section).")] = None,
    scheme: Annotated[str | None, typer.Option(
        "--scheme", help="5.3 or 5.4 (default 5.4; with --gains the controller's scheme for "
                         "the file's theorem).")] = None,
    T: Annotated[float | None, typer.Option(
        "--T", help="Sampling period [s] (default 0.01; with --gains the file's T).")] = None,
    duration: Annotated[float, typer.Option("--duration", help="Run length [s].")] = 10.0,
    gains: Annotated[Path | None, typer.Option(
        "--gains", help="Gain file; default: design with the repaired LMIs.")] = None,
    Ny: opt.Ny = 20,
    Nu: opt.Nu = 4,
    lam: opt.Lam = 1.0,
    out_csv: Annotated[Path | None,
                       typer.Option("-o", "--out", help="Write the run as CSV.")] = None,
    plot: Annotated[Path | None,
                    typer.Option("--plot", help="Write thesis-style panels (.png, .pdf or "
                                                ".svg).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    fdi: Annotated[str, typer.Option(
        "--fdi", help="atskf-mpc's fault detector: python (atskf.py) or program (γ̂, x̂ and the "
                      "latched alarm from the ATSKF controller program in float64; "
                      "docs/chapter4.md §8).")] = "python",
    seed: opt.Seed = 0,
    case: Annotated[tuple[Path, str] | None, typer.Option(
        "--case", metavar="DIR CASE_ID", help="Re-run one case of the campaign in DIR exactly "
        "(the other run options are ignored).")] = None,
) -> None:
    """Run a controller on the SbW plant through a thesis fault scenario."""
    if case is not None:
        from sbw_design.cli.campaign import replay_command

        return replay_command(case[0], case[1], out_csv, plot, as_json)
    if controller is not None:
        check_names(controller, scheme or "5.4")
    opt.output_file(out_csv, "--out")
    opt.output_file(plot, "--plot", opt.PLOT_SUFFIXES)
    Tv = check_T(T, "--T") if T is not None else None
    opt.finite(duration, "--duration", positive=True)
    settings = opt.mpc_settings(Ny, Nu, lam)
    p, g, Tv, controller, scheme = _plant_and_gains(gains, plant, controller, scheme, Tv)
    section = section or CH4_CONTROLLERS.get(controller, "5.4")
    opt.samples(duration, Tv)
    sc = _scenario(scenario, section, fault_channel, p.B.shape[1])
    run = run_controller(p, controller, sc, T=Tv, duration=duration, section=section,
                         scheme=scheme, gains=g, settings=settings, seed=opt.seed(seed),
                         fdi=fdi)
    with Outputs() as out:
        if out_csv is not None:
            out.text(out_csv, csv_text(run.result))
        if plot is not None:
            fig = run_figure(run.result, f"{controller} ({scheme}) on {p.name}, {scenario}, "
                                         f"T = {Tv:g} s")
            out.data(plot, figure_bytes(fig, plot.suffix))
    _print_summary(run.summary, as_json, f"{controller} (scheme {scheme}) on {p.name}: "
                   f"{scenario} (section {section}), T = {Tv:g} s")


def _plant_and_gains(gains: Path | None, plant: str | None, controller: str | None,
                     scheme: str | None, T: float | None
                     ) -> tuple[Plant, dict[str, np.ndarray] | None, float, str, str]:
    """(plant, gains or None, T, controller, scheme): from a verified gain file, or the named
    plant with the defaults (sbw2, T = 0.01 s, delta-mpc, scheme 5.4)."""
    if gains is None:
        return (load_plant(plant or "sbw2"), None, T or 0.01, controller or "delta-mpc",
                scheme or "5.4")
    tr = trusted_gainfile(gains, plant=plant, controller=controller, scheme=scheme, T=T,
                          nothing="nothing run")
    if controller is None:
        controller, dflt = default_controller(tr.gainfile.theorem)
        scheme = scheme or dflt
    scheme = scheme or "5.4"
    check_fits(tr.gainfile, required_theorem(controller, scheme), f"{controller} (scheme "
                                                                  f"{scheme})")
    for note in tr.verification.notes:
        typer.echo(f"note: {note}", err=True)
    return tr.plant, dict(tr.gainfile.gains), tr.gainfile.T, controller, scheme


def _scenario(name: str, section: str, channel: int | None, m: int) -> Scenario | str:
    """The scenario name, or the scenario built on actuator ``channel`` (0 … m−1)."""
    if channel is None:
        return name
    if channel < 0:
        raise InputError("--fault-channel", f"must be >= 0, got {channel}")
    if channel >= m:
        raise InputError("--fault-channel", f"the plant has {m} input(s) (channels 0…{m - 1})")
    return make_scenario(name, section, channel=channel)


def _print_summary(s: dict, as_json: bool, title: str) -> None:
    if as_json:
        typer.echo(json.dumps(jsonable(s)))
        return
    tab = Table(title=title)
    tab.add_column("metric")
    tab.add_column("value", justify="right")
    for k, v in (*s["metrics"].items(), *s["fault_estimation"].items(),
                 *s["constraints"].items()):
        tab.add_row(k, f"{v:.5g}" if isinstance(v, float) else str(v))
    Console().print(tab)


def register(app: typer.Typer) -> None:
    """Add ``simulate``."""
    app.command("simulate")(simulate)
