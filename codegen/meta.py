"""``sbw_meta.json``: what a generated C directory computes, for tools that analyse it.

Both back ends write it beside ``sbw_ctrl.c`` (:func:`float_meta`, :func:`fixed_meta`);
:mod:`codegen.prove` reads it to build its analysis driver.  Contents:

- ``target``, ``controller``, ``T``, ``operator``, ``real`` (C type of ``sbw_real``);
- ``inputs``: one entry per input *channel* in ``sbw_ctrl_step`` order (the y entries, then the
  r entries = the other inputs in program order): ``signal``, ``index``, ``arg`` ("y" | "r"),
  ``arg_index``, ``max_abs`` (the physical range the program declares, or null), and for the
  fixed-point targets ``word``/``frac`` of the channel's Q format;
- fixed-point targets: ``states`` (``name``, ``size``, ``member`` of ``sbw_ctrl_state``, Q format
  ``word``/``frac`` and its raw range ``min_int``/``max_int``, where every store saturates or
  wraps);
- ``outputs``: the channels of ``u`` (``signal``, ``index``);
- float targets: ``n_env`` and ``states`` (``name``, ``size``, ``env_offset``, ``init``) and
  ``state_box`` (:meth:`codegen.ranges.StateBox.to_json`, plus ``fallback`` for entries it
  cannot bound: ±2 × the largest |value| of a float run over the golden inputs, labelled as
  such: a simulation range, not a bound);
- float targets: ``state_limits``: the declared state limits (in-place clamps of a state,
  :func:`state_limits`), whose ranges are then the box of those states by construction;
- ``max_loop_iters``: the largest Loop iteration count of the step.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from .harness import MEASURED, io_split
from .program import Clamp, Loop, Program
from .ranges import state_box

__all__ = ["META_FILE", "io_channels", "float_meta", "fixed_meta", "dump", "state_limits"]

META_FILE = "sbw_meta.json"
#: fallback half-width of an unbounded state entry, as a multiple of its simulated range
FALLBACK_FACTOR = 2.0


def io_channels(program: Program, measured: str = MEASURED,
                ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Input channels (y entries: the input ``measured``, then r entries) and output channels
    of ``sbw_ctrl_step``."""
    ins: list[dict[str, Any]] = []
    pos = {"y": 0, "r": 0}
    ys, rs = io_split(program.input_names, measured)
    for n in ys + rs:
        arg = "y" if n == measured else "r"
        for i in range(program.sizes[n]):
            ins.append({"signal": n, "index": i, "arg": arg, "arg_index": pos[arg],
                        "max_abs": program.input_max_abs(n)})
            pos[arg] += 1
    outs = [{"signal": o, "index": i} for o in program.outputs for i in range(program.sizes[o])]
    return ins, outs


def _max_iters(program: Program) -> int:
    return max([op.iters for op in program.ops if isinstance(op, Loop)] + [0])


def _base(program: Program, target: str, real: str, measured: str) -> dict[str, Any]:
    ins, outs = io_channels(program, measured)
    return {"format": "sbw-meta 1", "target": target, "controller": program.name,
            "T": program.T, "operator": program.operator, "real": real, "inputs": ins,
            "outputs": outs, "max_loop_iters": _max_iters(program)}


def float_meta(program: Program, target: str, real: str, offsets: dict[str, int],
               n_env: int, measured: str = MEASURED) -> dict[str, Any]:
    """Metadata of a CasADi (float) directory; ``program`` is the expanded program."""
    meta = _base(program, target, real, measured)
    meta["n_env"] = n_env
    meta["states"] = [{"name": s.name, "size": s.size, "env_offset": offsets[s.name],
                       "init": [float(v) for v in s.init[:, 0]]} for s in program.states]
    box = state_box(program, real)
    bj = box.to_json()
    if not all(box.bounded.values()):
        from .fixed_c import fill_ranges  # a float run over the golden inputs

        sim = fill_ranges(program, None)
        bj["fallback"] = {
            "method": f"±{FALLBACK_FACTOR:g} × max |value| of a float run over the golden "
                      "inputs (a simulation range, not a bound)",
            "states": {s.name: FALLBACK_FACTOR * max(float(sim[s.name]), 1e-3)
                       for s in program.states if not box.bounded[s.name]}}
    meta["state_box"] = bj
    meta["state_limits"] = state_limits(program)
    return meta


def state_limits(program: Program) -> dict[str, dict[str, Any]]:
    """The declared state limits of ``program``: every in-place Clamp of a state (``label``,
    ``lo``, ``hi`` per entry).  Their range is the state's box by construction."""
    names = {s.name: s.size for s in program.states}
    out: dict[str, dict[str, Any]] = {}
    for op in program.ops:
        if isinstance(op, Clamp) and op.inp == op.out and op.out in names:
            n = names[op.out]
            out[op.out] = {"label": op.label,
                           "lo": [float(v) for v in np.broadcast_to(op.lo, (n, 1))[:, 0]],
                           "hi": [float(v) for v in np.broadcast_to(op.hi, (n, 1))[:, 0]]}
    return out


def fixed_meta(program: Program, target: str, real: str,
               formats: dict[str, Any], measured: str = MEASURED) -> dict[str, Any]:
    """Metadata of a fixed-point directory (``formats``: signal name → QFormat)."""
    meta = _base(program, target, real, measured)
    for ch in meta["inputs"]:
        q = formats[ch["signal"]]
        ch["word"], ch["frac"] = int(q.word), int(q.frac)
    for ch in meta["outputs"]:
        q = formats[ch["signal"]]
        ch["word"], ch["frac"] = int(q.word), int(q.frac)
    meta["states"] = [{"name": s.name, "size": s.size, "member": f"v_{s.name}",
                       "word": int(formats[s.name].word), "frac": int(formats[s.name].frac),
                       "min_int": int(formats[s.name].min_int),
                       "max_int": int(formats[s.name].max_int)} for s in program.states]
    return meta


def dump(meta: dict[str, Any]) -> str:
    """The JSON text (stable key order, one trailing newline)."""
    return json.dumps(meta, indent=1, ensure_ascii=False) + "\n"
