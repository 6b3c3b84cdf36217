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
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
HERE = Path(__file__).resolve().parent

TS = (0.1, 0.01, 0.001)
HOST = ("gcc", "-O2", "-std=c99")
MCU = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
M4 = ("arm-none-eabi-gcc", "-O2", "-std=c99", *MCU)
QEMU = ("qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial",
        "none", "-icount", "shift=0", "-semihosting-config", "enable=on,target=native",
        "-kernel")


class BenchError(RuntimeError):
    """A measuring step failed (tool missing, build error, wrong output): the run fails."""


def _run(cmd: list[str], cwd: Path, timeout: float = 1800, stdin: Any = None) -> str:
    try:
        r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                           stdin=stdin)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BenchError(f"{' '.join(cmd[:3])}…: {exc}") from exc
    if r.returncode != 0:
        raise BenchError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr[-2000:]}"
                         f"{r.stdout[-500:]}")
    return r.stdout


def need_tools() -> None:
    """Raise BenchError unless every tool of the benchmark is installed."""
    miss = [t for t in ("gcc", "valgrind", "arm-none-eabi-gcc", "qemu-system-arm")
            if shutil.which(t) is None]
    if miss:
        raise BenchError(f"not installed: {', '.join(miss)}")


# ----------------------------------------------------------------------------- the case


@dataclass(frozen=True)
class FTCCase:
    """The controller program at T, its QP, the parameter sequences and the law's box."""

    T: float
    program: Any
    qp: Any
    P_loop: np.ndarray
    P_box: np.ndarray
    box: tuple[np.ndarray, np.ndarray]


def ftc_case(T: float, n: int, seed: int = 11) -> FTCCase:
    """The δ-MPC FTC of §5.4 at T and its QP parameters along a twin run of n steps."""
    from codegen.build import golden_inputs
    from codegen.floateval import FloatController
    from codegen.program import QPSolve
    from codegen.qp_embed import embed_qp
    from mpc_qp.settings import MPCSettings
    from sbw_design.control.controllers import build_program
    from sbw_design.model.delta import c2delta
    from sbw_design.model.plant import builtin
    from sbw_design.sim.run import design_gains

    plant = builtin("sbw2")
    prog = build_program("delta-mpc", c2delta(plant, T), design_gains("5.2", plant, T),
                         scheme="5.4", settings=MPCSettings(Ny=20, Nu=4))
    qp = next(op.qp for op in prog.ops if isinstance(op, QPSolve))
    emb = embed_qp(prog, "active-set", "double")
    fc = FloatController(emb)
    seq = golden_inputs(emb, n, seed)
    P = []
    for k in range(n):
        fc.step(**{nm: seq[nm][k] for nm in emb.input_names})
        P.append(np.asarray(fc.value("p"), dtype=float)[:, 0].copy())
    P_loop = np.array(P)
    c, h = 0.5 * (P_loop.max(0) + P_loop.min(0)), 0.5 * (P_loop.max(0) - P_loop.min(0))
    h = np.maximum(1.2 * h, 1e-2)
    iu = qp.slice_of("u_prev").start
    lo, hi = c - h, c + h
    lo[iu], hi[iu] = max(lo[iu], qp.u_min), min(hi[iu], qp.u_max)
    rng = np.random.default_rng(seed + 1)
    P_box = rng.uniform(lo, hi, size=P_loop.shape)
    # u_prev over the whole input range: the rate limits then bind (the law's box above keeps
    # the closed loop's u_prev range; outside it the explicit call falls back to the online)
    P_box[:, iu] = rng.uniform(qp.u_min, qp.u_max, size=len(P_box))
    return FTCCase(T, prog, qp, P_loop, P_box, (lo, hi))


# ----------------------------------------------------------------------------- DAQP source


def fetch_daqp(tmp: Path) -> Path:
    """``csrc/`` of the installed DAQP version's source distribution (pip download)."""
    import importlib.metadata as md

    ver = md.version("daqp")
    d = tmp / "daqp_sdist"
    _run([sys.executable, "-m", "pip", "download", f"daqp=={ver}", "--no-binary", "daqp",
          "--no-deps", "-q", "-d", str(d)], tmp, timeout=600)
    tars = list(d.glob("daqp-*.tar.gz"))
    if len(tars) != 1:
        raise BenchError(f"pip download daqp: expected one sdist, got {tars}")
    with tarfile.open(tars[0]) as tf:
        tf.extractall(d, filter="data")
    csrc = next(d.glob("daqp-*/csrc"), None)
    if csrc is None or not (csrc / "include" / "api.h").exists():
        raise BenchError("DAQP source distribution without csrc/include/api.h")
    return csrc


# ----------------------------------------------------------------------------- C data


def _carr(name: str, a: np.ndarray, ctype: str, real: str) -> str:
    a = np.asarray(a, dtype=float)

    def f(v: float) -> str:
        return f"{float(np.float32(v))!r}f" if real == "float" else repr(float(v))

    if a.ndim == 1:
        return f"static const {ctype} {name}[{a.size}] = {{{', '.join(f(v) for v in a)}}};\n"
    rows = ",\n".join("{" + ", ".join(f(v) for v in r) + "}" for r in a)
    return f"static const {ctype} {name}[{a.shape[0]}][{a.shape[1]}] = {{\n{rows}}};\n"


def _data_h(P: np.ndarray, mode: int, real: str, daqp_qp: Any = None,
            stdin: bool = False) -> str:
    """bench_data.h: the sequence (and the DAQP form of the QP)."""
    ctype = "c_float" if daqp_qp is not None else "b_real"
    out = [f"#define BN {len(P)}\n#define BNP {P.shape[1]}\n#define BENCH_MODE {mode}\n"]
    if daqp_qp is not None:
        from mpc_qp.solvers import _pair_rows

        qp = daqp_qp
        pairs = _pair_rows(qp)
        iu = [i for i, _ in pairs]
        bl0 = [(-qp.b0[j, 0] if j >= 0 else -1e30) for _, j in pairs]
        out += [f'#include "api.h"\n#define BNZ {qp.nz}\n#define BNR {len(pairs)}\n',
                _carr("BH", qp.H, ctype, real), _carr("BF", qp.F, ctype, real),
                _carr("BA", qp.A_in[iu], ctype, real), _carr("BS", qp.S[iu], ctype, real),
                _carr("BBU0", qp.b0[iu, 0], ctype, real), _carr("BBL0", bl0, ctype, real),
                _carr("BUZ", qp.u_z[0], ctype, real), _carr("BUP", qp.u_p[0], ctype, real)]
    else:
        out.append('#include "b_qp.h"\n')
    if stdin:
        out.append("#define BENCH_STDIN 1\n")
    else:
        out.append(_carr("bench_P", P, ctype, real))
    return "".join(out)


def _parse(out: str, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, int]:
    """(status, iterations, u, ticks) per call, instructions per tick, heap bytes."""
    lines = [ln for ln in out.splitlines() if ln.strip()]
    scale, heap = 1.0, 0
    rows = []
    for ln in lines:
        w = ln.split()
        if w[0] == "calib":
            scale = int(w[2]) / int(w[1])
        elif w[0] == "heap":
            heap = int(w[1])
        else:
            rows.append(w)
    if len(rows) != n:
        raise BenchError(f"harness printed {len(rows)} results for {n} calls")
    a = np.array([[float(v) for v in r] for r in rows])
    return a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2], a[:, 3] * scale, heap


# ----------------------------------------------------------------------------- build and run


def _tpl(name: str) -> str:
    import codegen

    return (Path(codegen.__file__).parent / "templates" / name).read_text(encoding="utf-8")


def build_host(wd: Path, srcs: list[Path], defs: list[str], incs: list[Path]) -> Path:
    """Host executable (the benchmark's host flags)."""
    exe = wd / "bench_host"
    _run([*HOST, "-g", *defs, *[f"-I{i}" for i in incs], *map(str, srcs), "-o", str(exe),
          "-lm"], wd)
    return exe


def build_m4(wd: Path, srcs: list[Path], defs: list[str], incs: list[Path],
             wrap: bool = False) -> tuple[Path, str]:
    """Cortex-M4F image (one object per source, so the link map names them) and its map."""
    (wd / "startup_m4.c").write_text(_tpl("startup_m4.c"))
    (wd / "mps2_an386.ld").write_text(_tpl("mps2_an386.ld"))
    objs = []
    for s in [*srcs, wd / "startup_m4.c"]:
        o = wd / f"m4_{s.stem}.o"
        _run([*M4, "-DBENCH_M4", *defs, *[f"-I{i}" for i in incs], "-c", str(s), "-o",
              str(o)], wd)
        objs.append(str(o))
    elf, mp = wd / "bench.elf", wd / "bench.map"
    extra = ["-Wl,--wrap=malloc,--wrap=calloc"] if wrap else []
    _run(["arm-none-eabi-gcc", *MCU, "--specs=rdimon.specs", "-nostartfiles", "-T",
          str(wd / "mps2_an386.ld"), f"-Wl,-Map={mp}", *extra, "-o", str(elf), *objs, "-lm"],
         wd)
    return elf, mp.read_text()


def map_sizes(link_map: str, objs: list[str]) -> tuple[int, int]:
    """(flash, static RAM) bytes of the objects whose file names are in ``objs``."""
    flash = ram = 0
    sec = None
    pat = re.compile(r"^\s*(\.\S+)?\s+0x[0-9a-f]+\s+0x([0-9a-f]+)\s+(\S+\.o)\s*$")
    for ln in link_map.splitlines():
        s = ln.strip()
        if s.startswith(".") and len(s.split()) == 1:
            sec = s
            continue
        m = pat.match(ln)
        if m is None:
            sec = None
            continue
        name = m.group(1) or sec or ""
        size = int(m.group(2), 16)
        sec = None
        if Path(m.group(3)).name not in objs or size == 0:
            continue
        if name.startswith((".text", ".rodata")):
            flash += size
        elif name.startswith(".data"):
            flash += size
            ram += size
        elif name.startswith((".bss", "COMMON")):
            ram += size
    return flash, ram


def callgrind_per_call(exe: Path, fn: str, n: int, wd: Path) -> tuple[str, np.ndarray]:
    """(program stdout, instructions of each call of ``fn``) under callgrind."""
    out = wd / f"cg_{exe.name}"
    for f in wd.glob(f"{out.name}*"):
        f.unlink()
    stdout = _run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                   "--collect-atstart=no", f"--toggle-collect={fn}", f"--dump-after={fn}",
                   "--dump-instr=no", str(exe)], wd, timeout=3600)
    counts = []
    for f in sorted(wd.glob(f"{out.name}.*"), key=lambda q: int(q.suffix[1:])):
        for line in f.read_text().splitlines():
            if line.startswith("summary:"):
                counts.append(int(line.split()[1]))
        f.unlink()
    if len(counts) != n:
        raise BenchError(f"callgrind: {len(counts)} dumps for {n} calls of {fn}")
    return stdout, np.array(counts, dtype=float)


def qemu_run(elf: Path, wd: Path) -> str:
    """Stdout of the M4 image under qemu -icount shift=0."""
    return _run([*QEMU, str(elf)], wd, timeout=3600)


# ----------------------------------------------------------------------------- the QP rows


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
        d = {real: solver_data(case.qp, real) for real in ("double", "float")}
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
