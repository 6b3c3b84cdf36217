"""Section: held-out plant classes × theorems × T with the plant-aware defaults of ``synth``.

None of these plants tuned a default (:mod:`sbw_design.design.plant_classes`). Each cell is
certified, proven infeasible or undecided; an undecided cell is confirmed independently here
when the fault it must estimate cannot be seen at the outputs (the augmented pair
([[A, E], [0, 0]], [C, 0]) loses observability rank).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np

from sbw_design.report.checks import outcome
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Para, Table

ID = "plant-classes"
TITLE = "Your own plant: held-out plant classes"
#: theorems that estimate the fault (their design needs the fault observable at the outputs)
FAULT_ESTIMATORS = ("5.1", "5.2", "5.3")


def fault_observability_margin(A: np.ndarray, E: np.ndarray, C: np.ndarray) -> float:
    """PBH margin of the state-and-fault system (constant fault, f' = 0): the smallest
    σ_min([(λI − A_a)/‖A_a‖; C_a with unit rows]) over the eigenvalues λ of
    A_a = [[A, E], [0, 0]], C_a = [C, 0]; 0 when some state or fault direction cannot be
    reconstructed from y = C x (for instance A x + E f = 0 with C x = 0)."""
    n, q = A.shape[0], E.shape[1]
    Aa = np.block([[A, E], [np.zeros((q, n + q))]])
    Ca = np.hstack([C, np.zeros((C.shape[0], q))])
    Ca = Ca / np.linalg.norm(Ca, axis=1, keepdims=True)
    Aa = Aa / np.linalg.norm(Aa, 2)
    return min(float(np.linalg.svd(np.vstack([lam * np.eye(n + q) - Aa, Ca]),
                                   compute_uv=False)[-1]) for lam in np.linalg.eigvals(Aa))


def compute_period(ctx: Context, inputs: Mapping[str, Any], T: float) -> Computed:
    """Every class and theorem at one T, with the independent observability margins."""
    del ctx, inputs
    from sbw_design.design import plant_classes as pc

    rows = pc.table(periods=(T,))
    margins = {}
    for name, make in pc.CLASSES.items():
        p = make()
        margins[name] = fault_observability_margin(p.A, p.E, p.C)
    return Computed({f"T={T:g}": {"rows": rows, "fault_observability": margins}},
                    tuple(_checks(rows, margins, T)))


def _checks(rows: list[dict], margin: Mapping[str, float], T: float) -> list:
    proven = [r for r in rows if r["outcome"] == "proven infeasible"]
    unexplained = [r for r in rows if r["outcome"] != "certified"
                   and not (r["theorem"] in FAULT_ESTIMATORS and margin[r["plant"]] < 1e-8)]
    n_cert = sum(r["outcome"] == "certified" for r in rows)
    return [
        outcome(f"T = {T:g} s: no held-out plant class is reported proven infeasible (every "
                "class is stabilisable and detectable)", "plant_classes.table, every theorem and T",
                not proven, "#plant-classes", f"{len(proven)} of {len(rows)}"),
        outcome(f"T = {T:g} s: every held-out design certifies at the default settings, "
                "except where the fault is not observable at the outputs (confirmed "
                "independently)",
                "outcome per cell; observability rank of ([[A, E], [0, 0]], [C, 0])",
                not unexplained, "#plant-classes",
                f"{n_cert} of {len(rows)} certified; unexplained: "
                + (", ".join(f"{r['plant']} {r['theorem']} T={r['T']:g}" for r in unexplained)
                   or "none")),
    ]


def parts(quick: bool) -> tuple[Task, ...]:
    """One part per sampling period (quick: T = 0.01 s only)."""
    periods = (0.01,) if quick else (0.01, 0.001)
    return tuple(Task(f"plant-classes:{T:g}", partial(compute_period, T=T), weight=20.0)
                 for T in periods)


def render(data: Mapping[str, Any]) -> list[Block]:
    """One table of all cells and the observability margins behind the undecided ones."""
    rows = [r for v in data.values() for r in v["rows"]]
    margin = {k: m for v in data.values() for k, m in v["fault_observability"].items()}
    n = len(rows)
    count = {k: sum(r["outcome"] == k for r in rows)
             for k in ("certified", "proven infeasible", "undecided")}
    fmt = lambda x: "–" if x is None else f"{x:.4g}"  # noqa: E731
    return [
        Para("`sbw-design synth` on plants no default was tuned on, with its plant-aware "
             "defaults: design in unit-free coordinates, the decay found by bisection on "
             "certified solves up to min(0.5/T, 10·ω) (ω the plant's fastest mode), Theorem "
             "5.3's uncertainty relative to the nominal gains. "
             f"{count['certified']} of {n} cells certified, {count['proven infeasible']} "
             f"proven infeasible, {count['undecided']} undecided. An undecided cell is "
             "explained when the fault it must estimate is not observable at the outputs "
             "(margin below 1e-8)."),
        Table(("plant class", "theorem", "T [s]", "outcome", "decay [1/s]", "target [1/s]",
               "design time [s]", "fault observability"),
              tuple((r["plant"], r["theorem"], f"{r['T']:g}", r["outcome"], fmt(r["decay"]),
                     fmt(r["target"]), f"{r['seconds']:.2f}", f"{margin[r['plant']]:.1e}")
                    for r in rows),
              caption="Held-out plant classes × theorems × T (sbw_design.design.plant_classes)"),
    ]
