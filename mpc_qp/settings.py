"""The MPC settings: one frozen dataclass, validated once, read by every QP builder.

The condensed builders (:mod:`mpc_qp.condensed`, :mod:`mpc_qp.minimax`), the controllers, the
simulation, the code generator and the command line all take an :class:`MPCSettings`; nothing
else validates horizons, weights or limits.

Thesis values (§5.3/§5.4): Ny = 20, Nu = 4, λ = 1, |u| ≤ 2.5 V, |Δu| ≤ 0.2 V per sample. Limits
are in the input's units; ``u_min``/``du_min`` default to −``u_max``/−``du_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .exceptions import SettingsError

__all__ = ["MPCSettings", "MAX_HORIZON"]

#: Largest prediction horizon accepted: the condensed prediction holds (Ny+1)×Ny dense matrices,
#: so Ny = 2000 is about 32 MB per matrix; any horizon a sampled steering loop uses is far below.
MAX_HORIZON = 2000
#: largest weight λ and limit accepted: the condensed Hessian holds λ·DᵀD next to O(1) output
#: terms, and λ near 1e308 overflows it (any meaningful weight or voltage is far below)
MAX_MAGNITUDE = 1e12


def _integer(value: Any, name: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value:
        raise SettingsError(name, f"must be an integer, got {value!r}")
    v = int(value)
    if not lo <= v <= hi:
        raise SettingsError(name, f"must satisfy {lo} <= {name} <= {hi}, got {v}")
    return v


def _real(value: Any, name: str, *, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SettingsError(name, f"must be a finite number, got {value!r}")
    v = float(value)
    if (v <= 0) if positive else (v < 0):
        raise SettingsError(name, f"must be {'> 0' if positive else '>= 0'}, got {v:g}")
    if v > MAX_MAGNITUDE:
        raise SettingsError(name, f"must be <= {MAX_MAGNITUDE:g}, got {v:g}")
    return v


@dataclass(frozen=True)
class MPCSettings:
    """Horizons, weight and limits of the condensed MPC.

    Ny: prediction horizon (samples, 2 … :data:`MAX_HORIZON`); Nu: control horizon, Nu + 1 free
    input samples, held after t_{k+Nu} (0 ≤ Nu ≤ Ny − 1); lam: weight λ ≥ 0 on Δu² (5-26);
    u_max, du_max > 0: limits on |u| and |Δu| per sample (input units); u_min, du_min: lower
    limits (None: the negatives); y_max: optional |y| limit on the predicted outputs (None: no
    output constraint; the thesis QP has none).
    """

    Ny: int = 20
    Nu: int = 4
    lam: float = 1.0
    u_max: float = 2.5
    du_max: float = 0.2
    u_min: float | None = None
    du_min: float | None = None
    y_max: float | None = None

    def __post_init__(self) -> None:
        ny = _integer(self.Ny, "Ny", 2, MAX_HORIZON)
        object.__setattr__(self, "Ny", ny)
        object.__setattr__(self, "Nu", _integer(self.Nu, "Nu", 0, ny - 1))
        object.__setattr__(self, "lam", _real(self.lam, "lam", positive=False))
        for name in ("u_max", "du_max"):
            object.__setattr__(self, name, _real(getattr(self, name), name, positive=True))
        for name, upper in (("u_min", self.u_max), ("du_min", self.du_max)):
            v = getattr(self, name)
            if v is None:
                object.__setattr__(self, name, -upper)
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise SettingsError(name, f"must be a finite number, got {v!r}")
            if not v < upper:
                raise SettingsError(name, f"must be below {name.replace('min', 'max')} = "
                                          f"{upper:g}, got {v:g}")
            object.__setattr__(self, name, float(v))
        if self.y_max is not None:
            object.__setattr__(self, "y_max", _real(self.y_max, "y_max", positive=True))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (JSON-able)."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MPCSettings:
        """Inverse of :meth:`to_dict`; unknown keys raise :class:`SettingsError`."""
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise SettingsError(sorted(unknown)[0], "unknown MPC setting (known: "
                                f"{', '.join(cls.__dataclass_fields__)})")
        return cls(**data)
