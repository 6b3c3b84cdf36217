"""A tiny document model for the verification report, rendered to Markdown and to HTML.

Sections are lists of blocks (headings, paragraphs, tables, figures, code); the report builder
fills them from runs, and the two renderers write the same content twice (``report.md`` and a
self-contained ``index.html`` whose images sit alongside).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass, field

__all__ = ["Para", "Table", "Figure", "Code", "Check", "Section", "to_markdown", "to_html"]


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


@dataclass(frozen=True)
class Check:
    """One claim, the check that establishes it, its outcome and where it is in the report."""

    claim: str
    check: str
    passed: bool
    where: str
    detail: str = ""


@dataclass
class Section:
    """A report section: an anchor id, a title, blocks, machine-readable results and checks."""

    id: str
    title: str
    blocks: list[Para | Table | Figure | Code] = field(default_factory=list)
    results: dict = field(default_factory=dict)
    checks: list[Check] = field(default_factory=list)


def _md_cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def to_markdown(title: str, intro: Sequence[str], checks_table: Table,
                sections: Sequence[Section]) -> str:
    """Render the whole report as GitHub-flavoured Markdown."""
    out = [f"# {title}", ""]
    out += [*intro, ""]
    failed = _failed(checks_table)
    if failed:
        out += ["Failed checks (each explained in its section):", ""]
        out += [f"- {claim} ({where})" for claim, where in failed] + [""]
    blocks: list[tuple[str, list]] = [("Requirements to evidence", [checks_table])]
    blocks += [(f"{s.title}", s.blocks) for s in sections]
    for heading, body in blocks:
        out += [f"## {heading}", ""]
        for b in body:
            if isinstance(b, Para):
                out += [b.text, ""]
            elif isinstance(b, Table):
                if b.caption:
                    out += [f"*{b.caption}*", ""]
                out.append("| " + " | ".join(_md_cell(h) for h in b.headers) + " |")
                out.append("|" + "---|" * len(b.headers))
                out += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows]
                out.append("")
            elif isinstance(b, Figure):
                out += [f"![{b.caption}]({b.path})", "", f"*{b.caption}*", ""]
            elif isinstance(b, Code):
                out += ["```", b.text, "```", ""]
    return "\n".join(out)


_CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;
line-height:1.45;color:#111}
table{border-collapse:collapse;margin:0.6em 0;font-size:0.9em}
th,td{border:1px solid #999;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#eee}
td.pass{background:#dfd}td.fail{background:#fdd;font-weight:bold}
img{max-width:100%;border:1px solid #ccc}
figure{margin:1em 0;page-break-inside:avoid}
pre{background:#f5f5f5;padding:0.5em;overflow-x:auto;white-space:pre-wrap}
h2{border-bottom:2px solid #333;margin-top:2em}
@media print{body{max-width:none}h2{page-break-before:auto}}
"""


def _failed(checks_table: Table) -> list[tuple[str, str]]:
    """(claim, where) of the failed rows of the requirements-to-evidence table."""
    h = list(checks_table.headers)
    if not {"claim", "result", "where"} <= set(h):
        return []
    i, j, k = h.index("claim"), h.index("result"), h.index("where")
    return [(r[i], r[k]) for r in checks_table.rows if r[j] == "FAIL"]


def _anchor(c: str) -> str:
    """A cell that is an in-page anchor (#id) becomes a link."""
    if c.startswith("#") and c[1:].replace("-", "").replace("_", "").isalnum():
        return f'<a href="{html.escape(c)}">{html.escape(c)}</a>'
    return html.escape(c)


def _html_table(t: Table) -> str:
    rows = []
    for row in t.rows:
        cells = []
        for c in row:
            cls = ' class="pass"' if c == "PASS" else ' class="fail"' if c == "FAIL" else ""
            cells.append(f"<td{cls}>{_anchor(c)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    cap = f"<caption>{html.escape(t.caption)}</caption>" if t.caption else ""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in t.headers)
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def to_html(title: str, intro: Sequence[str], checks_table: Table,
            sections: Sequence[Section]) -> str:
    """Render one self-contained HTML page (inline CSS, no scripts, no network)."""
    parts = [f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>"
             f"{html.escape(title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>"]
    parts += [f"<p>{html.escape(p)}</p>" for p in intro]
    toc = "".join(f'<li><a href="#{s.id}">{html.escape(s.title)}</a></li>' for s in sections)
    parts.append(f"<nav><ol>{toc}</ol></nav>")
    failed = _failed(checks_table)
    if failed:
        parts.append("<p>Failed checks (each explained in its section):</p><ul>" + "".join(
            f'<li>{html.escape(c)} ({_anchor(w)})</li>' for c, w in failed) + "</ul>")
    parts.append('<h2 id="evidence">Requirements to evidence</h2>' + _html_table(checks_table))
    for s in sections:
        parts.append(f'<h2 id="{s.id}">{html.escape(s.title)}</h2>')
        for b in s.blocks:
            if isinstance(b, Para):
                parts.append(f"<p>{html.escape(b.text)}</p>")
            elif isinstance(b, Table):
                parts.append(_html_table(b))
            elif isinstance(b, Figure):
                parts.append(f'<figure><img src="{html.escape(b.path)}" alt="'
                             f'{html.escape(b.caption)}"><figcaption>{html.escape(b.caption)}'
                             f"</figcaption></figure>")
            elif isinstance(b, Code):
                parts.append(f"<pre>{html.escape(b.text)}</pre>")
    parts.append("</body></html>")
    return "\n".join(parts)
