"""Driver and steering-wheel subsystem: the front-wheel reference of the thesis scenarios.

Thesis Fig. 5-1 / §4.3.4.1 / §5.3.3 / §5.4.4: driver torque τ_d → steering-wheel subsystem with
a PD-regulated feedback motor (K_p = 3.6, K_d = 1.5) → steering-wheel angle → (steering ratio)
→ desired front-wheel angle. The thesis does not give the steering-wheel model, its inertia,
damping or the ratio. Our model (documented in docs/simulation.md)::

    J_sw θ̈ + b_sw θ̇ = τ_d(t) − (k_p θ + k_d θ̇),     δ_ref = θ / G_s

with τ_d = A sin(ω t + φ) [N·m] (default 16 sin t), θ the hand-wheel angle [rad]. The feedback
motor's PD law acts as the centring spring/damper felt by the driver; road-feel feedback of
τ_a to the hand wheel is not modelled (so the reference is the same for every controller).
The linear ODE is solved exactly (particular sinusoidal solution + matrix exponential).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import expm

from sbw_design.errors import InputError

__all__ = [
    "SteeringWheel",
    "Driver",
    "ConstantReference",
    "STEERING_WHEEL_SOURCES",
    "steering_ratio_for",
    "driver_for_section",
]

STEERING_WHEEL_SOURCES: dict[str, str] = {
    "J_sw": "0.04 kg·m²: assumed typical steering-wheel + column inertia (range 0.03-0.06)",
    "b_sw": "0.2 N·m·s/rad: assumed column viscous damping (range 0.1-0.5)",
    "k_p": "3.6 N·m/rad: thesis §4.3.4.1, §5.3.3(a), §5.4.4(d) (unit not printed; assumed)",
    "k_d": "1.5 N·m·s/rad: same source as k_p",
    "ratio": "hand-wheel-to-road-wheel ratio G_s: chosen per speed so that the fault-free "
             "scenario is physically sensible (docs/simulation.md §3); not in the thesis",
}


def _pos(value: Any, field: str, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(field, f"must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise InputError(field, f"must be a finite number {'>=' if allow_zero else '>'} 0, "
                                f"got {value!r}")
    return v


@dataclass(frozen=True)
class SteeringWheel:
    """Hand-wheel dynamics with the PD feedback motor; ``ratio`` G_s [rad hand / rad road]."""

    J_sw: float = 0.04
    b_sw: float = 0.2
    k_p: float = 3.6
    k_d: float = 1.5
    ratio: float = 120.0

    def __post_init__(self) -> None:
        _pos(self.J_sw, "steering_wheel.J_sw")
        _pos(self.b_sw, "steering_wheel.b_sw", allow_zero=True)
        _pos(self.k_p, "steering_wheel.k_p")
        _pos(self.k_d, "steering_wheel.k_d", allow_zero=True)
        _pos(self.ratio, "steering_wheel.ratio")

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """d[θ, θ̇]/dt = A s + b τ_d."""
        A = np.array([[0.0, 1.0], [-self.k_p / self.J_sw, -(self.b_sw + self.k_d) / self.J_sw]])
        return A, np.array([[0.0], [1.0 / self.J_sw]])


@dataclass(frozen=True)
class Driver:
    """Sinusoidal driver torque τ_d = amplitude·sin(omega t + phase) [N·m] on a steering wheel.

    :meth:`reference` is the desired front-wheel angle δ_ref(t) = θ(t)/G_s [rad], θ(0) = θ̇(0) = 0.
    """

    amplitude: float = 16.0
    omega: float = 1.0
    phase: float = 0.0
    wheel: SteeringWheel = SteeringWheel()

    def __post_init__(self) -> None:
        try:
            a = float(self.amplitude)
        except (TypeError, ValueError):
            raise InputError("driver.amplitude", f"must be a number, got {self.amplitude!r}") \
                from None
        if not math.isfinite(a):
            raise InputError("driver.amplitude", "must be finite")
        _pos(self.omega, "driver.omega", allow_zero=True)

    def torque(self, t: Any) -> np.ndarray:
        """Driver torque τ_d(t) [N·m]."""
        return self.amplitude * np.sin(self.omega * np.asarray(t, float) + self.phase)

    def hand_wheel(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """Exact (θ(t), θ̇(t)) [rad, rad/s] for zero initial state (vectorised over t ≥ 0)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        A, b = self.wheel.matrices()
        # particular solution of ṡ = A s + b·Im(a e^{j(ωt+φ)}): s_p = Im(X e^{jωt})
        X = np.linalg.solve(1j * self.omega * np.eye(2) - A, b[:, 0]) \
            * self.amplitude * np.exp(1j * self.phase)
        sp = np.imag(X[:, None] * np.exp(1j * self.omega * t)[None, :])
        s0 = -np.imag(X)  # s(0) − s_p(0) with s(0) = 0
        lam, V = np.linalg.eig(A)
        if abs(lam[0] - lam[1]) > 1e-9 * max(1.0, abs(lam[0])) and np.linalg.cond(V) < 1e8:
            c = np.linalg.solve(V, s0.astype(complex))
            hom = np.real(V @ (c[:, None] * np.exp(np.outer(lam, t))))
        else:  # (near-)repeated eigenvalues: matrix exponential per time point
            hom = np.column_stack([expm(A * tk) @ s0 for tk in t])
        s = sp + hom
        return s[0], s[1]

    def reference(self, t: Any) -> np.ndarray:
        """Desired front-wheel angle δ_ref(t) = θ(t)/G_s [rad]."""
        return self.hand_wheel(t)[0] / self.wheel.ratio

    def describe(self) -> dict[str, Any]:
        """Settings as a JSON-able dict."""
        w = self.wheel
        return {"kind": "driver", "tau_d": f"{self.amplitude} sin({self.omega} t + {self.phase})",
                "J_sw": w.J_sw, "b_sw": w.b_sw, "k_p": w.k_p, "k_d": w.k_d, "ratio": w.ratio}


@dataclass(frozen=True)
class ConstantReference:
    """A constant front-wheel reference r(t) = value [rad] (thesis §5.5.3 scenario 2: r = 0.2)."""

    value: float = 0.2

    def reference(self, t: Any) -> np.ndarray:
        """r(t) [rad]."""
        return np.full(np.shape(np.atleast_1d(t)), float(self.value))

    def torque(self, t: Any) -> np.ndarray:
        """No driver torque (the reference is given directly)."""
        return np.zeros(np.shape(np.atleast_1d(t)))

    def hand_wheel(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """Not modelled: NaN."""
        n = np.shape(np.atleast_1d(t))
        return np.full(n, np.nan), np.full(n, np.nan)

    def describe(self) -> dict[str, Any]:
        """Settings as a JSON-able dict."""
        return {"kind": "constant", "value": self.value}


def steering_ratio_for(V: float) -> float:
    """Default ratio G_s(V) [-]: 120 at V ≥ 20 m/s, 16 (a conventional ratio) at V ≤ 12 m/s.

    Why (docs/simulation.md §3): with τ_d = 16 sin t and the k_p = 3.6 feedback motor the hand
    wheel swings ±4.1 rad (±233°). A conventional 16:1 ratio would ask the front wheel for
    ±0.26 rad at 20 m/s: the tyres saturate (a_y ≈ μ g) and (3-1) asks ~1800 N·m, i.e. ~21 V
    of the ±2.5 V actuator. G_s = 120 (a software ratio, which SbW allows) gives ±0.034 rad,
    a_y ≤ 4 m/s² (linear tyre range) and |u| ≈ 1 V fault-free. At 12 m/s with τ_d = 1.6 sin t
    (§5.5) 16:1 already gives ±0.025 rad, a_y ≈ 1.2 m/s². Linear in between.
    """
    V = _pos(V, "V")
    if V >= 20.0:
        return 120.0
    if V <= 12.0:
        return 16.0
    return 16.0 + (V - 12.0) / 8.0 * (120.0 - 16.0)


def driver_for_section(section: str, V: float | None = None, amplitude: float | None = None
                       ) -> Driver:
    """The thesis driver of a section: 16 sin t (Ch. 4, 5.3, 5.4) or 1.6 sin t (5.5)."""
    sec = str(section)
    if sec.startswith("5.5"):
        amp, speed = 1.6, 12.0
    else:
        amp, speed = 16.0, 20.0
    if amplitude is not None:
        amp = amplitude
    if V is not None:
        speed = V
    return Driver(amplitude=amp, wheel=SteeringWheel(ratio=steering_ratio_for(speed)))
