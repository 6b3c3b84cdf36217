"""The δ-MPC FTC QP in C: our generated solvers against DAQP's own C, instructions per call.

Usage::

    python benchmarks/qp_peers.py [--quick] [-o reports/qp-benchmarks.md] [--T 0.1,0.01]

For T = 0.1, 0.01, 0.001 s the δ-MPC FTC controller of §5.4 (sbw2, Theorem 5.2 gains of
``sbw_design.sim.run.design_gains``, Ny = 20, Nu = 4, λ = 1, |u| ≤ 2.5 V, |Δu| ≤ 0.2 V) is run
by its Python twin on seeded random input staircases (``codegen.build.golden_inputs``); the
parameters p of its QP along that run are the closed-loop sequence; the box sequence samples
the sequence's bounding box widened by 20 % (the explicit law's box), with u_prev uniform over
the whole input range (so that the rate limits bind; outside the law's box the explicit call
falls back to the online solver).  On both sequences, with the same
compiler flags (host ``gcc -O2 -std=c99``; Cortex-M4F ``arm-none-eabi-gcc -O2 -mcpu=cortex-m4
-mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16``):

* ours: the generated dual active-set solver (``codegen.qp_c``; warm = the previous call's
  working set, cold = reset before each call), the explicit law (``mpc_qp.explicit``, with
  the online fallback outside the box), both double (host) and float (host and M4);
* DAQP: its C sources (``csrc/`` of the source distribution, fetched here with ``pip download
  daqp==<installed> --no-binary daqp --no-deps``, never stored in this repository), set up
  once, then per call: f = F p and the bounds b0 + S p, ``daqp_update_ldp``,
  ``daqp_solve`` (warm: DAQP keeps its working set; cold: cleared first), u from x.  The same
  two-sided rows as ours (``mpc_qp.solvers._pair_rows``);
* the whole controller step (``sbw-design codegen`` directories for c-float with
  ``--qp active-set``, ``explicit`` and ``fgm``), on the M4 and on the host.

Instructions per call: host x86-64 by ``valgrind --tool=callgrind`` (one dump per call);
Cortex-M4F under ``qemu-system-arm -M mps2-an386 -icount shift=0``, SysTick ticks around each
call converted with a calibration loop of known length (resolution ≈ 40 instructions).
Median and worst over each sequence; |u − u*| against DAQP's Python API in double (and,
in the note, Clarabel with tolerance 1e-10) on the same parameters; flash (text + rodata +
data) and static RAM (data + bss; DAQP: + heap bytes) of the solver objects in the linked M4
image.  Every measuring step that fails raises: nothing is
replaced by a fallback.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.qp_build import (  # noqa: E402
    HERE,
    HOST,
    TS,
    BenchError,
    FTCCase,
    _data_h,
    _parse,
    _run,
    build_host,
    build_m4,
    callgrind_per_call,
    fetch_daqp,
    ftc_case,
    map_sizes,
    need_tools,
    qemu_run,
)


@dataclass(frozen=True)
class Row:
    """One measured solver on one sequence: instructions per call (median, worst) on the
    host and the M4, max |u − u*| (host double / M4 float, V), iterations, flash and RAM."""

    T: float
    solver: str
    sequence: str
    host_median: float
    host_worst: float
    m4_median: float
    m4_worst: float
    err_double: float
    err_float: float
    iters_median: float
    iters_worst: float
    flash: int
    ram: int
    note: str = ""


SEQS = {"loop": "closed loop (warm)", "box": "box samples (cold)"}


def _ours_sources(wd: Path, data: Any, tree: Any, real: str) -> list[Path]:
    from codegen.qp_c import emit_qp_c

    src = emit_qp_c(data, tree, prefix="b_", real=real)
    (wd / src.header_name).write_text(src.header)
    (wd / src.source_name).write_text(src.source)
    return [HERE / "c" / "bench_qp.c", wd / src.source_name]


def _one(kind: str, case: FTCCase, P: np.ndarray, mode: int, real: str, wd: Path,
         m4: bool, data: Any, tree: Any, csrc: Path | None) -> dict[str, Any]:
    """Build and run one solver configuration (host callgrind, or M4 qemu)."""
    wd.mkdir(parents=True, exist_ok=True)
    if kind == "daqp":
        assert csrc is not None
        srcs = [HERE / "c" / "bench_qp.c", *sorted((csrc / "src").glob("*.c"))]
        defs = ["-DBENCH_DAQP"] + (["-DDAQP_SINGLE_PRECISION"] if real == "float" else [])
        incs = [wd, csrc / "include"]
        (wd / "bench_data.h").write_text(_data_h(P, mode, real, case.qp))
        objs = [f"m4_{s.stem}.o" for s in srcs[1:]]
    else:
        srcs = _ours_sources(wd, data, tree, real)
        defs, incs = ["-DBENCH_OURS"], [wd]
        (wd / "bench_data.h").write_text(_data_h(P, mode, real))
        objs = ["m4_b_qp.o"]
    if m4:
        elf, mp = build_m4(wd, srcs, defs, incs, wrap=kind == "daqp")
        st, it, u, ins, heap = _parse(qemu_run(elf, wd), len(P))
        flash, ram = map_sizes(mp, objs)
        return {"status": st, "iters": it, "u": u, "ins": ins, "flash": flash,
                "ram": ram + heap}
    exe = build_host(wd, srcs, defs, incs)
    out, ins = callgrind_per_call(exe, "bench_call", len(P), wd)
    st, it, u, _, _ = _parse(out, len(P))
    return {"status": st, "iters": it, "u": u, "ins": ins}


def _good(kind: str, r: dict[str, Any], mode: int) -> np.ndarray:
    """Mask of the calls that returned an optimal move (DAQP exit flag 1 or 4; ours status 0,
    or 10 = explicit miss then online optimal)."""
    good = {1, 4} if kind == "daqp" else ({0, 10} if mode == 2 else {0})
    return np.isin(r["status"], list(good))


def _note(kind: str, h: dict[str, Any], m: dict[str, Any], mode: int) -> str:
    """Failed calls (they stay in the statistics) and, if any, the worst over the others."""
    out = []
    for what, r in (("host double", h), ("M4 float", m)):
        g = _good(kind, r, mode)
        if not g.all():
            flags = sorted({int(v) for v in r["status"][~g]})
            out.append(f"{what}: {int((~g).sum())} of {g.size} calls not optimal (status "
                       f"{flags}); worst over the optimal ones {r['ins'][g].max():.0f}")
    if mode == 2:
        out.append(f"explicit law hit in {np.mean(h['status'] == 0):.0%} of the calls")
    return "; ".join(out)


def qp_rows(case: FTCCase, tree: Any, csrc: Path, wd: Path, n_m4: int) -> list[Row]:
    """Every solver × sequence of one T (host double and M4 float runs)."""
    from codegen.qp_embed import solver_data
    from mpc_qp.solvers import solve

    seqs = {"loop": case.P_loop, "box": case.P_box}
    # references: DAQP through its Python API in double (an active-set solver: exact to
    # rounding) and Clarabel (interior point, tol 1e-10; ~1e-4 V off at T = 0.1, cond(H) ≫ 1)
    ref = {k: np.array([solve(case.qp, p, "daqp").u for p in P]) for k, P in seqs.items()}
    cla = {k: np.array([solve(case.qp, p, "clarabel", tol=1e-10).u for p in P])
           for k, P in seqs.items()}
    plans = [("ours active-set", "ours", 1, "loop"), ("ours active-set", "ours", 0, "box"),
             ("ours explicit", "ours", 2, "loop"), ("ours explicit", "ours", 2, "box"),
             ("DAQP C", "daqp", 1, "loop"), ("DAQP C", "daqp", 0, "box")]
    rows = []
    for name, kind, mode, seq in plans:
        P = seqs[seq]
        tag = f"{kind}{mode}{seq}"
        # the explicit rows' fallback is the one codegen emits beside the law (no chain set)
        how = "explicit" if mode == 2 else "active-set"
        d = {real: solver_data(case.qp, real, method=how) for real in ("double", "float")}
        tr = tree if mode == 2 else None
        h = _one(kind, case, P, mode, "double", wd / f"h_{tag}", False, d["double"], tr, csrc)
        m = _one(kind, case, P[:n_m4], mode, "float", wd / f"m_{tag}", True, d["float"], tr,
                 csrc)
        it = h["iters"]
        rows.append(Row(case.T, name, SEQS[seq], float(np.median(h["ins"])),
                        float(h["ins"].max()), float(np.median(m["ins"])),
                        float(m["ins"].max()), float(np.max(np.abs(h["u"] - ref[seq]))),
                        float(np.max(np.abs(m["u"] - ref[seq][:n_m4]))),
                        float(np.median(it)), float(it.max()), m["flash"], m["ram"],
                        "; ".join(x for x in (f"host double vs Clarabel "
                                              f"{np.max(np.abs(h['u'] - cla[seq])):.1e}",
                                              _note(kind, h, m, mode)) if x)))
    return rows


# ----------------------------------------------------------------------------- the cap


def iteration_probe(case: FTCCase, n_loop: int, n_box: int, wd: Path) -> dict[str, Any]:
    """Iterations of the generated double solver (host, no cap in reach: 50·nr) over a long
    closed-loop run (warm chain) and many box samples (cold): the measured worst case the
    cap (:data:`codegen.qp_embed.DEFAULT_CAP_FACTOR` × rows) is compared with."""
    from codegen.qp_embed import solver_data

    seqs = {"loop": (_loop_params(case, n_loop), 1), "box": (_box_params(case, n_box), 0)}
    out: dict[str, Any] = {"cap": solver_data(case.qp, "float").max_iter}
    for name, (P, mode) in seqs.items():
        d = wd / f"probe_{name}"
        d.mkdir(parents=True, exist_ok=True)
        data = solver_data(case.qp, "double", cap=50 * solver_data(case.qp, "double").nr)
        srcs = _ours_sources(d, data, None, "double")
        (d / "bench_data.h").write_text(_data_h(P, mode, "double", stdin=True))
        exe = d / "probe"
        _run([*HOST, "-DBENCH_OURS", f"-I{d}", *map(str, srcs), "-o", str(exe), "-lm"], d)
        text = "\n".join(" ".join(repr(float(v)) for v in r) for r in P) + "\n"
        r = subprocess.run([str(exe)], input=text, capture_output=True, text=True, timeout=3600)
        if r.returncode != 0:
            raise BenchError(f"iteration probe failed: {r.stderr[-500:]}")
        st, it, _, _, _ = _parse(r.stdout, len(P))
        out[name] = {"n": len(P), "median": float(np.median(it)), "worst": int(it.max()),
                     "not_optimal": int(np.sum(st != 0))}
    return out


def _loop_params(case: FTCCase, n: int) -> np.ndarray:
    """QP parameters of a closed-loop twin run of n steps (another seed than the tables)."""
    return ftc_case(case.T, n, seed=101).P_loop


def _box_params(case: FTCCase, n: int) -> np.ndarray:
    """n samples of the law's box with u_prev over the whole input range."""
    rng = np.random.default_rng(202)
    lo, hi = case.box
    P = rng.uniform(lo, hi, size=(n, lo.size))
    iu = case.qp.slice_of("u_prev").start
    P[:, iu] = rng.uniform(case.qp.u_min, case.qp.u_max, size=n)
    return P


# ----------------------------------------------------------------------------- controller rows


def controller_rows(case: FTCCase, tree: Any, wd: Path, n: int, n_m4: int) -> list[Row]:
    """The whole c-float controller step (``codegen`` directories) per QP realisation."""
    from codegen.build import emit_float_c
    from codegen.floateval import FloatController
    from codegen.program import expand_qp
    from codegen.qp_embed import embed_qp
    from mpc_qp.solvers import solve

    progs = {"active-set": embed_qp(case.program, "active-set", "float"),
             "explicit": embed_qp(case.program, "explicit", "float", tree=tree),
             "fgm": expand_qp(case.program)}
    exact = FloatController(embed_qp(case.program, "active-set", "double"))
    from codegen.build import golden_inputs

    seq = golden_inputs(progs["fgm"], n, 11)
    u_ref = []
    for k in range(n):  # the exact-QP controller in double: the reference move
        u_ref.append(float(exact.step(**{nm: seq[nm][k] for nm in exact.program.input_names}
                                      )[0, 0]))
        if k < 3:
            p = exact.value("p")
            if abs(solve(case.qp, p, "clarabel").u - exact.value("un")[0, 0]) > 1e-5:
                raise BenchError("the exact twin disagrees with Clarabel")
    u_ref = np.array(u_ref)
    rows = []
    for name, prog in progs.items():
        d = emit_float_c(prog, wd / f"ctrl_{name}", "c-float", n_vectors=n, seed=11)
        srcs = [HERE / "c" / "bench_ctrl.c", *sorted(d.glob("sbw_qp*_qp.c")),
                d / "sbw_ctrl.c", d / "sbw_casadi.c", d / "sbw_golden.c"]
        defs = ["-fsingle-precision-constant"]
        exe = build_host(d, srcs, defs, [d])
        out, ins_h = callgrind_per_call(exe, "sbw_ctrl_step", n, d)
        st, it, u_h, _, _ = _parse(out, n)
        m4d = d / "m4"
        m4d.mkdir()
        elf, mp = build_m4(m4d, srcs, defs, [d])
        # the M4 image replays all n golden steps; the first n_m4 are reported
        st_m, _, u_m, ins_m, _ = _parse(qemu_run(elf, m4d), n)
        objs = [f"m4_{s.stem}.o" for s in srcs[1:-1]]
        flash, ram = map_sizes(mp, objs)
        note = "c-float; |u − u*| against the exact-QP controller in double"
        if name != "fgm" and (np.any(st != 0) or np.any(st_m != 0)):
            note += (f"; QP status not optimal in {int(np.sum(st != 0))} host and "
                     f"{int(np.sum(st_m != 0))} M4 steps (statuses "
                     f"{sorted({int(v) for v in np.concatenate([st, st_m]) if v})})")
        rows.append(Row(case.T, f"controller step, QP {name}", "golden inputs (loop)",
                        float(np.median(ins_h)), float(ins_h.max()),
                        float(np.median(ins_m[:n_m4])), float(ins_m[:n_m4].max()),
                        float("nan"), float(np.max(np.abs(u_m - u_ref))),
                        float(np.median(it)), float(it.max()), flash, ram, note))
    return rows


# ----------------------------------------------------------------------------- report


def _f(v: float, nd: int = 0) -> str:
    if v != v:  # NaN
        return "—"
    return f"{v:.1e}" if nd < 0 else f"{v:,.{nd}f}".replace(",", " ")


def markdown(rows: list[Row], trees: dict[float, Any], probes: dict[float, Any], n: int,
             n_m4: int, daqp_ver: str) -> str:
    """The report: one table per T, the explicit laws, the targets met or not."""
    out = ["# QP benchmarks: the generated exact QP against DAQP's C",
           "", "Generated by `python benchmarks/qp_peers.py` (see its docstring for the method)."
           f" Host x86-64 callgrind over {n} calls per sequence, Cortex-M4F under qemu "
           f"-icount over the first {n_m4}; DAQP {daqp_ver} built from its source "
           "distribution with the same flags. Instructions per call (median / worst); "
           "errors |u − u*| in V against DAQP's Python API in double (host double build / M4 "
           "float build; the gap to Clarabel in the note); "
           "flash and RAM of the solver objects in the M4 image (DAQP RAM includes its heap).",
           ""]
    for T in sorted({r.T for r in rows}, reverse=True):
        tr, pb = trees[T], probes[T]
        out += [f"## T = {T:g} s", "",
                f"Iteration cap {pb['cap']} (2 × the one-sided rows). Measured by the "
                f"generated double solver without a cap in reach: closed loop "
                f"({pb['loop']['n']} steps, warm) median {pb['loop']['median']:.0f}, worst "
                f"{pb['loop']['worst']}; box ({pb['box']['n']} samples, cold) median "
                f"{pb['box']['median']:.0f}, worst {pb['box']['worst']}; calls not optimal: "
                f"{pb['loop']['not_optimal'] + pb['box']['not_optimal']}.", "",
                f"Explicit law over the sequence's box: {len(tr.regions)} regions, "
                f"{tr.n_laws} laws, {tr.n_nodes} tree nodes, depth {tr.depth}, "
                f"{tr.n_unresolved} unresolved cells, {tr.offline_s:.1f} s offline.", "",
                "| solver | sequence | host median | host worst | M4 median | M4 worst | "
                "err double | err float | iterations (median / worst) | flash B | RAM B | "
                "note |", "|" + "---|" * 12]
        for r in (r for r in rows if r.T == T):
            out.append(f"| {r.solver} | {r.sequence} | {_f(r.host_median)} | "
                       f"{_f(r.host_worst)} | {_f(r.m4_median)} | {_f(r.m4_worst)} | "
                       f"{_f(r.err_double, -1)} | {_f(r.err_float, -1)} | "
                       f"{_f(r.iters_median)} / {_f(r.iters_worst)} | {r.flash} | {r.ram} | "
                       f"{r.note} |")
        out.append("")
    out += targets(rows)
    return "\n".join(out) + "\n"


def targets(rows: list[Row]) -> list[str]:
    """The stated figures, met or not, per T (M4, c-float, whole controller step)."""
    out = ["## Targets (Cortex-M4F, c-float, whole controller step)", "",
           "| T | online median ≤ 2 000 | online worst ≤ 5 000 | explicit worst ≤ 1 500 | "
           "flash ≤ 16 KiB | online vs DAQP C (median, worst; QP call only) |",
           "|---|---|---|---|---|---|"]
    for T in sorted({r.T for r in rows}, reverse=True):
        by = {(r.solver, r.sequence): r for r in rows if r.T == T}
        a = by.get(("controller step, QP active-set", "golden inputs (loop)"))
        e = by.get(("controller step, QP explicit", "golden inputs (loop)"))
        ow = by.get(("ours active-set", SEQS["loop"]))
        dw = by.get(("DAQP C", SEQS["loop"]))
        if a is None or e is None or ow is None or dw is None:
            continue

        def yn(ok: bool, v: str) -> str:
            return f"{'met' if ok else 'missed'} ({v})"

        out.append(f"| {T:g} | {yn(a.m4_median <= 2000, _f(a.m4_median))} | "
                   f"{yn(a.m4_worst <= 5000, _f(a.m4_worst))} | "
                   f"{yn(e.m4_worst <= 1500, _f(e.m4_worst))} | "
                   f"{yn(max(a.flash, e.flash) <= 16384, str(max(a.flash, e.flash)) + ' B')} | "
                   f"{_f(ow.m4_median)} vs {_f(dw.m4_median)}, {_f(ow.m4_worst)} vs "
                   f"{_f(dw.m4_worst)} |")
    return out + [""]


def run(Ts: tuple[float, ...], n: int, n_m4: int, out: Path | None,
        probe: tuple[int, int] = (20_000, 100_000)) -> list[Row]:
    """Measure every T; write the report to ``out`` (atomically) if given.  ``probe``:
    closed-loop steps and box samples of the iteration-count probe."""
    import importlib.metadata as md

    from mpc_qp.active_set import active_set_matrices
    from mpc_qp.explicit import explicit_mpc

    need_tools()
    rows: list[Row] = []
    trees, probes = {}, {}
    with tempfile.TemporaryDirectory(prefix="sbw-qp-bench.") as tmp:
        wd = Path(tmp)
        csrc = fetch_daqp(wd)
        for T in Ts:
            case = ftc_case(T, n)
            tree = explicit_mpc(case.qp, *case.box, data=active_set_matrices(case.qp))
            trees[T] = tree
            rows += qp_rows(case, tree, csrc, wd / f"T{T:g}", n_m4)
            rows += controller_rows(case, tree, wd / f"T{T:g}", n, n_m4)
            probes[T] = iteration_probe(case, *probe, wd / f"T{T:g}")
            print(f"T = {T:g} s done", flush=True)
    if out is not None:
        from codegen.atomic import write_text

        write_text(out, markdown(rows, trees, probes, n, n_m4, md.version("daqp")))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="200 calls instead of 1000")
    ap.add_argument("--T", default=",".join(map(str, TS)), help="comma list of T [s]")
    ap.add_argument("-o", "--output", default=str(ROOT / "reports" / "qp-benchmarks.md"))
    a = ap.parse_args(argv)
    n = 200 if a.quick else 1000
    rows = run(tuple(float(t) for t in a.T.split(",")), n, n, Path(a.output),
               (2000, 10_000) if a.quick else (20_000, 100_000))
    for r in rows:
        print(f"T={r.T:g} {r.solver:32s} {r.sequence:22s} host {r.host_median:7.0f}/"
              f"{r.host_worst:7.0f}  M4 {r.m4_median:7.0f}/{r.m4_worst:7.0f}  "
              f"err {r.err_double:.1e}/{r.err_float:.1e}  flash {r.flash}")
    print(f"report written to {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())


def case_qp_exact(mode: str, out: Path | None = None) -> list[Any]:
    """benchmarks/run.py rows: per T, our QP call against DAQP's C on the M4 (median and
    worst over the closed-loop sequence, warm start both) and the whole-step targets; the
    full tables go to ``out`` (reports/qp-benchmarks.md on a full run)."""
    from benchmarks.common import Result

    n = {"full": 1000, "quick": 200, "smoke": 20}[mode]
    Ts = TS if mode != "smoke" else (0.01,)
    rows = run(Ts, n, n, out, {"full": (20_000, 100_000), "quick": (2000, 10_000),
                               "smoke": (50, 200)}[mode])
    res = []
    for T in Ts:
        by = {(r.solver, r.sequence): r for r in rows if r.T == T}
        ow, dw = by[("ours active-set", SEQS["loop"])], by[("DAQP C", SEQS["loop"])]
        ob, db = by[("ours active-set", SEQS["box"])], by[("DAQP C", SEQS["box"])]
        a = by[("controller step, QP active-set", "golden inputs (loop)")]
        e = by[("controller step, QP explicit", "golden inputs (loop)")]
        inc = (f"Cortex-M4F under qemu -icount, c-float, {n} calls, {SEQS['loop']} / "
               f"{SEQS['box']}; DAQP's C from its source distribution, same flags")
        for what, o, d in (("median", ow.m4_median, dw.m4_median),
                           ("worst", ow.m4_worst, dw.m4_worst),
                           ("median_cold", ob.m4_median, db.m4_median),
                           ("worst_cold", ob.m4_worst, db.m4_worst)):
            dn = (dw if "cold" not in what else db).note
            res.append(Result(f"qp_exact_m4/T={T:g}/{what}", o, "DAQP C", d, "instructions",
                              d / o if o > 0 else None, "at least as fast as DAQP's C",
                              bool(o <= d), inc + (f"; DAQP: {dn}" if dn else ""),
                              {"err_float_V": ow.err_float}))
        for what, v, lim in (("median", a.m4_median, 2000), ("worst", a.m4_worst, 5000),
                             ("explicit_worst", e.m4_worst, 1500)):
            res.append(Result(f"controller_step_m4/T={T:g}/{what}", v, None, None,
                              "instructions", None, f"≤ {lim} instructions", bool(v <= lim),
                              "whole sbw_ctrl_step, c-float, Cortex-M4F (qemu -icount), "
                              "golden inputs", {}))
        fl = max(a.flash, e.flash)
        res.append(Result(f"controller_flash/T={T:g}", float(fl), None, None, "bytes", None,
                          "≤ 16 KiB incl. the explicit tables", bool(fl <= 16384),
                          "controller objects (ctrl, CasADi segments, QP solver + law tables) "
                          "in the linked M4 image", {"online_only": a.flash}))
    return res
