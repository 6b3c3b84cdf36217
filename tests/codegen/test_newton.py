"""The Newton–Raphson reciprocal as program ops: the iteration count from the divisor's range
(against the error recursion e ← e² iterated here), and the accuracy |1 − d t| ≤ tol over the
whole range against numpy's 1/d, in float64, in the fixed-point evaluator and in compiled C."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from codegen.fixed import FixedController, plan_fixed
from codegen.fixed_c import emit_fixed_c, target_config
from codegen.floateval import FloatController
from codegen.newton import newton_iterations, reciprocal_ops
from codegen.program import Input, Mul, Program


def _count(rho: float, tol: float) -> int:
    e, k = (rho - 1) / (rho + 1), 0
    while e > tol:
        e, k = e * e, k + 1
    return k


@pytest.mark.parametrize("rho", [1.0, 1.5, 10.0, 100.0, 1e3, 1e4])
@pytest.mark.parametrize("tol", [1e-3, 1e-9])
def test_iteration_count_is_the_error_recursion(rho, tol):
    assert newton_iterations(2.0, 2.0 * rho, tol) == _count(rho, tol)


def test_documented_counts():
    assert newton_iterations(1.0, 10.0, 1e-9) == 7
    assert newton_iterations(1.0, 100.0, 1e-9) == 11


def _prog(d_min: float, d_max: float, tol: float, size: int = 1) -> Program:
    r = reciprocal_ops("t", "y", d_min, d_max, tol, size=size)
    return Program((Input("y", size, d_max),), (), r.ops, ("t",), 0.01, "q", ranges=r.ranges)


@pytest.mark.parametrize(("d_min", "d_max"), [(1e-8, 1e-6), (0.5, 4.0), (1e-3, 1.0)])
def test_float_accuracy_over_the_range(d_min, d_max):
    fc = FloatController(_prog(d_min, d_max, 1e-9, size=3))
    d = np.geomspace(d_min, d_max, 301)
    d = np.concatenate([d, np.linspace(d_min, d_max, 299)]).reshape(-1, 3)
    err = max(float(np.max(np.abs(fc.step(y=row)[:, 0] * row - 1.0))) for row in d)
    assert err <= 1e-9
    # one iteration fewer does not reach the tolerance at the range's ends
    k = newton_iterations(d_min, d_max, 1e-9)
    loose = FloatController(_prog(d_min, d_max, 1.01 * ((d_max - d_min) / (d_max + d_min))
                                  ** (2 ** (k - 1))))
    assert abs(loose.step(y=d_min)[0, 0] * d_min - 1.0) > 1e-9


def test_outside_the_range_is_the_nearest_bound():
    fc = FloatController(_prog(0.5, 4.0, 1e-12))
    assert fc.step(y=8.0)[0, 0] == pytest.approx(0.25, rel=1e-12)
    assert fc.step(y=-1.0)[0, 0] == pytest.approx(2.0, rel=1e-12)


def test_fixed32_accuracy_and_c_bit_exact(tmp_path):
    """c-fixed32 over [0.5, 4]: |1 − d t| within a few LSBs of t's format, C bit-exact."""
    prog = _prog(0.5, 4.0, 1e-9)
    plan = plan_fixed(prog, target_config("c-fixed32"))
    ctl = FixedController(plan)
    d = np.linspace(0.5, 4.0, 200)
    err = max(abs(float(ctl.step(y=v)[0, 0]) - 1.0 / v) for v in d)
    assert err <= 64 * 2.0 ** -plan.formats["t"].frac
    r = reciprocal_ops("t", "y", 0.5, 4.0, 1e-9)
    quot = Program((Input("y", 1, 4.0), Input("r", 1, 2.0)), (), (*r.ops, Mul("q", "t", "r")),
                   ("q",), 0.01, "q", ranges=r.ranges)  # the C API's step(y, r): q = r / y
    out = emit_fixed_c(quot, None, None, tmp_path / "o", "c-fixed32", n_vectors=50, seed=3)
    r = subprocess.run(["make", "-s", "test"], cwd=out, capture_output=True, text=True,
                       timeout=180)
    assert r.returncode == 0 and "0 mismatches" in r.stdout, r.stdout + r.stderr
