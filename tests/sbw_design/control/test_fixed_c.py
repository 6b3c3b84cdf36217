"""Fixed-point C (codegen.fixed_c) against the Python bit-true evaluator (codegen.fixed).

Two independent implementations of the arithmetic contract of codegen/fixed.py -- the numpy
evaluator FixedController and the generated integer-only C99 -- must give the *same integers*
on every step (zero tolerance): golden vectors compiled into the harness (host gcc with strict
warnings, the address/undefined sanitizer build, Cortex-M4 under qemu mps2-an386), and random
input sequences (hypothesis) replayed through the host binary as "y r tau" rows of doubles, which
also checks sbw_from_double against codegen.fixed.quantize_int.  Controllers: the δ-MPC FTC
(scheme 5.4, sbw2, T = 0.01 s, gains from the repaired Theorem 5.2), the q-MPC and the PD
baseline; both overflow modes and four rounding modes, with ranges shrunk so that
saturation/wrap really happens (counted by the evaluator).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import codegen.fixed_c as fixed_c
import codegen.fixed_c_ops as fixed_c_ops
from codegen.build import golden_inputs
from codegen.exceptions import FixedPointError, ProgramError
from codegen.fixed import FixedConfig, FixedController
from codegen.fixed_c import emit_fixed_c, fill_ranges, fixed_c_plan, target_config
from codegen.program import expand_qp
from sbw_design.control.controllers import build_program, required_theorem
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin
from sbw_design.sim.run import design_gains

from .c_dirs import corrupted_copy, make

T = 0.01
ITERS = 20  # QP iterations: few, to keep the Python evaluator fast
N_VEC = 120
HAVE_ARM = shutil.which("arm-none-eabi-gcc") is not None
HAVE_QEMU = shutil.which("qemu-system-arm") is not None


@pytest.fixture(scope="module")
def model():
    return c2delta(builtin("sbw2"), T)


@pytest.fixture(scope="module")
def gains(model):
    return design_gains(required_theorem("delta-mpc", "5.4"), builtin("sbw2"), T)


@pytest.fixture(scope="module")
def dmpc(model, gains):
    return build_program("delta-mpc", model, gains, scheme="5.4")  # QPSolve left in




def _check_pass(r: subprocess.CompletedProcess[str], n: int = N_VEC) -> None:
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count(f"{n} steps, bit-exact, 0 mismatches") >= 1, r.stdout
    assert "FAIL" not in r.stdout
    assert "runtime error" not in r.stderr and "AddressSanitizer" not in r.stderr, r.stderr


@pytest.fixture(scope="module")
def out16(dmpc, tmp_path_factory):
    return emit_fixed_c(dmpc, None, None, tmp_path_factory.mktemp("f16") / "out", "c-fixed16",
                        n_vectors=N_VEC, seed=3, qp_iters=ITERS)


@pytest.fixture(scope="module")
def out32(dmpc, tmp_path_factory):
    return emit_fixed_c(dmpc, None, None, tmp_path_factory.mktemp("f32") / "out", "c-fixed32",
                        n_vectors=N_VEC, seed=3, qp_iters=ITERS)


@pytest.fixture(scope="module")
def built16(out16):
    r = make(out16, "test")  # host + sanitizer builds, both run the golden vectors
    return out16, r


@pytest.fixture(scope="module")
def built32(out32):
    return out32, make(out32, "test")


# --------------------------------------------------------------------------------------------
# golden vectors: δ-MPC FTC at both targets, host + sanitizers
# --------------------------------------------------------------------------------------------


def test_dmpc_fixed16_bit_exact_host_and_sanitizers(built16):
    d, r = built16
    _check_pass(r)
    assert r.stdout.count("PASS") == 2  # host and -fsanitize=address,undefined
    h = (d / "sbw_ctrl.h").read_text()
    assert "typedef int16_t sbw_real;" in h


def test_dmpc_fixed32_bit_exact_host_and_sanitizers(built32):
    d, r = built32
    _check_pass(r)
    assert r.stdout.count("PASS") == 2
    assert "typedef int32_t sbw_real;" in (d / "sbw_ctrl.h").read_text()


def test_golden_outputs_are_not_trivial(out16, out32):
    """The golden u sequence moves (the QP and saturation are exercised, not a constant)."""
    for d in (out16, out32):
        g = (d / "sbw_golden.c").read_text().split("sbw_golden_u[", 1)[1]
        vals = [int(v) for v in g.split("{", 1)[1].split("}", 1)[0].replace("\n", "").split(",")]
        assert len(vals) == N_VEC and len(set(vals)) > 20


def test_step_is_integer_only_and_static(out16, out32):
    """No floating point, heap or non-const tables in the step's translation unit."""
    for d in (out16, out32):
        c = (d / "sbw_ctrl.c").read_text()
        for word in ("double", "float", "malloc", "free(", "math.h"):
            assert word not in c, word
        tables = [ln for ln in c.splitlines() if ln.rstrip().endswith("] = {")]
        assert tables and all(ln.startswith("static const int") for ln in tables)


def test_corrupted_golden_fails(out16, tmp_path):
    # one LSB: the comparison has zero tolerance
    d = corrupted_copy(out16, tmp_path / "bad", lambda v: str(int(v) + 1))
    r = make(d, "test")
    assert r.returncode != 0
    assert "FAIL" in r.stdout and "step 0 u[0]" in r.stdout


# --------------------------------------------------------------------------------------------
# random input sequences through the host binary (compiled once per module)
# --------------------------------------------------------------------------------------------


def _replay(d: Path, rows: np.ndarray, tmp: Path, binary: str = "host") -> np.ndarray:
    f = tmp / "rows.txt"
    f.write_text("".join(" ".join(repr(float(v)) for v in row) + "\n" for row in rows))
    r = subprocess.run([str(d / "build" / binary / "test_main"), str(f)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "runtime error" not in r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == rows.shape[0]
    return np.array([[float(x) for x in ln.split()] for ln in lines])


def _check_inputs(plan, rows: np.ndarray, out: np.ndarray) -> None:
    """The raw inputs the C step got (sbw_in_from_double, one Q format per channel) equal
    codegen.fixed.quantize_int's in each input's own format."""
    cfg = plan.config
    names = plan.program.input_names  # y, r, tau: the harness's channel order
    want = np.column_stack([plan.formats[n].to_int(rows[:, j], cfg.rounding, cfg.overflow)
                            for j, n in enumerate(names)])
    np.testing.assert_array_equal(out[:, 2:].astype(np.int64), want)


def _reference(plan, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    fc = FixedController(plan)
    names = plan.program.input_names  # y first, then r, tau (the harness's row order)
    raw, val = [], []
    for row in rows:
        kw = dict(zip(names, row, strict=True))
        raw.append(int(np.asarray(fc.step_raw(**kw)).reshape(-1)[0]))
        val.append(float(plan.formats[plan.program.outputs[0]].to_float(raw[-1])))
    return np.array(raw), np.array(val)


@st.composite
def input_rows(draw, n_in: int, lsb: float):
    """Rows of doubles: staircases up to ±1.5 rad / ±600 N·m (beyond the I/O range, so the
    conversion saturates/wraps) and exact ties k/2 LSB (rounding modes differ there)."""
    n = draw(st.integers(5, 40))
    amp = [1.5] * (n_in - 1) + [600.0]
    rows = []
    while len(rows) < n:
        hold = draw(st.integers(1, 8))
        if draw(st.booleans()):
            base = [draw(st.floats(-a, a, allow_nan=False)) for a in amp]
        else:
            base = [draw(st.integers(-2000, 2000)) * 0.5 * lsb for _ in amp]
        rows += [base] * hold
    return np.array(rows[:n])


@pytest.fixture(scope="module")
def host16(built16):
    return built16[0]


@pytest.fixture(scope="module")
def plan16(dmpc):
    return fixed_c_plan(dmpc, None, None, "c-fixed16", ITERS)


@settings(max_examples=6, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_sequences_fixed16(host16, plan16, tmp_path, data):
    plan = plan16
    lsb = 2.0 ** -plan.formats["y"].frac
    rows = data.draw(input_rows(3, lsb))
    out = _replay(host16, rows, tmp_path)
    raw, val = _reference(plan, rows)
    np.testing.assert_array_equal(out[:, 0].astype(np.int64), raw)
    np.testing.assert_array_equal(out[:, 1], val)  # sbw_to_double is exact
    _check_inputs(plan, rows, out)


def test_two_column_rows_mean_tau_zero(host16, plan16, tmp_path):
    """The fixed harness accepts "y r" rows (τ_a = 0), like the float one and `step`; comments,
    blank lines and commas are skipped; a row of another length is refused (exit 2)."""
    rng = np.random.default_rng(4)
    rows = np.column_stack([rng.uniform(-0.9, 0.9, 30), rng.uniform(-0.9, 0.9, 30)])
    f = tmp_path / "rows2.txt"
    f.write_text("# y r\n\n" + "".join(f"{float(a)!r}, {float(b)!r}\n" for a, b in rows))
    r = subprocess.run([str(host16 / "build" / "host" / "test_main"), str(f)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = np.array([[float(x) for x in ln.split()] for ln in r.stdout.splitlines()])
    raw, _ = _reference(plan16, np.column_stack([rows, np.zeros(30)]))
    np.testing.assert_array_equal(out[:, 0].astype(np.int64), raw)
    assert np.all(out[:, 4] == 0)  # the raw τ_a the step got
    f.write_text("0.1 0.2 3 4\n")
    r = subprocess.run([str(host16 / "build" / "host" / "test_main"), str(f)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "expected 2 or 3 numbers" in r.stderr


def test_random_sequence_fixed32_and_sanitizer_binary(built32, dmpc, tmp_path):
    d = built32[0]
    plan = fixed_c_plan(dmpc, None, None, "c-fixed32", ITERS)
    rng = np.random.default_rng(11)
    rows = np.column_stack([rng.uniform(-1.2, 1.2, 60), rng.uniform(-1.2, 1.2, 60),
                            rng.uniform(-500, 500, 60)])
    raw, _ = _reference(plan, rows)
    for binary in ("host", "asan"):
        out = _replay(d, rows, tmp_path, binary)
        np.testing.assert_array_equal(out[:, 0].astype(np.int64), raw)
        _check_inputs(plan, rows, out)


# --------------------------------------------------------------------------------------------
# PD and q-MPC, both overflow modes, four rounding modes, with real overflow events
# --------------------------------------------------------------------------------------------


def _shrunk(program, factor: float) -> dict[str, float]:
    """Ranges of a float run scaled by ``factor`` < 1 (I/O kept): formats too narrow, so the
    evaluator (and the C) really saturate / wrap."""
    rg = fill_ranges(program, {})
    io = set(program.input_names) | set(program.outputs)
    return {n: (v if n in io else v * factor) for n, v in rg.items()}


CASES = [
    ("pd", "c-fixed16", "ceil", "saturate"),
    ("pd", "c-fixed32", "trunc", "wrap"),
    ("q-mpc", "c-fixed32", "around", "saturate"),
    ("q-mpc", "c-fixed16", "floor", "wrap"),
    ("delta-mpc", "c-fixed16", "around", "wrap"),
]


@pytest.mark.parametrize("controller,target,rounding,overflow", CASES)
def test_modes_bit_exact_with_overflow(model, gains, tmp_path, controller, target, rounding,
                                       overflow):
    prog = expand_qp(build_program(controller, model, None if controller == "pd" else gains),
                     iters=ITERS)
    cfg = target_config(target, rounding=rounding, overflow=overflow, margin_bits=0)
    ranges = _shrunk(prog, 0.3)
    d = emit_fixed_c(prog, cfg, ranges, tmp_path / "o", target, n_vectors=N_VEC, seed=5)
    # the evaluator on the same plan and golden inputs really overflows
    plan = fixed_c_plan(prog, cfg, ranges, target)
    fm = plan.formats
    q = fm["y"]
    fc = FixedController(plan)
    seq = golden_inputs(prog, N_VEC, 5)
    for k in range(N_VEC):
        fc.step(**{n: fm[n].to_float(fm[n].to_int(seq[n][k], rounding, overflow))
                   for n in prog.input_names})
    assert fc.counters["acc_overflow"] + fc.counters["store_overflow"] > 0
    assert f'rounding "{rounding}", overflow "{overflow}"' in (d / "sbw_ctrl.h").read_text()
    _check_pass(make(d, "test"))
    # sbw_from_double in this mode: exact ties, values beyond the I/O range (saturate/wrap)
    rng = np.random.default_rng(2)
    n_in = len(prog.input_names)
    ties = rng.integers(-3 * q.max_int, 3 * q.max_int, (40, n_in)) * 0.5 * q.lsb
    rows = np.where(rng.random((40, n_in)) < 0.5, ties, rng.uniform(-1.5, 1.5, (40, n_in)))
    raw, _ = _reference(plan, rows)
    out = _replay(d, rows, tmp_path)
    np.testing.assert_array_equal(out[:, 0].astype(np.int64), raw)
    _check_inputs(plan, rows, out)


def test_dense_loop_products_bit_exact(dmpc, tmp_path, monkeypatch):
    """The row-loop form of the products (used above UNROLL_NNZ non-zeros) is bit-exact too."""
    monkeypatch.setattr(fixed_c_ops, "UNROLL_NNZ", 0)
    d = emit_fixed_c(dmpc, target_config("c-fixed32", rounding="around"), None, tmp_path / "o",
                     "c-fixed32", n_vectors=N_VEC, seed=8, qp_iters=ITERS)
    assert "; ++j) pr += (int64_t)" in (d / "sbw_ctrl.c").read_text()
    _check_pass(make(d, "test"))


# --------------------------------------------------------------------------------------------
# Cortex-M4 under qemu, size
# --------------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.skipif(not (HAVE_ARM and HAVE_QEMU),
                    reason="arm-none-eabi-gcc or qemu-system-arm not installed "
                           "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi "
                           "qemu-system-arm)")
@pytest.mark.parametrize("which", ["out16", "out32"])
def test_mcu_under_qemu(request, which):
    d = request.getfixturevalue(which)
    r = make(d, "mcu-test", timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{N_VEC} steps, bit-exact, 0 mismatches" in r.stdout and "PASS" in r.stdout
    s = make(d, "size")
    assert s.returncode == 0, s.stdout + s.stderr
    assert "sbw_ctrl.o" in s.stdout
    # the step's object needs no floating-point (or 64-bit division) runtime routine
    nm = subprocess.run(["arm-none-eabi-nm", "-u", str(d / "build" / "m4" / "sbw_ctrl.o")],
                        capture_output=True, text=True, check=True)
    undefined = {ln.split()[-1] for ln in nm.stdout.splitlines() if ln.strip()}
    assert undefined <= {"memset", "memcpy"}, undefined


# --------------------------------------------------------------------------------------------
# atomic output, refusals
# --------------------------------------------------------------------------------------------


def test_output_dir_is_atomic(dmpc, tmp_path, monkeypatch):
    out = tmp_path / "o"
    emit_fixed_c(dmpc, None, None, out, "c-fixed16", n_vectors=5, seed=1, qp_iters=5)
    before = (out / "sbw_golden.c").read_text()

    def boom(name: str) -> str:
        raise RuntimeError("template missing")

    monkeypatch.setattr(fixed_c, "template", boom)
    with pytest.raises(RuntimeError):
        emit_fixed_c(dmpc, None, None, out, "c-fixed16", n_vectors=9, seed=2, qp_iters=5)
    assert (out / "sbw_golden.c").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_refuses_unfit_configs(dmpc, model, tmp_path):
    pd = build_program("pd", model, None)
    with pytest.raises(ProgramError):
        emit_fixed_c(pd, None, None, tmp_path / "a", "c-double")
    with pytest.raises(FixedPointError, match="wider than the 16-bit"):
        emit_fixed_c(pd, FixedConfig(16), None, tmp_path / "b", "c-fixed16")  # 32-bit signals
    with pytest.raises(FixedPointError, match="floating point"):
        fixed_c_plan(pd, target_config("c-fixed16", quantize_groups={"observer"}), None,
                     "c-fixed16")
    assert not any(tmp_path.iterdir())


def test_io_formats_per_channel_and_documented(out16, plan16):
    """Each I/O channel has its own Q format (τ_a's 400 N·m no longer sets the angle LSB), at
    16 bits for c-fixed16, documented in sbw_ctrl.h; the angle channels are finer than τ_a's."""
    plan = plan16
    q = {n: plan.formats[n] for n in ("y", "r", "tau", "u")}
    assert all(f.word == 16 for f in q.values())
    assert q["y"].frac > q["tau"].frac and q["u"].frac > q["tau"].frac
    h = (out16 / "sbw_ctrl.h").read_text()
    for kind, chans in (("IN", ("y", "r", "tau")), ("OUT", ("u",))):
        for i, n in enumerate(chans):
            assert f"#define SBW_{kind}_FRAC_{i} {q[n].frac}" in h
            assert f"#define SBW_{kind}_WORD_{i} {q[n].word}" in h
    assert "sbw_in_from_double(int ch, double v)" in h and "sbw_from_double(double v)" in h


# --------------------------------------------------------------------------------------------
# accuracy of the targets against the float64 program (the point of c-fixed16)
# --------------------------------------------------------------------------------------------


def test_element_scaling_keeps_small_coefficients(dmpc):
    """c-fixed16's block scaling: the sub-terms of the QP's Gp (entries 1e-3 … 1.1) add up to
    the float matrix within 2^-14 relative per entry (16-bit significands), where one per-matrix
    16-bit format leaves the τ_a column ~1 % off."""
    from codegen.program import Affine

    prog = expand_qp(dmpc, iters=ITERS)
    plan = fixed_c_plan(prog, None, None, "c-fixed16")
    op = next(o for o in prog.ops if isinstance(o, Affine) and "Gp" in (o.label or ""))
    Gp = op.terms[0][0]
    p = next(q for q in plan.flat if getattr(q, "out", None) == op.out)
    rep = sum(np.ldexp(t.coef.astype(float), -(t.coef_q.frac + t.coef_exp)) for t in p.terms)
    assert len(p.terms) > 1 and all(t.coef_q.word == 16 for t in p.terms)
    nz = Gp != 0
    assert np.all(np.abs(rep - Gp)[nz] <= 2.0**-14 * np.abs(Gp)[nz])
    one = FixedConfig(16, signal_word=32)  # per-matrix scaling
    pm = plan_fixed_for(prog, one)
    pp = next(q for q in pm.flat if getattr(q, "out", None) == op.out)
    rep1 = np.ldexp(pp.terms[0].coef.astype(float), -pp.terms[0].coef_q.frac)
    assert np.max(np.abs(rep1 - Gp)[nz] / np.abs(Gp)[nz]) > 1e-2


def plan_fixed_for(prog, cfg):
    from codegen.fixed import plan_fixed

    return plan_fixed(prog, cfg, fill_ranges(prog, None))


def test_fixed_targets_track_the_float_program(dmpc):
    """Open loop over golden inputs (|u| reaches the 2.5 V limit): the c-fixed16 evaluator (==
    the C, bit-exact) stays within 0.02 V of the float64 program, c-fixed32 within 1e-3 V."""
    from codegen.floateval import FloatController

    prog = expand_qp(dmpc, iters=ITERS)
    seq = golden_inputs(prog, 200, 7)
    fc = FloatController(prog)
    steps = [{n: seq[n][k] for n in prog.input_names} for k in range(200)]
    uf = np.array([float(np.ravel(fc.step(**kw))[0]) for kw in steps])
    assert np.max(np.abs(uf)) > 2.0
    for target, tol in (("c-fixed16", 0.02), ("c-fixed32", 1e-3)):
        ctl = FixedController(fixed_c_plan(prog, None, None, target))
        u = np.array([float(np.ravel(ctl.step(**kw))[0]) for kw in steps])
        assert np.max(np.abs(u - uf)) < tol, target
