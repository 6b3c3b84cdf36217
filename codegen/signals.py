"""Signal declarations of a :class:`codegen.program.Program`: the name and constant checks,
:class:`Input` and :class:`State` (the step's read-only inputs and persistent states, with the
max-|value| hints the fixed-point plan uses) and :class:`FlatOp` (one primitive op in program
order).  Re-exported by :mod:`codegen.program`, where callers import them."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exceptions import ProgramError

__all__ = ["Input", "State", "FlatOp"]

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _check_name(name: object, what: str) -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise ProgramError(f"{what}: {name!r} is not a valid signal name (C identifier)")
    return name


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _as_matrix(M: Any, what: str) -> np.ndarray:
    """A finite 2-D float matrix (a scalar becomes (1,1)); read-only copy."""
    a = np.asarray(M, dtype=float)
    if a.ndim == 0:
        a = a.reshape(1, 1)
    if a.ndim != 2 or a.size == 0:
        raise ProgramError(f"{what}: expected a non-empty 2-D matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ProgramError(f"{what}: matrix has NaN/inf entries")
    return _frozen(a)


def _as_column(v: Any, what: str, allow_inf: bool = False) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        a = a.reshape(1, 1)
    elif a.ndim == 1:
        a = a.reshape(-1, 1)
    if a.ndim != 2 or a.shape[1] != 1:
        raise ProgramError(f"{what}: expected a column vector (n,1), got shape {a.shape}")
    bad = np.isnan(a) if allow_inf else ~np.isfinite(a)
    if bad.any():
        raise ProgramError(f"{what}: NaN{'' if allow_inf else '/inf'} entries")
    return _frozen(a)


@dataclass(frozen=True)
class Input:
    """An input signal read each step (e.g. y in rad, r in rad).

    ``max_abs``: the range the fixed-point back ends may assume (sets its Q format).
    """

    name: str
    size: int = 1
    max_abs: float | None = None

    def __post_init__(self) -> None:
        _check_name(self.name, "Input")
        if int(self.size) != self.size or self.size < 1:
            raise ProgramError(f"Input {self.name}: size must be an integer ≥ 1")


@dataclass(frozen=True, eq=False)
class State:
    """A persistent signal with its initial value ``init`` (n,1)."""

    name: str
    init: np.ndarray
    max_abs: float | None = None

    def __post_init__(self) -> None:
        _check_name(self.name, "State")
        object.__setattr__(self, "init", _as_column(self.init, f"State {self.name} init"))

    @property
    def size(self) -> int:
        return self.init.shape[0]


@dataclass(frozen=True)
class FlatOp:
    """One primitive op in program order, as the back ends iterate it.

    ``uid``: position path ("3", or "5.1" = body op 1 of the Loop at position 5);
    ``group``: effective group (inherited from the enclosing Loop when empty);
    ``loop``: uid of the enclosing Loop or None.
    """

    uid: str
    op: Any
    group: str
    loop: str | None

