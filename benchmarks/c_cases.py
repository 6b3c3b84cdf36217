"""Benchmark cases of benchmarks/run.py on the generated C: the QP move against the Python-API
peers, and the instructions per controller step."""

from __future__ import annotations

import json
import shutil
import statistics
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import (
    HERE,
    T_CTRL,
    Result,
    Sizes,
    _median_time,
    _plant,
    _ratio,
)


@dataclass
class Ctrl:
    """The δ-MPC FTC of scheme 5.4 on sbw2 at T_CTRL, unexpanded and expanded."""

    program: Any
    expanded: Any
    qp: Any
    inputs: dict[str, np.ndarray]
    n_in: int


_CTRL: dict[Any, Ctrl] = {}


def controller(sz: Sizes) -> Ctrl:
    key = sz.qp_iters
    if key in _CTRL:
        return _CTRL[key]
    from codegen.build import golden_inputs
    from codegen.program import QPSolve, expand_qp
    from mpc_qp.settings import MPCSettings
    from sbw_design.control.controllers import build_program
    from sbw_design.model.delta import c2delta
    from sbw_design.sim.run import design_gains

    plant = _plant()
    gains = design_gains("5.2", plant, T_CTRL)
    prog = build_program("delta-mpc", c2delta(plant, T_CTRL), gains, scheme="5.4",
                         settings=MPCSettings(Ny=20, Nu=4))
    qp = next(op.qp for op in prog.ops if isinstance(op, QPSolve))
    ex = expand_qp(prog, iters=sz.qp_iters)
    n_in = max(2, min(200, sz.qp_params))
    c = Ctrl(prog, ex, qp, golden_inputs(ex, n_in, seed=11), n_in)
    _CTRL[key] = c
    return c


def _iters(sz: Sizes) -> int:
    """Embedded-QP iteration count actually used."""
    from mpc_qp.solvers import DEFAULT_ITERS

    return int(sz.qp_iters or DEFAULT_ITERS)


def _restart() -> int | None:
    """Momentum restart period of the embedded QP (expand_qp's default, as `sbw-design codegen`)."""
    from mpc_qp.solvers import DEFAULT_RESTART

    return DEFAULT_RESTART


def _emit(ctrl: Ctrl, out: Path) -> Path:
    from codegen.build import emit_float_c

    return emit_float_c(ctrl.expanded, out, "c-double", n_vectors=2, seed=0)


def _write_inputs(ctrl: Ctrl, d: Path) -> None:
    names = ctrl.expanded.input_names
    y = np.hstack([ctrl.inputs[n] for n in names if n == "y"])
    r = np.hstack([ctrl.inputs[n] for n in names if n != "y"])

    def arr(name: str, a: np.ndarray) -> str:
        return (f"static const double {name}[{a.size}] = {{"
                + ", ".join(f"{v:.17g}" for v in a.reshape(-1)) + "};\n")

    (d / "time_inputs.h").write_text(f"#define TI_N {ctrl.n_in}\n" + arr("ti_y", y)
                                     + arr("ti_r", r), encoding="utf-8")


def _build_harness(ctrl: Ctrl, out: Path, opt: str = "-O2", extra: list[str] | None = None
                   ) -> Path:
    """Compile benchmarks/c/time_step.c against the controller sources in ``out``."""
    _write_inputs(ctrl, out)
    skip = {"test_main.c", "startup_m4.c", "sbw_golden.c", "time_step.c"}
    srcs = sorted(str(p) for p in out.glob("*.c") if p.name not in skip)
    exe = out / "time_step"
    cmd = ["gcc", "-std=c99", opt, *(extra or []), "-I", str(out), str(HERE / "c" / "time_step.c"),
           *srcs, "-o", str(exe), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        raise RuntimeError(f"gcc failed: {' '.join(cmd)}\n{r.stderr[-2000:]}")
    return exe


def _float_run(ctrl: Ctrl) -> tuple[list[np.ndarray], np.ndarray]:
    """Parameters p and embedded-QP moves u_nom of the expanded program on the inputs."""
    from codegen.floateval import FloatController

    fc = FloatController(ctrl.expanded)
    ps, un, us = [], [], []
    for k in range(ctrl.n_in):
        u = fc.step(**{n: ctrl.inputs[n][k] for n in ctrl.expanded.input_names})
        ps.append(np.array(fc.value("p"), dtype=float).copy())
        un.append(float(fc.value("un")[0, 0]))
        us.append(float(np.asarray(u)[0, 0]))
    return ps, np.array([un, us])


def _qp_peers(qp: Any, ps: list[np.ndarray], repeats: int) -> dict[str, dict[str, Any]]:
    """Per-solve median time (s) and the moves u of each Python-API peer over ``ps``."""
    import clarabel
    import daqp
    import osqp
    import scipy.sparse as sp

    from mpc_qp.solvers import solve

    H = 0.5 * (qp.H + qp.H.T)
    A = np.ascontiguousarray(qp.A_in)
    nc = A.shape[0]
    Hu = sp.csc_matrix(np.triu(H))
    Acsc = sp.csc_matrix(A)
    p0 = ps[0]
    peers: dict[str, Callable[[np.ndarray], float]] = {}

    o = osqp.OSQP()
    o.setup(Hu, (qp.F @ p0)[:, 0], Acsc, np.full(nc, -np.inf), qp.b(p0)[:, 0], verbose=False)

    def osqp_update(p: np.ndarray) -> float:
        o.update(q=(qp.F @ p)[:, 0], u=qp.b(p)[:, 0])
        return qp.u_from_z(o.solve().x.reshape(-1, 1), p)
    peers["osqp (setup once; update q, u + solve, warm start, defaults)"] = osqp_update

    dm = daqp.Model()
    blo = np.full(nc, -1e30)
    sense = np.zeros(nc, dtype=np.intc)
    dm.setup(np.ascontiguousarray(H), np.ascontiguousarray((qp.F @ p0)[:, 0]), A,
             np.ascontiguousarray(qp.b(p0)[:, 0]), blo, sense)

    def daqp_model(p: np.ndarray) -> float:
        dm.update(f=np.ascontiguousarray((qp.F @ p)[:, 0]),
                  bupper=np.ascontiguousarray(qp.b(p)[:, 0]))
        return qp.u_from_z(np.asarray(dm.solve()[0]).reshape(-1, 1), p)
    peers["daqp (Model: setup once; update f, bupper + solve)"] = daqp_model

    def daqp_solve(p: np.ndarray) -> float:
        x = daqp.solve(np.ascontiguousarray(H), np.ascontiguousarray((qp.F @ p)[:, 0]), A,
                       np.ascontiguousarray(qp.b(p)[:, 0]), blo, sense)[0]
        return qp.u_from_z(np.asarray(x).reshape(-1, 1), p)
    peers["daqp (daqp.solve: setup + solve per call)"] = daqp_solve

    st = clarabel.DefaultSettings()
    st.verbose = False
    cones = [clarabel.NonnegativeConeT(nc)]
    cs = clarabel.DefaultSolver(Hu, (qp.F @ p0)[:, 0], Acsc, qp.b(p0)[:, 0], cones, st)
    if cs.is_data_update_allowed():
        def clarabel_update(p: np.ndarray) -> float:
            cs.update(q=(qp.F @ p)[:, 0], b=qp.b(p)[:, 0])
            return qp.u_from_z(np.asarray(cs.solve().x).reshape(-1, 1), p)
        peers["clarabel (solver built once; update q, b + solve)"] = clarabel_update

    def clarabel_new(p: np.ndarray) -> float:
        s = clarabel.DefaultSolver(Hu, (qp.F @ p)[:, 0], Acsc, qp.b(p)[:, 0], cones, st)
        return qp.u_from_z(np.asarray(s.solve().x).reshape(-1, 1), p)
    peers["clarabel (DefaultSolver + solve per call)"] = clarabel_new

    for s in ("daqp", "osqp", "clarabel"):
        peers[f"mpc_qp.solvers.solve({s!r}) (scaling + setup + solve + feasibility check)"] = \
            (lambda p, s=s: solve(qp, p, s).u)

    out: dict[str, dict[str, Any]] = {}
    for name, fn in peers.items():
        us = [fn(p) for p in ps]  # warm-up + moves
        t, _ = _median_time(lambda fn=fn: [fn(p) for p in ps], repeats)
        out[name] = {"per_solve_s": t / len(ps), "u": us}
    return out


def _qp_only(ctrl: Ctrl, ps: list[np.ndarray]) -> Ctrl:
    """The QP move alone as a program (input y := the parameter vector p, r unused), expanded
    like the controller, with the controller's parameters as its inputs."""
    from codegen.program import Input, Program, QPSolve, expand_qp

    n_p = ctrl.qp.np_
    prog = Program((Input("y", n_p), Input("r", 1)), (), (QPSolve("u", "y", ctrl.qp),), ("u",),
                   T_CTRL, "delta", name="qp-move")
    ex = expand_qp(prog, iters=ctrl.expanded.meta.get("qp_iters"))
    y = np.hstack([p.reshape(-1, 1) for p in ps]).T
    return Ctrl(prog, ex, ctrl.qp, {"y": y, "r": np.zeros((len(ps), 1))}, len(ps))


def _exact_qp_step(qctrl: Ctrl, ps: list[np.ndarray], u_ref: np.ndarray, best: str,
                   tb: float, tmp: Path, sz: Sizes) -> Result:
    """The QP move realised as ``sbw-design codegen`` does by default for the float targets:
    the generated exact dual active-set solver (warm start), c-double, timed like the FGM move;
    its moves checked against Clarabel (1e-6 V: Clarabel's own accuracy at tol 1e-10)."""
    from codegen.qp_embed import embed_qp

    ectrl = Ctrl(qctrl.program, embed_qp(qctrl.program, "active-set", "double"), qctrl.qp,
                 qctrl.inputs, qctrl.n_in)
    t, rec = _time_c(ectrl, tmp / "c_double_qp_exact", sz)
    err = float(np.max(np.abs(np.array(rec["u"][: ectrl.n_in]) - u_ref)))
    if err > 1e-6:
        raise RuntimeError(f"qp_step/active-set: generated C move differs from Clarabel by "
                           f"{err:.3g} V")
    sp_ = _ratio(tb, t)
    return Result(
        "qp_step/active-set", t, best, tb, "s", sp_,
        "≥ 10× faster than the fastest Python-API peer", None if sp_ is None else bool(sp_ >= 10),
        "ours: one QP move of the generated exact dual active-set solver (codegen --qp "
        "active-set, the float targets' default; warm start from the previous move's working "
        "set) in c-double C (gcc -O2), the same parameters and harness as qp_step/fgm; peers as "
        "there", {"max_abs_u_vs_clarabel": err, "c_ns_per_move_repeats": rec["ns_per_step"]})


def _time_c(ctrl: Ctrl, out: Path, sz: Sizes) -> tuple[float, dict[str, Any]]:
    _emit(ctrl, out)
    exe = _build_harness(ctrl, out)
    run = subprocess.run([str(exe), str(sz.c_steps), str(max(3, sz.repeats))],
                         capture_output=True, text=True, timeout=600)
    rec = json.loads(run.stdout)
    return float(statistics.median(rec["ns_per_step"])) * 1e-9, rec


def case_qp_step(sz: Sizes, tmp: Path) -> list[Result]:
    from mpc_qp.solvers import solve

    ctrl = controller(sz)
    step_s, rec_step = _time_c(ctrl, tmp / "c_double", sz)
    ps, (un, us) = _float_run(ctrl)
    qctrl = _qp_only(ctrl, ps)
    ours_s, rec = _time_c(qctrl, tmp / "c_double_qp", sz)
    c_u = np.array(rec["u"][: qctrl.n_in])
    c_step_u = np.array(rec_step["u"][: ctrl.n_in])
    c_vs_ref = float(np.max(np.abs(c_u - un)))
    peers = _qp_peers(ctrl.qp, ps, sz.repeats)
    u_ref = np.array([solve(ctrl.qp, p, "clarabel", tol=1e-10).u for p in ps])
    best = min(peers, key=lambda k: peers[k]["per_solve_s"])
    tb = peers[best]["per_solve_s"]
    details = {
        "c_ns_per_move_repeats": rec["ns_per_step"], "c_steps_per_repeat": sz.c_steps,
        "c_ns_per_whole_controller_step": step_s * 1e9,
        "whole_step_speedup_vs_best_peer": _ratio(tb, step_s),
        "c_step_fails": rec["fails"] + rec_step["fails"],
        "qp": {"nz": ctrl.qp.nz, "nc": ctrl.qp.nc, "np": ctrl.qp.np_,
               "embedded_iters": _iters(sz), "embedded_restart": _restart()},
        "distinct_parameters": len(ps),
        "c_move_vs_python_embedded_max_abs_u": c_vs_ref,
        "c_whole_step_vs_python_reference_max_abs_u": float(np.max(np.abs(c_step_u - us))),
        "embedded_vs_exact_max_abs_u": float(np.max(np.abs(un - u_ref))),
        "peers": {k: {"per_solve_s": v["per_solve_s"],
                      "max_abs_u_vs_exact": float(np.max(np.abs(np.array(v["u"]) - u_ref)))}
                  for k, v in peers.items()},
    }
    if c_vs_ref > 1e-9:
        raise RuntimeError(f"qp_step: generated C move differs from the Python reference by "
                           f"{c_vs_ref:.3g} V")
    sp_ = _ratio(tb, ours_s)
    return [_exact_qp_step(qctrl, ps, u_ref, best, tb, tmp, sz), Result(
        "qp_step/fgm", ours_s, best, tb, "s", sp_,
        "≥ 10× faster than the fastest Python-API peer",
        None if sp_ is None else bool(sp_ >= 10),
        "ours: one QP move of the generated CasADi c-double C (gcc -O2): the fixed-iteration "
        "dual-FGM on p, from p to the clamped first move (the QP alone, emitted from a program "
        "holding only the controller's QPSolve; the whole controller step is in details), "
        "median over repeats of ns/move in C; peers: the identical condensed QP at the same "
        "parameters p (the controller's own, from the same input sequence), per-solve Python "
        "wall time including forming q = F p and b(p), the API calls and extracting u",
        details)]


# --------------------------------------------------------------------------------- callgrind


def _instructions(ctrl: Ctrl, out: Path, steps: int) -> tuple[float, str]:
    """Instructions per ``sbw_ctrl_step`` of the directory ``out`` (codegen.measure); a
    failing measurement raises (no other harness stands in for it)."""
    from codegen.measure import callgrind_instructions

    v = callgrind_instructions(out)
    if not v.passed:
        raise RuntimeError("controller_step_instructions: the golden comparison failed")
    return float(v.per_step), (f"codegen.measure.callgrind_instructions: {v.how}, "
                               f"{v.total} Ir / {v.steps} steps")


def case_instructions(sz: Sizes, tmp: Path) -> list[Result]:
    """Instructions per controller step (codegen.measure, host callgrind), c-double and
    c-fixed16 with the fast-gradient QP, and the worst step of c-fixed16 with the explicit law;
    raises when a measurement cannot be made."""
    from benchmarks.fixed_case import _ranges
    from codegen.fixed_c import emit_fixed_c

    if shutil.which("valgrind") is None:
        raise RuntimeError("controller_step_instructions: valgrind is not installed")
    ctrl = controller(sz)
    # the figure set for the fast gradient before the exact QP existed (the defaults are now
    # active-set for c-double and the explicit law for c-fixed16: their rows are qp_exact_m4
    # and c-fixed16-explicit)
    fig = "≤ 20 000 instructions per step (fast gradient)"
    res = []
    out = tmp / "cg_double"
    _emit(ctrl, out)
    n, how = _instructions(ctrl, out, sz.callgrind_steps)
    res.append(Result("controller_step_instructions/c-double-fgm", n, None, None, "instructions",
                      None, fig, bool(n <= 20000),
                      "one sbw_ctrl_step of the CasADi c-double C (fast-gradient QP), host "
                      "x86-64; " + how, {"qp_iters": _iters(sz), "qp_restart": _restart()}))
    outf = tmp / "cg_fixed16"
    emit_fixed_c(ctrl.expanded, None, _ranges(ctrl), outf, target="c-fixed16", n_vectors=2)
    n16, how16 = _instructions(ctrl, outf, sz.callgrind_steps)
    res.append(Result("controller_step_instructions/c-fixed16-fgm", n16, None, None,
                      "instructions", None, fig, bool(n16 <= 20000),
                      "one sbw_ctrl_step of the fixed-point C from codegen.fixed_c.emit_fixed_c"
                      "(target='c-fixed16', its default config, fast-gradient QP), host x86-64; "
                      + how16, {"qp_iters": _iters(sz), "qp_restart": _restart()}))
    res += _explicit16(ctrl, tmp)
    return res


#: golden vectors over which the explicit law's worst step is taken
EXPLICIT_STEPS = 200


def _explicit16(ctrl: Ctrl, tmp: Path) -> list[Result]:
    """Worst step of c-fixed16 with the QP as the fixed-point explicit law (codegen.fixed_qp,
    box from the declared ranges and a float run: what ``sbw-design codegen`` emits), on the
    host (callgrind) and on the Cortex-M4 (qemu -icount)."""
    from codegen.fixed_c import emit_fixed_c
    from codegen.fixed_qp import fixed_qp_program
    from codegen.measure import callgrind_per_step

    prog, _ = fixed_qp_program(ctrl.program, "explicit")
    out = tmp / "cg_fixed16_explicit"
    emit_fixed_c(prog, None, None, out, target="c-fixed16", n_vectors=EXPLICIT_STEPS)
    per = callgrind_per_step(out)
    worst = float(max(per))
    info = prog.meta["qp_explicit"][0]
    m4 = _m4_per_step(out, EXPLICIT_STEPS)
    sizes = {"regions": info["regions"], "laws": info["laws"], "nodes": info["nodes"],
             "depth": info["depth"]}
    how = f"over {EXPLICIT_STEPS} golden vectors of the fixed-point C (target='c-fixed16', QP as "
    return [Result("controller_step_instructions/c-fixed16-explicit", worst, None, None,
                   "instructions", None, "≤ 5 000 instructions per step (worst step)",
                   bool(worst <= 5000),
                   f"worst sbw_ctrl_step {how}the explicit law in integers), host x86-64; "
                   "codegen.measure.callgrind_per_step -O2",
                   {"mean": sum(per) / len(per), **sizes}),
            Result("controller_step_m4/c-fixed16-explicit", float(m4.max()), None, None,
                   "instructions", None, "≤ 5 000 instructions per step (worst step)",
                   bool(m4.max() <= 5000),
                   f"worst sbw_ctrl_step {how}the explicit law in integers), Cortex-M4 under "
                   "qemu -icount (benchmarks/c/bench_ctrl.c, moves equal to the golden ones)",
                   {"median": float(np.median(m4)), **sizes})]


def _m4_per_step(d: Path, n: int) -> np.ndarray:
    """Cortex-M4 instructions of each sbw_ctrl_step of the fixed-point directory ``d`` under
    qemu -icount (benchmarks/c/bench_ctrl.c with raw golden inputs; benchmarks/qp_build.py's
    M4 build and run); raises if the image's moves differ from the golden outputs."""
    import re

    from benchmarks.qp_build import _parse, build_m4, qemu_run

    m4d = d / "m4_bench"
    m4d.mkdir()
    srcs = [Path(__file__).parent / "c" / "bench_ctrl.c", d / "sbw_ctrl.c", d / "sbw_golden.c"]
    elf, _ = build_m4(m4d, srcs, ["-DBENCH_GOLDEN_RAW"], [d])
    _, _, u, ins, _ = _parse(qemu_run(elf, m4d), n)
    body = re.search(r"sbw_golden_u\[[^]]*\]\s*=\s*\{([^}]*)\}",
                     (d / "sbw_golden.c").read_text())
    if body is None:
        raise RuntimeError("controller_step_instructions: no sbw_golden_u in sbw_golden.c")
    gold = np.array([float(v) for v in body.group(1).replace("\n", " ").split(",") if v.strip()])
    if not np.array_equal(u, gold[:n]):
        raise RuntimeError("controller_step_instructions: the M4 moves differ from the golden")
    return ins


# --------------------------------------------------------------------------------- fixed point


