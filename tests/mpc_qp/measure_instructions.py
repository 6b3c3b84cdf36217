"""Measure the emitted C: iteration counts (cap calibration) and instructions per call.

Run:  PYTHONPATH=. python -m tests.mpc_qp.measure_instructions [--n 10000] [--ncal 100000]

For T = 0.1, 0.01, 0.001 on the motor δ-MPC (Ny = 20, Nu = 4, p = [rate, angle, u_prev, r,
f̂, τ_a]):

1. iteration counts of the C solver (bit-identical to the Python twin) over ``ncal`` box
   samples (cold start) and ``ncal`` closed-loop steps (warm chain); cap = 2 × worst;
2. x86-64 instructions per call, valgrind/callgrind with ``--toggle-collect`` on the solver
   (or the explicit evaluator) and ``--dump-after`` it (one profile per call), host gcc -O2,
   on ``n`` box samples (cold) and ``n`` closed-loop steps (warm), double and float builds.

Prints a table; writes nothing outside a temporary directory.  x86-64 counts are a proxy for
a Cortex-M4F (float build): Thumb-2 needs somewhat more instructions per operation.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np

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


def _stats(a: np.ndarray) -> str:
    return f"median {np.median(a):7.0f}  p99 {np.percentile(a, 99):7.0f}  worst {a.max():7.0f}"


def measure(T: float, n: int, ncal: int, wd: Path) -> None:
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="calls measured per set")
    ap.add_argument("--ncal", type=int, default=100000, help="samples for the cap")
    ap.add_argument("--T", type=float, nargs="*", default=list(TS))
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for T in a.T:
            measure(T, a.n, max(a.ncal, a.n), Path(tmp))


if __name__ == "__main__":
    main()
