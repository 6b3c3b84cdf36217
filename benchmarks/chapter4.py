"""Chapter 4 scheme benchmarks: closed-loop speed of each scheme and swarm vs exact QP.

Usage::

    python benchmarks/chapter4.py [--quick] [--json]

Prints a markdown table (or JSON):

* ``steps_per_s/<controller>``: one closed-loop run on sbw2 with the default vehicle through
  the controller's own section scenario (§4.3 f2 for the ATSKF schemes, §4.4 f1 for the SMPC
  ones), T = 0.01 s, one core, steps divided by the wall time of :func:`run_controller` (the
  Chapter 5 δ-MPC FTC on §5.4 f1 is the reference row);
* ``smpc_gap``: SMPC with chaotic PSO (seed 0) with ``compare_qp`` on: each sample the same
  SMPC problem is also solved exactly as a QP; the swarm's cost gap (absolute and relative to
  the optimum, median and 95th percentile) and the time per sample of each.

Numbers depend on the machine and its load (the load average is printed with them).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from sbw_design.control.ch4.smpc import SMPC, SMPCSettings  # noqa: E402
from sbw_design.model.plant import builtin  # noqa: E402
from sbw_design.sim.closedloop import simulate_loop  # noqa: E402
from sbw_design.sim.run import design_gains, run_controller  # noqa: E402

T = 0.01
ROWS = (("delta-mpc", "5.4", "f1"), ("atskf-mpc", "4.3", "f2"), ("ch4-mpc", "4.3", "f2"),
        ("smpc-qp", "4.4", "f1"), ("smpc-cpso", "4.4", "f1"))


def steps_per_second(duration: float) -> list[dict[str, Any]]:
    """Closed-loop steps per second of each scheme (see the module docstring)."""
    plant = builtin("sbw2")
    out = []
    for controller, section, scenario in ROWS:
        gains = design_gains("5.2", plant, T) if controller == "delta-mpc" else None
        t0 = time.perf_counter()  # the δ-MPC's LMI design is excluded
        run = run_controller(plant, controller, scenario, T=T, duration=duration,
                             section=section, gains=gains)
        dt = time.perf_counter() - t0
        n = len(run.result.t)
        out.append({"controller": controller, "section": section, "scenario": scenario,
                    "steps": n, "seconds": dt, "steps_per_s": n / dt,
                    "mae": run.summary["metrics"]["mae"]})
    return out


def swarm_gap(duration: float) -> dict[str, Any]:
    """Swarm cost vs the exact QP's on the same SMPC problems along one closed-loop run."""
    plant = builtin("sbw2")
    ctl = SMPC(plant, T, replace(SMPCSettings(), compare_qp=True),
               rng=np.random.default_rng(0))
    simulate_loop(plant, ctl, "f1", T=T, duration=duration, section="4.4")
    return ctl.gap_summary()


def markdown(rows: list[dict[str, Any]], gap: dict[str, Any]) -> str:
    lines = [f"Load average {os.getloadavg()[0]:.2f}; sbw2, T = {T} s, one core.", "",
             "| controller | section, scenario | steps | s | steps/s | MAE [rad] |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['controller']} | §{r['section']} {r['scenario']} | {r['steps']} | "
              f"{r['seconds']:.2f} | {r['steps_per_s']:.0f} | {r['mae']:.3g} |" for r in rows]
    lines += ["", "SMPC with chaotic PSO against the exact QP of the same problem, per sample:",
              "", "| quantity | value |", "|---|---|"]
    lines += [f"| {k} | {v:.3g} |" for k, v in gap.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 s runs instead of 10 s")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    duration = 2.0 if a.quick else 10.0
    rows, gap = steps_per_second(duration), swarm_gap(duration)
    print(json.dumps({"rows": rows, "smpc_gap": gap}, indent=1) if a.json
          else markdown(rows, gap))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
