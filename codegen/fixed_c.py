"""Integer-only C99 for a controller program, bit-exact with :class:`codegen.fixed.FixedController`.

:func:`emit_fixed_c` writes a self-checking output directory (like
:func:`codegen.build.emit_float_c`, atomically): ``sbw_ctrl.h`` (the stable API),
``sbw_ctrl.c`` (init + step: integers only), ``sbw_io.c`` (``sbw_from_double`` /
``sbw_to_double``, the only floating point, kept out of the step's translation unit),
``sbw_golden.c/.h`` (integer inputs and the integer outputs of the Python evaluator on the
*same* :class:`~codegen.fixed.FixedPlan`), ``test_main.c`` (golden harness, exact comparison;
on the host it also replays "y r …" rows from a file or stdin), ``startup_m4.c`` +
``mps2_an386.ld``, ``sbw_meta.json`` (channels and their Q formats, :mod:`codegen.meta`) and a
``Makefile`` (``make test`` = host + address/undefined sanitizer build,
``make mcu-test`` = Cortex-M4 (no FPU, ``-mfloat-abi=soft``) under qemu ``-M mps2-an386``,
``make size``).

The QP (:mod:`codegen.fixed_qp`): a QPSolve op carrying the explicit law
(``codegen.qp_embed.embed_qp(..., "explicit")``) is emitted as integer box test, tree walk and
affine law (:mod:`codegen.fixed_explicit`, :mod:`codegen.fixed_c_explicit`; status in
``sbw_ctrl_state.qp_status``); any other QPSolve is expanded into the fast-gradient ops
(``qp_iters``), to which the instruction figures below refer.

Targets and their configurations (:func:`target_config`)
--------------------------------------------------------
``c-fixed16``: ``FixedConfig(16, signal_word=32, state_word=32, acc_word=62, io_word=16,
coef_scaling="element")`` -- what one would put on a Cortex-M4 (a 32-bit core with a
32×32→64 MAC, SMLAL): 16-bit coefficients in flash (``int16_t`` tables, each coefficient with
its own normalised block exponent outside the QP loop, :mod:`codegen.fixed`), 16-bit I/O words
(``sbw_real`` = ``int16_t``), 32-bit internal signals and states, 62-bit accumulators (held in
``int64_t``).  The earlier all-16-bit datapath (``FixedConfig(16, signal_word=16)``, one I/O
format) was bit-exact but useless: max |u − u_float| = 1.45 V on a 300-step golden-input
sequence of the δ-MPC FTC (sbw2, T = 0.01, 40 QP iterations, restart 10; |u| ≤ 2.5 V), of
which ~0.35 V came from per-matrix 16-bit coefficients (the τ_a column of the QP's Gp, ~1e-3
next to entries ~1, kept 7 significant bits) and the rest from 16-bit internal signals (the
QP parameter vector p mixes angles with τ_a's 400 N·m) and the shared I/O format.  This
configuration: 6.9e-3 V on the same sequence, 5.7e-3 … 2.2e-2 V over five golden-input seeds
(floor rounding: its bias accumulates in the states and the dual iteration);
``target_config("c-fixed16", rounding="around")`` gives 2.3e-3 … 3.6e-3 V for ~33 % more
Cortex-M4 instructions (61.7 k vs 46.5 k per step; coefficient rounding alone is not it).
``c-fixed32``: ``FixedConfig(32, signal_word=32)`` -- 32-bit coefficients and signals
(``sbw_real`` = ``int32_t``), states and accumulators at 62 bits (held in ``int64_t``);
3.2e-5 V on that sequence, ≤ 6.8e-5 V over the five seeds (per-element scaling measured no
better there).
Any other :class:`~codegen.fixed.FixedConfig` is accepted (rounding, overflow, margin, …) as long
as every input/output format fits ``sbw_real`` and every op runs in integers
(``quantize_groups`` covers the whole program: no floating point in the step).

I/O Q formats (one per channel)
-------------------------------
Every input and output has its own Q format (from its own range: y, r 0.8 rad → s16.14, τ_a
400 N·m → s16.5, u → s16.12 at c-fixed16), and the C step takes and returns raw integers of
those formats, exactly as the evaluator holds them.  ``sbw_ctrl.h`` lists the channels
(input channels: the y entries, then the r entries = the other inputs in program order, r and
τ_a for the δ-MPC; output channels: the entries of u) with ``SBW_IN_WORD_k``/``SBW_IN_FRAC_k``,
``SBW_OUT_WORD_k``/``SBW_OUT_FRAC_k``, and ``sbw_io.c`` converts per channel:
``sbw_in_from_double(ch, v)`` quantises like :func:`codegen.fixed.quantize_int` (config
rounding and overflow; NaN → 0, ±inf saturate), ``sbw_out_to_double(ch, v)`` is exact; the
issue's one-argument ``sbw_from_double(v)`` / ``sbw_to_double(v)`` remain, as input channel 0
(y) and output channel 0 (u).  So ``sbw_out_to_double(0, step(sbw_in_from_double(k, ·)…))``
equals ``FixedController.step`` on the same doubles (what ``sbw-design step`` runs).  The
harness replays rows "y r [tau]" (a row of two numbers has tau = 0).  (Before: all channels
shared one format set by τ_a's range: angle LSB 2^-5 rad at 16 bits.)

Arithmetic (the contract of :mod:`codegen.fixed`, written without undefined behaviour)
--------------------------------------------------------------------------------------
Every intermediate is an ``int64_t`` whose bound the plan has verified (products and row sums
< 2^62, other values < 2^63), so no signed overflow.  ``floor_shift(v, k)`` is
``v >= 0 ? v >> k : ~(~v >> k)`` (never a right shift of a negative value); exact left shifts
(negative shift counts of the contract) are multiplications by the constant 2^k; two's
complement wrap goes through ``uint64_t`` (defined modulo 2^64); ``around`` takes the remainder
from the ``uint64_t`` bits.  Signals are stored in the narrowest of int16/int32/int64 holding
their word.  An Affine computes all rows into a local int64 accumulator before storing (it may
write one of its own inputs); a Mul is one loop over the entries: the int64 product of the
pre-shifted operands, stored like an accumulator (:mod:`codegen.fixed_mul`).  Products: term
matrices with at most ``UNROLL_NNZ`` non-zeros are unrolled over their non-zeros (the δ-MPC's
10×10 dual Hessian included: measured 34 k → 22 k host instructions per step at 20 QP
iterations, +1.3 KiB flash), denser ones are row loops over a ``static const`` table;
a pre-shifted operand (``pre_shift`` > 0) is shifted once into a local buffer of the narrowest
type that holds it (int32 when it fits, so the Cortex-M4 multiplies with SMLAL).

Cheap wins (same integers; δ-MPC FTC, 40 QP iterations, restart 10, per step, host callgrind
-O2 / Cortex-M4 qemu -icount -Os / M4 flash of sbw_ctrl.o + sbw_io.o): unrolled coefficients are
C literals (``LITERAL_COEFS``: no table load per product; the QP's ±identity terms fold into
shifts); an Affine whose terms are all elementwise (schedules, diagonal matrices: the QP's
w = (1+β)y − βy_old and y = t − s) is one fused loop (``FUSE_ELEMENTWISE``); a saturating
Clamp clamps the exact shifted value directly (its bounds lie inside the output format, so the
saturation is implied); the plan drops accumulator bits below every operand's LSB (smaller
alignment shifts, :mod:`codegen.fixed`); saturation to int32 is one 64-bit add and compare
(``sbw_sat32``).  c-fixed16 (new config): 43.5 k / 69.8 k → 35.0 k / 46.5 k instructions,
5.96 → 5.19 kB flash; c-fixed32: 44.7 k / 76.3 k → 37.6 k / 52.2 k, 6.60 → 5.87 kB.  M4 -O2
instead of -Os: 44.3 k, 5.8 kB (not taken).  Still above the issue's 20 000: 40 iterations of
the 10-row dual (4 000 48-bit MACs, SMLAL) plus ~30 saturating 64-bit stores per iteration;
``int32`` products are not possible with 32-bit signals and 16-bit coefficients (48-bit
products), and 16-bit QP signals cost the accuracy (1.0 V, module doc above).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .atomic import write_directory
from .build import given_inputs, golden_inputs
from .exceptions import FixedPointError, ProgramError
from .fixed_c_io import FixedGolden, golden_files, golden_fixed, sources
from .fixed_c_ops import UNROLL_NNZ
from .fixed_core import FixedConfig
from .fixed_plan import (
    FixedPlan,
    FloatOpPlan,
    plan_fixed,
)
from .floateval import FloatController
from .harness import DEFAULT_PREFIX, MEASURED, harness_files, template, with_prefix
from .meta import META_FILE, dump, fixed_meta
from .program import Program, QPSolve, expand_qp

__all__ = ["TARGETS", "UNROLL_NNZ", "RANGE_STEPS", "RANGE_SEED", "target_config",
           "fill_ranges", "fixed_c_plan", "emit_fixed_c", "golden_fixed", "FixedGolden"]

#: target -> width of sbw_real (bits)
TARGETS = {"c-fixed16": 16, "c-fixed32": 32}
#: signals without a given or declared range get the max |value| of a float run over
#: ``golden_inputs(program, RANGE_STEPS, RANGE_SEED)`` (deterministic, so the CLI's ``step``
#: reproduces the plan)
RANGE_STEPS = 500
RANGE_SEED = 20260101
#: keyword arguments of the targets' FixedConfig (module doc)
_TARGET_CONFIGS: dict[str, dict[str, Any]] = {
    "c-fixed16": {"word": 16, "signal_word": 32, "state_word": 32, "acc_word": 62,
                  "io_word": 16, "coef_scaling": "element"},
    "c-fixed32": {"word": 32, "signal_word": 32},
}


def target_config(target: str, **kw: Any) -> FixedConfig:
    """The FixedConfig of a target (module doc); ``kw`` overrides (rounding, overflow, …)."""
    if target not in TARGETS:
        raise ProgramError(f"fixed_c: target must be one of {', '.join(TARGETS)}, "
                           f"got {target!r}")
    return FixedConfig(**{**_TARGET_CONFIGS[target], **kw})


def fill_ranges(program: Program, ranges: Mapping[str, float] | None) -> dict[str, float]:
    """max |value| of every signal: ``ranges`` entry, else the declared range, else a float run
    of the (expanded) program over ``golden_inputs(program, RANGE_STEPS, RANGE_SEED)``."""
    given = dict(ranges or {})
    out: dict[str, float] = {}
    missing = []
    for n in program.signals:
        v = given.get(n)
        if v is None:
            v = program.declared_range(n)
        if v is None:
            missing.append(n)
        else:
            out[n] = float(v)
    if missing:
        fc = FloatController(program, track_ranges=True)
        seq = golden_inputs(program, RANGE_STEPS, RANGE_SEED)
        for k in range(RANGE_STEPS):
            fc.step(**{x: seq[x][k] for x in program.input_names})
        fr = fc.ranges()
        for n in missing:
            out[n] = float(fr[n])
    return out


def _io_names(program: Program) -> list[str]:
    return list(program.input_names) + [o for o in program.outputs
                                        if o not in program.input_names]


def fixed_c_plan(program: Program, config: FixedConfig | None,
                 ranges: Mapping[str, float] | None, target: str = "c-fixed16",
                 qp_iters: int | None = None, measured: str = MEASURED) -> FixedPlan:
    """The plan :func:`emit_fixed_c` emits (QP expanded unless it carries the explicit law,
    ranges filled, per-channel I/O).

    ``config`` None → :func:`target_config`. Raises FixedPointError when the I/O formats do not
    fit ``sbw_real`` or some op would run in float.
    """
    if target not in TARGETS:
        raise ProgramError(f"fixed_c: target must be one of {', '.join(TARGETS)}, "
                           f"got {target!r}")
    cfg = target_config(target) if config is None else config
    if not isinstance(cfg, FixedConfig):
        raise FixedPointError(f"fixed_c: config must be a FixedConfig, got {cfg!r}")
    if any(isinstance(op, QPSolve) and getattr(op.solver, "tree", None) is None
           for op in program.ops):
        program = expand_qp(program, iters=qp_iters)
    if measured not in program.input_names:
        raise ProgramError(f"fixed_c: the program needs an input named {measured!r}")
    plan = plan_fixed(program, cfg, fill_ranges(program, ranges))
    width = TARGETS[target]
    wide = [f"{n}={plan.formats[n]}" for n in _io_names(program) if plan.formats[n].word > width]
    if wide:
        raise FixedPointError(
            f"fixed_c: {target}: I/O format(s) {', '.join(wide)} wider than the {width}-bit "
            f"sbw_real; use io_word (or signal_word) ≤ {width} "
            f"(e.g. codegen.fixed_c.target_config({target!r}))")
    floats = [p.uid for p in plan.flat if isinstance(p, FloatOpPlan)]
    if floats:
        raise FixedPointError(f"fixed_c: ops {', '.join(floats)} would run in floating point; "
                              "the C step is integer-only (quantize_groups must cover them)")
    return plan



# --------------------------------------------------------------------------------------------
# output directory
# --------------------------------------------------------------------------------------------


def emit_fixed_c(program: Program, config: FixedConfig | None,
                 ranges: Mapping[str, float] | None, out_dir: str | os.PathLike[str],
                 target: str = "c-fixed16", n_vectors: int = 200, seed: int = 0,
                 qp_iters: int | None = None, *, prefix: str = DEFAULT_PREFIX,
                 measured: str = MEASURED, inputs: Mapping[str, Any] | None = None) -> Path:
    """Write the fixed-point C output directory for ``target``; returns its path.

    ``config`` None → :func:`target_config` (target); ``ranges`` (max |value| per signal, e.g.
    ``run_float(...).ranges``) may be partial or None (:func:`fill_ranges`); a QPSolve is
    expanded with ``qp_iters``.  ``prefix``: C symbol and file prefix
    (:func:`codegen.harness.with_prefix`); ``measured``: the input that is the step's ``y``.
    The plan is :func:`fixed_c_plan`; golden vectors are
    ``n_vectors`` steps of ``golden_inputs(program, n_vectors, seed)`` (or of the given
    ``inputs``, :func:`codegen.build.given_inputs`) through the evaluator.
    """
    if int(n_vectors) != n_vectors or n_vectors < 1:
        raise ProgramError(f"emit_fixed_c: n_vectors must be an integer ≥ 1, got {n_vectors!r}")
    plan = fixed_c_plan(program, config, ranges, target, qp_iters, measured)
    files = sources(plan, target, TARGETS[target], measured)
    seq = (golden_inputs(plan.program, int(n_vectors), seed) if inputs is None
           else given_inputs(plan.program, inputs, int(n_vectors)))
    g = golden_fixed(plan, seq, measured)
    real = f"int{TARGETS[target]}_t"
    files["sbw_golden.h"], files["sbw_golden.c"] = golden_files(g, target, real)
    files.update(harness_files("fixed"))
    files["Makefile"] = template("fixed_Makefile.in").replace("@TARGET@", target)
    files[META_FILE] = dump(fixed_meta(plan.program, target, real, dict(plan.formats),
                                           measured))
    return write_directory(with_prefix(files, prefix, keep=(META_FILE,)), out_dir)
