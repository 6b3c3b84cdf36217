"""Test helpers of the report tests: toy tasks for the scheduler (module level, so worker
processes can import them) and a PATH without some tools."""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from sbw_design.report.compute import Computed, Context


def square(ctx: Context, inputs: Mapping[str, Any]) -> int:
    """A shared value."""
    return 7 * 7


def uses_square(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """A part that needs ``square`` and draws from the seeded generator."""
    return Computed({"v": inputs["square"] + 1, "draw": float(ctx.rng(3).normal())})


def boom(ctx: Context, inputs: Mapping[str, Any]) -> int:
    """A shared task that fails."""
    raise RuntimeError("boom")


def path_without(hidden: Iterable[str], where: Path) -> str:
    """A PATH of one directory holding links to every program on the current PATH except
    ``hidden`` (as on a machine where those are not installed)."""
    hidden = set(hidden)
    where.mkdir(parents=True, exist_ok=True)
    for d in os.environ.get("PATH", "").split(os.pathsep):
        if not d or not os.path.isdir(d):
            continue
        for name in os.listdir(d):
            src, dst = Path(d) / name, where / name
            if name in hidden or dst.exists() or not os.access(src, os.X_OK):
                continue
            dst.symlink_to(src)
    return str(where)
