"""Chapter 4 comparisons: the closed-loop runs behind Tables 4-1 … 4-7 and the Chapter 5 δ-FTC
on the same fault scenarios (pure functions of their arguments; seeded swarms).

Every run is sbw2 at T = 0.01 s with the project's vehicle, driver and friction
(:func:`sbw_design.sim.closedloop.simulate_loop`), through a §4.3 or §4.4 scenario of
:mod:`sbw_design.sim.faults`. Figures of merit of the tracking error e = r − δ_f [rad]
(thesis §4.3.4.2): MAE, SD with the population form (1/n) of the thesis's Chapter 4, the
variance (the thesis's 'SD' reads like one), max |e|, and DPP = 100·RMS(δ_f)/RMS(r) after the
fault onset (the thesis prints no DPP formula).

* :func:`fdi_row`: one §4.3 run of the FDI-MPC (``atskf-mpc``) or of the conventional MPC
  without FDI (``ch4-mpc``), Tables 4-1 … 4-3;
* :func:`smpc_row`: one §4.4 SMPC run (Case III, Tables 4-4 … 4-7) with a swarm or the exact
  QP, optionally with the swarm's per-sample cost gap to the exact QP;
* :func:`run_row`: any controller of :func:`sbw_design.sim.run.run_controller` on a Chapter 4
  scenario (the Chapter 5 δ-FTC beside the Chapter 4 schemes).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from sbw_design.sim.metrics import mae, sd, steering_performance

__all__ = ["T", "error_metrics", "fdi_row", "smpc_settings", "smpc_row", "run_row",
           "median_by_mae", "amplitude_of"]

#: sampling period of every Chapter 4 run [s] (§4.4.4.1; §4.3 prints none, Chapter 5's value)
T = 0.01


def amplitude_of(label: str) -> float:
    """The driver-torque amplitude [N·m] of a printed row label such as '6 sint N.M'."""
    head = label.split("/")[-1].strip().split()[0]
    return float(head)


def error_metrics(res: Any) -> dict[str, float]:
    """MAE, population SD, variance, max |e| [rad], DPP [%] after the onset, max |u| and
    max |Δu| [V] of a :class:`~sbw_design.sim.closedloop.RunResult`."""
    e = np.asarray(res.reference, float) - np.asarray(res.delta_f, float)
    onset = float(res.fault_onset)
    window = (onset if math.isfinite(onset) else 0.0, float(res.t[-1]))
    s = sd(e, ddof=0)
    return {"mae": mae(e), "sd": s, "var": s * s, "max_err": float(np.max(np.abs(e))),
            "dpp": steering_performance(res.delta_f, res.reference, t=res.t, window=window),
            "u_max_abs": float(np.max(np.abs(res.u))), "du_max_abs": float(np.max(np.abs(res.du))),
            "qp_failures": int(res.qp_failures), "nonfinite_u": int(res.nonfinite_u)}


def fdi_row(plant: Any, controller: str, fault: str, amplitude: float,
            duration: float, signal_every: int = 0) -> dict[str, Any]:
    """One §4.3 run (thesis §4.3.4.1 scenario ``fault``, driver ``amplitude``·sin t N·m) of
    ``atskf-mpc`` (FDI-MPC) or ``ch4-mpc`` (conventional MPC without FDI; Tables 4-1 … 4-3)
    or of the fault-free case (``fault = "none"``: the §4.3 f1 scenario with its fault
    removed, for the false-alarm check). Alarm time [s] of the hypothesis test (4-43) … (4-45),
    None when it never alarms. ``signal_every`` > 0 keeps every n-th sample of t and e."""
    from sbw_design.control.ch4.factory import chapter4_controller
    from sbw_design.sim.closedloop import simulate_loop
    from sbw_design.sim.faults import scenario

    sc = scenario("f1" if fault == "none" else fault, "4.3", driver_amplitude=amplitude)
    if fault == "none":
        sc = replace(sc, fault=replace(sc.fault, effectiveness=(), additive=()))
    ctrl = chapter4_controller(controller, plant, T)
    res = simulate_loop(plant, ctrl, sc, T=T, duration=duration)
    alarm = ctrl.alarm_time
    row = {"controller": controller, "fault": fault, "amplitude": amplitude,
           "onset": float(res.fault_onset) if math.isfinite(res.fault_onset) else None,
           "alarm": None if math.isinf(alarm) else alarm, **error_metrics(res)}
    return row | _signal(res, signal_every)


def _signal(res: Any, every: int) -> dict[str, list[float]]:
    """Every ``every``-th sample of t and e = r − δ_f (nothing when ``every`` is 0)."""
    if every <= 0:
        return {}
    e = np.asarray(res.reference, float) - np.asarray(res.delta_f, float)
    return {"t": np.asarray(res.t, float)[::every].tolist(), "e": e[::every].tolist()}


def smpc_settings(optimizer: str = "cpso", *, Np: int | None = None, Nc: int | None = None,
                  particles: int | None = None, compare_qp: bool = False) -> Any:
    """The §4.4 SMPC settings (thesis defaults, docs/chapter4.md) with the Table 4-4 … 4-6
    variations: the optimiser, the horizons Np/Nc and the swarm size."""
    from sbw_design.control.ch4.smpc import SMPCSettings

    s = SMPCSettings()
    kw: dict[str, Any] = {"optimizer": optimizer, "compare_qp": compare_qp}
    if Np is not None:
        kw["Np"] = int(Np)
    if Nc is not None:
        kw["Nc"] = int(Nc)
    if particles is not None:
        kw["swarm"] = replace(s.swarm, particles=int(particles))
    return replace(s, **kw)


def smpc_row(plant: Any, settings: Any, *, seed: int, duration: float) -> dict[str, Any]:
    """One §4.4 Case III run (scenario f1 of section 4.4, 16 sin t N·m) of the SMPC with
    ``settings``; the swarm draws from ``default_rng(seed)``. With ``compare_qp`` the row also
    holds the swarm's cost gap to the exact QP of each sample (relative to the optimum)."""
    from sbw_design.control.ch4.smpc import SMPC
    from sbw_design.sim.closedloop import simulate_loop

    ctl = SMPC(plant, T, settings, rng=np.random.default_rng(seed))
    res = simulate_loop(plant, ctl, "f1", T=T, duration=duration, section="4.4")
    row: dict[str, Any] = {"optimizer": settings.optimizer, "seed": seed, "Np": settings.Np,
                           "Nc": settings.Nc, "particles": settings.swarm.particles,
                           **error_metrics(res),
                           "up_violation": float(max(ctl.log.violation, default=0.0))}
    if settings.compare_qp:
        gap = ctl.gap_summary()
        c, q = np.array(ctl.log.cost), np.array(ctl.log.cost_qp)
        rel = (c - q) / np.maximum(np.abs(q), 1e-12)
        row.update({"median_rel_gap": gap["median_rel_gap"], "p95_rel_gap": gap["p95_rel_gap"],
                    "min_rel_gap": float(np.nanmin(rel)),
                    "t_opt_median": gap["t_opt_median"], "t_qp_median": gap["t_qp_median"]})
    return row


def run_row(plant: Any, controller: str, section: str, fault: str, *, duration: float,
            gains: dict[str, np.ndarray] | None = None, seed: int = 0,
            signal_every: int = 0) -> dict[str, Any]:
    """``controller`` (a Chapter 4 name or a Chapter 5 program such as ``delta-mpc``) on the
    thesis scenario ``fault`` of ``section``, T = 0.01 s. ``signal_every`` > 0 also keeps
    every n-th sample of t and e (for a figure)."""
    from sbw_design.sim.run import run_controller

    run = run_controller(plant, controller, fault, T=T, duration=duration, section=section,
                         gains=gains, seed=seed)
    r = run.result
    row = {"controller": controller, "section": section, "fault": fault,
           "u_limit": float(r.u_limit), **error_metrics(r)}
    return row | _signal(r, signal_every)


def median_by_mae(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The run of median MAE among ``rows`` (an odd count; the lower middle otherwise)."""
    ranked = sorted(rows, key=lambda r: r["mae"])
    return ranked[(len(ranked) - 1) // 2]
