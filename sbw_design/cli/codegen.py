"""``sbw-design codegen``: C for a microcontroller from a verified gain file.

The gain file is verified first (exit 4 and nothing written when its certificate fails); the
controller program is built on the file's plant at the file's T, its QP realised as
``--qp``: ``active-set`` (the exact dual active-set solver generated for this QP, called from
the step with a warm start, for any number of inputs; the default of the float targets),
``explicit`` (the explicit law over ``--qp-box``, falling back to the online solver outside
it; one input only) or ``fgm`` (the
fixed-iteration dual fast gradient, ``--qp-iters``, ``--qp-restart``; defaults in
``mpc_qp.solvers``).  The fixed-point targets run ``explicit`` in integers (outside the box
the parameter is clipped onto it and ``qp_status`` = 1; their default where the law has at
most ``codegen.fixed_qp.MAX_REGIONS`` regions and ``MAX_TABLE_BYTES`` of tables, the box from
the declared ranges and a float run unless ``--qp-box`` is given) or ``fgm``, and the C
directory written atomically: ``sbw_ctrl.c/.h``, golden vectors,
harness and Makefile (``make test`` host + sanitizers, ``make mcu-test`` Cortex-M4 under qemu,
``make size``). An existing DIR is replaced only with ``--force`` and untouched on failure.
``--component atskf --plant P --T T`` (no gain file) writes the Chapter 4 ATSKF fault detector
instead (:mod:`sbw_design.control.ch4.atskf_codegen`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import typer

from codegen.program import Program, QPSolve, expand_qp
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import DEFAULT_ITERS, DEFAULT_RESTART
from sbw_design.cli import options as opt
from sbw_design.control.assemble import Trusted, controller_program
from sbw_design.errors import InputError

C_TARGETS = ("c-double", "c-float", "c-fixed16", "c-fixed32")
#: golden vectors at most (each is one controller step in the harness)
MAX_VECTORS = 100_000
#: names of the generated C: symbol/file prefix (sbw_ctrl.c, sbw_ctrl_step) and the program
#: input passed as the step's measured argument (the controllers' measured output "y")
C_NAMES = {"prefix": "sbw", "measured": "y"}



@dataclass(frozen=True)
class ControllerArgs:
    """The options ``codegen`` and ``step`` share: the controller the gain file builds (with
    its MPC horizons) and how its QP is realised.  Each field is the option of the same name."""

    controller: Annotated[str | None, typer.Option(
        "--controller", help="Controller (default: the first one using the file's theorem).")
    ] = None
    scheme: Annotated[str | None, typer.Option(
        "--scheme", help="5.3 or 5.4 (default: the controller's scheme for the file's theorem).")
    ] = None
    plant: Annotated[str | None, typer.Option(
        "--plant", help="Optional: refuse unless this plant is the gain file's plant (the file "
                        "carries its whole plant).")] = None
    Ny: opt.Ny = 20
    Nu: opt.Nu = 4
    lam: opt.Lam = 1.0
    qp_iters: Annotated[int, typer.Option(
        "--qp-iters", help="Dual fast-gradient iterations.")] = DEFAULT_ITERS
    qp_restart: Annotated[int, typer.Option(
        "--qp-restart", help="Momentum restart period (0: plain FISTA).")] = DEFAULT_RESTART
    qp: Annotated[str | None, typer.Option(
        "--qp", help="QP realisation: active-set | explicit | fgm (default: active-set for "
                     "c-double/c-float; for the fixed-point targets the explicit law where it "
                     "is small enough, else fgm).")] = None
    qp_box: Annotated[str | None, typer.Option(
        "--qp-box", help="Explicit law: parameter box lo:hi,lo:hi,... in p order "
                         "[x; u_prev; r; f_hat; tau_a] (default: declared ranges, where "
                         "known).")] = None
    qp_cap: Annotated[int | None, typer.Option(
        "--qp-cap", help="Active-set iteration cap (default 2 x the constraint rows).")] = None

    def program(self, gains: Path, target: str,
                nothing: str = "no C written") -> tuple[Program, Trusted, str]:
        """:func:`realised_program` with these options."""
        return realised_program(gains, self.controller, self.scheme, self.plant,
                                opt.mpc_settings(self.Ny, self.Nu, self.lam), target,
                                (self.qp_iters, self.qp_restart, self.qp, self.qp_box,
                                 self.qp_cap), nothing)


#: the decorator giving a command the options of :class:`ControllerArgs` as one ``ctl``
controller_options = opt.option_group(ControllerArgs, "ctl")


@controller_options
def codegen(
    target: Annotated[str, typer.Option("--target", help=", ".join(C_TARGETS))],
    output: Annotated[Path, typer.Option("-o", "--output", help="Output directory.")],
    ctl: ControllerArgs,
    gains: Annotated[Path | None, typer.Option(
        "--gains", help="Gain file (must verify); required unless --component.")] = None,
    component: Annotated[str | None, typer.Option(
        "--component", help="atskf: the Chapter 4 ATSKF fault detector (filter, statistic "
                            "(4-43), latched alarm (4-45)) for --plant at --T, no gain file; "
                            "golden vectors on a §4.3 f1 run of atskf.py.")] = None,
    T: Annotated[float | None, typer.Option(
        "--T", help="Sampling period [s] of --component (default 0.01).")] = None,
    vectors: Annotated[int, typer.Option("--vectors", help="Golden vectors (steps).")] = 200,
    seed: opt.Seed = 0,
    force: opt.Force = False,
) -> None:
    """Emit C for a verified gain file (or a --component): sbw_ctrl.c/.h, golden vectors,
    harness, Makefile."""
    if target not in C_TARGETS:
        raise InputError("--target", f"must be one of {', '.join(C_TARGETS)}, got {target!r}")
    if not 1 <= vectors <= MAX_VECTORS:
        raise InputError("--vectors", f"must lie in 1…{MAX_VECTORS}, got {vectors}")
    if component is not None or T is not None:
        return _component(component, gains, ctl, T, target, output, vectors, force)
    if gains is None:
        raise InputError("--gains", "a gain file is required (or --component atskf)")
    out = opt.output_dir(output, "--output", force)
    prog, tr, method = ctl.program(gains, target)
    qp_iters, qp_restart = ctl.qp_iters, ctl.qp_restart
    if target.startswith("c-fixed"):
        from codegen.fixed_c import emit_fixed_c

        d = emit_fixed_c(prog, None, None, out, target=target, n_vectors=vectors,
                         seed=opt.seed(seed), qp_iters=qp_iters, **C_NAMES)
    else:
        from codegen.build import emit_float_c

        d = emit_float_c(prog, out, target, n_vectors=vectors, seed=opt.seed(seed), **C_NAMES)
    qpd = (f", QP {qp_iters} iterations{f', restart {qp_restart}' if qp_restart else ''}"
           if prog.meta.get("qp_expanded") else "")
    if method != "fgm" and prog.meta.get("qp_method") and any(
            isinstance(op, QPSolve) for op in prog.ops):
        qpd = (", QP as the fixed-point explicit law" if target.startswith("c-fixed")
               else f", exact QP ({method})")
        for info in prog.meta.get("qp_explicit", []):
            typer.echo(f"explicit law: {info['regions']} regions, {info['laws']} laws, "
                       f"{info['nodes']} tree nodes, depth {info['depth']}, "
                       f"{info['offline_s']:.1f} s offline")
    if target.startswith("c-fixed") and ctl.qp is None and method == "fgm":
        from codegen.fixed_qp import MAX_REGIONS, MAX_TABLE_BYTES

        typer.echo(f"note: {target}: the explicit law exceeds {MAX_REGIONS} regions or "
                   f"{MAX_TABLE_BYTES} table bytes: QP realised as the fixed-iteration dual "
                   "fast gradient (fgm)")
    for note in tr.verification.notes:
        typer.echo(f"note: {note}")
    typer.echo(f"wrote {d} ({target}, {prog.name}, T = {prog.T:g} s{qpd}); "
               f"run `make -C {d} test`")


def _component(component: str | None, gains: Path | None, ctl: ControllerArgs,
               T: float | None, target: str, output: Path, vectors: int, force: bool) -> None:
    """``--component atskf``: :mod:`sbw_design.control.ch4.atskf_codegen` for --plant at --T
    (gain-file and controller options refused)."""
    from sbw_design.control.ch4.atskf_codegen import atskf_component, emit_atskf_c
    from sbw_design.model.delta import check_T
    from sbw_design.model.plant import load_plant

    if component != "atskf":
        raise InputError("--component" if component is not None else "--T",
                         f"the only component is atskf, got {component!r}"
                         if component is not None else "--T is for --component atskf")
    if gains is not None or ctl.controller is not None or ctl.qp is not None:
        raise InputError("--component", "atskf is built from --plant and --T, without "
                                        "--gains, --controller or --qp")
    Tv = check_T(T, "--T") if T is not None else 0.01
    out = opt.output_dir(output, "--output", force)
    c = atskf_component(load_plant(ctl.plant or "sbw2"), Tv)
    d = emit_atskf_c(c, out, target, vectors, **C_NAMES)
    typer.echo(f"atskf on the recorded run: max |γ̂ − γ̂_atskf.py| = {c.gaps['gamma']:.1e}, "
               f"{int(c.gaps['alarm_mismatches'])} alarm mismatches in {len(c.inputs['y'])} "
               "samples (float64 program)")
    typer.echo(f"wrote {d} ({target}, {c.program.name}, T = {c.program.T:g} s, "
               f"{min(vectors, len(c.inputs['y']))} golden vectors from the run); "
               f"run `make -C {d} test`")


def _qp_method(target: str, qp: str | None, cap: int | None) -> str | None:
    """The QP realisation asked for ``target`` (see the module docstring; None: the fixed
    targets' choice, :func:`codegen.fixed_qp.fixed_qp_program`); refuses what a target cannot
    run."""
    from codegen.qp_embed import QP_METHODS

    if qp is not None and qp not in QP_METHODS:
        raise InputError("--qp", f"must be one of {', '.join(QP_METHODS)}, got {qp!r}")
    if cap is not None and not 1 <= cap <= 10_000:
        raise InputError("--qp-cap", f"must lie in 1…10000, got {cap}")
    if target.startswith("c-fixed"):
        if qp == "active-set":
            raise InputError("--qp", f"{target} runs the explicit law or the fixed-iteration "
                                     "QP (fgm): there is no fixed-point active-set solver")
        return qp
    return qp or "active-set"


def realised_program(gains: Path, controller: str | None, scheme: str | None,
                     plant: str | None, settings: MPCSettings, target: str,
                     qp_opts: tuple[int, int, str | None, str | None, int | None],
                     nothing: str = "no C written") -> tuple[Program, Trusted, str]:
    """The verified gain file's controller program with its QP realised as ``target`` runs it
    (``qp_opts`` = --qp-iters, --qp-restart, --qp, --qp-box, --qp-cap), and the method used.

    The exact active-set solver is generated for any number of inputs (the default of the
    float targets); the explicit law for one input only (``--qp explicit`` is refused for a
    plant with several inputs); the fixed-point targets take the explicit law where it is
    small enough (:mod:`codegen.fixed_qp`), else fgm."""
    iters, restart, qp, qp_box, qp_cap = qp_opts
    method = _qp_method(target, qp, qp_cap)
    prog, tr = controller_program(gains, controller, scheme, plant, settings, iters, restart,
                                  nothing=nothing, expand=False)
    m = max((op.qp.m for op in prog.ops if isinstance(op, QPSolve)), default=1)
    if method is not None:
        check_method_fits(method, m)
    if target.startswith("c-fixed"):
        fixed, used = _fixed(prog, method, qp_box, iters, restart)
        return fixed, tr, used
    if method == "fgm":
        return expand_qp(prog, iters=iters, restart=restart), tr, method
    return _embed(prog, method, target, qp_box, qp_cap), tr, method


def check_method_fits(method: str, m: int) -> None:
    """Refuse (naming --qp) a QP realisation that is not generated for ``m`` inputs: the
    explicit law is built for one input."""
    if m > 1 and method == "explicit":
        raise InputError("--qp", f"the explicit law is built for one input; this plant has "
                                 f"{m}: use --qp active-set (exact) or --qp fgm")


def _fixed(prog: Program, method: str | None, box: str | None, iters: int,
           restart: int) -> tuple[Program, str]:
    """``prog`` with its QP realised for a fixed-point target (InputError on a bad box)."""
    from codegen.exceptions import ProgramError
    from codegen.fixed_qp import fixed_qp_program
    from codegen.qp_embed import parse_box

    qps = [op.qp for op in prog.ops if isinstance(op, QPSolve)]
    try:
        b = parse_box(box, qps[0].np_) if (box is not None and qps) else None
        return fixed_qp_program(prog, method, box=b, iters=iters, restart=restart)
    except ProgramError as exc:
        raise InputError("--qp-box" if method == "explicit" else "--qp", str(exc)) from None


def _embed(prog, method: str, target: str, box: str | None, cap: int | None):  # noqa: ANN001, ANN202
    """``prog`` with its QP realised by the generated exact solver (InputError on a bad box)."""
    from codegen.exceptions import ProgramError
    from codegen.qp_embed import embed_qp, parse_box

    real = "float" if target == "c-float" else "double"
    qps = [op.qp for op in prog.ops if isinstance(op, QPSolve)]
    try:
        b = parse_box(box, qps[0].np_) if (box is not None and qps) else None
        return embed_qp(prog, method, real, box=b, cap=cap)
    except ProgramError as exc:
        raise InputError("--qp-box" if method == "explicit" else "--qp", str(exc)) from None


def register(app: typer.Typer) -> None:
    """Add ``codegen``."""
    app.command("codegen")(codegen)
