"""The ``sbw-design`` command line (typer). Each feature registers its commands from
``sbw_design/commands/<feature>.py``; this module only wires them and maps errors to exit codes:
2 bad input, 3 infeasible design, 4 verification failed (ARCHITECTURE.md)."""

from __future__ import annotations

import importlib
import sys
import warnings

import typer

from sbw_design.errors import SbwError

COMMAND_MODULES: tuple[str, ...] = ("plant", "report", "mpc", "simulate", "design", "wordlength",
                                 "codegen")

#: modules whose UserWarnings (attributed by warnings' stacklevel to the caller of the solver)
#: the CLI silences
SOLVER_WARNING_MODULES: tuple[str, ...] = (r"cvxpy(\.|$)", r"lmi(\.|$)", r"mpc_qp(\.|$)")

app = typer.Typer(
    name="sbw-design",
    help="Fault-tolerant steer-by-wire control design in the delta-operator domain: "
    "LMI gains (Theorems 5.1-5.3), condensed MPC QPs, closed-loop simulation, fixed-point "
    "word-length study, C code generation and verification reports.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts carry units like "[s]"; rich markup would eat them
    add_completion=False,
)

for _name in COMMAND_MODULES:
    importlib.import_module(f"sbw_design.cli._{_name}").register(app)


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point: run the app, turn typed errors into one-line messages."""
    try:
        with warnings.catch_warnings():
            # solver warnings (cvxpy "Solution may be inaccurate", ...) are noise on the command
            # line: the command reports the outcome (error line, exit 3/4) itself
            for mod in SOLVER_WARNING_MODULES:
                warnings.filterwarnings("ignore", category=UserWarning, module=mod)
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            app(args=argv, prog_name="sbw-design", standalone_mode=True)
    except SystemExit as exc:
        return int(exc.code or 0)
    except SbwError as exc:
        typer.echo(f"error: {exc}", err=True)
        return exc.exit_code
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
