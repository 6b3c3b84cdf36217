"""The signal × signal product op ``Mul``: validation, float64 against numpy, the range analysis
against sampled products, the fixed-point evaluator against exact integer arithmetic computed
here, and the four C back ends against their golden vectors (compiled with the host gcc)."""

from __future__ import annotations

import subprocess
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from codegen.build import emit_float_c
from codegen.exceptions import ProgramError
from codegen.fixed import FixedConfig, FixedController, plan_fixed
from codegen.fixed_c import emit_fixed_c
from codegen.floateval import FloatController
from codegen.program import Affine, Input, Mul, Program, State
from codegen.ranges import interval_product, state_box


def _prog() -> Program:
    """m = y·u (u a (1,1) broadcast), x ← 0.5 x + m, out = x ⊙ x (out aliases nothing)."""
    return Program(inputs=(Input("y", 2, 1.0), Input("u", 1, 2.0)),
                   states=(State("x", np.zeros(2), max_abs=4.0),),
                   ops=(Mul("m", "y", "u"),
                        Affine("x", ((0.5 * np.eye(2), "x"), (np.eye(2), "m"))),
                        Mul("out", "x", "x")),
                   outputs=("out",), T=0.01, operator="q")


def test_sizes_are_checked():
    ins = (Input("y", 2), Input("z", 3))
    with pytest.raises(ProgramError, match="sizes 2 and 3"):
        Program(ins, (), (Mul("o", "y", "z"),), ("o",), 0.01, "q")
    with pytest.raises(ProgramError, match="before it is defined"):
        Program(ins, (), (Mul("o", "y", "w"),), ("o",), 0.01, "q")
    p = Program((Input("y", 3), Input("s", 1)), (), (Mul("o", "s", "y"),), ("o",), 0.01, "q")
    assert p.sizes["o"] == 3


def test_float_matches_numpy():
    rng = np.random.default_rng(1)
    fc = FloatController(_prog())
    x = np.zeros((2, 1))
    for _ in range(20):
        y, u = rng.uniform(-1, 1, (2, 1)), rng.uniform(-2, 2)
        x = 0.5 * x + y * u
        np.testing.assert_allclose(fc.step(y=y, u=u), x * x, rtol=1e-15)


def test_interval_product_contains_samples():
    rng = np.random.default_rng(2)
    a_lo, b_lo = rng.uniform(-3, 1, 50), rng.uniform(-3, 1, 50)
    a_hi, b_hi = a_lo + rng.uniform(0, 3, 50), b_lo + rng.uniform(0, 3, 50)
    lo, hi = interval_product(a_lo, a_hi, b_lo, b_hi)
    t = rng.uniform(0, 1, (2, 2000, 50))
    t[:, :4] = [[[0], [0], [1], [1]], [[0], [1], [0], [1]]]  # the corners, attained
    p = (a_lo + t[0] * (a_hi - a_lo)) * (b_lo + t[1] * (b_hi - b_lo))
    assert np.all(p >= lo) and np.all(p <= hi)
    np.testing.assert_array_equal(p.min(axis=0), lo)
    np.testing.assert_array_equal(p.max(axis=0), hi)


def test_state_box_through_a_product():
    """|m| ≤ 1·2 and x ← 0.5 x + m: the box of x is [−4, 4] (x∞ = 2 |m|max)."""
    box = state_box(_prog())
    assert box.bounded["x"]
    np.testing.assert_allclose(box.hi["x"], [4.0, 4.0], rtol=1e-5)
    np.testing.assert_allclose(box.lo["x"], [-4.0, -4.0], rtol=1e-5)


def _round(q: Fraction, mode: str) -> int:
    if mode == "floor":
        return q.numerator // q.denominator
    return round(q)  # Fraction.__round__: nearest, ties to even


@pytest.mark.parametrize("rounding", ["floor", "around"])
@pytest.mark.parametrize("word", [24, 32])
def test_fixed_product_is_exact_integer_arithmetic(rounding, word):
    """out raw = R(a'·b' / 2^(Fa' + Fb − Fo)), a' = ⌊a_raw / 2^d⌋ where the two word-bit
    operands exceed the 62-bit product budget (d = 1 at 32 bits, 0 at 24), in Fractions."""
    prog = Program((Input("a", 3, 1.5), Input("b", 1, 3.0)), (), (Mul("o", "a", "b"),),
                   ("o",), 0.01, "q")
    plan = plan_fixed(prog, FixedConfig(32, signal_word=word, rounding=rounding))
    fa, fb, fo = (plan.formats[n].frac for n in "abo")
    ctl = FixedController(plan)
    rng = np.random.default_rng(3)
    d = 1 if word == 32 else 0
    worst = 0.0
    for _ in range(200):
        a, b = rng.uniform(-1.5, 1.5, 3), rng.uniform(-3, 3)
        ra = [_round(Fraction(v) * 2**fa, rounding) for v in a]
        rb = _round(Fraction(b) * 2**fb, rounding)
        want = [_round(Fraction((x >> d) * rb, 2 ** (fa - d + fb - fo)), rounding) for x in ra]
        got = ctl.step_raw(a=a, b=b)
        assert [int(v) for v in got[:, 0]] == want
        worst = max(worst, float(np.max(np.abs(ctl.step(a=a, b=b)[:, 0] - a * b))))
    assert worst < 2.0 ** -(word - 8)  # a few LSBs of the product's format (4.5 → 4 int bits)


def _passes(d: Path) -> str:
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


@pytest.mark.parametrize("target", ["c-fixed16", "c-fixed32"])
def test_fixed_c_bit_exact(target, tmp_path):
    d = emit_fixed_c(_prog(), None, {"m": 2.0, "out": 16.0}, tmp_path / "o", target,
                     n_vectors=60, seed=4)
    out = _passes(d)
    assert "bit-exact, 0 mismatches" in out and out.count("PASS") == 2
    assert "= x * x" in (d / "sbw_ctrl.c").read_text()


@pytest.mark.parametrize("target", ["c-double", "c-float"])
def test_float_c_golden(target, tmp_path):
    assert _passes(emit_float_c(_prog(), tmp_path / "o", target, n_vectors=60, seed=4))


def test_linearised_product_matches_finite_differences():
    """controller_jacobian through Mul (b ⊙ da + a ⊙ db at the origin) against central
    differences of the float64 step in the inputs (the states start at the origin)."""
    from codegen.linearize import controller_jacobian

    prog = Program((Input("y", 2, 1.0), Input("u", 1, 2.0)), (State("x", np.zeros(2)),),
                   (Affine("c", (), bias=[2.0, -3.0]), Affine("cu", ((1.0, "u"),), bias=0.5),
                    Mul("m", "c", "y"), Mul("mu", "m", "cu"),
                    Affine("x", ((0.5 * np.eye(2), "x"), (np.eye(2), "mu"))),
                    Mul("o", "x", "cu")), ("o",), 0.01, "q")
    S, U, names = controller_jacobian(prog, None)
    assert names == ["x", "y", "u"]
    h = 1e-6
    for j, (name, i) in enumerate([("y", 0), ("y", 1), ("u", 0)]):
        z = {"y": np.zeros(2), "u": np.zeros(1)}
        rows = []
        for sgn in (1.0, -1.0):
            fc = FloatController(prog)
            z[name] = np.zeros_like(z[name])
            z[name][i] = sgn * h
            out = fc.step(**z)
            rows.append((fc.value("x")[:, 0].copy(), out[:, 0].copy()))
        dS = (rows[0][0] - rows[1][0]) / (2 * h)
        dU = (rows[0][1] - rows[1][1]) / (2 * h)
        np.testing.assert_allclose(S[:, 2 + j], dS, atol=1e-8)
        np.testing.assert_allclose(U[:, 2 + j], dU, atol=1e-8)


def test_plan_describes_the_product_and_its_budget():
    """Two 32-bit operands exceed the 62-bit product budget by one bit: one pre-shift, on the
    operand with more magnitude bits; at 24 bits none; the output range defaults to the
    product of the operand ranges."""
    prog = Program((Input("a", 1, 1.5), Input("b", 1, 3.0)), (), (Mul("o", "a", "b"),),
                   ("o",), 0.01, "q")
    for word, pre in ((32, 1), (24, 0)):
        plan = plan_fixed(prog, FixedConfig(32, signal_word=word))
        (d,) = plan.describe()["ops"]
        assert d["kind"] == "MulPlan" and d["pre_a"] + d["pre_b"] == pre
        assert plan.ranges["o"] == 4.5
        assert plan.formats["o"].max_value >= 4.5 * 2  # margin_bits = 1
