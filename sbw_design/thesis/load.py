"""Typed, validated views of the thesis's reference data (``sbw_design/thesis/data/*.toml``).

The data files are package data (read with :mod:`importlib.resources`, so an installed wheel
has them); each is parsed and checked once per process. A file that does not match its
schema (an unknown or missing key, a wrong shape, a cell that is not a number, a dangling
reference) raises :class:`ThesisDataError` naming the file and the entry.

Lookups
-------
* :func:`reported_gains` (theorem, T) / :func:`all_reported_gains` -- gains printed as solutions
  of Theorems 5.1-5.3 (``reported_gains.toml``);
* :func:`table` (id) / :func:`all_tables` -- Tables 4-1 … 4-7 and 5-1 … 5-4 (``tables.toml``);
  :func:`parse_cell` -- the number a printed cell holds;
* :func:`settings` (section key) / :func:`all_settings` -- simulation settings
  (``settings.toml``);
* :func:`faults` (section) / :func:`fault_sections` -- the simulator's fault catalogue
  (``faults.toml``); :func:`disturbances` -- its disturbances (``disturbances.toml``);
* :func:`metrics` -- the thesis's error measures (``metrics.toml``);
* :func:`errata`, :func:`erratum`, :func:`severities`, :func:`chapters` (``errata.toml``);
* :func:`assumptions` -- the assumptions document (``assumptions.toml``).

Units: SI, angles in rad, unless a ``units`` field says otherwise.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sbw_design.thesis import _documents, _schema
from sbw_design.thesis._documents import (
    Assumptions,
    AssumptionSection,
    Erratum,
    MetricDef,
    assumptions,
    chapters,
    errata,
    erratum,
    metrics,
    severities,
)
from sbw_design.thesis._schema import (
    DATA_FILES,
    ThesisDataError,
    Uncertain,
    _int,
    _list,
    _num,
    _nums,
    _opt_int,
    _opt_num,
    _opt_str,
    _opt_uncertain,
    _ro,
    _str,
    _strs,
    _table,
    _uncertain,
    read_data,
)

__all__ = [
    "DATA_FILES", "GAIN_NAMES", "ThesisDataError", "Uncertain", "ReportedGains", "ThesisTable",
    "SimSettings", "FaultDef", "DisturbanceDef", "MetricDef", "Erratum", "AssumptionSection",
    "Assumptions", "read_data", "reported_gains", "all_reported_gains", "table", "all_tables",
    "settings", "all_settings", "faults", "fault_sections", "disturbances", "metrics", "errata",
    "erratum", "severities", "chapters", "assumptions", "parse_cell", "clear_cache",
    "load_all",
]

# ----------------------------------------------------------------------------- reported gains

#: the gain names of each theorem (the gain-file names)
GAIN_NAMES: Mapping[str, tuple[str, ...]] = _ro({
    "5.1": ("L", "Gamma", "theta"), "5.2": ("K", "L", "G"), "5.3": ("K", "L", "H")})


def _gain_shape(name: str, n: int, m: int, p: int) -> tuple[int, int]:
    """Shape of a gain for n states, m inputs (= fault channels, E = B) and p outputs."""
    return {"L": (n, p), "K": (m, n), "theta": (m, m)}.get(name, (m, p))


@dataclass(frozen=True)
class ReportedGains:
    """Gains printed in the thesis as the solution of one theorem at one sampling period.

    ``gains`` are read-only 2-D arrays under the gain-file names; ``n_states`` etc. the plant
    dimensions the shapes imply; ``design_params`` the printed design constants (ε);
    ``verifiable`` whether the plant behind the gains is known. ``note``, ``source`` and
    ``uncertain`` combine the theorem's and this entry's.
    """

    theorem: str
    section: str
    T: float
    gains: Mapping[str, np.ndarray]
    n_states: int
    n_inputs: int
    n_outputs: int
    design_params: Mapping[str, float]
    verifiable: bool
    note: str
    source: str
    uncertain: tuple[Uncertain, ...] = ()


def _matrix(x: Any, shape: tuple[int, int], where: str) -> np.ndarray:
    rows = _list(x, where)
    vals = [[_num(v, f"{where}[{i}][{j}]") for j, v in enumerate(_list(r, f"{where}[{i}]"))]
            for i, r in enumerate(rows)]
    if len({len(r) for r in vals}) != 1 or (len(vals), len(vals[0])) != shape:
        got = (len(vals), "/".join(str(len(r)) for r in vals))
        raise ThesisDataError(f"{where}: shape must be {shape}, got {got}")
    arr = np.array(vals, dtype=float)
    arr.setflags(write=False)
    return arr


def _gain_entry(th: str, meta: dict[str, Any], e: Any, where: str) -> ReportedGains:
    names = GAIN_NAMES[th]
    e = _table(e, where, {"T", "source", *names}, {"note", "uncertain"})
    n, m, p = meta["n_states"], meta["n_inputs"], meta["n_outputs"]
    gains = {k: _matrix(e[k], _gain_shape(k, n, m, p), f"{where}.{k}") for k in names}
    T = _num(e["T"], f"{where}.T")
    if T <= 0:
        raise ThesisDataError(f"{where}.T: must be > 0, got {T}")
    note = meta["note"] + (" " + _str(e["note"], f"{where}.note") if "note" in e else "")
    src = _str(e["source"], f"{where}.source")
    if "design_params_source" in meta:
        src += f"; design parameters: {meta['design_params_source']}"
    return ReportedGains(
        theorem=th, section=meta["section"], T=T, gains=_ro(gains), n_states=n, n_inputs=m,
        n_outputs=p, design_params=meta["design_params"], verifiable=meta["verifiable"],
        note=note, source=src, uncertain=meta["uncertain"] + _opt_uncertain(e, where))


@functools.cache
def all_reported_gains() -> tuple[ReportedGains, ...]:
    """Every reported gain set, in file order (theorem, then T as printed)."""
    data = _table(_schema.read_data("reported_gains.toml"), "reported_gains.toml", {"theorem"})
    out: list[ReportedGains] = []
    for th, d in _table(data["theorem"], "reported_gains.toml theorem", set(),
                           set(GAIN_NAMES)).items():
        where = f"reported_gains.toml theorem.{th}"
        d = _table(d, where, {"section", "n_states", "n_inputs", "n_outputs", "verifiable",
                              "note", "reported"},
                   {"design_params", "design_params_source", "uncertain"})
        if not isinstance(d["verifiable"], bool):
            raise ThesisDataError(f"{where}.verifiable: must be true or false")
        meta = {"section": _str(d["section"], f"{where}.section"),
                **{k: _int(d[k], f"{where}.{k}") for k in ("n_states", "n_inputs",
                                                          "n_outputs")},
                "verifiable": d["verifiable"], "note": _str(d["note"], f"{where}.note"),
                "design_params": _nums(d.get("design_params", {}), f"{where}.design_params"),
                "uncertain": _opt_uncertain(d, where)}
        if "design_params_source" in d:
            meta["design_params_source"] = _str(d["design_params_source"], where)
        entries = [_gain_entry(th, meta, e, f"{where}.reported[{i}]")
                   for i, e in enumerate(_list(d["reported"], f"{where}.reported"))]
        if len({e.T for e in entries}) != len(entries):
            raise ThesisDataError(f"{where}: a sampling period is reported twice")
        out += entries
    return tuple(out)


def reported_gains(theorem: str, T: float) -> ReportedGains:
    """The gains the thesis reports for ``theorem`` ("5.1", "5.2", "5.3") at period ``T``."""
    for g in all_reported_gains():
        if g.theorem == theorem and math.isclose(g.T, T, rel_tol=1e-9):
            return g
    known = ", ".join(f"{g.theorem}@T={g.T:g}" for g in all_reported_gains())
    raise KeyError(f"no reported gains for Theorem {theorem} at T = {T}; known: {known}")


# ----------------------------------------------------------------------------- tables

_NUM = r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?"
_CELL = re.compile(rf"({_NUM})\s*(?:%|s)?")
_RANGE = re.compile(rf"({_NUM})\s*%?\s*~\s*({_NUM})\s*%?")
#: the symbols a printed cell may hold instead of a number
SYMBOLS = ("√", "×", "-")


def parse_cell(cell: str) -> float | tuple[float, float] | None:
    """The number a printed cell holds: a float ("3.1s", "75.53%"), a (lo, hi) range
    ("81.20% ~ 86.58%"), or None for a symbol (√, ×, -); ValueError for anything else."""
    text = cell.strip().replace("−", "-")
    if text in SYMBOLS:
        return None
    if m := _CELL.fullmatch(text):
        return float(m.group(1))
    if m := _RANGE.fullmatch(text):
        return float(m.group(1)), float(m.group(2))
    raise ValueError(f"{cell!r} is not a number, a range 'a% ~ b%' or one of {SYMBOLS}")


@dataclass(frozen=True)
class ThesisTable:
    """One results table, labels as printed (hierarchical labels as tuples of levels).

    ``cells[i][j]`` is the printed text of row i, column j; ``values`` the read-only float
    array of those numbers (NaN for symbols and ranges; for a cell whose printed text is
    corrupt, its reading in ``readings``, flagged in ``uncertain``); ``reading`` says what the
    numbers are, ``units`` their unit.
    """

    id: str
    caption: str
    corner: str
    row_labels: tuple[tuple[str, ...], ...]
    col_labels: tuple[tuple[str, ...], ...]
    cells: tuple[tuple[str, ...], ...]
    values: np.ndarray
    reading: str
    units: str
    source: str
    notes: tuple[str, ...] = ()
    uncertain: tuple[Uncertain, ...] = ()
    readings: Mapping[tuple[int, int], float] = field(default_factory=lambda: _ro())

    def row_names(self) -> tuple[str, ...]:
        """Row labels joined by ' / '."""
        return tuple(" / ".join(r) for r in self.row_labels)

    def col_names(self) -> tuple[str, ...]:
        """Column labels joined by ' / '."""
        return tuple(" / ".join(c) for c in self.col_labels)

    def cell(self, row: str, col: str) -> str:
        """The printed cell at the row and column whose joined labels are ``row``, ``col``."""
        return self.cells[self.row_names().index(row)][self.col_names().index(col)]

    def value(self, row: str, col: str) -> float:
        """The number at (``row``, ``col``) (NaN if the cell is a symbol or a range)."""
        return float(self.values[self.row_names().index(row), self.col_names().index(col)])


def _labels(x: Any, where: str) -> tuple[tuple[str, ...], ...]:
    out = tuple(_strs(r, f"{where}[{i}]") for i, r in enumerate(_list(x, where)))
    if len({" / ".join(r) for r in out}) != len(out):
        raise ThesisDataError(f"{where}: labels must be unique")
    return out


def _cells(t: dict[str, Any], n_rows: int, n_cols: int, where: str
           ) -> tuple[tuple[tuple[str, ...], ...], np.ndarray]:
    """The printed cells and their values (NaN for symbols and ranges)."""
    cells = tuple(_strs(r, f"{where}.cells[{i}]") for i, r in enumerate(_list(t["cells"], where)))
    if len(cells) != n_rows or any(len(r) != n_cols for r in cells):
        raise ThesisDataError(f"{where}.cells: must be {n_rows} rows of {n_cols} cells")
    values = np.full((n_rows, n_cols), np.nan)
    for i, row in enumerate(cells):
        for j, c in enumerate(row):
            try:
                v = parse_cell(c)
            except ValueError as exc:
                raise ThesisDataError(f"{where}.cells[{i}][{j}]: {exc}") from None
            if isinstance(v, float):
                values[i, j] = v
    return cells, values


def _readings(t: dict[str, Any], cells: tuple[tuple[str, ...], ...], values: np.ndarray,
              flags: tuple[Uncertain, ...], where: str) -> Mapping[tuple[int, int], float]:
    """Corrected readings of corrupt cells (each flagged), written into ``values``."""
    out = {}
    for k, r in enumerate(t.get("readings", [])):
        w = f"{where}.readings[{k}]"
        r = _table(r, w, {"row", "column", "value"})
        i, j = r["row"], r["column"]
        if not (isinstance(i, int) and isinstance(j, int) and 0 <= i < len(cells)
                and 0 <= j < len(cells[0])):
            raise ThesisDataError(f"{w}: no cell ({i!r}, {j!r})")
        if not any(cells[i][j] in u.what for u in flags):
            raise ThesisDataError(f"{w}: the corrected cell {cells[i][j]!r} is not flagged in "
                                  "`uncertain`")
        out[(i, j)] = values[i, j] = _num(r["value"], f"{w}.value")
    return _ro(out)


def _thesis_table(t: Any, texts: Mapping[str, Mapping[str, str]], where: str) -> ThesisTable:
    t = _table(t, where, {"id", "caption", "rows", "columns", "cells", "units", "source"},
               {"corner", "reading", "reading_from", "notes", "readings", "uncertain"})
    rows, cols = _labels(t["rows"], f"{where}.rows"), _labels(t["columns"], f"{where}.columns")
    cells, values = _cells(t, len(rows), len(cols), where)
    flags = _opt_uncertain(t, where)
    readings = _readings(t, cells, values, flags, where)
    values.setflags(write=False)
    parts = [_ref(t["reading_from"], texts["readings"], f"{where}.reading_from")
             ] if "reading_from" in t else []
    if "reading" in t or not parts:
        parts.append(_str(t.get("reading"), f"{where}.reading"))
    notes = tuple(_ref(n[1:], texts["notes"], f"{where}.notes") if n.startswith("@") else n
                  for n in (_strs(t["notes"], f"{where}.notes") if "notes" in t else ()))
    return ThesisTable(
        id=_str(t["id"], f"{where}.id"), caption=_str(t["caption"], f"{where}.caption"),
        corner=_opt_str(t, "corner", where) or "", row_labels=rows, col_labels=cols,
        cells=cells, values=values, reading=" ".join(parts),
        units=_str(t["units"], f"{where}.units"), source=_str(t["source"], f"{where}.source"),
        notes=notes, uncertain=flags, readings=readings)


def _ref(name: str, texts: Mapping[str, str], where: str) -> str:
    if name not in texts:
        raise ThesisDataError(f"{where}: no text {name!r}")
    return texts[name]


@functools.cache
def all_tables() -> tuple[ThesisTable, ...]:
    """Every thesis table held, in file order."""
    data = _table(_schema.read_data("tables.toml"), "tables.toml", {"table"},
                  {"readings", "notes"})
    texts = {part: {k: _str(v, f"tables.toml {part}.{k}") for k, v in data.get(part, {}).items()}
             for part in ("readings", "notes")}
    return _unique(tuple(_thesis_table(t, texts, f"tables.toml table[{i}]")
                         for i, t in enumerate(_list(data["table"], "tables.toml table"))),
                   "id", "tables.toml: table ids")


def _unique(items: tuple[Any, ...], key: str, what: str) -> tuple[Any, ...]:
    """``items`` if their attribute ``key`` is unique, else a :class:`ThesisDataError`."""
    if len({getattr(x, key) for x in items}) != len(items):
        raise ThesisDataError(f"{what} must be unique")
    return items


def _lookup(items: tuple[Any, ...], key: str, value: str, what: str) -> Any:
    """The item whose attribute ``key`` is ``value``; a KeyError listing the known ones."""
    for x in items:
        if getattr(x, key) == value:
            return x
    raise KeyError(f"no {what} {value!r}; known: {', '.join(getattr(x, key) for x in items)}")


def table(table_id: str) -> ThesisTable:
    """A thesis table by id, e.g. ``table("5-1")``."""
    return _lookup(all_tables(), "id", table_id, "table")


# ----------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class SimSettings:
    """A section's simulation settings as printed (None: not given by the thesis).

    ``T`` lists every sampling period the section uses, main one first; ``u_max``/``du_max``
    are symmetric limits (u in V, Δu per sample); ``pd_gains`` the steering-wheel
    feedback-motor PD gains; ``other`` any other printed setting; ``not_given`` what a run
    needs and the section does not print.
    """

    key: str
    title: str
    T: tuple[float, ...] | None
    duration: float | None
    Ny: int | None
    Nu: int | None
    lam: float | None
    u_max: float | None
    du_max: float | None
    V_x: float | None
    driver_torque: str | None
    reference: str | None
    pd_gains: Mapping[str, float]
    other: Mapping[str, Any]
    not_given: tuple[str, ...]
    source: str
    uncertain: tuple[Uncertain, ...] = ()


_NUM_SETTINGS = ("duration", "lam", "u_max", "du_max", "V_x")


def _settings(s: Any, where: str) -> SimSettings:
    s = _table(s, where, {"key", "title", "not_given", "source"},
               {"T", "Ny", "Nu", "driver_torque", "reference", "pd_gains", "other",
                "uncertain", *_NUM_SETTINGS})
    nums = {k: _opt_num(s, k, where) for k in _NUM_SETTINGS}
    if any(v is not None and v <= 0 for v in nums.values()):
        raise ThesisDataError(f"{where}: duration, lam, limits and V_x must be > 0")
    T = tuple(_num(v, f"{where}.T") for v in _list(s["T"], f"{where}.T")) if "T" in s else None
    other = s.get("other", {})
    if not isinstance(other, dict):
        raise ThesisDataError(f"{where}.other: must be a table")
    return SimSettings(
        key=_str(s["key"], f"{where}.key"), title=_str(s["title"], f"{where}.title"), T=T,
        Ny=_opt_int(s, "Ny", where), Nu=_opt_int(s, "Nu", where),
        driver_torque=_opt_str(s, "driver_torque", where),
        reference=_opt_str(s, "reference", where),
        pd_gains=_nums(s.get("pd_gains", {}), f"{where}.pd_gains"), other=_ro(other),
        not_given=_strs(s["not_given"], f"{where}.not_given"),
        source=_str(s["source"], f"{where}.source"), uncertain=_opt_uncertain(s, where),
        **nums)


@functools.cache
def all_settings() -> tuple[SimSettings, ...]:
    """Every section's settings, in file order."""
    data = _table(_schema.read_data("settings.toml"), "settings.toml", {"section"})
    return _unique(tuple(_settings(s, f"settings.toml section[{i}]")
                         for i, s in enumerate(_list(data["section"], "settings.toml section"))),
                   "key", "settings.toml: section keys")


def settings(key: str) -> SimSettings:
    """A section's settings by key ("4.3", "4.4", "5.3", "5.4", "5.5")."""
    return _lookup(all_settings(), "key", key, "settings")


# ----------------------------------------------------------------------------- faults


@dataclass(frozen=True)
class FaultDef:
    """One fault scenario of the simulator's catalogue.

    ``formula`` is the fault as printed (for an alternative reading, ``reading_of`` names the
    fault it reads and ``formula`` is that fault's); ``description`` our reading in words;
    ``additive`` / ``effectiveness`` the reading as signal terms in the format of a user fault
    file (``shape`` plus its numbers; checked by :mod:`sbw_design.sim.faults`).
    """

    section: str
    name: str
    label: str | None
    formula: str
    reading_of: str | None
    description: str
    source: str
    additive: tuple[Mapping[str, Any], ...]
    effectiveness: tuple[Mapping[str, Any], ...]
    uncertain: tuple[Uncertain, ...] = ()


def _terms(x: Any, where: str) -> tuple[Mapping[str, Any], ...]:
    out = []
    for i, t in enumerate(_list(x, where)):
        w = f"{where}[{i}]"
        if not isinstance(t, dict) or not isinstance(t.get("shape"), str):
            raise ThesisDataError(f"{w}: must be a table with a 'shape' string")
        term: dict[str, Any] = {"shape": t["shape"]}
        for k, v in t.items():
            if k == "times":
                term[k] = tuple(_num(e, f"{w}.times") for e in _list(v, f"{w}.times"))
            elif k != "shape":
                term[k] = _num(v, f"{w}.{k}")
        out.append(_ro(term))
    return tuple(out)


def _fault(f: Any, flags: Mapping[str, Uncertain], where: str) -> dict[str, Any]:
    f = _table(f, where, {"section", "name", "description", "source"},
               {"label", "formula", "reading_of", "flags", "uncertain", "additive",
                "effectiveness"})
    if ("formula" in f) == ("reading_of" in f):
        raise ThesisDataError(f"{where}: give exactly one of 'formula' and 'reading_of'")
    named = []
    for n in _strs(f["flags"], f"{where}.flags") if "flags" in f else ():
        if n not in flags:
            raise ThesisDataError(f"{where}.flags: no flag {n!r} in [flags]")
        named.append(flags[n])
    terms = {k: _terms(f[k], f"{where}.{k}") if k in f else () for k in ("additive",
                                                                         "effectiveness")}
    if not any(terms.values()):
        raise ThesisDataError(f"{where}: a fault needs an additive or effectiveness term")
    return dict(section=_str(f["section"], f"{where}.section"),
                name=_str(f["name"], f"{where}.name"), label=_opt_str(f, "label", where),
                formula=_opt_str(f, "formula", where),
                reading_of=_opt_str(f, "reading_of", where),
                description=_str(f["description"], f"{where}.description"),
                source=_str(f["source"], f"{where}.source"),
                uncertain=tuple(named) + _opt_uncertain(f, where), **terms)


@functools.cache
def _all_faults() -> tuple[FaultDef, ...]:
    data = _table(_schema.read_data("faults.toml"), "faults.toml", {"fault"}, {"flags"})
    flags = {k: _uncertain([v], f"faults.toml flags.{k}")[0]
             for k, v in data.get("flags", {}).items()}
    raw = [_fault(f, flags, f"faults.toml fault[{i}]")
           for i, f in enumerate(_list(data["fault"], "faults.toml fault"))]
    keys = [(f["section"], f["name"]) for f in raw]
    if len(set(keys)) != len(keys) or any(n == "none" for _, n in keys):
        raise ThesisDataError("faults.toml: (section, name) must be unique and not 'none'")
    printed = {(f["section"], f["name"]): f["formula"] for f in raw if f["formula"]}
    for f in raw:
        if f["reading_of"] is not None:
            ref = (f["section"], f["reading_of"])
            if ref not in printed:
                raise ThesisDataError(f"faults.toml {f['name']}: reading_of {ref[1]!r} is not "
                                      f"a printed fault of section {ref[0]}")
            f["formula"] = printed[ref]
    return tuple(FaultDef(**f) for f in raw)


def fault_sections() -> tuple[str, ...]:
    """The sections with faults, in file order ("4.3", "4.4", "5.3", "5.4", "5.5")."""
    return tuple(dict.fromkeys(f.section for f in _all_faults()))


def faults(section: str) -> tuple[FaultDef, ...]:
    """The fault scenarios of a section, in file order."""
    out = tuple(f for f in _all_faults() if f.section == section)
    if not out:
        raise KeyError(f"no faults for section {section!r}; known: "
                       f"{', '.join(fault_sections())}")
    return out


@dataclass(frozen=True)
class DisturbanceDef:
    """A robustness disturbance: w(t)·ones(n, 1), the sum of ``terms`` (fault-term format),
    or the sum of the disturbances named by ``combine``."""

    name: str
    section: str
    formula: str | None
    description: str
    source: str
    terms: tuple[Mapping[str, Any], ...]
    combine: tuple[str, ...]
    uncertain: tuple[Uncertain, ...] = ()


def _disturbance(d: Any, where: str) -> DisturbanceDef:
    d = _table(d, where, {"name", "section", "description", "source"},
               {"formula", "terms", "combine", "uncertain"})
    if ("terms" in d) == ("combine" in d) or (("terms" in d) != ("formula" in d)):
        raise ThesisDataError(f"{where}: give 'formula' and 'terms', or 'combine'")
    return DisturbanceDef(
        name=_str(d["name"], f"{where}.name"), section=_str(d["section"], f"{where}.section"),
        formula=_opt_str(d, "formula", where),
        description=_str(d["description"], f"{where}.description"),
        source=_str(d["source"], f"{where}.source"),
        terms=_terms(d["terms"], f"{where}.terms") if "terms" in d else (),
        combine=_strs(d["combine"], f"{where}.combine") if "combine" in d else (),
        uncertain=_opt_uncertain(d, where))


@functools.cache
def disturbances() -> tuple[DisturbanceDef, ...]:
    """The simulator's robustness disturbances, in file order."""
    data = _table(_schema.read_data("disturbances.toml"), "disturbances.toml", {"disturbance"})
    out = tuple(_disturbance(d, f"disturbances.toml disturbance[{i}]")
                for i, d in enumerate(_list(data["disturbance"], "disturbances.toml")))
    names = [d.name for d in out]
    base = {d.name for d in out if d.terms}
    if len(set(names)) != len(names) or any(set(d.combine) - base for d in out):
        raise ThesisDataError("disturbances.toml: names must be unique and `combine` must "
                              "name disturbances with terms")
    return out

def clear_cache() -> None:
    """Forget every parsed file and view (the next lookup reads the data files again)."""
    for fn in (_schema.read_data, all_reported_gains, all_tables, all_settings, _all_faults,
               disturbances, metrics, _documents._errata_file, assumptions):
        fn.cache_clear()


def load_all() -> None:
    """Parse and validate every data file (raises :class:`ThesisDataError` on the first fault)."""
    all_reported_gains()
    all_tables()
    all_settings()
    _all_faults()
    disturbances()
    metrics()
    errata()
    assumptions()

