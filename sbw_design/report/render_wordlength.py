"""Rendering of a word-length study: the thesis-layout Markdown table (ours beside the
thesis's Tables 5-1, 5-2, 5-4) and the RMSE-vs-word-length figure."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from sbw_design.io import pyplot
from sbw_design.studies.wordlength import THESIS_TABLE, Study, StudyRun, thesis_rows

__all__ = ["markdown_table", "sweep_figure", "run_markdown", "run_sweep_figure"]


def _fmt(v: Any, nd: int = 4) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.{nd}g}"
    return str(v)


def markdown_table(study: Study) -> str:
    """The study as Markdown: thesis layout (rows δ/q, columns W) with the thesis's values
    beside ours, then the per-row details."""
    s = study.settings
    bits = list(s["bits"])
    th = thesis_rows(s["scheme"])
    tid = THESIS_TABLE[s["scheme"]]
    lines = [f"### Word length, scheme {s['scheme']} (thesis Table {tid}), {s['plant_name']}, "
             f"T = {s['T']:g} s, scenario {s['scenario']}, mode {s['mode']}, quantize "
             f"{s['quantize']}", ""]
    head = "| row | " + " | ".join(f"{b} bits" for b in bits) + " | float64 |"
    lines += [head, "|---|" + "---|" * (len(bits) + 1)]
    for op, lab in (("delta", "δ"), ("q", "q")):
        lines.append(f"| {lab} thesis (T = 0.01) | " + " | ".join(
            _fmt(th[op].get(b)) for b in bits) + " | — |")
        lines.append(f"| {lab} ours rmse_vs_float | " + " | ".join(
            _fmt(study.row(op, b)["rmse_vs_float"]) for b in bits) + " | 0 |")
        lines.append(f"| {lab} ours rmse_tracking | " + " | ".join(
            _fmt(study.row(op, b)["rmse_tracking"]) for b in bits) + " | "
            + _fmt(study.float_runs[op]["rmse_tracking"]) + " |")
    lines += ["", "| operator | bits | rmse_vs_float | rmse_tracking | overflows | underflows "
              "| stable (ρ) | certificate α = 0 (margin); with design α |",
              "|---|---|---|---|---|---|---|---|"]
    for r in study.rows:
        if r.get("error"):
            lines.append(f"| {r['operator']} | {r['bits']} | — | — | — | — | — | "
                         f"{r['error']} |")
            continue
        f = r.get("fragility")
        fr = "—" if not f else (f"{_fmt(f['holds'])} ({f['margin']:.3g}); with α: "
                                f"{_fmt(f['holds_decay'])} ({f['margin_decay']:.2g})")
        lines.append(f"| {r['operator']} | {r['bits']} | {_fmt(r['rmse_vs_float'])} | "
                     f"{_fmt(r['rmse_tracking'])} | {r['overflows']} | "
                     f"{r['counters']['underflow']} | {_fmt(r['stable'])} ({r['rho']:.6f}, "
                     f"1 − ρ = {r['delta_margin']:.2g}) | "
                     f"{fr} |")
    lines += ["", f"RMSE in rad of front-wheel angle over {s['duration']:g} s "
                  f"({s['samples']} samples); plant in float64; data path {s['data_word']} bits; "
                  f"rounding {s['rounding']}, overflow {s['overflow']}; MPC move: "
                  f"{s['mpc_move']}.", ""]
    return "\n".join(lines)


def sweep_figure(rows: Sequence[Mapping[str, Any]], *,
                 thesis: Mapping[str, Mapping[int, float]] | None = None,
                 title: str = "") -> Any:
    """RMSE vs word length for δ and q (both readings) as a matplotlib Figure."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(8, 5))
    style = {"delta": ("tab:blue", "δ"), "q": ("tab:red", "q")}
    for op, (col, lab) in style.items():
        rs = [r for r in rows if r["operator"] == op and r.get("rmse_vs_float") is not None]
        b = [r["bits"] for r in rs]
        ax.semilogy(b, [max(r["rmse_vs_float"], 1e-12) for r in rs], "-o", color=col, ms=4,
                    label=f"{lab}: RMSE vs float")
        ax.semilogy(b, [r["rmse_tracking"] for r in rs], "--", color=col, lw=1,
                    label=f"{lab}: tracking RMSE")
        if thesis:
            tb = sorted(thesis[op])
            ax.semilogy(tb, [thesis[op][k] for k in tb], "s", color=col, mfc="none", ms=7,
                        label=f"{lab}: thesis table")
    ax.set_xlabel("word length W [bits]")
    ax.set_ylabel("RMSE [rad]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def run_markdown(run: StudyRun) -> str:
    """The study's Markdown (:func:`markdown_table`) and, when scanned, the minimum word
    lengths."""
    md = markdown_table(run.study)
    if run.min_bits is not None:
        md += "\n" + (f"Minimum word length (rmse_vs_float ≤ {run.tol:g} rad and δ-stable, scan "
                      "2…32): " + ", ".join(f"{op}: {v['min_bits'] or 'none'}"
                                            for op, v in run.min_bits.items())) + "\n"
    return md


def run_sweep_figure(run: StudyRun) -> Any:
    """The sweep figure of a run (thesis values marked at T = 0.01 s, where the tables are)."""
    s = run.study.settings
    return sweep_figure(run.sweep or [],
                        thesis=thesis_rows(s["scheme"]) if abs(s["T"] - 0.01) < 1e-12 else None,
                        title=f"{s['plant_name']}, scheme {s['scheme']}, T = {s['T']:g} s, "
                              f"mode {s['mode']}, quantize {s['quantize']}")
