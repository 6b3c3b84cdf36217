"""The report document as GitHub-flavoured Markdown (``report.md``)."""

from __future__ import annotations

import re

from sbw_design.report.doc import Block, Code, Document, Figure, Listed, Para, Table

__all__ = ["to_markdown", "blocks_markdown"]


_ANCHOR = re.compile(r"#[A-Za-z][A-Za-z0-9_-]*")


def _cell(s: str) -> str:
    if _ANCHOR.fullmatch(s):  # an in-page anchor becomes a link
        return f"[{s}]({s})"
    return s.replace("|", "\\|").replace("\n", " ")


def _table(t: Table) -> list[str]:
    out = [f"*{t.caption}*", ""] if t.caption else []
    out.append("| " + " | ".join(_cell(h) for h in t.headers) + " |")
    out.append("|" + "---|" * len(t.headers))
    out += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in t.rows]
    return [*out, ""]


def blocks_markdown(blocks: tuple[Block, ...] | list[Block]) -> list[str]:
    """Markdown lines of a sequence of blocks."""
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Para):
            out += [b.text, ""]
        elif isinstance(b, Table):
            out += _table(b)
        elif isinstance(b, Figure):
            out += [f"![{b.caption}]({b.path})", "", f"*{b.caption}*", ""]
        elif isinstance(b, Code):
            out += ["```", b.text, "```", ""]
    return out


def _listed(title: str, items: tuple[Listed, ...]) -> list[str]:
    if not items:
        return []
    lines = [f"- [{it.claim}](#{it.section})" + (f": {it.note}" if it.note else "")
             for it in items]
    return [title, "", *lines, ""]


def to_markdown(doc: Document) -> str:
    """Render the whole report; each section heading carries an HTML anchor with its id, so
    the links of the failed/skipped lists and the evidence table resolve."""
    out = [f"# {doc.title}", "", *[x for p in doc.intro for x in (p, "")]]
    out += _table(doc.counts)
    out += _listed("Failed checks (each explained in its section):", doc.failed)
    out += _listed("Skipped checks (a tool is missing on this machine; the command installs "
                   "it):", doc.skipped)
    out += ['<a id="evidence"></a>', "", "## Requirements to evidence", "", *_table(doc.evidence)]
    for s in doc.sections:
        out += [f'<a id="{s.id}"></a>', "", f"## {s.title}", "", *blocks_markdown(s.blocks)]
    return "\n".join(out)
