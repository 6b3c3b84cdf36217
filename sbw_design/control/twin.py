"""The Python twin of generated C: the same program run by the float or fixed evaluator over
rows of inputs (what ``sbw-design step`` does, and what the C harness prints)."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from codegen.program import Program
from sbw_design.errors import InputError
from sbw_design.io import read_input_bytes

__all__ = ["STEP_TARGETS", "input_sizes", "read_rows", "reference", "run_rows"]

STEP_TARGETS = ("double", "float", "fixed16", "fixed32")
#: input rows at most (one controller step each)
MAX_ROWS = 1_000_000


def input_sizes(program: Program) -> tuple[int, int, int]:
    """(p, p, n_t): entries of y, r and τ a row of ``program`` carries (τ: 0 if no input)."""
    sz = program.sizes
    return sz["y"], sz["r"], sz.get("tau", 0) if "tau" in program.input_names else 0


def read_rows(path: Path, flag: str = "--inputs",
              sizes: tuple[int, int, int] = (1, 1, 1)) -> np.ndarray:
    """Rows "y r [tau]" (rad, rad, N·m; whitespace or comma separated, ``#`` comments) → (N,
    p + p + n_t) array with τ = 0 where absent; InputError names the line.  ``sizes`` = (p, p,
    n_t): for a plant with p outputs a row is y_1 … y_p r_1 … r_p [τ …]."""
    py, pr, pt = sizes
    full = py + pr + max(pt, 1)
    text = read_input_bytes(path, flag, "input file").decode("utf-8", errors="replace")
    rows = []
    for i, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [t for t in re.split(r"[\s,]+", s) if t]
        try:
            vals = [float(t) for t in parts]
        except ValueError:
            raise InputError(flag, f"line {i}: numbers expected, got {s!r}") from None
        if len(vals) not in (py + pr, full):
            what = ("'y r' or 'y r tau'" if (py, pr) == (1, 1) else
                    f"{py} outputs y, {pr} references r and optionally {max(pt, 1)} τ "
                    f"({py + pr} or {full} numbers)")
            raise InputError(flag, f"line {i}: expected {what}, got {len(vals)} numbers")
        if not all(math.isfinite(v) for v in vals):
            raise InputError(flag, f"line {i}: non-finite number")
        if len(rows) >= MAX_ROWS:
            raise InputError(flag, f"more than {MAX_ROWS} rows")
        rows.append(vals + [0.0] * (full - len(vals)))
    if not rows:
        raise InputError(flag, "no rows")
    return np.array(rows)


def reference(program: Program, target: str, qp_iters: int) -> Any:
    """The evaluator ``codegen`` targets are checked against: float64 for double/float, the
    bit-true integer evaluator on the C back end's plan for fixed16/fixed32."""
    if target not in STEP_TARGETS:
        raise InputError("--target", f"must be one of {', '.join(STEP_TARGETS)}, "
                         f"got {target!r}")
    if target.startswith("fixed"):
        from codegen.fixed import FixedController
        from codegen.fixed_c import fixed_c_plan

        return FixedController(fixed_c_plan(program, None, None, f"c-{target}", qp_iters))
    from codegen.floateval import FloatController

    return FloatController(program)


def run_rows(controller: Any, program: Program, rows: np.ndarray) -> list[str]:
    """One output line (every output entry, ``%.17g``) per input row, from the initial state."""
    names = program.input_names
    py, pr, _ = input_sizes(program)
    lines = []
    for i, row in enumerate(rows, 1):
        vals = {"y": row[:py], "r": row[py:py + pr], "tau": row[py + pr:]}
        with np.errstate(all="ignore"):
            u = controller.step(**{n: vals[n] for n in names})
        u = u if isinstance(u, tuple) else (u,)
        flat = [float(v) for o in u for v in np.ravel(o)]
        if getattr(controller, "qp_status", 0) == 3:  # the exact QP's "bad input"
            raise InputError("--inputs", f"row {i} ({' '.join(f'{x:g}' for x in row)}): the "
                                         "QP parameter is not finite or exceeds 1e15 (input "
                                         "far outside the controller's range); nothing "
                                         "written")
        if not all(math.isfinite(v) for v in flat):
            raise InputError("--inputs", f"row {i} ({' '.join(f'{x:g}' for x in row)}): the "
                                         "controller output is not finite (input far outside "
                                         "the controller's range); nothing written")
        lines.append(" ".join(f"{v:.17g}" for v in flat))
    return lines
