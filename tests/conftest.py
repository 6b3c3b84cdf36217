"""Shared test helpers."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys

import pytest


def _cli_prefix() -> list[str]:
    exe = shutil.which("sbw-design")
    return [exe] if exe else [sys.executable, "-m", "sbw_design"]


def run_cli(*args: str, cwd: str | os.PathLike[str] | None = None,
            timeout: float = 600) -> subprocess.CompletedProcess[str]:
    """Run the real console script and capture its output."""
    env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="120")
    return subprocess.run([*_cli_prefix(), *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=timeout)


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def umask022():
    """Run the test under umask 022 (what a user's shell usually has)."""
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def file_mode(p: os.PathLike[str]) -> int:
    """The permission bits of ``p``."""
    return stat.S_IMODE(os.stat(p).st_mode)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Start the longest test (the README's two commands in a fresh clone, several minutes)
    first, so that with ``-n`` workers it runs beside the rest instead of after it."""
    items.sort(key=lambda it: 0 if it.nodeid.startswith("tests/e2e/test_readme.py::test_readme_"
                                                        "commands") else 1)
