"""Shared pieces of the benchmarks (benchmarks/run.py): modes, results, machine info."""

from __future__ import annotations

import importlib.metadata as md
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

HERE = Path(__file__).resolve().parent
PLANT = "sbw2"
T_CTRL = 0.01  # s, controller period of the qp_step / instructions / fixed-point cases
T_LMI = 0.01  # s, the single Theorem 5.2 design


@dataclass(frozen=True)
class Sizes:
    """Repeats and problem sizes of one mode (full / quick / smoke)."""

    mode: str
    repeats: int
    sweep_points: int
    c_steps: int  # steps per timed C repeat
    qp_params: int  # distinct QP parameters the peers solve
    qp_iters: int | None  # embedded-QP iterations (None: mpc_qp default)
    callgrind_steps: int
    fixed_steps: int
    sim_duration: float
    sim_peer_repeats: int


MODES = {
    "full": Sizes("full", 7, 20, 20000, 200, None, 200, 20, 10.0, 3),
    "quick": Sizes("quick", 3, 5, 5000, 50, None, 50, 3, 0.5, 1),
    "smoke": Sizes("smoke", 1, 2, 200, 5, 5, 5, 2, 0.02, 1),
}


@dataclass
class Result:
    case: str
    ours: float | None
    peer: str | None
    peer_value: float | None
    unit: str
    speedup: float | None
    figure: str
    met: bool | None
    includes: str
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"case": self.case, "ours": self.ours, "peer": self.peer,
                "peer_value": self.peer_value, "unit": self.unit, "speedup": self.speedup,
                "figure": self.figure, "met": self.met, "includes": self.includes,
                "details": self.details}


# --------------------------------------------------------------------------------- helpers


def _median_time(fn: Callable[[], Any], repeats: int) -> tuple[float, list[float]]:
    """Median wall time (s) of ``fn()`` over ``repeats`` calls (and the list)."""
    ts = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), ts


def _ratio(peer: float | None, ours: float | None) -> float | None:
    if peer is None or ours is None or not ours > 0:
        return None
    return float(peer / ours)


def _version(pkg: str) -> str | None:
    try:
        return md.version(pkg)
    except md.PackageNotFoundError:
        return None


def _first_line(cmd: list[str]) -> str | None:
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return None
    text = (out.stdout or out.stderr).strip().splitlines()
    return text[0] if text else None


def machine() -> dict[str, Any]:
    """CPU, cores, load, python and the versions of every package the cases use."""
    cpu = platform.processor() or None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    pk = ("numpy", "scipy", "cvxpy", "clarabel", "scs", "osqp", "daqp", "casadi", "fxpmath")
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "load_avg_1_5_15": load,
            **{p: _version(p) for p in pk},
            "gcc": _first_line(["gcc", "--version"]),
            "valgrind": _first_line(["valgrind", "--version"])}


def _plant() -> Any:
    from sbw_design.model.plant import builtin

    return builtin(PLANT)


# --------------------------------------------------------------------------------- LMI

