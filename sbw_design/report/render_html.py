"""The report document as one self-contained HTML page (``index.html``): inline CSS, no
scripts, no network; figures are PNG files beside it."""

from __future__ import annotations

import html
import re
from importlib import resources

from sbw_design.report.doc import Block, Code, Document, Figure, Listed, Para, Table

__all__ = ["to_html"]

# inlined on one line (the report is one self-contained file; white space in CSS is not content)
_CSS = " ".join((resources.files("sbw_design.report") / "report.css")
                .read_text(encoding="utf-8").split())
_ANCHOR = re.compile(r"#[A-Za-z][A-Za-z0-9_-]*")
_STATUS_CLASS = {"PASS": "pass", "FAIL": "fail", "SKIPPED": "skipped"}


def _cell(c: str) -> str:
    """A cell that is an in-page anchor (#id) becomes a link."""
    if _ANCHOR.fullmatch(c):
        return f'<a href="{html.escape(c)}">{html.escape(c)}</a>'
    return html.escape(c)


def _table(t: Table) -> str:
    rows = []
    for row in t.rows:
        cells = []
        for c in row:
            cls = _STATUS_CLASS.get(c)
            cells.append(f'<td class="{cls}">{_cell(c)}</td>' if cls else f"<td>{_cell(c)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    cap = f"<caption>{html.escape(t.caption)}</caption>" if t.caption else ""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in t.headers)
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def _block(b: Block) -> str:
    if isinstance(b, Para):
        return f"<p>{html.escape(b.text)}</p>"
    if isinstance(b, Table):
        return _table(b)
    if isinstance(b, Figure):
        return (f'<figure><img src="{html.escape(b.path)}" alt="{html.escape(b.caption)}">'
                f"<figcaption>{html.escape(b.caption)}</figcaption></figure>")
    if isinstance(b, Code):
        return f"<pre>{html.escape(b.text)}</pre>"
    raise TypeError(f"not a block: {b!r}")


def _listed(title: str, items: tuple[Listed, ...], cls: str) -> str:
    if not items:
        return ""
    lis = "".join(f'<li><a href="#{html.escape(it.section)}">{html.escape(it.claim)}</a>'
                  + (f": <code>{html.escape(it.note)}</code>" if it.note else "") + "</li>"
                  for it in items)
    return f'<p>{html.escape(title)}</p><ul class="{cls}">{lis}</ul>'


def to_html(doc: Document) -> str:
    """Render the whole report as one HTML page."""
    parts = [f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>'
             f"{html.escape(doc.title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(doc.title)}</h1>"]
    parts += [f"<p>{html.escape(p)}</p>" for p in doc.intro]
    parts.append(_table(doc.counts))
    parts.append(_listed("Failed checks (each explained in its section):", doc.failed,
                         "failed"))
    parts.append(_listed("Skipped checks (a tool is missing on this machine; the command "
                         "installs it):", doc.skipped, "skipped"))
    toc = "".join(f'<li><a href="#{s.id}">{html.escape(s.title)}</a></li>' for s in doc.sections)
    parts.append(f"<nav><ol>{toc}</ol></nav>")
    parts.append('<h2 id="evidence">Requirements to evidence</h2>' + _table(doc.evidence))
    for s in doc.sections:
        parts.append(f'<h2 id="{s.id}">{html.escape(s.title)}</h2>')
        parts += [_block(b) for b in s.blocks]
    parts.append("</body></html>")
    return "\n".join(p for p in parts if p)
