"""Adaptive two-stage Kalman filter (ATSKF) for actuator effectiveness (§4.3.1, (4-9)…(4-27)).

Bias-augmented model (4-9)…(4-11), effectiveness F = 1 + γ (γ = 0 healthy, −1 outage)::

    x(k+1) = A x(k) + B u(k) + E(k) γ(k) + B_w w(k) + ξ_x(k),   E(k) = B diag(u(k))
    γ(k+1) = γ(k) + ξ_γ(k)                                  (random bias, m-vector)
    y(k)   = C x(k) + v(k),     cov ξ_x = Q_x, cov v = R

w is a known (measured) disturbance input, e.g. the self-aligning torque τ_a [N·m] through
B_w = B_t (not in the thesis filter; zero columns switch it off).

The filter splits the augmented Kalman filter into a bias-free filter (x̄, P̄_x), a bias filter
(γ̂, P_γ) and the coupling σ (called V in (4-27)), so that x̂ = x̄ + σ γ̂ (4-27) and
P_x = P̄_x + σ P_γ σᵀ.  Equations as implemented (errata E4-07/E4-08 fixed: A P̄ Aᵀ, σ(k+1|k) in
(4-19), the P̄_x measurement update, r̃ and S̃ defined)::

    U(k)       = A σ(k|k) + E(k)                                        (4-23, "W(k)")
    P_γ(k+1|k) = Σ_i α_i/ς_i ρ_i ρ_iᵀ + Q_γ                             (4-15), (4-18)
    σ(k+1|k)   = U(k) P_γ(k|k) P_γ(k+1|k)⁻¹                             (4-24)
    x̄(k+1|k)  = A x̄(k|k) + B u(k) + B_w w(k) + [U(k) − σ(k+1|k)] γ̂(k|k)  (4-19)
    P̄(k+1|k)  = A P̄ Aᵀ + Q_x + U P_γ(k|k) Uᵀ − σ(k+1|k) P_γ(k+1|k) σ(k+1|k)ᵀ  (4-20)
    r̃ = y − C x̄(k+1|k),  S̃ = C P̄(k+1|k) Cᵀ + R,  K_x = P̄ Cᵀ S̃⁻¹      (4-21), (4-22)
    H = C σ(k+1|k);  K_γ = P_γ(k+1|k) Hᵀ (H P_γ(k+1|k) Hᵀ + S̃)⁻¹        (4-25), (4-14)
    γ̂(k+1|k+1) = γ̂(k|k) + K_γ (r̃ − H γ̂(k|k));  P_γ ← (I − K_γ H) P_γ(k+1|k)  (4-12, 4-13, 4-16)
    x̄ ← x̄ + K_x r̃;  P̄ ← (I − K_x C) P̄;  σ(k+1|k+1) = σ(k+1|k) − K_x H     (4-21), (4-26)

Forgetting (4-17), (4-18): α_i, ρ_i are the eigenpairs of P_γ(k|k); ς_i = 1 if α_i > α_max,
else ς_i = α_i / (α_min + (1 − α_min/α_max) α_i), so α_min ≤ α_i/ς_i ≤ α_max.  The forgetting
equals the bias noise Q_γ,f(k) = Σ (1/ς_i − 1) α_i ρ_i ρ_iᵀ ≥ 0, a function of the filter's own
covariance only (never of y), so the filter is exactly the augmented Kalman filter with bias
noise Q_γ,f(k) + Q_γ (the σ and P̄ terms above are what makes it exact: Hsieh & Chen's optimal
two-stage form; Friedland's filter without them is exact only for Q_γ ≡ 0).

Hypothesis test (4-43)…(4-45), one statistic per input ("if the ith control input has a
significant reduction"), the numerator index read as j (erratum E4-09):
h_i(k) = (1/L) Σ_{j=k−L+1..k} γ̂_i(j|j)² / P_γ,ii(j|j); input i alarms when h_i ≥ ε, and the
alarm is latched once raised (``latch``).

Units: as the model (sbw2: x = [δ̇_f rad/s, δ_f rad], u in V, y in rad); γ dimensionless.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from sbw_design.errors import InputError
from sbw_design.model.delta import c2delta

__all__ = [
    "ATSKFModel",
    "ATSKFSettings",
    "ATSKFState",
    "ATSKFPrior",
    "ATSKF",
    "forgetting_factor",
    "bias_prediction",
    "initial_state",
    "atskf_predict",
    "atskf_update",
    "atskf_step",
    "one_step_disturbance",
    "coulomb_friction_estimate",
    "KnownTorque",
    "EffectivenessObserver",
]


def _sym(P: np.ndarray) -> np.ndarray:
    return 0.5 * (P + P.T)


def _mat(value: Any, size: int, what: str) -> np.ndarray:
    """A (size, size) matrix from a scalar (·I), a diagonal sequence or a full matrix."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = float(a) * np.eye(size)
    elif a.ndim == 1:
        a = np.diag(a)
    if a.shape != (size, size) or not np.all(np.isfinite(a)):
        raise InputError(what, f"must be a finite scalar, {size} diagonal entries or a "
                               f"{size}x{size} matrix, got shape {a.shape}")
    return a


@dataclass(frozen=True)
class ATSKFModel:
    """Discrete model of the filter: x⁺ = A x + B u + B diag(u) γ + B_w w, y = C x.

    A (n,n), B (n,m), C (p,n), Bw (n,q) (q = 0: no known disturbance); T [s] recorded only.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Bw: np.ndarray
    T: float = math.nan

    @classmethod
    def create(cls, A: Any, B: Any, C: Any, Bw: Any = None, T: float = math.nan) -> ATSKFModel:
        """Validate shapes (vectors become columns of B, Bw and a row of C)."""
        A_ = np.atleast_2d(np.asarray(A, dtype=float))
        n = A_.shape[0]
        if A_.shape != (n, n):
            raise InputError("A", f"must be square, got {A_.shape}")
        B_ = np.asarray(B, dtype=float).reshape(n, -1)
        C_ = np.asarray(C, dtype=float).reshape(-1, n)
        Bw_ = np.zeros((n, 0)) if Bw is None else np.asarray(Bw, dtype=float).reshape(n, -1)
        for name, M in (("A", A_), ("B", B_), ("C", C_), ("Bw", Bw_)):
            if not np.all(np.isfinite(M)):
                raise InputError(name, "has non-finite entries")
        return cls(A_, B_, C_, Bw_, float(T))

    @classmethod
    def from_plant(cls, plant: Any, T: float, known_torque: bool = True) -> ATSKFModel:
        """ZOH shift model of a Plant (A_q, B_q, C; B_w = B_t,q if ``known_torque``)."""
        q = c2delta(plant, T).shift()
        return cls.create(q.A, q.B, q.C, q.Bt if known_torque else None, q.T)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    @property
    def p(self) -> int:
        return self.C.shape[0]


@dataclass(frozen=True)
class ATSKFSettings:
    """Tuning of the ATSKF; the thesis gives none of these values (erratum E4-17).

    Noise and initial covariances accept a scalar (·I), diagonal entries or a matrix:
    ``Q_x`` state noise, ``R`` measurement noise [y units²], ``P_x0`` initial P̄_x,
    ``P_gamma0`` initial P_γ, ``Q_gamma`` constant bias noise added to the forgetting (4-15).
    ``alpha_min``/``alpha_max`` the bounds (4-17) (``forgetting=False``: P_γ(k+1|k) =
    P_γ(k|k) + Q_γ, no eigenvalue rule).  ``window`` L [samples] and ``threshold`` ε of the
    hypothesis test; ``latch`` keeps the alarm once raised.  ``estimate_bias=False`` freezes
    γ̂ at ``gamma0`` (the filter is then the ordinary Kalman filter of the bias-free model).
    """

    Q_x: Any = 1e-8
    R: Any = 1e-8
    P_x0: Any = 1e-6
    P_gamma0: Any = 0.1
    Q_gamma: Any = 0.0
    gamma0: Any = 0.0
    alpha_min: float = 1e-3
    alpha_max: float = 1.0
    forgetting: bool = True
    window: int = 50
    threshold: float = 2.0
    latch: bool = True
    estimate_bias: bool = True

    def __post_init__(self) -> None:
        if self.forgetting and not (0.0 < self.alpha_min < self.alpha_max < math.inf):
            raise InputError("alpha_min", "need 0 < alpha_min < alpha_max < inf (4-17), got "
                                          f"{self.alpha_min}, {self.alpha_max}")
        if isinstance(self.window, bool) or int(self.window) != self.window or self.window < 1:
            raise InputError("window", f"must be an integer >= 1, got {self.window!r}")
        if not (math.isfinite(self.threshold) and self.threshold > 0):
            raise InputError("threshold", f"must be finite and > 0, got {self.threshold}")

    def matrices(self, model: ATSKFModel) -> dict[str, np.ndarray]:
        """Q_x, R, P_x0 (n/p sized), P_gamma0, Q_gamma (m×m) and gamma0 (m,) as arrays."""
        n, m, p = model.n, model.m, model.p
        g0 = np.broadcast_to(np.asarray(self.gamma0, dtype=float), (m,)).copy()
        return {"Q_x": _mat(self.Q_x, n, "Q_x"), "R": _mat(self.R, p, "R"),
                "P_x0": _mat(self.P_x0, n, "P_x0"), "P_gamma0": _mat(self.P_gamma0, m, "P_gamma0"),
                "Q_gamma": _mat(self.Q_gamma, m, "Q_gamma"), "gamma0": g0}


@dataclass(frozen=True)
class ATSKFState:
    """Filter state after the measurement update at sample k (all arrays are copies).

    x_bar (n,), P_bar (n,n): bias-free estimate; sigma (n,m): coupling σ(k|k); gamma (m,),
    P_gamma (m,m): effectiveness bias γ̂(k|k) and its covariance; x_hat (n,), P_x (n,n): the
    compensated estimate (4-27); residual r̃ (p,); forgetting ς (m,) of the last prediction;
    stats: the last ≤ L vectors γ̂_i²/P_γ,ii; h (m,): the windowed statistics (4-43);
    alarms (m,): per-input decisions (4-45); alarm: any input; alarm_k: its first sample.
    """

    k: int
    x_bar: np.ndarray
    P_bar: np.ndarray
    sigma: np.ndarray
    gamma: np.ndarray
    P_gamma: np.ndarray
    x_hat: np.ndarray
    P_x: np.ndarray
    residual: np.ndarray
    forgetting: np.ndarray
    stats: tuple[np.ndarray, ...] = ()
    h: np.ndarray = field(default_factory=lambda: np.zeros(1))
    alarms: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=bool))
    alarm: bool = False
    alarm_k: int | None = None

    @property
    def F_hat(self) -> np.ndarray:
        """Estimated effectiveness F̂ = 1 + γ̂ (4-18 end)."""
        return 1.0 + self.gamma


@dataclass(frozen=True)
class ATSKFPrior:
    """Time update k → k+1 (before y(k+1)): x̄(k+1|k), P̄(k+1|k), σ(k+1|k), P_γ(k+1|k)."""

    base: ATSKFState
    x_bar: np.ndarray
    P_bar: np.ndarray
    sigma: np.ndarray
    P_gamma: np.ndarray
    forgetting: np.ndarray
    Q_gamma_eff: np.ndarray = field(repr=False)


def forgetting_factor(alpha: float, alpha_min: float, alpha_max: float) -> float:
    """ς of (4-18): 1 if α > α_max, else α/(α_min + (1 − α_min/α_max) α) (then ς ≤ 1).

    α/ς then lies in [α_min, α_max] for 0 ≤ α ≤ α_max (the bound (4-17)).
    """
    if alpha > alpha_max:
        return 1.0
    return alpha / (alpha_min + (alpha_max - alpha_min) / alpha_max * alpha)


def bias_prediction(P_gamma: np.ndarray, s: ATSKFSettings, Q_gamma: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P_γ(k+1|k) of (4-15)/(4-18) from P_γ(k|k): (P_pred, ς per eigen-direction, Q_eff).

    Q_eff = P_pred − P_γ(k|k) ≥ 0 is the equivalent bias noise of the augmented filter.
    """
    m = P_gamma.shape[0]
    Qc = np.zeros((m, m)) if Q_gamma is None else Q_gamma
    if not s.forgetting:
        return _sym(P_gamma + Qc), np.ones(m), Qc.copy()
    alpha, rho = np.linalg.eigh(_sym(P_gamma))
    alpha = np.maximum(alpha, 0.0)
    vs = np.array([forgetting_factor(a, s.alpha_min, s.alpha_max) for a in alpha])
    inflated = np.where(vs < 1.0, s.alpha_min + (1.0 - s.alpha_min / s.alpha_max) * alpha, alpha)
    Qf = (rho * (inflated - alpha)) @ rho.T
    P_pred = _sym(P_gamma + Qf + Qc)
    return P_pred, vs, _sym(Qf + Qc)


def initial_state(model: ATSKFModel, s: ATSKFSettings, x0: Any = None) -> ATSKFState:
    """The prior at k = 0 (x̄ = x0, σ = 0, γ̂ = γ0); :func:`atskf_step` updates it with y(0)."""
    mats = s.matrices(model)
    n, m, p = model.n, model.m, model.p
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(n).copy()
    g = mats["gamma0"]
    return ATSKFState(k=-1, x_bar=x, P_bar=mats["P_x0"], sigma=np.zeros((n, m)), gamma=g,
                      P_gamma=mats["P_gamma0"], x_hat=x.copy(), P_x=mats["P_x0"].copy(),
                      residual=np.zeros(p), forgetting=np.ones(m), h=np.zeros(m),
                      alarms=np.zeros(m, dtype=bool))


def atskf_predict(model: ATSKFModel, s: ATSKFSettings, st: ATSKFState, u: Any,
                  w: Any = None) -> ATSKFPrior:
    """Time update with the input u(k) [V] and the known disturbance w(k) ((4-15)…(4-24))."""
    mats = s.matrices(model)
    A, B = model.A, model.B
    u_ = np.asarray(u, dtype=float).reshape(model.m)
    w_ = np.zeros(model.Bw.shape[1]) if w is None else np.asarray(w, float).reshape(-1)
    x_base = A @ st.x_bar + B @ u_ + model.Bw @ w_
    P_base = A @ st.P_bar @ A.T + mats["Q_x"]
    if not s.estimate_bias:
        E = B * u_[None, :]
        return ATSKFPrior(st, x_base + E @ st.gamma, _sym(P_base), st.sigma, st.P_gamma,
                          np.ones(model.m), np.zeros((model.m, model.m)))
    U = A @ st.sigma + B * u_[None, :]
    Pg_pred, vs, Qeff = bias_prediction(st.P_gamma, s, mats["Q_gamma"])
    sigma_pred = np.linalg.solve(Pg_pred.T, (U @ st.P_gamma).T).T
    x_pred = x_base + (U - sigma_pred) @ st.gamma
    P_pred = P_base + U @ st.P_gamma @ U.T - sigma_pred @ Pg_pred @ sigma_pred.T
    return ATSKFPrior(st, x_pred, _sym(P_pred), sigma_pred, Pg_pred, vs, Qeff)


def _prior_of(st: ATSKFState) -> ATSKFPrior:
    """The k = 0 prior: no time update before the first measurement."""
    m = st.gamma.shape[0]
    return ATSKFPrior(st, st.x_bar, st.P_bar, st.sigma, st.P_gamma, st.forgetting,
                      np.zeros((m, m)))


def _hypothesis(s: ATSKFSettings, st: ATSKFState, gamma: np.ndarray, P_gamma: np.ndarray,
                k: int) -> dict[str, Any]:
    """Windowed weighted sum-squared bias per input (4-43)…(4-45) and the latched alarms."""
    m = gamma.shape[0]
    stat = gamma**2 / np.diag(P_gamma) if s.estimate_bias else np.zeros(m)
    stats = (*st.stats, stat)[-s.window:]
    h = np.sum(stats, axis=0) / s.window
    alarms = (h >= s.threshold) | (st.alarms & s.latch)
    alarm = bool(alarms.any())
    alarm_k = (st.alarm_k if st.alarm else k) if alarm else None
    return {"stats": stats, "h": h, "alarms": alarms, "alarm": alarm, "alarm_k": alarm_k}


def atskf_update(model: ATSKFModel, s: ATSKFSettings, pr: ATSKFPrior, y: Any) -> ATSKFState:
    """Measurement update with y(k+1) ((4-12)…(4-14), (4-16), (4-21), (4-22), (4-25)…(4-27))."""
    mats = s.matrices(model)
    C = model.C
    y_ = np.asarray(y, dtype=float).reshape(model.p)
    r = y_ - C @ pr.x_bar
    S = _sym(C @ pr.P_bar @ C.T + mats["R"])
    Kx = np.linalg.solve(S, C @ pr.P_bar).T
    x_bar = pr.x_bar + Kx @ r
    P_bar = _sym(pr.P_bar - Kx @ C @ pr.P_bar)
    g, Pg, sigma = pr.base.gamma, pr.P_gamma, pr.sigma
    if s.estimate_bias:
        H = C @ pr.sigma
        Sg = _sym(H @ pr.P_gamma @ H.T + S)
        Kg = np.linalg.solve(Sg, H @ pr.P_gamma).T
        g = g + Kg @ (r - H @ g)
        Pg = _sym(pr.P_gamma - Kg @ H @ pr.P_gamma)
        sigma = pr.sigma - Kx @ H
    k = pr.base.k + 1
    hyp = _hypothesis(s, pr.base, g, Pg, k)
    return ATSKFState(k=k, x_bar=x_bar, P_bar=P_bar, sigma=sigma, gamma=g, P_gamma=Pg,
                      x_hat=x_bar + sigma @ g, P_x=_sym(P_bar + sigma @ Pg @ sigma.T),
                      residual=r, forgetting=pr.forgetting, **hyp)


def atskf_step(model: ATSKFModel, s: ATSKFSettings, st: ATSKFState, y: Any,
               u_prev: Any = None, w_prev: Any = None) -> ATSKFState:
    """One sample: time update with u(k−1), w(k−1), then the update with y(k).

    At the first call (``st.k == -1``, from :func:`initial_state`) there is no time update and
    ``u_prev``/``w_prev`` are ignored.
    """
    if st.k < 0:
        return atskf_update(model, s, _prior_of(st), y)
    if u_prev is None:
        raise InputError("u_prev", "the input of the previous sample is needed after k = 0")
    return atskf_update(model, s, atskf_predict(model, s, st, u_prev, w_prev), y)


def one_step_disturbance(A: np.ndarray, B: np.ndarray, x_now: Any, x_prev: Any, u_prev: Any,
                         F_hat: Any = 1.0) -> np.ndarray:
    """d̂(k) = x(k) − A x(k−1) − B diag(F̂) u(k−1): (4-8) with F̂ = 1, (4-62) with F̂(k).

    Exact on a noise-free linear plant whose disturbance is constant over the sample pair.
    """
    A_ = np.asarray(A, dtype=float)
    B_ = np.asarray(B, dtype=float).reshape(A_.shape[0], -1)
    u = np.asarray(u_prev, dtype=float).reshape(B_.shape[1])
    F = np.broadcast_to(np.asarray(F_hat, dtype=float), u.shape)
    return (np.asarray(x_now, float).reshape(-1) - A_ @ np.asarray(x_prev, float).reshape(-1)
            - B_ @ (F * u))


def coulomb_friction_estimate(rate: float, drive_torque: float, F_c: float,
                              v_stick: float = 1e-3) -> float:
    """Coulomb friction torque (3-8)/(3-9) [N·m] for use as a known filter input.

    Sliding (|rate| > v_stick [rad/s]): F_c·sgn(rate).  Stuck: static friction balances the
    drive torque (H F̂ u − τ_a) up to F_c, i.e. clip(drive_torque, −F_c, F_c).  Enters the model
    with the same sign as τ_a (x⁺ = … + B_t (τ_a + τ_f), B_t = [−1/J, 0]ᵀ for sbw2).
    """
    if abs(rate) > v_stick:
        return math.copysign(F_c, rate)
    return min(max(drive_torque, -F_c), F_c)


class ATSKF:
    """Step-wise ATSKF: ``reset(x0)`` then ``step(y, u_prev, w_prev) -> ATSKFState``.

    A thin wrapper over the pure functions (:func:`atskf_step`); ``state`` is the last update.
    """

    def __init__(self, model: ATSKFModel, settings: ATSKFSettings | None = None,
                 x0: Sequence[float] | None = None) -> None:
        self.model = model
        self.settings = settings or ATSKFSettings()
        self._x0 = x0
        self.state = initial_state(model, self.settings, x0)

    def reset(self, x0: Sequence[float] | None = None) -> None:
        """Back to the prior (x0 defaults to the constructor's)."""
        self.state = initial_state(self.model, self.settings, self._x0 if x0 is None else x0)

    def step(self, y: Any, u_prev: Any = None, w_prev: Any = None) -> ATSKFState:
        """Absorb y(k) after applying u(k−1) (and w(k−1)); returns the new state."""
        self.state = atskf_step(self.model, self.settings, self.state, y, u_prev, w_prev)
        return self.state

    def with_settings(self, **changes: Any) -> ATSKF:
        """A fresh filter with some settings replaced."""
        return ATSKF(self.model, replace(self.settings, **changes), self._x0)


@dataclass(frozen=True)
class KnownTorque:
    """The filter's known input w = τ_a + τ̂_f [N·m] (our addition; the thesis filter has none).

    ``rate_row`` (1,n) maps x to δ̇_f (C A_c for sbw2, since C B_c = 0); ``torque_gain`` H
    [N·m/V] turns the effective input F̂u into a torque; ``F_c`` [N·m] (0: no friction term).
    """

    rate_row: np.ndarray
    torque_gain: float
    F_c: float
    v_stick: float = 1e-3

    @classmethod
    def from_plant(cls, plant: Any, friction: bool = True, v_stick: float = 1e-3) -> KnownTorque:
        """From a Plant: rate = C A x, H = −B_t⁺ B, F_c = plant.friction (if ``friction``)."""
        rate = np.asarray(plant.C, float) @ np.asarray(plant.A, float)
        H = float(-(np.linalg.pinv(np.asarray(plant.Bt, float)) @ np.asarray(plant.B, float))
                  [0, 0])
        Fc = float(getattr(plant, "friction", 0.0)) if friction else 0.0
        return cls(rate, H, Fc, v_stick)

    def __call__(self, x_hat: np.ndarray, u_eff: float, tau_a: float) -> float:
        if self.F_c == 0.0:
            return float(tau_a)
        rate = float((self.rate_row @ x_hat).item())
        drive = self.torque_gain * float(u_eff) - float(tau_a)
        return float(tau_a) + coulomb_friction_estimate(rate, drive, self.F_c, self.v_stick)


class EffectivenessObserver:
    """The estimation front end shared by the Chapter 4 controllers (SISO plant).

    Per sample: :meth:`update` (ATSKF with y(k) and the committed u(k−1), w(k−1)) →
    :meth:`disturbance` (d̂(k) of (4-8)/(4-62)) → the controller computes u(k) →
    :meth:`commit` (u(k) and w(k) = τ_a(k) + τ̂_f(k) for the next update).
    ``known_torque=False`` gives the thesis filter exactly (no τ_a, no friction input).
    ``make_filter``: model → a filter with :class:`ATSKF`'s interface (``reset``, ``step``,
    ``state``; e.g. the program filter of :mod:`sbw_design.control.ch4.atskf_loop`); default
    ATSKF with ``settings``.
    """

    def __init__(self, plant: Any, T: float, settings: ATSKFSettings | None = None, *,
                 known_torque: bool = True, friction: bool = True, v_stick: float = 1e-3,
                 make_filter: Callable[[ATSKFModel], Any] | None = None) -> None:
        q = c2delta(plant, T).shift()
        self.A, self.B, self.C, self.T = q.A, q.B, q.C, q.T
        self.model = ATSKFModel.create(q.A, q.B, q.C, q.Bt if known_torque else None, q.T)
        self.filter = (ATSKF(self.model, settings) if make_filter is None
                       else make_filter(self.model))
        self.torque = KnownTorque.from_plant(plant, friction, v_stick) if known_torque else None
        self.reset()

    def reset(self) -> None:
        """Filter prior; no committed input."""
        self.filter.reset()
        self.u_prev: float | None = None
        self.w_prev: float = 0.0
        self.x_prev: np.ndarray | None = None
        self.state = self.filter.state

    def update(self, y: float) -> ATSKFState:
        """ATSKF step with y(k) [rad]; keeps x̂(k−1) for :meth:`disturbance`."""
        self.x_prev = None if self.u_prev is None else self.state.x_hat.copy()
        u = None if self.u_prev is None else [self.u_prev]
        w = [self.w_prev] if (self.torque is not None and u is not None) else None
        self.state = self.filter.step([y], u, w)
        return self.state

    def disturbance(self, F_model: float = 1.0) -> np.ndarray:
        """d̂(k) = x̂(k) − A x̂(k−1) − B F̂ u(k−1) (zero at the first sample)."""
        if self.x_prev is None or self.u_prev is None:
            return np.zeros(self.A.shape[0])
        return one_step_disturbance(self.A, self.B, self.state.x_hat, self.x_prev, self.u_prev,
                                    F_model)

    def commit(self, u: float, tau_a: float = 0.0) -> None:
        """Record the applied u(k) [V] and the measured τ_a(k) [N·m]."""
        self.u_prev = float(u)
        if self.torque is not None:
            self.w_prev = self.torque(self.state.x_hat, float(self.state.F_hat[0]) * u, tau_a)
