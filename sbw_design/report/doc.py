"""The report's block model: what a section's render functions return.

A section renders its stored data (results.json) into blocks: paragraphs, tables, figures (a
PNG drawn from the stored data by :mod:`sbw_design.report.figures`) and preformatted text. A
:class:`Document` is the whole report as blocks; :mod:`~sbw_design.report.render_md` and
:mod:`~sbw_design.report.render_html` write the same document as Markdown and as one
self-contained HTML page.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Para", "Table", "Figure", "Code", "Block", "SectionDoc", "Listed", "Document"]


@dataclass(frozen=True)
class Para:
    """A paragraph of plain text (no markup)."""

    text: str


@dataclass(frozen=True)
class Table:
    """A table of strings."""

    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""


@dataclass(frozen=True)
class Figure:
    """A PNG file next to the report."""

    path: str
    caption: str


@dataclass(frozen=True)
class Code:
    """Preformatted text (a command line, a diagnostic)."""

    text: str


Block = Para | Table | Figure | Code


@dataclass(frozen=True)
class SectionDoc:
    """A rendered section: its anchor id, its title and its blocks."""

    id: str
    title: str
    blocks: tuple[Block, ...]


@dataclass(frozen=True)
class Listed:
    """A check listed at the top of the report (failed or skipped), linked to its section."""

    claim: str
    section: str
    note: str = ""


@dataclass(frozen=True)
class Document:
    """The whole report: title, introduction, the check counts, the failed and skipped checks,
    the requirements-to-evidence table and the sections."""

    title: str
    intro: tuple[str, ...]
    counts: Table
    failed: tuple[Listed, ...]
    skipped: tuple[Listed, ...]
    evidence: Table
    sections: tuple[SectionDoc, ...]
