"""``sbw-design step``: the Python reference of exactly the controller ``codegen`` emits.

Runs the same program with the same QP realisation (``--qp``, as ``codegen``: the exact
active-set solver's Python twin by default for double/float); float targets: the float64
evaluator; fixed targets: the bit-true integer evaluator on the C back end's plan, from the
initial state over the rows of IN ("y r" or "y r tau", rad and N·m; a plant with p outputs:
y_1 … y_p r_1 … r_p [τ]) and writes one line per row with every input u_1 … u_m [V]
(``%.17g``), the format the generated harness prints.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from codegen.atomic import write_text
from sbw_design.cli import options as opt
from sbw_design.cli.codegen import ControllerArgs, controller_options
from sbw_design.control.twin import STEP_TARGETS, input_sizes, read_rows, reference, run_rows
from sbw_design.errors import InputError


@controller_options
def step(
    gains: opt.GainsIn,
    target: Annotated[str, typer.Option("--target", help=", ".join(STEP_TARGETS))],
    inputs: Annotated[Path, typer.Option(
        "--inputs", help="Rows 'y r [tau]' (p outputs: y_1…y_p r_1…r_p [tau]).")],
    output: Annotated[Path, typer.Option(
        "-o", "--output", help="One line per row: u [V] (every input).")],
    ctl: ControllerArgs,
) -> None:
    """Run the Python reference of the controller ``codegen`` emits over rows of IN."""
    if target not in STEP_TARGETS:
        raise InputError("--target", f"must be one of {', '.join(STEP_TARGETS)}, "
                         f"got {target!r}")
    opt.output_file(output, "--output")
    if output.resolve() == inputs.resolve():
        raise InputError("--output", "is the --inputs file; write the outputs elsewhere")
    prog, tr, _ = ctl.program(gains, f"c-{target}", nothing="no output written")
    rows = read_rows(inputs, sizes=input_sizes(prog))
    lines = run_rows(reference(prog, target, ctl.qp_iters), prog, rows)
    write_text(output, "\n".join(lines) + "\n")
    for note in tr.verification.notes:
        typer.echo(f"note: {note}")
    typer.echo(f"wrote {output} ({len(lines)} steps, {target} reference of {prog.name})")


def register(app: typer.Typer) -> None:
    """Add ``step``."""
    app.command("step")(step)
