"""Compute the report: the section registry, the shared inputs and the (parallel) run.

Every section is one or more *parts*, each a module-level function ``(ctx, inputs) ->
Computed`` returning plain data (numbers, table rows, check outcomes, figure data; no prose,
no plotting). Work that several sections use (the repaired designs per theorem/plant/T, the
Table 5-2 word-length preparation, the gain file and C directories of the generated-C
sections) is a *shared* task computed once; a part names the shared tasks it needs and gets
their values in ``inputs``. The tasks form a small dependency graph run on a process pool (at
most ``workers`` in flight; ``workers = 1`` runs the same graph one task at a time). Each task
is a pure function of the run mode and its seeded generators (:meth:`Context.rng`), so the
results do not depend on the worker count or the order the tasks finish in.
"""

from __future__ import annotations

import multiprocessing
import os
import resource
import time
import traceback
from collections.abc import Callable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing.reduction import ForkingPickler
from types import MappingProxyType
from typing import Any

import numpy as np

from sbw_design.report.checks import Check, outcome

__all__ = ["Context", "Computed", "Task", "SectionSpec", "Progress", "TaskResult",
           "merge", "run_tasks", "default_workers"]


def _proxy(d: dict[str, Any]) -> MappingProxyType:
    return MappingProxyType(d)


def _reduce_proxy(m: MappingProxyType) -> tuple[Any, tuple[dict[str, Any]]]:
    """Read-only mappings (codegen programs hold them) cross the process boundary as dicts."""
    return _proxy, (dict(m),)


ForkingPickler.register(MappingProxyType, _reduce_proxy)


@dataclass(frozen=True)
class Context:
    """What a task may use: the run mode, the report's seed and the run's scratch directory
    (``work``: files shared between tasks, e.g. generated C; removed after the run)."""

    quick: bool
    seed: int = 20261213
    work: str = ""

    def rng(self, salt: int = 0) -> np.random.Generator:
        """A fresh generator seeded by the report seed and ``salt`` (one salt per use)."""
        return np.random.default_rng(self.seed + salt)


@dataclass(frozen=True)
class Computed:
    """What a section part computed: JSON-able data, its checks, and its figures' data
    (name -> ``{"kind": …, …}``, drawn by :mod:`sbw_design.report.figures`)."""

    data: dict[str, Any]
    checks: tuple[Check, ...] = ()
    figures: dict[str, dict[str, Any]] = field(default_factory=dict)


TaskFn = Callable[[Context, Mapping[str, Any]], Any]


@dataclass(frozen=True)
class Task:
    """A unit of work: a module-level function (picklable), the shared tasks it needs, and
    its expected duration on one core [s] (scheduling order and the progress bar's ETA)."""

    name: str
    fn: TaskFn
    needs: tuple[str, ...] = ()
    weight: float = 1.0


@dataclass(frozen=True)
class SectionSpec:
    """A report section: anchor id, title, its parts (run in this order of merging) and its
    render function (stored data -> blocks)."""

    id: str
    title: str
    parts: tuple[Task, ...]
    render: Callable[[Mapping[str, Any]], list[Any]]


def merge(parts: list[Computed]) -> Computed:
    """One section's result from its parts, in the parts' declared order."""
    data: dict[str, Any] = {}
    figs: dict[str, dict[str, Any]] = {}
    checks: list[Check] = []
    for p in parts:
        clash = set(data) & set(p.data)
        if clash:
            raise ValueError(f"section parts both set {sorted(clash)}")
        data.update(p.data)
        figs.update(p.figures)
        checks += p.checks
    return Computed(data, tuple(checks), figs)


@dataclass(frozen=True)
class TaskResult:
    """A finished task: its value (or the error text), its wall and CPU seconds (CPU: the
    worker and the programs it ran; it does not grow when the machine is busy), and when it
    started and ended [s from the run's start]."""

    name: str
    value: Any
    error: str
    seconds: float
    start: float
    end: float
    cpu: float = 0.0


@dataclass(frozen=True)
class Progress:
    """Progress of a run: tasks done / total, the ones running, expected seconds done / total."""

    done: int
    total: int
    running: tuple[str, ...]
    weight_done: float
    weight_total: float
    finished: str = ""


def default_workers() -> int:
    """One worker per core."""
    return max(1, os.cpu_count() or 1)


def _cpu() -> float:
    """CPU seconds of this process and of its finished children (compilers, Frama-C, CLI)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _call(fn: TaskFn, ctx: Context, inputs: Mapping[str, Any]
          ) -> tuple[Any, str, float, float]:
    """Run one task in a worker: (value, error text, wall seconds, CPU seconds)."""
    t0, c0 = time.perf_counter(), _cpu()
    try:
        value, err = fn(ctx, inputs), ""
    except Exception as exc:  # noqa: BLE001 - a failing task is reported, not hidden
        tb = "".join(traceback.format_exception(exc))[-4000:]
        value, err = None, f"{type(exc).__name__}: {exc}\n{tb}"
    return value, err, time.perf_counter() - t0, _cpu() - c0


def _init_worker() -> None:
    """Worker start-up: plotting without a display."""
    os.environ.setdefault("MPLBACKEND", "Agg")


_ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _pool(workers: int):
    """A spawn-context pool whose workers use one BLAS thread each (set before they import
    numpy; the parent's environment is restored afterwards)."""
    saved = {k: os.environ.get(k) for k in _ONE_THREAD}
    os.environ.update({k: "1" for k in _ONE_THREAD})
    try:
        with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                 mp_context=multiprocessing.get_context("spawn")) as ex:
            yield ex
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _ranks(tasks: dict[str, Task]) -> dict[str, float]:
    """Each task's weight plus the heaviest chain of tasks that wait for it (critical path
    first: a small task that a long one needs is started early)."""
    users: dict[str, list[str]] = {n: [] for n in tasks}
    for t in tasks.values():
        for d in t.needs:
            users[d].append(t.name)
    rank: dict[str, float] = {}

    def of(n: str, seen: tuple[str, ...] = ()) -> float:
        if n not in rank:
            if n in seen:
                raise ValueError(f"task graph has a cycle through {n}")
            rank[n] = tasks[n].weight + max((of(u, (*seen, n)) for u in users[n]), default=0.0)
        return rank[n]

    for n in tasks:
        of(n)
    return rank


def _ready(tasks: dict[str, Task], pending: set[str], done: dict[str, TaskResult],
           rank: dict[str, float]) -> list[str]:
    """Pending tasks whose needs are all done: the quick ones (under a second: they finish
    sections early, at no cost to the total) first, then the longest remaining chain."""
    ok = [n for n in pending if all(d in done for d in tasks[n].needs)]
    return sorted(ok, key=lambda n: (tasks[n].weight >= 1.0, -rank[n], n))


def _failed_need(task: Task, done: dict[str, TaskResult]) -> str:
    bad = [d for d in task.needs if done[d].error]
    return f"needs {', '.join(bad)}, which failed" if bad else ""


def run_tasks(ctx: Context, tasks: list[Task], *, workers: int,
              progress: Callable[[Progress], None] | None = None) -> dict[str, TaskResult]:
    """Run the task graph on ``workers`` processes; returns every task's result by name.

    A task whose needs failed is not run (its error names them). Raises ValueError when a
    need is unknown or the graph has a cycle.
    """
    by = {t.name: t for t in tasks}
    for t in tasks:
        unknown = [d for d in t.needs if d not in by]
        if unknown:
            raise ValueError(f"task {t.name} needs unknown {unknown}")
    rank = _ranks(by)
    pending, done = set(by), {}
    running: dict[Future, tuple[str, float]] = {}
    w_total = sum(t.weight for t in tasks)
    t0 = time.perf_counter()

    def report(finished: str = "") -> None:
        if progress:
            progress(Progress(len(done), len(by), tuple(n for n, _ in running.values()),
                              sum(by[n].weight for n in done), w_total, finished))

    with _pool(workers) as ex:
        report()
        while pending or running:
            for name in _ready(by, pending, done, rank):
                if len(running) >= workers:
                    break
                pending.discard(name)
                why = _failed_need(by[name], done)
                if why:
                    now = time.perf_counter() - t0
                    done[name] = TaskResult(name, None, why, 0.0, now, now)
                    continue
                inputs = {d: done[d].value for d in by[name].needs}
                running[ex.submit(_call, by[name].fn, ctx, inputs)] = (
                    name, time.perf_counter() - t0)
            if not running:
                continue
            report()
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in sorted(finished, key=lambda f: running[f][0]):
                name, start = running.pop(fut)
                value, err, secs, cpu = fut.result()
                done[name] = TaskResult(name, value, err, secs, start, time.perf_counter() - t0,
                                        cpu)
                report(name)
    return done


def failed_part(title: str, where: str, error: str) -> Computed:
    """The result of a part that raised: its error as data and one failed check."""
    head = error.splitlines()[0] if error else "failed"
    return Computed({"error": error},
                    (outcome(f"section '{title}' runs", "run the section", False, where,
                             head[:200]),))
