"""``sbw-design prove DIR``: Frama-C EVA on a directory written by ``sbw-design codegen``.

Runs :func:`codegen.prove.prove` (a generated analysis driver; fixed-point targets: every raw
input on every step of an unbounded run; float targets: one step from the range analysis's
state box, invariance asserted) and writes ``proof.json`` beside the code. Exit codes: 0 proven
(0 alarms, every statement of the step reached), 4 not proven (the alarms or the missing claim
are printed), 2 bad input (not a generated directory, Frama-C not installed).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Annotated

import typer

from codegen.meta import META_FILE
from codegen.prove import prove as run_eva
from sbw_design.errors import InputError, VerificationFailed

INSTALL = "apt-get install frama-c-base"


def prove(
    directory: Annotated[Path, typer.Argument(help="C directory written by sbw-design codegen.")],
    timeout: Annotated[float, typer.Option("--timeout", help="Analysis time limit [s].")] = 900.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print proof.json.")] = False,
) -> None:
    """Prove generated C free of runtime errors with Frama-C EVA (writes DIR/proof.json)."""
    if not (directory / META_FILE).is_file():
        raise InputError("DIR", f"{directory} is not a directory written by sbw-design codegen "
                                f"(no {META_FILE})")
    if shutil.which("frama-c") is None:
        raise InputError("frama-c", f"not installed; install it with `{INSTALL}`")
    if not timeout > 0:
        raise InputError("--timeout", f"must be > 0 s, got {timeout}")
    r = run_eva(directory, timeout=timeout)
    if as_json:
        typer.echo(json.dumps(r.to_json()))
    else:
        typer.echo(f"{directory}: {r.verdict} ({r.analyser}; {len(r.alarms)} alarms, "
                   f"sbw_ctrl_step statement coverage {100 * r.step_coverage:.1f} %, "
                   f"{r.seconds:.1f} s)")
        for c in r.claims:
            typer.echo(f"  shown: {c}")
        for a in r.alarms:
            typer.echo(f"  alarm {a.file}:{a.line}: {a.kind}: {a.property} ({a.status})")
        typer.echo(f"  rerun: {r.command}")
    if r.verdict.startswith("error"):
        raise InputError("DIR", r.verdict)
    if not r.proven:
        raise VerificationFailed(f"{directory}: {r.verdict}")


def register(app: typer.Typer) -> None:
    """Add ``prove``."""
    app.command("prove")(prove)
