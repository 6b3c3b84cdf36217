"""Benchmark cases of benchmarks/run.py: the Theorem 5.2 LMI design and the closed-loop
simulation."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.common import (
    T_LMI,
    Result,
    Sizes,
    _median_time,
    _plant,
    _ratio,
)


def case_lmi(sz: Sizes) -> list[Result]:
    from sbw_design.design.synth import DesignOptions, sweep, synthesize

    plant = _plant()
    designs: dict[str, Any] = {}

    def one(solver: str) -> Callable[[], None]:
        def f() -> None:
            designs[solver] = synthesize(plant, "5.2", "repaired", T_LMI,
                                         DesignOptions(solver=solver))
        return f

    t_cl, ts_cl = _median_time(one("clarabel"), sz.repeats)
    t_scs, ts_scs = _median_time(one("scs"), sz.repeats)
    cc, cs = designs["clarabel"].certificate, designs["scs"].certificate

    def lmi_min(c: Any) -> float:
        v = [m for k, m in c.margins.items() if k.startswith("lmi:")]
        return float(min(v)) if v else float("nan")

    # tight = little slack: both certificates hold and ours satisfies the assembled LMIs closer
    # to their boundary (the optimum of the same problem) than SCS's solution does
    tighter = bool(cc.holds and cs.holds and lmi_min(cc) <= lmi_min(cs))
    faster = t_cl < t_scs
    res = [Result(
        "lmi_theorem52", t_cl, "SCS (same CVXPY problem)", t_scs, "s", _ratio(t_scs, t_cl),
        "faster than SCS with a tighter certificate; < 0.2 s",
        bool(faster and tighter and t_cl < 0.2),
        "sbw_design.design.synth.synthesize(sbw2, '5.2', 'repaired', T=0.01): "
        "both LMIs built in CVXPY, "
        "compiled, solved (Clarabel vs SCS, project tolerances) + numpy certificate",
        {"times_clarabel_s": ts_cl, "times_scs_s": ts_scs,
         "certificate_clarabel": {"holds": cc.holds, "spectral_radius": cc.spectral_radius,
                                  "margins": cc.margins},
         "certificate_scs": {"holds": cs.holds, "spectral_radius": cs.spectral_radius,
                             "margins": cs.margins},
         "tighter": tighter,
         "tighter_definition": "both certificates hold and ours has less slack: its worst LMI "
                               "margin (−max eig of the assembled LMIs at the recovered gains) "
                               "≤ SCS's. SCS needs a 100× larger strictness margin (1e-4 vs "
                               "1e-6, ≥ 10× its tolerance), so its LMIs hold with more slack; "
                               "compare the stability margins (1 − ρ) too",
         "worst_lmi_margin": {"clarabel": lmi_min(cc), "scs": lmi_min(cs)},
         "faster": faster, "under_0.2s": t_cl < 0.2})]

    Ts = [float(x) for x in np.logspace(-1, -4, sz.sweep_points)]
    rows: dict[str, Any] = {}

    def reuse() -> None:
        rows["reuse"] = sweep(plant, "5.2", "repaired", Ts)

    def rebuild() -> None:
        rows["rebuild"] = [synthesize(plant, "5.2", "repaired", T) for T in Ts]

    t_re, ts_re = _median_time(reuse, max(1, sz.repeats // 2))
    t_rb, ts_rb = _median_time(rebuild, max(1, sz.repeats // 2))
    n_ok = sum(1 for r in rows["reuse"] if r.get("holds"))
    n_ok_rb = sum(1 for d in rows["rebuild"] if d.certificate.holds)
    res.append(Result(
        "lmi_theorem52_sweep", t_re, "rebuild CVXPY problem per T", t_rb, "s",
        _ratio(t_rb, t_re),
        f"{sz.sweep_points}-point sweep < 3 s (stated for 20 points) and faster "
        "than rebuilding",
        bool(t_re < 3.0 and t_re < t_rb and n_ok == len(Ts)),
        f"sbw_design.design.synth.sweep over {len(Ts)} log-spaced T in [1e-4, 0.1] s (Parameters "
        "updated, problems compiled once) vs synthesize() per T (Clarabel both)",
        {"T": Ts, "certified_reuse": n_ok, "certified_rebuild": n_ok_rb,
         "times_reuse_s": ts_re, "times_rebuild_s": ts_rb}))
    return res


# --------------------------------------------------------------------------------- controller



class _CvxpyQPController:
    """The same Program with its QPSolve through a parametrised CVXPY problem + Clarabel.

    The problem is built and compiled once (p is a cp.Parameter); each step sets p and calls
    ``problem.solve(solver="CLARABEL")``. Everything else is :class:`FloatController`.
    """

    def __init__(self, program: Any) -> None:
        import cvxpy as cp

        from codegen.floateval import FloatController

        qp_holder = self

        class _FC(FloatController):
            def _qp_closure(self, op: Any):  # type: ignore[override]
                return qp_holder._closure(self, op)

        self._cp = cp
        self._probs: dict[int, Any] = {}
        self.fc = _FC(program)
        self._has_f = "fh" in program.state_names
        self._tau = "tau" in program.input_names
        self.fault_estimate: float | None = 0.0 if self._has_f else None

    def _closure(self, fc: Any, op: Any) -> Callable[[], None]:
        cp = self._cp
        qp = op.qp
        z = cp.Variable((qp.nz, 1))
        p = cp.Parameter((qp.np_, 1))
        H = 0.5 * (qp.H + qp.H.T)
        obj = 0.5 * cp.quad_form(z, cp.psd_wrap(H)) + cp.sum(cp.multiply(qp.F @ p, z))
        prob = cp.Problem(cp.Minimize(obj), [qp.A_in @ z <= qp.b0 + qp.S @ p])
        vals, ps, w = fc._vals, fc._slot[op.p], fc._slot[op.out]
        hs = fc._slot[op.hold] if op.hold else None

        def f() -> None:
            p.value = np.asarray(vals[ps], dtype=float)
            try:
                prob.solve(solver="CLARABEL")
                ok = prob.status in ("optimal", "optimal_inaccurate") and z.value is not None
            except cp.error.SolverError:
                ok = False
            if ok:
                u = float(qp.u_from_z(z.value, p.value))
            else:
                fc.qp_failures += 1
                u = float(vals[hs][0, 0]) if hs is not None else 0.0
            vals[w] = np.array([[u]])
        return f

    @property
    def qp_failures(self) -> int:
        return self.fc.qp_failures

    def reset(self) -> None:
        self.fc.reset()
        self.fault_estimate = 0.0 if self._has_f else None

    def step(self, y: float, r: float, tau_a_meas: float = 0.0) -> float:
        args = (y, r, tau_a_meas) if self._tau else (y, r)
        u = float(self.fc.step(*args)[0, 0])
        if self._has_f:
            self.fault_estimate = float(self.fc.value("fh")[0, 0])
        return u


def case_simulate(sz: Sizes) -> list[Result]:
    from sbw_design.control.controllers import build_program
    from sbw_design.model.delta import c2delta
    from sbw_design.sim.closedloop import simulate_loop
    from sbw_design.sim.run import design_gains, run_controller

    T, dur, scen = 0.001, sz.sim_duration, "f1"
    plant = _plant()
    gains = design_gains("5.2", plant, T)
    runs: dict[str, Any] = {}

    def ours() -> None:
        runs["ours"] = run_controller(plant, "delta-mpc", scen, T=T, duration=dur, gains=gains)

    def peer() -> None:
        prog = build_program("delta-mpc", c2delta(plant, T), gains, scheme="5.4")
        runs["peer"] = simulate_loop(plant, _CvxpyQPController(prog), scen, T=T, duration=dur)

    t_o, ts_o = _median_time(ours, sz.repeats)
    t_p, ts_p = _median_time(peer, sz.sim_peer_repeats)
    du = float(np.max(np.abs(runs["ours"].result.u - runs["peer"].u)))
    steps = int(round(dur / T))
    return [Result(
        f"simulate_{dur:g}s_T0.001", t_o, "same loop, QP via CVXPY (compiled once) + Clarabel",
        t_p, "s", _ratio(t_p, t_o), "none stated (wall time only)", None,
        f"run_controller(sbw2, 'delta-mpc', scheme 5.4, scenario {scen}, T = 1 ms, {dur:g} s "
        f"= {steps} steps, gains designed beforehand): controller build + plant/vehicle "
        "integration + controller (DAQP via mpc_qp per step); peer: the same program, loop and "
        "plant with the QP solved per step by cp.Problem.solve(CLARABEL) on a Parameter p",
        {"steps": steps, "times_ours_s": ts_o, "times_peer_s": ts_p,
         "max_abs_u_difference": du,
         "qp_failures": {"ours": runs["ours"].result.qp_failures,
                         "peer": runs["peer"].qp_failures}})]


# --------------------------------------------------------------------------------- output


