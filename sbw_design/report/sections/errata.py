"""Section: the thesis errata and our assumptions (from the thesis data files)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sbw_design.report.checks import outcome
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Para, Table

ID = "errata"
TITLE = "Thesis errata and our assumptions"
ERRATA_COLUMNS = ("id", "chapter", "equation", "severity", "summary", "our handling")


def assumption_tables() -> list[tuple[str, tuple[str, ...], tuple[tuple[str, ...], ...]]]:
    """The assumption tables (sbw_design/thesis/data/assumptions.toml, the source of
    docs/assumptions.md) as (section heading, header, rows)."""
    from sbw_design.thesis.load import assumptions

    return [(s.title, s.columns, s.rows) for s in assumptions().sections]


def compute(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Every erratum and every assumption table; the none-pending check."""
    from sbw_design.thesis.load import errata

    errs = [[e.id, e.chapter, e.equation, e.severity, e.summary, e.handling] for e in errata()]
    tables = [{"heading": h, "header": list(cols), "rows": [list(r) for r in rows]}
              for h, cols, rows in assumption_tables()]
    n = sum(len(t["rows"]) for t in tables)
    pending = sum(1 for t in tables for r in t["rows"] if "pending" in r[-1].lower())
    data = {"errata": errs, "assumptions": tables, "n_errata": len(errs), "n_assumptions": n}
    return Computed(data, (outcome(
        "every value the thesis does not give is listed with its source, none left pending",
        "docs/assumptions.md tables", pending == 0 and n > 0, "#errata",
        f"{n} assumptions, {pending} pending"),))


def render(data: Mapping[str, Any]) -> list[Block]:
    """The errata table, then one table per assumption group."""
    out: list[Block] = [
        Para(f"{data['n_errata']} thesis inconsistencies, each with its equation and our "
             "handling (sbw_design/thesis/data/errata.toml; docs/errata.md is generated from "
             "it). Every value the thesis does not give is listed with its source in "
             "docs/assumptions.md; plant values are in the plant section above."),
        Table(ERRATA_COLUMNS, tuple(tuple(e) for e in data["errata"]))]
    out += [Table(tuple(t["header"]), tuple(tuple(r) for r in t["rows"]),
                  caption=f"Assumptions: {t['heading']}") for t in data["assumptions"]]
    return out


PARTS = (Task("errata", compute, weight=0.5),)
