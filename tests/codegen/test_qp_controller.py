"""The generated controller calling the exact QP solver (codegen.qp_embed, codegen.qp_call_c).

Controller: full state feedback on the motor δ-MPC of ``tests.mpc_qp.helpers`` (Ny 20, Nu 4,
p = [rate, angle, u_prev, r, f̂ = 0, τ_a]) with u_prev as its state, at T = 0.1, 0.01,
0.001 s.  Checks: the compiled C (host gcc, then -fsanitize=address,undefined) against the
golden vectors of the Python twin (double: ≤ 1e-12 V; float: ≤ 1e-5 V); the twin's moves
along the same run against Clarabel (an interior-point solver, independent of this code);
the explicit law with its online fallback; the cap path returns a move in the first-move box.
The Cortex-M4 run under qemu is marked slow.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.build import emit_float_c, golden_inputs
from codegen.floateval import FloatController
from codegen.program import Affine, Assign, Input, Program, QPSolve, State
from codegen.qp_embed import embed_qp
from mpc_qp.solvers import solve
from tests.mpc_qp.helpers import P_MAX, TS, motor_delta_qp, motor_tree

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                               reason="gcc/make not installed")
N_VEC = 150


def _program(T: float, y_max: float = 3.0) -> Program:
    """u = QP move at p = [y; u_prev; r; 0; τ_a]; u_prev ← u."""
    qp = motor_delta_qp(T)
    n_p = qp.np_
    place = {}
    for name, size in (("x", 2), ("u_prev", 1), ("r", 1), ("tau_a", 1)):
        M = np.zeros((n_p, size))
        s = qp.slice_of(name)
        M[s, :] = np.eye(size)
        place[name] = M
    ops = (Affine("p", ((place["x"], "y"), (place["u_prev"], "u_prev"), (place["r"], "r"),
                        (place["tau_a"], "tau")), group="mpc"),
           QPSolve("u", "p", qp, hold="u_prev"),
           Assign("u_prev", "u", group="mpc"))
    return Program((Input("y", 2, y_max), Input("r", 1, 3.0), Input("tau", 1, 1.0)),
                   (State("u_prev", np.zeros((1, 1)), 2.5),), ops, ("u",), T, "delta",
                   name="qp-feedback")


def _make_test(d: Path) -> float:
    """Run ``make test`` (host, then sanitizers); the largest golden error printed."""
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert r.stdout.count("PASS") == 2, r.stdout
    errs = [float(v) for v in re.findall(r"max \|err\| = ([0-9.eE+-]+)", r.stdout)]
    assert len(errs) == 2
    return max(errs)


def _run_twin(prog: Program, n: int) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """(p per step, u per step, status per step) of the Python twin on the golden inputs."""
    fc = FloatController(prog)
    seq = golden_inputs(prog, n, 0)
    P, U, st = [], [], []
    for k in range(n):
        u = fc.step(**{nm: seq[nm][k] for nm in prog.input_names})
        P.append(fc.value("p")[:, 0].copy())
        U.append(float(u[0, 0]))
        st.append(fc.qp_status)
    return np.array(P), np.array(U), st


@needs_gcc
@pytest.mark.parametrize("T", TS)
@pytest.mark.parametrize(("target", "real", "tol"),
                         [("c-double", "double", 1e-12), ("c-float", "float", 1e-5)])
def test_active_set_controller_c_equals_twin(tmp_path, T, target, real, tol):
    prog = embed_qp(_program(T), "active-set", real)
    d = emit_float_c(prog, tmp_path / "c", target, n_vectors=N_VEC)
    src = (d / "sbw_ctrl.c").read_text()
    assert "sbw_qp0_qp_solve_ws(" in src and "qp_status" in (d / "sbw_ctrl.h").read_text()
    assert _make_test(d) <= tol
    if real == "double":  # the twin against an independent solver on the same run
        P, U, st = _run_twin(prog, N_VEC)
        assert set(st) == {0}
        ref = np.array([solve(motor_delta_qp(T), p, "clarabel").u for p in P])
        assert np.max(np.abs(U - ref)) <= 1e-5
        assert np.max(np.abs(U)) > 0.5  # the move really varies (limits reached)


@needs_gcc
def test_explicit_controller_with_online_fallback(tmp_path):
    T = 0.01
    # |angle| up to 4 rad: some steps leave the law's box (±3 rad) and run the online solver
    prog = embed_qp(_program(T, y_max=8.0), "explicit", "double", tree=motor_tree(T))
    d = emit_float_c(prog, tmp_path / "c", "c-double", n_vectors=N_VEC)
    assert "sbw_qp0_explicit_eval(" in (d / "sbw_ctrl.c").read_text()
    assert np.all(prog.ops[1].solver.tree.p_max == P_MAX)
    assert _make_test(d) <= 1e-12
    fc = FloatController(prog)
    seq = golden_inputs(prog, N_VEC, 0)
    iters = []
    for k in range(N_VEC):
        u = fc.step(**{nm: seq[nm][k] for nm in prog.input_names})
        iters.append(fc.qp_iters)
        ref = solve(motor_delta_qp(T), fc.value("p"), "clarabel").u
        assert abs(float(u[0, 0]) - ref) <= 1e-5
    assert 0 in iters and max(iters) > 0  # both the law and the fallback served steps


@needs_gcc
def test_cap_path_in_the_controller_is_feasible(tmp_path):
    T = 0.1
    prog = embed_qp(_program(T), "active-set", "double", cap=1)
    P, U, st = _run_twin(prog, N_VEC)
    assert 1 in st  # the cap was hit
    for p, u, s in zip(P, U, st, strict=True):
        up = p[2]
        lo, hi = max(-2.5, up - 0.2), min(2.5, up + 0.2)
        assert lo - 1e-12 <= u <= hi + 1e-12, (s, u, lo, hi)
    d = emit_float_c(prog, tmp_path / "c", "c-double", n_vectors=N_VEC)
    assert _make_test(d) <= 1e-12


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None
                    or shutil.which("qemu-system-arm") is None,
                    reason="arm-none-eabi-gcc / qemu-system-arm not installed")
@pytest.mark.parametrize("T", TS)
def test_active_set_controller_on_cortex_m4(tmp_path, T):
    prog = embed_qp(_program(T), "active-set", "float")
    d = emit_float_c(prog, tmp_path / "c", "c-float", n_vectors=N_VEC)
    r = subprocess.run(["make", "-s", "mcu-test"], cwd=d, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0 and "PASS" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    err = float(re.search(r"max \|err\| = ([0-9.eE+-]+)", r.stdout).group(1))
    assert err <= 1e-5


@needs_gcc
def test_program_of_only_the_qp_call(tmp_path):
    """A program whose only op is the QP call (no CasADi function at all) still emits, builds
    and matches its twin: the move of p = the input vector."""
    qp = motor_delta_qp(0.01)
    prog = Program((Input("y", qp.np_, 3.0), Input("r", 1, 1.0)), (),
                   (QPSolve("u", "y", qp),), ("u",), 0.01, "delta", name="qp-only")
    d = emit_float_c(embed_qp(prog, "active-set", "double"), tmp_path / "c", "c-double",
                     n_vectors=20, seed=3)
    assert _make_test(d) <= 1e-12
