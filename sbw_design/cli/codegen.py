"""``sbw-design codegen``: C for a microcontroller from a verified gain file.

The gain file is verified first (exit 4 and nothing written when its certificate fails); the
controller program is built on the file's plant at the file's T, its QP expanded into the
embedded dual fast-gradient method (``--qp-iters``, ``--qp-restart``; defaults in
``mpc_qp.solvers``), and the C directory written atomically: ``sbw_ctrl.c/.h``, golden vectors,
harness and Makefile (``make test`` host + sanitizers, ``make mcu-test`` Cortex-M4 under qemu,
``make size``). An existing DIR is replaced only with ``--force`` and untouched on failure.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mpc_qp.solvers import DEFAULT_ITERS, DEFAULT_RESTART
from sbw_design.cli import options as opt
from sbw_design.control.assemble import controller_program
from sbw_design.errors import InputError

C_TARGETS = ("c-double", "c-float", "c-fixed16", "c-fixed32")
#: golden vectors at most (each is one controller step in the harness)
MAX_VECTORS = 100_000

QPIters = Annotated[int, typer.Option("--qp-iters", help="Dual fast-gradient iterations.")]
QPRestart = Annotated[int, typer.Option(
    "--qp-restart", help="Momentum restart period (0: plain FISTA).")]
PlantCheck = Annotated[str | None, typer.Option(
    "--plant", help="Optional: refuse unless this plant is the gain file's plant (the file "
                    "carries its whole plant).")]
ControllerOpt = Annotated[str | None, typer.Option(
    "--controller", help="Controller (default: the first one using the file's theorem).")]
SchemeOpt = Annotated[str | None, typer.Option(
    "--scheme", help="5.3 or 5.4 (default: the controller's scheme for the file's theorem).")]


def codegen(
    gains: opt.GainsIn,
    target: Annotated[str, typer.Option("--target", help=", ".join(C_TARGETS))],
    output: Annotated[Path, typer.Option("-o", "--output", help="Output directory.")],
    controller: ControllerOpt = None,
    scheme: SchemeOpt = None,
    plant: PlantCheck = None,
    Ny: opt.Ny = 20,
    Nu: opt.Nu = 4,
    lam: opt.Lam = 1.0,
    qp_iters: QPIters = DEFAULT_ITERS,
    qp_restart: QPRestart = DEFAULT_RESTART,
    vectors: Annotated[int, typer.Option("--vectors", help="Golden vectors (steps).")] = 200,
    seed: opt.Seed = 0,
    force: opt.Force = False,
) -> None:
    """Emit C for a verified gain file: sbw_ctrl.c/.h, golden vectors, harness, Makefile."""
    if target not in C_TARGETS:
        raise InputError("--target", f"must be one of {', '.join(C_TARGETS)}, got {target!r}")
    if not 1 <= vectors <= MAX_VECTORS:
        raise InputError("--vectors", f"must lie in 1…{MAX_VECTORS}, got {vectors}")
    out = opt.output_dir(output, "--output", force)
    prog, tr = controller_program(gains, controller, scheme, plant,
                                  opt.mpc_settings(Ny, Nu, lam), qp_iters, qp_restart)
    if target.startswith("c-fixed"):
        from codegen.fixed_c import emit_fixed_c

        d = emit_fixed_c(prog, None, None, out, target=target, n_vectors=vectors,
                         seed=opt.seed(seed), qp_iters=qp_iters)
    else:
        from codegen.build import emit_float_c

        d = emit_float_c(prog, out, target, n_vectors=vectors, seed=opt.seed(seed))
    qp = (f", QP {qp_iters} iterations{f', restart {qp_restart}' if qp_restart else ''}"
          if prog.meta.get("qp_expanded") else "")
    for note in tr.verification.notes:
        typer.echo(f"note: {note}")
    typer.echo(f"wrote {d} ({target}, {prog.name}, T = {prog.T:g} s{qp}); "
               f"run `make -C {d} test`")


def register(app: typer.Typer) -> None:
    """Add ``codegen``."""
    app.command("codegen")(codegen)
