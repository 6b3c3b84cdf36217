"""What the generated-C tests of this folder share: a δ-MPC FTC program with gains placed by
python-control (not by the project's LMIs), ``make`` in a generated directory, and a copy of
one whose first golden move is corrupted (the harness must then fail)."""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import control
import numpy as np

from codegen.program import Program, expand_qp
from sbw_design.control.controllers import build_program
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin


def placed_delta_mpc(T: float, iters: int, restart: int | None) -> Program:
    """δ-MPC FTC (scheme 5.4) on sbw2 at T [s], QP expanded to ``iters`` FGM iterations: K by
    dlqr on the shift model, the observer by pole placement at 0.6, 0.65 (shift domain)."""
    m = c2delta(builtin("sbw2"), T)
    q = m.shift()
    K, _, _ = control.dlqr(q.A, q.B, np.diag([1.0, 10.0]), np.eye(1))
    Lq = np.asarray(control.place(q.A.T, q.C.T, [0.6, 0.65])).T
    gains = {"K": -np.asarray(K), "L": Lq / T, "G": np.array([[-0.5]])}
    return expand_qp(build_program("delta-mpc", m, gains, scheme="5.4"), iters=iters,
                     restart=restart)


def make(d: Path, target: str, timeout: float = 180) -> subprocess.CompletedProcess[str]:
    """``make -s target`` in ``d``, output captured."""
    return subprocess.run(["make", "-s", target], cwd=d, capture_output=True, text=True,
                          timeout=timeout)


def corrupted_copy(src: Path, dst: Path, bump: Callable[[str], str]) -> Path:
    """``src`` copied to ``dst`` (without its build) with the first golden move u[0] of step 0
    replaced by ``bump(text of the value)``."""
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("build"))
    g = (dst / "sbw_golden.c").read_text()
    head, tail = g.split("sbw_golden_u[", 1)
    size, rest = tail.split("{\n", 1)
    first, after = rest.split(",", 1)
    (dst / "sbw_golden.c").write_text(f"{head}sbw_golden_u[{size}{{\n    {bump(first)},{after}")
    return dst
