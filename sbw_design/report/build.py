"""``sbw-design reproduce``: run every check on the built-in default and write the report.

The report is built in a temporary directory and swapped into place only when complete, so an
interrupted run leaves the previous report intact. Output: ``index.html`` (self-contained,
figures alongside), ``report.md`` (same content), ``results.json`` (every number) and PNGs.

Each section builder is a function ``(ctx) -> Section``; a builder that raises is reported as a
failed check (with the error) instead of aborting the report, so a failure is shown, not hidden.
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from codegen.atomic import staged_directory
from sbw_design.design.gainfile import jsonable, tool_version
from sbw_design.report.doc import Check, Code, Figure, Para, Section, Table, to_html, to_markdown

DEFAULT_DIR = Path("sbw-report")
SCHEMA = "sbw-design/report/v1"


@dataclass(frozen=True)
class Context:
    """What a section builder may use: the output directory, the run mode and a seed."""

    out: Path
    quick: bool
    seed: int = 20261213

    def rng(self, salt: int = 0) -> np.random.Generator:
        """A fresh seeded generator (sections are independent of their order)."""
        return np.random.default_rng(self.seed + salt)

    def savefig(self, fig: Any, name: str) -> str:
        """Save a matplotlib figure as PNG next to the report and close it; returns its name."""
        import matplotlib.pyplot as plt

        fig.savefig(self.out / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        return name


def is_report(path: Path) -> bool:
    """True when ``path`` is a directory holding a report this tool wrote (its results.json)."""
    try:
        data = json.loads((path / "results.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and str(data.get("schema", "")).startswith("sbw-design/report/")


def _fmt(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}g}"


def section_plant(ctx: Context) -> Section:
    """Plants and the δ-discretisation: parameters, conditioning of δ vs q (thesis §5.2)."""
    import control
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sbw_design.model.delta import c2delta, conditioning_report
    from sbw_design.model.plant import builtin

    sec = Section("plant", "Plants and the δ-operator discretisation")
    p2, p6 = builtin("sbw2"), builtin("sbw6")
    sec.blocks.append(Para(
        "sbw2 is the identified front-wheel model of thesis (3-10) (J = 2.55 kg·m², "
        "b = 12.80 N·m·s/rad, H = 86 N·m/V). sbw6 is our own six-state actuation chain; the "
        "thesis never gives the 6-state model behind its 6-entry gains. Its parameters are "
        "assumptions chosen so that its low-frequency response equals sbw2's."))
    sec.blocks.append(Table(("parameter", "value", "unit", "source"),
                            tuple((q.name, _fmt(q.value), q.unit, q.source)
                                  for q in (*p2.params, *p6.params)),
                            caption="Plant parameters (sbw2 first, then sbw6)"))
    Ts = [0.1, 0.01, 1e-3, 1e-4, 1e-5]
    rows = conditioning_report(p2, Ts)
    sec.blocks.append(Table(
        ("T [s]", "max|A_δ|", "bits to resolve A_δ", "max|A_q − I|", "bits to resolve A_q"),
        tuple((f"{r.T:g}", _fmt(r.delta_max_abs), f"{r.delta_bits:.1f}",
               _fmt(r.q_dist_identity), f"{r.q_bits:.1f}") for r in rows),
        caption="sbw2: δ coefficients stay O(1) as T shrinks; q coefficients crowd at 1"))
    sec.results["conditioning_sbw2"] = [r.__dict__ for r in rows]
    d_ok = all(0.5 < r.delta_max_abs / np.abs(p2.A).max() < 1.5 for r in rows)
    q_bits = [r.q_bits for r in rows]
    q_ok = all(b > a + 3 for a, b in zip(q_bits, q_bits[1:], strict=False))
    sec.checks.append(Check("δ-model coefficients stay O(1) while q-model coefficients crowd "
                            "at 1 as T → 0 (thesis §5.2 motivation)",
                            "conditioning_report on sbw2, T = 0.1 … 1e-5", d_ok and q_ok,
                            "#plant"))
    # δ model vs python-control's ZOH twin
    errs = []
    for T in Ts[:4]:
        d = c2delta(p6, T)
        sysd = control.c2d(p6.to_statespace(), T, method="zoh")
        errs.append(float(np.abs(d.shift().A - sysd.A).max()))
    sec.results["c2delta_vs_control_c2d_max_abs_error_sbw6"] = errs
    sec.checks.append(Check("c2delta's q twin equals python-control c2d (ZOH) on sbw6",
                            "max |A_q − c2d(A)| over T = 0.1 … 1e-4", max(errs) < 1e-9,
                            "#plant", f"max error {max(errs):.2e}"))
    # Bode of sbw2 vs sbw6
    w = np.logspace(-1, 3, 400)
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for p in (p2, p6):
        resp = control.frequency_response(p.to_statespace(), w)
        axes[0].semilogx(w, 20 * np.log10(np.abs(resp.complex).ravel()), label=p.name)
        axes[1].semilogx(w, np.unwrap(np.angle(resp.complex).ravel()) * 180 / np.pi)
    axes[0].set_ylabel("|δ_f/u| [dB]")
    axes[1].set_ylabel("phase [deg]")
    axes[1].set_xlabel("ω [rad/s]")
    axes[0].legend()
    axes[0].grid(True, which="both", alpha=0.3)
    axes[1].grid(True, which="both", alpha=0.3)
    fig.suptitle("Front-wheel angle per motor voltage: sbw2 (identified) vs sbw6 (ours)")
    sec.blocks.append(Figure(ctx.savefig(fig, "plant_bode.png"),
                             "Frequency responses (python-control): sbw6 matches sbw2 below "
                             "~5 rad/s and adds resonances near 11 and 33 Hz"))
    return sec


SectionBuilder = Callable[[Context], Section]


def section_builders(quick: bool) -> list[SectionBuilder]:
    """The ordered section list of the default reproduction run."""
    from sbw_design.report.codegen import section_codegen
    from sbw_design.report.sections import (
        section_closed_loop,
        section_errata,
        section_mpc,
        section_table5_3,
    )
    from sbw_design.report.theorems import (
        section_theorem51,
        section_theorem52,
        section_theorem53,
    )
    from sbw_design.report.wordlength import section_wordlength

    return [section_plant, section_theorem51, section_theorem52, section_theorem53, section_mpc,
            section_closed_loop, section_table5_3, section_wordlength, section_codegen,
            section_errata]


def _checks_table(sections: list[Section]) -> Table:
    rows = []
    for s in sections:
        for c in s.checks:
            rows.append((c.claim, c.check, "PASS" if c.passed else "FAIL", c.where, c.detail))
    return Table(("claim", "check", "result", "where", "detail"), tuple(rows))


def build_report(out_dir: Path, *, quick: bool = False, force: bool = False,
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run every section and write the report atomically into ``out_dir``; returns results."""
    t0 = time.perf_counter()
    builders = section_builders(quick)
    sections: list[Section] = []
    with staged_directory(out_dir, replace=force) as tmp:
        ctx = Context(out=tmp, quick=quick)
        for b in builders:
            title = (b.__doc__ or b.__name__).strip().splitlines()[0]
            if progress:
                progress(title)
            try:
                sections.append(b(ctx))
            except Exception as exc:  # a failing section is reported, not hidden
                sec = Section(b.__name__.removeprefix("section_"), f"{title} (FAILED)")
                sec.blocks.append(Code("".join(traceback.format_exception(exc))[-4000:]))
                sec.checks.append(Check(f"section '{title}' runs", "run the section", False,
                                        f"#{sec.id}", str(exc)[:200]))
                sections.append(sec)
        checks = _checks_table(sections)
        n_fail = sum(1 for r in checks.rows if r[2] == "FAIL")
        title = "sbw-design: thesis reproduction and verification report"
        intro = [
            f"Generated by sbw-design {tool_version()} with `sbw-design reproduce"
            f"{' --quick' if quick else ''}` on the built-in default plant (sbw2, thesis "
            "settings). Every number below comes from this run; thesis values are shown beside "
            "ours and marked as the thesis's.",
            f"{len(checks.rows)} checks, {n_fail} failed.",
        ]
        results = {
            "schema": SCHEMA,
            "quick": quick,
            "tool_version": tool_version(),
            "sections": {s.id: s.results for s in sections},
            "checks": [{"claim": r[0], "check": r[1], "passed": r[2] == "PASS", "where": r[3],
                        "detail": r[4]} for r in checks.rows],
            "elapsed_s": round(time.perf_counter() - t0, 2),
        }
        (tmp / "results.json").write_text(json.dumps(jsonable(results), indent=1) + "\n")
        (tmp / "report.md").write_text(to_markdown(title, intro, checks, sections))
        (tmp / "index.html").write_text(to_html(title, intro, checks, sections))
    return results
