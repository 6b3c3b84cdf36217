"""Vehicle model that supplies β and r to the self-aligning torque (3-1).

The thesis simulates an "eight-degree-of-freedom model + Dugoff tyre" it only cites ([52],
thesis lines 3767-3771, 5021-5025, 6400-6404); its parameters are never given. The default here
is the 2-DOF single-track ("bicycle") model with Dugoff lateral forces, constant longitudinal
speed V and zero longitudinal slip::

    m V (β̇ + r) = F_yf + F_yr                    lateral force balance
    I_z ṙ       = l_f F_yf − l_r F_yr             yaw moment balance
    α_f = β + l_f r / V − δ_f,   α_r = β − l_r r / V          slip angles (sign of (3-1))
    F_y,axle = 2 · F_Dugoff(α, C_α, F_z,tyre, μ)               two tyres per axle

Dugoff (zero longitudinal slip): F = −C_α tan α · g(λ), λ = μ F_z / (2 C_α |tan α|),
g = λ(2 − λ) if λ < 1 else 1 (linear below saturation, μ F_z at full sliding).

Self-aligning torque (3-1) at the (one, rig) road wheel, N·m::

    τ_a = −(t_p + t_m) · C_αf · (β + a r / V − δ_f)

with C_αf the cornering stiffness of ONE front tyre (the identified plant (3-10) is the
quarter-car rig of Ch. 3: one road wheel, J = 2.55 kg·m²). ``aligning="tyre"`` replaces the
linear C_αf·α_f by the Dugoff force of that tyre (identical below saturation; saturates with
the force). Parameter values and their sources: :data:`PASSENGER_CAR_SOURCES`, docs/simulation.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from sbw_design.errors import InputError

__all__ = [
    "Vehicle",
    "PASSENGER_CAR_SOURCES",
    "passenger_car",
    "dugoff_force",
    "slip_angles",
    "aligning_torque",
    "axle_forces",
    "bicycle_derivative",
    "linear_bicycle",
]

#: Where each default value comes from (also in docs/simulation.md).
PASSENGER_CAR_SOURCES: dict[str, str] = {
    "m": "1573 kg: R. Rajamani, Vehicle Dynamics and Control (Springer), Ch. 3 lateral-model "
         "example vehicle (as reproduced in widely used course code citing 'Ch. 3, p. 52'; "
         "not checked against the book itself)",
    "Iz": "2873 kg·m²: same source as m",
    "lf": "1.10 m: same source as m (CG to front axle, the 'a' of (3-1))",
    "lr": "1.58 m: same source as m",
    "C_f": "80 000 N/rad per front tyre: same source as m (the model uses 2·C_f per axle)",
    "C_r": "80 000 N/rad per rear tyre: same source as m",
    "mu": "0.9: typical dry-asphalt friction coefficient (range 0.8-1.0); assumed",
    "t_p": "0.030 m: assumed typical pneumatic trail at small slip (≈ 1/6 of a 0.15-0.20 m "
           "contact patch; usual range 0.02-0.05 m); the thesis treats it as constant",
    "t_m": "0.015 m: assumed typical caster (mechanical) trail (usual range 0.01-0.03 m)",
    "V": "20 m/s (thesis Ch. 4, §5.3, §5.4) or 12 m/s (§5.5)",
    "g": "9.81 m/s²",
}


@dataclass(frozen=True)
class Vehicle:
    """Single-track vehicle with Dugoff tyres; SI units, per-tyre cornering stiffness.

    ``tyre``: "dugoff" (default) or "linear" (F = −C_α α). ``aligning``: "linear" = (3-1) as
    printed (default), "tyre" = (t_p + t_m)·F_yf of one Dugoff tyre.
    """

    V: float = 20.0
    m: float = 1573.0
    Iz: float = 2873.0
    lf: float = 1.10
    lr: float = 1.58
    C_f: float = 80000.0
    C_r: float = 80000.0
    mu: float = 0.9
    t_p: float = 0.030
    t_m: float = 0.015
    g: float = 9.81
    tyre: str = "dugoff"
    aligning: str = "linear"

    def __post_init__(self) -> None:
        for name in ("V", "m", "Iz", "lf", "lr", "C_f", "C_r", "mu", "g"):
            val = getattr(self, name)
            if not isinstance(val, int | float) or not math.isfinite(val) or val <= 0:
                raise InputError(f"vehicle.{name}", f"must be a finite number > 0, got {val!r}")
        for name in ("t_p", "t_m"):
            val = getattr(self, name)
            if not isinstance(val, int | float) or not math.isfinite(val) or val < 0:
                raise InputError(f"vehicle.{name}", f"must be a finite number >= 0, got {val!r}")
        if self.tyre not in ("dugoff", "linear"):
            raise InputError("vehicle.tyre", f"must be 'dugoff' or 'linear', got {self.tyre!r}")
        if self.aligning not in ("linear", "tyre"):
            raise InputError("vehicle.aligning",
                             f"must be 'linear' ((3-1)) or 'tyre', got {self.aligning!r}")

    @property
    def L(self) -> float:
        """Wheelbase [m]."""
        return self.lf + self.lr

    @property
    def Fz_f(self) -> float:
        """Static vertical load of one front tyre [N]."""
        return self.m * self.g * self.lr / self.L / 2.0

    @property
    def Fz_r(self) -> float:
        """Static vertical load of one rear tyre [N]."""
        return self.m * self.g * self.lf / self.L / 2.0

    @property
    def k_align(self) -> float:
        """Aligning stiffness (t_p + t_m)·C_αf of (3-1) [N·m/rad]."""
        return (self.t_p + self.t_m) * self.C_f

    @property
    def understeer_gradient(self) -> float:
        """K_us = m_f/(2C_f) − m_r/(2C_r) [rad/(m/s²)] (> 0: understeer)."""
        return self.m / self.L * (self.lr / (2 * self.C_f) - self.lf / (2 * self.C_r))

    def with_speed(self, V: float) -> Vehicle:
        """Same vehicle at another longitudinal speed [m/s]."""
        return replace(self, V=float(V))

    def to_dict(self) -> dict[str, Any]:
        """Parameters as a JSON-able dict."""
        return {k: getattr(self, k) for k in ("V", "m", "Iz", "lf", "lr", "C_f", "C_r", "mu",
                                               "t_p", "t_m", "g", "tyre", "aligning")}


def passenger_car(V: float = 20.0, **overrides: Any) -> Vehicle:
    """The documented default passenger car (:data:`PASSENGER_CAR_SOURCES`) at speed V [m/s]."""
    return Vehicle(V=V, **overrides)


def dugoff_force(alpha: Any, C_alpha: float, Fz: float, mu: float) -> Any:
    """Dugoff lateral force of one tyre at zero longitudinal slip [N] (vectorised in α [rad]).

    F = −C_α tan α · g(λ), λ = μ F_z / (2 C_α |tan α|), g = λ(2−λ) for λ < 1, else 1.
    """
    a = np.asarray(alpha, dtype=float)
    ta = np.tan(a)
    abs_ta = np.abs(ta)
    with np.errstate(divide="ignore"):
        lam = np.where(abs_ta > 0, mu * Fz / (2.0 * C_alpha * np.maximum(abs_ta, 1e-300)), np.inf)
    gain = np.where(lam < 1.0, lam * (2.0 - lam), 1.0)
    out = -C_alpha * ta * gain
    return float(out) if out.ndim == 0 else out


def _dugoff_scalar(alpha: float, C_alpha: float, Fz: float, mu: float) -> float:
    ta = math.tan(alpha)
    if ta == 0.0:
        return 0.0
    lam = mu * Fz / (2.0 * C_alpha * abs(ta))
    return -C_alpha * ta * (lam * (2.0 - lam) if lam < 1.0 else 1.0)


def slip_angles(beta: Any, r: Any, delta_f: Any, veh: Vehicle) -> tuple[Any, Any]:
    """Front and rear slip angles α_f = β + l_f r/V − δ_f, α_r = β − l_r r/V [rad]."""
    return beta + veh.lf * r / veh.V - delta_f, beta - veh.lr * r / veh.V


def aligning_torque(beta: Any, r: Any, delta_f: Any, veh: Vehicle) -> Any:
    """Self-aligning torque at the road wheel [N·m], thesis (3-1) (or the tyre variant)."""
    af, _ = slip_angles(beta, r, delta_f, veh)
    if veh.aligning == "linear":
        return -veh.k_align * af
    return (veh.t_p + veh.t_m) * _front_force_tyre(af, veh)


def _front_force_tyre(af: Any, veh: Vehicle) -> Any:
    if veh.tyre == "linear":
        return -veh.C_f * np.tan(af) if isinstance(af, np.ndarray) else -veh.C_f * math.tan(af)
    return dugoff_force(af, veh.C_f, veh.Fz_f, veh.mu)


def axle_forces(beta: float, r: float, delta_f: float, veh: Vehicle) -> tuple[float, float]:
    """(F_yf, F_yr) axle lateral forces [N] (two tyres each) for scalar states."""
    af = beta + veh.lf * r / veh.V - delta_f
    ar = beta - veh.lr * r / veh.V
    if veh.tyre == "linear":
        return -2.0 * veh.C_f * math.tan(af), -2.0 * veh.C_r * math.tan(ar)
    return (2.0 * _dugoff_scalar(af, veh.C_f, veh.Fz_f, veh.mu),
            2.0 * _dugoff_scalar(ar, veh.C_r, veh.Fz_r, veh.mu))


def bicycle_derivative(beta: float, r: float, delta_f: float, veh: Vehicle) -> tuple[float, float]:
    """(β̇, ṙ) of the single-track model [rad/s, rad/s²] (reference implementation)."""
    Ff, Fr = axle_forces(beta, r, delta_f, veh)
    return (Ff + Fr) / (veh.m * veh.V) - r, (veh.lf * Ff - veh.lr * Fr) / veh.Iz


def linear_bicycle(veh: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Linear single-track model d[β, r]/dt = A_v [β, r] + B_v δ_f (F = −2 C_α α per axle)."""
    m, V, Iz, lf, lr = veh.m, veh.V, veh.Iz, veh.lf, veh.lr
    cf, cr = 2.0 * veh.C_f, 2.0 * veh.C_r
    A = np.array([
        [-(cf + cr) / (m * V), -1.0 - (cf * lf - cr * lr) / (m * V * V)],
        [-(cf * lf - cr * lr) / Iz, -(cf * lf * lf + cr * lr * lr) / (Iz * V)],
    ])
    B = np.array([[cf / (m * V)], [cf * lf / Iz]])
    return A, B
