"""Run one case (worker side): build the controller, perturb plant and scenario, simulate.

Engines (the ``engine`` case key):

* ``python`` -- the reference: :func:`sbw_design.sim.closedloop.simulate_loop` with the
  controller program run by :class:`codegen.floateval.FloatController`; ``qp = "daqp"``
  solves the QP exactly (DAQP, the closed loop's default), ``qp = "exact"`` with the exact
  dual active-set solver of :mod:`mpc_qp.active_set` (the Python twin of the kernel's C,
  :class:`sbw_design.sim.kernel_ops.ExactQPController`), ``qp = "fgm"`` runs the program
  with the QP expanded into the embedded fixed-iteration dual fast gradient method; with
  ``bits`` the expanded program runs in :class:`codegen.fixed.FixedController`
  (``FixedConfig(bits, rounding="around")``: W-bit coefficients, data path at min(2W, 62)
  bits, signal ranges from a float run of the grid point's nominal case, 1 margin bit);
* ``c`` -- :func:`sbw_design.sim.kernel.simulate_kernel`, the compiled closed loop
  (``qp = "exact"``: the exact active-set QP of :func:`codegen.qp_c.emit_qp_c`;
  ``qp = "fgm"``: CasADi's C of the expanded program, :func:`codegen.casadi_c.emit_c`).

A case is a pure function of its definition and the cell's resources: :func:`run_case`
returns one result row whatever happens (an exception becomes ``status = "error: …"``).
Controller programs, compiled kernels, verified gains and fixed-point ranges are memoised
per process (by content ids), never per case.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import socket
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from codegen.fixed import FixedConfig, FixedController, plan_fixed
from codegen.floateval import FloatController
from codegen.program import Program, expand_qp
from mpc_qp.settings import MPCSettings
from sbw_design.campaign.case import CaseDef, Draws, draws, perturb_plant, perturb_scenario
from sbw_design.campaign.designs import Design, load_case_plant, verified_gains
from sbw_design.campaign.memo import BoundedMemo
from sbw_design.control.adapter import LoopController, ProgramController
from sbw_design.control.controllers import build_program
from sbw_design.design.gainfile import tool_version
from sbw_design.errors import SbwError
from sbw_design.model.delta import c2delta
from sbw_design.sim.closedloop import RunResult, simulate_loop, summarize
from sbw_design.sim.faults import Scenario
from sbw_design.sim.faults import scenario as make_scenario
from sbw_design.sim.kernel import compile_loop, simulate_kernel
from sbw_design.sim.kernel_ops import ExactQPController

__all__ = ["CellResources", "resources_for", "run_case", "run_batch", "simulate_case",
           "METRIC_COLUMNS", "EvaluatorController"]

#: metric columns of a result row (NaN when not defined, e.g. no fault estimate)
METRIC_COLUMNS = ("mae", "rmse", "sd", "steering_performance", "fe_rmse", "detection_time",
                  "detection_delay", "u_max_abs", "du_max_abs")
#: programs, expanded programs, compiled kernels and fixed-point ranges of this worker, by
#: (kind, content key); bounded, so a long-lived worker serving many campaigns stays small
_MEMO = BoundedMemo(64)


@dataclass(frozen=True)
class CellResources:
    """What the cases of one grid point share: the nominal plant, the base scenario (section
    applied) and the gain file text (or the design error). Shipped with every batch that
    holds cases of the grid point."""

    plant: Any
    scenario: Scenario
    gain_text: str | None = None
    design_error: str | None = None


def resources_for(case: CaseDef, designs: dict[Any, Design]) -> CellResources:
    """Client side: the resources of ``case``'s grid point."""
    plant = load_case_plant(case)
    name = case.scenario_file[0] if case.scenario_file else case.scenario
    sc = make_scenario(name, case.section)
    d = designs.get(case.design_key) if case.design_key else None
    return CellResources(plant=plant, scenario=sc, gain_text=d.text if d else None,
                         design_error=d.error if d else None)


def _memo(kind: str, key: str, build: Any) -> Any:
    return _MEMO.get((kind, key), build)


#: A float or fixed-point program evaluator as a closed-loop controller: the one adapter of
#: :mod:`sbw_design.control.adapter` (any number of inputs and outputs), under the campaign's
#: historical name.
EvaluatorController = LoopController


def _program(case: CaseDef, res: CellResources) -> Program:
    """The controller program on the nominal plant (QP declarative)."""
    if case.theorem is not None and res.gain_text is None:
        raise SbwError(res.design_error or "no gains for this case")
    gains = verified_gains(res.gain_text) if case.theorem is not None else None
    settings = MPCSettings(Ny=case.Ny, Nu=case.Nu, lam=case.lam)
    return build_program(case.controller, c2delta(res.plant, case.T), gains,
                         scheme=case.scheme, settings=settings)


def _pkey(case: CaseDef, res: CellResources) -> str:
    """Memo key of the controller program: its definition and the gain file's content (a
    long-lived worker may serve campaigns with different gain files)."""
    return f"{case.program_id}:{_digest(res.gain_text or '')}"


@functools.lru_cache(maxsize=16)
def _digest(text: str) -> str:
    """First 20 hex digits of the SHA-256 of ``text`` (a gain file, the same for every case
    of a grid point: hashed once, not twice per case)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


def _base_program(case: CaseDef, res: CellResources) -> Program:
    return _memo("program", _pkey(case, res), lambda: _program(case, res))


def _expanded(case: CaseDef, res: CellResources) -> Program:
    return _memo("expanded", _pkey(case, res), lambda: expand_qp(
        _base_program(case, res), iters=case.qp_iters, restart=case.qp_restart or None))


def _ranges(case: CaseDef, res: CellResources) -> dict[str, float]:
    """Signal ranges of the float expanded program on the grid point's nominal run."""
    def build() -> dict[str, float]:
        fc = FloatController(_expanded(case, res), track_ranges=True)
        simulate_loop(res.plant, EvaluatorController(fc), res.scenario, T=case.T,
                      duration=case.duration)
        return fc.ranges()
    return _memo("ranges", f"{case.cell_id}:{_pkey(case, res)}", build)


def _python_controller(case: CaseDef, res: CellResources) -> Any:
    if case.bits is not None:
        plan = plan_fixed(_expanded(case, res), FixedConfig(case.bits, rounding="around"),
                          _ranges(case, res))
        return EvaluatorController(FixedController(plan))
    if case.qp == "daqp":
        return ProgramController(_base_program(case, res), qp_solver="daqp")
    if case.qp == "exact":
        return EvaluatorController(ExactQPController(_base_program(case, res)))
    return ProgramController(_expanded(case, res))


def simulate_case(case: CaseDef, res: CellResources,
                  d: Draws | None = None) -> tuple[RunResult, dict[str, Any]]:
    """Run the case (``d``: its draws, computed if not given); returns the run and the extra
    columns (fixed-point overflows)."""
    d = draws(case) if d is None else d
    plant = perturb_plant(res.plant, d, case.uncertainty.a_variation_mode)
    sc = perturb_scenario(res.scenario, d, case.uncertainty.noise_sd)
    extra: dict[str, Any] = {"fx_overflows": None}
    if case.engine == "c":
        prog = _base_program(case, res) if case.qp == "exact" else _expanded(case, res)
        loop = _memo("kernel", _pkey(case, res), lambda: compile_loop(prog, qp=case.qp))
        run = simulate_kernel(plant, loop, sc, T=case.T, duration=case.duration,
                              seed=d.noise_seed)
        return run, extra
    ctl = _python_controller(case, res)
    run = simulate_loop(plant, ctl, sc, T=case.T, duration=case.duration, seed=d.noise_seed)
    if isinstance(getattr(ctl, "evaluator", None), FixedController):
        extra["fx_overflows"] = int(ctl.evaluator.counters["overflows"])
    return run, extra


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def metrics_row(summary: dict[str, Any]) -> dict[str, Any]:
    """The metric columns of a :func:`~sbw_design.sim.closedloop.summarize` result."""
    m, fe, c = summary["metrics"], summary["fault_estimation"], summary["constraints"]
    return {"mae": _num(m["mae"]), "rmse": _num(m["rmse"]), "sd": _num(m["sd"]),
            "steering_performance": _num(m.get("steering_performance")),
            "fe_rmse": _num(fe.get("rmse")), "detection_time": _num(fe.get("detection_time")),
            "detection_delay": _num(fe.get("detection_delay")),
            "false_alarm": fe.get("false_alarm"),
            "u_max_abs": _num(c["u_max_abs"]), "du_max_abs": _num(c["du_max_abs"]),
            "qp_failures": int(c["qp_failures"]), "nonfinite_u": int(c["nonfinite_u"])}


def identity_row(case: CaseDef, d: Draws) -> dict[str, Any]:
    """The identity columns of a case's row (ids, every case key, seed, draws ``d``)."""
    return {"case_id": case.case_id, "cell_id": case.cell_id, "plant": case.plant,
            "controller": case.controller, "scheme": case.scheme, "scenario": case.scenario,
            "section": case.section, "T": case.T, "duration": case.duration, "Ny": case.Ny,
            "Nu": case.Nu, "lam": case.lam, "bits": case.bits, "engine": case.engine,
            "qp": case.qp, "qp_iters": case.qp_iters, "qp_restart": case.qp_restart,
            "seed": case.seed, "draw_a": d.a, "draw_b": d.b, "draw_friction": d.friction,
            "draw_fault_scale": d.fault_scale, "draw_fault_shift": d.fault_shift,
            "noise_seed": d.noise_seed,
            "definition": json.dumps(case.definition(), sort_keys=True)}


def run_case(case: CaseDef, res: CellResources) -> dict[str, Any]:
    """One result row; never raises for a failing case (its error becomes the status)."""
    t0 = time.perf_counter()
    d = draws(case)
    row = identity_row(case, d)
    try:
        run, extra = simulate_case(case, res, d)
        row.update(metrics_row(summarize(run)), **extra, steps=len(run.t), status="ok")
    except Exception as exc:  # noqa: BLE001 - a failing case is a result, not an abort
        msg = str(exc).splitlines()[0] if str(exc) else ""
        row.update(status=f"error: {type(exc).__name__}: {msg}"[:500], steps=0)
    row.update(runtime_s=time.perf_counter() - t0, tool_version=_version(),
               worker=f"{socket.gethostname()}:{os.getpid()}", finished_at=time.time())
    return row


@functools.lru_cache(maxsize=1)
def _version() -> str:
    return tool_version()


def run_batch(cases: list[CaseDef],
              res: Mapping[str, CellResources]) -> list[dict[str, Any]]:
    """The rows of a batch of cases (the Dask task); ``res``: the resources of every grid
    point in the batch, by ``cell_id``."""
    return [run_case(c, res[c.cell_id]) for c in cases]
