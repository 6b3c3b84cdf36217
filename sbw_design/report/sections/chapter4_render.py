"""Render of the Chapter 4 section: stored data -> blocks (Tables 4-1 … 4-7 ours beside the
thesis's, why each failing ordering fails, and the Chapter 5 δ-FTC beside Chapter 4).

The thesis values are read from ``sbw_design/thesis/data/tables.toml`` here (never copied
into results.json); the check outcomes are recomputed from the stored data by the pure
functions of :mod:`.chapter4_checks`, so each explanation is printed exactly where its check
failed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sbw_design.io import pyplot
from sbw_design.report.doc import Block, Figure, Para, Table
from sbw_design.report.sections import chapter4_checks as chk

__all__ = ["render", "METHOD_LABELS", "plot_ch5"]

#: controller name -> label in the Chapter 5 vs Chapter 4 table and figure
METHOD_LABELS = {"delta-mpc": "δ-FTC (Ch. 5, §5.4)", "atskf-mpc": "FDI-MPC (§4.3)",
                 "ch4-mpc": "MPC without FDI (§4.3)", "smpc-qp": "SMPC, exact QP (§4.4)",
                 "smpc-cpso": "SMPC-CPSO (§4.4)"}


def _g(x: float | None) -> str:
    return "—" if x is None else f"{x:.3g}"


def _pair(ours: float, thesis: Any) -> str:
    if isinstance(thesis, tuple):
        return f"{ours:.3g} / {thesis[0]:g} ~ {thesis[1]:g}"
    return f"{ours:.3g} / {'—' if thesis is None else f'{thesis:g}'}"


def _protocol(plan: Mapping[str, Any]) -> Para:
    from sbw_design.sim.faults import fault

    amps = ", ".join(f"{a:g}" for a in plan["amplitudes"])
    return Para(
        "Protocol: sbw2 (shift model, ZOH) at T = 0.01 s with the project's vehicle, "
        "steering-wheel and driver models and Coulomb friction; §4.3 runs "
        f"{plan['duration_43']:g} s at driver torques {amps} sin t N·m, §4.4 runs "
        f"({fault('f1', '4.4').description}; 16 sin t N·m) {plan['duration_44']:g} s; swarm seeds "
        f"{', '.join(str(s) for s in plan['seeds'])}. Settings, readings and assumptions are "
        "those of docs/chapter4.md (thesis unit weights, λ = 1; Chapter 5's Np = 20, Nc = 4 "
        "for §4.3, which prints none). MAE and SD (population, 1/n) of e = r − δ_f [rad]; "
        "'var' is SD², printed because the thesis's 'SD' in Tables 4-1…4-3 reads like a "
        "variance (its MAE² is close to it); DPP = 100·RMS(δ_f)/RMS(r) after the onset (the "
        "thesis prints no formula). Each cell reads ours / thesis.")


def _mae_ratios(data: Mapping[str, Any]) -> tuple[float, float]:
    """(min, max) of thesis MAE / our MAE over every MAE cell of Tables 4-1 … 4-7."""
    from sbw_design.report.sections.chapter4 import SWARMS
    from sbw_design.studies.chapter4 import median_by_mae

    pairs = []
    for tid, rows in data["t43"].items():
        th = chk.thesis_43(tid)
        pairs += [(th[r["amplitude"]]["fdi" if r["controller"] == "atskf-mpc" else "conv"]["MAE"],
                   r["mae"]) for r in rows]
    sw = chk.thesis_swarms()
    pairs += [(sw[lab]["MAE"], median_by_mae([r for r in data["t44_runs"]
                                              if r["optimizer"] == o])["mae"])
              for lab, o in SWARMS.items()]
    for tid, key in (("4-5", "t45"), ("4-6", "t46")):
        th = chk.thesis_sweep(tid)
        pairs += [(th[(r["Np"], r["Nc"], r["particles"])]["MAE"], r["mae"]) for r in data[key]
                  if r["optimizer"] == "cpso"]
    t47 = chk.thesis_47()
    pairs += [(t47[m]["MAE"], data["t47"][k]["mae"])
              for m, k in (("MPC", "mpc"), ("SMPC", "smpc"), ("SMPC-CPSO", "smpc_cpso"))]
    ratios = [t / o for t, o in pairs]
    return min(ratios), max(ratios)


def _absolute(data: Mapping[str, Any]) -> Para:
    lo, hi = _mae_ratios(data)
    return Para(
        "The absolute numbers are not the thesis's and none is claimed as reproduced: the "
        "thesis does not print its driver and steering-wheel model, its vehicle model or its "
        "§4.3 horizons, weights and filter tuning, so our reference amplitudes and error levels "
        f"are our own: the thesis's MAEs are {lo:.2g} to {hi:.3g} times ours over Tables "
        "4-1…4-7. What is compared is the direction of each ordering the thesis claims; those "
        "are the checks.")


def _t43(tid: str, rows: list[dict[str, Any]]) -> Table:
    th = chk.thesis_43(tid)
    by = {(r["amplitude"], r["controller"]): r for r in rows}
    dpp = any(th[a]["fdi"]["DPP"] is not None for a in th)
    head = ["τ_d [N·m]", "FDI MAE", "FDI SD", "FDI var", "alarm [s]"]
    head += ["FDI DPP [%]"] if dpp else []
    head += ["no-FDI MAE", "no-FDI SD", "no-FDI var"] + (["no-FDI DPP [%]"] if dpp else [])
    out = []
    for a in sorted({r["amplitude"] for r in rows}):
        f, c, t = by[(a, "atskf-mpc")], by[(a, "ch4-mpc")], th[a]
        cells = [f"{a:g} sin t", _pair(f["mae"], t["fdi"]["MAE"]), _pair(f["sd"], t["fdi"]["SD"]),
                 _g(f["var"]), f"{_g(f['alarm'])} / {t['fdi']['time']:g}"]
        cells += [_pair(f["dpp"], t["fdi"]["DPP"])] if dpp else []
        cells += [_pair(c["mae"], t["conv"]["MAE"]), _pair(c["sd"], t["conv"]["SD"]), _g(c["var"])]
        cells += [_pair(c["dpp"], t["conv"]["DPP"])] if dpp else []
        out.append(tuple(cells))
    from sbw_design.thesis.load import table

    return Table(tuple(head), tuple(out), caption=f"Table {tid}: {table(tid).caption} "
                                                  "(ours / thesis; MPC without FDI: no alarm)")


def _why_43(data: Mapping[str, Any]) -> list[Block]:
    """Explanations of the §4.3 checks that failed, computed from the runs."""
    out: list[Block] = []
    for c in chk.checks_43(data["t43"], data["t43_free"]):
        if c.passed:
            continue
        tid = c.claim.split(":")[0].removeprefix("Table ")
        pairs = chk._pairs(data["t43"].get(tid, []))
        if " SD " in c.claim or " MAE " in c.claim:
            m = "sd" if " SD " in c.claim else "mae"
            rel = max(abs(f[m] - k[m]) / k[m] for f, k in pairs)
            th = chk.thesis_43(tid)
            th_rel = min(1 - th[f["amplitude"]]["fdi"][m.upper()] / th[f["amplitude"]]["conv"][
                m.upper()] for f, _ in pairs)
            out.append(Para(
                f"FAIL explained — {c.claim}: the two loops differ by at most {rel:.1e} "
                "(relative) "
                f"({c.detail}). Scenario 1's loss lasts 1 s and the one-step disturbance "
                "estimate d̂ (4-8) of the MPC without FDI absorbs most of it one sample late, "
                "so outside that second the two loops are the same controller; the FDI "
                "reconfiguration, raised a few samples after the onset, cannot change much "
                f"more. The thesis's FDI-MPC is at least {th_rel:.0%} lower; its conventional "
                "MPC is not described beyond 'without FDI', so how much of the lost "
                "effectiveness it compensates is unknown."))
        elif "alarm" in c.claim:
            out.append(Para(f"FAIL explained — {c.claim}: {c.detail}. Our hypothesis test uses "
                            "L = 20 samples and ε = 5 (the thesis prints neither), so its "
                            "delay is ours, not the thesis's."))
        elif "DPP" in c.claim:
            out.append(Para(f"FAIL explained — {c.claim}: {c.detail}. DPP compares amplitudes "
                            "only (RMS of δ_f against RMS of r), so a loop that lags the "
                            "reference but keeps its amplitude scores as high as one that "
                            "tracks; the MAE and SD checks are the tracking comparison."))
        elif "false alarm" in c.claim:
            out.append(Para(f"FAIL explained — {c.claim}: {c.detail}. Without a fault the "
                            "hypothesis statistic can still cross ε when the wheel sticks in "
                            "Coulomb friction, which looks like lost effectiveness (the "
                            "known-torque input of docs/chapter4.md §2 is meant to prevent "
                            "that)."))
        else:
            out.append(Para(f"FAIL — {c.claim}: {c.detail}. Not explained: this failure is new "
                            "in this version; see the tables."))
    return out


def _section_43(data: Mapping[str, Any]) -> list[Block]:
    out: list[Block] = [_t43(tid, rows) for tid, rows in data["t43"].items()]
    fr = data["t43_free"]
    out.append(Para(
        "Detection: our alarm comes "
        + "; ".join(f"Table {tid}: " + ", ".join(
            f"{r['alarm'] - r['onset']:.2f} s" for r in rows
            if r["controller"] == "atskf-mpc" and r["alarm"] is not None)
            for tid, rows in data["t43"].items())
        + " after the onset (the printed FDI times are in the tables). Fault-free runs: "
        + ", ".join(f"{r['amplitude']:g} sin t: {'no alarm' if r['alarm'] is None else 'ALARM'}"
                    for r in fr) + "."))
    return out + _why_43(data)


def _t44(data: Mapping[str, Any]) -> Table:
    from sbw_design.report.sections.chapter4 import SWARMS
    from sbw_design.studies.chapter4 import median_by_mae

    th, runs, qp = chk.thesis_swarms(), data["t44_runs"], data["t44_qp"]
    rows = []
    for lab, opt in SWARMS.items():
        rs = [r for r in runs if r["optimizer"] == opt]
        m = median_by_mae(rs)
        seeds = ", ".join(f"{r['mae']:.3g}" for r in sorted(rs, key=lambda r: r["seed"]))
        rows.append((lab, f"{m['mae']:.3g} ({seeds})", f"{m['sd']:.3g}",
                     f"{th[lab]['MAE']:g} / {th[lab]['SD']:g}", f"{m['median_rel_gap']:.1e}",
                     f"{m['p95_rel_gap']:.1e}", f"{1e3 * m['t_opt_median']:.2g}"))
    rows.append(("exact QP (same problem)", f"{qp['mae']:.3g}", f"{qp['sd']:.3g}", "—", "0", "0",
                 f"{1e3 * min(r['t_qp_median'] for r in runs):.2g}"))
    return Table(("optimiser", "MAE ours (per seed)", "SD ours", "MAE / SD thesis (D = 20)",
                  "median rel. cost gap", "95th pct rel. gap", "ms per sample"), tuple(rows),
                 caption="Table 4-4: the swarms at Np = 20, Nc = 4, 10 particles (median-MAE run "
                         "over the seeds; cost gap = (J_swarm − J_QP)/J_QP per sample; ms: "
                         "median wall time per sample in this run, machine load included; "
                         "benchmarks/chapter4.py measures it uncontended)")


def _t45(data: Mapping[str, Any]) -> Table:
    th = chk.thesis_sweep("4-5")
    cp = {(r["Np"], r["Nc"]): r for r in data["t45"] if r["optimizer"] == "cpso"}
    qp = {(r["Np"], r["Nc"]): r for r in data["t45"] if r["optimizer"] == "qp"}
    rows = []
    for key, r in cp.items():
        t = th[(*key, r["particles"])]
        rows.append((str(key[0]), str(key[1]),
                     f"{r['mae']:.3g} / {r['sd']:.3g} / {r['max_err']:.3g}",
                     f"{t['MAE']:g} / {t['SD']:g} / {t['Max error']:g}",
                     f"{qp[key]['mae']:.3g} / {qp[key]['sd']:.3g}" if key in qp else "—"))
    return Table(("Np", "Nc", "SMPC-CPSO MAE / SD / max ours", "MAE / SD / max thesis",
                  "exact QP MAE / SD ours"), tuple(rows),
                 caption="Table 4-5: prediction and control horizons (10 particles, seed 0)")


def _t46(data: Mapping[str, Any]) -> Table:
    th = chk.thesis_sweep("4-6")
    rows = []
    for r in data["t46"]:
        t = th[(r["Np"], r["Nc"], r["particles"])]
        rows.append((str(r["particles"]), f"{r['mae']:.3g} / {r['sd']:.3g} / {r['max_err']:.3g}",
                     f"{t['MAE']:g} / {t['SD']:g} / {t['Max error']:g}",
                     f"{r['median_rel_gap']:.1e}" if "median_rel_gap" in r else "—"))
    return Table(("particles", "MAE / SD / max ours", "MAE / SD / max thesis",
                  "median rel. cost gap"), tuple(rows),
                 caption="Table 4-6: swarm size (SMPC-CPSO, Np = 20, Nc = 4, seed 0)")


def _t47(data: Mapping[str, Any]) -> Table:
    th, t = chk.thesis_47(), data["t47"]
    rows = []
    for key, label, th_key in (("mpc", "MPC = FDI-MPC of §4.3", "MPC"),
                               ("mpc_conv", "MPC without FDI of §4.3", None),
                               ("smpc", "SMPC = the same SMPC problem, exact QP", "SMPC"),
                               ("smpc_cpso", "SMPC-CPSO", "SMPC-CPSO")):
        r = t[key]
        thv = th[th_key] if th_key else None
        rows.append((label, _pair(r["mae"], thv["MAE"] if thv else None),
                     _pair(r["sd"], thv["SD"] if thv else None), f"{r['max_err']:.3g}",
                     f"{r['u_max_abs']:.3g}", f"{r['du_max_abs']:.3g}"))
    return Table(("method", "MAE ours / thesis", "SD ours / thesis", "max |e|", "max |u| [V]",
                  "max |Δu| [V]"), tuple(rows),
                 caption="Table 4-7: tracking in the Case III setup (the thesis does not restate "
                         "it; its SMPC-CPSO numbers are Table 4-5's nominal row)")


def _sd_note(runs: list[dict[str, Any]]) -> str:
    """Why the thesis's lowest-SD swarm is not ours, computed from the thesis data and the
    runs: the thesis's low-SD rows have SD < MAE (an almost constant error), ours never."""
    from sbw_design.thesis.load import table

    th = chk.thesis_swarms()
    best = min(th, key=lambda k: th[k]["MAE"])
    odd = [k for k in th if th[k]["SD"] < th[best]["SD"] and th[k]["MAE"] > th[best]["MAE"]]
    below = [k for k in odd if th[k]["SD"] < th[k]["MAE"]]
    ratio = min(r["sd"] / r["mae"] for r in runs)
    flag = "; ".join(f"{u.what}: {u.reason}" for u in table("4-4").uncertain)
    return (f"the thesis's SD column ranks the swarms against its MAE column ({', '.join(odd)} "
            f"have a lower SD than {best} there but a higher MAE). In "
            f"{', '.join(below) or 'none of them'} the printed SD is below the printed MAE, "
            "so that error is mostly a constant offset (mean² = RMS² − SD² ≥ MAE² − SD²). "
            f"No run of ours has that shape (SD/MAE ≥ {ratio:.3g} in every swarm run). The "
            f"data file flags the table ({flag}), so "
            "the thesis's SD rows may be misassigned; we cannot tell which.")


def _swaps(rows: list[dict[str, Any]]) -> str:
    """The Table 4-5 horizons where the swarm tracks better than the exact QP, as a sentence."""
    qp = {(r["Np"], r["Nc"]): r["mae"] for r in rows if r["optimizer"] == "qp"}
    keys = [(r["Np"], r["Nc"]) for r in rows if r["optimizer"] == "cpso"
            and (r["Np"], r["Nc"]) in qp and r["mae"] < qp[(r["Np"], r["Nc"])]]
    if not keys:
        return ""
    return (" A lower cost each sample is not always a lower closed-loop error: at (Np, Nc) = "
            + ", ".join(f"({a}, {b})" for a, b in keys) + " of Table 4-5 the swarm tracks "
            "better than the QP; at the nominal horizons it does not.")


def _why_44_47(data: Mapping[str, Any]) -> list[Block]:
    """Explanations of the §4.4 checks that failed, computed from the runs."""
    from sbw_design.studies.chapter4 import median_by_mae

    qp, runs = data["t44_qp"], data["t44_runs"]
    checks = (chk.checks_44(runs, qp) + chk.checks_45(data["t45"]) + chk.checks_46(data["t46"])
              + chk.checks_47(data["t47"]))
    med = {o: median_by_mae([r for r in runs if r["optimizer"] == o])
           for o in {r["optimizer"] for r in runs}}
    rest = [m["mae"] for o, m in med.items() if o != "cpso"]
    gaps = sorted(m["median_rel_gap"] for m in med.values())
    why = {
        "lowest SD": _sd_note(runs),
        "rank": f"the swarms other than CPSO lie within a factor of {max(rest) / min(rest):.2g} "
                "of each other in MAE (median relative cost gaps "
                f"{gaps[0]:.1e} … {gaps[-1]:.1e}), so their order depends on the seed and on "
                "the unprinted iteration count and velocity clamp; CPSO's lead (the thesis's "
                "main claim) is the check above.",
        "SMPC-CPSO beats SMPC": "with SMPC read as the same SMPC problem (4-68)/(4-69) solved "
                "exactly, no heuristic can beat it on cost (the lowest relative gap of any "
                f"swarm move is {min(r['min_rel_gap'] for r in runs):.1e}: never below the "
                f"optimum).{_swaps(data['t45'])} The thesis does not define its 'SMPC' "
                "column (another solver, no predictive part, or standard PSO); which reading "
                "it means is open.",
        "prediction horizon": "the swarm's own suboptimality (median relative cost gap "
                f"{med['cpso']['median_rel_gap']:.0e} for CPSO) is of the size of the horizon "
                "effect; the exact-QP column of the table shows the horizon trend alone.",
        "Np = ": "the swarm's own suboptimality is of the size of the horizon effect; the "
                 "exact-QP column (detail) shows the horizon trend alone.",
        "tracks better than every swarm": "the SMPC cost (4-68) weighs the sliding surface s "
                "and the move increments, not the tracking error, so the per-sample optimum is "
                "not the closed-loop optimum and a suboptimal swarm move can track better; the "
                "cost check above shows the QP is still the cheaper move at every sample.",
        "particles": "below the thesis's 10 particles the swarm's cost gap grows (table); the "
                     "order of the small swarms is decided by a few samples of the fault "
                     "transient.",
    }
    out: list[Block] = []
    for c in checks:
        if c.passed:
            continue
        reason = next((v for k, v in why.items() if k in c.claim),
                      "not explained: this failure is new in this version; see the tables.")
        out.append(Para(f"FAIL explained — {c.claim} ({c.detail}): {reason}"))
    return out


def _ch5_rows(data: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The Chapter 5 vs Chapter 4 rows: every method on §4.3 f1 … f3 (16 sin t) and §4.4 f1."""
    rows = [dict(r, section="4.3") for v in data["t43"].values() for r in v
            if r["amplitude"] == 16.0]
    rows += [r for r in data["ch5_43"]]
    t47 = data["t47"]
    rows += [dict(t47[k], controller=c, section="4.4", fault="f1")
             for k, c in (("mpc", "atskf-mpc"), ("mpc_conv", "ch4-mpc"), ("smpc", "smpc-qp"),
                          ("smpc_cpso", "smpc-cpso"))]
    rows += data["ch5_44"]
    order = list(METHOD_LABELS)
    return sorted(rows, key=lambda r: (r["section"], r["fault"], order.index(r["controller"])))


def _section_ch5(data: Mapping[str, Any]) -> list[Block]:
    from mpc_qp.settings import MPCSettings
    from sbw_design.thesis.load import settings

    lim = {c: (MPCSettings().u_max if c == "delta-mpc" else settings("4.3").u_max)
           for c in METHOD_LABELS}
    rows = _ch5_rows(data)
    table = Table(("scenario", "method", "MAE [rad]", "SD [rad]", "max |e| [rad]",
                   "max |u| [V]", "|u| limit [V]"),
                  tuple((f"§{r['section']} {r['fault']}", METHOD_LABELS[r["controller"]],
                         f"{r['mae']:.3g}", f"{r['sd']:.3g}", f"{r['max_err']:.3g}",
                         f"{r['u_max_abs']:.3g}", f"{lim[r['controller']]:g}") for r in rows),
                  caption="Chapter 5 δ-FTC beside the Chapter 4 schemes on the Chapter 4 "
                          "fault scenarios (16 sin t N·m, T = 0.01 s; ours only, the thesis "
                          "makes no such comparison)")
    by = {(r["section"], r["fault"], r["controller"]): r["mae"] for r in rows}
    scen = sorted({(s, f) for s, f, _ in by})
    better = [f"§{s} {f}" for s, f in scen if by[(s, f, "delta-mpc")] < by[(s, f, "atskf-mpc")]]
    worse = [f"§{s} {f}" for s, f in scen if f"§{s} {f}" not in better]
    gain = [min(by[(s, f, c)] for c in ("delta-mpc", "atskf-mpc")) / by[(s, f, "smpc-qp")]
            for s, f in scen]
    text = ("The Chapter 5 δ-FTC (Theorem 5.2 gains, scheme 5.4, the same Chapter 5 cost with "
            "λ = 1 and its own 2.5 V limit) estimates the lost effectiveness as an additive-"
            "equivalent fault; the FDI-MPC estimates γ with the ATSKF and reconfigures its "
            f"model. The δ-FTC has a lower MAE than the FDI-MPC on "
            f"{', '.join(better) or 'no scenario'} and a higher one on "
            f"{', '.join(worse) or 'none'}. Both MPCs are slow with the "
            "thesis's unit weights (rad against V); the SMPC's equivalent control is "
            f"near-deadbeat (e(k+1) = e(k)/3), which is why it tracks {min(gain):.2g} to "
            f"{max(gain):.3g} times better than the better of the two, at the price of the "
            "gain fragility docs/chapter4.md describes.")
    return [table, Para(text), Figure("chapter4_ch5.png",
                                      "Chapter 5 δ-FTC vs Chapter 4 on the §4.3 scenarios "
                                      "(16 sin t): MAE per scenario (log scale), and the "
                                      "tracking error on Scenario 2")]


def render(data: Mapping[str, Any]) -> list[Block]:
    """§4.3 tables, §4.4 tables, the failures explained, Chapter 5 beside Chapter 4."""
    out: list[Block] = [_protocol(data["plan"]), _absolute(data)]
    out += _section_43(data)
    out += [_t44(data), _t45(data), _t46(data), _t47(data)]
    out += _why_44_47(data)
    out += _section_ch5(data)
    return out


def plot_ch5(d: Mapping[str, Any]) -> Any:
    """Figure of kind ``chapter4_ch5``: MAE bars per §4.3 scenario and method, e(t) on the
    signal scenario."""
    plt = pyplot()
    import numpy as np

    runs = d["runs"]
    methods = [m for m in METHOD_LABELS if any(r["method"] == m for r in runs)]
    faults = sorted({r["fault"] for r in runs})
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4))
    w = 0.8 / len(methods)
    for i, m in enumerate(methods):
        vals = [next((r["mae"] for r in runs if r["method"] == m and r["fault"] == f), np.nan)
                for f in faults]
        a1.bar(np.arange(len(faults)) + i * w, vals, w, label=METHOD_LABELS[m])
        sig = next((r for r in runs if r["method"] == m and r["fault"] == d["signal_fault"]
                    and "e" in r), None)
        if sig:
            a2.plot(sig["t"], sig["e"], lw=0.9, label=METHOD_LABELS[m])
    a1.set_xticks(np.arange(len(faults)) + 0.4 - w / 2, [f"§4.3 {f}" for f in faults])
    a1.set_yscale("log")
    a1.set_ylabel("MAE [rad]")
    a1.grid(alpha=0.3, which="both")
    a2.set_xlabel("t [s]")
    a2.set_ylabel("e = r − δ_f [rad]")
    a2.axvline(d["onset"], color="k", lw=0.6, ls="--")
    a2.set_title(f"§4.3 {d['signal_fault']} (fault from t = {d['onset']:g} s)")
    a2.grid(alpha=0.3)
    handles, labels = a1.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(methods), fontsize=8,
               bbox_to_anchor=(0.5, -0.06))
    return fig
