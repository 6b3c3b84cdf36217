"""CasADi float C (codegen.casadi_c / codegen.build) against the Python float64 reference.

The controller is the real δ-MPC FTC of scheme 5.4 on sbw2 at T = 0.01 s, with gains from an
independent python-control design (dlqr K on the shift model, pole-placement observer L, a
fault gain G), QP expanded as ``sbw-design codegen`` does by default (40 iterations of the
two-sided dual fast gradient method, momentum restart every 10).  The generated C is compiled
and run by its own Makefile: host gcc (strict warnings), the address/undefined sanitizer build,
and the Cortex-M4F build under qemu mps2-an386; hypothesis input rows are replayed through the
compiled harness and compared with the float64 evaluator.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import codegen.build as cbuild
from codegen.build import emit_float_c, golden_inputs
from codegen.casadi_c import emit_c, step_function
from codegen.exceptions import ProgramError
from codegen.floateval import FloatController
from sbw_design.control.controllers import build_program
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin

from .c_dirs import corrupted_copy, make, placed_delta_mpc

T = 0.01
ITERS = 40
RESTART = 10


def _program(iters: int = ITERS, restart: int | None = RESTART):
    return placed_delta_mpc(T, iters, restart)


@pytest.fixture(scope="module")
def program():
    return _program()


@pytest.fixture(scope="module")
def out_double(program, tmp_path_factory):
    return emit_float_c(program, tmp_path_factory.mktemp("cd") / "out", "c-double",
                        n_vectors=150, seed=7)




def test_step_function_matches_float_reference(program):
    """The op walk (whole step as one CasADi Function, Loops via fold) equals floateval."""
    F = step_function(program)
    fc = FloatController(program)
    seq = golden_inputs(program, 60, 3)
    st = [s.init for s in program.states]
    worst = 0.0
    for k in range(60):
        a = [seq[n][k] for n in program.input_names]
        u = fc.step(*a)
        out = F(*st, *a)
        st = [np.array(o) for o in out[:len(st)]]
        worst = max(worst, abs(float(out[-1]) - float(u[0, 0])))
        for s, v in zip(program.states, st, strict=True):
            np.testing.assert_allclose(v, fc.value(s.name), rtol=1e-12, atol=1e-12)
    assert worst < 1e-12


def test_host_double_exact(out_double):
    r = make(out_double, "test-host")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "PASS" in r.stdout
    m = re.search(r"max \|err\| = ([0-9.eE+-]+)", r.stdout)
    assert m and float(m.group(1)) <= 1e-9


def test_sanitizer_build_clean(out_double):
    r = make(out_double, "test-asan")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "PASS" in r.stdout
    assert "runtime error" not in r.stderr and "AddressSanitizer" not in r.stderr


def test_corrupted_golden_fails(out_double, tmp_path):
    # far above the 1e-9 tolerance, far below any visible change
    d = corrupted_copy(out_double, tmp_path / "bad", lambda v: repr(float(v) + 1e-6))
    r = make(d, "test-host")
    assert r.returncode != 0
    assert "FAIL" in r.stdout and "step 0 u[0]" in r.stdout


def test_float_target_within_stated_tolerance(program, tmp_path):
    d = emit_float_c(program, tmp_path / "f", "c-float", n_vectors=150, seed=7)
    assert "typedef float sbw_real;" in (d / "sbw_ctrl.h").read_text()
    r = make(d, "test-host")
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"max \|err\| = ([0-9.eE+-]+)", r.stdout)
    # float32 really is used (error well above double round-off) and inside the stated 2 mV
    assert m and 1e-9 < float(m.group(1)) < cbuild.TOLERANCES["c-float"][0]


@pytest.mark.slow
def test_mcu_under_qemu(out_double):
    r = make(out_double, "mcu-test", timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "PASS" in r.stdout
    s = make(out_double, "size")
    assert s.returncode == 0, s.stdout + s.stderr
    assert "sbw_casadi.o" in s.stdout


def test_output_dir_is_atomic(program, tmp_path, monkeypatch):
    out = tmp_path / "o"
    emit_float_c(program, out, "c-double", n_vectors=5, seed=1)
    before = (out / "sbw_golden.c").read_text()

    def boom(name: str) -> str:
        raise RuntimeError("template missing")

    monkeypatch.setattr(cbuild, "template", boom)
    with pytest.raises(RuntimeError):
        emit_float_c(program, out, "c-double", n_vectors=9, seed=2)
    assert (out / "sbw_golden.c").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_rejects_bad_target_and_unexpanded_qp(program):
    with pytest.raises(ProgramError):
        emit_c(program, "c-fixed16")
    m = c2delta(builtin("sbw2"), T)
    raw = build_program("delta-mpc", m, {"K": np.zeros((1, 2)), "L": np.ones((2, 1)),
                                         "G": np.ones((1, 1))}, scheme="5.4")
    with pytest.raises(ProgramError, match="expand_qp"):
        emit_c(raw, "c-double")


@pytest.fixture(scope="module")
def host_double(out_double):
    r = make(out_double, "build/host/test_main")
    assert r.returncode == 0, r.stdout + r.stderr
    return out_double / "build" / "host" / "test_main"


_row = st.tuples(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8), st.floats(-400.0, 400.0))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(rows=st.lists(_row, min_size=1, max_size=60))
def test_c_equals_reference_on_random_rows(program, host_double, rows):
    """Any input sequence in the declared ranges: C double == float64 evaluator within 1e-9."""
    text = "".join(f"{y!r} {r!r} {t!r}\n" for y, r, t in rows)
    res = subprocess.run([str(host_double), "-"], input=text, capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    c_u = np.array([float(v) for v in res.stdout.split()])
    fc = FloatController(program)
    ref = np.array([fc.step(y, r, t)[0, 0] for y, r, t in rows])
    np.testing.assert_allclose(c_u, ref, rtol=1e-9, atol=1e-9)


def test_generated_c_is_lean(out_double):
    """No per-element null tests, no double libm fmax/fmin, loop carries copied by memcpy."""
    cs = (out_double / "sbw_casadi.c").read_text()
    assert "arg[0]?" not in cs and "if (res[0]!=0)" not in cs
    assert "fmax(x, y)" not in cs and "return x>y ? x : y;" in cs
    ctrl = (out_double / "sbw_ctrl.c").read_text()
    loop = ctrl[ctrl.index("for (k = 0; k < 40; ++k)"):]
    loop = loop[:loop.index("    }\n")]
    assert loop.count("memcpy") == 1  # y and y_old are adjacent in env: one copy


def test_default_qp_setting_accuracy_vs_clarabel():
    """The QP as emitted (40 iterations, restart 10) against Clarabel at T = 0.01 on the
    parameter box of the mpc_qp hypothesis test: |u − u*| ≤ 1e-4 V."""
    from mpc_qp.condensed import delta_mpc, pack_p
    from mpc_qp.exceptions import QPInfeasible
    from mpc_qp.settings import MPCSettings
    from mpc_qp.solvers import embedded_matrices, embedded_solve, solve

    m = c2delta(builtin("sbw2"), T)
    qp = delta_mpc(m.A, m.B, m.C, m.E, T, MPCSettings(Ny=20, Nu=4), Bt=m.Bt)
    emb = embedded_matrices(qp, ITERS, RESTART)
    rng = np.random.default_rng(11)
    n_active = 0
    for _ in range(60):
        p = pack_p(qp, [rng.uniform(-3, 3), rng.uniform(-0.5, 0.5)], rng.uniform(-2.4, 2.4),
                   rng.uniform(-1, 1), rng.uniform(-0.1, 0.1), rng.uniform(-200, 200))
        try:
            ref = solve(qp, p, "clarabel", tol=1e-11)
        except QPInfeasible:
            continue
        n_active += bool(np.any(qp.A_in @ ref.z - qp.b(p) > -1e-7))
        assert abs(embedded_solve(emb, p) - ref.u) <= 1e-4
    assert n_active >= 10  # constraints really bind in the sample


def test_dead_writes_schedule_free_loop_and_no_r_input(tmp_path):
    """Edge cases of the emitter: a dead temporary, a Loop without schedule whose writes are
    all dead, no input besides y.  u_k = 2 y_k + u_{k-1} (hand recursion), and the sanitizer
    build is clean."""
    from codegen.program import Affine, Assign, Input, Loop, Program, State

    ops = [Affine("junk", ((np.eye(1), "y"),)),
           Loop((Affine("dead", ((np.eye(1), "y"),)),), 3),
           Affine("u", ((2 * np.eye(1), "y"), (np.eye(1), "s"))), Assign("s", "u")]
    prog = Program((Input("y", 1, 1.0),), (State("s", [[0.0]]),), tuple(ops), ("u",), T,
                   "delta")
    d = emit_float_c(prog, tmp_path / "e", "c-double", n_vectors=12, seed=4)
    r = make(d, "test")
    assert r.returncode == 0, r.stdout + r.stderr
    ys = golden_inputs(prog, 12, 4)["y"][:, 0]
    res = subprocess.run([str(d / "build" / "host" / "test_main"), "-"], capture_output=True,
                         text=True, input="".join(f"{float(v)!r}\n" for v in ys), timeout=30)
    assert res.returncode == 0, res.stderr
    np.testing.assert_allclose([float(v) for v in res.stdout.split()], np.cumsum(2 * ys),
                               rtol=1e-12, atol=1e-12)
    assert "junk" not in "".join(s for s in _stored(d))


def _stored(d: Path) -> list[str]:
    """memcpy lines of sbw_ctrl.c (what is stored back into env)."""
    return [ln for ln in (d / "sbw_ctrl.c").read_text().splitlines() if "memcpy(&s->env" in ln]
