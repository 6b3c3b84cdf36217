"""The scalar-γ ATSKF as a controller program against the reference filter (atskf.py), step by
step, in float64 and in the generated C (c-double, c-float golden vectors)."""

from __future__ import annotations

import subprocess
from dataclasses import replace

import numpy as np
import pytest

from codegen.build import emit_float_c
from codegen.floateval import FloatController
from sbw_design.control.ch4.atskf import ATSKF, ATSKFModel, ATSKFSettings
from sbw_design.control.ch4.atskf_program import (
    atskf_program,
    reference_bounds,
    unique_entries,
)
from sbw_design.errors import InputError
from sbw_design.model.plant import sbw2

SBW2 = ATSKFModel.from_plant(sbw2(), 0.01, known_torque=True)
#: the §4.3 filter settings (fdi_mpc.DEFAULT_FILTER)
S43 = ATSKFSettings(Q_x=(1e-6, 1e-9), R=1e-8, P_x0=1e-6, P_gamma0=0.01, alpha_min=1e-3,
                    alpha_max=0.05, window=20, threshold=5.0)
N = 300


def _data(seed: int = 0, fault_at: int = 120):
    """u(k), τ_a-like w(k) and y(k) of the bias-augmented plant, F = 0.5 from ``fault_at``."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) * 0.01
    us = (0.4 * np.sin(2 * np.pi * t) + 0.1 * np.sin(7 * t)).reshape(-1, 1)
    ws = (20.0 * np.sin(2 * np.pi * t + 1.0) + rng.normal(size=N)).reshape(-1, 1)
    x, ys = np.zeros(2), []
    for k in range(N):
        ys.append(SBW2.C @ x + 1e-4 * rng.normal(size=1))
        F = 0.5 if k >= fault_at else 1.0
        x = SBW2.A @ x + SBW2.B @ (F * us[k]) + SBW2.Bw @ ws[k] + 1e-5 * rng.normal(size=2)
    return us, ws, np.array(ys)


def _reference_and_program(s: ATSKFSettings, outputs=("g", "xhat", "Pg", "Pb", "sg"),
                           scale: bool = True):
    us, ws, ys = _data()
    f = ATSKF(SBW2, s)
    st = f.step(ys[0])
    # golden inputs are random staircases in ±max/2: |u| ≤ 0.5 V keeps the covariances (which
    # depend on u only) inside the divisor ranges of the reference run
    prog = atskf_program(SBW2, s, reference_bounds(SBW2, s, ys, us, ws), st, outputs=outputs,
                         scale=scale, u_max=1.0, w_max=40.0)
    return f, prog, (us, ws, ys)


@pytest.mark.parametrize("scale", [True, False])
@pytest.mark.parametrize("s", [S43, ATSKFSettings(Q_x=(1e-6, 1e-8), R=1e-8, P_gamma0=0.1,
                                                  alpha_min=1e-3, alpha_max=1.0, Q_gamma=1e-5)])
def test_float_program_equals_reference_step_by_step(s, scale):
    """Relative gap ≤ 1e-9 in γ̂, x̂, P_γ, P̄, σ (Newton reciprocals at tol 1e-12); the
    program's P_γ, P̄, σ are in its scaled coordinates (meta: P_γ/κ, D P̄ D/c, D σ)."""
    f, prog, (us, ws, ys) = _reference_and_program(s, scale=scale)
    sc = prog.meta["scaling"]
    D, c, kappa = np.diag(sc["D"]), sc["c"], sc["kappa"]
    assert scale or (c, kappa, sc["D"]) == (1.0, 1.0, [1.0, 1.0])
    fc = FloatController(prog)
    got, ref = [], []
    for k in range(1, N):
        st = f.step(ys[k], us[k - 1], ws[k - 1])
        got.append([v[:, 0] for v in fc.step(y=ys[k], u=us[k - 1], w=ws[k - 1])])
        ref.append((st.gamma, st.x_hat, st.P_gamma[0] / kappa,
                    unique_entries(D @ st.P_bar @ D) / c, D @ st.sigma[:, 0]))
    worst = {}
    for i, name in enumerate(prog.outputs):  # relative to the largest |value| of the run
        a, b = np.array([g[i] for g in got]), np.array([r[i] for r in ref])
        worst[name] = float(np.max(np.abs(a - b)) / np.max(np.abs(b)))
    assert max(worst.values()) <= 1e-9, worst
    assert st.gamma[0] < -0.3  # the fault was seen: the comparison is not of a still filter


@pytest.mark.parametrize(("scale", "latch"), [(True, True), (False, True), (True, False)])
def test_hypothesis_statistic_and_alarm_equal_reference(scale, latch):
    """h (4-43) over the window L = 20, relative gap ≤ 1e-9; the program's alarm (Step h ≥ ε
    (4-45), latched by clamp(alarm + step, 0, 1), or not latched) equals atskf.py's alarm at
    every sample; latched, it rises once, after the fault, and stays."""
    us, ws, ys = _data()
    s = replace(S43, latch=latch)
    f = ATSKF(SBW2, s)
    st = f.step(ys[0])
    prog = atskf_program(SBW2, s, reference_bounds(SBW2, s, ys, us, ws), st,
                         hypothesis=True, outputs=("h", "alarm"), scale=scale)
    fc = FloatController(prog)
    got, ref, al, al_ref = [], [], [], []
    for k in range(1, N):
        st = f.step(ys[k], us[k - 1], ws[k - 1])
        h, a = fc.step(y=ys[k], u=us[k - 1], w=ws[k - 1])
        got.append(float(h[0, 0]))
        ref.append(float(st.h[0]))
        al.append(float(a[0, 0]))
        al_ref.append(1.0 if st.alarm else 0.0)
    got, ref = np.array(got), np.array(ref)
    assert np.max(np.abs(got - ref)) / np.max(ref) <= 1e-9
    assert np.argmax(got >= S43.threshold) == np.argmax(ref >= S43.threshold) > 0
    assert al == al_ref
    rises = np.flatnonzero(np.diff(al) > 0)
    if latch:
        assert st.alarm_k == 1 + int(np.argmax(ref >= S43.threshold))
        assert len(rises) == 1 and al[-1] == 1.0 and 1 + rises[0] + 1 > 120
    else:
        assert np.any(np.diff(al) < 0) or len(rises) >= 1


def test_p_gamma_stays_in_the_affine_branch():
    """P_γ(k|k) ∈ (0, α_max] on the run: the Clamp before (4-18) never acts."""
    f, prog, (us, ws, ys) = _reference_and_program(S43, outputs=("Pg",))
    fc = FloatController(prog, track_ranges=True)
    for k in range(1, N):
        Pg = fc.step(y=ys[k], u=us[k - 1], w=ws[k - 1])[0, 0] * prog.meta["scaling"]["kappa"]
        assert 0.0 < Pg <= S43.alpha_max


def test_refusals():
    us, ws, ys = _data()
    dv = reference_bounds(SBW2, S43, ys, us, ws)
    with pytest.raises(InputError, match="affine branch"):
        atskf_program(SBW2, ATSKFSettings(P_gamma0=0.1, alpha_max=0.05), dv)
    with pytest.raises(InputError, match="forgetting"):
        atskf_program(SBW2, ATSKFSettings(forgetting=False), dv)
    mimo = ATSKFModel.create(np.eye(2), np.eye(2), np.eye(2))
    with pytest.raises(InputError, match="m = p = 1"):
        atskf_program(mimo, S43, dv)


@pytest.mark.parametrize("target", ["c-double", "c-float"])
def test_float_c_golden_vectors(target, tmp_path):
    _, prog, _ = _reference_and_program(S43, outputs=("gamma", "xhat"))
    d = emit_float_c(prog, tmp_path / "o", target, n_vectors=100, seed=2)
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stdout.count("PASS") == 2, r.stdout + r.stderr


def _scenario(data) -> dict[str, np.ndarray]:
    """The run's inputs as golden inputs: y(k), u(k−1), w(k−1) for k = 1 … N−1."""
    us, ws, ys = data
    return {"y": ys[1:], "u": us[:-1], "w": ws[:-1]}


@pytest.mark.parametrize("target", ["c-double", "c-float"])
def test_float_c_golden_vectors_with_alarm(target, tmp_path):
    """The whole FDI component (filter, h, Step, latch) in CasADi C against float64, on the
    scenario's inputs: the golden alarm is 0 until after the fault at sample 120, then 1."""
    from codegen.floateval import run_float

    prog, _, data = _fixed_setup()
    seq = _scenario(data)
    al = run_float(prog, seq).outputs["alarm"][:, 0]
    assert al[0] == 0.0 and al[-1] == 1.0 and 119 < int(np.argmax(al)) < N - 2
    d = emit_float_c(prog, tmp_path / "o", target, n_vectors=N - 1, inputs=seq)
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stdout.count("PASS") == 2, r.stdout + r.stderr


def _fixed_setup():
    """The scaled program, its signal ranges (2 × a float run on the data) and the data."""
    from codegen.floateval import FloatController as FC

    us, ws, ys = _data()
    st0 = ATSKF(SBW2, S43).step(ys[0])
    prog = atskf_program(SBW2, S43, reference_bounds(SBW2, S43, ys, us, ws), st0, y_max=1.0,
                         u_max=1.0, w_max=40.0, hypothesis=True,
                         outputs=("gamma", "xhat", "h", "alarm"))
    fc = FC(prog, track_ranges=True)
    for k in range(1, N):
        fc.step(y=ys[k], u=us[k - 1], w=ws[k - 1])
    return prog, {n: 2.0 * v for n, v in fc.ranges().items()}, (us, ws, ys)


@pytest.fixture(scope="module")
def fixed_setup():
    return _fixed_setup()


def _fixed_gap(prog, ranges, data, cfg) -> tuple[float, float, float, int, int]:
    """max |γ̂ − γ̂_ref|, max |x̂ − x̂_ref|, max |h − h_ref| of the integer evaluator against
    atskf.py, the overflow count and the number of samples where the alarms differ."""
    from codegen.fixed import FixedController, plan_fixed

    us, ws, ys = data
    ctl = FixedController(plan_fixed(prog, cfg, ranges))
    f = ATSKF(SBW2, S43)
    f.step(ys[0])
    eg = ex = eh = 0.0
    n_al = 0
    for k in range(1, N):
        st = f.step(ys[k], us[k - 1], ws[k - 1])
        g, xh, h, al = ctl.step(y=ys[k], u=us[k - 1], w=ws[k - 1])
        n_al += int(float(al[0, 0]) != (1.0 if st.alarm else 0.0))
        eg = max(eg, abs(float(g[0, 0]) - float(st.gamma[0])))
        ex = max(ex, float(np.max(np.abs(xh[:, 0] - st.x_hat))))
        eh = max(eh, abs(float(h[0, 0]) - float(st.h[0])))
    assert st.alarm  # the run has an alarm: the comparison is not of a quiet filter
    return eg, ex, eh, ctl.counters["overflows"], n_al


@pytest.mark.parametrize(("target", "rounding", "g_tol", "x_tol", "h_tol"),
                         [("c-fixed32", "floor", 2e-4, 2e-5, 0.02),
                          ("c-fixed32", "around", 5e-5, 5e-6, 0.01),
                          ("c-fixed16", "floor", 0.06, 0.01, 1.5)])
def test_fixed_accuracy_against_reference(fixed_setup, target, rounding, g_tol, x_tol, h_tol):
    """c-fixed32: γ̂ within 6.5e-5 (floor) / 1.3e-5 (around) of atskf.py on the run (x̂ within
    6e-6 / 2e-6 rad, h within 7e-3 / 4e-3 of a peak of 94); c-fixed16 (32-bit internals,
    16-bit I/O words): γ̂ within 0.031, h within 0.64, set by the 16-bit y word (LSB 6e-5 rad
    against residuals of ~1e-3 rad: with 32-bit I/O words and 16-bit coefficients the γ̂ gap
    is 1.4e-3)."""
    from codegen.fixed_c import target_config

    prog, ranges, data = fixed_setup
    eg, ex, eh, ovf, n_al = _fixed_gap(prog, ranges, data,
                                       target_config(target, rounding=rounding))
    assert ovf == 0 and n_al == 0
    assert eg <= g_tol and ex <= x_tol and eh <= h_tol, (eg, ex, eh)


@pytest.mark.parametrize("target", ["c-fixed32", "c-fixed16"])
def test_fixed_c_bit_exact(fixed_setup, target, tmp_path):
    from codegen.fixed_c import emit_fixed_c

    prog, ranges, data = fixed_setup
    d = emit_fixed_c(prog, None, ranges, tmp_path / "o", target, n_vectors=N - 1,
                     inputs=_scenario(data))
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stdout.count("0 mismatches") == 2, r.stdout + r.stderr
