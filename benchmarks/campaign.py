"""Campaign benchmarks: closed-loop steps/s per core, cases/s on 1 and 2 workers, overhead.

Usage::

    python benchmarks/campaign.py [--quick] [--json] [--repeat N] [--campaign-only]

Prints a markdown table (or JSON). Cases:

* ``steps_per_s/<engine>``: one closed-loop run of the δ-MPC FTC (scheme 5.4, Theorem 5.2
  gains, Ny = 20, Nu = 4) on sbw2 with the default vehicle, fault f1 of §5.4, T = 1 ms, on one
  core: ``python`` = the reference (:func:`sbw_design.sim.closedloop.simulate_loop`, DAQP per
  step), ``python-exact`` = the same with the exact active-set QP in Python (the kernel's
  twin), ``python-fgm`` = with the expanded fixed-iteration QP, ``c-exact`` / ``c-fgm`` = the
  compiled kernel (:func:`sbw_design.sim.kernel.simulate_kernel`) with either QP
  (compilation excluded, cache warm);
* ``cases_per_s/<n>w``: a campaign of 4 000 identical-cost cases (engine c, exact QP,
  δ-MPC, 10 s at T = 1 ms, the run length of the campaign file example in docs/formats.md:
  10 000 samples, ≈ 2 ms each in ``run_case``; 600 cases of 2 s with ``--quick``) run by
  :func:`sbw_design.campaign.execute.run_campaign` with the options ``sbw-design campaign``
  uses by default (automatic task sizing), on a LocalCluster of n = 1, 2 worker processes;
  the steady-state rate over the second half of the results, timed per case by the
  ``finished_at`` of its row (cluster start, worker imports, kernel loading, design and
  summary excluded; the tail of the campaign, its last and shortest tasks, included), and
  the scaling efficiency rate(2) / (2 · rate(1));
* ``overhead_per_case``: (campaign time per case on 1 worker − plain loop time per case) for
  the same cases, the plain loop being :func:`sbw_design.campaign.runner.run_case` over them in
  this process (warm: program built and kernel loaded first); in ms and in % of the plain
  per-case time. It includes the CPU the client, the scheduler and the worker's own threads
  take from the one core the worker runs on; ``dask_share_per_case`` is the part of the
  campaign's wall time per case not spent in ``run_case`` on the worker (scheduling,
  transfer, writing the results).

The plain loop, the 1-worker and the 2-worker campaign are measured one after the other,
``--repeat`` times (default 3; other work on the machine comes and goes), and each figure is
the median over the rounds; the details give every round.

Numbers depend on the machine and its load (the load average is printed with them, and
``load_average_before`` is the one at the start).
"""

from __future__ import annotations

import os

# one BLAS thread per process (a core per worker, as Dask's nanny sets for its workers):
# multithreaded OpenBLAS on these 16×16 matrix exponentials is 100× slower on a busy machine
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

T_LOOP = 0.001  # s


def _program(T: float, settings: Any = None) -> Any:
    from sbw_design.control.controllers import build_program
    from sbw_design.model.delta import c2delta
    from sbw_design.model.plant import builtin
    from sbw_design.sim.run import design_gains

    p = builtin("sbw2")
    return build_program("delta-mpc", c2delta(p, T), design_gains("5.2", p, T),
                         settings=settings)


def steps_with_limits_active(quick: bool) -> list[dict[str, Any]]:
    """The QP-heavy case: Table 5-3's Ny = 6, Nu = 2 at T = 10 ms (the |u|, |Δu| limits are
    active in most samples, 10 plant substeps per sample)."""
    from codegen.program import expand_qp
    from mpc_qp.settings import MPCSettings
    from sbw_design.control.adapter import ProgramController
    from sbw_design.model.plant import builtin
    from sbw_design.sim.closedloop import simulate_loop
    from sbw_design.sim.kernel import compile_loop, simulate_kernel

    T, dur = 0.01, 10.0
    p, prog = builtin("sbw2"), _program(T, MPCSettings(Ny=6, Nu=2))
    loops = {"c-exact": compile_loop(prog, qp="exact"), "c-fgm": compile_loop(expand_qp(prog))}
    rows = []
    for name in ("python", "c-exact", "c-fgm"):
        if name == "python":
            def fn() -> Any:
                return simulate_loop(p, ProgramController(prog), "table5-3", section="5.5",
                                     T=T, duration=dur)
        else:
            def fn(lp: Any = loops[name]) -> Any:
                return simulate_kernel(p, lp, "table5-3", section="5.5", T=T, duration=dur)
        fn()
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        n = round(dur / T)
        rows.append({"case": f"steps_per_s_limits_active/{name}", "value": n / dt,
                     "unit": "steps/s", "details": f"{n} steps in {dt:.3f} s (δ-MPC, Ny = 6, "
                                                   f"Nu = 2, Table 5-3, T = 10 ms)"})
    return rows


def steps_per_second(quick: bool) -> list[dict[str, Any]]:
    """Closed-loop samples per second on one core, per engine."""
    from codegen.program import expand_qp
    from sbw_design.campaign.runner import EvaluatorController
    from sbw_design.control.adapter import ProgramController
    from sbw_design.model.plant import builtin
    from sbw_design.sim.closedloop import simulate_loop
    from sbw_design.sim.kernel import compile_loop, simulate_kernel
    from sbw_design.sim.kernel_ops import ExactQPController

    p, prog = builtin("sbw2"), _program(T_LOOP)
    ex = expand_qp(prog)
    loops = {"fgm": compile_loop(ex), "exact": compile_loop(prog, qp="exact")}
    for lp in loops.values():
        simulate_kernel(p, lp, "f1", T=T_LOOP, duration=0.1)  # load the library
    rows = []
    short = 0.5 if quick else 2.0

    def py(ctl: Any) -> Any:
        return lambda d: simulate_loop(p, ctl, "f1", T=T_LOOP, duration=d)

    def c(qp: str) -> Any:
        return lambda d: simulate_kernel(p, loops[qp], "f1", T=T_LOOP, duration=d)

    runs = (("python", py(ProgramController(prog)), short),
            ("python-exact", py(EvaluatorController(ExactQPController(prog))), short),
            ("python-fgm", py(ProgramController(ex)), short),
            ("c-exact", c("exact"), 10.0), ("c-fgm", c("fgm"), 10.0))
    for name, fn, dur in runs:
        best = float("inf")
        for _ in range(3 if name.startswith("c-") and not quick else 1):
            t0 = time.perf_counter()
            fn(dur)
            best = min(best, time.perf_counter() - t0)
        n = round(dur / T_LOOP)
        rows.append({"case": f"steps_per_s/{name}", "value": n / best, "unit": "steps/s",
                     "details": f"{n} steps in {best:.3f} s (δ-MPC FTC, T = 1 ms, f1, "
                                f"one core)"})
    return rows


def _spec(n_seeds: int, duration: float) -> Any:
    from sbw_design.campaign.spec import spec_from_dict

    return spec_from_dict({"name": "bench", "duration": duration, "seeds": n_seeds,
                           "engine": "c", "T": T_LOOP,
                           "uncertainty": {"a_variation": 0.1, "noise_sd": 1e-4},
                           "grid": {"controller": ["delta-mpc"]}})


class _Clock:
    """Progress hook counting the batches that arrive (one :meth:`advance` per task)."""

    def __init__(self) -> None:
        self.tasks = 0

    def start(self, total: int) -> None:
        self.tasks = 0

    def advance(self, n: int) -> None:
        self.tasks += 1

    def stop(self) -> None:
        pass


def steady_rate(finished_at: Any) -> float:
    """Cases/s over the second half of the cases, by the time each case finished on its
    worker (``finished_at``). Per case, not per arriving task: with several workers, a task
    that arrives just after the midpoint holds cases run before it, and counting it whole
    would credit the second half with them (up to one task per other worker: +12 % with 2
    workers and tasks of 1/8 of a half)."""
    t = sorted(float(v) for v in finished_at)
    half = len(t) // 2
    return (len(t) - 1 - half) / (t[-1] - t[half])


def _campaign_round(spec: Any, cases: list[Any], tmp: Path, k: int) -> dict[str, float]:
    """One round: the plain loop, then the campaign on 1 and on 2 workers."""
    from sbw_design.campaign.designs import design_all
    from sbw_design.campaign.execute import ExecOptions, run_campaign
    from sbw_design.campaign.runner import resources_for, run_case
    from sbw_design.campaign.store import read_results

    res = resources_for(cases[0], design_all(cases, tmp / "plain"))
    run_case(cases[0], res)  # warm: program, kernel library
    t0 = time.perf_counter()
    for c in cases:
        run_case(c, res)
    got = {"plain": len(cases) / (time.perf_counter() - t0)}
    for n in (1, 2):
        clock, out = _Clock(), tmp / f"r{k}-w{n}"
        run_campaign(spec, out, ExecOptions(workers=n), progress=clock, log=lambda s: None)
        df = read_results(out).sort_values("finished_at")
        got[f"rate{n}"] = steady_rate(df["finished_at"])
        got[f"busy{n}"] = float(df["runtime_s"].iloc[len(df) // 2:].mean())  # in the worker
        got[f"tasks{n}"] = clock.tasks
    got["load"] = os.getloadavg()[0]
    return got


def campaign_rates(quick: bool, repeat: int = 3) -> list[dict[str, Any]]:
    """Cases/s on 1 and 2 local workers, and the overhead against a plain loop."""
    from sbw_design.campaign.case import enumerate_cases

    spec = _spec(600 if quick else 4000, 2.0 if quick else 10.0)
    cases = enumerate_cases(spec)
    with tempfile.TemporaryDirectory() as tmp:
        rounds = [_campaign_round(spec, cases, Path(tmp), k) for k in range(repeat)]
    med = {key: statistics.median(r[key] for r in rounds) for key in rounds[0]}
    effs = [r["rate2"] / (2 * r["rate1"]) for r in rounds]
    overs = [r["plain"] / r["rate1"] - 1 for r in rounds]

    def each(values: list[float], fmt: str) -> str:
        return ", ".join(format(v, fmt) for v in values)

    rows = []
    for n in (1, 2):
        rows.append({"case": f"cases_per_s/{n}w", "value": med[f"rate{n}"], "unit": "cases/s",
                     "details": f"{len(cases)} cases of {spec.fixed['duration']:g} s at "
                                f"T = 1 ms (engine c), {n} worker process(es), "
                                f"{med[f'tasks{n}']:.0f} tasks; rounds: "
                                f"{each([r[f'rate{n}'] for r in rounds], '.0f')}; run_case "
                                f"took {1e3 * med[f'busy{n}']:.2f} ms per case on a worker"})
    per, plain = 1.0 / med["rate1"], 1.0 / med["plain"]
    rows.append({"case": "scaling_efficiency", "value": 100 * statistics.median(effs),
                 "unit": "%", "details": "rate(2 workers) / (2 · rate(1 worker)), median of "
                                         f"the rounds: {each([100 * e for e in effs], '.1f')} "
                                         "(the cores are not free: see the load average)"})
    rows.append({"case": "plain_loop", "value": med["plain"], "unit": "cases/s",
                 "details": "run_case over the same cases in this process (no Dask); rounds: "
                            + each([r["plain"] for r in rounds], ".0f")})
    rows.append({"case": "load_average_rounds", "value": med["load"], "unit": "",
                 "details": "1-min load average at the end of each round: "
                            + each([r["load"] for r in rounds], ".2f")})
    rows.append({"case": "overhead_per_case", "value": 1e3 * (per - plain), "unit": "ms",
                 "details": f"{100 * statistics.median(overs):.1f} % of the plain per-case "
                            f"time {1e3 * plain:.2f} ms (1 worker vs plain loop, median of "
                            f"the rounds: {each([100 * o for o in overs], '.1f')} %)"})
    busy = med["busy1"]
    rows.append({"case": "dask_share_per_case", "value": 1e3 * (per - busy), "unit": "ms",
                 "details": f"{100 * (per - busy) / per:.1f} % of the campaign's per-case "
                            f"wall time not spent in run_case on the worker (which took "
                            f"{1e3 * busy:.2f} ms there)"})
    return rows


def markdown(rows: list[dict[str, Any]], load: tuple[float, ...]) -> str:
    lines = [f"cores {os.cpu_count()}, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}",
             "", "| case | value | unit | details |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['value']:.4g} | {r['unit']} | {r['details']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases, shorter runs")
    ap.add_argument("--json", action="store_true", help="print JSON instead of markdown")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of the campaign figures "
                                                           "(the median is reported)")
    ap.add_argument("--campaign-only", action="store_true",
                    help="only the campaign figures (cases/s, scaling, overhead)")
    args = ap.parse_args(argv)
    os.environ.setdefault("SBW_KERNEL_CACHE", str(Path(tempfile.gettempdir())
                                                  / "sbw-bench-kernels"))
    load0 = os.getloadavg()
    rows = [] if args.campaign_only else (steps_per_second(args.quick)
                                          + steps_with_limits_active(args.quick))
    rows += campaign_rates(args.quick, max(1, args.repeat))
    load = os.getloadavg()
    rows.append({"case": "load_average_before", "value": load0[0], "unit": "",
                 "details": "1, 5, 15 min: " + " ".join(f"{v:.2f}" for v in load0)})
    if args.json:
        print(json.dumps({"load_avg": load, "cores": os.cpu_count(), "results": rows}))
    else:
        print(markdown(rows, load), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
