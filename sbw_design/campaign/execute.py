"""Run a campaign on Dask: design once, scatter batches of cases, write results as they come.

:func:`run_campaign` (what ``sbw-design campaign`` calls):

1. takes an exclusive lock on DIR (``DIR/.lock``), writes ``DIR/campaign.json``;
2. enumerates the cases and drops those with a row already (resume; ``retry_failed`` re-runs
   the failed ones too);
3. starts a ``LocalCluster`` (processes, one thread each, ``workers`` of them; default: the
   CPUs this process may use; Dask's statistical profiler off, there is no dashboard to show
   it) or connects to ``scheduler`` (``tcp://host:port``);
4. designs the gains the remaining cases need, once per (plant, T, theorem), before any case
   is scattered (:mod:`sbw_design.campaign.designs`);
5. submits batches of consecutive cases, sized by :class:`~sbw_design.campaign.batching.
   BatchPlanner` to about ``task_seconds`` of work each (Dask task key = hash of the case
   ids, so the task is pure: if a worker dies, the scheduler re-runs its tasks elsewhere),
   through a sliding window of in-flight tasks, and hands every finished batch to a
   :class:`Writer` that appends Parquet parts (:mod:`sbw_design.campaign.store`) every
   ``flush_rows`` rows or ``flush_seconds`` s, skipping ids already written;
6. on Ctrl-C (KeyboardInterrupt) flushes what has arrived and shuts the cluster down; at the
   end merges the parts (:func:`~sbw_design.campaign.store.compact`).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import math
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from codegen.atomic import write_text
from sbw_design.campaign import store
from sbw_design.campaign.batching import BatchPlanner
from sbw_design.campaign.case import CaseDef, enumerate_cases
from sbw_design.campaign.designs import design_all
from sbw_design.campaign.runner import CellResources, resources_for, run_batch
from sbw_design.campaign.spec import CampaignSpec
from sbw_design.design.gainfile import tool_version
from sbw_design.errors import InputError, SbwError

__all__ = ["ExecOptions", "Outcome", "Writer", "run_campaign", "campaign_lock",
           "default_workers", "CampaignIncomplete"]


class CampaignIncomplete(SbwError):
    """Some cases were lost to infrastructure failures (re-run the command to run them)."""

    exit_code = 1


@dataclass(frozen=True)
class ExecOptions:
    """How to execute: ``scheduler`` address (None: a LocalCluster of ``workers`` processes;
    with an address, ``workers`` is how many workers to wait for), ``batch`` cases per task
    (None: automatic, tasks of about ``task_seconds`` of work), ``retry_failed`` re-runs
    failed cases, flush policy [rows, s], ``window`` in-flight tasks (None: 4 per worker
    thread)."""

    scheduler: str | None = None
    workers: int | None = None
    batch: int | None = None
    task_seconds: float = 0.5
    retry_failed: bool = False
    flush_rows: int = 4096
    flush_seconds: float = 5.0
    window: int | None = None


@dataclass(frozen=True)
class Outcome:
    """Counts of a campaign run (``skipped``: already had a row; ``lost``: no row because
    their task failed outside the case, e.g. a worker died too often)."""

    total: int
    skipped: int
    ran: int
    ok: int
    failed: int
    lost: int
    seconds: float
    threads: int


def default_workers() -> int:
    """CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@contextmanager
def campaign_lock(out_dir: Path) -> Iterator[None]:
    """Exclusive use of DIR (InputError naming ``-o`` when another campaign holds it)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(out_dir / ".lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError("-o", f"{out_dir} is in use by another running campaign") from None
        yield
    finally:
        os.close(fd)


class Writer:
    """Buffers result rows and appends them as Parquet parts; skips ids already written."""

    def __init__(self, out_dir: Path, campaign: str, known: set[str], flush_rows: int,
                 flush_seconds: float) -> None:
        self.out_dir, self.campaign = out_dir, campaign
        self.known = set(known)
        self.flush_rows, self.flush_seconds = flush_rows, flush_seconds
        self.buffer: list[dict[str, Any]] = []
        self.last = time.monotonic()
        self.ok = self.failed = 0

    def add(self, rows: list[dict[str, Any]]) -> None:
        for r in rows:
            if r["case_id"] in self.known:
                continue
            self.known.add(r["case_id"])
            self.buffer.append({**r, "campaign": self.campaign})
            if r["status"] == "ok":
                self.ok += 1
            else:
                self.failed += 1
        if (len(self.buffer) >= self.flush_rows
                or time.monotonic() - self.last >= self.flush_seconds):
            self.flush()

    def flush(self) -> None:
        if self.buffer:
            store.write_part(self.out_dir, self.buffer)
            self.buffer = []
        self.last = time.monotonic()


#: Dask settings of the local cluster's workers (the nannies pass them on to the worker
#: processes): no statistical profiler (it samples every thread's stack every 10 ms for a
#: dashboard there is none of), and glibc's default heap trimming instead of Dask's
#: ``MALLOC_TRIM_THRESHOLD_=65536``, which hands the heap back to the OS after every case and
#: page-faults it in again for the next (measured 25 % on a 10 s, 1 ms compiled-kernel case)
_LOCAL_WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                        "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


@contextmanager
def _client(opts: ExecOptions) -> Iterator[tuple[Any, int]]:
    """A Dask client and the number of worker threads."""
    import dask
    from dask.distributed import Client, LocalCluster

    if opts.scheduler:
        try:
            client = Client(opts.scheduler, timeout="30s")
        except OSError as exc:
            raise InputError("--scheduler", f"cannot reach {opts.scheduler}: {exc}") from None
        try:
            client.wait_for_workers(opts.workers or 1, timeout=120)
            yield client, max(1, sum(client.nthreads().values()))
        finally:
            client.close()
        return
    n = opts.workers or default_workers()
    with dask.config.set(_LOCAL_WORKER_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        yield client, n
    finally:
        client.close(timeout=10)
        cluster.close(timeout=10)


def _batch_key(batch: list[CaseDef]) -> str:
    h = hashlib.sha256("".join(c.case_id for c in batch).encode()).hexdigest()
    return f"sbw-cases-{h[:24]}"


def _write_manifest(spec: CampaignSpec, out_dir: Path, n_cases: int) -> None:
    data = {"schema": "sbw-design/campaign/v1", "tool_version": tool_version(),
            "cases": n_cases, "spec": spec.to_dict()}
    write_text(out_dir / "campaign.json", json.dumps(data, indent=2, default=str) + "\n")


def _submit_all(client: Any, planner: BatchPlanner, res: dict[str, CellResources],
                window: int, writer: Writer, tick: Callable[[int], None]) -> int:
    """Run the planner's batches through a window of in-flight tasks; returns the number of
    lost cases."""
    from dask.distributed import as_completed

    batches: dict[str, list[CaseDef]] = {}
    ac = as_completed()

    def submit_next() -> None:
        b = planner.next_batch()
        if b:
            key = _batch_key(b)
            batches[key] = b
            cells = {c.cell_id: res[c.cell_id] for c in b}
            ac.add(client.submit(run_batch, b, cells, key=key, pure=False))

    for _ in range(window):
        submit_next()
    lost = 0
    for fut in ac:
        b = batches.pop(fut.key)
        try:
            rows = fut.result()
        except Exception as exc:  # noqa: BLE001 - infrastructure failure: cases stay missing
            lost += len(b)
            logging.getLogger("sbw_design.campaign").warning("task %s lost: %s", fut.key, exc)
            tick(len(b))
        else:
            planner.observe(rows, b)
            writer.add(rows)
            tick(len(rows))
        fut.release()
        submit_next()
    return lost


def _resources(todo: list[CaseDef], out: Path,
               log: Callable[[str], None]) -> dict[str, CellResources]:
    """Design the gains the cases need (once per (plant, T, theorem)) and the resources of
    every grid point (client side, before anything is scattered)."""
    designs = design_all(todo, out, on_design=lambda d: log(
        f"gains {d.key[0][:21]} T={d.key[1]:g} Theorem {d.key[2]}: "
        + ("ok" if d.error is None else d.error)))
    res: dict[str, CellResources] = {}
    for c in todo:
        if c.cell_id not in res:
            res[c.cell_id] = resources_for(c, designs)
    return res


def run_campaign(spec: CampaignSpec, out_dir: str | Path, opts: ExecOptions | None = None,
                 *, progress: Any = None, log: Callable[[str], None] = print) -> Outcome:
    """Run the missing cases of ``spec`` into ``out_dir`` (see the module docstring).

    ``progress``: an object with ``start(total)``, ``advance(n)`` and ``stop()`` (rich progress
    in the CLI), or None.
    """
    opts = opts or ExecOptions()
    out = Path(out_dir)
    t0 = time.perf_counter()
    with campaign_lock(out):
        cases = enumerate_cases(spec)
        _write_manifest(spec, out, len(cases))
        known = store.done_ids(out, ok_only=opts.retry_failed)
        todo = [c for c in cases if c.case_id not in known]
        skipped = len(cases) - len(todo)
        if not todo:
            log(f"all {len(cases)} cases have results in {store.results_dir(out)}")
            return Outcome(len(cases), skipped, 0, 0, 0, 0, time.perf_counter() - t0, 0)
        log(f"{len(cases)} cases, {skipped} with results, {len(todo)} to run")
        writer = Writer(out, spec.name, known, opts.flush_rows, opts.flush_seconds)
        with _client(opts) as (client, threads):  # connect first: a bad address fails fast
            res = _resources(todo, out, log)
            planner = BatchPlanner(todo, threads, task_seconds=opts.task_seconds,
                                   size=opts.batch)
            window = opts.window or 4 * threads
            log(f"{len(todo)} cases in tasks of "
                + (f"{opts.batch} cases" if opts.batch else f"≈ {opts.task_seconds:g} s")
                + f" on {threads} worker thread(s)")
            if progress is not None:
                progress.start(len(todo))
            try:
                lost = _submit_all(client, planner, res, window, writer,
                                   progress.advance if progress is not None else (lambda n: None))
            finally:
                writer.flush()
                if progress is not None:
                    progress.stop()
        store.compact(out)
    secs = time.perf_counter() - t0
    return Outcome(len(cases), skipped, writer.ok + writer.failed, writer.ok, writer.failed,
                   lost, secs, threads)


def rate_text(done: int, seconds: float) -> str:
    """"12.3 cases/s" (or "–" before the first case)."""
    if done <= 0 or seconds <= 0 or not math.isfinite(seconds):
        return "–"
    return f"{done / seconds:.3g} cases/s"
