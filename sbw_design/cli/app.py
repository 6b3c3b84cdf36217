"""The ``sbw-design`` command line (typer): wires one module per command and maps every error
to a one-line message and an exit code.

Exit codes: 0 ok; 1 unexpected internal error (one line; ``--debug`` shows the traceback);
2 bad input (the message names the field or flag); 3 design proven infeasible, or an MPC QP
infeasible; 4 verification failed (or a QP solver failure); 5 design undecided (no certified
design and no proof of infeasibility; the message has a diagnosis); 130 interrupted.
"""

from __future__ import annotations

import importlib
import sys
import traceback
import warnings
from typing import Annotated

import typer

from codegen.exceptions import CodegenError
from mpc_qp.exceptions import QPError
from sbw_design.errors import SbwError

#: one module per command (or command group), named after it
COMMAND_MODULES: tuple[str, ...] = ("plant", "synth", "verify", "certify", "mpc_step", "qp",
                                    "simulate", "wordlength", "codegen", "step", "prove",
                                    "reproduce", "campaign")

#: modules whose UserWarnings (attributed by warnings' stacklevel to the caller of the solver)
#: the CLI silences: the command reports the outcome itself
SOLVER_WARNING_MODULES: tuple[str, ...] = (r"cvxpy(\.|$)", r"lmi(\.|$)", r"mpc_qp(\.|$)")

app = typer.Typer(
    name="sbw-design",
    help="Fault-tolerant steer-by-wire control design in the delta-operator domain: "
    "LMI gains (Theorems 5.1-5.3), condensed MPC QPs, closed-loop simulation, fixed-point "
    "word-length study, C code generation and verification reports. Exit codes: 0 ok, "
    "2 bad input, 3 proven infeasible, 4 verification failed, 5 design undecided.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts carry units like "[s]"; rich markup would eat them
    add_completion=False,
)


@app.callback()
def _root(debug: Annotated[bool, typer.Option(
        "--debug", help="Show the Python traceback of an error.")] = False) -> None:
    """Options common to every command (read by :func:`main` before the command runs)."""


for _name in COMMAND_MODULES:
    importlib.import_module(f"sbw_design.cli.{_name}").register(app)


def _exit_code(exc: BaseException) -> int | None:
    """The exit code of a typed library error (None: not one of ours)."""
    if isinstance(exc, SbwError):
        return exc.exit_code
    if isinstance(exc, CodegenError | QPError) and isinstance(exc, ValueError):
        return 2
    if isinstance(exc, QPError):
        return 4
    return None


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point: run the app, turn every error into one line and a code."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = args[:1] == ["--debug"]  # a root option: before the command
    try:
        with warnings.catch_warnings():
            for mod in SOLVER_WARNING_MODULES:
                warnings.filterwarnings("ignore", category=UserWarning, module=mod)
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            app(args=args, prog_name="sbw-design", standalone_mode=True)
    except SystemExit as exc:
        return int(exc.code or 0) if not isinstance(exc.code, str) else 1
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place every error becomes a line
        if debug:
            traceback.print_exc()
        code = _exit_code(exc)
        if code is None:
            typer.echo(f"error: unexpected {type(exc).__name__}: {exc} (this is a bug; rerun "
                       "with --debug before the command for the traceback)", err=True)
            return 1
        typer.echo(f"error: {exc}", err=True)
        return code
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
