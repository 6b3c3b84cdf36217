"""Section: the plants and the δ-operator discretisation (thesis §5.2, (3-10))."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sbw_design.report.checks import outcome
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Figure, Para, Table

ID = "plant"
TITLE = "Plants and the δ-operator discretisation"
TS = (0.1, 0.01, 1e-3, 1e-4, 1e-5)


def _fmt(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}g}"


def compute(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Parameters, δ vs q conditioning over T, c2delta vs python-control, Bode data."""
    import control

    from sbw_design.model.delta import c2delta, conditioning_report
    from sbw_design.model.plant import builtin

    p2, p6 = builtin("sbw2"), builtin("sbw6")
    params = [{"name": q.name, "value": q.value, "unit": q.unit, "source": q.source}
              for q in (*p2.params, *p6.params)]
    rows = conditioning_report(p2, list(TS))
    d_ok = all(0.5 < r.delta_max_abs / np.abs(p2.A).max() < 1.5 for r in rows)
    q_bits = [r.q_bits for r in rows]
    q_ok = all(b > a + 3 for a, b in zip(q_bits, q_bits[1:], strict=False))
    errs = []
    for T in TS[:4]:
        d = c2delta(p6, T)
        sysd = control.c2d(p6.to_statespace(), T, method="zoh")
        errs.append(float(np.abs(d.shift().A - sysd.A).max()))
    w = np.logspace(-1, 3, 400)
    bode = {"w": w.tolist(), "plants": {}}
    for p in (p2, p6):
        resp = np.asarray(control.frequency_response(p.to_statespace(), w).complex).ravel()
        bode["plants"][p.name] = {"mag_db": (20 * np.log10(np.abs(resp))).tolist(),
                                  "phase_deg": (np.unwrap(np.angle(resp)) * 180 / np.pi).tolist()}
    checks = (
        outcome("δ-model coefficients stay O(1) while q-model coefficients crowd at 1 as T → 0 "
                "(thesis §5.2 motivation)", "conditioning_report on sbw2, T = 0.1 … 1e-5",
                d_ok and q_ok, "#plant"),
        outcome("c2delta's q twin equals python-control c2d (ZOH) on sbw6",
                "max |A_q − c2d(A)| over T = 0.1 … 1e-4", max(errs) < 1e-9, "#plant",
                f"max error {max(errs):.2e}"))
    data = {"parameters": params, "conditioning_sbw2": [r.__dict__ for r in rows],
            "c2delta_vs_control_c2d_max_abs_error_sbw6": errs}
    return Computed(data, checks, {"plant_bode.png": {"kind": "bode", **bode}})


def render(data: Mapping[str, Any]) -> list[Block]:
    """Parameter table, conditioning table, Bode figure."""
    return [
        Para("sbw2 is the identified front-wheel model of thesis (3-10) (J = 2.55 kg·m², "
             "b = 12.80 N·m·s/rad, H = 86 N·m/V). sbw6 is our own six-state actuation chain; "
             "the thesis never gives the 6-state model behind its 6-entry gains. Its parameters "
             "are assumptions chosen so that its low-frequency response equals sbw2's."),
        Table(("parameter", "value", "unit", "source"),
              tuple((q["name"], _fmt(q["value"]), q["unit"], q["source"])
                    for q in data["parameters"]),
              caption="Plant parameters (sbw2 first, then sbw6)"),
        Table(("T [s]", "max|A_δ|", "bits to resolve A_δ", "max|A_q − I|",
               "bits to resolve A_q"),
              tuple((f"{r['T']:g}", _fmt(r["delta_max_abs"]), f"{r['delta_bits']:.1f}",
                     _fmt(r["q_dist_identity"]), f"{r['q_bits']:.1f}")
                    for r in data["conditioning_sbw2"]),
              caption="sbw2: δ coefficients stay O(1) as T shrinks; q coefficients crowd at 1"),
        Figure("plant_bode.png", "Frequency responses (python-control): sbw6 matches sbw2 "
                                 "below ~5 rad/s and adds resonances near 11 and 33 Hz"),
    ]


PARTS = (Task("plant", compute, weight=1.0),)
