"""Task sizing: cut the pending cases into Dask tasks of a sizeable, even duration.

A Dask task costs about a millisecond of scheduler, transfer and client work whatever it
holds, and a compiled-kernel case takes about as long (2–3 ms for 10 s at T = 1 ms), so one
task per case, or per handful of cases, spends as much time in Dask as in the cases. The
:class:`BatchPlanner` cuts the cases, in order, into tasks of about ``task_seconds`` of work
each (0.5 s by default), as they are submitted:

* **Cost of a case.** The median run time of the cases of its grid point in the latest batch
  that returned (the median, so the first case of a worker, which builds the controller and
  loads or compiles the kernel, does not count); before that, the seconds per closed-loop
  sample measured on another grid point of the same engine, QP and number format, times its
  samples; before any result, a prior per engine (:data:`PRIOR_STEP_S`, a little pessimistic).
* **Tail.** A task holds at most ``1 / (TAIL_SPREAD · threads)`` of the cases not yet
  submitted (guided self-scheduling), so tasks shrink towards the end and the workers finish
  together instead of one worker running a last long task alone.
* **Fixed size.** ``size`` (``--batch N``) overrides both: N consecutive cases per task.

A task may hold cases of several grid points (each carries its own cell resources), so a grid
of many points with few seeds each still makes sizeable tasks. The sizing only groups cases:
every case is a pure function of its definition, so the rows do not depend on it.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Mapping
from typing import Any

from sbw_design.campaign.case import CaseDef

__all__ = ["BatchPlanner", "PRIOR_STEP_S", "SETUP_S", "MAX_CASES", "TAIL_SPREAD"]

#: prior seconds per closed-loop sample by (engine, qp, fixed point), before any case is timed
PRIOR_STEP_S: Mapping[tuple[str, str, bool], float] = {
    ("c", "exact", False): 4e-7, ("c", "fgm", False): 2e-6,
    ("python", "daqp", False): 2e-4, ("python", "exact", False): 1e-4,
    ("python", "fgm", False): 4e-4, ("python", "fgm", True): 2e-3,
}
#: prior per-case set-up [s] (draws, perturbed plant and its ZOH matrices, sequences, summary)
SETUP_S = 1e-3
#: most cases in one task (bounds the size of one task's result message)
MAX_CASES = 2048
#: a task takes at most 1/(TAIL_SPREAD · threads) of the cases still to submit
TAIL_SPREAD = 4


def _kind(case: CaseDef) -> tuple[str, str, bool]:
    return case.engine, case.qp, case.bits is not None


def _steps(case: CaseDef) -> int:
    return max(1, round(case.duration / case.T))


class BatchPlanner:
    """Hands out the next task's cases (:meth:`next_batch`) and learns case costs from the
    rows that come back (:meth:`observe`). ``cases`` in the order they are to run."""

    def __init__(self, cases: list[CaseDef], threads: int, *, task_seconds: float = 0.5,
                 size: int | None = None) -> None:
        if size is not None and size < 1:
            raise ValueError(f"size must be >= 1, got {size}")
        self.cases, self.threads = cases, max(1, threads)
        self.task_seconds, self.size = task_seconds, size
        self.pos = 0
        self._cell_s: dict[str, float] = {}
        self._step_s: dict[tuple[str, str, bool], float] = {}

    @property
    def remaining(self) -> int:
        """Cases not yet handed out."""
        return len(self.cases) - self.pos

    def estimate(self, case: CaseDef) -> float:
        """Expected run time of ``case`` in ``run_case`` [s]."""
        got = self._cell_s.get(case.cell_id)
        if got is not None:
            return got
        kind = _kind(case)
        per_step = self._step_s.get(kind)
        if per_step is not None:
            return per_step * _steps(case)
        return SETUP_S + PRIOR_STEP_S.get(kind, max(PRIOR_STEP_S.values())) * _steps(case)

    def next_batch(self) -> list[CaseDef]:
        """The next task's cases (consecutive; empty when all are handed out)."""
        if self.size is not None:
            cap, budget = self.size, math.inf
        else:
            cap = min(MAX_CASES, math.ceil(self.remaining / (TAIL_SPREAD * self.threads)))
            budget = self.task_seconds
        out: list[CaseDef] = []
        spent = 0.0
        while self.pos < len(self.cases) and len(out) < cap:
            c = self.cases[self.pos]
            cost = self.estimate(c)
            if out and spent + cost > budget * (1 + 1e-9):  # (rounding of the sum)
                break
            out.append(c)
            spent += cost
            self.pos += 1
        return out

    def observe(self, rows: Iterable[Mapping[str, Any]], cases: Iterable[CaseDef]) -> None:
        """Learn from a returned batch: ``rows`` (with ``case_id``, ``runtime_s``, ``steps``,
        ``status``) of the task that held ``cases``."""
        by_id = {c.case_id: c for c in cases}
        times: dict[str, list[float]] = {}
        per_step: dict[tuple[str, str, bool], list[float]] = {}
        for r in rows:
            c = by_id.get(r["case_id"])
            if c is None or r["status"] != "ok" or not r.get("runtime_s", 0) > 0:
                continue
            times.setdefault(c.cell_id, []).append(float(r["runtime_s"]))
            per_step.setdefault(_kind(c), []).append(float(r["runtime_s"]) / _steps(c))
        for cell, ts in times.items():
            self._cell_s[cell] = statistics.median(ts)
        for kind, ps in per_step.items():
            self._step_s[kind] = statistics.median(ps)
