"""Reading and checking the thesis data files: the schema helpers every loader uses.

Private to :mod:`sbw_design.thesis`; the public lookups are in :mod:`sbw_design.thesis.load`.
"""

from __future__ import annotations

import functools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from types import MappingProxyType
from typing import Any

DATA_FILES: tuple[str, ...] = (
    "reported_gains.toml", "tables.toml", "settings.toml", "faults.toml", "disturbances.toml",
    "metrics.toml", "errata.toml", "assumptions.toml",
)


class ThesisDataError(ValueError):
    """A thesis data file does not match its schema."""


# ----------------------------------------------------------------------------- validation


def _ro(mapping: Mapping[str, Any] | None = None) -> Mapping[str, Any]:
    return MappingProxyType(dict(mapping or {}))


def _table(d: Any, where: str, required: set[str], optional: set[str] = frozenset()
           ) -> dict[str, Any]:
    """``d`` as a table with every ``required`` key and no key outside ``optional``."""
    if not isinstance(d, dict):
        raise ThesisDataError(f"{where}: must be a table, got {type(d).__name__}")
    unknown = sorted(d.keys() - required - optional)
    if unknown:
        raise ThesisDataError(f"{where}: unknown key {unknown[0]!r} (allowed: "
                              f"{', '.join(sorted(required | optional))})")
    missing = sorted(required - d.keys())
    if missing:
        raise ThesisDataError(f"{where}: missing key {missing[0]!r}")
    return d


def _str(x: Any, where: str) -> str:
    if not isinstance(x, str) or not x.strip():
        raise ThesisDataError(f"{where}: must be a non-empty string, got {x!r}")
    return x


def _opt_str(d: dict[str, Any], key: str, where: str) -> str | None:
    return _str(d[key], f"{where}.{key}") if key in d else None


def _num(x: Any, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float) or math.isnan(x):
        raise ThesisDataError(f"{where}: must be a number, got {x!r}")
    return float(x)


def _opt_num(d: dict[str, Any], key: str, where: str) -> float | None:
    return _num(d[key], f"{where}.{key}") if key in d else None


def _int(x: Any, where: str) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or x <= 0:
        raise ThesisDataError(f"{where}: must be a positive integer, got {x!r}")
    return x


def _opt_int(d: dict[str, Any], key: str, where: str) -> int | None:
    return _int(d[key], f"{where}.{key}") if key in d else None


def _list(x: Any, where: str) -> list[Any]:
    if not isinstance(x, list) or not x:
        raise ThesisDataError(f"{where}: must be a non-empty array")
    return x


def _strs(x: Any, where: str) -> tuple[str, ...]:
    return tuple(_str(v, f"{where}[{i}]") for i, v in enumerate(_list(x, where)))


def _nums(d: Any, where: str) -> Mapping[str, float]:
    if not isinstance(d, dict):
        raise ThesisDataError(f"{where}: must be a table of numbers")
    return _ro({k: _num(v, f"{where}.{k}") for k, v in d.items()})


@dataclass(frozen=True)
class Uncertain:
    """A reading that is a reconstruction: what is uncertain, and why."""

    what: str
    reason: str


def _uncertain(x: Any, where: str) -> tuple[Uncertain, ...]:
    out = []
    for i, u in enumerate(_list(x, where)):
        w = f"{where}[{i}]"
        u = _table(u, w, {"what", "reason"})
        out.append(Uncertain(_str(u["what"], f"{w}.what"), _str(u["reason"], f"{w}.reason")))
    return tuple(out)


def _opt_uncertain(d: dict[str, Any], where: str) -> tuple[Uncertain, ...]:
    return _uncertain(d["uncertain"], f"{where}.uncertain") if "uncertain" in d else ()


@functools.cache
def read_data(name: str) -> dict[str, Any]:
    """The parsed TOML of one data file (a fresh parse per process; do not mutate)."""
    if name not in DATA_FILES:
        raise KeyError(f"no thesis data file {name!r}; known: {', '.join(DATA_FILES)}")
    text = (resources.files("sbw_design.thesis") / "data" / name).read_text(encoding="utf-8")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ThesisDataError(f"{name}: {exc}") from exc
