"""``sbw-design qp export``: the condensed QP's matrices as STEM.npz and STEM.json."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from codegen.atomic import Outputs
from mpc_qp.coordinates import raw_delta
from mpc_qp.export import embedded_arrays, qp_arrays, qp_header
from mpc_qp.solvers import embedded_matrices
from sbw_design.cli import options as opt
from sbw_design.cli.mpc_step import Operator, plant_qp
from sbw_design.errors import InputError
from sbw_design.io import jsonable


def qp_export(
    plant: opt.Plant,
    T: opt.SamplingT,
    out: Annotated[Path, typer.Option("-o", "--out",
                                      help="Output stem: writes STEM.npz and STEM.json.")],
    operator: Annotated[Operator, typer.Option("--operator")] = Operator.delta,
    Ny: opt.Ny = 20,
    Nu: opt.Nu = 4,
    lam: opt.Lam = 1.0,
    umax: opt.Umax = 2.5,
    dumax: opt.DUmax = 0.2,
    ymax: opt.Ymax = None,
    tau: Annotated[bool, typer.Option("--tau/--no-tau", help="Include τ_a in p.")] = False,
    raw: Annotated[bool, typer.Option("--raw-delta", help="Export raw δ coordinates.")] = False,
    iters: Annotated[int, typer.Option("--iters", help="Also export embedded-solver "
                                                       "constants for this many iterations "
                                                       "(0: none).")] = 0,
) -> None:
    """Write the condensed QP (H, F, Y, A_in, b0, S, u/U maps, p layout) as .npz and .json."""
    if raw and operator != Operator.delta:
        raise InputError("--raw-delta", "only with --operator delta")
    if iters < 0:
        raise InputError("--iters", f"must be >= 0, got {iters}")
    stem = Path(str(out).removesuffix(".npz").removesuffix(".json"))
    paths = [opt.output_file(stem.with_name(stem.name + s), "--out") for s in (".npz", ".json")]
    settings = opt.mpc_settings(Ny, Nu, lam, umax, dumax, ymax)
    qp, _ = plant_qp(plant, T, operator.value, settings, tau)
    arrays = {}
    if raw:
        qp, arrays["raw_scale"] = raw_delta(qp)
    arrays |= qp_arrays(qp)
    if iters:
        arrays |= embedded_arrays(embedded_matrices(qp, iters))
    meta = {"plant": plant, **qp_header(qp), "embedded_iters": iters}
    buf = io.BytesIO()
    np.savez(buf, **arrays, meta=np.array(json.dumps(jsonable(meta))))
    with Outputs() as o:
        o.data(paths[0], buf.getvalue())
        o.text(paths[1], json.dumps(jsonable({"meta": meta, **arrays}), indent=1))
    typer.echo(f"wrote {paths[0]} and {paths[1]}")


def register(app: typer.Typer) -> None:
    """Add the ``qp`` group (``qp export``)."""
    grp = typer.Typer(help="Condensed MPC QP matrices.", no_args_is_help=True)
    grp.command("export")(qp_export)
    app.add_typer(grp, name="qp")
