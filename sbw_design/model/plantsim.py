"""The continuous plant between samples: front wheel (3-10) + vehicle + friction + τ_a (3-1).

Coupled state z = [x (plant, n); β; r] (vehicle part absent when ``vehicle=None``)::

    ẋ = A x + B·u_a + E·f + Bt·(τ_a + τ_f + τ_ext) + 1·w          (3-10), (4-1)
    τ_a = −(t_p + t_m) C_αf (β + a r/V − δ_f),  δ_f = C₁ x         (3-1)

u_a (m inputs) and f (q = columns of E) are vectors; δ_f is the first output C₁ x (the
steered angle), the other outputs are measured only.  The vehicle coupling, the aligning
torque and Coulomb friction need the plant's load input B_t (τ acts there); a plant that
declares none (B_t = 0) is simulated as its own linear model: no vehicle, no τ_a, and
friction refused.
    [β̇, ṙ] = single-track model with Dugoff forces (sbw_design.model.vehicle)
    τ_f = F_c sgn(δ̇_f), δ̇_f = C A x (the rate functional; C B = 0)   (3-8), (3-9)

Inputs u_a = ρ u (applied voltage), f, w are held over each sample (ZOH).

Integration: the linear part — plant, linear bicycle (F = −2C_α α per axle) and the linear
(3-1) coupling — is propagated EXACTLY with precomputed ZOH matrices over substeps of length
h = T/m ≤ ``h_max`` (default 1 ms). The nonlinear remainders (Dugoff force minus its linear
part; tan α − α) are treated by the second-order exponential Runge-Kutta scheme ETD2RK
(exponential-Euler predictor, then a correction with the remainder varying linearly over the
substep): exact wherever the tyres are linear, second order in h otherwise. Coulomb
friction is stick-slip correct (Karnopp-type, without a smoothing band):

* slipping: τ_f = F_c sgn(δ̇_f) for the substep; if δ̇_f reaches zero or reverses within it, the
  wheel is stopped (δ̇_f projected to 0) and enters stick;
* stuck (δ̇_f = 0): the torque that keeps δ̈_f = 0 is computed; if its magnitude is ≤ F_c the
  wheel stays stuck (friction supplies exactly that torque, δ̇_f held at 0), otherwise it
  breaks away with τ_f = F_c in the opposing direction.

No chattering sign: a stuck wheel has exactly zero rate, and |τ_f| ≤ F_c always.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import expm

from sbw_design.errors import InputError
from sbw_design.model.delta import check_T
from sbw_design.model.vehicle import Vehicle, _dugoff_scalar, linear_bicycle

__all__ = ["PlantSim", "SimState", "build_plantsim"]

def _columns(m: int, q: int) -> tuple[slice, slice, int, int, int, int]:
    """Columns of the held input vector: u (m), f (q), τ, ΔF_f, ΔF_r, w."""
    k = m + q
    return slice(0, m), slice(m, k), k, k + 1, k + 2, k + 3


@dataclass(frozen=True)
class SimState:
    """Continuous state z = [x; β; r] at a sample instant and the stick flag of the friction."""

    z: np.ndarray
    stuck: bool


@dataclass(frozen=True)
class PlantSim:
    """Precomputed sampled-data simulator of one plant (+ vehicle) at period T [s].

    Build with :func:`build_plantsim`. ``step`` is a pure function of the state.
    """

    plant: Any
    vehicle: Vehicle | None
    T: float
    substeps: int
    friction: float
    aligning: bool
    Az: np.ndarray
    Gz: np.ndarray
    Phi: np.ndarray
    Gam: np.ndarray
    Gam1: np.ndarray
    c_out: np.ndarray
    c_rate: np.ndarray
    rate_gain: float
    proj: np.ndarray
    C: np.ndarray | None = None
    m: int = 1
    q: int = 1

    @property
    def n(self) -> int:
        """Number of plant states."""
        return self.plant.A.shape[0]

    @property
    def h(self) -> float:
        """Substep length [s]."""
        return self.T / self.substeps

    def initial(self, x0: Any = None, beta0: float = 0.0, r0: float = 0.0) -> SimState:
        """Initial state (default at rest); stuck if the front-wheel rate is zero."""
        n = self.n
        z = np.zeros(self.Az.shape[0])
        if x0 is not None:
            x = np.asarray(x0, dtype=float).reshape(-1)
            if x.shape != (n,) or not np.all(np.isfinite(x)):
                raise InputError("x0", f"must be {n} finite numbers, got {x0!r}")
            z[:n] = x
        if self.vehicle is not None:
            z[n], z[n + 1] = float(beta0), float(r0)
        return SimState(z=z, stuck=bool(self.friction > 0 and self.c_rate @ z == 0.0))

    def output(self, s: SimState) -> float:
        """δ_f = C₁ x [rad] (the first output)."""
        return float(self.c_out @ s.z)

    def outputs(self, s: SimState) -> np.ndarray:
        """All outputs y = C x, (p,)."""
        if self.C is None:
            return np.array([self.output(s)])
        return self.C @ s.z[: self.n]

    def rate(self, s: SimState) -> float:
        """δ̇_f = C A x [rad/s]."""
        return float(self.c_rate @ s.z)

    def vehicle_state(self, s: SimState) -> tuple[float, float]:
        """(β [rad], r [rad/s]); zeros without a vehicle."""
        if self.vehicle is None:
            return 0.0, 0.0
        return float(s.z[self.n]), float(s.z[self.n + 1])

    def aligning_torque(self, s: SimState) -> float:
        """τ_a [N·m] at the state (3-1) (0 without vehicle or with aligning off)."""
        if self.vehicle is None or not self.aligning:
            return 0.0
        veh = self.vehicle
        d = float(self.c_out @ s.z)
        beta, r = float(s.z[self.n]), float(s.z[self.n + 1])
        af = beta + veh.lf * r / veh.V - d
        if veh.aligning == "linear":
            return -veh.k_align * af
        return (veh.t_p + veh.t_m) * self._front_tyre_force(af)

    def _front_tyre_force(self, af: float) -> float:
        veh = self.vehicle
        if veh.tyre == "linear":
            return -veh.C_f * math.tan(af)
        return _dugoff_scalar(af, veh.C_f, veh.Fz_f, veh.mu)

    def _residuals(self, z: np.ndarray) -> tuple[float, float, float]:
        """(ΔF_f, ΔF_r axle force residuals [N], τ_a residual [N·m]) w.r.t. the linear part."""
        veh = self.vehicle
        n = self.n
        d = float(self.c_out @ z)
        beta, r = float(z[n]), float(z[n + 1])
        af = beta + veh.lf * r / veh.V - d
        ar = beta - veh.lr * r / veh.V
        ftyre = self._front_tyre_force(af)
        if veh.tyre == "linear":
            frear = -veh.C_r * math.tan(ar)
        else:
            frear = _dugoff_scalar(ar, veh.C_r, veh.Fz_r, veh.mu)
        dff = 2.0 * ftyre + 2.0 * veh.C_f * af
        dfr = 2.0 * frear + 2.0 * veh.C_r * ar
        dtau = 0.0
        if self.aligning and veh.aligning == "tyre":
            dtau = (veh.t_p + veh.t_m) * (ftyre + veh.C_f * af)
        return dff, dfr, dtau

    def step(self, s: SimState, u: Any, f: Any = 0.0, w: float = 0.0,
             tau_ext: float = 0.0) -> tuple[SimState, float]:
        """Advance one sample T with u (m) and f (q) [V], w [state unit/s] and τ_ext [N·m]
        held (a number for u or f is broadcast to every channel).

        Returns the new state and the mean friction torque over the sample [N·m].
        """
        z = s.z
        stuck = s.stuck
        Fc = self.friction
        veh = self.vehicle is not None
        cu, cf, _TAU, _DFF, _DFR, _W = _columns(self.m, self.q)
        wv = np.zeros(self.m + self.q + 4)
        wv[cu], wv[cf], wv[_W] = u, f, w
        tf_sum = 0.0
        for _ in range(self.substeps):
            tau = tau_ext
            if veh:
                dff, dfr, dtau = self._residuals(z)
                wv[_DFF], wv[_DFR] = dff, dfr
                tau += dtau
            tau_f = 0.0
            direction = 0.0
            if Fc > 0.0:
                v = float(self.c_rate @ z)
                if stuck or v == 0.0:
                    wv[_TAU] = tau
                    a_free = float(self.c_rate @ (self.Az @ z + self.Gz @ wv))
                    tau_hold = -a_free / self.rate_gain
                    if abs(tau_hold) <= Fc:
                        stuck, tau_f = True, tau_hold
                    else:
                        stuck = False
                        tau_f = math.copysign(Fc, tau_hold)
                        direction = math.copysign(1.0, tau_hold)
                else:
                    direction = math.copysign(1.0, v)
                    tau_f = Fc * direction
            wv[_TAU] = tau + tau_f
            zp = self.Phi @ z + self.Gam @ wv
            if veh:  # ETD2 corrector: residual varying linearly over the substep
                dff1, dfr1, dtau1 = self._residuals(zp)
                dw = np.zeros_like(wv)
                dw[_TAU] = dtau1 - (wv[_TAU] - tau_f - tau_ext)
                dw[_DFF], dw[_DFR] = dff1 - wv[_DFF], dfr1 - wv[_DFR]
                zp = zp + self.Gam1 @ dw
            z = zp
            if Fc > 0.0:
                if stuck:
                    z = z - self.proj * float(self.c_rate @ z)
                elif float(self.c_rate @ z) * direction <= 0.0:
                    stuck = True  # stopped (or reversed) inside the substep
                    z = z - self.proj * float(self.c_rate @ z)
            tf_sum += tau_f
        return SimState(z=z, stuck=stuck), tf_sum / self.substeps


def _couple_vehicle(Az: np.ndarray, Gz: np.ndarray, vehicle: Vehicle, Bt: np.ndarray,
                    c_out: np.ndarray, aligning: bool, cols: tuple[int, int]) -> None:
    """Write the linear bicycle (β, r) and its coupling to the steered angle δ_f = c_out·x
    into Az, Gz in place (thesis (3-1)): the axle-force residual columns ``cols`` drive β̇, ṙ;
    with ``aligning`` the linear τ_a = −k_a (β + l_f r/V − δ_f) enters through B_t."""
    n = Bt.shape[0]
    dff, dfr = cols
    Av, Bv = linear_bicycle(vehicle)
    Az[n:, n:] = Av
    Az[n:, :n] = np.outer(Bv[:, 0], c_out)
    mV = vehicle.m * vehicle.V
    Gz[n, dff] = Gz[n, dfr] = 1.0 / mV
    Gz[n + 1, dff] = vehicle.lf / vehicle.Iz
    Gz[n + 1, dfr] = -vehicle.lr / vehicle.Iz
    if aligning:
        ka = vehicle.k_align
        Az[:n, :n] += Bt @ (ka * c_out.reshape(1, -1))
        Az[:n, n] += -ka * Bt[:, 0]
        Az[:n, n + 1] += -ka * vehicle.lf / vehicle.V * Bt[:, 0]


def build_plantsim(plant: Any, T: float, vehicle: Vehicle | None = None, *,
                   friction: bool = True, aligning: bool = True, h_max: float = 1e-3,
                   substeps: int | None = None) -> PlantSim:
    """Precompute the simulator of ``plant`` (sbw_design.model.plant.Plant) at period T [s].

    ``vehicle=None`` drops the vehicle and τ_a; ``friction=False`` drops τ_f; ``aligning=False``
    keeps the vehicle but not τ_a. Substeps: ``substeps`` or ceil(T/h_max).  Any m inputs,
    p outputs, q fault columns; without a declared load input (B_t = 0) the vehicle is
    dropped (the plant is not coupled to it).
    """
    T = check_T(T)
    A = np.asarray(plant.A, float)
    B = np.asarray(plant.B, float)
    E = np.asarray(plant.E, float)
    Bt = np.asarray(plant.Bt, float)
    C = np.asarray(plant.C, float)
    n = A.shape[0]
    if Bt.shape != (n, 1):
        raise InputError("plant.Bt", f"the simulator needs one load-torque column, got {Bt.shape}")
    mi, q = B.shape[1], E.shape[1]
    load = bool(np.any(Bt))
    if not load:
        vehicle = None  # no declared load input: the plant is simulated as its own model
    c_out = C[0]
    c_rate = (C @ A)[0]
    if load and (np.any(np.abs(C[0] @ B) > 1e-12) or abs(float(C[0] @ Bt[:, 0])) > 1e-12):
        raise InputError("plant.C", "C·B and C·Bt must be 0 (δ̇_f = C A x is the wheel rate)")
    Fc = float(plant.friction) if friction else 0.0
    rate_gain = float(c_rate @ Bt[:, 0])
    if Fc > 0 and rate_gain == 0.0:
        raise InputError("plant.Bt", "friction needs a load-torque input that acts on δ̇_f")
    if substeps is None:
        try:
            hm = float(h_max)
        except (TypeError, ValueError):
            raise InputError("h_max", f"must be a number of seconds, got {h_max!r}") from None
        if not math.isfinite(hm) or hm <= 0:
            raise InputError("h_max", f"must be > 0 s, got {h_max!r}")
        m = max(1, math.ceil(T / hm - 1e-9))
    else:
        if not isinstance(substeps, int) or substeps < 1:
            raise InputError("substeps", f"must be an integer >= 1, got {substeps!r}")
        m = substeps
    nv = 2 if vehicle is not None else 0
    N = n + nv
    nw = mi + q + 4
    cu, cf, _TAU, _DFF, _DFR, _W = _columns(mi, q)
    Az = np.zeros((N, N))
    Gz = np.zeros((N, nw))
    Az[:n, :n] = A
    Gz[:n, cu] = B
    Gz[:n, cf] = E
    Gz[:n, _TAU] = Bt[:, 0]
    Gz[:n, _W] = 1.0
    if vehicle is not None:
        _couple_vehicle(Az, Gz, vehicle, Bt, c_out, aligning, (_DFF, _DFR))
    h = T / m
    # one block exponential gives Φ = e^{A h}, Γ = ∫₀ʰ e^{A s} ds G and
    # Γ₁ = (1/h) ∫₀ʰ e^{A (h − s)} s ds G (the ETD2 correction for a linearly varying input)
    M = np.zeros((N + 2 * nw, N + 2 * nw))
    M[:N, :N] = Az * h
    M[:N, N:N + nw] = Gz * h
    M[N:N + nw, N + nw:] = np.eye(nw) * h
    eM = expm(M)
    Phi, Gam, Gam1 = eM[:N, :N], eM[:N, N:N + nw], eM[:N, N + nw:] / h
    cz = np.zeros(N)
    cz[:n] = c_rate
    co = np.zeros(N)
    co[:n] = c_out
    proj = cz / float(cz @ cz) if np.any(cz) else cz
    return PlantSim(plant=plant, vehicle=vehicle, T=T, substeps=m, friction=Fc,
                    aligning=bool(aligning), Az=Az, Gz=Gz, Phi=Phi, Gam=Gam, Gam1=Gam1, c_out=co,
                    c_rate=cz, rate_gain=rate_gain, proj=proj, C=C, m=mi, q=q)
