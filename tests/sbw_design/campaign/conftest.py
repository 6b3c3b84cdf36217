"""Campaign tests share one compiled-kernel cache per session (each program compiles once)."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def kernel_cache(tmp_path_factory, monkeypatch):
    path = tmp_path_factory.getbasetemp() / "kernels"
    monkeypatch.setenv("SBW_KERNEL_CACHE", str(path))
    return path
