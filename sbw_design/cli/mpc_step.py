"""``sbw-design mpc-step``: one condensed-MPC move (thesis (5-19)…(5-36)) for a plant at T.

``--operator delta`` uses the δ-model (z = T-scaled δ-transforms of the input), ``--operator
q`` the shift twin (z = input increments). ``--solver embedded`` runs the Python twin of what
the generated C runs: ``--qp active-set`` (default; the exact dual active-set solver, cold
start, with the tolerances of the ``--real`` type), ``--qp explicit`` (the explicit law over
``--qp-box``, built offline first) or ``--qp fgm`` (the fixed-iteration fast gradient,
``--iters``). Exit codes: 2 bad input, 3 infeasible QP at this parameter, 4 solver failure.
For a plant with m inputs and p outputs ``--u-prev`` and ``--f-hat`` take m comma-separated
numbers (one per input; ``--f-hat`` one per column of E), ``--r`` p numbers,
``--umax``/``--dumax`` one number or m; the sequences print one row per sample with every
input.
"""

from __future__ import annotations

import json
from enum import StrEnum
from typing import Annotated

import numpy as np
import typer

from mpc_qp.condensed import CondensedQP, pack_p
from mpc_qp.exceptions import QPInfeasible, QPParameterError, QPSolverFailed, SettingsError
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import DEFAULT_ITERS, SOLVERS, QPSolution, embedded_matrices, solve
from sbw_design.cli import options as opt
from sbw_design.cli.codegen import check_method_fits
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
    except SettingsError as exc:  # a per-input limit that does not fit the plant
        raise InputError(opt.MPC_FLAGS.get(exc.field, exc.field), exc.problem) from None
    except QPParameterError as exc:
        raise InputError("--plant", str(exc)) from None


def mpc_step(
    plant: opt.Plant,
    T: opt.SamplingT,
    x: Annotated[str, typer.Option("--x", help="State estimate x̂, comma-separated.")],
    u_prev: Annotated[str, typer.Option(
        "--u-prev", help="Previous input u(t_{k-1}) [V], one per input, comma-separated.")],
    r: Annotated[str, typer.Option(
        "--r", help="Reference held over the horizon [rad], one per output, comma-separated.")],
    operator: Annotated[Operator, typer.Option("--operator")] = Operator.delta,
    Ny: opt.Ny = 20,
    Nu: opt.Nu = 4,
    lam: opt.Lam = 1.0,
    umax: opt.UmaxList = "2.5",
    dumax: opt.DUmaxList = "0.2",
    ymax: opt.Ymax = None,
    f_hat: Annotated[str, typer.Option(
        "--f-hat", help="Fault estimate f̂ (held) [V], one per fault channel, comma-separated "
                        "(one number: every channel).")] = "0",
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
    if tau_a is not None:
        tau_a = opt.finite(tau_a, "--tau-a")
    lims = [opt.number_list(v, f) for v, f in ((umax, "--umax"), (dumax, "--dumax"))]
    settings = opt.mpc_settings(Ny, Nu, lam, *lims, ymax)
    qp, pl = plant_qp(plant, T, operator.value, settings, tau_a is not None)
    p = _parameters(qp, settings, x, u_prev, r, f_hat, tau_a, pl.n)
    try:
        if solver == "embedded":
            sol = _embedded(qp, p, qp_method, real, qp_box, iters)
        else:
            sol = solve(qp, p, solver)
    except QPInfeasible as exc:
        raise QPFailed(f"infeasible: {exc}", 3) from None
    except QPSolverFailed as exc:
        raise QPFailed(f"solver failed: {exc}", 4) from None
    _print(sol, qp, p, operator.value, as_json)


def _parameters(qp: CondensedQP, settings: MPCSettings, x: str, u_prev: str, r: str,
                f_hat: str, tau_a: float | None, n: int) -> np.ndarray:
    """The QP parameter p from the option strings (each refused naming its flag)."""
    xv = opt.vector(x, n, "--x")
    nf = qp.slice_of("f_hat").stop - qp.slice_of("f_hat").start
    up = opt.channels(u_prev, qp.m, "--u-prev")
    rv = opt.channels(r, qp.n_out, "--r")
    fv = opt.channels(f_hat, nf, "--f-hat", broadcast=True)
    try:
        umax_v = settings.vector("u_max", qp.m)
    except SettingsError as exc:
        raise InputError("--umax", exc.problem) from None
    for i in np.flatnonzero(np.abs(up) > umax_v):
        raise InputError("--u-prev", f"|u_prev| = {abs(up[i]):g} exceeds the input limit "
                                     f"--umax = {umax_v[i]:g}"
                                     + (f" of input {i + 1}" if qp.m > 1 else ""))
    return pack_p(qp, xv, up, rv, fv, tau_a)


def _print(sol: QPSolution, qp: CondensedQP, p: np.ndarray, operator: str,
           as_json: bool) -> None:
    """The move, the sequences and the cost (or one JSON object with the QP)."""
    useq, duseq = _columns(sol.u_sequence), _columns(sol.du_sequence)
    if as_json:
        typer.echo(json.dumps(jsonable({
            "u": sol.u, "u_sequence": useq, "du_sequence": duseq,
            "cost": sol.cost, "status": sol.status, "solver": sol.solver,
            "iterations": sol.iterations,
            "operator": operator, "basis": qp.basis,
            "qp": {"H": qp.H, "F": qp.F, "A_in": qp.A_in, "b": qp.b(p)[:, 0], "b0": qp.b0[:, 0],
                   "S": qp.S, "p": p[:, 0], "p_layout": [list(t) for t in qp.p_layout],
                   "z": sol.z[:, 0]}})))
        return
    u = np.atleast_1d(sol.u)
    typer.echo(f"u = {', '.join(f'{v:.9g}' for v in u)}   ({operator}-MPC, solver "
               f"{sol.solver}, {sol.status}"
               + ("" if "iterations" in sol.status else f", {sol.iterations} iterations") + ")")
    if qp.m == 1:
        typer.echo("u_sequence  = " + " ".join(f"{v:.6g}" for v in useq))
        typer.echo("du_sequence = " + " ".join(f"{v:.6g}" for v in duseq))
    else:  # one row per sample t_k … t_{k+Nu}, every input
        for label, seq in (("u_sequence", useq), ("du_sequence", duseq)):
            typer.echo(f"{label} (rows: samples, columns: inputs)")
            for row in seq:
                typer.echo("  " + " ".join(f"{v:.6g}" for v in row))
    typer.echo(f"cost J = {sol.cost:.9g}")


def _columns(seq: np.ndarray) -> np.ndarray:
    """A (Nu+1, m) sequence as printed: a flat list for one input, rows otherwise."""
    return seq[:, 0] if seq.shape[1] == 1 else seq


def _embedded(qp, p, method: str, real: str, box: str | None, iters: int):  # noqa: ANN001, ANN202
    """The twin of the generated C's QP call (InputError on a bad option)."""
    from codegen.exceptions import ProgramError
    from codegen.qp_embed import QP_METHODS, embedded_solution, parse_box

    if method not in QP_METHODS:
        raise InputError("--qp", f"must be one of {', '.join(QP_METHODS)}, got {method!r}")
    if real not in ("double", "float"):
        raise InputError("--real", f"must be double or float, got {real!r}")
    check_method_fits(method, qp.m)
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
