"""``sbw-design verify``: re-check a gain file from its plant and gains alone (exit 4 when it
fails; exit 4 "edited after synthesis" when its digest does not match)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from sbw_design.design.gainfile import load_gainfile
from sbw_design.design.verify import Verification, verify_gainfile
from sbw_design.io import jsonable


def report_lines(path: object, v: Verification) -> list[str]:
    """Human-readable verification: recomputed numbers, the file's claims beside them."""
    lines = [f"{path}: Theorem {v.theorem} ({v.form}), T = {v.T:g} s: "
             f"{'HOLDS' if v.holds else 'FAILS'}; rho = {v.spectral_radius:.10f} (recomputed)"]
    lines += [f"  note: {n}" for n in v.notes]
    lines.append(f"  decay: design {v.decay:g} 1/s, achieved {v.decay_achieved:.6g} 1/s")
    for k, val in v.derived.items():
        lines.append(f"  {k}: {val:.6g}")
    if v.robust is not None:
        lines.append(f"  robust: delta-stable for all |F_i| <= 1: "
                     f"{'proven' if v.robust['delta_stable_for_all_F'] else 'NOT proven'} "
                     f"(decay {v.robust['proven_decay']}); worst sampled rho "
                     f"{v.robust['worst_sampled_radius']:.8f} ({v.robust['n_samples']} draws, "
                     f"seed {v.robust['seed']})")
    for k, val in v.margins.items():
        lines.append(f"  margin {k}: {val:.4e}")
    claims = v.stored.get("claims") or {}
    if claims:
        lines.append("  file claims: " + ", ".join(
            f"{k} = {val:.10g}" for k, val in claims.items() if isinstance(val, float)))
    rc = v.stored.get("stored_lyapunov_recheck")
    if rc is not None:
        lines.append(f"  stored solver certificate (informational, not used): "
                     f"{'holds' if rc['holds'] else 'fails'}")
    lines += [f"  reason: {r}" for r in v.reasons]
    return lines


def verify(
    file: Annotated[Path, typer.Argument(help="Gain file (JSON) to re-check.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the verification as JSON.")
                       ] = False,
) -> None:
    """Re-derive the δ model from the file's plant and recompute every claim of the file."""
    gf, _ = load_gainfile(file)
    v = verify_gainfile(gf)
    if as_json:
        typer.echo(json.dumps(jsonable(v.to_dict())))
    else:
        typer.echo("\n".join(report_lines(file, v)))
    if not v.holds:
        raise typer.Exit(4)


def register(app: typer.Typer) -> None:
    """Add ``verify``."""
    app.command("verify")(verify)
