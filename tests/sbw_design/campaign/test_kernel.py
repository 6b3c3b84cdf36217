"""Compiled closed-loop kernel against the Python reference on the same controller.

Tolerance (docs/campaign.md §6): |Δδ_f| ≤ 1e-9 rad, |Δu| ≤ 1e-7 V, metrics to 1e-9
relative. The kernel and the reference run the same operations on the same doubles; only the
summation order of small matrix-vector products differs (numpy/BLAS vs the C loops, CasADi's
expression order vs FloatController's), ~1e-16 relative per op, carried by a stable loop.
``qp = "fgm"``: the reference is the Python run of the same expanded program; its difference
to the DAQP reference is the embedded method's truncation error, reported separately (looser
bound). ``qp = "exact"``: the reference is the same program with the exact active-set QP in
Python (the C solver's twin), and the kernel also meets the tolerance against DAQP.
"""

from __future__ import annotations

import numpy as np
import pytest

from codegen.program import expand_qp
from mpc_qp.settings import MPCSettings
from sbw_design.campaign.runner import EvaluatorController
from sbw_design.control.adapter import ProgramController
from sbw_design.control.controllers import build_program
from sbw_design.errors import InputError
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin
from sbw_design.model.vehicle import passenger_car
from sbw_design.sim.closedloop import simulate_loop, summarize
from sbw_design.sim.faults import scenario
from sbw_design.sim.kernel import compile_loop, simulate_kernel
from sbw_design.sim.kernel_ops import ExactQPController
from sbw_design.sim.run import design_gains

ATOL_Y, ATOL_U, RTOL_METRIC = 1e-9, 1e-7, 1e-9
THEOREM = {"delta-mpc": "5.2", "classic-mpc": "5.2", "minimax": "5.3", "q-mpc": "5.2"}
THEOREM_53 = {"delta-mpc": "5.1", "q-mpc": "5.1", "classic-mpc": "5.1", "minimax": "5.3"}


def program(controller: str, T: float, scheme: str = "5.4", settings=None):
    p = builtin("sbw2")
    th = (THEOREM if scheme == "5.4" else THEOREM_53).get(controller)
    g = design_gains(th, p, T) if th else None
    return build_program(controller, c2delta(p, T), g, scheme=scheme, settings=settings)


def compare(prog, sc, T, duration, qp="fgm", **kw):
    p = builtin("sbw2")
    if qp == "fgm":
        ex = expand_qp(prog)
        ref = simulate_loop(p, ProgramController(ex), sc, T=T, duration=duration, **kw)
        got = simulate_kernel(p, compile_loop(ex), sc, T=T, duration=duration, **kw)
    else:
        ctl = EvaluatorController(ExactQPController(prog))
        ref = simulate_loop(p, ctl, sc, T=T, duration=duration, **kw)
        got = simulate_kernel(p, compile_loop(prog, qp="exact"), sc, T=T, duration=duration,
                              **kw)
        assert got.qp_failures == ref.qp_failures
    assert np.max(np.abs(got.delta_f - ref.delta_f)) <= ATOL_Y
    assert np.max(np.abs(got.u - ref.u)) <= ATOL_U
    np.testing.assert_allclose(got.fault_estimate, ref.fault_estimate, atol=ATOL_U)
    np.testing.assert_allclose(got.tau_a, ref.tau_a, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got.tau_f, ref.tau_f, rtol=1e-9, atol=1e-9)
    for a, b in ((got.beta, ref.beta), (got.yaw_rate, ref.yaw_rate)):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    sa, sb = summarize(got), summarize(ref)
    for k in ("mae", "rmse", "sd"):
        assert sa["metrics"][k] == pytest.approx(sb["metrics"][k], rel=RTOL_METRIC)
    assert got.nonfinite_u == ref.nonfinite_u
    return got, ref


@pytest.mark.parametrize(("controller", "T", "name", "section", "scheme"), [
    ("delta-mpc", 0.01, "f3", "5.4", "5.4"),  # loss of effectiveness, 10 substeps per sample
    ("delta-mpc", 0.01, "f2", "5.3", "5.3"),  # Theorem 5.1 observer + δ-MPC
    ("q-mpc", 0.01, "f1", "5.4", "5.4"),      # shift realisation
    ("classic-mpc", 0.005, "f2", "5.4", "5.4"),  # no fault estimate, 5 substeps
    ("pd", 0.001, "f1", "5.3", "5.4"),           # one substep, stick-slip at every reversal
    ("minimax", 0.01, "table5-3", "5.5", "5.4"),  # no vehicle, A varied, disturbance v
])
@pytest.mark.parametrize("qp", ["fgm", "exact"])
def test_kernel_equals_the_python_run_of_the_same_program(controller, T, name, section, scheme,
                                                          qp):
    got, ref = compare(program(controller, T, scheme), scenario(name, section), T, 2.0, qp)
    slip = np.isclose(np.abs(ref.tau_f), 2.8, rtol=1e-12)
    assert slip.any() and (~slip).any()  # both friction modes occur


def test_kernel_with_output_noise_saturation_and_tyre_variants():
    sc = scenario("f1", "5.4")
    import dataclasses

    sc = dataclasses.replace(sc, output_noise_sd=2e-4)
    veh = passenger_car(20.0, tyre="linear", aligning="tyre")
    for qp in ("fgm", "exact"):
        compare(program("delta-mpc", 0.005), sc, 0.005, 1.0, qp, seed=7, saturate=True,
                vehicle=veh)


@pytest.mark.parametrize("qp", ["fgm", "exact"])
def test_kernel_with_the_constraints_active_most_of_the_time(qp):
    # Table 5-3's Ny = 6, Nu = 2: the MPC loop is unstable and rides the |u|, |Δu| limits
    got, ref = compare(program("delta-mpc", 0.01, settings=MPCSettings(Ny=6, Nu=2)),
                       scenario("table5-3", "5.5"), 0.01, 3.0, qp)
    active = np.isclose(np.abs(ref.du), 0.2) | np.isclose(np.abs(ref.u), 2.5)
    assert active.mean() > 0.5


def test_exact_qp_kernel_meets_the_tolerance_against_daqp_with_active_limits():
    prog = program("delta-mpc", 0.01, settings=MPCSettings(Ny=6, Nu=2))
    p, sc = builtin("sbw2"), scenario("table5-3", "5.5")
    daqp = simulate_loop(p, ProgramController(prog, qp_solver="daqp"), sc, T=0.01, duration=3.0)
    got = simulate_kernel(p, compile_loop(prog, qp="exact"), sc, T=0.01, duration=3.0)
    assert np.max(np.abs(got.delta_f - daqp.delta_f)) <= ATOL_Y
    assert np.max(np.abs(got.u - daqp.u)) <= ATOL_U
    assert got.qp_failures == 0


def test_fgm_kernel_against_daqp_is_the_embedded_qp_error():
    T = 0.01
    prog = program("delta-mpc", T)
    p, sc = builtin("sbw2"), scenario("f1", "5.4")
    daqp = simulate_loop(p, ProgramController(prog, qp_solver="daqp"), sc, T=T, duration=3.0)
    got = simulate_kernel(p, compile_loop(prog), sc, T=T, duration=3.0)
    du = float(np.max(np.abs(got.u - daqp.u)))
    assert du < 1e-3  # 40 restarted iterations: measured ~1e-13 V here, far inside 1 mV
    assert summarize(got)["metrics"]["mae"] == pytest.approx(
        summarize(daqp)["metrics"]["mae"], rel=1e-3)


def test_kernel_refuses_another_period_and_is_built_once(kernel_cache):
    loop = compile_loop(program("pd", 0.01))
    with pytest.raises(InputError) as ei:
        simulate_kernel(builtin("sbw2"), loop, "f1", T=0.005, duration=1.0)
    assert ei.value.field == "T"
    mtime = loop.library.stat().st_mtime_ns
    again = compile_loop(program("pd", 0.01))
    assert again.library == loop.library and again.library.stat().st_mtime_ns == mtime
    assert loop.library.parent == kernel_cache
