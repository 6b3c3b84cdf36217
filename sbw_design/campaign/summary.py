"""``DIR/summary.md`` and ``DIR/summary.html``: distributions per grid cell, worst cases.

For every metric of :data:`METRICS` the summary has a table (one row per grid cell: cases,
mean, 5 %, median, 95 % and max over the seeds) and a box plot (``DIR/figures/<metric>.png``:
one group per grid cell without the controller, one box per controller). A worst-case table
lists, per metric of :data:`WORST`, the cases with the largest values and the command that
replays each (``sbw-design simulate --case DIR CASE_ID``); failed cases are listed with their
error. All three outputs are written atomically together (:class:`codegen.atomic.Outputs`).
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from codegen.atomic import Outputs
from sbw_design.campaign.case import enumerate_cases
from sbw_design.campaign.spec import CampaignSpec
from sbw_design.campaign.store import read_results, results_dir
from sbw_design.io import figure_bytes

__all__ = ["METRICS", "WORST", "write_summary", "cell_label", "labels", "summary_blocks"]

#: (column, label with unit)
METRICS = (("mae", "MAE [rad]"), ("rmse", "RMSE [rad]"), ("sd", "SD [rad]"),
           ("u_max_abs", "max |u| [V]"), ("du_max_abs", "max |Δu| [V]"),
           ("fe_rmse", "fault-estimation RMSE [V]"), ("detection_delay", "detection delay [s]"))
WORST = ("mae", "rmse", "u_max_abs", "fe_rmse", "detection_delay")
N_WORST = 5
N_FAILED = 20
GROUPS_PER_FIGURE = 24
Block = tuple[Any, ...]


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)) or v is pd.NA:
        return "–"
    if isinstance(v, float | np.floating):
        return f"{float(v):.4g}"
    return str(v)


def cell_label(row: Any, keys: Sequence[str]) -> str:
    """"plant=sbw2, T=0.01" for the grid ``keys`` of a row (bits: "float" when null)."""
    parts = []
    for k in keys:
        v = row[k]
        if k == "bits":
            v = "float" if v is None or v is pd.NA or (isinstance(v, float) and v != v) else v
        parts.append(f"{k}={_fmt(v)}")
    return ", ".join(parts) or "all"


def labels(df: pd.DataFrame, keys: Sequence[str]) -> pd.Series:
    """:func:`cell_label` of every row, computed once per distinct combination of ``keys``."""
    keys = list(keys)
    if not keys or df.empty:
        return pd.Series("all", index=df.index, dtype=object)
    rows = list(df[keys].itertuples(index=False, name=None))  # one row type for key and lookup
    lab = {t: cell_label(dict(zip(keys, t, strict=True)), keys) for t in dict.fromkeys(rows)}
    return pd.Series([lab[t] for t in rows], index=df.index, dtype=object)


def _stats_table(df: pd.DataFrame, metric: str, keys: list[str]) -> Block:
    rows = []
    for _, g in df.groupby(keys, sort=False, dropna=False) if keys else [((), df)]:
        v = g[metric].astype(float).dropna().to_numpy()
        if v.size:
            q = np.percentile(v, [5, 50, 95])
            stats = [v.size, v.mean(), q[0], q[1], q[2], v.max()]
        else:
            stats = [0, None, None, None, None, None]
        rows.append([cell_label(g.iloc[0], keys), *[_fmt(s) for s in stats]])
    return ("table", ["grid cell", "n", "mean", "p5", "median", "p95", "max"], rows)


def _box_figure(df: pd.DataFrame, metric: str, label: str, keys: list[str]) -> list[Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gkeys = [k for k in keys if k != "controller"]
    ctrls = list(dict.fromkeys(df["controller"]))
    d = df.assign(_g=labels(df, gkeys))
    groups = list(dict.fromkeys(d["_g"]))
    figs = []
    for start in range(0, len(groups), GROUPS_PER_FIGURE):
        chunk = groups[start:start + GROUPS_PER_FIGURE]
        fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(chunk) * max(1, len(ctrls)) ** 0.5),
                                        4.5))
        width = 0.8 / max(1, len(ctrls))
        allv = []
        for j, c in enumerate(ctrls):
            data, pos = [], []
            for i, g in enumerate(chunk):
                v = d[(d["_g"] == g) & (d["controller"] == c)][metric].astype(float).dropna()
                if len(v):
                    data.append(v.to_numpy())
                    pos.append(i + (j - (len(ctrls) - 1) / 2) * width)
            if not data:
                continue
            allv += [float(x) for a in data for x in a]
            bp = ax.boxplot(data, positions=pos, widths=0.9 * width, patch_artist=True,
                            manage_ticks=False, medianprops={"color": "black"})
            color = plt.get_cmap("tab10")(j % 10)
            for b in bp["boxes"]:
                b.set_facecolor(color)
                b.set_alpha(0.6)
            ax.plot([], [], "s", color=color, label=c)
        pos_v = [v for v in allv if v > 0]
        if pos_v and len(pos_v) == len(allv) and max(pos_v) / min(pos_v) > 100:
            ax.set_yscale("log")
        ax.set_xticks(range(len(chunk)), chunk, rotation=25, ha="right", fontsize=8)
        ax.set_ylabel(label)
        ax.set_title(f"{label} per grid cell and controller")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        fig.tight_layout()
        figs.append(fig)
    return figs


def _worst(df: pd.DataFrame, keys: list[str], out_dir: str) -> list[Block]:
    blocks: list[Block] = []
    ok = df[df["status"] == "ok"]
    for metric in WORST:
        v = ok[metric].astype(float)
        top = ok[v.notna()].assign(_v=v[v.notna()]).sort_values("_v", ascending=False)
        top = top.head(N_WORST)
        if top.empty:
            continue
        rows = [[r["case_id"], cell_label(r, keys), str(r["seed"]), _fmt(r["_v"]),
                 f"sbw-design simulate --case {out_dir} {r['case_id']}"]
                for _, r in top.iterrows()]
        blocks += [("h3", f"largest {metric}"),
                   ("table", ["case_id", "grid cell", "seed", metric, "replay"], rows)]
    return blocks


def summary_blocks(spec: CampaignSpec, df: pd.DataFrame, out_dir: str,
                   figures: dict[str, list[str]]) -> list[Block]:
    """The summary as blocks (h2/h3/p/table/img), rendered to Markdown and HTML."""
    keys = [k for k, _ in spec.grid]
    n_ok = int((df["status"] == "ok").sum())
    total = len(enumerate_cases(spec))
    blocks: list[Block] = [
        ("h1", f"Campaign {spec.name}"),
        ("p", f"{len(df)} of {total} cases have results ({n_ok} ok, {len(df) - n_ok} failed); "
              f"{spec.seeds} seed(s) per grid cell, {spec.n_points} grid cell(s). Results: "
              f"{results_dir(out_dir)} (pandas.read_parquet)."),
    ]
    if spec.description:
        blocks.append(("p", spec.description))
    if df.empty:
        return blocks
    over = []
    for _, g in df.groupby(keys, sort=False, dropna=False):
        st = g["status"]
        over.append([cell_label(g.iloc[0], keys), str(len(g)), str(int((st == "ok").sum())),
                     str(int((st != "ok").sum())), _fmt(float(g["runtime_s"].mean()))])
    blocks += [("h2", "Grid cells"),
               ("table", ["grid cell", "cases", "ok", "failed", "mean run time [s]"], over)]
    ok = df[df["status"] == "ok"]
    for metric, label in METRICS:
        blocks.append(("h2", label))
        for f in figures.get(metric, []):
            blocks.append(("img", f, f"{label}: box plots per controller"))
        blocks.append(_stats_table(ok, metric, keys))
    blocks.append(("h2", "Worst cases"))
    blocks += _worst(df, keys, out_dir)
    bad = df[df["status"] != "ok"].head(N_FAILED)
    if not bad.empty:
        blocks += [("h2", f"Failed cases (first {N_FAILED})"),
                   ("table", ["case_id", "grid cell", "seed", "status"],
                    [[r["case_id"], cell_label(r, keys), str(r["seed"]), r["status"]]
                     for _, r in bad.iterrows()])]
    return blocks


def _md(blocks: list[Block]) -> str:
    out = []
    for b in blocks:
        if b[0] in ("h1", "h2", "h3"):
            out.append("#" * int(b[0][1]) + " " + b[1])
        elif b[0] == "p":
            out.append(b[1])
        elif b[0] == "img":
            out.append(f"![{b[2]}]({b[1]})")
        else:
            esc = [[str(c).replace("|", "\\|") for c in r] for r in b[2]]
            out.append("\n".join(["| " + " | ".join(b[1]) + " |",
                                  "|" + "---|" * len(b[1]),
                                  *["| " + " | ".join(r) + " |" for r in esc]]))
    return "\n\n".join(out) + "\n"


def _html(blocks: list[Block], title: str) -> str:
    e = html.escape
    body = []
    for b in blocks:
        if b[0] in ("h1", "h2", "h3"):
            body.append(f"<{b[0]}>{e(b[1])}</{b[0]}>")
        elif b[0] == "p":
            body.append(f"<p>{e(b[1])}</p>")
        elif b[0] == "img":
            body.append(f'<img src="{e(b[1])}" alt="{e(b[2])}">')
        else:
            head = "".join(f"<th>{e(h)}</th>" for h in b[1])
            rows = "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>"
                           for r in b[2])
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto}"
             "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
             "td,th{border:1px solid #bbb;padding:3px 8px;text-align:left}"
             "img{max-width:100%}")
    return (f"<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>{e(title)}</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def write_summary(spec: CampaignSpec, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``summary.md``, ``summary.html`` and ``figures/`` of the spec's cases in DIR."""
    out = Path(out_dir)
    ids = {c.case_id for c in enumerate_cases(spec)}
    df = read_results(out)
    df = df[df["case_id"].isin(ids)].reset_index(drop=True)
    keys = [k for k, _ in spec.grid]
    ok = df[df["status"] == "ok"]
    files: dict[str, bytes] = {}
    figures: dict[str, list[str]] = {}
    if not ok.empty:
        for metric, label in METRICS:
            if ok[metric].astype(float).notna().any():
                for i, fig in enumerate(_box_figure(ok, metric, label, keys)):
                    name = f"{metric}.png" if i == 0 else f"{metric}-{i + 1}.png"
                    files[name] = figure_bytes(fig, ".png")
                    figures.setdefault(metric, []).append(f"figures/{name}")
    blocks = summary_blocks(spec, df, str(out), figures)
    with Outputs() as o:
        o.text(out / "summary.md", _md(blocks))
        o.text(out / "summary.html", _html(blocks, f"Campaign {spec.name}"))
        o.directory(out / "figures", files, replace=True)
    return out / "summary.md", out / "summary.html"
