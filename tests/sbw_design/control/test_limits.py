"""Declared state limits of the MPC controllers (sbw_design.control.limits).

The limits are in-place clamps of the nominal model and observer states (scheme 5.4: δ-MPC,
q-MPC, minimax) or of the observer state (classic MPC).  Checked against
things they do not compute themselves: (1) a float run of the controller with adversarial
random inputs anywhere in their declared ranges never brings a reachability-limited entry past
half its limit (the limit is 2 × the codegen.ranges bound, so the bound itself is tested);
(2) the thesis closed-loop scenarios (section 5.4) give the same trajectories bit for bit with
and without the limits (they never bind in normal operation); (3) the nominal angle, which no
bound holds, gets the physical limit 2 × ANGLE_MAX.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from codegen.floateval import FloatController
from codegen.program import Clamp, expand_qp
from sbw_design.control.adapter import ProgramController
from sbw_design.control.controllers import ANGLE_MAX, TAU_MAX, build_program
from sbw_design.control.limits import MARGIN
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin
from sbw_design.sim.closedloop import simulate_loop
from sbw_design.sim.faults import scenario_names
from sbw_design.sim.run import design_gains

T = 0.01
#: controller → (theorem of its gains, the states it limits)
LIMITED = {"delta-mpc": ("5.2", ("xn", "xh", "fh")), "q-mpc": ("5.2", ("xn", "xh", "fh")),
           "minimax": ("5.3", ("xn", "xh", "fh")), "classic-mpc": ("5.2", ("xh",))}


@pytest.fixture(scope="module", params=sorted(LIMITED))
def program(request: pytest.FixtureRequest):
    p = builtin("sbw2")
    theorem = LIMITED[request.param][0]
    return build_program(request.param, c2delta(p, T), design_gains(theorem, p, T))


def _limited(prog) -> tuple[str, ...]:
    return LIMITED[prog.meta["controller"]][1]


def _is_limit(prog, op) -> bool:
    """An in-place clamp of a state (a declared state limit)."""
    return (isinstance(op, Clamp) and op.inp == op.out
            and op.out in {s.name for s in prog.states})


def _limits(prog) -> dict[str, np.ndarray]:
    return {op.out: np.asarray(op.hi, dtype=float)[:, 0] for op in prog.ops
            if _is_limit(prog, op)}


def _without_limits(prog):
    return replace(prog, ops=tuple(op for op in prog.ops if not _is_limit(prog, op)))


def test_every_nominal_and_observer_state_is_limited(program) -> None:
    lim = _limits(program)
    assert set(lim) == set(_limited(program))
    if "xn" in lim:
        assert lim["xn"][1] == pytest.approx(MARGIN * ANGLE_MAX)  # the unbounded angle
    ops = [op for op in program.ops if _is_limit(program, op)]
    assert all(np.array_equal(np.asarray(op.lo), -np.asarray(op.hi)) for op in ops)


def test_random_inputs_in_range_stay_within_half_the_reachability_limits(program) -> None:
    lim = _limits(program)
    ctl = FloatController(expand_qp(program))
    rng = np.random.default_rng(5)
    peak = {n: np.zeros_like(v) for n, v in lim.items()}
    for k in range(3000):
        # piecewise-constant extremes (what drives a linear system furthest) and noise
        hold = (k // 150) % 2 == 0
        y = ANGLE_MAX * (np.sign(rng.standard_normal()) if hold else rng.uniform(-1, 1))
        tau = TAU_MAX * (1.0 if (k // 300) % 2 else -1.0) * rng.uniform(0.8, 1.0)
        ctl.step(y=[y], r=[rng.uniform(-ANGLE_MAX, ANGLE_MAX)], tau=[tau])
        for n in lim:
            peak[n] = np.maximum(peak[n], np.abs(ctl.value(n)[:, 0]))
    for n in set(_limited(program)) - {"xn"}:
        assert np.all(peak[n] <= lim[n] / MARGIN), (n, peak[n], lim[n])
    if "xn" in lim:
        assert peak["xn"][0] <= lim["xn"][0] / MARGIN
    assert np.all(peak["xh"] > 0.05 * lim["xh"])  # the inputs did excite the observer


@pytest.mark.slow
@pytest.mark.parametrize("name", scenario_names("5.4"))
def test_limits_never_bind_in_the_thesis_scenarios(program, name: str) -> None:
    p = builtin("sbw2")
    runs = [simulate_loop(p, ProgramController(expand_qp(prog)), name, T=T, duration=5.0)
            for prog in (program, _without_limits(program))]
    assert np.array_equal(runs[0].u, runs[1].u)
    assert np.array_equal(runs[0].delta_f, runs[1].delta_f)
    # classic MPC has no fault estimate (NaN throughout)
    assert np.array_equal(runs[0].fault_estimate, runs[1].fault_estimate, equal_nan=True)
