"""Measure the emitted C: iteration counts (cap calibration) and instructions per call.

Run:  PYTHONPATH=. python -m tests.mpc_qp.measure_instructions [--n 10000] [--ncal 100000]

For T = 0.1, 0.01, 0.001 on the motor δ-MPC (Ny = 20, Nu = 4, p = [rate, angle, u_prev, r,
f̂, τ_a]):

1. iteration counts of the C solver (bit-identical to the Python twin) over ``ncal`` box
   samples (cold start) and ``ncal`` closed-loop steps (warm chain); cap = 2 × worst;
2. x86-64 instructions per call, valgrind/callgrind with ``--toggle-collect`` on the solver
   (or the explicit evaluator) and ``--dump-after`` it (one profile per call), host gcc -O2,
   on ``n`` box samples (cold) and ``n`` closed-loop steps (warm), double and float builds.

3. with ``--m4``: the float build for a Cortex-M4F (arm-none-eabi-gcc -O2, FPv4-SP) run under
   ``qemu-system-arm -M mps2-an386 -icount shift=0``; each call is timed with SysTick and
   converted to instructions with a calibration loop of known length (as
   ``codegen.measure.qemu_instructions`` does), on the first ``--m4n`` vectors of each set.

Prints a table; writes nothing outside a temporary directory.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from codegen.harness import M4_FILES, template
from codegen.qp_c import emit_qp_c
from mpc_qp.active_set import active_set_solve, with_cap

from . import c_harness
from .helpers import TS, box_samples, closed_loop_params, motor_delta_qp, motor_solver, motor_tree


def _trajectory(T: float, steps: int, seed: int) -> np.ndarray:
    d = motor_solver(T)

    def step(p, warm):
        r = active_set_solve(d, p, warm=warm)
        return r.u, r.active

    return closed_loop_params(motor_delta_qp(T), T, steps, seed=seed, solve=step)


def _callgrind(exe: Path, P: np.ndarray, mode: int, fn: str, wd: Path) -> np.ndarray:
    """Instructions of each call of ``fn`` (one callgrind dump per call)."""
    out = wd / f"cg_{exe.name}_{mode}"
    inp = wd / "p.txt"
    inp.write_text("\n".join(" ".join(repr(float(x)) for x in r) for r in P) + "\n")
    with inp.open() as fin:
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        "--collect-atstart=no", f"--toggle-collect={fn}", f"--dump-after={fn}",
                        "--dump-instr=no", str(exe), str(len(P)), str(mode)], stdin=fin,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    counts = []
    for f in wd.glob(f"{out.name}.*"):
        for line in f.read_text().splitlines():
            if line.startswith("summary:"):
                counts.append(int(line.split()[1]))
        f.unlink()
    if len(counts) != len(P):
        raise RuntimeError(f"callgrind: {len(counts)} dumps for {len(P)} calls")
    return np.array(counts)


_M4_MAIN = r"""
#include <stdio.h>
#include "m_qp.h"
#include "m4_params.h"
#include "m4_timing.h"
int main(void)
{
    int i, k, it, st;
    unsigned long t0, t1;
    m_real p[m_NP], u;
    sbw_timer_start();
    printf("calib %lu %lu\n", sbw_calibrate(), 2ul * SBW_CALIB_LOOPS);
    for (i = 0; i < M4_N; ++i) {
        for (k = 0; k < m_NP; ++k) { p[k] = M4_P[i][k]; }
        if (M4_MODE == 0) { m_qp_reset(); }
        t0 = sbw_ticks();
#if M4_MODE == 2
        st = m_explicit_eval(p, &u);
        it = 0;
#else
        st = m_qp_solve(p, &u, &it);
#endif
        t1 = sbw_ticks();
        printf("%d %d %lu\n", st, it, sbw_elapsed(t0, t1));
    }
    return 0;
}
"""


def _m4(src, P: np.ndarray, mode: int, wd: Path) -> np.ndarray:
    """Cortex-M4F instructions per call under qemu -icount (float build ``src``)."""
    d = wd / f"m4_{mode}"
    d.mkdir(parents=True, exist_ok=True)
    for f in M4_FILES:
        (d / f).write_text(template(f))
    (d / src.header_name).write_text(src.header)
    (d / src.source_name).write_text(src.source)
    rows = ",\n".join("{" + ", ".join(f"{float(np.float32(v))!r}f" for v in r) + "}"
                       for r in P)
    (d / "m4_params.h").write_text(f"#define M4_N {len(P)}\n#define M4_MODE {mode}\n"
                                   f"static const m_real M4_P[{len(P)}][m_NP] = {{{rows}}};\n")
    (d / "main.c").write_text(_M4_MAIN)
    mcu = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
    subprocess.run(["arm-none-eabi-gcc", "-O2", "-std=c99", *mcu, "--specs=rdimon.specs",
                    "-nostartfiles", "-T", "mps2_an386.ld", "-o", "a.elf", "main.c",
                    src.source_name, "startup_m4.c", "-lm"], cwd=d, check=True)
    r = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none",
                        "-serial", "none", "-icount", "shift=0", "-semihosting-config",
                        "enable=on,target=native", "-kernel", "a.elf"], cwd=d,
                       capture_output=True, text=True, timeout=1800, check=True)
    lines = r.stdout.split("\n")
    ct, ci = (int(v) for v in lines[0].split()[1:3])
    ticks = np.array([int(x.split()[2]) for x in lines[1:] if x.strip()])
    if len(ticks) != len(P):
        raise RuntimeError(f"m4: {len(ticks)} results for {len(P)} calls")
    return ticks * ci / ct


def _stats(a: np.ndarray) -> str:
    return f"median {np.median(a):7.0f}  p99 {np.percentile(a, 99):7.0f}  worst {a.max():7.0f}"


def measure(T: float, n: int, ncal: int, wd: Path, m4n: int = 0) -> None:
    d, tree = motor_solver(T), motor_tree(T)
    rng = np.random.default_rng(31)
    Pc, Pw = box_samples(rng, ncal), _trajectory(T, ncal, seed=32)
    probe = c_harness.build(emit_qp_c(with_cap(d, 50 * d.nr), None, prefix="m_"), "m_",
                            wd / "probe", "probe", ("-O2", "-std=c99"))
    it_c = np.array([r[1] for r in c_harness.run(probe, Pc, 0)])
    it_w = np.array([r[1] for r in c_harness.run(probe, Pw, 1)])
    cap = max(d.nz + 1, 2 * int(max(it_c.max(), it_w.max())))
    print(f"T = {T}: regions {len(tree.regions)}, laws {tree.n_laws}, nodes {tree.n_nodes}, "
          f"depth {tree.depth}, tables {tree.table_bytes(8)} B double / {tree.table_bytes(4)} B "
          f"float, offline {tree.offline_s:.1f} s")
    print(f"  iterations over {ncal} box samples (cold): median {np.median(it_c):.0f} worst "
          f"{it_c.max()};  {ncal} closed-loop steps (warm): median {np.median(it_w):.0f} "
          f"worst {it_w.max()}  ->  cap {cap}")
    dc = with_cap(d, cap)
    for real in ("double", "float"):
        exe = c_harness.build(emit_qp_c(dc, tree, prefix="m_", real=real), "m_", wd / real,
                              f"h_{real}", ("-O2", "-std=c99"))
        ic = _callgrind(exe, Pc[:n], 0, "m_qp_solve_ws", wd)
        iw = _callgrind(exe, Pw[:n], 1, "m_qp_solve_ws", wd)
        ie = _callgrind(exe, np.vstack([Pc[:n], Pw[:n]]), 2, "m_explicit_eval", wd)
        print(f"  {real:6s} online cold (box)   {_stats(ic)}")
        print(f"  {real:6s} online warm (loop)  {_stats(iw)}")
        print(f"  {real:6s} explicit (both)     {_stats(ie)}")
    if m4n > 0:
        src = emit_qp_c(dc, tree, prefix="m_", real="float")
        for mode, P, what in ((0, Pc[:m4n], "online cold (box)  "),
                              (1, Pw[:m4n], "online warm (loop) "),
                              (2, np.vstack([Pc[:m4n], Pw[:m4n]]), "explicit (both)    ")):
            print(f"  M4F    {what} {_stats(_m4(src, P, mode, wd))}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="calls measured per set")
    ap.add_argument("--ncal", type=int, default=100000, help="samples for the cap")
    ap.add_argument("--T", type=float, nargs="*", default=list(TS))
    ap.add_argument("--m4", action="store_true", help="also count on a Cortex-M4F (qemu)")
    ap.add_argument("--m4n", type=int, default=2000, help="calls per set on the M4F")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for T in a.T:
            measure(T, a.n, max(a.ncal, a.n), Path(tmp), a.m4n if a.m4 else 0)


if __name__ == "__main__":
    main()
