"""The QPs of a Chapter 4 controller, one per estimated effectiveness F̂ (the model is
reconfigured by F̂, §4.3.3 / §4.4.2), built on first use and kept in a bounded cache."""

from __future__ import annotations

from collections.abc import Callable

from mpc_qp.condensed import CondensedQP

__all__ = ["QPCache"]


class QPCache:
    """``cache(F)``: ``build(F)`` computed once per distinct F̂ (cleared past ``limit``)."""

    def __init__(self, build: Callable[[float], CondensedQP], limit: int = 64) -> None:
        self._build, self._limit = build, limit
        self._qps: dict[float, CondensedQP] = {}

    def __call__(self, F_model: float) -> CondensedQP:
        key = float(F_model)
        qp = self._qps.get(key)
        if qp is None:
            qp = self._build(key)
            if len(self._qps) > self._limit:
                self._qps.clear()
            self._qps[key] = qp
        return qp
