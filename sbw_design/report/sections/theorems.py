"""Report sections for Theorems 5.1, 5.2 and 5.3 (thesis §5.3, §5.4, §5.5).

One section per theorem: the printed form (solved, or the structural proof of infeasibility),
the repaired form on sbw2 (and sbw6 in the full run) at every sampling period with the
solver-independent certificate, δ-plane poles of the error dynamics (5-3)/(5-40)/(5-87) with the
stability circle |1 + Tγ| = 1, frequency responses of the designed loops (python-control), and
the thesis's reported gains with what ``verify`` says about them.

The repaired designs come from the shared ``designs:<theorem>`` task
(:mod:`sbw_design.report.shared`); :func:`compute` turns them into data, :func:`render` into
blocks.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np

from sbw_design.report.checks import Check, outcome
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Figure, Para, Table
from sbw_design.report.shared import design_key
from sbw_design.report.theorems import (
    ERROR_EQ,
    PRINTED_EXPECTED_INFEASIBLE,
    TITLES,
    error_matrix,
    fault_estimator_ss,
    loop_gain_ss,
)

__all__ = ["TITLES", "compute", "render", "parts"]


def _g(x: float | None) -> str:
    return "nan" if x is None else f"{x:.4g}"



def _plants_and_Ts(quick: bool) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """The theorem sections' grid (a subset of the shared design grid)."""
    plants = ("sbw2",) if quick else ("sbw2", "sbw6")
    Ts = (0.01, 0.001) if quick else (0.1, 0.01, 0.001, 1e-4)
    return plants, Ts


def _printed(theorem: str, where: str) -> tuple[dict[str, str], Check]:
    """The printed form at T = 0.01 s on sbw2: solved, or its structural diagnostic."""
    from sbw_design.design.synth import DesignInfeasible, synthesize
    from sbw_design.model.plant import builtin

    try:
        synthesize(builtin("sbw2"), theorem, "printed", 0.01)
        printed = ("solved", "the printed LMI was solved: no structural infeasibility found")
        proven = False
    except DesignInfeasible as exc:
        printed = ("infeasible", str(exc))
        proven = "infeasible" in str(exc).lower()
    check = outcome(
        f"printed Theorem {theorem} is proven infeasible with a diagnostic naming the block and "
        "equation", "structural check before any solve (sbw-design synth --form printed)",
        proven and PRINTED_EXPECTED_INFEASIBLE[theorem], where, printed[1][:160])
    return {"outcome": printed[0], "diagnostic": printed[1]}, check


def _repaired(theorem: str, d: Any, pname: str, T: float, where: str
              ) -> tuple[dict[str, Any], Check, np.ndarray | None]:
    """One shared design as data, its certificate check and its error eigenvalues."""
    from sbw_design.design.synth import default_decay
    from sbw_design.model.delta import c2delta
    from sbw_design.model.plant import builtin

    claim = f"repaired Theorem {theorem} certified on {pname} at T = {T:g}"
    if isinstance(d, str):  # the shared design failed: shown as a failed check
        return ({"holds": False, "error": d, "decay": default_decay(T)},
                outcome(claim, "solve + numpy re-check", False, where, d[:160]), None)
    c = d.certificate
    m = c2delta(builtin(pname), T)
    lam = np.linalg.eigvals(error_matrix(theorem, m, d.gains))
    rho_indep = float(np.max(np.abs(1.0 + T * lam)))
    status = ",".join(sorted({s.status for s in d.solver}))
    row = {"holds": bool(c.holds), "status": status, "decay": default_decay(T),
           "spectral_radius": c.spectral_radius, "spectral_radius_independent": rho_indep,
           "margins": c.margins, "solve_time": d.solve_time,
           "gain_norms": {k: float(np.linalg.norm(v)) for k, v in d.gains.items()},
           "gains": {k: np.asarray(v).tolist() for k, v in d.gains.items()}}
    check = outcome(claim, "numpy re-check: LMI eigenvalues at the recovered point and "
                           "ρ(I + T·A_err) < 1; ρ recomputed here from np.linalg.eigvals agrees",
                    bool(c.holds) and abs(rho_indep - c.spectral_radius) < 1e-9 and rho_indep < 1,
                    where, f"ρ = {c.spectral_radius:.6f}, solver status {status}")
    return row, check, lam


def _frequency(theorem: str, d: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """Fault-estimator and loop-gain figures at T = 0.01 s (sbw2): (numbers, figure data)."""
    import control

    from sbw_design.model.delta import c2delta
    from sbw_design.model.plant import builtin

    m, g = c2delta(builtin("sbw2"), 0.01), d.gains
    w = np.logspace(-1, np.log10(np.pi / m.T), 300)
    est = fault_estimator_ss(theorem, m, g)
    mag = np.abs(np.asarray(control.frequency_response(est, w).complex).ravel())
    dc = float(np.abs(control.dcgain(est)))
    bw_idx = np.nonzero(mag < mag[0] / np.sqrt(2))[0]
    fr = {"fault_estimator_dc_gain": dc,
          "fault_estimator_bandwidth_rad_s": float(w[bw_idx[0]]) if bw_idx.size else float("nan")}
    fig = {"kind": "frequency", "w": w.tolist(), "estimator_db": (20 * np.log10(mag)).tolist(),
           "loop_db": None}
    if theorem != "5.1":
        lg = loop_gain_ss(m, g["K"])
        _, pm, _, _, wgc, _ = control.stability_margins(lg, returnall=False)
        Lw = np.asarray(control.frequency_response(lg, w).complex).ravel()
        fr.update({"loop_sensitivity_peak": float(np.max(np.abs(1.0 / (1.0 + Lw)))),
                   "loop_phase_margin_deg": float(pm), "loop_crossover_rad_s": float(wgc)})
        fig["loop_db"] = (20 * np.log10(np.abs(Lw))).tolist()
    return fr, fig


def _thesis_gains(theorem: str, where: str) -> tuple[list[dict[str, Any]], list[Check]]:
    """The thesis's reported gains under our certificate."""
    from sbw_design.model.delta import c2delta
    from sbw_design.model.plant import builtin
    from sbw_design.thesis.load import all_reported_gains

    rows, checks = [], []
    for rg in (r for r in all_reported_gains() if r.theorem == theorem):
        pname = "sbw2" if rg.n_states == 2 else "sbw6"
        m = c2delta(builtin(pname), rg.T)
        lam = np.linalg.eigvals(error_matrix(theorem, m, rg.gains))
        rho = float(np.max(np.abs(1 + rg.T * lam)))
        rows.append({"T": rg.T, "plant": pname, "spectral_radius": rho, "delta_stable": rho < 1})
        if pname == "sbw2":
            checks.append(outcome(
                f"the thesis's reported Theorem {theorem} gains (T = {rg.T:g}) are checked by "
                "verify on the thesis plant and rejected (not δ-stable)",
                "ρ(I + T·A_err) from the thesis gains", rho >= 1, where, f"ρ = {rho:.4f}"))
    return rows, checks


def compute(ctx: Context, inputs: Mapping[str, Any], *, theorem: str) -> Computed:
    """One theorem: printed form, repaired designs, poles, frequency responses, thesis gains."""
    sid = "thm" + theorem.replace(".", "")
    where = f"#{sid}"
    plants, Ts = _plants_and_Ts(ctx.quick)
    shared = inputs[f"designs:{theorem}"]
    data: dict[str, Any] = {}
    data["printed"], check = _printed(theorem, where)
    checks, res, poles = [check], {}, []
    for pname in plants:
        for T in Ts:
            key = design_key(pname, T)
            res[key], check, lam = _repaired(theorem, shared[key], pname, T, where)
            checks.append(check)
            if pname == "sbw2" and lam is not None:
                poles.append({"T": T, "re": lam.real.tolist(), "im": lam.imag.tolist()})
    data["repaired"] = res
    figures = {}
    if poles:
        figures[f"poles_{sid}.png"] = {"kind": "poles", "theorem": theorem, "panels": poles}
    d01 = shared.get(design_key("sbw2", 0.01))
    if d01 is not None and not isinstance(d01, str):
        fr, figures[f"freq_{sid}.png"] = _frequency(theorem, d01)
        data["frequency_response_T0.01"] = fr
        if theorem != "5.1":
            dc = fr["fault_estimator_dc_gain"]
            checks.append(outcome(
                f"Theorem {theorem} fault estimator is unbiased for a constant fault",
                "DC gain of f → f̂ (python-control dcgain) = 1", abs(dc - 1) < 1e-6, where,
                f"DC gain {dc:.6g}"))
    rows, thesis_checks = _thesis_gains(theorem, where)
    if rows:
        data["thesis_gains"] = rows
    data["figures"] = sorted(figures)
    return Computed(data, tuple(checks + thesis_checks), figures)


def _design_rows(data: Mapping[str, Any]) -> tuple[tuple[str, ...], ...]:
    rows = []
    for key, r in data["repaired"].items():
        pname, T = key.split("@")
        if "error" in r:
            rows.append((pname, T, _g(r["decay"]), "-", "FAIL", "-", "-", "-", r["error"][:120]))
            continue
        margins = r["margins"].values()
        norms = "; ".join(f"‖{k}‖={v:.3g}" for k, v in r["gain_norms"].items())
        rows.append((pname, T, _g(r["decay"]), r["status"], "PASS" if r["holds"] else "FAIL",
                     f"{r['spectral_radius']:.6f}",
                     _g(min(margins)) if margins else "nan", _g(r["solve_time"]), norms))
    return tuple(rows)


def _frequency_para(theorem: str, fr: Mapping[str, Any]) -> Para:
    text = (f"Fault estimator: DC gain |f̂/f| = {fr['fault_estimator_dc_gain']:.4g}, −3 dB "
            f"bandwidth {fr['fault_estimator_bandwidth_rad_s']:.3g} rad/s")
    if theorem != "5.1":
        text += (f"; state-feedback loop: sensitivity peak M_s = "
                 f"{fr['loop_sensitivity_peak']:.3g}, phase margin "
                 f"{fr['loop_phase_margin_deg']:.3g}°, crossover "
                 f"{fr['loop_crossover_rad_s']:.3g} rad/s.")
    else:
        text += (". With θ < 0 the Theorem 5.1 estimator is biased at DC (δf̂ = θf̂ − Γe has a "
                 "leak), as the thesis's structure implies.")
    return Para(text)


def render(data: Mapping[str, Any], *, theorem: str) -> list[Block]:
    """Printed form, design table, pole and frequency figures, thesis gains."""
    sid = "thm" + theorem.replace(".", "")
    pr = data["printed"]
    out: list[Block] = [Para(
        f"Printed form at T = 0.01 s on sbw2 (thesis values of the free parameters): "
        f"**{pr['outcome']}**. Diagnostic: {pr['diagnostic']}"), Para(
        f"Repaired form (ours, docs/lmi.md): a true LMI keeping the thesis's error dynamics "
        f"{ERROR_EQ[theorem]}; decay rate α = min(30, 0.5/T) 1/s, certified as |1 + Tλ|² ≤ "
        "1 − αT for every error eigenvalue λ. The certificate is recomputed in numpy from the "
        "gains alone (lmi/certificate.py), independent of the solver's claim."),
        Table(("plant", "T [s]", "α [1/s]", "solver status", "certificate", "ρ(I+T·A_err)",
               "min margin", "solve [s]", "gain norms"), _design_rows(data),
              caption=f"Repaired Theorem {theorem} designs")]
    if f"poles_{sid}.png" in data["figures"]:
        out.append(Figure(f"poles_{sid}.png",
                          f"δ-plane poles of the repaired Theorem {theorem} error dynamics "
                          f"{ERROR_EQ[theorem]} on sbw2; stable inside the circle"))
    if f"freq_{sid}.png" in data["figures"]:
        out.append(Figure(f"freq_{sid}.png", "Frequency responses of the designed loops at "
                                             "T = 0.01 s (python-control, discrete time up to "
                                             "the Nyquist frequency)"))
        out.append(_frequency_para(theorem, data["frequency_response_T0.01"]))
    rows = data.get("thesis_gains", [])
    if rows:
        out.append(Table(
            ("T [s]", "plant", "ρ(I+T·A_err)", "δ-stable", "meaning"),
            tuple((f"{r['T']:g}", r["plant"], f"{r['spectral_radius']:.4f}",
                   "yes" if r["delta_stable"] else "no",
                   "thesis plant (3-10)" if r["plant"] == "sbw2" else
                   "our sbw6, not the thesis's unpublished 6-state plant: not evidence about "
                   "the thesis's design") for r in rows),
            caption=f"The thesis's reported Theorem {theorem} gains under our certificate"))
    return out


def parts(theorem: str) -> tuple[Task, ...]:
    """The section's one part: it needs the theorem's shared designs."""
    sid = "thm" + theorem.replace(".", "")
    return (Task(sid, partial(compute, theorem=theorem), (f"designs:{theorem}",), weight=0.1),)
