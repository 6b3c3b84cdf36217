"""Generic sampled-data closed loop: plant + vehicle + driver + fault scenario + any controller.

Controller protocol (duck-typed; built elsewhere, e.g. from a gain file)::

    controller.reset() -> None                      called once before the run
    controller.step(y, r, tau_a_meas) -> u          every sample t_k = k T
        y           measured front-wheel angle δ_f(t_k) [rad] (float; + output noise if any)
        r           reference front-wheel angle r(t_k) [rad] (float)
        tau_a_meas  self-aligning torque τ_a(t_k) [N·m] (float; the thesis measures it)
        u           motor command [V] (float or size-1 array), held over [t_k, t_k + T)
    optional attributes read after every step / at the end:
        controller.fault_estimate   f̂(t_k) [V] (float or None)
        controller.qp_failures      int counter (QP failures the controller survived)

Sampling: y_k is taken at t_k, u_k is applied (ZOH) on [t_k, t_{k+1}). The fault acts as
u_applied = ρ(t_k)·u_k + f_add(t_k) (sbw_design.sim.faults); the disturbance w(t_k)·ones(n, 1) is
added to ẋ; A may be varied by the scenario (§5.5). A non-finite u is replaced by the last
finite one and counted (``nonfinite_u``), so a run never crashes on it.

Plants with m inputs and p outputs: the controller gets y = C x (p numbers, the noise added to
each) and the reference r(t) on every output (p numbers), and returns m commands; the fault
hits actuator ``scenario.fault.channel`` only (ρ scales that command, f_add enters E's column
of that channel); ``fault_estimate`` may be a vector, the channel's entry is recorded.  The
result's ``u``/``delta_f`` are the faulted channel's command and the first output; all inputs
and outputs are in ``inputs``/``outputs``.  SISO plants run exactly as before.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sbw_design.errors import InputError
from sbw_design.io import pyplot
from sbw_design.model.delta import check_T
from sbw_design.model.driver import ConstantReference, Driver
from sbw_design.model.plantsim import build_plantsim
from sbw_design.model.vehicle import Vehicle, passenger_car
from sbw_design.sim.faults import Scenario, vary_A
from sbw_design.sim.faults import scenario as make_scenario
from sbw_design.sim.metrics import (
    detection_time,
    fault_estimation_rmse,
    mae,
    rmse,
    sd,
    steering_performance,
    tracking_error,
)

__all__ = ["RunResult", "simulate_loop", "summarize", "csv_text", "run_figure", "CSV_COLUMNS",
           "resolve_run"]

CSV_COLUMNS = ("t", "reference", "delta_f", "u", "du", "fault", "fault_estimate", "tau_a",
               "effectiveness", "additive_fault", "disturbance", "beta", "yaw_rate", "tau_f")


@dataclass(frozen=True)
class RunResult:
    """One closed-loop run; every array has one entry per sample t_k = k T (k = 0 … N−1).

    fault = (ρ − 1)·u + f_add [V] is the additive-equivalent fault (what an E = B estimator
    should estimate); fault_estimate is NaN when the controller exposes none.
    """

    t: np.ndarray
    reference: np.ndarray
    delta_f: np.ndarray
    u: np.ndarray
    du: np.ndarray
    fault: np.ndarray
    fault_estimate: np.ndarray
    tau_a: np.ndarray
    effectiveness: np.ndarray
    additive_fault: np.ndarray
    disturbance: np.ndarray
    beta: np.ndarray
    yaw_rate: np.ndarray
    tau_f: np.ndarray
    qp_failures: int = 0
    nonfinite_u: int = 0
    fault_onset: float = math.inf
    u_limit: float = 2.5
    du_limit: float = 0.2
    settings: dict[str, Any] = field(default_factory=dict)
    inputs: np.ndarray | None = None
    outputs: np.ndarray | None = None
    fault_channel: int = 0

    @property
    def error(self) -> np.ndarray:
        """Tracking error r − δ_f [rad]."""
        return self.reference - self.delta_f

    @property
    def has_estimate(self) -> bool:
        """True when the controller exposed a fault estimate."""
        return bool(np.isfinite(self.fault_estimate).any())




def resolve_run(scenario: Scenario | str, section: str, T: float | None,
             duration: float | None, seed: Any, vehicle: Vehicle | None | str
             ) -> tuple[Scenario, float, float, int, Vehicle | None]:
    """The scenario, T [s], duration [s], sample count and vehicle of a run (validated; the
    one validation of a run's settings, also used by the compiled kernel)."""
    sc = make_scenario(scenario, section) if isinstance(scenario, str) else scenario
    if not isinstance(sc, Scenario):
        raise InputError("scenario", f"must be a Scenario or a scenario name, got {scenario!r}")
    Ts = check_T(sc.T if T is None else T)
    dur = check_T(sc.duration if duration is None else duration, "duration", "duration")
    N = int(round(dur / Ts))
    if N < 1 or abs(N * Ts - dur) > 1e-9 * max(1.0, dur):
        raise InputError("T", f"{Ts} s does not divide the duration {dur} s into whole samples")
    if seed is not None and not isinstance(seed, int | np.integer):
        raise InputError("seed", f"must be an integer, got {seed!r}")
    if not isinstance(vehicle, str):
        return sc, Ts, dur, N, vehicle
    if vehicle != "default":
        raise InputError("vehicle", f"must be a Vehicle, None or 'default', got {vehicle!r}")
    return sc, Ts, dur, N, (passenger_car(sc.V) if sc.use_vehicle else None)


def _exogenous(sc: Scenario, ref_src: Any, N: int, Ts: float, seed: int | None
               ) -> dict[str, np.ndarray]:
    """Sample times and the sequences a run is driven by: reference [rad], effectiveness ρ,
    additive fault [V], disturbance w [state unit/s] and output noise [rad]."""
    t = np.arange(N) * Ts
    rng = np.random.default_rng(seed)
    noisy = sc.output_noise_sd > 0 or sc.output_noise_mean != 0
    return {"t": t, "ref": np.asarray(ref_src.reference(t), dtype=float),
            "rho": sc.fault.effectiveness_factor(t, Ts), "fadd": sc.fault.additive_fault(t, Ts),
            "w": sc.disturbance(t, Ts) if sc.disturbance is not None else np.zeros(N),
            "noise": (rng.normal(sc.output_noise_mean, sc.output_noise_sd, N) if noisy
                      else np.zeros(N))}


def _as_move(u_raw: Any, m: int) -> np.ndarray:
    """The controller's command as m floats (NaN when it is not m numbers)."""
    try:
        u = np.asarray(u_raw, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return np.full(m, math.nan)
    return u[:m].copy() if u.size >= m else np.full(m, math.nan)


def _step_loop(controller: Any, sim: Any, ex: dict[str, np.ndarray], x0: Any, saturate: bool,
               ulim: float, channel: int = 0) -> tuple[dict[str, np.ndarray], int]:
    """The sample loop (see the module docstring): logs per sample and the count of non-finite
    commands replaced by the last finite one."""
    N = len(ex["t"])
    m, q, po = sim.m, sim.q, (1 if sim.C is None else sim.C.shape[0])
    siso = m == 1 and po == 1
    log = {k: np.empty(N) for k in ("y", "u", "fhat", "tau_a", "beta", "yaw", "tauf")}
    log["Y"], log["U"] = np.empty((N, po)), np.empty((N, m))
    controller.reset()
    s = sim.initial(x0)
    u_last, bad = np.zeros(m), 0
    ref_l, noise_l, rho_l, fadd_l, w_l = (ex[k].tolist()
                                          for k in ("ref", "noise", "rho", "fadd", "w"))
    fv = np.zeros(q)
    for k in range(N):
        yv = np.array([sim.output(s)]) if siso else sim.outputs(s)
        ta = sim.aligning_torque(s)
        log["Y"][k], log["y"][k], log["tau_a"][k] = yv, yv[0], ta
        log["beta"][k], log["yaw"][k] = sim.vehicle_state(s)
        if siso:
            u_raw = controller.step(float(yv[0]) + noise_l[k], ref_l[k], ta)
        else:
            u_raw = controller.step(yv + noise_l[k], np.full(po, ref_l[k]), ta)
        u = _as_move(u_raw, m)
        if not np.all(np.isfinite(u)):
            bad += 1
            u = u_last.copy()
        u_last = log["U"][k] = u
        log["u"][k] = u[channel]
        fe = getattr(controller, "fault_estimate", None)
        fe_v = None if fe is None else np.asarray(fe, float).reshape(-1)
        log["fhat"][k] = math.nan if fe_v is None else float(fe_v[min(channel, fe_v.size - 1)])
        ua = u.copy()
        ua[channel] *= rho_l[k]
        if saturate:
            ua = np.clip(ua, -ulim, ulim)
        fv[channel] = fadd_l[k]
        s, log["tauf"][k] = sim.step(s, ua, fv, w_l[k])
    return log, bad


def simulate_loop(plant: Any, controller: Any, scenario: Scenario | str, T: float | None = None,
                  duration: float | None = None, *, section: str = "5.4",
                  vehicle: Vehicle | None | str = "default",
                  driver: Driver | ConstantReference | None = None, seed: int | None = None,
                  x0: Any = None, friction: bool = True, aligning: bool = True,
                  saturate: bool = False, h_max: float = 1e-3) -> RunResult:
    """Run ``controller`` on ``plant`` (sbw_design.model.plant.Plant) through ``scenario``.

    ``scenario``: a :class:`~sbw_design.sim.faults.Scenario` or a fault name of ``section``
    (default 5.4) or a .toml fault file. ``T``, ``duration`` [s]: default the scenario's
    (0.01 s, 10 s); duration must be a whole number of samples. ``vehicle``: "default" = the
    documented passenger car at the scenario speed (none if the scenario says so, e.g.
    table5-3), None = no vehicle (no τ_a). ``driver``:
    overrides the scenario's reference. ``seed``: output-noise generator (if the scenario has
    noise). ``saturate``: clip the applied voltage to ±u_limit (off: u is applied as commanded,
    so constraint violations show in the result).
    """
    if not (hasattr(controller, "step") and hasattr(controller, "reset")):
        raise InputError("controller", "must provide step(y, r, tau_a_meas) -> u and reset()")
    sc, Ts, dur, N, veh = resolve_run(scenario, section, T, duration, seed, vehicle)
    true_plant = vary_A(plant, sc.a_variation, sc.a_variation_mode) if sc.a_variation else plant
    sim = build_plantsim(true_plant, Ts, veh, friction=friction, aligning=aligning, h_max=h_max)
    ex = _exogenous(sc, sc.reference if driver is None else driver, N, Ts, seed)
    ch = sc.fault.channel
    if ch >= min(sim.m, sim.q):
        raise InputError("channel", f"the fault hits actuator {ch}, the plant has {sim.m} "
                                    f"input(s) and {sim.q} fault column(s) (channels from 0)")
    log, bad = _step_loop(controller, sim, ex, x0, saturate, sc.u_limit, ch)
    u_log = log["u"]
    settings = {"plant": plant.name, "T": Ts, "duration": dur, "samples": N,
                "substeps": sim.substeps, "vehicle": veh.to_dict() if veh else None,
                "friction": sim.friction, "aligning": aligning and veh is not None,
                "saturate": saturate, "seed": seed, "controller": type(controller).__name__,
                **sc.describe()}
    if driver is not None:
        settings["reference"] = driver.describe()
    return RunResult(t=ex["t"], reference=ex["ref"], delta_f=log["y"], u=u_log,
                     du=np.diff(u_log, prepend=0.0), fault=(ex["rho"] - 1.0) * u_log + ex["fadd"],
                     fault_estimate=log["fhat"], tau_a=log["tau_a"], effectiveness=ex["rho"],
                     additive_fault=ex["fadd"], disturbance=ex["w"], beta=log["beta"],
                     yaw_rate=log["yaw"], tau_f=log["tauf"],
                     qp_failures=int(getattr(controller, "qp_failures", 0) or 0),
                     nonfinite_u=bad, fault_onset=sc.fault.onset, u_limit=sc.u_limit,
                     du_limit=sc.du_limit, settings=settings, inputs=log["U"],
                     outputs=log["Y"], fault_channel=ch)


def _clean(x: float) -> float | None:
    return x if math.isfinite(x) else None


def summarize(res: RunResult, *, sd_ddof: int = 1, performance: str = "rms",
              threshold: float | None = None, rel_threshold: float = 0.5,
              hold: int = 1) -> dict[str, Any]:
    """The ``--json`` summary: metrics, fault_estimation, constraints, settings.

    steering_performance is over [fault onset, end] (whole run when fault-free); NaN → null.
    """
    e = tracking_error(res.delta_f, res.reference)
    window = None
    if math.isfinite(res.fault_onset) and res.fault_onset <= res.t[-1]:
        window = (res.fault_onset, float(res.t[-1]))
    perf = steering_performance(res.delta_f, res.reference, kind=performance, t=res.t,
                                window=window)
    if res.has_estimate:
        det = detection_time(res.t, res.fault, res.fault_estimate, threshold=threshold,
                             rel=rel_threshold, hold=hold)
        fe = {"rmse": _clean(fault_estimation_rmse(res.fault, res.fault_estimate)),
              "detection_time": _clean(det.time), "detection_delay": _clean(det.delay),
              "threshold": det.threshold, "false_alarm": det.false_alarm}
    else:
        fe = {"rmse": None, "detection_time": None}
    return {
        "metrics": {"mae": mae(e), "sd": sd(e, ddof=sd_ddof), "rmse": rmse(e),
                    "steering_performance": _clean(perf), "performance_kind": performance,
                    "sd_ddof": sd_ddof},
        "fault_estimation": fe,
        "constraints": {"u_max_abs": float(np.max(np.abs(res.u))),
                        "du_max_abs": float(np.max(np.abs(res.du))),
                        "u_limit": res.u_limit, "du_limit": res.du_limit,
                        "qp_failures": res.qp_failures, "nonfinite_u": res.nonfinite_u},
        "settings": json.loads(json.dumps(res.settings, default=str)),
    }


def csv_text(res: RunResult) -> str:
    """The run as CSV text (columns :data:`CSV_COLUMNS`, SI units; empty cell = NaN)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = [getattr(res, c) for c in CSV_COLUMNS]
    names = list(CSV_COLUMNS)
    mimo = res.inputs is not None and res.outputs is not None and \
        (res.inputs.shape[1] > 1 or res.outputs.shape[1] > 1)
    if mimo:  # every input and output: u1…um, y1…yp
        names += [f"u{i + 1}" for i in range(res.inputs.shape[1])]
        names += [f"y{i + 1}" for i in range(res.outputs.shape[1])]
        cols += list(res.inputs.T) + list(res.outputs.T)
    w.writerow(names)
    for row in zip(*cols, strict=True):
        w.writerow(["" if not math.isfinite(v) else repr(float(v)) for v in row])
    return buf.getvalue()


def run_figure(res: RunResult, title: str | None = None) -> Any:
    """Thesis-style panels (Figs 5-2…5-11) as a matplotlib Figure: fault vs estimate, reference
    vs δ_f, u and Δu with their limits, self-aligning torque."""
    plt = pyplot()

    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    t = res.t
    est = [(res.fault_estimate, "--", "estimate f̂")] if res.has_estimate else []
    panels = (  # (axes, [(series, style, label)], y label, title)
        (ax[0, 0], [(res.fault, "-", "fault f"), *est], "fault [V]", "(a) fault estimation"),
        (ax[0, 1], [(res.reference, "-", "reference"),
                    (res.delta_f, "--", "front-wheel angle δ_f")], "angle [rad]",
         "(b) tracking"),
        (ax[1, 0], [(res.u, "-", "u")], "u [V]", "(c) control effort u and Δu (dotted: limits)"),
        (ax[1, 1], [(res.tau_a, "-", None)], "τ_a [N·m]", "(d) self-aligning torque"))
    for a, series, ylabel, ttl in panels:
        for y, style, label in series:
            a.plot(t, y, style, label=label)
        a.set_ylabel(ylabel)
        a.set_title(ttl)
        if a in (ax[0, 0], ax[0, 1]):  # the fault and tracking panels carry a legend
            a.legend(loc="best")
    for a in ax[1]:
        a.set_xlabel("t [s]")
    a2 = ax[1, 0].twinx()
    a2.plot(t, res.du, color="tab:orange", lw=0.8, label="Δu")
    for s in (1, -1):
        ax[1, 0].axhline(s * res.u_limit, color="k", lw=0.8, ls=":")
        a2.axhline(s * res.du_limit, color="tab:orange", lw=0.8, ls=":")
    a2.set_ylabel("Δu [V/sample]")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    s = res.settings
    fig.suptitle(title or f"{s.get('plant')} · {s.get('controller')} · scenario "
                          f"{s.get('scenario')} (§{s.get('section')}) · T = {s.get('T')} s")
    fig.tight_layout()
    return fig
