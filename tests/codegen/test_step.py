"""The threshold op ``Step`` (out = 1 where inp ≥ t): validation, float64 against numpy, the
fixed-point evaluator against exact rational comparisons computed here (the ceil-quantised
threshold, equality, thresholds outside the format), the range analysis, the linearisation,
the kernel's refusal, and the four C back ends against their golden vectors (host gcc)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from codegen.build import emit_float_c
from codegen.exceptions import ProgramError
from codegen.fixed import FixedConfig, FixedController, plan_fixed, step_threshold_raw
from codegen.fixed_c import emit_fixed_c
from codegen.floateval import FloatController
from codegen.program import Affine, Clamp, Input, Program, State, Step
from codegen.ranges import state_box
from tests.codegen.test_mul import _passes

T_LATCH = 0.3


def _latch_prog(t: float = T_LATCH) -> Program:
    """s = (y ≥ t), latched: al ← clamp(al + s, 0, 1); outputs al, s (u only fills r)."""
    return Program((Input("y", 2, 1.0), Input("u", 1, 1.0)),
                   (State("al", np.zeros(2), max_abs=1.0),),
                   (Step("s", "y", t), Affine("a2", ((np.eye(2), "al"), (np.eye(2), "s"))),
                    Clamp("al", "a2", 0.0, 1.0),
                    Affine("o", ((np.eye(2), "al"), (np.zeros((2, 1)), "u")))),
                   ("o", "s"), 0.01, "q")


def test_validation():
    with pytest.raises(ProgramError, match="threshold must be finite"):
        Step("s", "y", np.inf)
    p = Program((Input("y", 3),), (), (Step("s", "y", 1.0),), ("s",), 0.01, "q")
    assert p.sizes["s"] == 3 and p.ops[0].reads == ("y",)


def test_float_step_and_latch_match_numpy():
    rng = np.random.default_rng(1)
    fc = FloatController(_latch_prog())
    al = np.zeros((2, 1))
    ys = rng.uniform(-0.2, 0.4, (60, 2, 1))
    ys[5] = T_LATCH  # equality gives 1
    for y in ys:
        s = (y >= T_LATCH).astype(float)
        al = np.minimum(np.maximum(al + s, 0.0), 1.0)
        o, got_s = fc.step(y=y, u=0.0)
        np.testing.assert_array_equal(got_s, s)
        np.testing.assert_array_equal(o, al)
    assert np.all(al == 1.0)


def _raw(x: float, frac: int, word: int, mode: str) -> int:
    q = Fraction(x) * 2**frac
    r = q.numerator // q.denominator if mode == "floor" else round(q)
    return min(max(r, -(1 << (word - 1))), (1 << (word - 1)) - 1)


@pytest.mark.parametrize("rounding", ["floor", "around"])
@pytest.mark.parametrize(("word", "t"), [(16, 0.3), (32, 0.3), (16, 0.375), (16, 5.0),
                                         (16, -5.0), (32, -0.1)])
def test_fixed_step_is_the_exact_test_of_the_represented_value(rounding, word, t):
    """raw output = 2^Fo iff raw_y / 2^Fy ≥ t (rational comparison here); inputs include the
    threshold itself and its neighbours one LSB away; t = ±5 lies outside y's format
    (never / always)."""
    prog = Program((Input("y", 1, 1.0),), (), (Step("s", "y", t),), ("s",), 0.01, "q")
    plan = plan_fixed(prog, FixedConfig(32, signal_word=word, rounding=rounding))
    fy, fo = plan.formats["y"].frac, plan.formats["s"].frac
    ctl = FixedController(plan)
    rng = np.random.default_rng(2)
    lsb = 2.0**-fy
    ys = [*rng.uniform(-2, 2, 200), t, t - lsb, t + lsb, t - lsb / 2, t + lsb / 2, 2.0, -2.0]
    ones = 0
    for y in ys:
        ry = _raw(y, fy, word, rounding)
        want = (1 << fo) if Fraction(ry, 2**fy) >= Fraction(t) else 0
        got = int(ctl.step_raw(y=np.array([y]))[0, 0])
        assert got == want, (y, ry, got, want)
        ones += want > 0
    if abs(t) < 1:
        assert 0 < ones < len(ys)
    else:
        assert ones == (0 if t > 0 else len(ys))


def test_threshold_quantisation_is_ceil_and_saturates():
    from codegen.fixed import QFormat

    q = QFormat(16, 10)
    assert step_threshold_raw(0.3, q) == 308  # 0.3·1024 = 307.2 → 308
    assert step_threshold_raw(0.375, q) == 384  # representable: exact
    assert step_threshold_raw(-0.3, q) == -307
    assert step_threshold_raw(100.0, q) == q.max_int + 1
    assert step_threshold_raw(-100.0, q) == q.min_int


def test_step_output_range_and_box():
    """The plan gives a Step output the range 1; the state box through a Step equals the box
    through a clamp of an input to [0, 1], and contains a float run."""
    plan = plan_fixed(Program((Input("y", 1, 1.0),), (), (Step("s", "y", 0.1),), ("s",),
                              0.01, "q"), FixedConfig(16))
    assert plan.ranges["s"] == 1.0 and plan.formats["s"].max_value >= 1.0

    def prog(first):
        return Program((Input("y", 1, 8.0), Input("v", 1, 1.0)), (State("x", np.zeros(1)),),
                       (first, Affine("x", ((0.5, "x"), (1.0, "s")))), ("x",), 0.01, "q")

    b = state_box(prog(Step("s", "y", 0.3)))
    ref = state_box(prog(Clamp("s", "v", 0.0, 1.0)))
    assert b.bounded["x"]
    np.testing.assert_allclose(b.lo["x"], ref.lo["x"])
    np.testing.assert_allclose(b.hi["x"], ref.hi["x"])
    fc = FloatController(prog(Step("s", "y", 0.3)))
    for y in np.random.default_rng(3).uniform(-8, 8, 100):
        x = fc.step(y=y, v=0.0)[0, 0]
        assert b.lo["x"][0] <= x <= b.hi["x"][0]


def test_linearised_step_is_constant():
    """Derivative 0 through the Step; its value at the origin enters the operating point:
    with t ≤ 0 the test is true at y = 0, so o = 2·s + y has o = 2 and do/dy = 1."""
    from codegen.linearize import controller_jacobian

    for t, o0 in ((-0.5, 2.0), (0.5, 0.0)):
        prog = Program((Input("y", 1, 1.0),), (State("x", np.zeros(1)),),
                       (Step("s", "y", t), Affine("x", ((1.0, "s"),)),
                        Affine("o", ((2.0, "s"), (1.0, "y")))), ("o",), 0.01, "q")
        S, U, names = controller_jacobian(prog, None)
        assert names == ["x", "y"]
        np.testing.assert_array_equal(S, [[0.0, 0.0]])
        np.testing.assert_array_equal(U, [[0.0, 1.0]])
        assert FloatController(prog).step(y=0.0)[0, 0] == o0


def test_kernel_refuses_step():
    from sbw_design.sim.kernel_ops import program_sources

    prog = Program((Input("y", 1, 1.0),), (), (Step("u", "y", 0.0),), ("u",), 0.01, "delta")
    with pytest.raises(ProgramError, match="no Step op: run this controller on the python"):
        program_sources(prog)


@pytest.mark.parametrize("target", ["c-fixed16", "c-fixed32", "c-double", "c-float"])
def test_c_golden(target, tmp_path):
    """Fixed C bit-exact with the evaluator (the threshold a ternary on int64), CasADi C
    within the harness tolerance of float64."""
    if target.startswith("c-fixed"):
        d = emit_fixed_c(_latch_prog(), None, {"a2": 2.0, "o": 1.0}, tmp_path / "o", target,
                         n_vectors=60, seed=4)
        assert ">= INT64_C(" in (d / "sbw_ctrl.c").read_text()
    else:
        d = emit_float_c(_latch_prog(), tmp_path / "o", target, n_vectors=60, seed=4)
    out = _passes(d)
    assert out.count("PASS") == 2 and ("0 mismatches" in out) == target.startswith("c-fixed")


def test_a_step_range_from_a_quiet_run_is_raised_to_one():
    """ranges from a run where the test never fired (max 0) still give a format holding 1."""
    prog = Program((Input("y", 1, 1.0),), (), (Step("s", "y", 0.5),), ("s",), 0.01, "q")
    plan = plan_fixed(prog, FixedConfig(16), {"y": 0.2, "s": 0.0})
    assert plan.ranges["s"] == 1.0
    assert FixedController(plan).step(y=0.6)[0, 0] == 1.0


def test_given_golden_inputs_are_checked():
    from codegen.build import given_inputs

    prog = _latch_prog()
    seq = given_inputs(prog, {"y": np.ones((5, 2)), "u": np.zeros(5)}, 4)
    assert seq["y"].shape == (4, 2) and seq["u"].shape == (4, 1)
    with pytest.raises(ProgramError, match="no samples of input 'u'"):
        given_inputs(prog, {"y": np.ones((5, 2))}, 4)
    with pytest.raises(ProgramError, match="3 samples, 4 are needed"):
        given_inputs(prog, {"y": np.ones((3, 2)), "u": np.zeros(3)}, 4)
