"""The thesis data the documentation renders: metrics, errata and assumptions.

Private to :mod:`sbw_design.thesis`; use the re-exports of :mod:`sbw_design.thesis.load`.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from sbw_design.thesis import _schema
from sbw_design.thesis._schema import (
    ThesisDataError,
    _list,
    _opt_str,
    _ro,
    _str,
    _strs,
    _table,
)

# ----------------------------------------------------------------------------- metrics


@dataclass(frozen=True)
class MetricDef:
    """An error measure as the thesis defines it, and where the thesis uses it."""

    name: str
    formula: str
    where: str
    source: str


@functools.cache
def metrics() -> tuple[MetricDef, ...]:
    """The thesis's error measures, in file order."""
    data = _table(_schema.read_data("metrics.toml"), "metrics.toml", {"metric"})
    out = []
    for i, m in enumerate(_list(data["metric"], "metrics.toml metric")):
        w = f"metrics.toml metric[{i}]"
        m = _table(m, w, {"name", "formula", "where", "source"})
        out.append(MetricDef(**{k: _str(v, f"{w}.{k}") for k, v in m.items()}))
    return tuple(out)


# ----------------------------------------------------------------------------- errata


@dataclass(frozen=True)
class Erratum:
    """One thesis inconsistency: where, what, the evidence, and the toolbox's handling."""

    id: str
    chapter: str
    equation: str
    severity: str
    summary: str
    evidence: str
    handling: str


_ERRATUM_ID = re.compile(r"E[\d.-]+-\d{2}")


def _handling(x: Any, phrases: Mapping[str, str], where: str) -> str:
    parts = (x,) if isinstance(x, str) else _strs(x, where)
    out = []
    for p in parts:
        p = _str(p, where)
        if p.startswith("@"):
            if p[1:] not in phrases:
                raise ThesisDataError(f"{where}: no phrase {p[1:]!r} in [phrases]")
            p = phrases[p[1:]]
        out.append(p)
    return " ".join(out)


@functools.cache
def _errata_file() -> tuple[Mapping[str, str], Mapping[str, str], tuple[Erratum, ...]]:
    data = _table(_schema.read_data("errata.toml"), "errata.toml",
                  {"severities", "chapters", "erratum"}, {"phrases"})
    sev, chap, phrases = ({k: _str(v, f"errata.toml {part}.{k}") for k, v in data[part].items()}
                          for part in ("severities", "chapters", "phrases"))
    out = []
    for i, e in enumerate(_list(data["erratum"], "errata.toml erratum")):
        w = f"errata.toml erratum[{i}]"
        e = _table(e, w, {"id", "chapter", "equation", "severity", "summary", "evidence",
                          "handling"})
        fields = {k: _str(e[k], f"{w}.{k}") for k in e if k != "handling"}
        if not _ERRATUM_ID.fullmatch(fields["id"]):
            raise ThesisDataError(f"{w}.id: {fields['id']!r} is not of the form E<ch>-<nn>")
        if fields["severity"] not in sev or fields["chapter"] not in chap:
            raise ThesisDataError(f"{w} ({fields['id']}): unknown severity or chapter")
        out.append(Erratum(handling=_handling(e["handling"], phrases, f"{w}.handling"),
                           **fields))
    if len({e.id for e in out}) != len(out):
        raise ThesisDataError("errata.toml: erratum ids must be unique")
    return _ro(sev), _ro(chap), tuple(out)


def errata() -> tuple[Erratum, ...]:
    """Every erratum, in file order."""
    return _errata_file()[2]


def erratum(id_: str) -> Erratum:
    """The erratum with the given id."""
    for e in errata():
        if e.id == id_:
            return e
    raise KeyError(f"no erratum {id_!r}")


def severities() -> Mapping[str, str]:
    """Severity name -> meaning, in the order the errata doc lists them."""
    return _errata_file()[0]


def chapters() -> Mapping[str, str]:
    """Chapter key -> title, in document order."""
    return _errata_file()[1]


# ----------------------------------------------------------------------------- assumptions


@dataclass(frozen=True)
class AssumptionSection:
    """One table of the assumptions document: header ``columns``, ``rows`` of cells."""

    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    intro: str | None = None
    outro: str | None = None
    definitions: str | None = None


@dataclass(frozen=True)
class Assumptions:
    """The assumptions document: title, introduction, legend and its sections."""

    title: str
    intro: str
    legend: str
    sections: tuple[AssumptionSection, ...]


def _assumption_section(s: Any, where: str) -> AssumptionSection:
    s = _table(s, where, {"title", "columns", "row"}, {"labels", "intro", "outro",
                                                       "definitions"})
    keys = _strs(s["columns"], f"{where}.columns")
    labels = _strs(s["labels"], f"{where}.labels") if "labels" in s else keys
    if len(labels) != len(keys) or len(set(keys)) != len(keys):
        raise ThesisDataError(f"{where}: labels must match columns, columns be unique")
    if s.get("definitions", "metrics") != "metrics":
        raise ThesisDataError(f"{where}.definitions: only 'metrics' is known")
    rows = []
    for i, r in enumerate(_list(s["row"], f"{where}.row")):
        r = _table(r, f"{where}.row[{i}]", set(keys))
        rows.append(tuple(_str(r[k], f"{where}.row[{i}].{k}") for k in keys))
    return AssumptionSection(
        title=_str(s["title"], f"{where}.title"), columns=labels, rows=tuple(rows),
        intro=_opt_str(s, "intro", where), outro=_opt_str(s, "outro", where),
        definitions=_opt_str(s, "definitions", where))


@functools.cache
def assumptions() -> Assumptions:
    """The assumptions document (every value the thesis does not give, with its source)."""
    data = _table(_schema.read_data("assumptions.toml"), "assumptions.toml",
                  {"title", "intro", "legend", "section"})
    return Assumptions(
        title=_str(data["title"], "assumptions.toml title"),
        intro=_str(data["intro"], "assumptions.toml intro"),
        legend=_str(data["legend"], "assumptions.toml legend"),
        sections=tuple(_assumption_section(s, f"assumptions.toml section[{i}]")
                       for i, s in enumerate(_list(data["section"], "assumptions.toml"))))
