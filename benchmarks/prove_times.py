"""Frama-C EVA analysis time per C target and controller (``sbw-design prove``).

Every controller (δ-MPC FTC of §5.4, q-MPC, classic MPC, minimax δ-MPC of §5.5, PD) on sbw2
at T = 0.01 s (repaired Theorem 5.2 gains, decay 30 1/s; minimax: Theorem 5.3 gains K, L, H),
emitted by ``sbw-design codegen`` for every C target with its default QP realisation, then
analysed by :func:`codegen.prove.prove`. Reported per (controller, target):
the wall time of the analysis [s], the verdict, the alarm count and the statement coverage of
``sbw_ctrl_step``; the figure to reach is < 120 s per analysis. A missing Frama-C raises (a
benchmark whose measuring path fails must fail, not fall back).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.common import Result

CONTROLLERS = ("delta-mpc", "q-mpc", "classic-mpc", "minimax", "pd")
#: gain file each controller reads (minimax needs Theorem 5.3's K, L, H)
GAINS = {"minimax": "g53.json"}
TARGETS = ("c-double", "c-float", "c-fixed16", "c-fixed32")
LIMIT_S = 120.0


def _cli(*args: str, cwd: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "sbw_design", *args], cwd=cwd,
                       capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        raise RuntimeError(f"sbw-design {' '.join(args)} failed: {r.stderr.strip()[-500:]}")


def case_prove(mode: str, tmp: Path) -> list[Result]:
    """One result per (controller, target); smoke mode: the PD controller on c-fixed16 only."""
    from codegen.prove import prove

    if shutil.which("frama-c") is None:
        raise RuntimeError("prove_times: frama-c not installed (apt-get install frama-c-base)")
    _cli("synth", "--theorem", "5.2", "--plant", "sbw2", "--T", "0.01", "--decay", "30",
         "-o", "g.json", cwd=tmp)
    _cli("synth", "--theorem", "5.3", "--plant", "sbw2", "--T", "0.01", "-o", "g53.json",
         cwd=tmp)
    pairs = [(c, t) for c in CONTROLLERS for t in TARGETS]
    if mode == "smoke":
        pairs = [("pd", "c-fixed16")]
    out = []
    for controller, target in pairs:
        d = tmp / f"prove-{controller}-{target}"
        _cli("codegen", "--gains", GAINS.get(controller, "g.json"), "--target", target,
             "--controller", controller, "-o", str(d), cwd=tmp)
        t0 = time.perf_counter()
        res = prove(d)
        dt = time.perf_counter() - t0
        out.append(Result(
            f"prove_time/{controller}/{target}", dt, None, None, "s", None,
            f"EVA analysis < {LIMIT_S:g} s", dt < LIMIT_S,
            f"`sbw-design codegen --target {target} --controller {controller}` (default QP), "
            "then codegen.prove.prove on the directory (driver generation + frama-c -eva)",
            {"verdict": res.verdict[:200], "alarms": len(res.alarms),
             "step_coverage": res.step_coverage, "analyser": res.analyser}))
    return out
