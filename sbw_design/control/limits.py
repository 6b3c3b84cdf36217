"""Declared limits of the MPC controller states (nominal model, observer).

Scheme 5.4 (thesis §5.4) runs two linear subsystems inside the controller step: the nominal
model δx = A x + B u_nom + B_t τ_a (5-38) driven by the nominal MPC's move, and the
fault-estimation observer (5-40) driven by y, u_f and τ_a.  The generated C is proven free of
runtime errors (``sbw-design prove``) by showing that one step maps a box of states into
itself; the step clamps every state of these two subsystems to the limits computed here, so the
box is invariant by construction.  Classic MPC (no fault information, no nominal model) limits
its observer state the same way (its update has ρ(|M|) = 1.1 > 1: no plain box is one-step
invariant).  The limits are chosen so that they do not bind in normal operation:

* an entry whose subsystem, with its inputs anywhere in their declared ranges (|u| ≤ u_max,
  |y| ≤ ANGLE_MAX, |τ_a| ≤ TAU_MAX), has a bound from :func:`codegen.ranges.state_box` (the
  linear reachability analysis, with the float rounding allowance) is limited to
  :data:`MARGIN` × that bound: it cannot bind on any run with inputs in range;
* an entry with no such bound (the nominal model's angle: an integrator driven by u_nom and
  τ_a; with |B_t| TAU_MAX > |B| u_max no input in range can hold it) that is a measured output
  (its row of C is a unit vector) is limited to :data:`MARGIN` × the output range ANGLE_MAX
  (a physical limit: the nominal model tracks r, |r| ≤ ANGLE_MAX; it can bind only when the
  nominal loop is pushed far outside the steering range);
* any other entry has no limit: then no limits are declared for that subsystem (and the proof
  cannot show its box invariant).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from codegen.program import Clamp, Input, Program, State
from codegen.ranges import state_box

__all__ = ["MARGIN", "subsystem_limits", "limit_ops"]

#: limit = MARGIN × (reachability bound, or output range for an unbounded measured entry)
MARGIN = 2.0


def subsystem_limits(inputs: tuple[Input, ...], states: tuple[State, ...], ops: list[Any],
                     C: np.ndarray | None = None, y_max: float | None = None,
                     ) -> dict[str, np.ndarray] | None:
    """Per state of the subsystem (``inputs`` with their ranges, ``states``, ``ops``): the
    limit (n,1) of every entry, or None if some entry has neither a reachability bound nor is
    a measured output of ``C`` (then ±``MARGIN``·``y_max``); see the module docstring."""
    prog = Program(inputs, states, tuple(ops), (states[0].name,), 1.0, "delta",
                   name="limits")
    box = state_box(prog, "float")  # the coarser rounding allowance covers both targets
    out: dict[str, np.ndarray] = {}
    for s in states:
        lim = np.zeros((s.size, 1))
        for i in range(s.size):
            lo, hi = box.lo[s.name][i], box.hi[s.name][i]
            if lo is not None and hi is not None:
                lim[i, 0] = MARGIN * max(abs(lo), abs(hi), 1e-6)
            elif C is not None and y_max is not None and _measured(C, i):
                lim[i, 0] = MARGIN * y_max
            else:
                return None
        out[s.name] = lim
    return out


def _measured(C: np.ndarray, i: int) -> bool:
    """Is state entry i a measured output (some row of C is the unit vector e_i)?"""
    e = np.zeros(C.shape[1])
    e[i] = 1.0
    return any(np.array_equal(row, e) for row in np.asarray(C, dtype=float))


def limit_ops(limits: dict[str, np.ndarray] | None, group: str, what: str) -> list[Clamp]:
    """One in-place Clamp per limited state (none when ``limits`` is None)."""
    if limits is None:
        return []
    return [Clamp(name, name, -lim, lim, group=group, label=f"|{name}| ≤ limit ({what})")
            for name, lim in limits.items()]
