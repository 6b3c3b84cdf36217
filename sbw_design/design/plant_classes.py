"""Held-out plant classes × theorems × T: what the plant-aware repaired designs do.

None of these plants was used to tune the defaults (:mod:`sbw_design.design.plant_aware`).
:func:`table` designs every (class, theorem, T) with ``DesignOptions(auto=True)`` (the default
of ``sbw-design synth``) and returns plain rows: outcome ("certified", "proven infeasible",
"undecided"), design time [s], decay reached and its target [1/s]. :func:`markdown` renders
them; ``python -m sbw_design.design.plant_classes`` prints the table of docs/lmi.md.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from sbw_design.model.plant import Plant, builtin

THEOREMS = ("5.1", "5.2", "5.3")
PERIODS = (0.01, 0.001)


def dc_motor() -> Plant:
    """DC-motor actuator: current [A], rate [rad/s], angle [rad]; R/L = 1000 1/s (fast current
    loop), voltage in, angle out."""
    R, Lm, K, J, b = 1.0, 1e-3, 0.05, 1e-4, 1e-4
    A = np.array([[-R / Lm, -K / Lm, 0.0], [K / J, -b / J, 0.0], [0.0, 1.0, 0.0]])
    B = np.array([[1 / Lm], [0.0], [0.0]])
    return Plant.create("dc-motor", A, B, np.array([[0.0, 0.0, 1.0]]), B)


def lightly_damped() -> Plant:
    """A ζ = 0.005, 20 rad/s mode behind a 50 1/s actuator lag; position out."""
    w, z = 20.0, 0.005
    A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * z * w, 1.0], [0.0, 0.0, -50.0]])
    B = np.array([[0.0], [0.0], [50.0]])
    return Plant.create("lightly-damped", A, B, np.array([[1.0, 0.0, 0.0]]), B)


def front_wheel_mrad() -> Plant:
    """The identified front wheel (sbw2) with angle and rate in mrad, mrad/s."""
    p = builtin("sbw2")
    S = np.diag([1e3] * p.n)
    Si = np.linalg.inv(S)
    return Plant.create("sbw2-mrad", S @ p.A @ Si, S @ p.B, 1e3 * p.C @ Si, S @ p.E)


def double_integrator() -> Plant:
    """A rigid rack: position, rate; force in, position out (two poles at 0)."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    return Plant.create("double-integrator", A, B, np.array([[1.0, 0.0]]), B)


def unstable_pendulum() -> Plant:
    """An inverted-pendulum-like unstable pair (poles ±3.1 1/s) behind a 20 1/s lag."""
    A = np.array([[0.0, 1.0, 0.0], [9.81, -0.1, 2.0], [0.0, 0.0, -20.0]])
    B = np.array([[0.0], [0.0], [20.0]])
    return Plant.create("unstable", A, B, np.array([[1.0, 0.0, 0.0]]), B)


def twin_motors(outputs: str = "position-rate") -> Plant:
    """Two motors on one rack (redundant actuator): currents i1, i2, rack rate and position;
    two voltages in; out: position and rate (the fault difference f1 − f2 only moves the
    unmeasured i1 − i2: not detectable by a fault estimator) or ``"position-i1"``."""
    R, Lm, K, M, b = 1.0, 2e-3, 0.5, 2.0, 5.0
    A = np.array([[-R / Lm, 0.0, -K / Lm, 0.0], [0.0, -R / Lm, -K / Lm, 0.0],
                  [K / M, K / M, -b / M, 0.0], [0.0, 0.0, 1.0, 0.0]])
    B = np.array([[1 / Lm, 0.0], [0.0, 1 / Lm], [0.0, 0.0], [0.0, 0.0]])
    C = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]])
    if outputs == "position-i1":
        C = np.array([[0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]])
    return Plant.create(f"twin-motors-{outputs}", A, B, C, B)


def random_stable(seed: int = 11, n: int = 5) -> Plant:
    """A seeded random stable 5-state plant in random units, one input, two outputs."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(n)
    B, C = rng.standard_normal((n, 1)), rng.standard_normal((2, n))
    S = np.diag(10 ** rng.uniform(-2, 2, n))
    Si = np.linalg.inv(S)
    return Plant.create("random-stable", S @ A @ Si, S @ B, C @ Si, S @ B)


CLASSES: dict[str, Callable[[], Plant]] = {
    "dc-motor": dc_motor, "lightly-damped": lightly_damped, "sbw2-mrad": front_wheel_mrad,
    "sbw6": lambda: builtin("sbw6"), "double-integrator": double_integrator,
    "unstable": unstable_pendulum, "twin-motors (pos, rate out)": twin_motors,
    "twin-motors (pos, i1 out)": lambda: twin_motors("position-i1"),
    "random-stable": random_stable,
}


@dataclass(frozen=True)
class Row:
    """One design: plant class, theorem, T [s], outcome, design time [s], decay reached and
    target [1/s] (None when no design), and the first 160 characters of the message."""

    plant: str
    theorem: str
    T: float
    outcome: str
    seconds: float
    decay: float | None
    target: float | None
    message: str = ""


def one(plant_class: str, theorem: str, T: float) -> Row:
    """Design one cell with the plant-aware defaults (the default of ``sbw-design synth``)."""
    from sbw_design.design.synth import DesignInfeasible, DesignOptions, DesignUndecided, design

    p = CLASSES[plant_class]()
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gf = design(p, theorem, "repaired", T, DesignOptions(auto=True))
        s = gf.design.get("decay_search") or {}
        ok = bool(gf.certificate.get("holds")) and bool(gf.claims)
        return Row(plant_class, theorem, T, "certified" if ok else "undecided",
                   time.perf_counter() - t0, float(gf.design["decay"]), s.get("target"))
    except DesignUndecided as exc:
        return Row(plant_class, theorem, T, "undecided", time.perf_counter() - t0, None, None,
                   str(exc)[:160])
    except DesignInfeasible as exc:
        return Row(plant_class, theorem, T, "proven infeasible", time.perf_counter() - t0,
                   None, None, str(exc)[:160])


def table(classes: Sequence[str] = tuple(CLASSES), theorems: Sequence[str] = THEOREMS,
          periods: Sequence[float] = PERIODS) -> list[dict]:
    """Every (class, theorem, T) as plain dicts (see :class:`Row`), in that order."""
    return [asdict(one(c, th, T)) for c in classes for th in theorems for T in periods]


def summary(rows: Sequence[dict]) -> dict[str, float]:
    """Counts per outcome and the certified fraction (%)."""
    out: dict[str, float] = {k: 0 for k in ("certified", "proven infeasible", "undecided")}
    for r in rows:
        out[r["outcome"]] += 1
    out["certified_percent"] = 100.0 * out["certified"] / max(len(rows), 1)
    return out


def markdown(rows: Sequence[dict]) -> str:
    """The rows as a markdown table plus a one-line summary."""
    head = ("| plant class | theorem | T [s] | outcome | decay [1/s] | target [1/s] | time [s] |\n"
            "|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        dec = "–" if r["decay"] is None else f"{r['decay']:.4g}"
        tgt = "–" if r["target"] is None else f"{r['target']:.4g}"
        lines.append(f"| {r['plant']} | {r['theorem']} | {r['T']:g} | {r['outcome']} | {dec} | "
                     f"{tgt} | {r['seconds']:.2f} |")
    s = summary(rows)
    lines.append("")
    lines.append(f"{int(s['certified'])} of {len(rows)} certified "
                 f"({s['certified_percent']:.0f} %), {int(s['proven infeasible'])} proven "
                 f"infeasible, {int(s['undecided'])} undecided.")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the markdown table (all classes, theorems, T)."""
    del argv
    sys.stdout.write(markdown(table()) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
