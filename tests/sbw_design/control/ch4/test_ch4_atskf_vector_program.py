"""The vector-γ ATSKF as a controller program against the reference filter (atskf.py), step by
step in float64, against the scalar program for m = 1, and in the generated C (c-double,
c-float golden vectors); the matrix helpers against numpy."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from codegen.build import emit_float_c, golden_inputs
from codegen.fixed_c import RANGE_SEED, RANGE_STEPS
from codegen.floateval import FloatController, run_float
from codegen.matrix_ops import matmul_ops, spd_inverse_ops, vec
from codegen.newton import newton_iterations
from codegen.program import Input, Program
from sbw_design.control.ch4.atskf import ATSKF, ATSKFModel, ATSKFSettings
from sbw_design.control.ch4.atskf_program import atskf_program, reference_bounds
from sbw_design.control.ch4.atskf_vector_program import (
    ATSKFVectorBounds,
    atskf_vector_program,
    emit_vector_fixed_c,
    vector_reference_bounds,
)
from sbw_design.errors import InputError
from sbw_design.model.plant import sbw2

A3 = np.array([[0.95, 0.1, 0.0], [0.0, 0.9, 0.05], [0.02, 0.0, 0.97]])
B3 = np.array([[0.3, 0.0], [0.1, 0.2], [0.0, 0.25]])
C3 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
MIMO = ATSKFModel.create(A3, B3, C3)
#: the vector-γ settings of the atskf.py tests
SV = ATSKFSettings(Q_x=1e-6, R=(1e-6, 2e-6), P_gamma0=(0.2, 0.05), alpha_min=1e-3,
                   alpha_max=0.5, Q_gamma=[[1e-5, 2e-6], [2e-6, 1e-5]])
N = 400


def _mimo_data(seed: int = 2):
    """u(k), y(k) of the bias-augmented plant, γ = (−0.3, 0) after sample 150."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) * 0.01
    us = np.column_stack([0.5 * np.sin((1 + i) * np.pi * t) + 0.2 for i in range(2)])
    x, ys = np.zeros(3), []
    for k in range(N):
        ys.append(C3 @ x + 1e-4 * rng.normal(size=2))
        g = np.array([-0.3, 0.0]) if k > 150 else np.zeros(2)
        x = A3 @ x + B3 @ ((1.0 + g) * us[k]) + 1e-3 * rng.normal(size=3)
    return us, np.array(ys)


def _bounds(us, ys) -> ATSKFVectorBounds:
    """The divisor ranges over the scenario and over the random inputs the C emitter runs for
    its signal ranges (the covariances depend on u only; both runs must stay inside)."""
    a = vector_reference_bounds(MIMO, SV, ys, us)
    prog = atskf_vector_program(MIMO, SV, a, u_max=1.0)
    seq = golden_inputs(prog, RANGE_STEPS, RANGE_SEED)
    b = vector_reference_bounds(MIMO, SV, np.vstack([ys[:1], seq["y"]]),
                                np.vstack([seq["u"], seq["u"][-1:]]))
    return ATSKFVectorBounds((a.S[0], max(a.S[1], b.S[1])),
                             (a.S_gamma[0], max(a.S_gamma[1], b.S_gamma[1])),
                             min(a.P_gamma_diag_min, b.P_gamma_diag_min))


def _program(outputs, hypothesis=True):
    us, ys = _mimo_data()
    f = ATSKF(MIMO, SV)
    st = f.step(ys[0])
    prog = atskf_vector_program(MIMO, SV, _bounds(us, ys), st, hypothesis=hypothesis,
                                outputs=outputs, u_max=1.0)
    return f, prog, (us, ys)


@pytest.mark.parametrize(("ta", "tb"), [(False, False), (False, True), (True, False),
                                        (True, True)])
def test_matmul_ops_equal_numpy(ta, tb):
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(3, 2)), rng.normal(size=(2, 4))
    As, Bs = (A.T if ta else A), (B.T if tb else B)
    prog = Program((Input("a", As.size, 10.0), Input("b", Bs.size, 10.0)), (),
                   tuple(matmul_ops("o", "a", "b", As.shape, Bs.shape, ta, tb)), ("o",), 1.0,
                   "q")
    got = FloatController(prog).step(a=vec(As), b=vec(Bs))[:, 0]
    assert np.max(np.abs(got - vec(A @ B))) <= 1e-15 * np.max(np.abs(A @ B)) * 10


@pytest.mark.parametrize(("k", "lo", "hi"), [(2, 1e-6, 5.4e-5), (2, 1e-3, 0.5), (3, 0.5, 4.0)])
def test_newton_schulz_inverse_over_the_declared_range(k, lo, hi):
    """‖X A − I‖ ≤ 1e-11 for SPD A with eigenvalues anywhere in [lo, hi] (also at both ends),
    against numpy.linalg.inv; the count is the scalar Newton count for ρ = hi/lo."""
    inv = spd_inverse_ops("X", "a", k, lo, hi, 1e-12)
    assert inv.iters == newton_iterations(lo, hi, 1e-12)
    prog = Program((Input("a", k * k, hi),), (), inv.ops, ("X",), 1.0, "q")
    fc = FloatController(prog)
    rng = np.random.default_rng(1)
    for j in range(50):
        Q = np.linalg.qr(rng.normal(size=(k, k)))[0]
        ev = rng.uniform(lo, hi, size=k)
        ev[0], ev[-1] = (lo, hi) if j % 2 else (ev[0], ev[-1])
        Am = Q @ np.diag(ev) @ Q.T
        X = fc.step(a=vec(Am))[:, 0].reshape(k, k, order="F")
        ref = np.linalg.inv(Am)
        assert np.max(np.abs(X - ref)) <= 1e-11 * np.max(np.abs(ref))


def test_vector_program_equals_reference_step_by_step():
    """3 states, 2 inputs, 2 outputs: relative gap ≤ 1e-9 in γ̂, x̂, P_γ and h (4-43), the
    per-input and the any-input alarms equal at every sample; atskf.py's forgetting stays in
    the affine branch of (4-18) (ς < 1 in every direction at every sample)."""
    f, prog, (us, ys) = _program(("gamma", "xhat", "Pg", "h", "alarms", "alarm"))
    fc = FloatController(prog)
    got, ref, n_al = [], [], 0
    for k in range(1, N):
        st = f.step(ys[k], us[k - 1])
        g, xh, Pg, h, al, a = (v[:, 0] for v in fc.step(y=ys[k], u=us[k - 1]))
        assert np.all(st.forgetting < 1.0)
        got.append((g, xh, Pg, h))
        ref.append((st.gamma, st.x_hat, vec(st.P_gamma), st.h))
        n_al += int(list(al > 0.5) != list(st.alarms)) + int(bool(a[0] > 0.5) != st.alarm)
    for i in range(4):
        a_, b_ = np.array([x[i] for x in got]), np.array([x[i] for x in ref])
        assert np.max(np.abs(a_ - b_)) <= 1e-9 * np.max(np.abs(b_)), i
    assert n_al == 0
    assert list(st.alarms) == [True, False] and abs(st.gamma[0] + 0.3) < 0.05


def test_m1_reproduces_the_scalar_program():
    """sbw2 (n = 2, m = p = 1, known torque), §4.3 settings: γ̂, x̂, h and the alarm of the
    vector builder equal the scalar builder's (unscaled) at every sample (relative 1e-9)."""
    from tests.sbw_design.control.ch4.test_ch4_atskf_program import S43, _data

    model = ATSKFModel.from_plant(sbw2(), 0.01, known_torque=True)
    us, ws, ys = _data()
    st = ATSKF(model, S43).step(ys[0])
    outs = ("gamma", "xhat", "h", "alarm")
    sc = atskf_program(model, S43, reference_bounds(model, S43, ys, us, ws), st,
                       hypothesis=True, scale=False, outputs=outs)
    vp = atskf_vector_program(model, S43, vector_reference_bounds(model, S43, ys, us, ws), st,
                              hypothesis=True, outputs=outs)
    seq = {"y": ys[1:], "u": us[:-1], "w": ws[:-1]}
    a, b = run_float(sc, seq).outputs, run_float(vp, seq).outputs
    for name in outs:
        assert np.max(np.abs(a[name] - b[name])) <= 1e-9 * max(np.max(np.abs(a[name])), 1e-300)
    assert b["alarm"][-1, 0] == 1.0


def test_refuses_p_gamma0_outside_the_affine_branch():
    us, ys = _mimo_data()
    b = vector_reference_bounds(MIMO, SV, ys, us)
    with pytest.raises(InputError, match="affine branch"):
        atskf_vector_program(MIMO, ATSKFSettings(P_gamma0=[[0.4, 0.3], [0.3, 0.4]],
                                                 alpha_max=0.5), b)
    with pytest.raises(InputError, match="forgetting"):
        atskf_vector_program(MIMO, ATSKFSettings(forgetting=False), b)


@pytest.mark.parametrize("target", ["c-double", "c-float"])
def test_float_c_golden_vectors_on_the_scenario(target, tmp_path):
    """The whole vector component in CasADi C against float64 on the scenario's inputs; the
    golden alarm of input 1 rises after the fault, input 2 stays quiet."""
    _, prog, (us, ys) = _program(("gamma", "xhat", "h", "alarms"))
    seq = {"y": ys[1:], "u": us[:-1]}
    al = run_float(prog, seq).outputs["alarms"]
    assert al[0, 0] == 0.0 and al[-1, 0] == 1.0 and not al[:, 1].any()
    d = emit_float_c(prog, tmp_path / "o", target, n_vectors=N - 1, inputs=seq)
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stdout.count("PASS") == 2, r.stdout + r.stderr


@pytest.fixture(scope="module")
def fixed_setup():
    """The program with h and the alarms, its signal ranges (2 × a float run) and the data."""
    f, prog, (us, ys) = _program(("gamma", "xhat", "h", "alarms"))
    fc = FloatController(prog, track_ranges=True)
    for k in range(1, N):
        fc.step(y=ys[k], u=us[k - 1])
    return prog, {n: 2.0 * v for n, v in fc.ranges().items()}, (us, ys)


@pytest.mark.parametrize(("rounding", "g_tol", "x_tol", "h_tol"),
                         [("floor", 1e-4, 5e-6, 0.03), ("around", 1e-4, 1e-5, 0.02)])
def test_fixed32_accuracy_against_reference(fixed_setup, rounding, g_tol, x_tol, h_tol):
    """c-fixed32 (model units) against atskf.py: γ̂ within 3.2e-5 (floor) / 2.4e-5 (around),
    x̂ within 1.3e-6 / 3.4e-6, h within 0.011 / 0.007 of a peak of 51; no overflow and the
    per-input alarms equal at every sample."""
    from codegen.fixed import FixedController, plan_fixed
    from codegen.fixed_c import target_config

    prog, ranges, (us, ys) = fixed_setup
    ctl = FixedController(plan_fixed(prog, target_config("c-fixed32", rounding=rounding),
                                     ranges))
    f = ATSKF(MIMO, SV)
    f.step(ys[0])
    eg = ex = eh = 0.0
    n_al = 0
    for k in range(1, N):
        st = f.step(ys[k], us[k - 1])
        g, xh, h, al = (v[:, 0] for v in ctl.step(y=ys[k], u=us[k - 1]))
        eg = max(eg, float(np.max(np.abs(g - st.gamma))))
        ex = max(ex, float(np.max(np.abs(xh - st.x_hat))))
        eh = max(eh, float(np.max(np.abs(h - st.h))))
        n_al += int(list(al > 0.5) != list(st.alarms))
    assert st.alarm and ctl.counters["overflows"] == 0 and n_al == 0
    assert eg <= g_tol and ex <= x_tol and eh <= h_tol, (eg, ex, eh)


@pytest.mark.slow
def test_fixed32_c_bit_exact_and_fixed16_refused(fixed_setup, tmp_path):
    """c-fixed32 C bit-exact with the evaluator on the scenario (host and sanitizer builds,
    ~17 s); c-fixed16 refused with the reason."""
    prog, ranges, (us, ys) = fixed_setup
    d = emit_vector_fixed_c(prog, ranges, tmp_path / "o", "c-fixed32", n_vectors=N - 1,
                            inputs={"y": ys[1:], "u": us[:-1]})
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stdout.count("0 mismatches") == 2, r.stdout + r.stderr
    with pytest.raises(InputError, match="16-bit"):
        emit_vector_fixed_c(prog, ranges, tmp_path / "p", "c-fixed16")
