"""Benchmarks against named peers, measured side by side in one run.

Usage::

    python benchmarks/run.py [--quick] [--json] [-o reports/benchmarks.md] [--only CASE,...]

Every case runs ours and the peer on identical inputs in this one process run, several repeats,
and reports the median; ``speedup`` = peer / ours for times (> 1: ours is faster). Cases:

* ``lmi_theorem52``: repaired Theorem 5.2 on sbw2 (``sbw_design.design.synth.synthesize``: CVXPY
  problem construction + compilation + Clarabel + the numpy certificate) vs the same call with
  SCS; both certificates' margins are reported. ``lmi_theorem52_sweep``: 20-point T sweep with
  parameter reuse (``sbw_design.design.synth.sweep``) vs rebuilding the problem at every T.
* ``qp_step``: one δ-MPC move (Ny = 20, Nu = 4) by our generated C (CasADi c-double, timed in C
  with clock_gettime over many steps; benchmarks/c/time_step.c) vs OSQP, DAQP and Clarabel through
  their Python APIs on the identical QPs (the parameters p of the same run); peer = the fastest.
* ``controller_step_instructions/<target>``: instructions per step of the generated C under
  ``valgrind --tool=callgrind`` (host build), c-double and c-fixed16.
* ``fixed_point_eval``: :class:`codegen.fixed.FixedController` vs the same plan evaluated with
  fxpmath (benchmarks/fxpmath_peer.py); raw integers checked equal before the ratio is reported.
* ``simulate_10s_T0.001``: ``sbw_design.sim.run.run_controller`` (delta-mpc, DAQP per step) vs
  the same closed loop with the QP through a compiled, parametrised CVXPY problem + Clarabel.

``--json`` prints ``{"machine": {...}, "results": [{"case", "ours", "peer", "peer_value",
"unit", "speedup", ...}]}`` (extra keys per result: figure, met, includes, details).
Writes the markdown report (atomically) to ``-o`` (default ``reports/benchmarks.md`` for a
full run; ``--quick`` writes only with an explicit ``-o``).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata as md
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

HERE = Path(__file__).resolve().parent
PLANT = "sbw2"
T_CTRL = 0.01  # s, controller period of the qp_step / instructions / fixed-point cases
T_LMI = 0.01  # s, the single Theorem 5.2 design


@dataclass(frozen=True)
class Sizes:
    """Repeats and problem sizes of one mode (full / quick / smoke)."""

    mode: str
    repeats: int
    sweep_points: int
    c_steps: int  # steps per timed C repeat
    qp_params: int  # distinct QP parameters the peers solve
    qp_iters: int | None  # embedded-QP iterations (None: mpc_qp default)
    callgrind_steps: int
    fixed_steps: int
    sim_duration: float
    sim_peer_repeats: int


MODES = {
    "full": Sizes("full", 7, 20, 20000, 200, None, 200, 20, 10.0, 3),
    "quick": Sizes("quick", 3, 5, 5000, 50, None, 50, 3, 0.5, 1),
    "smoke": Sizes("smoke", 1, 2, 200, 5, 5, 5, 2, 0.02, 1),
}


@dataclass
class Result:
    case: str
    ours: float | None
    peer: str | None
    peer_value: float | None
    unit: str
    speedup: float | None
    figure: str
    met: bool | None
    includes: str
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"case": self.case, "ours": self.ours, "peer": self.peer,
                "peer_value": self.peer_value, "unit": self.unit, "speedup": self.speedup,
                "figure": self.figure, "met": self.met, "includes": self.includes,
                "details": self.details}


# --------------------------------------------------------------------------------- helpers


def _median_time(fn: Callable[[], Any], repeats: int) -> tuple[float, list[float]]:
    """Median wall time (s) of ``fn()`` over ``repeats`` calls (and the list)."""
    ts = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), ts


def _ratio(peer: float | None, ours: float | None) -> float | None:
    if peer is None or ours is None or not ours > 0:
        return None
    return float(peer / ours)


def _version(pkg: str) -> str | None:
    try:
        return md.version(pkg)
    except md.PackageNotFoundError:
        return None


def _first_line(cmd: list[str]) -> str | None:
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return None
    text = (out.stdout or out.stderr).strip().splitlines()
    return text[0] if text else None


def machine() -> dict[str, Any]:
    """CPU, cores, load, python and the versions of every package the cases use."""
    cpu = platform.processor() or None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    pk = ("numpy", "scipy", "cvxpy", "clarabel", "scs", "osqp", "daqp", "casadi", "fxpmath")
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "load_avg_1_5_15": load,
            **{p: _version(p) for p in pk},
            "gcc": _first_line(["gcc", "--version"]),
            "valgrind": _first_line(["valgrind", "--version"])}


def _plant() -> Any:
    from sbw_design.model.plant import builtin

    return builtin(PLANT)


# --------------------------------------------------------------------------------- LMI


def case_lmi(sz: Sizes) -> list[Result]:
    from sbw_design.design.synth import DesignOptions, sweep, synthesize

    plant = _plant()
    designs: dict[str, Any] = {}

    def one(solver: str) -> Callable[[], None]:
        def f() -> None:
            designs[solver] = synthesize(plant, "5.2", "repaired", T_LMI,
                                         DesignOptions(solver=solver))
        return f

    t_cl, ts_cl = _median_time(one("clarabel"), sz.repeats)
    t_scs, ts_scs = _median_time(one("scs"), sz.repeats)
    cc, cs = designs["clarabel"].certificate, designs["scs"].certificate

    def lmi_min(c: Any) -> float:
        v = [m for k, m in c.margins.items() if k.startswith("lmi:")]
        return float(min(v)) if v else float("nan")

    # tight = little slack: both certificates hold and ours satisfies the assembled LMIs closer
    # to their boundary (the optimum of the same problem) than SCS's solution does
    tighter = bool(cc.holds and cs.holds and lmi_min(cc) <= lmi_min(cs))
    faster = t_cl < t_scs
    res = [Result(
        "lmi_theorem52", t_cl, "SCS (same CVXPY problem)", t_scs, "s", _ratio(t_scs, t_cl),
        "faster than SCS with a tighter certificate; < 0.2 s",
        bool(faster and tighter and t_cl < 0.2),
        "sbw_design.design.synth.synthesize(sbw2, '5.2', 'repaired', T=0.01): "
        "both LMIs built in CVXPY, "
        "compiled, solved (Clarabel vs SCS, project tolerances) + numpy certificate",
        {"times_clarabel_s": ts_cl, "times_scs_s": ts_scs,
         "certificate_clarabel": {"holds": cc.holds, "spectral_radius": cc.spectral_radius,
                                  "margins": cc.margins},
         "certificate_scs": {"holds": cs.holds, "spectral_radius": cs.spectral_radius,
                             "margins": cs.margins},
         "tighter": tighter,
         "tighter_definition": "both certificates hold and ours has less slack: its worst LMI "
                               "margin (−max eig of the assembled LMIs at the recovered gains) "
                               "≤ SCS's. SCS needs a 100× larger strictness margin (1e-4 vs "
                               "1e-6, ≥ 10× its tolerance), so its LMIs hold with more slack; "
                               "compare the stability margins (1 − ρ) too",
         "worst_lmi_margin": {"clarabel": lmi_min(cc), "scs": lmi_min(cs)},
         "faster": faster, "under_0.2s": t_cl < 0.2})]

    Ts = [float(x) for x in np.logspace(-1, -4, sz.sweep_points)]
    rows: dict[str, Any] = {}

    def reuse() -> None:
        rows["reuse"] = sweep(plant, "5.2", "repaired", Ts)

    def rebuild() -> None:
        rows["rebuild"] = [synthesize(plant, "5.2", "repaired", T) for T in Ts]

    t_re, ts_re = _median_time(reuse, max(1, sz.repeats // 2))
    t_rb, ts_rb = _median_time(rebuild, max(1, sz.repeats // 2))
    n_ok = sum(1 for r in rows["reuse"] if r.get("holds"))
    n_ok_rb = sum(1 for d in rows["rebuild"] if d.certificate.holds)
    res.append(Result(
        "lmi_theorem52_sweep", t_re, "rebuild CVXPY problem per T", t_rb, "s",
        _ratio(t_rb, t_re),
        f"{sz.sweep_points}-point sweep < 3 s (stated for 20 points) and faster "
        "than rebuilding",
        bool(t_re < 3.0 and t_re < t_rb and n_ok == len(Ts)),
        f"sbw_design.design.synth.sweep over {len(Ts)} log-spaced T in [1e-4, 0.1] s (Parameters "
        "updated, problems compiled once) vs synthesize() per T (Clarabel both)",
        {"T": Ts, "certified_reuse": n_ok, "certified_rebuild": n_ok_rb,
         "times_reuse_s": ts_re, "times_rebuild_s": ts_rb}))
    return res


# --------------------------------------------------------------------------------- controller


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
    return [Result(
        "qp_step", ours_s, best, tb, "s", sp_, "≥ 10× faster than the fastest Python-API peer",
        None if sp_ is None else bool(sp_ >= 10),
        "ours: one QP move of the generated CasADi c-double C (gcc -O2): the fixed-iteration "
        "dual-FGM on p, from p to the clamped first move (the QP alone, emitted from a program "
        "holding only the controller's QPSolve; the whole controller step is in details), "
        "median over repeats of ns/move in C; peers: the identical condensed QP at the same "
        "parameters p (the controller's own, from the same input sequence), per-solve Python "
        "wall time including forming q = F p and b(p), the API calls and extracting u",
        details)]


# --------------------------------------------------------------------------------- callgrind


def _callgrind_own(exe: Path, steps: int) -> float:
    with tempfile.TemporaryDirectory(prefix="cg.") as d:
        outf = Path(d) / "callgrind.out"
        cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={outf}",
               "--toggle-collect=sbw_ctrl_step", str(exe), str(steps), "0"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        if r.returncode != 0:
            raise RuntimeError(f"callgrind failed: {r.stderr[-1500:]}")
        for line in outf.read_text().splitlines():
            if line.startswith(("summary:", "totals:")):
                return int(line.split()[1]) / steps
    raise RuntimeError("callgrind: no summary line")


def _measure_module() -> Any:
    try:
        return importlib.import_module("codegen.measure")
    except ImportError:
        return None


def _instructions(ctrl: Ctrl, out: Path, steps: int) -> tuple[float, str]:
    meas = _measure_module()
    if meas is not None and hasattr(meas, "callgrind_instructions"):
        try:
            v = meas.callgrind_instructions(out)
            if isinstance(v, dict):
                v = next(v[k] for k in ("per_step", "instructions_per_step", "instructions")
                         if k in v)
            return float(v), "codegen.measure.callgrind_instructions(build_dir)"
        except Exception as exc:  # noqa: BLE001 - fall back to our own harness, say so
            note = f"codegen.measure failed ({type(exc).__name__}: {exc}); own harness"
    else:
        note = "own harness (codegen.measure not present)"
    exe = _build_harness(ctrl, out, "-O2", ["-g"])
    return _callgrind_own(exe, steps), (
        f"{note}: valgrind --tool=callgrind --toggle-collect=sbw_ctrl_step on "
        f"benchmarks/c/time_step.c (gcc -O2), Ir / {steps} steps")


def case_instructions(sz: Sizes, tmp: Path) -> list[Result]:
    ctrl = controller(sz)
    res = []
    fig = "≤ 20 000 instructions per step"
    if shutil.which("valgrind") is None:
        for t in ("c-double", "c-fixed16"):
            res.append(Result(f"controller_step_instructions/{t}", None, None, None,
                              "instructions", None, fig, None, "valgrind not installed", {}))
        return res
    out = tmp / "cg_double"
    _emit(ctrl, out)
    n, how = _instructions(ctrl, out, sz.callgrind_steps)
    res.append(Result("controller_step_instructions/c-double", n, None, None, "instructions",
                      None, fig, bool(n <= 20000),
                      "one sbw_ctrl_step of the CasADi c-double C, host x86-64; " + how,
                      {"qp_iters": _iters(sz), "qp_restart": _restart()}))
    try:
        fixed_c = importlib.import_module("codegen.fixed_c")
        emit_fixed_c = fixed_c.emit_fixed_c
    except (ImportError, AttributeError) as exc:
        res.append(Result("controller_step_instructions/c-fixed16", None, None, None,
                          "instructions", None, fig, None,
                          f"not available: codegen.fixed_c.emit_fixed_c missing ({exc})", {}))
        return res
    try:
        outf = tmp / "cg_fixed16"
        emit_fixed_c(ctrl.expanded, None, _ranges(ctrl), outf, target="c-fixed16", n_vectors=2)
        n16, how16 = _instructions(ctrl, outf, sz.callgrind_steps)
        cfg = fixed_c.target_config("c-fixed16") if hasattr(fixed_c, "target_config") else None
        res.append(Result("controller_step_instructions/c-fixed16", n16, None, None,
                          "instructions", None, fig, bool(n16 <= 20000),
                          "one sbw_ctrl_step of the fixed-point C from codegen.fixed_c."
                          "emit_fixed_c(target='c-fixed16', its default config), host x86-64; "
                          + how16, {"config": None if cfg is None else repr(cfg),
                                    "qp_iters": _iters(sz), "qp_restart": _restart()}))
    except Exception as exc:  # noqa: BLE001 - report, do not hide
        res.append(Result("controller_step_instructions/c-fixed16", None, None, None,
                          "instructions", None, fig, None,
                          f"not available: {type(exc).__name__}: {str(exc)[:300]}", {}))
    return res


# --------------------------------------------------------------------------------- fixed point


def _ranges(ctrl: Ctrl) -> dict[str, float]:
    from codegen.floateval import FloatController

    fc = FloatController(ctrl.expanded, track_ranges=True)
    for k in range(ctrl.n_in):
        fc.step(**{n: ctrl.inputs[n][k] for n in ctrl.expanded.input_names})
    return fc.ranges()


def fixed_equal(plan: Any, inputs: dict[str, np.ndarray], steps: int) -> dict[str, Any]:
    """Run FixedController and the fxpmath peer over ``steps`` inputs; compare every signal."""
    from benchmarks.fxpmath_peer import FxpPeer
    from codegen.fixed import FixedController

    prog = plan.program
    ours, peer = FixedController(plan), FxpPeer(plan)
    mism: list[str] = []
    n_cmp = 0
    outs = []
    for k in range(steps):
        kw = {n: inputs[n][k] for n in prog.input_names}
        a = np.asarray(ours.step_raw(**kw))
        b = np.asarray(peer.step_raw(**kw))
        outs.append(a.reshape(-1).tolist())
        if not np.array_equal(a, b):
            mism.append(f"step {k}: output {a.ravel().tolist()} vs {b.ravel().tolist()}")
        for name in prog.signals:
            if prog.is_input(name) or name not in peer.env:
                continue
            n_cmp += 1
            x, y = ours.raw(name), np.asarray(peer.env[name].val, dtype=np.int64)
            if x is None or not np.array_equal(np.asarray(x).reshape(-1), y.reshape(-1)):
                mism.append(f"step {k}: signal {name}")
    return {"equal": not mism, "mismatches": mism[:10], "signals_compared": n_cmp,
            "raw_outputs": outs}


def case_fixed(sz: Sizes) -> list[Result]:
    from benchmarks.fxpmath_peer import FxpPeer
    from codegen.fixed import FixedConfig, FixedController, plan_fixed

    ctrl = controller(sz)
    plan = plan_fixed(ctrl.expanded, FixedConfig(16), _ranges(ctrl))
    steps = min(sz.fixed_steps, ctrl.n_in)
    eq = fixed_equal(plan, ctrl.inputs, steps)
    names = ctrl.expanded.input_names
    seq = [{n: ctrl.inputs[n][k] for n in names} for k in range(steps)]
    ours, peer = FixedController(plan), FxpPeer(plan)

    def run(c: Any) -> Callable[[], None]:
        def f() -> None:
            c.reset()
            for kw in seq:
                c.step_raw(**kw)
        return f

    t_o, _ = _median_time(run(ours), sz.repeats)
    t_p, _ = _median_time(run(peer), max(1, min(sz.repeats, 3)))
    to, tp = t_o / steps, t_p / steps
    sp_ = _ratio(tp, to) if eq["equal"] else None
    return [Result(
        "fixed_point_eval", to, "fxpmath 0.4.10 (benchmarks/fxpmath_peer.py)", tp, "s/step", sp_,
        "≥ 20× faster than fxpmath, raw integers equal",
        bool(eq["equal"] and sp_ is not None and sp_ >= 20),
        "one controller step (observer, FTC law, nominal model, expanded dual-FGM QP) of the "
        "same FixedPlan (FixedConfig(16): 16-bit coefficients, 32-bit signals/accumulators, "
        "floor, saturate), from reset over the same inputs, per-step mean, median over repeats",
        {"integers_equal": eq["equal"], "mismatches": eq["mismatches"],
         "signal_comparisons": eq["signals_compared"], "steps": steps,
         "qp_iters": _iters(sz)})]


# --------------------------------------------------------------------------------- simulation


class _CvxpyQPController:
    """The same Program with its QPSolve through a parametrised CVXPY problem + Clarabel.

    The problem is built and compiled once (p is a cp.Parameter); each step sets p and calls
    ``problem.solve(solver="CLARABEL")``. Everything else is :class:`FloatController`.
    """

    def __init__(self, program: Any) -> None:
        import cvxpy as cp

        from codegen.floateval import FloatController

        qp_holder = self

        class _FC(FloatController):
            def _qp_closure(self, op: Any):  # type: ignore[override]
                return qp_holder._closure(self, op)

        self._cp = cp
        self._probs: dict[int, Any] = {}
        self.fc = _FC(program)
        self._has_f = "fh" in program.state_names
        self._tau = "tau" in program.input_names
        self.fault_estimate: float | None = 0.0 if self._has_f else None

    def _closure(self, fc: Any, op: Any) -> Callable[[], None]:
        cp = self._cp
        qp = op.qp
        z = cp.Variable((qp.nz, 1))
        p = cp.Parameter((qp.np_, 1))
        H = 0.5 * (qp.H + qp.H.T)
        obj = 0.5 * cp.quad_form(z, cp.psd_wrap(H)) + cp.sum(cp.multiply(qp.F @ p, z))
        prob = cp.Problem(cp.Minimize(obj), [qp.A_in @ z <= qp.b0 + qp.S @ p])
        vals, ps, w = fc._vals, fc._slot[op.p], fc._slot[op.out]
        hs = fc._slot[op.hold] if op.hold else None

        def f() -> None:
            p.value = np.asarray(vals[ps], dtype=float)
            try:
                prob.solve(solver="CLARABEL")
                ok = prob.status in ("optimal", "optimal_inaccurate") and z.value is not None
            except cp.error.SolverError:
                ok = False
            if ok:
                u = float(qp.u_from_z(z.value, p.value))
            else:
                fc.qp_failures += 1
                u = float(vals[hs][0, 0]) if hs is not None else 0.0
            vals[w] = np.array([[u]])
        return f

    @property
    def qp_failures(self) -> int:
        return self.fc.qp_failures

    def reset(self) -> None:
        self.fc.reset()
        self.fault_estimate = 0.0 if self._has_f else None

    def step(self, y: float, r: float, tau_a_meas: float = 0.0) -> float:
        args = (y, r, tau_a_meas) if self._tau else (y, r)
        u = float(self.fc.step(*args)[0, 0])
        if self._has_f:
            self.fault_estimate = float(self.fc.value("fh")[0, 0])
        return u


def case_simulate(sz: Sizes) -> list[Result]:
    from sbw_design.control.controllers import build_program
    from sbw_design.model.delta import c2delta
    from sbw_design.sim.closedloop import simulate_loop
    from sbw_design.sim.run import design_gains, run_controller

    T, dur, scen = 0.001, sz.sim_duration, "f1"
    plant = _plant()
    gains = design_gains("5.2", plant, T)
    runs: dict[str, Any] = {}

    def ours() -> None:
        runs["ours"] = run_controller(plant, "delta-mpc", scen, T=T, duration=dur, gains=gains)

    def peer() -> None:
        prog = build_program("delta-mpc", c2delta(plant, T), gains, scheme="5.4")
        runs["peer"] = simulate_loop(plant, _CvxpyQPController(prog), scen, T=T, duration=dur)

    t_o, ts_o = _median_time(ours, sz.repeats)
    t_p, ts_p = _median_time(peer, sz.sim_peer_repeats)
    du = float(np.max(np.abs(runs["ours"].result.u - runs["peer"].u)))
    steps = int(round(dur / T))
    return [Result(
        f"simulate_{dur:g}s_T0.001", t_o, "same loop, QP via CVXPY (compiled once) + Clarabel",
        t_p, "s", _ratio(t_p, t_o), "none stated (wall time only)", None,
        f"run_controller(sbw2, 'delta-mpc', scheme 5.4, scenario {scen}, T = 1 ms, {dur:g} s "
        f"= {steps} steps, gains designed beforehand): controller build + plant/vehicle "
        "integration + controller (DAQP via mpc_qp per step); peer: the same program, loop and "
        "plant with the QP solved per step by cp.Problem.solve(CLARABEL) on a Parameter p",
        {"steps": steps, "times_ours_s": ts_o, "times_peer_s": ts_p,
         "max_abs_u_difference": du,
         "qp_failures": {"ours": runs["ours"].result.qp_failures,
                         "peer": runs["peer"].qp_failures}})]


# --------------------------------------------------------------------------------- output


CASES = ("lmi_theorem52", "qp_step", "controller_step_instructions", "fixed_point_eval",
         "simulate")


def _fmt(v: float | None, unit: str) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    if unit in ("s", "s/step"):
        if v < 1e-3:
            return f"{v * 1e6:.2f} µs"
        if v < 1:
            return f"{v * 1e3:.2f} ms"
        return f"{v:.2f} s"
    if unit == "instructions":
        return f"{v:,.0f}"
    return f"{v:.4g}"


def _met(m: bool | None) -> str:
    return "n/a" if m is None else ("met" if m else "MISSED")


def markdown(results: list[Result], mach: dict[str, Any], sz: Sizes, provisional: bool) -> str:
    lines = ["# Benchmarks", ""]
    if provisional:
        lines += ["**Provisional (contended machine)**: measured while other jobs shared the 2 "
                  "cores; the lead re-runs the full benchmark on a quiet machine.", ""]
    lines += [f"Generated by `python benchmarks/run.py` (mode: {sz.mode}, {sz.repeats} repeats, "
              "median) on " + time.strftime("%Y-%m-%d %H:%M:%S %Z") + ". speedup = peer / ours "
              "(> 1: ours faster). Generated controller: δ-MPC FTC scheme 5.4 on sbw2, T = "
              f"{T_CTRL} s, Ny = 20, Nu = 4, embedded dual-FGM QP with {_iters(sz)} iterations, "
              f"momentum restart every {_restart()} (mpc_qp.solvers.DEFAULT_ITERS / "
              "DEFAULT_RESTART, as `sbw-design codegen` emits, unless `--qp-iters`).", "",
              "| case | ours | peer | peer value | speedup | figure to reach | met |",
              "|---|---|---|---|---|---|---|"]
    for r in results:
        sp_ = "—" if r.speedup is None else f"{r.speedup:.1f}×"
        lines.append(f"| {r.case} | {_fmt(r.ours, r.unit)} | {r.peer or 'none'} | "
                     f"{_fmt(r.peer_value, r.unit)} | {sp_} | {r.figure} | {_met(r.met)} |")
    lines += ["", "## Machine", ""]
    lines += [f"- {k}: {v}" for k, v in mach.items()]
    lines += ["", "## What each time includes", ""]
    for r in results:
        lines += [f"### {r.case}", "", r.includes, ""]
        d = {k: v for k, v in r.details.items() if k != "raw_outputs"}
        if d:
            lines += ["```json", json.dumps(d, indent=1, default=float, ensure_ascii=False),
                      "```", ""]
    return "\n".join(lines)


def table(results: list[Result]) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title="sbw-design benchmarks (speedup = peer / ours)")
    for c in ("case", "ours", "peer", "peer value", "speedup", "figure", "met"):
        t.add_column(c)
    for r in results:
        t.add_row(r.case, _fmt(r.ours, r.unit), r.peer or "none", _fmt(r.peer_value, r.unit),
                  "—" if r.speedup is None else f"{r.speedup:.1f}×", r.figure, _met(r.met))
    con = Console()
    Console(width=max(con.width, 150)).print(t)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and smaller sizes")
    ap.add_argument("--json", action="store_true", help="print the results as JSON only")
    ap.add_argument("-o", "--output", default=None,
                    help="markdown report path (default reports/benchmarks.md for a full run)")
    ap.add_argument("--only", default=None, help=f"comma list of cases: {', '.join(CASES)}")
    ap.add_argument("--provisional", action="store_true",
                    help="mark the report 'provisional (contended machine)'")
    ap.add_argument("--qp-iters", type=int, default=None,
                    help="embedded-QP iterations of the generated controller (default: mpc_qp's)")
    ap.add_argument("--smoke", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    sz = MODES["smoke" if a.smoke else "quick" if a.quick else "full"]
    if a.qp_iters is not None:
        if a.qp_iters < 1:
            ap.error("--qp-iters must be ≥ 1")
        sz = replace(sz, qp_iters=a.qp_iters)
    only = set(CASES) if a.only is None else {c.strip() for c in a.only.split(",") if c.strip()}
    unknown = only - set(CASES)
    if unknown:
        ap.error(f"unknown case(s) {', '.join(sorted(unknown))}; choose from {', '.join(CASES)}")
    results: list[Result] = []
    with tempfile.TemporaryDirectory(prefix="sbw-bench.") as d:
        tmp = Path(d)
        if "lmi_theorem52" in only:
            results += case_lmi(sz)
        if "qp_step" in only:
            results += case_qp_step(sz, tmp)
        if "controller_step_instructions" in only:
            results += case_instructions(sz, tmp)
        if "fixed_point_eval" in only:
            results += case_fixed(sz)
        if "simulate" in only:
            results += case_simulate(sz)
    mach = machine()
    out = a.output if a.output is not None else (
        None if sz.mode != "full" else str(ROOT / "reports" / "benchmarks.md"))
    if out:
        from codegen.atomic import write_text as atomic_write_text

        atomic_write_text(out, markdown(results, mach, sz, a.provisional))
    if a.json:
        print(json.dumps({"machine": mach, "mode": sz.mode,
                          "results": [r.to_dict() for r in results]},
                         default=float, ensure_ascii=False))
    else:
        table(results)
        if out:
            print(f"report written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
