"""``sbw-design mpc-step`` (one condensed-MPC move) and ``sbw-design qp export`` (QP matrices).

Both build the condensed QP of ``mpc_qp.condensed`` (thesis 5-19…5-36) for a plant at sample
time T: ``--operator delta`` uses the δ-model (z = T-scaled δ-transforms, thesis convention),
``--operator q`` the shift twin (z = input increments).  Exit codes: 2 bad input (one line
naming the field), 3 infeasible QP at this parameter, 4 solver failure.
"""

from __future__ import annotations

import io
import json
import math
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from mpc_qp.condensed import CondensedQP, delta_mpc, pack_p, q_mpc, raw_delta
from mpc_qp.exceptions import QPInfeasible, QPParameterError, QPSolverFailed
from mpc_qp.solvers import DEFAULT_ITERS, SOLVERS, embedded_matrices, solve
from sbw_design.design.gainfile import jsonable
from sbw_design.errors import InputError, SbwError
from sbw_design.io import atomic_write_bytes, atomic_write_text
from sbw_design.model.delta import c2delta, check_T
from sbw_design.model.plant import load_plant


class QPFailed(SbwError):
    """An MPC QP could not be solved (exit 3 infeasible, 4 solver failure)."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class Operator(StrEnum):
    delta = "delta"
    q = "q"


def _finite(value: float, field: str) -> float:
    if not math.isfinite(value):
        raise InputError(field, f"must be a finite number, got {value!r}")
    return float(value)


def _positive(value: float, field: str) -> float:
    if not (math.isfinite(value) and value > 0):
        raise InputError(field, f"must be a finite number > 0, got {value!r}")
    return float(value)


def _parse_x(text: str, n: int) -> np.ndarray:
    try:
        vals = [float(s) for s in text.split(",") if s.strip() != ""]
    except ValueError:
        raise InputError("--x", f"expected {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise InputError("--x", f"expected {n} comma-separated numbers (plant has n = {n}), "
                                f"got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise InputError("--x", "entries must be finite")
    return np.array(vals)


def build_qp(plant: str, T: float, operator: Operator, Ny: int, Nu: int, lam: float,
             umax: float, dumax: float, with_tau: bool = False,
             ymax: float | None = None) -> tuple[CondensedQP, object]:
    """Load the plant and build its condensed QP (CLI validation on every field)."""
    p = load_plant(plant)
    Tv = check_T(T, "--T")
    if Ny < 2:
        raise InputError("--Ny", f"must be >= 2, got {Ny}")
    if not 1 <= Nu <= Ny - 1:
        raise InputError("--Nu", f"must satisfy 1 <= Nu <= Ny-1 = {Ny - 1}, got {Nu}")
    lam = _finite(lam, "--lambda")
    if lam < 0:
        raise InputError("--lambda", f"must be >= 0, got {lam}")
    umax = _positive(umax, "--umax")
    dumax = _positive(dumax, "--dumax")
    if ymax is not None:
        ymax = _positive(ymax, "--ymax")
    if p.B.shape[1] != 1 or p.C.shape[0] != 1:
        raise InputError("--plant", "the condensed MPC needs a SISO plant (one input, one output)")
    d = c2delta(p, Tv)
    kw = dict(lam=lam, u_max=umax, du_max=dumax, y_max=ymax)
    try:
        if operator == Operator.delta:
            qp = delta_mpc(d.A, d.B, d.C, d.E, Tv, Ny, Nu, Bt=d.Bt if with_tau else None, **kw)
        else:
            s = d.shift()
            qp = q_mpc(s.A, s.B, s.C, s.E, Ny, Nu, T=Tv, Bt=s.Bt if with_tau else None, **kw)
    except QPParameterError as exc:
        raise InputError("--plant", str(exc)) from None
    return qp, p


def mpc_step(
    plant: Annotated[str, typer.Option("--plant", help="Built-in name (sbw2, sbw6) or .toml.")],
    T: Annotated[float, typer.Option("--T", help="Sampling period [s].")],
    x: Annotated[str, typer.Option("--x", help="State estimate x̂, comma-separated.")],
    u_prev: Annotated[float, typer.Option("--u-prev", help="Previous input u(t_{k-1}).")],
    r: Annotated[float, typer.Option("--r", help="Reference (held over the horizon).")],
    operator: Annotated[Operator, typer.Option("--operator")] = Operator.delta,
    Ny: Annotated[int, typer.Option("--Ny", help="Prediction horizon.")] = 20,
    Nu: Annotated[int, typer.Option("--Nu", help="Control horizon (Nu+1 free moves).")] = 4,
    lam: Annotated[float, typer.Option("--lambda", help="Weight on Δu².")] = 1.0,
    umax: Annotated[float, typer.Option("--umax", help="|u| limit.")] = 2.5,
    dumax: Annotated[float, typer.Option("--dumax", help="|Δu| limit per sample.")] = 0.2,
    ymax: Annotated[float | None, typer.Option("--ymax", help="Optional |y| limit.")] = None,
    f_hat: Annotated[float, typer.Option("--f-hat", help="Fault estimate f̂ (held).")] = 0.0,
    tau_a: Annotated[float | None, typer.Option("--tau-a", help="Measured τ_a [N·m].")] = None,
    solver: Annotated[str, typer.Option("--solver", help=f"One of {', '.join(SOLVERS)}.")]
    = "clarabel",
    iters: Annotated[int, typer.Option(
        "--iters", help="Embedded solver iterations (momentum restart every 10).")
    ] = DEFAULT_ITERS,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Solve one condensed MPC step and print the first move (and the QP)."""
    if solver not in SOLVERS:
        raise InputError("--solver", f"unknown solver {solver!r}; choose {', '.join(SOLVERS)}")
    if iters < 1:
        raise InputError("--iters", f"must be >= 1, got {iters}")
    u_prev = _finite(u_prev, "--u-prev")
    r = _finite(r, "--r")
    f_hat = _finite(f_hat, "--f-hat")
    if tau_a is not None:
        tau_a = _finite(tau_a, "--tau-a")
    qp, pl = build_qp(plant, T, operator, Ny, Nu, lam, umax, dumax, tau_a is not None, ymax)
    xv = _parse_x(x, pl.n)
    if abs(u_prev) > qp.u_max:
        raise InputError("--u-prev", f"|u_prev| = {abs(u_prev):g} exceeds the input limit "
                                     f"--umax = {qp.u_max:g}")
    p = pack_p(qp, xv, u_prev, r, f_hat, tau_a)
    try:
        emb = embedded_matrices(qp, iters) if solver == "embedded" else None
        sol = solve(qp, p, solver, embedded=emb)
    except QPInfeasible as exc:
        raise QPFailed(f"infeasible: {exc}", 3) from None
    except QPSolverFailed as exc:
        raise QPFailed(f"solver failed: {exc}", 4) from None
    out = {
        "u": sol.u,
        "u_sequence": sol.u_sequence[:, 0],
        "du_sequence": sol.du_sequence[:, 0],
        "cost": sol.cost,
        "status": sol.status,
        "solver": sol.solver,
        "operator": operator.value,
        "basis": qp.basis,
        "qp": {"H": qp.H, "F": qp.F, "A_in": qp.A_in, "b": qp.b(p)[:, 0], "b0": qp.b0[:, 0],
               "S": qp.S, "p": p[:, 0], "p_layout": [list(t) for t in qp.p_layout],
               "z": sol.z[:, 0]},
    }
    if as_json:
        typer.echo(json.dumps(jsonable(out)))
        return
    typer.echo(f"u = {sol.u:.9g}   ({operator.value}-MPC, solver {sol.solver}, {sol.status})")
    typer.echo("u_sequence  = " + " ".join(f"{v:.6g}" for v in sol.u_sequence[:, 0]))
    typer.echo("du_sequence = " + " ".join(f"{v:.6g}" for v in sol.du_sequence[:, 0]))
    typer.echo(f"cost J = {sol.cost:.9g}")


def qp_export(
    plant: Annotated[str, typer.Option("--plant", help="Built-in name (sbw2, sbw6) or .toml.")],
    T: Annotated[float, typer.Option("--T", help="Sampling period [s].")],
    out: Annotated[Path, typer.Option("-o", "--out",
                                         help="Output stem: writes STEM.npz, STEM.json.")],
    operator: Annotated[Operator, typer.Option("--operator")] = Operator.delta,
    Ny: Annotated[int, typer.Option("--Ny")] = 20,
    Nu: Annotated[int, typer.Option("--Nu")] = 4,
    lam: Annotated[float, typer.Option("--lambda")] = 1.0,
    umax: Annotated[float, typer.Option("--umax")] = 2.5,
    dumax: Annotated[float, typer.Option("--dumax")] = 0.2,
    ymax: Annotated[float | None, typer.Option("--ymax")] = None,
    tau: Annotated[bool, typer.Option("--tau/--no-tau", help="Include τ_a in p.")] = False,
    raw: Annotated[bool, typer.Option("--raw-delta", help="Export raw δ coordinates.")] = False,
    iters: Annotated[int, typer.Option("--iters", help="Also export embedded-solver "
                                                       "constants for this many iterations "
                                                       "(0: none).")] = 0,
) -> None:
    """Write the condensed QP (H, F, Y, A_in, b0, S, u/U maps, p layout) as .npz and .json."""
    qp, _ = build_qp(plant, T, operator, Ny, Nu, lam, umax, dumax, tau, ymax)
    scale = None
    if raw:
        if operator != Operator.delta:
            raise InputError("--raw-delta", "only with --operator delta")
        qp, scale = raw_delta(qp)
    if iters < 0:
        raise InputError("--iters", f"must be >= 0, got {iters}")
    arrays = {k: getattr(qp, k) for k in ("H", "F", "Y", "A_in", "b0", "S", "u_z", "u_p",
                                          "U_z", "U_p", "dU_z", "dU_p")}
    if scale is not None:
        arrays["raw_scale"] = scale
    if iters:
        e = embedded_matrices(qp, iters)
        for k in ("Gm", "g0", "Gp", "beta", "lo", "hi", "rows", "Ku_p", "Ku_y", "Zp", "Zy",
                  "row_scale"):
            arrays[f"embedded_{k}"] = getattr(e, k)
    meta = {"plant": plant, "operator": qp.operator, "basis": qp.basis, "T": qp.T,
            "Ny": qp.Ny, "Nu": qp.Nu, "lambda": qp.lam, "u_min": qp.u_min, "u_max": qp.u_max,
            "du_min": qp.du_min, "du_max": qp.du_max, "y_max": qp.y_max,
            "p_layout": [list(t) for t in qp.p_layout], "row_labels": list(qp.row_labels),
            "form": "min 0.5 z'Hz + (F p)'z + 0.5 p'Yp  s.t.  A_in z <= b0 + S p; "
                    "u = u_z z + u_p p; U = U_z z + U_p p",
            "embedded_iters": iters}
    buf = io.BytesIO()
    np.savez(buf, **arrays, meta=np.array(json.dumps(jsonable(meta))))
    stem = Path(str(out).removesuffix(".npz").removesuffix(".json"))
    npz = atomic_write_bytes(stem.with_name(stem.name + ".npz"), buf.getvalue())
    js = atomic_write_text(stem.with_name(stem.name + ".json"),
                           json.dumps(jsonable({"meta": meta, **arrays}), indent=1))
    typer.echo(f"wrote {npz} and {js}")


def register(app: typer.Typer) -> None:
    """Add ``mpc-step`` and the ``qp`` group (``qp export``)."""
    app.command("mpc-step")(mpc_step)
    grp = typer.Typer(help="Condensed MPC QP matrices.", no_args_is_help=True)
    grp.command("export")(qp_export)
    app.add_typer(grp, name="qp")
