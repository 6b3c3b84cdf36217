"""The held-out plant-class section: its independent fault-observability margin and its
checks (a proven-infeasible or an unexplained undecided cell fails them)."""

from __future__ import annotations

import numpy as np

from sbw_design.design.plant_classes import twin_motors
from sbw_design.report.sections.plant_classes import _checks, fault_observability_margin, render


def test_margin_is_zero_for_a_fault_the_outputs_cannot_see() -> None:
    p = twin_motors()  # position and rate out: f1 − f2 only moves i1 − i2
    v = np.array([1.0, -1.0, 0.0, 0.0])  # i1 − i2 direction
    f = np.linalg.lstsq(p.E, -p.A @ v, rcond=None)[0]  # A v + E f = 0 exactly, C v = 0
    assert np.allclose(p.A @ v + p.E @ f, 0) and np.allclose(p.C @ v, 0)
    assert fault_observability_margin(p.A, p.E, p.C) < 1e-12


def test_margin_is_large_for_an_observable_chain() -> None:
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    assert fault_observability_margin(A, B, np.array([[1.0, 0.0]])) > 0.1
    assert fault_observability_margin(A, B, np.array([[0.0, 1.0]])) < 1e-12  # position unseen


def _row(plant: str, outcome: str, theorem: str = "5.2") -> dict:
    return {"plant": plant, "theorem": theorem, "T": 0.01, "outcome": outcome, "seconds": 0.1,
            "decay": 50.0 if outcome == "certified" else None, "target": 50.0, "message": ""}


def test_checks_fail_on_a_false_proof_or_an_unexplained_undecided() -> None:
    margin = {"a": 1e-3, "blind": 1e-19}
    ok = _checks([_row("a", "certified"), _row("blind", "undecided")], margin, 0.01)
    assert [c.status for c in ok] == ["PASS", "PASS"]
    bad = _checks([_row("a", "proven infeasible"), _row("a", "undecided")], margin, 0.01)
    assert [c.status for c in bad] == ["FAIL", "FAIL"]
    assert "a 5.2 T=0.01" in bad[1].detail


def test_render_lists_every_cell() -> None:
    data = {"T=0.01": {"rows": [_row("a", "certified"), _row("blind", "undecided")],
                       "fault_observability": {"a": 1e-3, "blind": 1e-19}}}
    blocks = render(data)
    assert len(blocks[-1].rows) == 2 and "1 of 2 cells certified" in blocks[0].text
