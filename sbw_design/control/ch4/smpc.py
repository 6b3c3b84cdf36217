"""Discrete sliding-mode predictive control (SMPC) of §4.4 ((4-51)…(4-69), (4-89)…(4-93)).

Model (4-56): x(k+1) = A x + B F̂ u + d(k), y = C x, with F̂ from the ATSKF and d̂ from (4-62).
Sliding surface (4-57), e = y − y_d (rad), ψ the discrete integral::

    s(k) = G e(k) + K_I ψ(k),   ψ(k) = e(k) + ψ(k−1),   Ω = G + K_I

Equivalent control (4-60).  The text says it solves Δs = s(k+1) − s(k) = 0 while the printed
formula sets s(k+1) = 0 (erratum E4-10).  ``reaching="increment"`` (default) is the Δs = 0
reading, the one the closed-loop matrices (4-63), the prediction (4-65) and the stated
eigenvalues belong to::

    u_eq = −(Ω C B F̂)⁻¹ [Ω C A x + Ω C d̂ + K_I ψ(k) − Ω y_d(k+1) − s(k)]
         = −(Ω C B F̂)⁻¹ [(Ω C A − G C) x + Ω C d̂ − Ω y_d(k+1) + G y_d(k)]     (ψ cancels)

``reaching="literal"`` drops the −s(k) term (printed (4-60)).  With u = u_eq + u_p (4-64) the
surface obeys s(k+1) = s(k) + Ω C B F̂ u_p(k) + Ω C ε(k) (4-65), ε = d(k) − d(k−1); over the
horizon (4-66), (4-67) S = Λ s(k) + Φ U_p + Γ ζ with Φ_{j,i} = ΩCBF̂ (i < m, i ≤ j) and the
held last column Φ_{j,m} = (j − m + 1)ΩCBF̂.  Cost (4-68) J = SᵀS + λ ΔU_pᵀΔU_p under
|u_p| ≤ u_p,max and |Δu_p| ≤ Δu_p,max (4-69), solved exactly as a QP (:func:`smpc_qp`) or by a
swarm on the penalty form (4-93) with the sign fixed (erratum E4-12):
J̃ = J + δ Σ_j max(0, h_j), the Δu_p box being the search box.

Closed loop under u_eq alone (4-63): x(k+1) = U x + … with
U = A − B F̂(ΩCBF̂)⁻¹(ΩCA − GC) = A − B(CB)⁻¹CA + (G/Ω) B(CB)⁻¹C (sign fixed, E4-11),
V = I − B F̂(ΩCBF̂)⁻¹ΩC; eig(U) = {G/Ω, tr A − CAB/CB}, eig(V) = {0, 1} for sbw2.

The applied voltage: the thesis limits u_p only; we also clamp the total u to the actuator's
|u| ≤ 5 V, |Δu| ≤ 0.2 V per sample (§4.3.4.1 values), an assumption (docs/chapter4.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mpc_qp.condensed import CondensedQP
from mpc_qp.exceptions import QPError
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import solve
from sbw_design.control.ch4.atskf import ATSKFSettings, EffectivenessObserver
from sbw_design.control.ch4.fdi_mpc import DEFAULT_FILTER
from sbw_design.control.ch4.pso import OPTIMIZERS, SwarmSettings, minimize
from sbw_design.control.ch4.qp_cache import QPCache
from sbw_design.errors import InputError
from sbw_design.thesis.load import settings as thesis_settings

__all__ = [
    "smc_matrices",
    "smc_eigenvalues",
    "equivalent_control",
    "gain_margin",
    "SMPCPrediction",
    "smpc_prediction",
    "smpc_qp",
    "penalty_objective",
    "SMPCSettings",
    "SMPC",
]

_TH44 = thesis_settings("4.4")  # G, K_I, T, Np, Nc, u_p limits (§4.4.4.1)
_TH43 = thesis_settings("4.3")  # actuator limits |u| ≤ 5 V, |Δu| ≤ 0.2 V (§4.3.4.1)


def _scalar(M: np.ndarray) -> float:
    return float(np.asarray(M).reshape(-1)[0])


def smc_matrices(A: np.ndarray, B: np.ndarray, C: np.ndarray, G: float, K_I: float,
                 F_hat: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(U, V) of (4-63) for the SISO shift model (A (n,n), B (n,1), C (1,n))."""
    Om = G + K_I
    g = 1.0 / (Om * _scalar(C @ B) * F_hat)
    BF = B * F_hat
    U = A - BF @ (g * (Om * C @ A - G * C))
    V = np.eye(A.shape[0]) - BF @ (g * Om * C)
    return U, V


def smc_eigenvalues(A: np.ndarray, B: np.ndarray, C: np.ndarray, G: float, K_I: float,
                    F_hat: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Sorted eigenvalues (eig U, eig V) of (4-63) (descending real part)."""
    U, V = smc_matrices(A, B, C, G, K_I, F_hat)
    key = lambda v: -np.real(v)  # noqa: E731
    return (np.array(sorted(np.linalg.eigvals(U), key=key)),
            np.array(sorted(np.linalg.eigvals(V), key=key)))


def gain_margin(A: np.ndarray, B: np.ndarray, C: np.ndarray, G: float, K_I: float,
                tol: float = 1e-10) -> float:
    """κ_crit > 1: the smallest ratio κ = F/F̂ (true over modelled effectiveness) at which
    U(κ) = A − κ B(CB)⁻¹(CA − (G/Ω) C) has an eigenvalue on the unit circle (inf if none ≤ 10).

    The u_eq loop cancels the ZOH sampling zero (eig U ≈ −0.983 for sbw2 at T = 0.01 s), so a
    slightly stronger actuator than modelled destabilises it: κ_crit ≈ 1.0057 there.
    """
    r = G / (G + K_I)
    K = B @ ((C @ A - r * C) / _scalar(C @ B))

    def radius(k: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(A - k * K))))

    if radius(1.0) >= 1.0:
        return 1.0
    lo, hi = 1.0, 10.0
    if radius(hi) < 1.0:
        return math.inf
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid) < 1.0 else (lo, mid)
    return 0.5 * (lo + hi)


def equivalent_control(A: np.ndarray, B: np.ndarray, C: np.ndarray, G: float, K_I: float,
                       x: np.ndarray, d_hat: np.ndarray, psi: float, s: float,
                       yd_next: float, F_hat: float = 1.0, reaching: str = "increment") -> float:
    """u_eq of (4-60) [V]; ``reaching="increment"`` holds s(k+1) = s(k), "literal" s(k+1) = 0."""
    if reaching not in ("increment", "literal"):
        raise InputError("reaching", f"must be 'increment' or 'literal', got {reaching!r}")
    Om = G + K_I
    x_ = np.asarray(x, float).reshape(-1)
    d_ = np.asarray(d_hat, float).reshape(-1)
    inner = Om * _scalar(C @ (A @ x_ + d_)) + K_I * psi - Om * yd_next
    if reaching == "increment":
        inner -= s
    return -inner / (Om * _scalar(C @ B) * F_hat)


@dataclass(frozen=True)
class SMPCPrediction:
    """S = Λ s(k) + Φ U_p + Γ ζ (4-67): Lam (Np,1), Phi (Np,Nc), Gam (Np, n·Np), gain ΩCBF̂."""

    Lam: np.ndarray
    Phi: np.ndarray
    Gam: np.ndarray
    gain: float
    Np: int
    Nc: int


def smpc_prediction(A: np.ndarray, B: np.ndarray, C: np.ndarray, G: float, K_I: float,
                    F_hat: float = 1.0, Np: int = 20, Nc: int = 4) -> SMPCPrediction:
    """The matrices of (4-66)/(4-67) (u_p held after Nc; the last column (j − Nc + 1)·ΩCBF̂)."""
    if not (isinstance(Np, int) and isinstance(Nc, int) and 1 <= Nc <= Np):
        raise InputError("Nc", f"need integers 1 <= Nc <= Np, got Np={Np!r}, Nc={Nc!r}")
    Om = G + K_I
    n = A.shape[0]
    gain = Om * _scalar(C @ B) * F_hat
    Phi = np.zeros((Np, Nc))
    for j in range(1, Np + 1):
        Phi[j - 1, :min(j, Nc - 1)] = gain
        if j >= Nc:
            Phi[j - 1, Nc - 1] = (j - Nc + 1) * gain
    Gam = np.kron(np.tril(np.ones((Np, Np))), Om * np.asarray(C, float).reshape(1, n))
    return SMPCPrediction(np.ones((Np, 1)), Phi, Gam, gain, Np, Nc)


def smpc_qp(pred: SMPCPrediction, lam: float = 1.0, up_max: float = 2.5,
            dup_max: float = 0.2) -> CondensedQP:
    """The SMPC problem (4-68)/(4-69) as a CondensedQP in z = ΔU_p (increments).

    p = [s(k); u_p(k−1); e], e = ΩCε̂ the predicted surface drift per step (ζ held: Γζ =
    e·[1, 2, …, Np]ᵀ; e = 0 drops ζ).  Objective value = J of (4-68).
    """
    Np, Nc = pred.Np, pred.Nc
    L = np.tril(np.ones((Nc, Nc)))
    M = pred.Phi @ L
    Cp = np.column_stack([pred.Lam[:, 0], pred.Phi @ np.ones(Nc), np.arange(1.0, Np + 1)])
    H = 2.0 * (M.T @ M + lam * np.eye(Nc))
    F = 2.0 * M.T @ Cp
    Y = 2.0 * Cp.T @ Cp
    eye, z3 = np.eye(Nc), np.zeros((Nc, 3))
    up = z3.copy()
    up[:, 1] = 1.0  # U_p = L z + 1·u_p(k−1)
    A_in = np.vstack([L, -L, eye, -eye])
    b0 = np.vstack([np.full((Nc, 1), up_max), np.full((Nc, 1), up_max),
                    np.full((Nc, 1), dup_max), np.full((Nc, 1), dup_max)])
    S = np.vstack([-up, up, z3, z3])
    labels = tuple(f"{k}[{i}]" for k in ("u_max", "u_min", "du_max", "du_min") for i in range(Nc))
    settings = MPCSettings(Ny=Np, Nu=Nc - 1, lam=lam, u_max=up_max, du_max=dup_max)
    return CondensedQP(
        H=0.5 * (H + H.T), F=F, Y=0.5 * (Y + Y.T), A_in=A_in, b0=b0, S=S, u_z=L[:1].copy(),
        u_p=up[:1].copy(), U_z=L, U_p=up, dU_z=eye, dU_p=z3.copy(),
        p_layout=(("s", 0, 1), ("u_prev", 1, 2), ("eps", 2, 3)), row_labels=labels,
        operator="smpc", basis="increments", T=math.nan, settings=settings, uses_fault=False)


def penalty_objective(qp: CondensedQP, p: np.ndarray, delta: float = 1e6
                      ) -> Callable[[np.ndarray], np.ndarray]:
    """Vectorised J̃(Z) of (4-93), sign fixed: J(z) + δ Σ max(0, A_in z − b(p)), Z (P, nz).

    The Δu_p rows are inside the search box, so only the u_p rows can be violated.
    """
    pc = qp.check_p(p)
    q = (qp.F @ pc)[:, 0]
    c0 = 0.5 * (pc.T @ qp.Y @ pc).item()
    b = qp.b(pc)[:, 0]

    def f(Z: np.ndarray) -> np.ndarray:
        Z = np.atleast_2d(Z)
        J = 0.5 * np.einsum("ij,jk,ik->i", Z, qp.H, Z) + Z @ q + c0
        return J + delta * np.sum(np.maximum(0.0, Z @ qp.A_in.T - b), axis=1)

    return f


@dataclass(frozen=True)
class SMPCSettings:
    """§4.4 settings: G, K_I, T, Np, Nc, u_p limits from the thesis (§4.4.4.1, Tables 4-5/4-6).

    ``lam`` λ of (4-68) (not printed; Chapter 5's 1); ``optimizer`` "qp" (exact) or a swarm
    of :data:`~sbw_design.control.ch4.pso.OPTIMIZERS`; ``penalty`` δ₁ = δ₂ (printed 10^?);
    ``u_max``/``du_max`` the actuator clamp on the total u (our assumption, §4.3.4.1 values);
    ``preview`` y_d(k+1): "hold" (= r(k)) or "extrapolate" (2r(k) − r(k−1)); ``zeta``
    "zero" or "hold" (ε̂ = d̂(k) − d̂(k−1)); ``compare_qp`` also solves the QP each sample and
    logs the swarm's cost gap; ``warm_start`` seeds the swarm with the shifted last move;
    ``eq_gain`` η scales u_eq (1 = thesis; < 1 widens the gain margin, see
    :func:`gain_margin`); ``anti_windup`` stores u_p(k) = clip(u(k) − u_eq(k)) after the
    actuator clamp (without it the clamped loop winds up into a limit cycle after a fault).
    """

    G: float = float(_TH44.other["G"])
    K_I: float = float(_TH44.other["K_I"])
    Np: int = int(_TH44.Ny or 20)
    Nc: int = int(_TH44.Nu or 4)
    lam: float = 1.0
    up_max: float = float(_TH44.u_max or 2.5)
    dup_max: float = float(_TH44.du_max or 0.2)
    u_max: float = float(_TH43.u_max or 5.0)
    du_max: float = float(_TH43.du_max or 0.2)
    optimizer: str = "cpso"
    swarm: SwarmSettings = field(default_factory=SwarmSettings)
    penalty: float = 1e6
    reaching: str = "increment"
    preview: str = "hold"
    zeta: str = "zero"
    F_min: float = 0.05
    filter: ATSKFSettings = field(default_factory=lambda: DEFAULT_FILTER)
    known_torque: bool = True
    friction_model: bool = True
    solver: str = "daqp"
    compare_qp: bool = False
    warm_start: bool = False
    eq_gain: float = 1.0
    anti_windup: bool = True

    def __post_init__(self) -> None:
        if self.preview not in ("hold", "extrapolate"):
            raise InputError("preview", f"must be 'hold' or 'extrapolate', got {self.preview!r}")
        if self.zeta not in ("zero", "hold"):
            raise InputError("zeta", f"must be 'zero' or 'hold', got {self.zeta!r}")
        if self.reaching not in ("increment", "literal"):
            raise InputError("reaching", f"must be 'increment' or 'literal', got "
                                         f"{self.reaching!r}")
        if self.optimizer != "qp" and self.optimizer not in OPTIMIZERS:
            raise InputError("optimizer", f"must be 'qp' or one of {', '.join(OPTIMIZERS)}, got "
                                          f"{self.optimizer!r}")
        if not (self.G > 0 and self.K_I >= 0):
            raise InputError("G", f"need G > 0, K_I >= 0, got {self.G}, {self.K_I}")


@dataclass
class SMPCLog:
    """Per-sample records: surface, parts of u, model effectiveness, optimiser cost and time
    (cost_qp/t_qp NaN unless the QP is solved)."""

    s: list[float] = field(default_factory=list)
    u_eq: list[float] = field(default_factory=list)
    u_p: list[float] = field(default_factory=list)
    F_model: list[float] = field(default_factory=list)
    cost: list[float] = field(default_factory=list)
    cost_qp: list[float] = field(default_factory=list)
    violation: list[float] = field(default_factory=list)
    t_opt: list[float] = field(default_factory=list)
    t_qp: list[float] = field(default_factory=list)


class SMPC:
    """The §4.4 controller: ``reset()``, ``step(y, r, tau_a) -> u`` (closed-loop protocol).

    ``rng``: the Generator the swarm draws from (default ``default_rng(0)``); its state at
    construction is restored by :meth:`reset`, so repeated runs are identical.  Exposes
    ``fault_estimate`` (γ̂·u [V]), ``effectiveness_estimate`` (F̂), ``qp_failures`` and ``log``.
    """

    def __init__(self, plant: Any, T: float | None = None, settings: SMPCSettings | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.settings = s = settings or SMPCSettings()
        T_ = float(T if T is not None else (_TH44.T or (0.01,))[0])
        self.observer = EffectivenessObserver(plant, T_, s.filter, known_torque=s.known_torque,
                                              friction=s.friction_model)
        self.A, self.B, self.C, self.T = (self.observer.A, self.observer.B, self.observer.C,
                                          self.observer.T)
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise InputError("rng", "must be a numpy.random.Generator")
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._rng_state = self.rng.bit_generator.state
        self._qp_cache = QPCache(self._build_qp)
        self.reset()

    def qp_for(self, F_model: float) -> CondensedQP:
        """The SMPC QP with Φ built for F̂ = ``F_model`` (cached)."""
        return self._qp_cache(F_model)

    def _build_qp(self, F_model: float) -> CondensedQP:
        s = self.settings
        pred = smpc_prediction(self.A, self.B, self.C, s.G, s.K_I, F_model, s.Np, s.Nc)
        return smpc_qp(pred, s.lam, s.up_max, s.dup_max)

    def reset(self) -> None:
        """Initial state: filter prior, ψ = 0, u = u_p = 0, generator state restored."""
        self.observer.reset()
        self.rng.bit_generator.state = self._rng_state
        self.psi = 0.0
        self.u_prev = 0.0
        self.up_prev = 0.0
        self.r_prev: float | None = None
        self.d_prev: np.ndarray | None = None
        self.z_prev: np.ndarray | None = None
        self.qp_failures = 0
        self.fault_estimate: float | None = 0.0
        self.effectiveness_estimate = 1.0
        self.log = SMPCLog()

    def _solve_qp(self, qp: CondensedQP, p: np.ndarray) -> np.ndarray | None:
        t0 = time.perf_counter()
        try:
            z = solve(qp, p, self.settings.solver).z[:, 0]
        except QPError:
            self.qp_failures += 1
            z = None
        self.log.t_qp.append(time.perf_counter() - t0)
        self.log.cost_qp.append(math.nan if z is None else qp.cost(z, p))
        return z

    def _move(self, qp: CondensedQP, p: np.ndarray) -> np.ndarray:
        """ΔU_p* by the exact QP or the swarm on the penalty form (4-93)."""
        s = self.settings
        if s.optimizer == "qp":
            z = self._solve_qp(qp, p)
            self.log.t_opt.append(self.log.t_qp[-1])
            z = np.zeros(s.Nc) if z is None else z
        else:
            if s.compare_qp:
                self._solve_qp(qp, p)
            x0 = None
            if s.warm_start and self.z_prev is not None:
                x0 = np.vstack([np.append(self.z_prev[1:], 0.0), np.zeros(s.Nc)])
            t0 = time.perf_counter()
            box = np.full(s.Nc, s.dup_max)
            res = minimize(s.optimizer, penalty_objective(qp, p, s.penalty), -box, box,
                           self.rng, s.swarm, x0)
            self.log.t_opt.append(time.perf_counter() - t0)
            z = res.x
        self.log.cost.append(qp.cost(z, p))
        self.log.violation.append(max(0.0, qp.violation(z, p)))
        return z

    def step(self, y: float, r: float, tau_a_meas: float = 0.0) -> float:
        """One sample: ATSKF, surface, u_eq (4-60), predictive part, actuator clamp; u [V]."""
        s = self.settings
        st = self.observer.update(y)
        F = float(min(max(float(st.F_hat[0]), s.F_min), 1.0))
        d_hat = self.observer.disturbance(F)
        e = float(y) - float(r)
        self.psi += e
        sk = s.G * e + s.K_I * self.psi
        yd_next = r if (s.preview == "hold" or self.r_prev is None) else 2 * r - self.r_prev
        u_eq = s.eq_gain * equivalent_control(self.A, self.B, self.C, s.G, s.K_I, st.x_hat,
                                               d_hat, self.psi, sk, yd_next, F, s.reaching)
        drift = 0.0
        if s.zeta == "hold" and self.d_prev is not None:
            drift = (s.G + s.K_I) * _scalar(self.C @ (d_hat - self.d_prev))
        qp = self.qp_for(F)
        z = self._move(qp, np.array([sk, self.up_prev, drift]))
        up = float(np.clip(self.up_prev + z[0], -s.up_max, s.up_max))
        du = float(np.clip(u_eq + up - self.u_prev, -s.du_max, s.du_max))
        u = float(np.clip(self.u_prev + du, -s.u_max, s.u_max))
        if s.anti_windup:  # the stored u_p is the part of the applied u above u_eq
            up = float(np.clip(u - u_eq, -s.up_max, s.up_max))
        self.observer.commit(u, tau_a_meas)
        self.u_prev, self.up_prev, self.r_prev, self.d_prev, self.z_prev = u, up, r, d_hat, z
        self.effectiveness_estimate = float(st.F_hat[0])
        self.fault_estimate = float(st.gamma[0]) * u
        for name, v in (("s", sk), ("u_eq", u_eq), ("u_p", up), ("F_model", F)):
            getattr(self.log, name).append(float(v))
        return u

    def gap_summary(self) -> dict[str, float]:
        """Swarm vs exact QP over the run (needs ``compare_qp``): cost gaps and times [s]."""
        c, q = np.array(self.log.cost), np.array(self.log.cost_qp)
        if q.size != c.size or q.size == 0:
            return {}
        ok = np.isfinite(q)
        gap = c[ok] - q[ok]
        rel = gap / np.maximum(np.abs(q[ok]), 1e-12)
        return {"median_gap": float(np.median(gap)), "max_gap": float(np.max(gap)),
                "median_rel_gap": float(np.median(rel)), "p95_rel_gap": float(
                    np.percentile(rel, 95)), "max_violation": float(np.max(self.log.violation)),
                "t_opt_median": float(np.median(self.log.t_opt)),
                "t_qp_median": float(np.median(self.log.t_qp))}
