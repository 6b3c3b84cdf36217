"""sbw_design.studies.wordlength: the δ/q word-length study on the closed loop.

Independent references: fxpmath (represented gains), Python integers written out from the
documented arithmetic contract (Q15 two steps through the closed-loop adapter), the float64
evaluator by finite differences (linearised loop), the separation of the loop spectrum into the
nominal-MPC loop (from the QP's K directly) and the Theorem 5.2 error dynamics
(lmi.certificate.error_matrix_52), the reference QP solver (daqp) run on the same scenario,
and the thesis_data tables.  The quantiser itself is tested against fxpmath value for value in
tests/test_fixed.py (random, ±max, half-LSB ties, huge values); not repeated here.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from fxpmath import Fxp

from codegen.exceptions import FixedPointError
from codegen.fixed import FixedConfig, QFormat
from codegen.floateval import FloatController
from codegen.laws import prediction_matrices
from codegen.linearize import closed_loop_matrix, controller_jacobian, read_gains
from codegen.program import Affine, Clamp, Input, Integrate, Program, State
from lmi.certificate import error_matrix_52
from sbw_design.control.adapter import LoopController, ProgramController
from sbw_design.control.controllers import build_program
from sbw_design.errors import InputError
from sbw_design.io import save_figure
from sbw_design.report.render_wordlength import sweep_figure
from sbw_design.sim.closedloop import simulate_loop
from sbw_design.studies.wordlength import (
    StudyConfig,
    _radius,
    evaluate,
    fixed_adapter,
    fixed_config,
    min_bits,
    prepare,
    thesis_rows,
)

CFG = StudyConfig(T=0.01, duration=3.0, bits=(8, 12, 16))


def _COLS(ctx):  # noqa: N802 - the p entries after x, u_prev, r and their input matrices
    return {"f_hat": ctx.model.E, "tau_a": ctx.model.Bt}


@pytest.fixture(scope="module")
def ctx():
    return prepare(CFG)


def test_float_delta_equals_q_and_loop_radius_equal(ctx):
    """The two realisations are the same controller in exact arithmetic."""
    a, b = ctx.floats["delta"], ctx.floats["q"]
    assert np.max(np.abs(a.delta_f - b.delta_f)) < 1e-9
    assert np.max(np.abs(a.u - b.u)) < 1e-7
    rd, _ = _radius(ctx.programs["delta"], ctx.model, None)
    rq, _ = _radius(ctx.programs["q"], ctx.model, None)
    assert rd < 1 and abs(rd - rq) < 1e-9


def test_unconstrained_law_equals_reference_qp_on_the_scenario(ctx):
    """Default law (closed form + saturation) = the reference QP solver's move on this run."""
    prog = build_program("delta-mpc", ctx.model, ctx.design["gains"], scheme="5.4",
                         settings=CFG.mpc_settings)
    ref = simulate_loop(ctx.plant, ProgramController(prog), ctx.scenario, T=CFG.T,
                        duration=CFG.duration, section=CFG.section)
    assert np.max(np.abs(ref.u - ctx.floats["delta"].u)) < 1e-8


@pytest.mark.parametrize("W,mode", [(32, "coefficients"), (40, "coefficients"), (40, "all")])
def test_wide_words_equal_float_to_rounding(ctx, W, mode):
    """Error at the level of coefficient rounding: the largest gain (|L| ≈ 1.2e3) has LSB
    2^(12−W); beyond ~32 bits the int64 evaluator multiplies two ~31-bit factors (fixed.py,
    contract step 1), so the bound stops shrinking at W = 32."""
    cfg = replace(CFG, mode=mode)
    tol = 2.0 ** (12 - min(W, 32))
    for op in ("delta", "q"):
        r = evaluate(ctx, cfg, op, W, with_fragility=False)
        assert r["error"] is None and r["overflows"] == 0
        assert r["rmse_vs_float"] < tol
        assert r["u_rmse_vs_float"] < 100 * tol
        ref = float(np.sqrt(np.mean(ctx.floats[op].error ** 2)))
        assert abs(r["rmse_tracking"] - ref) < tol
        rf, _ = _radius(ctx.programs[op], ctx.model, None)
        assert r["stable"] and abs(r["rho"] - rf) < 1e-6


def test_short_words_differ_from_float(ctx):
    r8 = evaluate(ctx, CFG, "delta", 8, with_fragility=False)
    r16 = evaluate(ctx, CFG, "delta", 16, with_fragility=False)
    assert r8["rmse_vs_float"] > 10 * r16["rmse_vs_float"] > 0


def _q15_program() -> Program:
    """Scalar δ observer x̂ ← x̂ + T·0.5(y − x̂), u = clamp(x̂, −0.1, 0.25), T = 0.25."""
    return Program(inputs=(Input("y", 1, 0.9), Input("r", 1, 0.9)),
                   states=(State("xh", [[0.0]], 0.9),),
                   ops=(Affine("e", ((np.eye(1), "y"), (-np.eye(1), "xh"))),
                        Affine("dxh", ((np.array([[0.5]]), "e"),)),
                        Integrate("xh", "dxh", 0.25),
                        Clamp("u", "xh", -0.1, 0.25)),
                   outputs=("u",), T=0.25, operator="delta",
                   ranges={"e": 0.9, "dxh": 0.9, "u": 0.9},
                   meta={"gain_terms": {"L": ("dxh", "e", 1.0, 0.0)}})


def test_hand_computed_two_steps_q15_through_the_loop_adapter():
    """All Q15 (W = 16, margin 0, floor); integers worked by hand from the contract:
    e: coefficients ±1 in Q(16,14), accumulator bound 2 → Fa = 13, products >> 16, store << 2;
    δx̂: 0.5 in Q(16,15), Fa = 15, product >> 15; T = 0.25 → 8192 in Q(16,15), inc >> 15."""
    ctl, plan = fixed_adapter(_q15_program(), FixedConfig.all_at(16, margin_bits=0,
                                                                  rounding="floor"), {})
    assert isinstance(ctl, LoopController) and ctl.fault_estimate is None
    assert all(plan.formats[s] == QFormat(16, 15) for s in ("y", "xh", "e", "dxh", "u"))
    xh, us = 0, []
    for yv in (0.6, -0.45):
        y = math.floor(yv * 2**15)                     # 19660, −14746
        e = 4 * (y // 4 + (-xh) // 4)                  # Q13 accumulator → Q15
        dx = e // 2                                    # 16384·e >> 15
        xh = xh + (8192 * dx) // 2**15                 # T·δx̂, floor
        us.append(min(max(xh, math.floor(-0.1 * 2**15)), math.floor(0.25 * 2**15)))
    assert us == [2457, 306]
    ctl.reset()
    got = [ctl.step(0.6, 0.0), ctl.step(-0.45, 0.0)]
    assert got == [u / 2**15 for u in us]
    assert ctl.counters["overflows"] == 0
    assert read_gains(_q15_program(), plan)["L"][0, 0] == 0.5  # "e" term of δx̂


def test_represented_gains_equal_fxpmath(ctx):
    """Gains read back from a 12-bit plan = fxpmath with the per-matrix rule
    I = ⌊log₂ max|M|⌋ + 2, F = W − I (rounding 'around' = fxpmath's)."""
    W = 12
    for op in ("delta", "q"):
        _, plan = fixed_adapter(ctx.programs[op], fixed_config(W), ctx.ranges[op])
        g = read_gains(ctx.programs[op], plan)
        T = CFG.T
        for name, M, scale in (("L", ctx.design["gains"]["L"], 1.0 if op == "delta" else T),
                               ("G", ctx.design["gains"]["G"], 1.0 if op == "delta" else T),
                               ("K", -ctx.design["gains"]["K"], 1.0)):
            v = np.asarray(M, dtype=float) * scale
            F = W - (math.floor(math.log2(np.max(np.abs(v)))) + 2)
            ref = np.asarray(Fxp(v, True, W, F, rounding="around").get_val(), dtype=float)
            want = -ref if name == "K" else ref / scale
            assert np.allclose(g[name].reshape(want.shape), want, rtol=0, atol=1e-12), name


def test_float_gains_read_back_equal_design(ctx):
    for op in ("delta", "q"):
        g = read_gains(ctx.programs[op], None)
        for k in ("K", "L", "G"):
            d = np.asarray(ctx.design["gains"][k], dtype=float)
            assert np.allclose(g[k].reshape(d.shape), d, rtol=1e-12, atol=0), (op, k)


def test_linearised_step_equals_float_evaluator_finite_differences(ctx):
    """S, U of the linear interpreter vs the real float evaluator, one step from perturbed
    states (tiny: every clamp inactive, QP multipliers 0)."""
    eps = 1e-7
    for op in ("delta", "q"):
        prog = ctx.programs[op]
        S, U, names = controller_jacobian(prog, None)
        ns = sum(s.size for s in prog.states)
        cols = []
        for j in range(S.shape[1]):
            z = np.zeros(S.shape[1])
            z[j] = eps
            states, k = [], 0
            for s in prog.states:
                states.append(replace(s, init=z[k:k + s.size].reshape(-1, 1)))
                k += s.size
            fc = FloatController(replace(prog, states=tuple(states)))
            u = fc.step(*z[ns:ns + 3])[0, 0]
            nxt = np.concatenate([fc.value(s.name)[:, 0] for s in prog.states])
            cols.append(np.concatenate([nxt, [u]]) / eps)
        num = np.array(cols).T
        assert np.allclose(num, np.vstack([S, U]), rtol=1e-6, atol=1e-6 * np.abs(num).max())


def test_loop_spectrum_is_nominal_mpc_plus_theorem52_error_dynamics(ctx):
    """Separation: eig(Φ) = eig(nominal MPC loop) ∪ eig(I + T A_err) ∪ {0} (u_prev)."""
    m, g, T = ctx.model, ctx.design["gains"], CFG.T
    prog = ctx.programs["delta"]
    Ku = next(op for op in prog.ops if getattr(op, "out", "") == "qp2_u1").terms[0][0]
    q = m.shift()
    n = m.A.shape[0]
    Kx, Ku_prev = Ku[:, :n], Ku[:, n:n + 1]
    nominal = np.block([[q.A + q.B @ Kx, q.B @ Ku_prev], [Kx, Ku_prev]])
    Aerr = error_matrix_52(m.A, m.B, m.C, g["K"], g["L"], g["G"])
    want = np.concatenate([np.linalg.eigvals(nominal),
                           np.linalg.eigvals(np.eye(Aerr.shape[0]) + T * Aerr), [0.0]])
    got = np.linalg.eigvals(closed_loop_matrix(prog, q.A, q.B, q.C))
    assert np.allclose(np.sort(np.abs(got)), np.sort(np.abs(want)), atol=1e-7)


def test_observer_in_fixed_point_delta_beats_q_at_fast_sampling():
    """T = 0.001, observer quantised (rest float64): δ beats q at 10, 12 and 16 bits
    (q coefficients crowd near 1). 8 bits is no δ-vs-q comparison under this protocol: T = 0.001
    is below the 8-bit LSB 2^-8 of any Q format with frac ≤ word, so T quantises to 0, every
    T·δx̂ underflows and the δ observer freezes (counted; the loop is not δ-stable), whatever
    the RMSE over a given run length says (docs/wordlength.md §4)."""
    cfg = StudyConfig(T=0.001, duration=1.0, quantize="observer", fragility=False)
    c = prepare(cfg)
    for W in (10, 12, 16):
        d = evaluate(c, cfg, "delta", W)
        q = evaluate(c, cfg, "q", W)
        assert d["rmse_vs_float"] < 0.5 * q["rmse_vs_float"], W
    d8 = evaluate(c, cfg, "delta", 8)
    _, plan = fixed_adapter(c.programs["delta"], fixed_config(8, quantize="observer"),
                            c.ranges["delta"])
    assert {p.T_int for p in plan.flat if type(p).__name__ == "IntegratePlan"
            and p.state in ("xh", "fh")} == {0}
    assert d8["counters"]["underflow"] > 0 and not d8["stable"]


def test_element_scaling_delta_beats_q_at_8_and_12_bits_fast_sampling():
    """The issue's claim under block-floating-point coefficients (--coef-scaling element, the
    generated C's storage): T = 0.001 keeps 8 significant bits instead of quantising to 0, so
    the δ observer runs at 8 bits and beats q (whose A_q = I + T·A_δ entries crowd near 1),
    at 8 and at 12 bits, with both loops δ-stable."""
    cfg = StudyConfig(T=0.001, duration=1.0, quantize="observer", fragility=False,
                      coef_scaling="element")
    c = prepare(cfg)
    for W in (8, 12):
        d = evaluate(c, cfg, "delta", W)
        q = evaluate(c, cfg, "q", W)
        assert d["stable"] and q["stable"], W
        assert d["rmse_vs_float"] < q["rmse_vs_float"], W


@pytest.mark.parametrize("W", [8, 16])
def test_element_scaling_keeps_W_significant_bits_per_gain(ctx, W):
    """Read-back gains under element scaling: every entry is the nearest W-bit block-float
    value of the float gain (|ĝ − g| ≤ 2^−(W−1)·2^⌊log₂|g|⌋, computed here independently)."""
    conf = fixed_config(W, quantize="all", coef_scaling="element")
    _, plan = fixed_adapter(ctx.programs["delta"], conf, ctx.ranges["delta"])
    q = read_gains(ctx.programs["delta"], plan)
    f = read_gains(ctx.programs["delta"], None)
    for name in ("L", "G", "K"):
        g, gq = f[name].ravel(), q[name].ravel()
        for a, b in zip(g, gq, strict=True):
            if a == 0:
                assert b == 0
                continue
            lsb = 2.0 ** (math.floor(math.log2(abs(a))) - (W - 2))
            assert abs(b - a) <= lsb / 2 + 1e-300, (name, a, b)


def test_fragility_holds_at_wide_words_and_margins_approach_float(ctx):
    d = ctx.design
    from sbw_design.studies.wordlength import fragility
    f_float = fragility(ctx.programs["delta"], ctx.model, "5.2", None,
                        lyapunov=d["lyapunov"], decay=d["decay"])
    assert f_float["holds"] and f_float["holds_decay"]
    r = evaluate(ctx, CFG, "delta", 32)
    f = r["fragility"]
    assert f["holds"] and abs(f["margin"] - f_float["margin"]) < 1e-6


def test_min_bits_is_the_first_passing_word(ctx):
    mb = min_bits(CFG, 0.002, lo=8, hi=20, ctx=ctx)
    for op in ("delta", "q"):
        sc = mb[op]["scanned"]
        assert all(not s["ok"] for s in sc[:-1])
        W = mb[op]["min_bits"]
        assert W is not None and sc[-1]["bits"] == W and sc[-1]["ok"]
        r = evaluate(ctx, CFG, op, W, with_fragility=False)
        assert r["rmse_vs_float"] <= 0.002 and r["stable"]
        if W > 8:
            r1 = evaluate(ctx, CFG, op, W - 1, with_fragility=False)
            assert r1["error"] or not (r1["rmse_vs_float"] <= 0.002 and r1["stable"])


def test_thesis_rows_are_the_printed_tables():
    assert thesis_rows("5.4")["delta"][12] == 0.0234
    assert thesis_rows("5.3")["q"][16] == 0.0230
    assert thesis_rows("5.5")["q"][4] == 0.298


def test_plot_sweep_writes_png(tmp_path, ctx):
    rows = [evaluate(ctx, CFG, op, b, with_fragility=False) for op in ("delta", "q")
            for b in (8, 12)]
    p = save_figure(sweep_figure(rows, thesis=thesis_rows("5.4")), tmp_path / "wl.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [f.name for f in tmp_path.iterdir()] == ["wl.png"]


@pytest.mark.parametrize("kw", [{"bits": (1,)}, {"bits": (65,)}, {"bits": ("x",)},
                                {"bits": ()}, {"scheme": "5.9"}, {"mode": "exact"},
                                {"quantize": "plant"}, {"T": -0.01}, {"duration": 0.0},
                                {"law": "lqr"}, {"Nu": 30, "Ny": 20}])
def test_bad_settings_raise_input_error(kw):
    with pytest.raises(InputError):
        StudyConfig(**kw)


def test_bad_formats():
    with pytest.raises(InputError):
        fixed_config(63, "all")
    with pytest.raises(FixedPointError):
        QFormat(8, 9)  # frac > word
    with pytest.raises(InputError):
        min_bits(CFG, -1.0)


def test_prediction_law_matrices_and_delta_dynamic_range(ctx):
    """Thesis-form law: Γ_Ny W_δ = C_c (samples = Γ · δ-derivatives, 5-46), K W + K_e = Ku_p
    (the embedded method's unconstrained move) for both operators; ‖W_δ‖ grows like ‖A_δ‖^Ny,
    so at 16 bits the δ form is not realisable while q is."""
    from mpc_qp.condensed import binomial_matrix
    from mpc_qp.solvers import embedded_matrices

    prog = build_program("delta-mpc", ctx.model, ctx.design["gains"], scheme="5.4",
                         settings=CFG.mpc_settings)
    qp = next(op for op in prog.ops if type(op).__name__ == "QPSolve").qp
    Ku = embedded_matrices(qp, 1).Ku_p
    Wd, Kd, Ked = prediction_matrices(qp, ctx.model.A, ctx.model.C, _COLS(ctx), "delta")
    Wq, Kq, Keq = prediction_matrices(qp, ctx.model.A, ctx.model.C, _COLS(ctx), "q")
    assert np.allclose(binomial_matrix(qp.Ny, CFG.T) @ Wd, qp.pred.Cc, atol=1e-12)
    for K, W, Ke in ((Kd, Wd, Ked), (Kq, Wq, Keq)):
        assert np.allclose(K @ W + Ke, Ku, rtol=0, atol=1e-12 * np.abs(Ku).max())
    An = np.linalg.norm(ctx.model.A, 2)
    assert np.abs(Wd).max() > 0.1 * An ** qp.Ny and np.abs(Wq).max() <= 1.0 + 1e-12
    cfg = replace(CFG, law="prediction", fragility=False)
    c = prepare(cfg)
    assert evaluate(c, cfg, "delta", 16)["error"].startswith("not realisable")
    rq = evaluate(c, cfg, "q", 16)
    assert rq["error"] is None and rq["rmse_vs_float"] < 0.01


def test_split_p_is_the_same_law_with_per_source_formats(ctx):
    """--split-p: Ku_p applied to p's sources; float run identical, p no longer a signal, and
    at 8 bits the sources keep their own formats (r finer than p's τ_a-set format)."""
    cfg = replace(CFG, split_p=True, fragility=False)
    c = prepare(cfg, gains=ctx.design["gains"])
    for op in ("delta", "q"):
        assert "p" not in c.programs[op].signals and "p" in ctx.programs[op].signals
        assert np.max(np.abs(c.floats[op].u - ctx.floats[op].u)) < 1e-10
    _, packed = fixed_adapter(ctx.programs["q"], fixed_config(8), ctx.ranges["q"])
    _, split = fixed_adapter(c.programs["q"], fixed_config(8), c.ranges["q"])
    assert packed.formats["p"].frac < split.formats["r"].frac
