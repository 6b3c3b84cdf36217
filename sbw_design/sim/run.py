"""Closed-loop runs of the thesis controllers: design on demand, run, compare (Ch. 5).

``run_controller`` assembles a controller (sbw_design.control.controllers) from a gain file
or from gains
designed on the spot with the repaired LMIs, and runs it through a thesis scenario with
:func:`sbw_design.sim.closedloop.simulate_loop`. The thesis's comparisons (Fig 5-5, Table 5-3,
Fig 5-12) built on it are in :mod:`sbw_design.studies.comparisons`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mpc_qp.settings import MPCSettings
from sbw_design.control.adapter import ProgramController
from sbw_design.control.controllers import build_program, required_theorem
from sbw_design.errors import InputError
from sbw_design.model.delta import c2delta
from sbw_design.sim.closedloop import RunResult, simulate_loop, summarize


def design_gains(theorem: str, plant: Any, T: float, *,
                 decay: float | None = None) -> dict[str, np.ndarray]:
    """Certified gains of a repaired theorem (:func:`sbw_design.design.synth.synthesize`) with the
    default decay rate (:func:`sbw_design.design.synth.default_decay`) unless ``decay`` is given."""
    from sbw_design.design.synth import DesignOptions, synthesize

    d = synthesize(plant, theorem, "repaired", T, DesignOptions(decay=decay))
    return {k: np.asarray(v, dtype=float) for k, v in d.gains.items()}


@dataclass(frozen=True)
class Run:
    """A controller run: the result, its summary, and what was run."""

    result: RunResult
    summary: dict[str, Any]
    controller: str
    scheme: str
    T: float


def run_controller(plant: Any, controller: str, scenario: Any, *, T: float, duration: float,
                   section: str = "5.4", scheme: str = "5.4",
                   gains: dict[str, np.ndarray] | None = None,
                   settings: MPCSettings | None = None, qp_solver: str = "daqp",
                   seed: int = 0, fdi: str = "python", **loop_kw: Any) -> Run:
    """Build ``controller`` (gains designed if not given) and run ``scenario`` (a name of
    ``section``, a fault .toml or a :class:`~sbw_design.sim.faults.Scenario`);
    a Chapter 4 controller (:data:`~sbw_design.control.ch4.factory.CH4_CONTROLLERS`) is built
    by its factory (``seed``: its swarm's generator; ``fdi``: atskf-mpc's filter, "python" or
    "program")."""
    from sbw_design.control.ch4.factory import CH4_CONTROLLERS, chapter4_controller

    if fdi != "python" and controller not in CH4_CONTROLLERS:
        raise InputError("--fdi", f"the filter choice is for atskf-mpc, not {controller}")
    if controller in CH4_CONTROLLERS:
        ctrl: Any = chapter4_controller(controller, plant, T, seed=seed, fdi=fdi)
    else:
        th = required_theorem(controller, scheme)
        if gains is None and th is not None:
            gains = design_gains(th, plant, T)
        prog = build_program(controller, c2delta(plant, T), gains, scheme=scheme,
                             settings=settings)
        ctrl = ProgramController(prog, qp_solver=qp_solver)
    res = simulate_loop(plant, ctrl, scenario, T=T, duration=duration, section=section,
                        **loop_kw)
    summ = summarize(res)
    summ["settings"].update({"controller": controller, "scheme": scheme, "T": T,
                             "section": section, "qp_solver": qp_solver})
    if controller == "atskf-mpc":
        summ["settings"]["fdi"] = fdi
    return Run(res, summ, controller, scheme, T)

