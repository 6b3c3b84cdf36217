"""``sbw-design plant show``: a plant's matrices, its δ and q models, and their conditioning."""

from __future__ import annotations

import json
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from lmi.certificate import delta_radius
from sbw_design.io import jsonable
from sbw_design.model.delta import c2delta, check_T, conditioning_report
from sbw_design.model.plant import Plant, load_plant


def _fmt(M: np.ndarray) -> str:
    return "\n".join("  ".join(f"{v: .6g}" for v in row) for row in np.atleast_2d(M))


def show(
    plant: Annotated[str, typer.Argument(help="Built-in name (sbw2, sbw6) or a plant .toml path.")],
    T: Annotated[float | None,
                 typer.Option("--T", help="Sampling period [s] for the δ and q models.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Show a plant: continuous matrices and, with --T, its δ (delta) and shift (q) models."""
    p: Plant = load_plant(plant)
    Tv = check_T(T, "--T") if T is not None else None
    if as_json:
        out = p.to_dict()
        if Tv is not None:
            d = c2delta(p, Tv)
            q = d.shift()
            out["delta"] = d.to_dict()
            out["shift"] = {"A": q.A.tolist(), "B": q.B.tolist(), "C": q.C.tolist(),
                            "E": q.E.tolist()}
        typer.echo(json.dumps(jsonable(out)))
        return
    con = Console()
    con.print(f"[bold]{p.name}[/bold]: {p.description}")
    units = p.state_units or ("",) * p.n
    con.print(escape("states: " + ", ".join(f"{s} [{u}]" if u else s
                                        for s, u in zip(p.states, units, strict=True))))
    con.print(f"inputs: {', '.join(p.inputs)}    outputs: {', '.join(p.outputs)}")
    tab = Table(title="continuous model  ẋ = A x + B u + E f,  y = C x")
    for col in ("A", "B", "C", "E"):
        tab.add_column(col)
    tab.add_row(_fmt(p.A), _fmt(p.B), _fmt(p.C), _fmt(p.E))
    con.print(tab)
    if p.params:
        pt = Table(title="parameters")
        for col in ("name", "value", "unit", "source"):
            pt.add_column(col)
        for q in p.params:
            pt.add_row(q.name, f"{q.value:.6g}", q.unit, q.source)
        con.print(pt)
    if Tv is not None:
        d = c2delta(p, Tv)
        q = d.shift()
        tab = Table(title=f"δ model at T = {Tv:g} s (A_δ, B_δ) and shift twin (A_q, B_q)")
        for col in ("A_δ", "B_δ", "A_q", "B_q"):
            tab.add_column(col)
        tab.add_row(_fmt(d.A), _fmt(d.B), _fmt(q.A), _fmt(q.B))
        con.print(tab)
        con.print(f"open-loop δ radius max|1+Tγ| = {delta_radius(d.A, Tv):.6g}")
        Ts = sorted({Tv, 0.1, 0.01, 0.001, 1e-4}, reverse=True)
        ct = Table(title="coefficient conditioning: δ stays O(1), q crowds at 1 as T shrinks")
        for col in ("T [s]", "max|A_δ|", "bits (δ)", "max|A_q − I|", "bits (q)"):
            ct.add_column(col, justify="right")
        for r in conditioning_report(p, Ts):
            ct.add_row(f"{r.T:g}", f"{r.delta_max_abs:.4g}", f"{r.delta_bits:.1f}",
                       f"{r.q_dist_identity:.3g}", f"{r.q_bits:.1f}")
        con.print(ct)


def register(app: typer.Typer) -> None:
    """Add the ``plant`` command group."""
    grp = typer.Typer(help="Inspect plant models (built-in or TOML).", no_args_is_help=True)
    grp.command("show")(show)
    app.add_typer(grp, name="plant")
