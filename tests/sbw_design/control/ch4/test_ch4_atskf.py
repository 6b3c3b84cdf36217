"""ATSKF (thesis (4-12)…(4-27)) against a brute-force augmented Kalman filter, and its test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sbw_design.control.ch4.atskf import (
    ATSKF,
    ATSKFModel,
    ATSKFPrior,
    ATSKFSettings,
    atskf_predict,
    atskf_update,
    bias_prediction,
    coulomb_friction_estimate,
    forgetting_factor,
    initial_state,
    one_step_disturbance,
)
from sbw_design.errors import InputError
from sbw_design.model.plant import sbw2

SBW2 = ATSKFModel.from_plant(sbw2(), 0.01, known_torque=True)


def _mimo() -> ATSKFModel:
    """A 3-state, 2-input, 2-output model (vector γ)."""
    A = np.array([[0.95, 0.1, 0.0], [0.0, 0.9, 0.05], [0.02, 0.0, 0.97]])
    B = np.array([[0.3, 0.0], [0.1, 0.2], [0.0, 0.25]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return ATSKFModel.create(A, B, C)


def _data(model: ATSKFModel, N: int, seed: int, gamma_true, noise: float = 1e-4):
    """Inputs, known disturbances and measurements of the bias-augmented plant (4-11)."""
    rng = np.random.default_rng(seed)
    m, q = model.m, model.Bw.shape[1]
    t = np.arange(N) * 0.01
    us = np.column_stack([0.5 * np.sin((1 + i) * np.pi * t) + 0.2 for i in range(m)])
    ws = rng.normal(size=(N, q)) if q else np.zeros((N, 0))
    x = np.zeros(model.n)
    ys = []
    for k in range(N):
        ys.append(model.C @ x + noise * rng.normal(size=model.p))
        F = 1.0 + gamma_true(k)
        x = model.A @ x + model.B @ (F * us[k]) + model.Bw @ ws[k] + 1e-5 * rng.normal(size=model.n)
    return us, ws, np.array(ys)


def _augmented_kf(model, s, us, ws, ys, bias_noise):
    """Brute-force Kalman filter on z = [x; γ]; bias_noise(P_γγ) gives Q_γ of each prediction."""
    mt = s.matrices(model)
    n, m = model.n, model.m
    z = np.concatenate([np.zeros(n), mt["gamma0"]])
    P = np.zeros((n + m, n + m))
    P[:n, :n], P[n:, n:] = mt["P_x0"], mt["P_gamma0"]
    Hm = np.hstack([model.C, np.zeros((model.p, m))])
    out = []
    for k in range(len(ys)):
        if k > 0:
            u = us[k - 1]
            F = np.block([[model.A, model.B * u[None, :]], [np.zeros((m, n)), np.eye(m)]])
            Q = np.zeros((n + m, n + m))
            Q[:n, :n], Q[n:, n:] = mt["Q_x"], bias_noise(P[n:, n:])
            z = F @ z + np.concatenate([model.B @ u + model.Bw @ ws[k - 1], np.zeros(m)])
            P = F @ P @ F.T + Q
        S = Hm @ P @ Hm.T + mt["R"]
        K = P @ Hm.T @ np.linalg.inv(S)
        z = z + K @ (ys[k] - Hm @ z)
        P = (np.eye(n + m) - K @ Hm) @ P
        P = 0.5 * (P + P.T)
        out.append((z.copy(), P.copy()))
    return out


def _two_stage(model, s, us, ws, ys):
    f = ATSKF(model, s)
    out = [f.step(ys[0])]
    for k in range(1, len(ys)):
        out.append(f.step(ys[k], us[k - 1], ws[k - 1]))
    return out


def _max_rel_gap(two, aug, n):
    gap = 0.0
    for st_, (z, P) in zip(two, aug, strict=True):
        m = st_.gamma.size
        Pxg = st_.sigma @ st_.P_gamma  # cross-covariance of the two-stage split
        pairs = ((st_.x_hat, z[:n]), (st_.gamma, z[n:]), (st_.P_x, P[:n, :n]),
                 (st_.P_gamma, P[n:, n:]), (Pxg, P[:n, n:n + m]))
        for a, b in pairs:
            gap = max(gap, float(np.max(np.abs(a - b)) / max(1e-12, float(np.max(np.abs(b))))))
    return gap


def test_equals_augmented_filter_with_adaptive_forgetting_scalar():
    """The forgetting (4-18) is a bias noise Q_γ(k) computed from P_γ(k|k) alone, so the
    two-stage filter equals the augmented filter run with that Q_γ(k)."""
    s = ATSKFSettings(Q_x=(1e-6, 1e-8), R=1e-8, P_gamma0=0.1, alpha_min=1e-3, alpha_max=1.0)
    us, ws, ys = _data(SBW2, 600, 1, lambda k: -0.5 if 200 <= k < 400 else 0.0)
    two = _two_stage(SBW2, s, us, ws, ys)
    assert min(float(t.forgetting[0]) for t in two[1:]) < 0.9  # forgetting really acts
    aug = _augmented_kf(SBW2, s, us, ws, ys, lambda Pg: bias_prediction(Pg, s)[2])
    assert _max_rel_gap(two, aug, 2) < 1e-8


def test_equals_augmented_filter_vector_gamma():
    model = _mimo()
    s = ATSKFSettings(Q_x=1e-6, R=(1e-6, 2e-6), P_gamma0=(0.2, 0.05), alpha_min=1e-3,
                      alpha_max=0.5, Q_gamma=[[1e-5, 2e-6], [2e-6, 1e-5]])
    us, ws, ys = _data(model, 400, 2, lambda k: np.array([-0.3, 0.0]) if k > 150 else 0.0)
    two = _two_stage(model, s, us, ws, ys)
    Qc = s.matrices(model)["Q_gamma"]
    aug = _augmented_kf(model, s, us, ws, ys, lambda Pg: bias_prediction(Pg, s, Qc)[2])
    assert _max_rel_gap(two, aug, 3) < 1e-8
    assert abs(two[-1].gamma[0] + 0.3) < 0.05 and abs(two[-1].gamma[1]) < 0.05
    assert list(two[-1].alarms) == [True, False]  # (4-45): the ith input is isolated
    assert not two[149].alarm


def test_equals_augmented_filter_random_walk_bias_without_forgetting():
    """Hsieh–Chen optimal two-stage form: exact for any constant Q_γ (forgetting off)."""
    s = ATSKFSettings(Q_x=(1e-6, 1e-8), R=1e-8, P_gamma0=0.1, Q_gamma=1e-4, forgetting=False)
    us, ws, ys = _data(SBW2, 500, 3, lambda k: -0.4 if k >= 250 else 0.0)
    two = _two_stage(SBW2, s, us, ws, ys)
    aug = _augmented_kf(SBW2, s, us, ws, ys, lambda Pg: np.array([[1e-4]]))
    assert _max_rel_gap(two, aug, 2) < 1e-8


def _friedland(model, s, us, ws, ys):
    """Friedland's two-stage filter: σ(k+1|k) = U(k) and P̄(k+1|k) = A P̄ Aᵀ + Q_x (no coupling
    terms in (4-20)/(4-24)); only the bias covariance sees the forgetting."""
    mt = s.matrices(model)
    st0 = initial_state(model, s)
    st_ = atskf_update(model, s, ATSKFPrior(st0, st0.x_bar, st0.P_bar, st0.sigma, st0.P_gamma,
                                            st0.forgetting, np.zeros((model.m, model.m))), ys[0])
    out = [st_]
    for k in range(1, len(ys)):
        pr = atskf_predict(model, s, st_, us[k - 1], ws[k - 1])  # for P_γ(k+1|k) only
        U = model.A @ st_.sigma + model.B * us[k - 1][None, :]
        x_bar = model.A @ st_.x_bar + model.B @ us[k - 1] + model.Bw @ ws[k - 1]
        P_bar = model.A @ st_.P_bar @ model.A.T + mt["Q_x"]
        st_ = atskf_update(model, s, ATSKFPrior(st_, x_bar, P_bar, U, pr.P_gamma, pr.forgetting,
                                                pr.Q_gamma_eff), ys[k])
        out.append(st_)
    return out


def test_friedland_form_is_exact_only_without_bias_noise():
    """The optimality condition: without the σ and −σP_γσᵀ terms the two-stage filter equals the
    augmented one only when Q_γ ≡ 0 (no forgetting); with forgetting it departs from it."""
    us, ws, ys = _data(SBW2, 400, 4, lambda k: -0.5 if k >= 150 else 0.0)
    s0 = ATSKFSettings(Q_x=(1e-6, 1e-8), R=1e-8, P_gamma0=0.1, forgetting=False)
    aug0 = _augmented_kf(SBW2, s0, us, ws, ys, lambda Pg: np.zeros((1, 1)))
    assert _max_rel_gap(_friedland(SBW2, s0, us, ws, ys), aug0, 2) < 1e-8
    s1 = ATSKFSettings(Q_x=(1e-6, 1e-8), R=1e-8, P_gamma0=0.1, alpha_min=1e-3, alpha_max=1.0)
    aug1 = _augmented_kf(SBW2, s1, us, ws, ys, lambda Pg: bias_prediction(Pg, s1)[2])
    assert _max_rel_gap(_friedland(SBW2, s1, us, ws, ys), aug1, 2) > 1e-2
    assert _max_rel_gap(_two_stage(SBW2, s1, us, ws, ys), aug1, 2) < 1e-8


def test_covariances_and_gains_do_not_depend_on_measurements():
    s = ATSKFSettings()
    us, ws, ys = _data(SBW2, 200, 5, lambda k: 0.0)
    a = _two_stage(SBW2, s, us, ws, ys)
    b = _two_stage(SBW2, s, us, ws, ys + 0.01 * np.random.default_rng(9).normal(size=ys.shape))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.P_gamma, y.P_gamma)
        np.testing.assert_array_equal(x.sigma, y.sigma)
        np.testing.assert_array_equal(x.P_bar, y.P_bar)


@settings(max_examples=200, deadline=None)
@given(alpha=st.floats(0.0, 10.0), a_min=st.floats(1e-6, 0.1), ratio=st.floats(1.5, 1e4))
def test_forgetting_factor_keeps_the_prediction_in_bounds(alpha, a_min, ratio):
    a_max = a_min * ratio
    vs = forgetting_factor(alpha, a_min, a_max)
    if alpha > a_max:
        assert vs == 1.0
    else:
        assert 0.0 <= vs <= 1.0 + 1e-15
        pred = a_min + (1 - a_min / a_max) * alpha  # = α/ς
        assert a_min * (1 - 1e-12) <= pred <= a_max * (1 + 1e-12)
        if alpha > 1e-200:
            assert pred == pytest.approx(alpha / vs, rel=1e-12)


def test_bias_prediction_eigen_bounds_and_psd_noise():
    s = ATSKFSettings(alpha_min=1e-3, alpha_max=0.5)
    rng = np.random.default_rng(0)
    for _ in range(50):
        M = rng.normal(size=(3, 3))
        P = M @ M.T * rng.uniform(1e-5, 0.4)
        if np.max(np.linalg.eigvalsh(P)) > 0.5:
            continue
        Pp, vs, Q = bias_prediction(P, s)
        ev = np.linalg.eigvalsh(Pp)
        assert ev.min() >= 1e-3 * (1 - 1e-9) and ev.max() <= 0.5 * (1 + 1e-9)
        assert np.linalg.eigvalsh(Q).min() >= -1e-15
        assert np.all(vs <= 1.0)


def test_tracks_loss_of_effectiveness_and_raises_latched_alarm():
    s = ATSKFSettings(Q_x=(1e-6, 1e-9), R=1e-8, P_gamma0=0.01, alpha_max=0.05, window=20,
                      threshold=5.0)
    us, ws, ys = _data(SBW2, 700, 6, lambda k: -0.5 if 300 <= k < 400 else 0.0, noise=1e-5)
    out = _two_stage(SBW2, s, us, ws, ys)
    assert not any(o.alarm for o in out[:300])
    first = next(k for k, o in enumerate(out) if o.alarm)
    assert 300 <= first <= 330  # within 0.3 s of the onset (Table 4-1: 0.1-0.4 s)
    assert out[first].alarm_k == first
    assert abs(out[390].gamma[0] + 0.5) < 0.03
    assert abs(out[-1].gamma[0]) < 0.03  # recovered after the fault clears
    assert out[-1].alarm and out[-1].alarm_k == first  # latched
    unlatched = _two_stage(SBW2, ATSKFSettings(**{**s.__dict__, "latch": False}), us, ws, ys)
    assert unlatched[first].alarm and not unlatched[-1].alarm


def test_bias_stage_off_is_the_plain_kalman_filter():
    s = ATSKFSettings(estimate_bias=False, Q_x=(1e-6, 1e-8))
    us, ws, ys = _data(SBW2, 100, 7, lambda k: 0.0)
    two = _two_stage(SBW2, s, us, ws, ys)
    aug = _augmented_kf(SBW2, ATSKFSettings(P_gamma0=0.0, Q_x=(1e-6, 1e-8), forgetting=False),
                        us, ws, ys, lambda Pg: np.zeros((1, 1)))
    for st_, (z, P) in zip(two, aug, strict=True):
        np.testing.assert_allclose(st_.x_hat, z[:2], rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(st_.P_x, P[:2, :2], rtol=1e-9, atol=1e-20)
        assert st_.gamma[0] == 0.0 and st_.h[0] == 0.0


def test_one_step_disturbance_is_exact_for_a_constant_disturbance():
    A, B = SBW2.A, SBW2.B
    d = np.array([0.01, -0.002])
    x_prev, u_prev, F = np.array([0.3, 0.1]), 0.7, 0.6
    x_now = A @ x_prev + B[:, 0] * F * u_prev + d
    np.testing.assert_allclose(one_step_disturbance(A, B, x_now, x_prev, u_prev, F), d,
                               atol=1e-15)
    # (4-8) with F̂ = 1 sees the lost effectiveness as part of the disturbance
    np.testing.assert_allclose(one_step_disturbance(A, B, x_now, x_prev, u_prev),
                               d - B[:, 0] * 0.4 * u_prev, atol=1e-15)


def test_reset_reproduces_the_run():
    s = ATSKFSettings()
    us, ws, ys = _data(SBW2, 50, 8, lambda k: 0.0)
    f = ATSKF(SBW2, s)
    a = [f.step(ys[0])] + [f.step(ys[k], us[k - 1], ws[k - 1]) for k in range(1, 50)]
    f.reset()
    b = [f.step(ys[0])] + [f.step(ys[k], us[k - 1], ws[k - 1]) for k in range(1, 50)]
    np.testing.assert_array_equal(a[-1].x_hat, b[-1].x_hat)
    with pytest.raises(InputError):
        f.step(ys[0])  # after k = 0 the previous input is required


@pytest.mark.parametrize("kw", [dict(alpha_min=0.0), dict(alpha_min=1.0, alpha_max=0.5),
                                dict(window=0), dict(threshold=-1.0), dict(Q_x=[1.0, 2.0, 3.0])])
def test_bad_settings_rejected(kw):
    with pytest.raises(InputError):
        s = ATSKFSettings(**kw)
        s.matrices(SBW2)


def test_coulomb_friction_estimate():
    assert coulomb_friction_estimate(0.5, 100.0, 2.8) == 2.8
    assert coulomb_friction_estimate(-0.5, 100.0, 2.8) == -2.8
    assert coulomb_friction_estimate(0.0, 1.5, 2.8) == 1.5  # stuck: balances the drive
    assert coulomb_friction_estimate(0.0, -9.0, 2.8) == -2.8  # breakaway
    assert math.isfinite(coulomb_friction_estimate(1e-4, 0.0, 2.8))
