"""The report's sections in order, and every task of a run (shared tasks + section parts)."""

from __future__ import annotations

from functools import partial

from sbw_design.report.compute import SectionSpec, Task
from sbw_design.report.sections import (
    chapter4,
    closed_loop,
    codegen,
    errata,
    mpc,
    plant,
    plant_classes,
    prove,
    reliability,
    table5_3,
    theorems,
    wordlength,
)
from sbw_design.report.shared import CODEGEN_CONTROLLERS
from sbw_design.report.shared import tasks as shared_design_tasks

__all__ = ["sections", "tasks"]


def sections(quick: bool) -> list[SectionSpec]:
    """The report's sections, in the report's order."""
    out = [SectionSpec(plant.ID, plant.TITLE, plant.PARTS, plant.render)]
    for th in ("5.1", "5.2", "5.3"):
        out.append(SectionSpec("thm" + th.replace(".", ""), theorems.TITLES[th],
                               theorems.parts(th), partial(theorems.render, theorem=th)))
    out += [SectionSpec(mpc.ID, mpc.TITLE, mpc.PARTS, mpc.render),
            SectionSpec(closed_loop.ID, closed_loop.TITLE, closed_loop.PARTS,
                        closed_loop.render),
            SectionSpec(table5_3.ID, table5_3.TITLE, table5_3.PARTS, table5_3.render),
            SectionSpec(chapter4.ID, chapter4.TITLE, chapter4.parts(quick), chapter4.render),
            SectionSpec(wordlength.ID, wordlength.TITLE, wordlength.parts(quick),
                        wordlength.render),
            SectionSpec(plant_classes.ID, plant_classes.TITLE, plant_classes.parts(quick),
                        plant_classes.render),
            SectionSpec(codegen.ID, codegen.TITLE, codegen.parts(quick), codegen.render),
            SectionSpec(prove.ID, prove.TITLE, prove.parts(quick), prove.render),
            SectionSpec(reliability.ID, reliability.TITLE, reliability.PARTS,
                        reliability.render),
            SectionSpec(errata.ID, errata.TITLE, errata.PARTS, errata.render)]
    return out


def _shared(quick: bool) -> list[Task]:
    """Shared tasks: designs, the word-length preparation, the gain file, the C directories
    that the generated-C sections use, and the per-target builds."""
    cdirs = {("delta-mpc", t) for t in codegen.targets(quick)} | set(prove.runs(quick))
    # (tasks() keeps only the shared tasks some part needs)
    out = [t for t in shared_design_tasks(quick, tuple(CODEGEN_CONTROLLERS))
           if not t.name.startswith("cdir:")
           or tuple(t.name.split(":")[1:]) in cdirs]
    return out + codegen.shared_tasks(quick) + chapter4.shared_tasks(quick)


def tasks(quick: bool, only: tuple[str, ...] | None = None) -> tuple[list[SectionSpec],
                                                                    list[Task]]:
    """The sections (all, or the ids in ``only``) and every task they need, shared first."""
    secs = [s for s in sections(quick) if only is None or s.id in only]
    parts = [p for s in secs for p in s.parts]
    shared = {t.name: t for t in _shared(quick)}
    needed: dict[str, Task] = {}

    def need(name: str) -> None:
        if name in needed:
            return
        t = shared[name]
        for d in t.needs:
            need(d)
        needed[name] = t

    for p in parts:
        for d in p.needs:
            need(d)
    return secs, list(needed.values()) + parts
