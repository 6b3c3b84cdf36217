"""The ATSKF fault-detection component (filter, h (4-43), alarm (4-45)) as generated C, from a
plant (no gain file: the filter has no LMI gains).

:func:`atskf_component` runs the §4.3 FDI-MPC closed loop with atskf.py on the plant (scenario
``f1`` by default: 50 % effectiveness over 3…4 s) and records the filter's inputs y(k), u(k−1),
w(k−1) and its outputs; the program (:func:`~sbw_design.control.ch4.atskf_program.atskf_program`,
``hypothesis=True``) starts from atskf.py's first update, with the divisor ranges of
:func:`~sbw_design.control.ch4.atskf_loop.covariance_bounds`.  :func:`emit_atskf_c` writes the C
directory of a target with golden vectors on the recorded inputs (golden outputs from the
float64 program, or the bit-true evaluator for a fixed-point target, with signal ranges 2 × a
float64 run on the same inputs).  ``sbw-design codegen --component atskf --plant P --T T``
calls both.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .atskf_loop import covariance_bounds
from .atskf_program import atskf_program
from .fdi_mpc import FDIMPC, FDIMPCSettings

__all__ = ["ATSKFComponent", "atskf_component", "emit_atskf_c"]

OUTPUTS = ("gamma", "xhat", "h", "alarm")


class _Recorder:
    """Delegates to the observer's ATSKF and records each update's inputs and result."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.log = inner, []

    @property
    def state(self) -> Any:
        return self.inner.state

    def reset(self, x0: Any = None) -> None:
        self.inner.reset(x0)
        self.log = []

    def step(self, y: Any, u_prev: Any = None, w_prev: Any = None) -> Any:
        st = self.inner.step(y, u_prev, w_prev)
        self.log.append((y, u_prev, w_prev, st))
        return st


@dataclass(frozen=True)
class ATSKFComponent:
    """The program, the recorded inputs (name → (N, size): y(k), u(k−1), w(k−1), k = 1 … N)
    and atskf.py's outputs on them (``reference``: gamma (N,), xhat (N, n), h (N,), alarm
    (N,) in 0/1), and the float64 program's gaps to them (``gaps``)."""

    program: Any
    inputs: dict[str, np.ndarray]
    reference: dict[str, np.ndarray]
    gaps: dict[str, float]


def _record(plant: Any, T: float, s: FDIMPCSettings, scenario: str,
            duration: float) -> tuple[list, Any]:
    """The recorder's log of a closed-loop run, and the filter's model."""
    from sbw_design.sim.closedloop import simulate_loop
    from sbw_design.sim.faults import scenario as make_scenario

    ctrl = FDIMPC(plant, T, s)
    rec = _Recorder(ctrl.observer.filter)
    ctrl.observer.filter = rec
    simulate_loop(plant, ctrl, make_scenario(scenario, "4.3"), T=T, duration=duration)
    return rec.log, ctrl.observer.model


def atskf_component(plant: Any, T: float, settings: FDIMPCSettings | None = None, *,
                    scenario: str = "f1", duration: float = 6.0) -> ATSKFComponent:
    """The component and its reference run (module doc)."""
    from codegen.floateval import run_float

    s = settings or FDIMPCSettings()
    log, model = _record(plant, T, s, scenario, duration)
    st0 = log[0][3]
    prog = atskf_program(model, s.filter, covariance_bounds(model, s.filter, s.mpc.u_max), st0,
                         hypothesis=True, outputs=OUTPUTS, u_max=s.mpc.u_max,
                         name="atskf")
    rows = log[1:]
    inputs = {"y": np.array([np.ravel(r[0]) for r in rows]),
              "u": np.array([np.ravel(r[1]) for r in rows])}
    if "w" in prog.input_names:
        inputs["w"] = np.array([np.ravel(r[2]) for r in rows])
    ref = {"gamma": np.array([float(r[3].gamma[0]) for r in rows]),
           "xhat": np.array([r[3].x_hat for r in rows]),
           "h": np.array([float(r[3].h[0]) for r in rows]),
           "alarm": np.array([1.0 if r[3].alarm else 0.0 for r in rows])}
    out = run_float(prog, inputs).outputs
    gaps = {"gamma": float(np.max(np.abs(out["gamma"][:, 0] - ref["gamma"]))),
            "xhat": float(np.max(np.abs(out["xhat"] - ref["xhat"]))),
            "h": float(np.max(np.abs(out["h"][:, 0] - ref["h"]))),
            "alarm_mismatches": float(np.count_nonzero(out["alarm"][:, 0] != ref["alarm"]))}
    return ATSKFComponent(prog, inputs, ref, gaps)


def emit_atskf_c(c: ATSKFComponent, out_dir: str | os.PathLike[str], target: str,
                 n_vectors: int | None = None, **names: Any) -> Path:
    """The C directory of ``target`` for the component, golden vectors on its recorded inputs
    (the first ``n_vectors``, default all); ``names``: ``prefix``/``measured`` of the emitters."""
    n = len(c.inputs["y"]) if n_vectors is None else min(int(n_vectors), len(c.inputs["y"]))
    if target.startswith("c-fixed"):
        from codegen.fixed_c import emit_fixed_c
        from codegen.floateval import run_float

        ranges = {k: 2.0 * v for k, v in run_float(c.program, c.inputs).ranges.items()}
        return emit_fixed_c(c.program, None, ranges, out_dir, target, n_vectors=n,
                            inputs=c.inputs, **names)
    from codegen.build import emit_float_c

    return emit_float_c(c.program, out_dir, target, n_vectors=n, inputs=c.inputs, **names)
