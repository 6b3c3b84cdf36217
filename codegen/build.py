"""Write a self-checking C output directory for a float target (CasADi C), atomically.

:func:`emit_float_c` writes ``sbw_ctrl.c/.h`` (stable API), ``sbw_casadi.c/.h`` (CasADi
generated), ``sbw_golden.c/.h`` (golden vectors from the Python float64 reference
:class:`codegen.floateval.FloatController` run on the *same* expanded program, over seeded random
input sequences), ``test_main.c`` (harness), ``startup_m4.c`` + ``mps2_an386.ld`` (Cortex-M4F
on qemu ``-M mps2-an386``), ``sbw_meta.json`` (input ranges, state layout and state box,
:mod:`codegen.meta`) and a ``Makefile`` (``make test``, ``make mcu-test``, ``make size``).
Everything is built in a temporary sibling directory and renamed into place, so ``out_dir``
is never left half-written (an existing ``out_dir`` is replaced only once the new one is
complete).

Tolerances of the golden comparison (|u_C − u_ref| ≤ atol + rtol·|u_ref|, u in V):

* ``c-double``: atol = rtol = 1e-9.  Same operations as the reference in IEEE double; only the
  summation order inside a matrix product (and FMA contraction) differs, ~1e-15 relative per op.
* ``c-float``: atol = 2e-3 V, rtol = 1e-3.  float32 has ε = 1.2e-7; the observer/nominal-model
  states are recursions x ← x + T·δx that integrate the rounding error over the run, and the
  dual fast-gradient iterations amplify the perturbation of the QP data.  Measured max error
  over 200 golden steps (δ-MPC FTC, sbw2, repaired Theorem 5.2 gains, ``sbw-design codegen``):
  with the CLI default QP (40 iterations, momentum restart 10) 1.5e-5 V at T = 0.1, 1.6e-6 V at
  T = 0.01, 2.7e-7 V at T = 0.001; with 300 *plain* FISTA iterations 6e-6 V at T = 0.01 but
  4e-3 V at T = 0.1 (FISTA far from converged there, its non-monotone iterates amplify the
  rounding): that combination fails ``make test`` in float; use the restarted schedule.
  2 mV is 0.08 % of the 2.5 V input range, below the actuator's resolution.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import write_directory
from .casadi_c import TARGETS, emit_c
from .exceptions import ProgramError
from .floateval import FloatController
from .harness import DEFAULT_PREFIX, MEASURED, harness_files, io_split, template, with_prefix
from .meta import META_FILE, dump, float_meta
from .program import Program, QPSolve, expand_qp

__all__ = ["TOLERANCES", "emit_float_c", "given_inputs", "golden_inputs", "template"]

#: target -> (atol, rtol) of the golden comparison (see the module docstring)
TOLERANCES = {"c-double": (1e-9, 1e-9), "c-float": (2e-3, 1e-3)}


def golden_inputs(program: Program, n: int, seed: int) -> dict[str, np.ndarray]:
    """Seeded random input sequences (name -> (n, size)).

    Each input is a random staircase (held for 1…20 steps) plus uniform noise, inside half its
    declared ``max_abs`` (1.0 when undeclared), so the QP constraints are active at times.
    """
    rng = np.random.default_rng(seed)
    out = {}
    for x in program.inputs:
        amp = 0.5 * (x.max_abs if x.max_abs is not None else 1.0)
        v = np.empty((n, int(x.size)))
        k = 0
        while k < n:
            hold = int(rng.integers(1, 21))
            v[k:k + hold] = rng.uniform(-amp, amp, size=int(x.size))
            k += hold
        v += rng.uniform(-0.02 * amp, 0.02 * amp, size=v.shape)
        out[x.name] = v
    return out






def given_inputs(program: Program, inputs: Mapping[str, Any], n: int) -> dict[str, np.ndarray]:
    """The first ``n`` samples of every program input from ``inputs`` as (n, size) arrays."""
    out = {}
    for x in program.inputs:
        if x.name not in inputs:
            raise ProgramError(f"golden inputs: no samples of input {x.name!r}")
        v = np.asarray(inputs[x.name], dtype=float).reshape(-1, int(x.size))
        if v.shape[0] < n:
            raise ProgramError(f"golden inputs: {x.name!r} has {v.shape[0]} samples, "
                               f"{n} are needed")
        out[x.name] = v[:n]
    return out


def _golden(program: Program, seq: dict[str, np.ndarray], n: int, target: str,
            measured: str = MEASURED) -> tuple[str, str]:
    fc = FloatController(program)
    outs = []
    for k in range(n):
        res = fc.step(**{name: seq[name][k] for name in program.input_names})
        res = res if isinstance(res, tuple) else (res,)
        outs.append(np.concatenate([np.asarray(o).reshape(-1) for o in res]))
    u = np.array(outs)
    if not np.all(np.isfinite(u)):
        raise ProgramError("emit_float_c: the float reference produced non-finite outputs")
    yn, rn = io_split(program.input_names, measured)
    ys, rs = [seq[nm] for nm in yn], [seq[nm] for nm in rn]
    y = np.hstack(ys)
    r = np.hstack(rs) if rs else np.zeros((n, 1))

    def arr(name: str, a: np.ndarray) -> str:
        flat = a.reshape(-1)
        body = ",\n".join("    " + ", ".join(f"{v:.17g}" for v in flat[i:i + 4])
                          for i in range(0, flat.size, 4))
        return f"const double {name}[{flat.size}] = {{\n{body}\n}};\n"

    atol, rtol = TOLERANCES[target]
    h = (f"/* sbw_golden.h -- golden vectors from the Python float64 reference "
         f"(codegen.floateval), target {target}. */\n"
         "#ifndef SBW_GOLDEN_H\n#define SBW_GOLDEN_H\n"
         f"#define SBW_GOLDEN_N {n}\n#define SBW_ATOL {atol!r}\n#define SBW_RTOL {rtol!r}\n"
         f'#define SBW_TARGET "{target}"\n'
         "extern const double sbw_golden_y[];\nextern const double sbw_golden_r[];\n"
         "extern const double sbw_golden_u[];\n#endif\n")
    c = ("/* sbw_golden.c -- inputs (y; r = the other inputs in program order) and reference "
         "outputs u per step. */\n#include \"sbw_golden.h\"\n"
         + arr("sbw_golden_y", y) + arr("sbw_golden_r", r) + arr("sbw_golden_u", u))
    return h, c


def emit_float_c(program: Program, out_dir: str | os.PathLike[str], target: str = "c-double",
                 n_vectors: int = 200, seed: int = 0, qp_iters: int | None = None, *,
                 prefix: str = DEFAULT_PREFIX, measured: str = MEASURED,
                 inputs: Mapping[str, Any] | None = None) -> Path:
    """Write the C output directory for ``target`` ("c-double" | "c-float"); returns its path.

    ``prefix``: C symbol and file prefix (:func:`codegen.harness.with_prefix`); ``measured``:
    the program input that is the step's ``y`` argument (the others are ``r``).

    A program that still holds a :class:`~codegen.program.QPSolve` is expanded first
    (``expand_qp(program, iters=qp_iters)``); the golden vectors come from that same expanded
    program.  ``n_vectors`` steps of seeded (``seed``) random inputs, see :func:`golden_inputs`,
    or of the given ``inputs`` (name → (≥ n_vectors, size), e.g. a recorded run).
    """
    if target not in TARGETS:
        raise ProgramError(f"emit_float_c: target must be one of {', '.join(TARGETS)}, "
                           f"got {target!r}")
    if int(n_vectors) != n_vectors or n_vectors < 1:
        raise ProgramError(f"emit_float_c: n_vectors must be an integer ≥ 1, got {n_vectors!r}")
    if any(isinstance(op, QPSolve) and op.solver is None for op in program.ops):
        program = expand_qp(program, iters=qp_iters)
    em = emit_c(program, target, measured)
    seq = golden_inputs(program, int(n_vectors), seed) if inputs is None else given_inputs(
        program, inputs, int(n_vectors))
    gh, gc = _golden(program, seq, int(n_vectors), target, measured)
    files = dict(em.files)
    files[META_FILE] = dump(float_meta(program, target, em.real, em.layout.offsets, em.n_env,
                                       measured))
    files["sbw_golden.h"] = gh
    files["sbw_golden.c"] = gc
    files.update(harness_files("float"))
    tflags = "-fsingle-precision-constant" if target == "c-float" else ""
    qpsrc = " ".join(sorted(n for n in em.files if n.startswith("sbw_qp") and n.endswith(".c")))
    files["Makefile"] = template("Makefile.in").replace("@TARGET@", target).replace(
        "@TFLAGS@", tflags).replace("@QPSRC@", qpsrc)
    return write_directory(with_prefix(files, prefix, keep=(META_FILE,)), out_dir, replace=True)
