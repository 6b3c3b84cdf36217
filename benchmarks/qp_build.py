"""Tools of the QP benchmark (benchmarks/qp_peers.py): the δ-MPC FTC case, DAQP's C fetched
from its source distribution, host and Cortex-M4 builds with the same flags, instruction
counts (callgrind per call, qemu -icount), flash/RAM from the link map. Every failing step
raises :class:`BenchError`; nothing falls back.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tarfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent

TS = (0.1, 0.01, 0.001)
HOST = ("gcc", "-O2", "-std=c99")
MCU = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
#: the M4 objects in sections of their own and the link keeps what the image reaches
#: (--gc-sections), as the generated firmware Makefile builds: flash is what the image holds
M4 = ("arm-none-eabi-gcc", "-O2", "-std=c99", *MCU, "-ffunction-sections", "-fdata-sections")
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


def build_host(wd: Path, srcs: list[Path], defs: list[str], incs: list[Path]) -> Path:
    """Host executable (the benchmark's host flags)."""
    exe = wd / "bench_host"
    _run([*HOST, "-g", *defs, *[f"-I{i}" for i in incs], *map(str, srcs), "-o", str(exe),
          "-lm"], wd)
    return exe


def build_m4(wd: Path, srcs: list[Path], defs: list[str], incs: list[Path],
             wrap: bool = False) -> tuple[Path, str]:
    """Cortex-M4F image (one object per source, so the link map names them) and its map."""
    from codegen.harness import M4_FILES, template

    for name in M4_FILES:
        (wd / name).write_text(template(name))
    objs = []
    for s in [*srcs, wd / "startup_m4.c"]:
        o = wd / f"m4_{s.stem}.o"
        _run([*M4, "-DBENCH_M4", *defs, *[f"-I{i}" for i in (*incs, wd, HERE / "c")], "-c",
              str(s), "-o", str(o)], wd)
        objs.append(str(o))
    elf, mp = wd / "bench.elf", wd / "bench.map"
    extra = ["-Wl,--wrap=malloc,--wrap=calloc"] if wrap else []
    _run(["arm-none-eabi-gcc", *MCU, "--specs=rdimon.specs", "-nostartfiles",
          "-Wl,--gc-sections", "-T", str(wd / "mps2_an386.ld"), f"-Wl,-Map={mp}", *extra,
          "-o", str(elf), *objs, "-lm"],
         wd)
    return elf, mp.read_text()


def map_sizes(link_map: str, objs: list[str]) -> tuple[int, int]:
    """(flash, static RAM) bytes of the objects whose file names are in ``objs``: the input
    sections the link kept (the map's memory map; the sections --gc-sections discarded are
    listed before it)."""
    flash = ram = 0
    sec = None
    pat = re.compile(r"^\s*(\.\S+)?\s+0x[0-9a-f]+\s+0x([0-9a-f]+)\s+(\S+\.o)\s*$")
    kept = link_map.split("Linker script and memory map", 1)
    if len(kept) != 2:
        raise BenchError("link map without its memory map")
    for ln in kept[1].splitlines():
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
