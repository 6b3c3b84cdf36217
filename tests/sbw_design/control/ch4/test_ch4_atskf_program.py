"""The scalar-γ ATSKF as a controller program against the reference filter (atskf.py), step by
step, in float64 and in the generated C (c-double, c-float golden vectors)."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from codegen.build import emit_float_c
from codegen.floateval import FloatController
from sbw_design.control.ch4.atskf import ATSKF, ATSKFModel, ATSKFSettings
from sbw_design.control.ch4.atskf_program import (
    atskf_program,
    divisor_ranges,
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
    us = (1.5 * np.sin(np.pi * t) + 0.6).reshape(-1, 1)
    ws = 5.0 * rng.normal(size=(N, 1))
    x, ys = np.zeros(2), []
    for k in range(N):
        ys.append(SBW2.C @ x + 1e-4 * rng.normal(size=1))
        F = 0.5 if k >= fault_at else 1.0
        x = SBW2.A @ x + SBW2.B @ (F * us[k]) + SBW2.Bw @ ws[k] + 1e-5 * rng.normal(size=2)
    return us, ws, np.array(ys)


def _reference_and_program(s: ATSKFSettings, outputs=("g", "xhat", "Pg", "Pb", "sg")):
    us, ws, ys = _data()
    f = ATSKF(SBW2, s)
    st = f.step(ys[0])
    prog = atskf_program(SBW2, s, divisor_ranges(SBW2, s, ys, us, ws), st, outputs=outputs)
    return f, prog, (us, ws, ys)


@pytest.mark.parametrize("s", [S43, ATSKFSettings(Q_x=(1e-6, 1e-8), R=1e-8, P_gamma0=0.1,
                                                  alpha_min=1e-3, alpha_max=1.0, Q_gamma=1e-5)])
def test_float_program_equals_reference_step_by_step(s):
    """Relative gap ≤ 1e-9 in γ̂, x̂, P_γ, P̄, σ (Newton reciprocals at tol 1e-12)."""
    f, prog, (us, ws, ys) = _reference_and_program(s)
    fc = FloatController(prog)
    worst = dict.fromkeys(prog.outputs, 0.0)
    for k in range(1, N):
        st = f.step(ys[k], us[k - 1], ws[k - 1])
        got = fc.step(y=ys[k], u=us[k - 1], w=ws[k - 1])
        ref = (st.gamma, st.x_hat, st.P_gamma[0], unique_entries(st.P_bar), st.sigma[:, 0])
        for name, a, b in zip(prog.outputs, got, ref, strict=True):
            gap = float(np.max(np.abs(a[:, 0] - b)) / np.max(np.abs(b)))
            worst[name] = max(worst[name], gap)
    assert max(worst.values()) <= 1e-9, worst
    assert st.gamma[0] < -0.3  # the fault was seen: the comparison is not of a still filter


def test_p_gamma_stays_in_the_affine_branch():
    """P_γ(k|k) ∈ (0, α_max] on the run: the Clamp before (4-18) never acts."""
    f, prog, (us, ws, ys) = _reference_and_program(S43, outputs=("Pg",))
    fc = FloatController(prog, track_ranges=True)
    for k in range(1, N):
        assert 0.0 < fc.step(y=ys[k], u=us[k - 1], w=ws[k - 1])[0, 0] <= S43.alpha_max


def test_refusals():
    us, ws, ys = _data()
    dv = divisor_ranges(SBW2, S43, ys, us, ws)
    with pytest.raises(InputError, match="affine branch"):
        atskf_program(SBW2, ATSKFSettings(P_gamma0=0.1, alpha_max=0.05), dv)
    with pytest.raises(InputError, match="forgetting"):
        atskf_program(SBW2, ATSKFSettings(forgetting=False), dv)
    mimo = ATSKFModel.create(np.eye(2), np.eye(2), np.eye(2))
    with pytest.raises(InputError, match="m = p = 1"):
        atskf_program(mimo, S43, dv)


@pytest.mark.parametrize("target", ["c-double", "c-float"])
def test_float_c_golden_vectors(target, tmp_path):
    _, prog, _ = _reference_and_program(S43, outputs=("g", "xhat"))
    d = emit_float_c(prog, tmp_path / "o", target, n_vectors=100, seed=2)
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stdout.count("PASS") == 2, r.stdout + r.stderr
