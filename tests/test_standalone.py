"""The product stands alone: no shipped file points at material users do not have.

Every text file in the repository (code, tests, docs, reports, data) is scanned for references
to the notes the thesis was decoded with or to tracker items; the thesis (by section, equation,
table) is the only outside source a file may cite.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
_FORBIDDEN = re.compile(r"\.\./shared|\bspec/|\bch\d(-[\w]+)*\.md\b|\bch5-thm\d|\bissues? #\d+"
                        r"|\bissues? \d+\b|\btracker\b", re.IGNORECASE)
_TEXT = {".py", ".md", ".toml", ".c", ".h", ".txt", ".cfg", ".html", ".json", ".sh", ""}


def _files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                             check=True).stdout.split()
        return [REPO / f for f in out]
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked-file list is unavailable")


def test_no_file_points_outside_the_product():
    hits = []
    for path in _files():
        if path.suffix not in _TEXT or path == Path(__file__) or not path.is_file():
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        for n, line in enumerate(text.splitlines(), 1):
            m = _FORBIDDEN.search(line)
            if m:
                hits.append(f"{path.relative_to(REPO)}:{n}: {m.group(0)}")
    assert not hits, "\n".join(hits[:20])
