"""The thesis's controller comparisons, as functions the report calls.

* :func:`compare_operators` -- Fig 5-5 / 5-14: δ-MPC vs q-MPC vs classic MPC over sampling
  periods T (same gains for δ and q).
* :func:`table5_3` -- Table 5-3 (§5.5.3 B): minimax δ-MPC + FTC vs MPC vs PD under 5/15/25 %
  variation of A (true plant A → (1 + ρ)A by :func:`sbw_design.sim.faults.vary_A`; every
  controller is designed on the **nominal** model), scenario ``table5-3`` of §5.5
  (r = 0.2 rad, fault (5-131) f = 0.2 sin t for t ≥ 5, disturbance 0.05 sin t from t = 8 s,
  V = 12 m/s, no vehicle by default, see docs/simulation.md §3), Ny = 6, Nu = 2, MAE and
  sample SD (5-132) of e = r − δ_f [rad]. Our numbers beside the thesis's
  (:func:`sbw_design.thesis.load.table`).
* :func:`fig5_12` -- Fig 5-12 (§5.4.4 2)): SD (population form, as printed there) of the
  tracking error of the FTC δ-MPC (scheme 5.4) under fault f₃ against Ny and Nu.
* :func:`plot_table5_3`, :func:`plot_fig5_12` -- the figures (matplotlib Agg, atomic write).

Protocol, measured numbers and differences from the thesis: docs/simulation.md §8.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from mpc_qp.settings import MPCSettings
from sbw_design.control.controllers import required_theorem
from sbw_design.errors import InputError
from sbw_design.io import pyplot, save_figure
from sbw_design.sim.faults import scenario as make_scenario
from sbw_design.sim.metrics import mae, sd, tracking_error
from sbw_design.sim.run import design_gains, run_controller

__all__ = [
    "compare_operators",
    "TABLE5_3_METHODS",
    "table5_3",
    "table5_3_ordering",
    "fig5_12",
    "plot_table5_3",
    "plot_fig5_12",
]

#: controller name -> (thesis row label of Table 5-3, our reading)
TABLE5_3_METHODS: dict[str, tuple[str, str]] = {
    "minimax": ("δ-MPC", "minimax δ-MPC + FTC (Theorem 5.3 gains K, L, H; tightened QP)"),
    "classic-mpc": ("MPC", "nominal δ-MPC without fault information (the text's "
                           "'nominal MPC')"),
    "q-mpc": ("MPC", "shift-operator MPC + FTC (scheme 5.4, Theorem 5.2 gains; the text's "
                     "'shift-operator MPC')"),
    "pd": ("PD", "PD u = k_p e + k_d δe (MPCSettings.kp, kd; thesis gains not printed)"),
}
_VAR_LABEL = {0.05: "5%", 0.15: "15%", 0.25: "25%"}


def compare_operators(plant: Any, scenario: str, Ts: tuple[float, ...], *, duration: float,
                      section: str = "5.4", scheme: str = "5.4",
                      gains: dict[float, dict[str, np.ndarray]] | None = None
                      ) -> list[dict[str, Any]]:
    """Fig 5-5: δ-MPC vs q-MPC vs classic MPC at each T (same gains for δ and q).

    ``gains``: T -> the gains of the scheme's theorem at T (designed with the repaired LMIs
    where not given). Rows: T, controller, the summary metrics, u_max_abs [V], qp_failures,
    delta_f_max_abs and reference_rms [rad] (whether the loop follows the driver at all)."""
    rows = []
    for T in Ts:
        th = required_theorem("delta-mpc", scheme)
        g = (gains or {}).get(T)
        if g is None and th:
            g = design_gains(th, plant, T)
        for ctrl in ("delta-mpc", "q-mpc", "classic-mpc"):
            r = run_controller(plant, ctrl, scenario, T=T, duration=duration, section=section,
                               scheme=scheme, gains=g)
            rows.append({"T": T, "controller": ctrl, **r.summary["metrics"],
                         "u_max_abs": r.summary["constraints"]["u_max_abs"],
                         "qp_failures": r.summary["constraints"]["qp_failures"],
                         "delta_f_max_abs": float(np.max(np.abs(r.result.delta_f))),
                         "reference_rms": float(np.sqrt(np.mean(
                             np.asarray(r.result.reference) ** 2)))})
    return rows


def _thesis_53(label: str, metric: str, variation: float) -> float | None:
    from sbw_design.thesis.load import table

    col = _VAR_LABEL.get(round(float(variation), 6))
    if col is None:
        return None
    return table("5-3").value(f"{label} / {metric}", col)


def table5_3(plant: Any, *, T: float = 0.01, duration: float = 10.0,
             variations: tuple[float, ...] = (0.05, 0.15, 0.25),
             controllers: tuple[str, ...] = ("minimax", "classic-mpc", "q-mpc", "pd"),
             settings: MPCSettings | None = None, mode: str = "dynamics",
             scenario_name: str = "table5-3", qp_solver: str = "daqp",
             gains: dict[str, dict[str, np.ndarray]] | None = None) -> list[dict[str, Any]]:
    """Table 5-3: MAE and sample SD (5-132) [rad] of e = r − δ_f per controller and variation.

    ``variations``: relative change ρ of A (A → (1 + ρ)A in the simulated plant only, mode
    ``"dynamics"`` (−b/J only for sbw2) or ``"all"``); the controllers' models and gains are
    the nominal plant's. ``settings``: MPC settings, default the thesis's Ny = 6, Nu = 2
    (§5.5.3 B(c)), λ = 1, |u| ≤ 2.5 V, |Δu| ≤ 0.2 V. ``gains``: theorem ("5.2", "5.3") ->
    gain dict, designed on the nominal plant at T (repaired LMIs) when not given.
    One row per (variation, controller) with our ``mae``, ``sd`` beside ``thesis_mae``,
    ``thesis_sd`` (None where the thesis has no column), plus rmse, constraint and setting
    fields.
    """
    s = settings or MPCSettings(Ny=6, Nu=2)
    for c in controllers:
        if c not in TABLE5_3_METHODS:
            raise InputError("controllers", f"unknown Table 5-3 method {c!r}; known: "
                                            f"{', '.join(TABLE5_3_METHODS)}")
    gains = dict(gains or {})
    for c in controllers:
        th = required_theorem(c, "5.4")
        if th is not None and th not in gains:
            gains[th] = design_gains(th, plant, T)
    rows: list[dict[str, Any]] = []
    for var in variations:
        sc = make_scenario(scenario_name, "5.5", a_variation=var, a_variation_mode=mode)
        for c in controllers:
            th = required_theorem(c, "5.4")
            run = run_controller(plant, c, sc, T=T, duration=duration, section="5.5",
                                 scheme="5.4", gains=gains.get(th) if th else None,
                                 settings=s, qp_solver=qp_solver)
            res = run.result
            e = tracking_error(res.delta_f, res.reference)
            label, reading = TABLE5_3_METHODS[c]
            cons = run.summary["constraints"]
            rows.append({
                "variation": float(var), "mode": mode, "method": label, "controller": c,
                "reading": reading, "mae": mae(e), "sd": sd(e, ddof=1),
                "thesis_mae": _thesis_53(label, "MAE", var),
                "thesis_sd": _thesis_53(label, "SD", var),
                "rmse": run.summary["metrics"]["rmse"],
                "final_error": float(abs(e[-1])),
                "u_max_abs": cons["u_max_abs"], "du_max_abs": cons["du_max_abs"],
                "qp_failures": cons["qp_failures"], "Ny": s.Ny, "Nu": s.Nu, "T": T,
                "duration": duration, "scenario": scenario_name})
    return rows


def table5_3_ordering(rows: list[dict[str, Any]], *, mpc: str = "classic-mpc",
                      metrics: tuple[str, ...] = ("mae", "sd")) -> list[dict[str, Any]]:
    """The thesis's claim per variation and metric: δ-MPC (minimax) < MPC (``mpc``) < PD.

    Returns one entry per (variation, metric) with the three values and the booleans
    ``delta_lt_mpc``, ``mpc_lt_pd``, ``holds`` (both).
    """
    out = []
    for var in sorted({r["variation"] for r in rows}):
        by = {r["controller"]: r for r in rows if r["variation"] == var}
        missing = {"minimax", mpc, "pd"} - set(by)
        if missing:
            raise InputError("rows", f"no {sorted(missing)[0]!r} row at variation {var}")
        for m in metrics:
            d, q, p = by["minimax"][m], by[mpc][m], by["pd"][m]
            out.append({"variation": var, "metric": m, "mpc": mpc, "delta": d, "MPC": q,
                        "PD": p, "delta_lt_mpc": d < q, "mpc_lt_pd": q < p,
                        "holds": d < q < p})
    return out


def fig5_12(plant: Any, *, T: float = 0.01, duration: float = 10.0,
            Ny_values: tuple[int, ...] = (5, 10, 20, 40),
            Nu_values: tuple[int, ...] = (1, 2, 4),
            scenario_name: str = "f3", section: str = "5.4", controller: str = "delta-mpc",
            scheme: str = "5.4", ddof: int = 0, base: MPCSettings | None = None,
            gains: dict[str, np.ndarray] | None = None,
            qp_solver: str = "daqp") -> list[dict[str, Any]]:
    """Fig 5-12: SD [rad] of the tracking error e = r − δ_f against Ny and Nu.

    Every pair (Ny, Nu) of the grid with Nu ≤ Ny, one closed-loop run each (same gains, designed
    once on the nominal plant at T). ``ddof = 0``: the population SD printed for Fig 5-12
   . ``base``: the other MPC settings (default λ = 1, thesis limits).
    Rows: Ny, Nu, sd, mae, rmse, u_max_abs, du_max_abs, qp_failures.
    """
    b = base or MPCSettings()
    th = required_theorem(controller, scheme)
    g = gains if gains is not None else (design_gains(th, plant, T) if th else None)
    rows = []
    for Ny in Ny_values:
        for Nu in Nu_values:
            if Nu > Ny:
                continue
            s = replace(b, Ny=int(Ny), Nu=int(Nu))
            run = run_controller(plant, controller, scenario_name, T=T, duration=duration,
                                 section=section, scheme=scheme, gains=g, settings=s,
                                 qp_solver=qp_solver)
            e = tracking_error(run.result.delta_f, run.result.reference)
            cons = run.summary["constraints"]
            rows.append({"Ny": int(Ny), "Nu": int(Nu), "sd": sd(e, ddof=ddof), "mae": mae(e),
                         "rmse": run.summary["metrics"]["rmse"], "ddof": ddof,
                         "u_max_abs": cons["u_max_abs"], "du_max_abs": cons["du_max_abs"],
                         "qp_failures": cons["qp_failures"], "T": T, "controller": controller,
                         "scheme": scheme, "scenario": scenario_name, "section": section})
    return rows


def plot_table5_3(rows: list[dict[str, Any]], path: str | Path,
                  title: str | None = None) -> Path:
    """Grouped bars (log scale): MAE and SD per method and variation, ours beside the thesis's."""
    plt = pyplot()

    if not rows:
        raise InputError("rows", "no Table 5-3 rows to plot")
    vars_ = sorted({r["variation"] for r in rows})
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    width = 0.8 / (2 * len(vars_))
    cmap = plt.get_cmap("tab10")
    for ax, metric in zip(axes, ("mae", "sd"), strict=True):
        for j, var in enumerate(vars_):
            by = {r["controller"]: r for r in rows if r["variation"] == var}
            x = np.arange(len(ctrls)) + (2 * j - len(vars_) + 0.5) * width
            ours = [by[c][metric] if c in by else math.nan for c in ctrls]
            th = [by[c][f"thesis_{metric}"] if c in by and by[c][f"thesis_{metric}"] is not None
                  else math.nan for c in ctrls]
            ax.bar(x, ours, width, color=cmap(j), label=f"ours {var:.0%}")
            ax.bar(x + width, th, width, color=cmap(j), alpha=0.4, hatch="//",
                   label=f"thesis {var:.0%}")
        ax.set_xticks(np.arange(len(ctrls)))
        ax.set_xticklabels([f"{TABLE5_3_METHODS[c][0]}\n({c})" for c in ctrls])
        ax.set_yscale("log")
        ax.set_ylabel(f"{'MAE' if metric == 'mae' else 'SD (n − 1)'} [rad]")
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    r0 = rows[0]
    fig.suptitle(title or f"Table 5-3: ours vs thesis (Ny = {r0['Ny']}, Nu = {r0['Nu']}, "
                          f"T = {r0['T']:g} s, A variation mode '{r0['mode']}')")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_fig5_12(rows: list[dict[str, Any]], path: str | Path,
                 title: str | None = None) -> Path:
    """SD vs Ny (one curve per Nu) and SD vs Nu (one curve per Ny)."""
    plt = pyplot()

    if not rows:
        raise InputError("rows", "no Fig 5-12 rows to plot")
    nys = sorted({r["Ny"] for r in rows})
    nus = sorted({r["Nu"] for r in rows})
    sd_of = {(r["Ny"], r["Nu"]): r["sd"] for r in rows}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for nu in nus:
        xs = [ny for ny in nys if (ny, nu) in sd_of]
        axes[0].plot(xs, [sd_of[(ny, nu)] for ny in xs], "o-", label=f"Nu = {nu}")
    for ny in nys:
        xs = [nu for nu in nus if (ny, nu) in sd_of]
        axes[1].plot(xs, [sd_of[(ny, nu)] for nu in xs], "s-", label=f"Ny = {ny}")
    axes[0].set_xlabel("prediction horizon Ny")
    axes[1].set_xlabel("control horizon Nu")
    for a in axes:
        a.set_ylabel(f"SD of tracking error (ddof = {rows[0]['ddof']}) [rad]")
        a.set_yscale("log")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    r0 = rows[0]
    fig.suptitle(title or f"Fig 5-12: {r0['controller']} (scheme {r0['scheme']}), scenario "
                          f"{r0['scenario']} (§{r0['section']}), T = {r0['T']:g} s")
    fig.tight_layout()
    return save_figure(fig, path)
