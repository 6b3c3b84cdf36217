"""``sbw-design wordlength``: δ vs q controller at finite word lengths (Tables 5-1, 5-2, 5-4)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from codegen.atomic import Outputs
from sbw_design.cli import options as opt
from sbw_design.control.assemble import trusted_gainfile
from sbw_design.errors import InputError
from sbw_design.io import figure_bytes, jsonable
from sbw_design.report.render_wordlength import run_markdown, run_sweep_figure
from sbw_design.studies.wordlength import (
    DEFAULT_QP_ITERS,
    LAWS,
    MODES,
    QUANTIZE,
    SCHEMES,
    SWEEP_BITS,
    StudyConfig,
    StudyRun,
    check_bits,
    run_full,
    thesis_rows,
    verified_inputs,
)


def _elapsed(t_start: float) -> float:
    """Seconds since this process started (Linux /proc), else since ``t_start``."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return time.perf_counter() - t_start


def _parse_bits(text: str) -> tuple[int, ...]:
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if not parts:
        raise InputError("--bits", f"no word lengths in {text!r}")
    return check_bits(parts, "--bits")


_Law = Annotated[str, typer.Option(
    "--law", help="MPC move: unconstrained (thesis closed form + saturation), prediction (the "
                  "same closed form evaluated the thesis's way, free response first) or "
                  "embedded (the QP realised as --qp).")]
_CoefScaling = Annotated[str, typer.Option(
    "--coef-scaling", help="matrix: one Q format per coefficient matrix (thesis protocol); "
                           "element: every coefficient keeps W significant bits (block floating "
                           "point, as the generated fixed-point C).")]
_Mode = Annotated[str, typer.Option(
    "--mode", help="coefficients: W-bit constants, signals/states/accumulators at min(2W, 62) "
                   "bits; all: everything at W bits.")]


def wordlength(
    plant: Annotated[str | None, typer.Option(
        "--plant", help="Built-in name or plant .toml (default sbw2; with --gains the file's "
                        "plant, and a different --plant is refused).")] = None,
    T: Annotated[float | None, typer.Option(
        "--T", help="Sampling period [s] (default 0.01; with --gains the file's T).")] = None,
    bits: Annotated[str, typer.Option(
        "--bits", help="Comma-separated coefficient word lengths W (2…64).")] = "4,8,12,16",
    scheme: Annotated[str, typer.Option(
        "--scheme", help="5.3 (Thm 5.1, Table 5-1), 5.4 (Thm 5.2 + FTC, Table 5-2) or 5.5 "
                         "(Thm 5.3, Table 5-4).")] = "5.4",
    gains: Annotated[Path | None, typer.Option(
        "--gains", help="Gain file of the scheme's theorem at --T (default: design with the "
                        "repaired LMIs).")] = None,
    scenario: Annotated[str, typer.Option(
        "--scenario", help="Fault name of the scheme's section (default f3, gradual loss of "
                           "effectiveness; the thesis does not say).")] = "f3",
    mode: _Mode = "coefficients",
    quantize: Annotated[str, typer.Option(
        "--quantize", help="Part run in fixed point (rest float64): all|observer|mpc.")] = "all",
    duration: Annotated[float, typer.Option("--duration", help="Run length [s].")] = 10.0,
    law: _Law = "unconstrained",
    split_p: Annotated[bool, typer.Option(
        "--split-p", help="Unconstrained law on the sources of p (x, u_prev, r, τ_a), each with "
                          "its own Q format, instead of the packed p.")] = False,
    qp_iters: Annotated[int, typer.Option(
        "--qp-iters", help="Embedded QP iterations (with --law embedded).")] = DEFAULT_QP_ITERS,
    qp: Annotated[str, typer.Option(
        "--qp", help="With --law embedded: fgm (dual fast gradient, --qp-iters) or explicit "
                     "(the explicit law in integers, as codegen's fixed targets).")] = "fgm",
    rounding: Annotated[str, typer.Option(
        "--rounding", help="trunc|floor|around|ceil|fix (fxpmath names).")] = "around",
    overflow: Annotated[str, typer.Option("--overflow", help="saturate|wrap.")] = "saturate",
    coef_scaling: _CoefScaling = "matrix",
    no_fragility: Annotated[bool, typer.Option(
        "--no-fragility", help="Skip the LMI certificate re-run with quantised gains.")] = False,
    find_min: Annotated[bool, typer.Option(
        "--min-bits", help="Also find the smallest W per operator with rmse_vs_float ≤ --tol "
                           "and a δ-stable loop (scan 2…32).")] = False,
    tol: Annotated[float, typer.Option("--tol", help="RMSE tolerance [rad] of --min-bits.")
                   ] = 0.01,
    out_md: Annotated[Path | None, typer.Option(
        "-o", "--out", help="Write the tables (ours beside the thesis's) as Markdown.")] = None,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Write the RMSE-vs-bits sweep (4…24, δ and q) as PNG/PDF/SVG.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
) -> None:
    """Run the same controller in δ and q form in float64 and at each word length."""
    t_start = time.perf_counter()
    opt.output_file(out_md, "--out")
    opt.output_file(plot, "--plot", opt.PLOT_SUFFIXES)
    tr = trusted_gainfile(gains, plant=plant, T=T, nothing="nothing run") if gains else None
    if tr is not None:
        T, plant = tr.gainfile.T, tr.plant.name
    cfg = StudyConfig(plant=plant or "sbw2", T=0.01 if T is None else T,
                      bits=_parse_bits(bits), scheme=scheme, scenario=scenario, mode=mode,
                      quantize=quantize, duration=duration, law=law, split_p=split_p,
                      qp_iters=qp_iters, qp=qp, rounding=rounding, overflow=overflow,
                      coef_scaling=coef_scaling, fragility=not no_fragility)
    opt.samples(cfg.duration, cfg.T)
    if tr is not None and tr.gainfile.theorem != cfg.theorem:
        raise InputError("--gains", f"scheme {cfg.scheme} needs Theorem {cfg.theorem} gains, "
                                    f"the file has Theorem {tr.gainfile.theorem}")
    run = run_full(cfg, inputs=verified_inputs(tr, str(gains)) if tr else None,
                   tol=tol if find_min else None, sweep_bits=SWEEP_BITS if plot else None)
    with Outputs() as o:
        if out_md is not None:
            o.text(out_md, run_markdown(run))
        if plot is not None:
            o.data(plot, figure_bytes(run_sweep_figure(run), plot.suffix))
    if as_json:
        typer.echo(json.dumps(jsonable(run.to_dict())))
        return
    _print(run)
    extra = "".join(x for x, on in ((", --min-bits scan", find_min), (", --plot sweep", plot))
                    if on)
    typer.echo(f"study {run.study.timings['total']:.2f} s (design, float references, fixed "
               f"runs); total {_elapsed(t_start):.2f} s (whole process: start-up{extra}, output)")


def _print(run: StudyRun) -> None:
    """The study as a console table, the float references beside the thesis's rows."""
    study, s = run.study, run.study.settings
    con = Console()
    tab = Table(title=f"word length: {s['plant_name']}, scheme {s['scheme']}, T = {s['T']:g} s, "
                      f"scenario {s['scenario']}, mode {s['mode']}, quantize {s['quantize']}")
    for c in ("operator", "bits", "rmse_vs_float", "rmse_tracking", "overflows", "stable (ρ)",
              "certificate"):
        tab.add_column(c, justify="right")
    errors: list[str] = []
    for r in study.rows:
        if r.get("error"):
            tab.add_row(r["operator"], str(r["bits"]), "—", "—", "—", "—", "not realisable")
            errors.append(f"{r['operator']} {r['bits']} bits: {r['error']}")
            continue
        f = r.get("fragility")
        tab.add_row(r["operator"], str(r["bits"]), f"{r['rmse_vs_float']:.4g}",
                    f"{r['rmse_tracking']:.4g}", str(r["overflows"]),
                    f"{'yes' if r['stable'] else 'NO'} ({r['rho']:.5f})",
                    "—" if not f else ("holds" if f["holds"] else "fails"))
    con.print(tab)
    for e in errors:
        con.print(e)
    th = thesis_rows(s["scheme"])
    for op in ("delta", "q"):
        con.print(f"{op}: float64 tracking RMSE {study.float_runs[op]['rmse_tracking']:.4g} rad; "
                  f"thesis Table {s['thesis_table']} (T = 0.01): "
                  + ", ".join(f"{b} bits {v:g}" for b, v in th[op].items()))
    if run.min_bits is not None:
        con.print(", ".join(f"min bits {op}: {v['min_bits']}" for op, v in run.min_bits.items()))


def register(app: typer.Typer) -> None:
    """Add ``wordlength``."""
    app.command("wordlength")(wordlength)


__all__ = ["register", "wordlength", "SCHEMES", "MODES", "QUANTIZE", "LAWS"]
