"""``sbw-design synth``: LMI gains (Theorems 5.1–5.3) into a certified gain file, or a T sweep.

Exit codes: 0 certified; 2 bad input; 3 proven infeasible (a structural proof of the printed
form, or the solver's dual certificate checked in numpy; no file written); 4 the solution fails
the numpy re-check (no file written); 5 undecided: no certified design and no proof (solver
failure, inaccurate end, an unconfirmed "infeasible", an active bound), printed with a
diagnosis and what to try (no file written).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from sbw_design.cli import options as opt
from sbw_design.design.gainfile import GainFile, write_gainfile
from sbw_design.design.synth import BIAS_WARN, DesignOptions, design_verified, sweep
from sbw_design.errors import InputError, VerificationFailed
from sbw_design.io import jsonable
from sbw_design.model.plant import Plant, load_plant

#: sampling periods per sweep at most
MAX_SWEEP = 1000


def _print_sweep(rows: list[dict[str, Any]], header: str) -> None:
    typer.echo(header)
    typer.echo(f"{'T [s]':>10} {'status':>18} {'rho':>12} {'1-rho':>10} "
               f"{'min LMI margin':>15} {'gain norms':<40} {'time [s]':>8}")
    for r in rows:
        if "margins" not in r:
            typer.echo(f"{r['T']:>10g} {r['status']:>18}  {r['message']}")
            continue
        lm = [v for k, v in r["margins"].items() if k.startswith("lmi")]
        norms = " ".join(f"|{k}|={v:.4g}" for k, v in r["gain_norms"].items())
        typer.echo(f"{r['T']:>10g} {r['status']:>18} {r['spectral_radius']:>12.8f} "
                   f"{r['margins']['stability']:>10.3e} "
                   f"{(min(lm) if lm else float('nan')):>15.3e} {norms:<40} {r['time']:>8.3f}")


def _sweep(p: Plant, theorem: str, form: str, sweep_T: str, opts: DesignOptions,
           as_json: bool) -> None:
    """``--sweep-T``: the table over T; exit 3/5/4 when some T is not certified."""
    Ts = opt.number_list(sweep_T, "--sweep-T")
    if len(Ts) > MAX_SWEEP:
        raise InputError("--sweep-T", f"at most {MAX_SWEEP} periods, got {len(Ts)}")
    rows = sweep(p, theorem, form, Ts, opts)
    if as_json:
        typer.echo(json.dumps(jsonable(rows)))
    else:
        _print_sweep(rows, f"Theorem {theorem} ({form}, {opts.operator}) on {p.name}, "
                           f"solver {opts.solver}")
    if not all(r["holds"] for r in rows):
        status = {r["status"] for r in rows}
        raise typer.Exit(3 if "infeasible" in status else 5 if "undecided" in status else 4)


def _print_design(gf: GainFile, theorem: str, form: str, plant: str) -> None:
    """Verdict, decay and how it was chosen, margins, gains and the θ-bias warning."""
    cert = gf.certificate
    typer.echo(f"Theorem {theorem} ({form}) on {plant} at T = {gf.T:g} s: "
               f"{'certified' if cert['holds'] else 'NOT certified'}; "
               f"rho(I + T A_err) = {cert['spectral_radius']:.10f}")
    search = gf.design.get("decay_search")
    typer.echo(f"  decay {gf.design['decay']:g} 1/s ({gf.design['decay_rule']}"
               + (f"; target {search['target']:g}, {len(search['tried'])} trials)" if search
                  else ")"))
    for k, v in cert["margins"].items():
        typer.echo(f"  margin {k}: {v:.4e}")
    for k, v in gf.gains.items():
        typer.echo(f"  {k} = {np.array2string(np.asarray(v).ravel(), precision=6)}")
    bias = cert.get("fault_estimate_dc_gain")
    if bias is not None:
        typer.echo(f"  fault estimate of a constant fault: f_hat/f = {bias:.4f}")
        if bias < BIAS_WARN:
            typer.echo(f"warning: the Theorem 5.1 estimate of a constant fault is biased "
                       f"(f_hat/f = {bias:.3f} < {BIAS_WARN}): the leak theta = "
                       f"{float(np.ravel(gf.gains['theta'])[0]):g} is not small against the "
                       "estimator gain; a larger --decay or a theta closer to 0 reduces it",
                       err=True)


def synth(
    theorem: Annotated[str, typer.Option("--theorem", help="5.1, 5.2 or 5.3.")],
    plant: opt.Plant = "sbw2",
    form: Annotated[str, typer.Option("--form", help="repaired or printed.")] = "repaired",
    T: Annotated[float | None, typer.Option("--T", help="Sampling period [s].")] = None,
    sweep_T: Annotated[str | None, typer.Option(
        "--sweep-T", help="Comma-separated T list [s], e.g. 0.1,0.01.")] = None,
    solver: Annotated[str, typer.Option("--solver", help="clarabel or scs.")] = "clarabel",
    decay: Annotated[float | None, typer.Option(
        "--decay", help="Decay rate α [1/s] (default: the largest certified decay up to "
        "min(0.5/T, 10·ω), ω the plant's own time scale; with --thesis-defaults "
        "min(30, 0.5/T)).")] = None,
    theta: Annotated[float, typer.Option("--theta", help="θ of Theorem 5.1 [1/s].")] = -1.1,
    operator: Annotated[str, typer.Option("--operator", help="delta or shift.")] = "delta",
    seed: opt.Seed = 0,
    thesis_defaults: Annotated[bool, typer.Option(
        "--thesis-defaults", help="Thesis setting: decay min(30, 0.5/T), balanced "
        "coordinates, absolute Theorem 5.3 uncertainty 0.01 (as the report).")] = False,
    output: Annotated[Path | None, typer.Option("-o", "--output", help="Gain file.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Sweep table as JSON.")] = False,
) -> None:
    """Synthesise gains with an LMI and write a certified gain file (or sweep T).

    Exit codes: 0 certified; 2 bad input; 3 proven infeasible (structural proof, or a dual
    certificate checked in numpy); 4 the numpy re-check fails; 5 undecided (solver failure,
    inaccurate, unconfirmed infeasibility or an active bound: a diagnosis and what to try are
    printed). By default the design is plant-aware: unit-free coordinates, the largest
    certified decay up to min(0.5/T, 10·ω), Theorem 5.3 uncertainty relative to the nominal
    gains.
    """
    opt.output_file(output, "--output")
    opts = DesignOptions(solver=solver, decay=decay, theta=theta, operator=operator,
                         seed=opt.seed(seed), auto=not thesis_defaults)
    if decay is not None:
        opt.finite(decay, "--decay")
    opt.finite(theta, "--theta")
    if (T is None) == (sweep_T is None):
        raise InputError("--T", "give exactly one of --T and --sweep-T")
    p = load_plant(plant)
    if sweep_T is not None:
        return _sweep(p, theorem, form, sweep_T, opts, as_json)
    gf, ver = design_verified(p, theorem, form, T, opts)
    cert = gf.certificate
    _print_design(gf, theorem, form, p.name)
    if not cert["holds"]:
        raise VerificationFailed("certificate does not hold: " + "; ".join(cert["reasons"])
                                 + " (no file written)")
    if not ver.holds:
        raise VerificationFailed("the verifier does not reproduce the certificate: "
                                 + "; ".join(ver.reasons) + " (no file written)")
    if output is not None:
        write_gainfile(output, gf)
        typer.echo(f"wrote {output}")


def register(app: typer.Typer) -> None:
    """Add ``synth``."""
    app.command("synth")(synth)
