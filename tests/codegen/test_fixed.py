"""codegen.fixed: quantiser vs fxpmath, Q formats, integer evaluator.

Independent references: fxpmath (value for value), Python integer arithmetic written out in
the test from the documented contract (Q15 example), exact counts derived from the inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fxpmath import Fxp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from codegen.exceptions import FixedPointError
from codegen.fixed import (
    ROUNDINGS,
    FixedConfig,
    FixedController,
    QFormat,
    plan_fixed,
    quantize,
    quantize_int,
    round_shift,
    run_fixed,
)
from codegen.floateval import FloatController, run_float
from codegen.program import Affine, Clamp, Input, Integrate, Program, State, qp_ops


def fxp_ref(x, word, frac, signed, rounding, overflow):
    return np.asarray(Fxp(np.asarray(x, dtype=float), signed, word, frac, rounding=rounding,
                          overflow=overflow).get_val(), dtype=float)


# --------------------------------------------------------------------------------------------
# quantiser vs fxpmath
# --------------------------------------------------------------------------------------------


def edge_values(word, frac, signed):
    lsb = math.ldexp(1.0, -frac)
    top = math.ldexp(float(2 ** (word - 1) if signed else 2**word), -frac)
    ks = np.array([0, 1, 2, 3, 7, 8, 100])
    ties = np.concatenate([(ks + 0.5) * lsb, -(ks + 0.5) * lsb])
    ext = [top - lsb, top, top + lsb, top - 0.5 * lsb, -top, -top - lsb, -top + 0.5 * lsb,
           -top - 0.5 * lsb, 0.3 * lsb, -0.3 * lsb, 0.0]
    return np.concatenate([ties, ext])


@pytest.mark.parametrize("rounding", ROUNDINGS)
@pytest.mark.parametrize("overflow", ["saturate", "wrap"])
@pytest.mark.parametrize("word,frac,signed", [(8, 4, True), (16, 15, True), (12, 0, True),
                                              (8, 3, False), (32, 20, True), (4, -2, True),
                                              (63, 40, True), (5, 5, True)])
def test_edges_equal_fxpmath(rounding, overflow, word, frac, signed):
    x = edge_values(word, frac, signed)
    got = quantize(x, word, frac, signed, rounding, overflow)
    np.testing.assert_array_equal(got, fxp_ref(x, word, frac, signed, rounding, overflow))
    if overflow == "saturate":
        # huge values saturate; passed on their own because fxpmath switches the whole array
        # to an object path without rounding as soon as one |x| ≥ 2^64 (module doc)
        h = np.array([1e30, -1e30, 2.0**70, -(2.0**64)])
        np.testing.assert_array_equal(quantize(h, word, frac, signed, rounding, overflow),
                                      fxp_ref(h, word, frac, signed, rounding, overflow))


@st.composite
def fmt_and_values(draw):
    signed = draw(st.booleans())
    word = draw(st.integers(2, 63))
    frac = draw(st.integers(-4, word))
    overflow = draw(st.sampled_from(["saturate", "wrap"]))
    rounding = draw(st.sampled_from(ROUNDINGS))
    scale = math.ldexp(1.0, word - frac)
    vals = draw(st.lists(st.floats(-4 * scale, 4 * scale, allow_nan=False), min_size=1,
                         max_size=8))
    vals = [v for v in vals if abs(v) < 2.0**64] or [0.0]  # see test_edges_equal_fxpmath
    ints = draw(st.lists(st.integers(-(2 ** min(word + 1, 52)), 2 ** min(word + 1, 52)),
                         max_size=4))
    lsb = math.ldexp(1.0, -frac)
    vals += [(i + 0.5) * lsb for i in ints]  # exact half-LSB ties
    if overflow == "wrap":  # fxpmath mangles |x·2^frac| ≥ 2^63 when wrapping (module doc)
        vals = [v for v in vals if abs(math.ldexp(v, frac)) < 2.0**62] or [0.0]
    return np.array(vals), word, frac, signed, rounding, overflow


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fmt_and_values())
def test_random_equal_fxpmath(case):
    x, word, frac, signed, rounding, overflow = case
    got = quantize(x, word, frac, signed, rounding, overflow)
    np.testing.assert_array_equal(got, fxp_ref(x, word, frac, signed, rounding, overflow))


def test_quantize_64_bits_exact_ints():
    raw = quantize_int([1.0, -1.0, 0.75, 1e30, -1e30], 64, 62)
    assert raw.tolist() == [2**62, -(2**62), 3 * 2**60, 2**63 - 1, -(2**63)]


@pytest.mark.parametrize("word,frac", [(1, 0), (65, 0), (0, 0), (16, 17), (8, 9)])
def test_bad_formats_raise(word, frac):
    with pytest.raises(FixedPointError):
        quantize([0.1], word, frac)
    with pytest.raises(FixedPointError):
        QFormat(word, frac)


def test_bad_modes_and_values_raise():
    with pytest.raises(FixedPointError):
        quantize([0.1], 8, 4, rounding="nearest")
    with pytest.raises(FixedPointError):
        quantize([0.1], 8, 4, overflow="clip")
    with pytest.raises(FixedPointError):
        quantize([np.nan], 8, 4)
    with pytest.raises(FixedPointError):
        quantize([np.inf], 8, 4, overflow="wrap")
    with pytest.raises(FixedPointError):
        QFormat(True, 0)  # type: ignore[arg-type]
    for bad in (1, 65, 70):
        with pytest.raises(FixedPointError):
            FixedConfig(bad)
    with pytest.raises(FixedPointError):
        FixedConfig(16, state_word=64)


@given(st.integers(-(2**61), 2**61), st.integers(1, 40), st.sampled_from(ROUNDINGS))
@settings(max_examples=300, deadline=None)
def test_round_shift_equals_quantize_of_exact_value(v, k, rounding):
    # the integer shift must round like the quantiser does on the represented value
    exact = v / 2**k  # may not be exact in float for large v: use Fraction-free check below
    got = int(round_shift(np.array([v], dtype=np.int64), k, rounding)[0])
    q, r = divmod(v, 2**k)  # Python floor division: exact
    half = 2 ** (k - 1)
    ref = {"floor": q, "ceil": q + (r != 0), "trunc": q + (r != 0 and v < 0),
           "fix": q + (r != 0 and v < 0),
           "around": q + (r > half or (r == half and q % 2 == 1))}[rounding]
    assert got == ref, (v, k, rounding, exact)


def test_qformat_for_range():
    assert QFormat.for_range(0.9, 16) == QFormat(16, 15)
    assert QFormat.for_range(1.0, 16) == QFormat(16, 14)  # exact power of two representable
    assert QFormat.for_range(3.2, 8) == QFormat(8, 5)
    assert QFormat.for_range(0.001, 8) == QFormat(8, 7)  # protocol: at least the sign bit
    assert QFormat.for_range(0.001, 8, min_int_bits=0) == QFormat(8, 8)
    assert QFormat.for_range(0.0, 8) == QFormat(8, 7)
    assert QFormat.for_range(1e6, 8).frac == 8 - 21
    for m in (0.3, 1.0, 1.7, 2.0, 123.4, 1e-3):
        f = QFormat.for_range(m, 12)
        assert f.max_value >= m - f.lsb  # fits
        if m >= 0.5:  # tight: no wasted integer bit (below 0.5 the sign-bit floor applies)
            assert f.max_value < 2 * m + f.lsb
    with pytest.raises(FixedPointError):
        QFormat.for_range(-1.0, 8)


# --------------------------------------------------------------------------------------------
# integer evaluator
# --------------------------------------------------------------------------------------------


def q15_program() -> Program:
    return Program(inputs=(Input("y", 1, 0.9),),
                   states=(State("x", [[0.5]], 0.9), State("z", [[0.0]], 0.9)),
                   ops=(Affine("x", ((np.array([[0.75]]), "x"), (np.array([[-0.3]]), "y"))),
                        Integrate("z", "x", 0.01),
                        Clamp("u", "x", -0.1, 0.25)),
                   outputs=("u",), T=0.01, operator="delta", ranges={"u": 0.9})


def test_hand_computed_two_steps_q15():
    """Everything Q15 (16-bit, margin 0); expected integers from the documented contract."""
    plan = plan_fixed(q15_program(), FixedConfig.all_at(16, margin_bits=0))
    for s in ("y", "x", "z", "u"):
        assert plan.formats[s] == QFormat(16, 15)
    # constants: a = floor(0.75·2^15), b = floor(−0.3·2^15), T = floor(0.01·2^15)
    a, b, Tq = 24576, math.floor(-0.3 * 2**15), math.floor(0.01 * 2**15)
    assert (b, Tq) == (-9831, 327)
    # accumulator: bound |a|+|b| (operands at most 1) = 1.05 → 2 integer bits → Fa = 14
    Fa = 14
    x, z = 16384, 0
    xs, zs, us = [], [], []
    for yv in (0.6, -0.45):
        y = math.floor(yv * 2**15)
        acc = (a * x) // 2 ** (15 + 15 - Fa) + (b * y) // 2 ** (15 + 15 - Fa)
        x = acc * 2  # store Q14 → Q15: left shift by 1 (in range)
        z = z + (Tq * x) // 2**15  # increment frac 30 → 15, floor
        u = min(max(x, math.floor(-0.1 * 2**15)), math.floor(0.25 * 2**15))
        xs.append(x)
        zs.append(z)
        us.append(u)
    assert xs == [6388, 9214] and zs == [63, 154] and us == [6388, 8192]  # worked by hand
    run = run_fixed(plan, {"y": [0.6, -0.45]})
    assert run.raw_outputs["u"][:, 0].tolist() == us
    log_x = [e[3][0] for step in run.log for e in step if e[0] == "0" and e[2] == "x"]
    log_z = [e[3][0] for step in run.log for e in step if e[0] == "1"]
    assert log_x == xs and log_z == zs
    assert run.counters["clamp_active"] == 1 and run.counters["overflows"] == 0


def small_delta_program(T=0.001):
    Ad = np.array([[-5.0, 0.0], [1.0, 0.0]])
    return Program(inputs=(Input("y", 1, 1.0),), states=(State("x", np.zeros((2, 1)), 1.0),),
                   ops=(Affine("dx", ((Ad, "x"), (np.array([[1.0], [0.0]]), "y"))),
                        Integrate("x", "dx", T)),
                   outputs=("x",), T=T, operator="delta", ranges={"dx": 8.0})


def test_underflow_counted_when_increment_rounds_to_zero():
    # W = 8 everywhere: T = 0.001 → T_int = floor(0.001·2^7) = 0: every nonzero rate underflows
    prog = small_delta_program()
    plan = plan_fixed(prog, FixedConfig.all_at(8, margin_bits=0))
    ys = np.array([0.5, 0.5, 0.0, -0.25])
    run = run_fixed(plan, {"y": ys})
    dx = [e[3] for step in run.log for e in step if e[2] == "dx"]
    expected = sum(int(np.count_nonzero(d)) for d in dx)
    assert expected == 3  # x stays 0, so dx = [y, 0] for the three nonzero y
    assert run.counters["underflow"] == expected
    np.testing.assert_array_equal(run.outputs["x"], 0.0)
    # with 2W states and 16-bit coefficients the increments are representable: no underflow
    run2 = run_fixed(plan_fixed(prog, FixedConfig(16)), {"y": ys})
    assert run2.counters["underflow"] == 0


def test_store_saturation_and_wrap_counted():
    prog = Program(inputs=(Input("y", 1, 1.0),), states=(),
                   ops=(Affine("o", ((np.array([[2.0]]), "y"),)),), outputs=("o",), T=1.0,
                   operator="q", ranges={"o": 0.5})
    ys = np.array([0.1, 0.4, 0.45, -0.9, 0.95])
    sat = plan_fixed(prog, FixedConfig.all_at(8, margin_bits=0))
    oq = sat.formats["o"]
    assert oq == QFormat(8, 7)  # range [−1, 1)
    run = run_fixed(sat, {"y": ys})
    n_over = int(np.sum(np.abs(2 * ys) >= 1.0))
    assert run.counters["store_overflow"] == n_over == 2
    assert run.outputs["o"][3, 0] == -1.0 and run.outputs["o"][4, 0] == oq.max_value
    wrap = plan_fixed(prog, FixedConfig.all_at(8, margin_bits=0, overflow="wrap"))
    runw = run_fixed(wrap, {"y": ys})
    assert runw.counters["store_overflow"] == 2
    # by hand: y ∈ Q(8,6) (range 1 is a power of two), y_int = floor(0.95·64) = 60;
    # c = 2 ∈ Q(8,5) → 64; acc bound 2·2 = 4 → Q(8,4); acc = (64·60) >> (5+6−4) = 30;
    # store Q4 → Q7: 30·8 = 240 ≥ 128 → wraps to 240 − 256
    assert wrap.formats["y"] == QFormat(8, 6)
    assert runw.raw_outputs["o"][4, 0] == 240 - 256


def test_input_overflow_counted():
    prog = small_delta_program()
    plan = plan_fixed(prog, FixedConfig(16, margin_bits=0))
    run = run_fixed(plan, {"y": [0.5, 3.0, -5.0]})  # y format Q(32,31): |y| < 1
    assert run.counters["input_overflow"] == 2


def test_missing_range_and_mixed_writers_raise():
    prog = Program(inputs=(Input("y"),), states=(), ops=(Affine("o", ((np.eye(1), "y"),)),),
                   outputs=("o",), T=1.0, operator="q")
    with pytest.raises(FixedPointError):
        plan_fixed(prog, FixedConfig(8))
    prog2 = Program(inputs=(Input("y", 1, 1.0),), states=(),
                    ops=(Affine("o", ((np.eye(1), "y"),), group="a"),
                         Affine("o", ((np.eye(1), "o"),), group="b")),
                    outputs=("o",), T=1.0, operator="q", ranges={"o": 1.0})
    with pytest.raises(FixedPointError):
        plan_fixed(prog2, FixedConfig(8, quantize_groups={"a"}))


def _observer_qp_program():
    """δ observer (group observer) + embedded QP (group mpc), a realistic mixed program."""
    from mpc_qp.condensed import delta_mpc
    from mpc_qp.settings import MPCSettings
    from mpc_qp.solvers import embedded_matrices

    Ad = np.array([[-12.8 / 2.55, 0.0], [1.0, 0.0]])
    Bd = np.array([[86 / 2.55], [0.0]])
    Cd = np.array([[0.0, 1.0]])
    T = 0.01
    qp = delta_mpc(Ad, Bd, Cd, None, T, MPCSettings(Ny=10, Nu=3), use_fault=False)
    data = embedded_matrices(qp, iters=30)
    names = [n for n, _, _ in qp.p_layout]
    blocks = {"x": "xh", "u_prev": "up", "r": "r"}
    terms = []
    for n, a, b in qp.p_layout:
        if n not in blocks:  # f_hat: no fault estimate in this program, its entry stays 0
            continue
        sel = np.zeros((qp.np_, b - a))
        sel[a:b, :] = np.eye(b - a)
        terms.append((sel, blocks[n]))
    assert {"x", "u_prev", "r"} <= set(names)
    L = np.array([[20.0], [10.0]])
    ops = [Affine("p", tuple(terms), group="mpc"), *qp_ops(data, "p", "u", group="mpc"),
           Affine("e", ((np.eye(1), "y"), (-Cd, "xh")), group="observer"),
           Affine("dx", ((Ad, "xh"), (Bd, "u"), (L, "e")), group="observer"),
           Integrate("xh", "dx", T, group="observer"),
           Affine("up", ((np.eye(1), "u"),), group="mpc")]
    return Program(inputs=(Input("y", 1, 1.0), Input("r", 1, 1.0)),
                   states=(State("xh", np.zeros((2, 1))), State("up", [[0.0]])),
                   ops=tuple(ops), outputs=("u",), T=T, operator="delta")


def _closed_loop(ctl, N=150):
    """Tiny closed loop on the δ plant so the fixed run is exercised on realistic signals."""
    Ad = np.array([[-12.8 / 2.55, 0.0], [1.0, 0.0]])
    Bd = np.array([[86 / 2.55], [0.0]])
    x = np.zeros((2, 1))
    us = []
    for k in range(N):
        r = 0.2 if k > 10 else 0.0
        u = ctl.step(x[1, 0], r)[0, 0]
        x = x + 0.01 * (Ad @ x + Bd * u)
        us.append(u)
    return np.array(us)


@pytest.fixture(scope="module")
def oqp():
    prog = _observer_qp_program()
    fc = FloatController(prog, track_ranges=True)
    u_float = _closed_loop(fc)
    return prog, fc.ranges(), u_float


@pytest.mark.parametrize("W", [32, 40, 64])
def test_wide_words_equal_float_to_rounding(oqp, W):
    prog, ranges, u_float = oqp
    plan = plan_fixed(prog, FixedConfig(W), ranges)
    ctl = FixedController(plan)
    u = _closed_loop(ctl)
    assert np.max(np.abs(u - u_float)) < 1e-6
    assert ctl.counters["overflows"] == 0


def test_short_words_differ_and_error_shrinks_with_bits(oqp):
    prog, ranges, u_float = oqp
    errs = []
    for W in (8, 12, 16, 24):
        u = _closed_loop(FixedController(plan_fixed(prog, FixedConfig(W), ranges)))
        errs.append(float(np.sqrt(np.mean((u - u_float) ** 2))))
    assert errs[0] > 0 and errs[-1] < errs[0] and errs[-1] < 1e-4


def test_quantize_groups_only_observer(oqp):
    prog, ranges, u_float = oqp
    plan = plan_fixed(prog, FixedConfig(8, quantize_groups={"observer"}), ranges)
    assert plan.domain["xh"] == "fixed" and plan.domain["qp_y"] == "float"
    assert plan.domain["u"] == "float"
    u = _closed_loop(FixedController(plan))
    u_all = _closed_loop(FixedController(plan_fixed(prog, FixedConfig(8), ranges)))
    assert np.max(np.abs(u - u_float)) > 0 and np.max(np.abs(u - u_all)) > 0
    # logged float ops carry no Q format, fixed ops do
    run = run_fixed(plan, {"y": [0.1, 0.2], "r": [0.2, 0.2]})
    kinds = {e[2]: e[4] is not None for e in run.log[0]}
    assert kinds["xh"] and not kinds["u"]


def test_fixed_loop_log_is_bit_true_replay(oqp):
    """Replaying the logged raw operands through the documented Affine arithmetic gives the
    logged results (what the C emitter's golden vectors rely on)."""
    prog, ranges, _ = oqp
    plan = plan_fixed(prog, FixedConfig(16), ranges)
    run = run_fixed(plan, {"y": [0.05, 0.1, 0.12], "r": [0.2, 0.2, 0.2]})
    byuid = {p.uid: p for p in plan.flat}
    step = run.log[2]
    last: dict[str, np.ndarray] = {}
    for e in step:
        uid, _, name, vals, _ = e
        if uid in byuid and name == getattr(byuid[uid], "out", None) and \
                type(byuid[uid]).__name__ == "AffinePlan" and not \
                any(t.scheduled for t in byuid[uid].terms):
            p = byuid[uid]
            if all(t.input in last for t in p.terms):
                acc = 0 if p.bias_acc is None else p.bias_acc[:, 0].astype(object)
                for t in p.terms:
                    x = [int(v) >> t.pre_shift for v in last[t.input]]
                    prod = [sum(int(c) * xv for c, xv in zip(row, x, strict=True))
                            for row in t.coef]
                    acc = acc + np.array([pv >> t.align_shift if t.align_shift >= 0
                                          else pv << -t.align_shift for pv in prod],
                                         dtype=object)
                sh = p.store_shift
                ref = [int(a) >> sh if sh >= 0 else int(a) << -sh for a in acc]
                lo, hi = p.out_q.min_int, p.out_q.max_int
                ref = [min(max(v, lo), hi) for v in ref]
                assert ref == [int(v) for v in vals], uid
        last[name] = vals
    assert run.log[2]


def test_float_run_ranges_feed_plan(oqp):
    prog, _, _ = oqp
    run = run_float(prog, {"y": [0.1] * 5, "r": [0.2] * 5})
    plan = plan_fixed(prog, FixedConfig(16), run.ranges)
    d = plan.describe()
    assert set(d["signals"]) == set(prog.signals)
    assert all(o["kind"] != "FloatOpPlan" for o in d["ops"])


@pytest.mark.parametrize("rounding", ROUNDINGS)
def test_clamp_bounds_never_exceed_the_float_limits(rounding: str) -> None:
    """Clamp limits ±0.2 are not representable in Q(8, 7): they are rounded inward in every
    rounding mode, so a clamped fixed-point value never leaves [−0.2, 0.2] (|Δu| ≤ Δu_max)."""
    prog = Program(inputs=(Input("y", 1, 0.9),), states=(),
                   ops=(Clamp("o", "y", -0.2, 0.2),), outputs=("o",), T=1.0, operator="q",
                   ranges={"o": 0.9})
    plan = plan_fixed(prog, FixedConfig.all_at(8, margin_bits=0, rounding=rounding))
    ys = np.linspace(-0.9, 0.9, 181)
    out = run_fixed(plan, {"y": ys}).outputs["o"][:, 0]
    lsb = plan.formats["o"].lsb
    assert np.all(np.abs(out) <= 0.2) and np.max(out) > 0.2 - lsb and np.min(out) < -0.2 + lsb
