"""``sbw-design verify``: re-check a gain file from its plant and gains (exit 4 when it fails)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from sbw_design.cli import options as opt
from sbw_design.design.gainfile import read_gainfile
from sbw_design.design.synth import verify_gainfile
from sbw_design.io import jsonable


def verify(
    file: Annotated[Path, typer.Argument(help="Gain file (JSON) to re-check.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the certificate as JSON.")] = False,
    seed: opt.Seed = 0,
) -> None:
    """Re-derive the δ model from the file's continuous plant and re-run the certificate."""
    gf = read_gainfile(file)
    cert = verify_gainfile(gf, seed=opt.seed(seed))
    if as_json:
        typer.echo(json.dumps(jsonable(cert.to_dict())))
    else:
        typer.echo(f"{file}: Theorem {gf.theorem} ({gf.form}), T = {gf.T:g} s: "
                   f"{'HOLDS' if cert.holds else 'FAILS'}; rho = {cert.spectral_radius:.10f}")
        for k, v in cert.margins.items():
            typer.echo(f"  margin {k}: {v:.4e}")
        for r in cert.reasons:
            typer.echo(f"  reason: {r}")
    if not cert.holds:
        raise typer.Exit(4)


def register(app: typer.Typer) -> None:
    """Add ``verify``."""
    app.command("verify")(verify)
