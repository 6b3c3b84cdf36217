"""``sbw-design mpc-step``: one condensed-MPC move (thesis (5-19)…(5-36)) for a plant at T.

``--operator delta`` uses the δ-model (z = T-scaled δ-transforms of the input), ``--operator
q`` the shift twin (z = input increments). ``--solver embedded`` runs the Python twin of what
the generated C runs: ``--qp active-set`` (default; the exact dual active-set solver, cold
start, with the tolerances of the ``--real`` type), ``--qp explicit`` (the explicit law over
``--qp-box``, built offline first) or ``--qp fgm`` (the fixed-iteration fast gradient,
``--iters``). Exit codes: 2 bad input, 3 infeasible QP at this
parameter, 4 solver failure.
"""

from __future__ import annotations

import json
from enum import StrEnum
from typing import Annotated

import typer

from mpc_qp.condensed import pack_p
from mpc_qp.exceptions import QPInfeasible, QPParameterError, QPSolverFailed
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import DEFAULT_ITERS, SOLVERS, embedded_matrices, solve
from sbw_design.cli import options as opt
from sbw_design.control.controllers import condensed_qp
from sbw_design.errors import InputError, QPFailed
from sbw_design.io import jsonable
from sbw_design.model.delta import c2delta, check_T
from sbw_design.model.plant import load_plant


class Operator(StrEnum):
    delta = "delta"
    q = "q"


def plant_qp(plant: str, T: float, operator: str, settings: MPCSettings,
             with_tau: bool = False) -> tuple[object, object]:
    """(condensed QP, plant) of ``plant`` at ``T`` [s]; a plant the builders cannot take names
    ``--plant``."""
    p = load_plant(plant)
    model = c2delta(p, check_T(T, "--T"))
    try:
        return condensed_qp(model, operator, settings, with_tau=with_tau), p
    except QPParameterError as exc:
        raise InputError("--plant", str(exc)) from None


def mpc_step(
    plant: opt.Plant,
    T: opt.SamplingT,
    x: Annotated[str, typer.Option("--x", help="State estimate x̂, comma-separated.")],
    u_prev: Annotated[float, typer.Option("--u-prev", help="Previous input u(t_{k-1}) [V].")],
    r: Annotated[float, typer.Option("--r", help="Reference, held over the horizon [rad].")],
    operator: Annotated[Operator, typer.Option("--operator")] = Operator.delta,
    Ny: opt.Ny = 20,
    Nu: opt.Nu = 4,
    lam: opt.Lam = 1.0,
    umax: opt.Umax = 2.5,
    dumax: opt.DUmax = 0.2,
    ymax: opt.Ymax = None,
    f_hat: Annotated[float, typer.Option("--f-hat", help="Fault estimate f̂ (held) [V].")] = 0.0,
    tau_a: Annotated[float | None, typer.Option("--tau-a", help="Measured τ_a [N·m].")] = None,
    solver: Annotated[str, typer.Option("--solver", help=f"One of {', '.join(SOLVERS)}.")]
    = "clarabel",
    iters: Annotated[int, typer.Option(
        "--iters", help="Embedded solver iterations (momentum restart every 10).")
    ] = DEFAULT_ITERS,
    qp_method: Annotated[str, typer.Option(
        "--qp", help="With --solver embedded: active-set | explicit | fgm.")] = "active-set",
    qp_box: Annotated[str | None, typer.Option(
        "--qp-box", help="--qp explicit: parameter box lo:hi,... in p order.")] = None,
    real: Annotated[str, typer.Option(
        "--real", help="With --solver embedded: C real type double | float.")] = "double",
    as_json: opt.AsJson = False,
) -> None:
    """Solve one condensed MPC step and print the first move (and the QP)."""
    if solver not in SOLVERS:
        raise InputError("--solver", f"unknown solver {solver!r}; choose {', '.join(SOLVERS)}")
    if iters < 1:
        raise InputError("--iters", f"must be >= 1, got {iters}")
    u_prev, r, f_hat = (opt.finite(v, f) for v, f in ((u_prev, "--u-prev"), (r, "--r"),
                                                       (f_hat, "--f-hat")))
    if tau_a is not None:
        tau_a = opt.finite(tau_a, "--tau-a")
    settings = opt.mpc_settings(Ny, Nu, lam, umax, dumax, ymax)
    qp, pl = plant_qp(plant, T, operator.value, settings, tau_a is not None)
    xv = opt.vector(x, pl.n, "--x")
    if abs(u_prev) > settings.u_max:
        raise InputError("--u-prev", f"|u_prev| = {abs(u_prev):g} exceeds the input limit "
                                     f"--umax = {settings.u_max:g}")
    p = pack_p(qp, xv, u_prev, r, f_hat, tau_a)
    try:
        if solver == "embedded":
            sol = _embedded(qp, p, qp_method, real, qp_box, iters)
        else:
            sol = solve(qp, p, solver)
    except QPInfeasible as exc:
        raise QPFailed(f"infeasible: {exc}", 3) from None
    except QPSolverFailed as exc:
        raise QPFailed(f"solver failed: {exc}", 4) from None
    if as_json:
        typer.echo(json.dumps(jsonable({
            "u": sol.u, "u_sequence": sol.u_sequence[:, 0], "du_sequence": sol.du_sequence[:, 0],
            "cost": sol.cost, "status": sol.status, "solver": sol.solver,
            "iterations": sol.iterations,
            "operator": operator.value, "basis": qp.basis,
            "qp": {"H": qp.H, "F": qp.F, "A_in": qp.A_in, "b": qp.b(p)[:, 0], "b0": qp.b0[:, 0],
                   "S": qp.S, "p": p[:, 0], "p_layout": [list(t) for t in qp.p_layout],
                   "z": sol.z[:, 0]}})))
        return
    typer.echo(f"u = {sol.u:.9g}   ({operator.value}-MPC, solver {sol.solver}, {sol.status}, "
               f"{sol.iterations} iterations)")
    typer.echo("u_sequence  = " + " ".join(f"{v:.6g}" for v in sol.u_sequence[:, 0]))
    typer.echo("du_sequence = " + " ".join(f"{v:.6g}" for v in sol.du_sequence[:, 0]))
    typer.echo(f"cost J = {sol.cost:.9g}")


def _embedded(qp, p, method: str, real: str, box: str | None, iters: int):  # noqa: ANN001, ANN202
    """The twin of the generated C's QP call (InputError on a bad option)."""
    from codegen.exceptions import ProgramError
    from codegen.qp_embed import QP_METHODS, embedded_solution, parse_box

    if method not in QP_METHODS:
        raise InputError("--qp", f"must be one of {', '.join(QP_METHODS)}, got {method!r}")
    if real not in ("double", "float"):
        raise InputError("--real", f"must be double or float, got {real!r}")
    try:
        b = parse_box(box, qp.np_) if box is not None else None
        if method == "explicit" and b is None:
            raise InputError("--qp-box", "--qp explicit needs the parameter box")
        if method == "fgm":
            return solve(qp, p, "embedded", embedded=embedded_matrices(qp, iters))
        sol = embedded_solution(qp, p, method, real, box=b)
    except ProgramError as exc:
        raise InputError("--qp-box", str(exc)) from None
    if sol.status == "infeasible":
        raise QPInfeasible("the embedded solver found no feasible move at this parameter")
    return sol


def register(app: typer.Typer) -> None:
    """Add ``mpc-step``."""
    app.command("mpc-step")(mpc_step)
