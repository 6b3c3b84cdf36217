"""The MPC settings: one frozen dataclass, validated once, read by every QP builder.

The condensed builders (:mod:`mpc_qp.condensed`, :mod:`mpc_qp.minimax`), the controllers, the
simulation, the code generator and the command line all take an :class:`MPCSettings`; nothing
else validates horizons, weights or limits.

Thesis values (§5.3/§5.4): Ny = 20, Nu = 4, λ = 1, |u| ≤ 2.5 V, |Δu| ≤ 0.2 V per sample. Limits
are in the input's units; ``u_min``/``du_min`` default to −``u_max``/−``du_max``.  For a plant
with m > 1 inputs each input limit may be one number (every input) or a tuple of m numbers (one
per input, in the order of the plant's input columns); ``y_max`` likewise per output.
:meth:`MPCSettings.vector` broadcasts a limit to the plant's size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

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


Limit = float | tuple[float, ...]


def _limit(value: Any, name: str, *, positive: bool) -> Limit:
    """One limit: a number, or a non-empty sequence of numbers (one per input/output)."""
    if isinstance(value, list | tuple | np.ndarray):
        vals = tuple(_real(v, f"{name}[{i}]", positive=positive)
                     for i, v in enumerate(np.asarray(value, dtype=object).reshape(-1)))
        if not vals:
            raise SettingsError(name, "must not be empty")
        return vals[0] if len(vals) == 1 else vals
    return _real(value, name, positive=positive)


def _lower(value: Any, upper: Limit, name: str) -> Limit:
    """A lower limit (None: −upper), below the upper limit entry by entry."""
    if value is None:
        return tuple(-u for u in upper) if isinstance(upper, tuple) else -upper
    seq = isinstance(value, list | tuple | np.ndarray)
    vals = np.asarray(value, dtype=object).reshape(-1) if seq else [value]
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) \
                or not math.isfinite(v):
            raise SettingsError(name, f"must be a finite number, got {v!r}")
        out.append(float(v))
    up = np.broadcast_to(np.asarray(upper, dtype=float), (len(out),)) \
        if not isinstance(upper, tuple) or len(upper) == len(out) else None
    if up is None and len(out) != 1:
        raise SettingsError(name, f"has {len(out)} entries, {name.replace('min', 'max')} has "
                                  f"{len(upper)}")
    lo = np.asarray(out)
    if not np.all(lo < (np.asarray(upper, dtype=float) if up is None else up)):
        raise SettingsError(name, f"must be below {name.replace('min', 'max')} = {upper}, "
                                  f"got {value}")
    return out[0] if len(out) == 1 else tuple(out)


@dataclass(frozen=True)
class MPCSettings:
    """Horizons, weight and limits of the condensed MPC.

    Ny: prediction horizon (samples, 2 … :data:`MAX_HORIZON`); Nu: control horizon, Nu + 1 free
    input samples, held after t_{k+Nu} (0 ≤ Nu ≤ Ny − 1); lam: weight λ ≥ 0 on Δu² (5-26);
    u_max, du_max > 0: limits on |u| and |Δu| per sample (input units); u_min, du_min: lower
    limits (None: the negatives); y_max: optional |y| limit on the predicted outputs (None: no
    output constraint; the thesis QP has none).  Each limit is a number or, for m > 1 inputs
    (p > 1 outputs for ``y_max``), a tuple with one entry per channel.
    """

    Ny: int = 20
    Nu: int = 4
    lam: float = 1.0
    u_max: Limit = 2.5
    du_max: Limit = 0.2
    u_min: Limit | None = None
    du_min: Limit | None = None
    y_max: Limit | None = None

    def __post_init__(self) -> None:
        ny = _integer(self.Ny, "Ny", 2, MAX_HORIZON)
        object.__setattr__(self, "Ny", ny)
        object.__setattr__(self, "Nu", _integer(self.Nu, "Nu", 0, ny - 1))
        object.__setattr__(self, "lam", _real(self.lam, "lam", positive=False))
        for name in ("u_max", "du_max"):
            object.__setattr__(self, name, _limit(getattr(self, name), name, positive=True))
        for name, upper in (("u_min", self.u_max), ("du_min", self.du_max)):
            object.__setattr__(self, name, _lower(getattr(self, name), upper, name))
        if self.y_max is not None:
            object.__setattr__(self, "y_max", _limit(self.y_max, "y_max", positive=True))

    def vector(self, name: str, size: int) -> np.ndarray:
        """Limit ``name`` as a (size,) float array: a number is broadcast, a tuple must have
        ``size`` entries (SettingsError otherwise).  ``y_max`` = None gives +inf."""
        v = getattr(self, name)
        if v is None:
            return np.full(size, np.inf)
        arr = np.asarray(v, dtype=float).reshape(-1)
        if arr.size == 1:
            return np.full(size, arr[0])
        if arr.size != size:
            raise SettingsError(name, f"has {arr.size} entries, the plant has {size} "
                                      f"{'outputs' if name == 'y_max' else 'inputs'}")
        return arr.copy()

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (JSON-able)."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in ((k, getattr(self, k)) for k in self.__dataclass_fields__)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MPCSettings:
        """Inverse of :meth:`to_dict`; unknown keys raise :class:`SettingsError`."""
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise SettingsError(sorted(unknown)[0], "unknown MPC setting (known: "
                                f"{', '.join(cls.__dataclass_fields__)})")
        return cls(**data)
