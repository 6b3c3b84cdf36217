"""The generated directory's own host harness, run on user rows (the C side of ``step``)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np


def host_harness(d: Path, rows: Path, build_timeout: float = 120) -> np.ndarray:
    """Build ``build/host/test_main`` in the generated directory ``d`` and run it on the rows
    file; one row of numbers per input row."""
    r = subprocess.run(["make", "-s", "build/host/test_main"], cwd=d, capture_output=True,
                       text=True, timeout=build_timeout)
    assert r.returncode == 0, r.stdout + r.stderr
    r = subprocess.run([str(d / "build" / "host" / "test_main"), str(rows)], cwd=d,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    return np.array([[float(v) for v in ln.split()] for ln in r.stdout.splitlines()])
