"""Render of the Chapter 4 section (stored data -> blocks)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sbw_design.report.doc import Block, Para


def render(data: Mapping[str, Any]) -> list[Block]:
    """Placeholder."""
    return [Para("todo")]
