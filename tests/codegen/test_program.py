"""codegen.program validation and the float64 evaluator.

Independent references: plain numpy recursions written out in the test, and
``mpc_qp.solvers.embedded_solve`` for the QP macro.
"""

from __future__ import annotations

import numpy as np
import pytest

from codegen.exceptions import InputsError, ProgramError
from codegen.floateval import FloatController, run_float
from codegen.program import (
    Affine,
    Assign,
    Clamp,
    Input,
    Integrate,
    Loop,
    Program,
    State,
    qp_ops,
    sub,
)

A_d = np.array([[-12.8 / 2.55, 0.0], [1.0, 0.0]])  # sbw2 continuous A as a stand-in rate map
B_d = np.array([[86 / 2.55], [0.0]])
C = np.array([[0.0, 1.0]])
L = np.array([[5.0], [2.0]])
K = np.array([[-0.3, -1.2]])
T = 0.01


def observer_program(operator: str = "delta") -> Program:
    """δ-form observer + state feedback + saturation; q form with A_q = I + T A_δ."""
    ops: list = [
        Affine("e", ((np.eye(1), "y"), (-C, "xh"))),
        Affine("u", ((K, "xh"), (np.eye(1), "r")), group="ftc"),
        Clamp("u", "u", -2.5, 2.5, group="ftc"),
    ]
    if operator == "delta":
        ops += [Affine("dx", ((A_d, "xh"), (B_d, "u"), (L, "e")), group="observer"),
                Integrate("xh", "dx", T, group="observer")]
    else:
        ops += [Affine("xh", ((np.eye(2) + T * A_d, "xh"), (T * B_d, "u"), (T * L, "e")),
                       group="observer")]
    return Program(inputs=(Input("y", 1, 1.0), Input("r", 1, 1.0)),
                   states=(State("xh", np.array([[0.1], [-0.05]])),),
                   ops=tuple(ops), outputs=("u",), T=T, operator=operator)


def reference_loop(y: np.ndarray, r: np.ndarray, operator: str) -> np.ndarray:
    xh = np.array([[0.1], [-0.05]])
    us = []
    for yk, rk in zip(y, r, strict=True):
        e = yk - (C @ xh)[0, 0]
        u = min(max((K @ xh)[0, 0] + rk, -2.5), 2.5)
        if operator == "delta":
            xh = xh + T * (A_d @ xh + B_d * u + L * e)
        else:
            xh = (np.eye(2) + T * A_d) @ xh + T * B_d * u + T * L * e
        us.append(u)
    return np.array(us)


def test_float_matches_hand_recursion_both_operators():
    rng = np.random.default_rng(1)
    y, r = rng.normal(size=200) * 0.3, np.sin(np.arange(200) * 0.05)
    for op in ("delta", "q"):
        run = run_float(observer_program(op), {"y": y, "r": r})
        ref = reference_loop(y, r, op)
        np.testing.assert_allclose(run.outputs["u"][:, 0], ref, rtol=0, atol=1e-12)
    d = run_float(observer_program("delta"), {"y": y, "r": r}).outputs["u"]
    q = run_float(observer_program("q"), {"y": y, "r": r}).outputs["u"]
    np.testing.assert_allclose(d, q, atol=1e-9)  # same controller, two realisations


def test_controller_step_reset_and_ranges():
    prog = observer_program()
    ctl = FloatController(prog, track_ranges=True)
    u1 = [ctl.step(0.1, 0.2)[0, 0] for _ in range(5)]
    ctl.reset()
    u2 = [ctl.step(y=0.1, r=0.2)[0, 0] for _ in range(5)]
    assert u1 == u2
    rg = ctl.ranges()
    assert rg["y"] == pytest.approx(0.1) and rg["r"] == pytest.approx(0.2)
    assert rg["xh"] >= 0.1
    with pytest.raises(InputsError):
        ctl.step(0.1)
    with pytest.raises(InputsError):
        ctl.step(0.1, 0.2, bogus=1.0)
    with pytest.raises(InputsError):
        ctl.step(np.zeros(2), 0.2)


def test_trace_and_ranges_cover_loop_iterations():
    # x ← 2 x three times inside a loop: the max over writes is 8·x0, the end value too
    prog = Program(inputs=(Input("a", 1),), states=(State("x", [[1.0]]),),
                   ops=(Affine("t", ((np.eye(1), "x"),)),
                        Loop((Affine("t", ((2 * np.eye(1), "t"),)),), 3),
                        Affine("o", ((np.eye(1), "t"), (np.eye(1), "a"))),
                        Clamp("o", "o", -5.0, 5.0)),
                   outputs=("o",), T=1.0, operator="q")
    run = run_float(prog, {"a": [-1.0, 0.0]})
    np.testing.assert_array_equal(run.outputs["o"][:, 0], [5.0, 5.0])
    assert run.ranges["t"] == 8.0
    assert run.ranges["o"] == 8.0  # pre-clamp value is a stored quantity too
    np.testing.assert_array_equal(run.trace["t"][:, 0], [8.0, 8.0])


@pytest.mark.parametrize("make", [
    lambda: Program((Input("y"),), (), (Affine("u", ((np.eye(2), "y"),)),), ("u",), 0.01, "q"),
    lambda: Program((Input("y"),), (), (Affine("u", ((np.eye(1), "z"),)),), ("u",), 0.01, "q"),
    lambda: Program((Input("y"),), (), (Affine("y", ((np.eye(1), "y"),)),), ("y",), 0.01, "q"),
    lambda: Program((Input("y"),), (), (Affine("u", ((np.eye(1), "y"),)),), ("v",), 0.01, "q"),
    lambda: Program((Input("y"),), (), (Affine("u", ((np.eye(1), "y"),)),), ("u",), 0.01, "z"),
    lambda: Program((Input("y"),), (), (Affine("u", ((np.eye(1), "y"),)),), ("u",), -1.0, "q"),
    lambda: Program((Input("y"),), (), (Integrate("y", "y", 0.1),), ("y",), 0.01, "q"),
    lambda: Program((Input("y"),), (), (Clamp("u", "y", 1.0, -1.0),), ("u",), 0.01, "q"),
    lambda: Program((Input("y"),), (State("y", [[0.0]]),), (Assign("u", "y"),), ("u",), 1, "q"),
    lambda: Program((Input("y", 2),), (), (Affine("u", ((np.ones(3), "y"),)),), ("u",), 1, "q"),
    lambda: Program((Input("y", 2),), (), (Loop((Affine("u", ((np.ones(3), "y"),)),), 2),),
                    ("u",), 1, "q"),
    lambda: Affine("u", ((np.array([[np.nan]]), "y"),)),
    lambda: Affine("u", ()),
    lambda: Affine("1u", ((np.eye(1), "y"),)),
    lambda: Loop((), 3),
    lambda: Loop((Assign("a", "b"),), 0),
])
def test_malformed_programs_raise_program_error(make):
    with pytest.raises(ProgramError):
        make()


def test_program_is_immutable_and_flat_groups():
    prog = observer_program()
    M = prog.ops[1].terms[0][0]
    with pytest.raises(ValueError):
        M[0, 0] = 1.0
    flat = list(prog.flat())
    assert [f.uid for f in flat] == ["0", "1", "2", "3", "4"]
    assert prog.groups == {"", "ftc", "observer"}
    assert prog.sizes["dx"] == 2 and prog.signals[:3] == ("y", "r", "xh")


def test_sub_helper():
    prog = Program((Input("a", 2), Input("b", 2)), (), (sub("d", "a", "b", 2),), ("d",), 1.0, "q")
    run = run_float(prog, {"a": [[1.0, 2.0]], "b": [[0.5, 4.0]]})
    np.testing.assert_array_equal(run.outputs["d"], [[0.5, -2.0]])


def _qp():
    from mpc_qp.condensed import delta_mpc
    from mpc_qp.settings import MPCSettings

    Ad = np.array([[-12.8 / 2.55, 0.0], [1.0, 0.0]])
    Bd = np.array([[86 / 2.55], [0.0]])
    return delta_mpc(Ad, Bd, np.array([[0.0, 1.0]]), Bd, 0.01, MPCSettings(Ny=10, Nu=3))


def test_qp_macro_equals_embedded_solve():
    from mpc_qp.solvers import embedded_matrices, embedded_solve

    qp = _qp()
    data = embedded_matrices(qp, iters=60)
    npar = qp.np_
    ops = qp_ops(data, "p", "u")
    prog = Program((Input("p", npar),), (), tuple(ops), ("u",), 0.01, "delta")
    ctl = FloatController(prog)
    rng = np.random.default_rng(7)
    for _ in range(20):
        p = rng.normal(size=(npar, 1)) * 0.5
        p[qp.slice_of("u_prev")] = rng.uniform(-2.5, 2.5)
        u_ref = embedded_solve(data, p)
        u = ctl.step(p)[0, 0]
        assert u == pytest.approx(u_ref, abs=1e-9)
