"""Section: closed-loop simulation — Fig 5-5 (δ-MPC vs q-MPC vs classic MPC over T), the §5.5
minimax runs, and one thesis-style figure per fault scenario."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sbw_design.report.checks import Check, outcome
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Figure, Para, Table
from sbw_design.report.figures import series
from sbw_design.report.shared import gains_of

ID = "closed-loop"
TITLE = "Closed-loop simulation: FTC δ-MPC, q-MPC, classic MPC"
WHERE = "#closed-loop"
DURATION = 10.0
RUN_SIGNALS = ("t", "fault", "fault_estimate", "reference", "delta_f", "u", "du", "tau_a")


def _g(x: float) -> str:
    return f"{x:.4g}"


def _Ts(quick: bool) -> tuple[float, ...]:
    return (0.01, 0.1) if quick else (0.001, 0.01, 0.1)


def _scenarios(quick: bool) -> tuple[str, ...]:
    return ("f1", "f3") if quick else ("f1", "f2", "f3", "f4", "f5")


def _gains(controller: str, inputs: Mapping[str, Any], T: float) -> dict[str, np.ndarray] | None:
    """The shared gains a controller needs at T (None for pd)."""
    from sbw_design.control.controllers import required_theorem

    th = required_theorem(controller, "5.4")
    return None if th is None else gains_of(inputs, th, T)


def compute_fig5_5(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Scenario f1 at every T: δ-MPC, q-MPC (same gains) and classic MPC."""
    from sbw_design.model.plant import builtin
    from sbw_design.studies.comparisons import compare_operators

    p = builtin("sbw2")
    Ts = _Ts(ctx.quick)
    rows = compare_operators(p, "f1", Ts, duration=DURATION,
                             gains={T: gains_of(inputs, "5.2", T) for T in Ts})
    data: dict[str, Any] = {"fig5_5": rows}
    if 0.1 in Ts:  # what the T = 0.1 runs actually do (measured here, not assumed)
        data["T0.1_tracking"] = [(r["controller"], r["delta_f_max_abs"], r["reference_rms"],
                                  r["u_max_abs"]) for r in rows
                                 if r["T"] == 0.1 and r["controller"] != "q-mpc"]
        prm = {q.name: q.value for q in p.params}
        data["friction"] = {"F_c": prm["F_c"], "H": prm["H"]}
    checks: list[Check] = []
    for T in Ts:
        by = {r["controller"]: r for r in rows if r["T"] == T}
        ftc, cls = by["delta-mpc"]["rmse"], by["classic-mpc"]["rmse"]
        checks.append(outcome(f"FTC δ-MPC beats classic MPC on fault f1 at T = {T:g}",
                              "closed-loop RMSE", ftc < cls, WHERE, f"{ftc:.4g} vs {cls:.4g}"))
        checks.append(outcome(f"δ-MPC and q-MPC closed loops coincide at T = {T:g}",
                              "|RMSE_δ − RMSE_q|",
                              abs(by["delta-mpc"]["rmse"] - by["q-mpc"]["rmse"]) < 1e-6, WHERE))
    fig = {"kind": "rmse_vs_T", "rows": [{k: r[k] for k in ("T", "controller", "rmse")}
                                         for r in rows]}
    return Computed(data, tuple(checks), {"fig5_5.png": fig})


def compute_minimax(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """§5.5 faults f2, f4 (V = 12 m/s): minimax FTC vs §5.4 δ-MPC vs classic MPC."""
    from sbw_design.model.plant import builtin
    from sbw_design.sim.run import run_controller

    p = builtin("sbw2")
    rows, res, checks = [], {}, []
    for scen in ("f2", "f4"):
        for ctrl in ("minimax", "delta-mpc", "classic-mpc"):
            run = run_controller(p, ctrl, scen, T=0.01, duration=DURATION, section="5.5",
                                 gains=_gains(ctrl, inputs, 0.01))
            mt = run.summary["metrics"]
            res[f"{ctrl}/{scen}"] = {"rmse": mt["rmse"], "mae": mt["mae"], "sd": mt["sd"]}
            rows.append({"scenario": scen, "controller": ctrl, **res[f"{ctrl}/{scen}"],
                         "qp_failures": run.summary["constraints"]["qp_failures"]})
        mm, cl = res[f"minimax/{scen}"]["rmse"], res[f"classic-mpc/{scen}"]["rmse"]
        checks.append(outcome(f"§5.5 minimax FTC beats classic MPC on fault {scen}",
                              "closed-loop RMSE, T = 0.01 s, V = 12 m/s", mm < cl, WHERE,
                              f"{mm:.4g} vs {cl:.4g}"))
    return Computed({"section_5_5": res, "section_5_5_rows": rows}, tuple(checks))


def compute_runs(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """One FTC δ-MPC run per scenario at T = 0.01 s: constraints and the figure's signals."""
    from sbw_design.model.plant import builtin
    from sbw_design.sim.run import run_controller

    p = builtin("sbw2")
    runs, checks, figs = {}, [], {}
    for scen in _scenarios(ctx.quick):
        run = run_controller(p, "delta-mpc", scen, T=0.01, duration=DURATION,
                             gains=gains_of(inputs, "5.2", 0.01))
        c = run.summary["constraints"]
        runs[scen] = {"u_max_abs": c["u_max_abs"], "du_max_abs": c["du_max_abs"]}
        checks.append(outcome(f"input constraints hold at every step ({scen})",
                              "max |u| ≤ 2.5 V and max |Δu| ≤ 0.2 V over the run",
                              c["u_max_abs"] <= 2.5 + 1e-9 and c["du_max_abs"] <= 0.2 + 1e-9,
                              WHERE, f"{c['u_max_abs']:.3f} V, {c['du_max_abs']:.3f} V"))
        r = run.result
        figs[f"run_{scen}.png"] = {
            "kind": "run", "title": f"FTC δ-MPC (scheme 5.4), {scen}, T = 0.01 s",
            "u_limit": r.u_limit, "du_limit": r.du_limit,
            **{k: series(getattr(r, k)) for k in RUN_SIGNALS}}
    return Computed({"runs": runs}, tuple(checks), figs)


def _t01_para(data: Mapping[str, Any]) -> Para:
    coarse, fr = data["T0.1_tracking"], data["friction"]
    return Para(
        "At T = 0.1 s no controller tracks: "
        + "; ".join(f"{c}: max |δ_f| = {d:.2g} rad, max |u| = {u:.2g} V (motor torque "
                    f"H·u ≤ {fr['H'] * u:.2g} N·m)" for c, d, _, u in coarse)
        + f", against a reference of RMS {coarse[0][2]:.3g} rad and a Coulomb friction of "
          f"{fr['F_c']:g} N·m. Both RMSEs are therefore close to the reference's own RMS, and "
          "the FTC-vs-classic check at T = 0.1 s compares two loops that do not follow the "
          "driver; its failure says nothing about fault tolerance.")


def render(data: Mapping[str, Any]) -> list[Block]:
    """Fig 5-5 table and figure, the §5.5 table, one figure per scenario."""
    rows = data["fig5_5"]
    out: list[Block] = [Para(
        "Scenario §5.4 f1 (thesis fault definitions, docs/simulation.md), 10 s, driver torque "
        "16 sin(t) N·m, V = 20 m/s, gains from the repaired Theorem 5.2 at each T. The thesis's "
        "T = 1 s case is omitted: Ny·T = 20 s exceeds the run.")]
    if "T0.1_tracking" in data:
        out.append(_t01_para(data))
    out += [Table(("T [s]", "controller", "RMSE [rad]", "MAE [rad]", "SD [rad]", "max|u| [V]",
                   "QP failures"),
                  tuple((f"{r['T']:g}", r["controller"], _g(r["rmse"]), _g(r["mae"]),
                         _g(r["sd"]), _g(r["u_max_abs"]), str(r["qp_failures"])) for r in rows),
                  caption="Fig 5-5 comparison (ours)"),
            Figure("fig5_5.png", "Tracking RMSE vs sampling period (scenario f1, §5.4)"),
            Para("§5.5 scenarios (V = 12 m/s): the minimax controller is the Theorem 5.3 "
                 "non-fragile observer + FTC law with the tightened minimax QP (equal to the "
                 "nominal QP with input-only limits; see the MPC section for how close its move "
                 "is to the exact min-max optimum); 'delta-mpc' is the §5.4 design with Theorem "
                 "5.2 gains."),
            Table(("scenario", "controller", "RMSE [rad]", "MAE [rad]", "SD [rad]",
                   "QP failures"),
                  tuple((r["scenario"], r["controller"], _g(r["rmse"]), _g(r["mae"]),
                         _g(r["sd"]), str(r["qp_failures"])) for r in data["section_5_5_rows"]),
                  caption="§5.5 faults, T = 0.01 s (ours; the thesis shows figures only)")]
    out += [Figure(f"run_{s}.png", f"Scenario {s}: fault vs estimate, reference vs front-wheel "
                                   "angle, u and Δu with limits, aligning torque")
            for s in data["runs"]]
    return out


PARTS = (Task("closed-loop:fig5-5", compute_fig5_5, ("designs:5.2",), weight=10.0),
         Task("closed-loop:5.5", compute_minimax, ("designs:5.2", "designs:5.3"), weight=3.0),
         Task("closed-loop:runs", compute_runs, ("designs:5.2",), weight=2.5))
