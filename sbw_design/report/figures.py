"""The report's figures, drawn from the data stored in results.json.

Each figure entry is ``{"kind": …, …}``; :data:`DRAW` maps the kind to a function drawing it
from that data alone, so a saved results.json redraws every PNG.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from sbw_design.io import pyplot

__all__ = ["series", "draw", "draw_all", "DRAW"]


def series(x: Any, digits: int = 6) -> list[float | None]:
    """A signal for storage: ``digits`` significant digits, non-finite values as None."""
    out: list[float | None] = []
    for v in np.asarray(x, dtype=float).ravel():
        out.append(float(f"{v:.{digits}g}") if math.isfinite(v) else None)
    return out


def _arr(x: Sequence[float | None]) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in x], dtype=float)


def _bode(d: Mapping[str, Any]) -> Any:
    plt = pyplot()
    w = _arr(d["w"])
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for name, p in d["plants"].items():
        axes[0].semilogx(w, _arr(p["mag_db"]), label=name)
        axes[1].semilogx(w, _arr(p["phase_deg"]))
    axes[0].set_ylabel("|δ_f/u| [dB]")
    axes[1].set_ylabel("phase [deg]")
    axes[1].set_xlabel("ω [rad/s]")
    axes[0].legend()
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle("Front-wheel angle per motor voltage: sbw2 (identified) vs sbw6 (ours)")
    return fig


def _poles(d: Mapping[str, Any]) -> Any:
    plt = pyplot()
    panels = d["panels"]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.6), squeeze=False)
    circ = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    for ax, p in zip(axes[0], panels, strict=True):
        T = p["T"]
        ax.plot(((circ - 1) / T).real, ((circ - 1) / T).imag, "k-", lw=0.8)
        ax.plot(_arr(p["re"]), _arr(p["im"]), "rx")
        ax.set_title(f"T = {T:g} s")
        ax.set_xlabel("Re γ [1/s]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("Im γ [1/s]")
    fig.suptitle(f"Theorem {d['theorem']}: δ-plane error poles (sbw2) and |1 + Tγ| = 1")
    return fig


def _frequency(d: Mapping[str, Any]) -> Any:
    plt = pyplot()
    w = _arr(d["w"])
    ncol = 1 if d["loop_db"] is None else 2
    fig, axes = plt.subplots(1, ncol, figsize=(5.5 * ncol, 3.6), squeeze=False)
    ax = axes[0][0]
    ax.semilogx(w, _arr(d["estimator_db"]))
    ax.set_title("fault estimator f → f̂")
    ax.set_xlabel("ω [rad/s]")
    ax.set_ylabel("|f̂/f| [dB]")
    ax.grid(True, which="both", alpha=0.3)
    if d["loop_db"] is not None:
        ax = axes[0][1]
        ax.semilogx(w, _arr(d["loop_db"]))
        ax.axhline(0, color="k", lw=0.6)
        ax.set_title("loop gain K(zI − A_q)⁻¹B_q")
        ax.set_xlabel("ω [rad/s]")
        ax.grid(True, which="both", alpha=0.3)
    return fig


def _rmse_vs_T(d: Mapping[str, Any]) -> Any:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for ctrl in ("delta-mpc", "q-mpc", "classic-mpc"):
        rs = [r for r in d["rows"] if r["controller"] == ctrl]
        ax.semilogx([r["T"] for r in rs], [r["rmse"] for r in rs], "o-", label=ctrl)
    ax.set_xlabel("T [s]")
    ax.set_ylabel("tracking RMSE [rad]")
    ax.legend()
    ax.grid(alpha=0.3)
    return fig


def _run(d: Mapping[str, Any]) -> Any:
    from sbw_design.sim.closedloop import run_figure

    res = SimpleNamespace(**{k: _arr(d[k]) for k in ("t", "fault", "fault_estimate",
                                                      "reference", "delta_f", "u", "du",
                                                      "tau_a")},
                          u_limit=d["u_limit"], du_limit=d["du_limit"], settings={})
    res.has_estimate = bool(np.isfinite(res.fault_estimate).any())
    return run_figure(res, d["title"])


def _wordlength_sweep(d: Mapping[str, Any]) -> Any:
    from sbw_design.report.render_wordlength import sweep_figure

    thesis = {op: {int(b): v for b, v in pairs} for op, pairs in d["thesis"].items()}
    return sweep_figure(d["rows"], thesis=thesis, title=d["title"])


def _chapter4_ch5(d: Mapping[str, Any]) -> Any:
    from sbw_design.report.sections.chapter4_render import plot_ch5

    return plot_ch5(d)


DRAW: dict[str, Callable[[Mapping[str, Any]], Any]] = {
    "chapter4_ch5": _chapter4_ch5,
    "bode": _bode, "poles": _poles, "frequency": _frequency, "rmse_vs_T": _rmse_vs_T,
    "run": _run, "wordlength_sweep": _wordlength_sweep}


def draw(name: str, d: Mapping[str, Any], out: Path) -> Path:
    """Draw figure ``name`` of kind ``d["kind"]`` into ``out/name`` (PNG)."""
    path = out / name
    kind = d["kind"]
    if kind == "table5_3":
        from sbw_design.studies.comparisons import plot_table5_3

        return plot_table5_3(list(d["rows"]), path)
    if kind == "fig5_12":
        from sbw_design.studies.comparisons import plot_fig5_12

        return plot_fig5_12(list(d["rows"]), path)
    fig = DRAW[kind](d)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    pyplot().close(fig)
    return path


def draw_all(figures: Mapping[str, Mapping[str, Any]], out: Path) -> list[Path]:
    """Every figure of a report (name -> data) into ``out``, in name order."""
    return [draw(name, figures[name], out) for name in sorted(figures)]
