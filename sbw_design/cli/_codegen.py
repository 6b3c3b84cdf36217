"""``sbw-design codegen`` and ``sbw-design step``: C for a microcontroller, and its Python twin.

``codegen --gains FILE --target {c-double,c-float,c-fixed16,c-fixed32} -o DIR`` verifies the
gain file (the certificate must hold, :func:`sbw_design.design.synth.verify_gainfile`; exit 4
otherwise, nothing written), builds the controller program
(:func:`sbw_design.control.controllers.build_program` on the file's plant at the file's T),
expands its
QP into the embedded dual fast-gradient method (``--qp-iters``, ``--qp-restart``) and writes the
C output directory atomically (``codegen.build.emit_float_c`` for the float targets,
``codegen.fixed_c.emit_fixed_c`` for the fixed ones): ``make test`` / ``make mcu-test`` /
``make size`` inside it.  An existing DIR is replaced only with ``--force`` and is untouched
when anything fails.

``step --gains FILE --target {double,float,fixed16,fixed32} --inputs IN -o OUT`` runs the Python
reference of exactly the controller ``codegen`` emits for the same options (same program, same
expanded QP; float targets: the float64 evaluator :class:`codegen.floateval.FloatController`,
fixed targets: :class:`codegen.fixed.FixedController` on the plan of
:func:`codegen.fixed_c.fixed_c_plan`) from the initial state over the rows of IN and writes one
u [V] per line (``%.17g``).  IN: one row per step, "y r" (rad; τ_a = 0) or "y r tau" (τ_a in
N·m), whitespace or comma separated, blank lines and ``#`` comments skipped.  The generated
harness (``build/host/test_main IN``) prints the C outputs in the same format.

Default QP settings (``mpc_qp.solvers.DEFAULT_ITERS`` = 40 iterations, momentum restart every
``DEFAULT_RESTART`` = 10; set there once), measured on the δ-MPC FTC (sbw2, Ny = 20, Nu = 4,
repaired Theorem 5.2 gains; reports/codegen-figures.md, benchmarks/codegen_figures.py): c-float
≈ 18 300 host instructions per step (callgrind -O2), ≈ 17 000 on the Cortex-M4 (qemu -icount),
4.6 kB flash, 0.8 kB RAM; QP move within 2e-6 V (T = 0.01) and 3e-12 V (T = 0.001) of Clarabel
on the golden trajectory.  At T = 0.1 s the dual method is slow when the Δu limits bind with large
multipliers: 40 iterations leave up to 0.4 V there (300 plain FISTA iterations: 1.7e-2 V) --
give ``--qp-iters`` accordingly.

Exit codes: 2 bad input (names the field), 4 gain file fails verification.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from mpc_qp.solvers import DEFAULT_ITERS, DEFAULT_RESTART
from sbw_design.control.controllers import (
    CONTROLLERS,
    MPCSettings,
    build_program,
    check_names,
    required_theorem,
)
from sbw_design.design.gainfile import GainFile, read_gainfile
from sbw_design.design.synth import verify_gainfile
from sbw_design.errors import InputError, VerificationFailed
from sbw_design.io import atomic_write_text, check_output_file
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin, load_plant

C_TARGETS = ("c-double", "c-float", "c-fixed16", "c-fixed32")
STEP_TARGETS = ("double", "float", "fixed16", "fixed32")
DEFAULT_QP_ITERS = DEFAULT_ITERS  # the embedded method's defaults live in mpc_qp.solvers
DEFAULT_QP_RESTART = DEFAULT_RESTART
_BUILTINS = ("sbw2", "sbw6")


def _plant_for(gf: GainFile, plant: str | None) -> Any:
    """The plant of the gain file (its builtin name, or ``--plant``), checked against it."""
    name = plant or gf.plant_name
    if plant is None and name not in _BUILTINS:
        raise InputError("--plant", f"the gain file's plant {gf.plant_name!r} is not built in; "
                         "give --plant NAME|FILE.toml")
    p = builtin(name) if plant is None else load_plant(plant)
    for key in ("A", "B", "C"):
        mine = np.asarray(getattr(p, key), dtype=float)
        theirs = np.asarray(gf.continuous[key], dtype=float)
        if mine.shape != theirs.shape or not np.allclose(mine, theirs, rtol=1e-9, atol=1e-12):
            raise InputError("--plant", f"plant {p.name!r} differs from the gain file's "
                             f"continuous {key}")
    return p


def _qp_options(iters: int, restart: int) -> tuple[int, int | None]:
    if isinstance(iters, bool) or iters < 1:
        raise InputError("--qp-iters", f"must be an integer ≥ 1, got {iters}")
    if restart < 0:
        raise InputError("--qp-restart", f"must be ≥ 0 (0: plain FISTA), got {restart}")
    return iters, (restart or None)


def expanded_program(gains: Path, controller: str, scheme: str, plant: str | None,
                     settings: MPCSettings, qp_iters: int, qp_restart: int, *,
                     nothing: str = "no code emitted") -> Any:
    """Verified gain file → controller Program with the QP expanded (shared by both commands).

    Raises InputError (exit 2) for bad options and VerificationFailed (exit 4) when the
    certificate of the gain file does not hold (the message ends with ``(nothing)``).
    """
    check_names(controller, scheme)
    iters, restart = _qp_options(qp_iters, qp_restart)
    gf = read_gainfile(gains)
    need = required_theorem(controller, scheme)
    if need is not None and gf.theorem != need:
        raise InputError("--gains", f"{controller} (scheme {scheme}) needs Theorem {need} "
                         f"gains, the file has Theorem {gf.theorem}")
    cert = verify_gainfile(gf)
    if not cert.holds:
        raise VerificationFailed(f"{gains}: certificate of Theorem {gf.theorem} does not hold: "
                                 + "; ".join(cert.reasons) + f" ({nothing})")
    p = _plant_for(gf, plant)
    model = c2delta(p, gf.T)
    prog = build_program(controller, model, dict(gf.gains), scheme=scheme, settings=settings)
    from codegen.program import expand_qp

    return expand_qp(prog, iters=iters, restart=restart)


def _fixed_c() -> Any:
    try:
        import codegen.fixed_c as fc
    except ImportError:
        raise InputError("--target", "fixed-point targets are not available yet "
                         "(codegen.fixed_c missing)") from None
    return fc


def _settings(Ny: int, Nu: int, lam: float) -> MPCSettings:
    return MPCSettings(Ny=Ny, Nu=Nu, lam=lam)


def codegen(
    gains: Annotated[Path, typer.Option("--gains", help="Gain file (must verify).")],
    target: Annotated[str, typer.Option("--target", help=", ".join(C_TARGETS))],
    output: Annotated[Path, typer.Option("-o", "--output", help="Output directory.")],
    controller: Annotated[str, typer.Option(
        "--controller", help=f"One of: {', '.join(CONTROLLERS)}.")] = "delta-mpc",
    scheme: Annotated[str, typer.Option("--scheme", help="5.3 or 5.4.")] = "5.4",
    plant: Annotated[str | None, typer.Option(
        "--plant", help="Plant (default: the gain file's built-in plant).")] = None,
    Ny: Annotated[int, typer.Option("--Ny")] = 20,
    Nu: Annotated[int, typer.Option("--Nu")] = 4,
    lam: Annotated[float, typer.Option("--lambda")] = 1.0,
    qp_iters: Annotated[int, typer.Option(
        "--qp-iters", help="Dual fast-gradient iterations.")] = DEFAULT_QP_ITERS,
    qp_restart: Annotated[int, typer.Option(
        "--qp-restart", help="Momentum restart period (0: plain FISTA).")] = DEFAULT_QP_RESTART,
    vectors: Annotated[int, typer.Option("--vectors", help="Golden vectors (steps).")] = 200,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the golden inputs.")] = 0,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing DIR.")] = False,
) -> None:
    """Emit C for a verified gain file: sbw_ctrl.c/.h, golden vectors, harness, Makefile."""
    if target not in C_TARGETS:
        raise InputError("--target", f"must be one of {', '.join(C_TARGETS)}, got {target!r}")
    if vectors < 1:
        raise InputError("--vectors", f"must be ≥ 1, got {vectors}")
    out = Path(output)
    if out.exists() and not force:
        raise InputError("--output", f"{out} exists (use --force to replace it)")
    if out.exists() and not out.is_dir():
        raise InputError("--output", f"{out} exists and is not a directory")
    fc = _fixed_c() if target.startswith("c-fixed") else None
    prog = expanded_program(gains, controller, scheme, plant, _settings(Ny, Nu, lam),
                            qp_iters, qp_restart)
    if fc is None:
        from codegen.build import emit_float_c

        d = emit_float_c(prog, out, target, n_vectors=vectors, seed=seed)
    else:
        d = fc.emit_fixed_c(prog, None, None, out, target=target, n_vectors=vectors, seed=seed,
                            qp_iters=qp_iters)
    qp = (f", QP {qp_iters} iterations{f', restart {qp_restart}' if qp_restart else ''}"
          if prog.meta.get("qp_expanded") else "")
    typer.echo(f"wrote {d} ({target}, {prog.name}, T = {prog.T:g} s{qp}); "
               f"run `make -C {d} test`")


def _read_rows(path: Path) -> np.ndarray:
    """Rows "y r [tau]" → (N, 3) array (tau = 0 when absent); InputError names the line."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("--inputs", f"file {str(path)!r} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("--inputs", f"cannot read {str(path)!r} ({exc})") from None
    rows = []
    for i, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [t for t in re.split(r"[\s,]+", s) if t]
        try:
            vals = [float(t) for t in parts]
        except ValueError:
            raise InputError("--inputs", f"line {i}: numbers expected, got {s!r}") from None
        if len(vals) not in (2, 3):
            raise InputError("--inputs", f"line {i}: expected 'y r' or 'y r tau', "
                             f"got {len(vals)} numbers")
        if not all(math.isfinite(v) for v in vals):
            raise InputError("--inputs", f"line {i}: non-finite number")
        rows.append(vals + [0.0] * (3 - len(vals)))
    if not rows:
        raise InputError("--inputs", "no rows")
    return np.array(rows)


def step(
    gains: Annotated[Path, typer.Option("--gains", help="Gain file (must verify).")],
    target: Annotated[str, typer.Option("--target", help=", ".join(STEP_TARGETS))],
    inputs: Annotated[Path, typer.Option("--inputs", help="Rows 'y r [tau]'.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="One u [V] per line.")],
    controller: Annotated[str, typer.Option(
        "--controller", help=f"One of: {', '.join(CONTROLLERS)}.")] = "delta-mpc",
    scheme: Annotated[str, typer.Option("--scheme", help="5.3 or 5.4.")] = "5.4",
    plant: Annotated[str | None, typer.Option(
        "--plant", help="Plant (default: the gain file's built-in plant).")] = None,
    Ny: Annotated[int, typer.Option("--Ny")] = 20,
    Nu: Annotated[int, typer.Option("--Nu")] = 4,
    lam: Annotated[float, typer.Option("--lambda")] = 1.0,
    qp_iters: Annotated[int, typer.Option("--qp-iters")] = DEFAULT_QP_ITERS,
    qp_restart: Annotated[int, typer.Option("--qp-restart")] = DEFAULT_QP_RESTART,
) -> None:
    """Run the Python reference of the controller ``codegen`` emits over rows of IN."""
    if target not in STEP_TARGETS:
        raise InputError("--target", f"must be one of {', '.join(STEP_TARGETS)}, "
                         f"got {target!r}")
    check_output_file(output, "--output")
    rows = _read_rows(inputs)
    fc = _fixed_c() if target.startswith("fixed") else None
    prog = expanded_program(gains, controller, scheme, plant, _settings(Ny, Nu, lam),
                            qp_iters, qp_restart, nothing="no output written")
    names = prog.input_names
    if fc is None:
        from codegen.floateval import FloatController

        ctl: Any = FloatController(prog)
    else:
        from codegen.fixed import FixedController

        ctl = FixedController(fc.fixed_c_plan(prog, None, None, f"c-{target}", qp_iters))
    lines = []
    for row in rows:
        vals = dict(zip(("y", "r", "tau"), row, strict=True))
        u = ctl.step(**{n: vals.get(n, 0.0) for n in names})
        u = u if isinstance(u, tuple) else (u,)
        lines.append(" ".join(f"{float(v):.17g}" for o in u for v in np.ravel(o)))
    atomic_write_text(output, "\n".join(lines) + "\n")
    typer.echo(f"wrote {output} ({len(lines)} steps, {target} reference of {prog.name})")


def register(app: typer.Typer) -> None:
    """Add ``codegen`` and ``step``."""
    app.command("codegen")(codegen)
    app.command("step")(step)
