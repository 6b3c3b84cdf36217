"""FDI-based reconfigurable constrained MPC (thesis §4.3.2…§4.3.4, (4-28)…(4-50)).

Per sample t_k (closed-loop protocol of :mod:`sbw_design.sim.closedloop`)::

    ATSKF update with y(k), u(k−1), τ_a(k−1)           → x̂(k|k), γ̂(k|k), h(k), alarm
    F̂ = clip(1 + γ̂, F_min, 1) once the alarm is raised, else 1        (§4.3.3, (4-46)/(4-47))
    d̂(k) = x̂(k|k) − A x̂(k−1|k−1) − B F̂ u(k−1)                        ((4-8); (4-62) with F̂)
    u(k) = first move of the Chapter 4 QP with B → B·F̂ (Ω of (4-48))   (mpc_qp.chapter4)

solved by a real QP solver (the printed closed form (4-42) inverts a singular matrix, erratum
E4-04).  ``reconfigure=False`` gives the thesis's comparator, "conventional MPC without FDI":
the same MPC on the nominal model with a plain Kalman filter (γ̂ ≡ 0) and d̂ of (4-8).

Units: y, r in rad; τ_a in N·m; u in V (|u| ≤ 5 V, |Δu| ≤ 0.2 V per sample, §4.3.4.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mpc_qp.chapter4 import chapter4_mpc, pack_p4
from mpc_qp.condensed import CondensedQP
from mpc_qp.exceptions import QPError
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import solve
from sbw_design.control.ch4.atskf import ATSKFSettings, EffectivenessObserver
from sbw_design.control.ch4.qp_cache import QPCache
from sbw_design.errors import InputError
from sbw_design.thesis.load import settings as thesis_settings

__all__ = ["FDIMPCSettings", "FDIMPC", "conventional_settings", "DEFAULT_FILTER", "FDI_FILTERS"]

#: where the filter runs: atskf.py, or the ATSKF controller program (docs/chapter4.md §8)
FDI_FILTERS = ("python", "program")

_TH = thesis_settings("4.3")  # printed limits of §4.3.4.1 (u, Δu, δ_f)

#: The ATSKF tuning used by the Chapter 4 controllers (our assumption; the thesis gives none):
#: noise levels for the noise-free sbw2 simulation at T = 0.01 s, window L = 20 samples
#: (0.2 s) and threshold ε = 5 (docs/chapter4.md §6).
DEFAULT_FILTER = ATSKFSettings(Q_x=(1e-6, 1e-9), R=1e-8, P_x0=1e-6, P_gamma0=0.01,
                               alpha_min=1e-3, alpha_max=0.05, window=20, threshold=5.0)


@dataclass(frozen=True)
class FDIMPCSettings:
    """Settings of the §4.3 controller (T, Np, Nc, λ are not printed: Chapter 5's values).

    ``mpc``: Np = Ny = 20, Nc = Nu + 1 = 4, λ = 1, ``u_max``/``du_max`` [V] from §4.3.4.1
    (``y_max`` [rad] optional output rows: the printed |δ_f| ≤ 45° limit is in the thesis
    text, not in its M); ``reconfigure`` switches the FDI
    on; ``gate_on_alarm`` reconfigures only after the hypothesis test alarms (§4.3.3; False:
    from the first sample); ``F_min`` lower clip of F̂ in the model (γ ∈ [−1, 0]);
    ``known_torque`` feeds the measured τ_a to the filter and, with ``friction_model``, the
    plant's Coulomb friction (3-8) estimated by :func:`coulomb_friction_estimate` (stick below
    ``v_stick`` [rad/s]); ``solver`` a mpc_qp solver name.  ``fdi``: "python" (atskf.py) or
    "program": γ̂, x̂, h and the alarm from the ATSKF controller program
    (:class:`~sbw_design.control.ch4.atskf_loop.ProgramATSKF`; float64, or the bit-true
    evaluator of ``fdi_target`` with the signal ranges ``fdi_ranges``).
    """

    mpc: MPCSettings = MPCSettings(Ny=20, Nu=3, lam=1.0, u_max=float(_TH.u_max or 5.0),
                                   du_max=float(_TH.du_max or 0.2))
    reconfigure: bool = True
    gate_on_alarm: bool = True
    F_min: float = 0.05
    known_torque: bool = True
    friction_model: bool = True
    v_stick: float = 1e-3
    use_disturbance: bool = True
    filter: ATSKFSettings = field(default_factory=lambda: DEFAULT_FILTER)
    solver: str = "daqp"
    fdi: str = "python"
    fdi_target: str | None = None
    fdi_ranges: Any = None

    def __post_init__(self) -> None:
        if not 0.0 < self.F_min <= 1.0:
            raise InputError("F_min", f"must be in (0, 1], got {self.F_min}")
        if self.fdi not in FDI_FILTERS:
            raise InputError("fdi", f"must be one of {', '.join(FDI_FILTERS)}, got {self.fdi!r}")
        if self.fdi_target is not None and self.fdi != "program":
            raise InputError("fdi_target", "a fixed-point target needs fdi='program'")


def conventional_settings(s: FDIMPCSettings | None = None) -> FDIMPCSettings:
    """The comparator: no reconfiguration, plain Kalman filter (γ̂ ≡ 0), d̂ of (4-8)."""
    base = s or FDIMPCSettings()
    return replace(base, reconfigure=False, filter=replace(base.filter, estimate_bias=False))


@dataclass
class _Log:
    """Per-sample records of one run: γ̂, the F̂ used by the model, h(k) of input 0, alarm."""

    gamma: list[float] = field(default_factory=list)
    F_model: list[float] = field(default_factory=list)
    h: list[float] = field(default_factory=list)
    alarm: list[bool] = field(default_factory=list)


class FDIMPC:
    """The §4.3 controller: ``reset()``, ``step(y, r, tau_a) -> u`` (closed-loop protocol).

    Exposes ``fault_estimate`` (γ̂·u [V], the additive equivalent the simulator records),
    ``effectiveness_estimate`` (F̂), ``alarm``, ``qp_failures`` and ``log`` (per sample).
    """

    def __init__(self, plant: Any, T: float = 0.01, settings: FDIMPCSettings | None = None
                 ) -> None:
        self.settings = s = settings or FDIMPCSettings()
        self.observer = EffectivenessObserver(plant, T, s.filter, known_torque=s.known_torque,
                                              friction=s.friction_model, v_stick=s.v_stick,
                                              make_filter=self._program_filter())
        self.A, self.B, self.C, self.T = (self.observer.A, self.observer.B, self.observer.C,
                                          self.observer.T)
        self._qp_cache = QPCache(self._build_qp)
        self.reset()

    def _program_filter(self) -> Any:
        """None (atskf.py) or model → the program filter (``settings.fdi == "program"``)."""
        s = self.settings
        if s.fdi == "python":
            return None
        from sbw_design.control.ch4.atskf_loop import ProgramATSKF

        return lambda model: ProgramATSKF(model, s.filter, u_max=s.mpc.u_max,
                                          target=s.fdi_target, ranges=s.fdi_ranges)

    def qp_for(self, F_model: float) -> CondensedQP:
        """The Chapter 4 QP on the model with B → B·F̂ (cached by F̂)."""
        return self._qp_cache(F_model)

    def _build_qp(self, F_model: float) -> CondensedQP:
        return chapter4_mpc(self.A, self.B * F_model, self.C, self.settings.mpc, T=self.T)

    def reset(self) -> None:
        """Back to the initial state (filter prior, u_prev = 0, empty log)."""
        self.observer.reset()
        self.u_prev = 0.0
        self.qp_failures = 0
        self.fault_estimate = 0.0 if self.settings.reconfigure else None
        self.effectiveness_estimate = 1.0
        self.alarm = False
        self.log = _Log()

    def _model_effectiveness(self, F_hat: float, alarm: bool) -> float:
        s = self.settings
        if not s.reconfigure or (s.gate_on_alarm and not alarm):
            return 1.0
        return float(min(max(F_hat, s.F_min), 1.0))

    def step(self, y: float, r: float, tau_a_meas: float = 0.0) -> float:
        """One sample: filter, reconfigure, solve; returns u(k) [V]."""
        st = self.observer.update(y)
        F_model = self._model_effectiveness(float(st.F_hat[0]), st.alarm)
        d_hat = (self.observer.disturbance(F_model) if self.settings.use_disturbance
                 else np.zeros(self.A.shape[0]))
        qp = self.qp_for(F_model)
        u = self.u_prev
        try:
            u = solve(qp, pack_p4(qp, st.x_hat, self.u_prev, d_hat, r), self.settings.solver).u
        except QPError:
            self.qp_failures += 1
        self.u_prev = float(u)
        self.observer.commit(self.u_prev, tau_a_meas)
        self.alarm = st.alarm
        self.effectiveness_estimate = float(st.F_hat[0])
        if self.settings.reconfigure:
            self.fault_estimate = float(st.gamma[0]) * self.u_prev
        self.log.gamma.append(float(st.gamma[0]))
        self.log.F_model.append(F_model)
        self.log.h.append(float(st.h[0]))
        self.log.alarm.append(st.alarm)
        return self.u_prev

    @property
    def alarm_time(self) -> float:
        """Time [s] of the first alarm sample of the run (inf if none)."""
        k = next((i for i, a in enumerate(self.log.alarm) if a), None)
        return math.inf if k is None else k * self.T
