"""The emitted C (codegen.qp_c) against its Python twins, with gcc and ASan/UBSan.

Tolerances: the double build performs the twin's operations in the same order in IEEE
double (no FMA contraction: GCC's default for ``-std=c99``, and x86-64 baseline has no FMA),
so it must agree to 1e-12 V (in practice bit for bit) with equal statuses and iteration
counts.  The float build is compared with the double build on the move: 1e-5 V (0.0004 % of
the 2.5 V range).  Its tables are rounded to float32 (6e-8 relative) and its sums run in
float32; the move is the solution of the active-set equations, whose conditioning
(Ĝ_W in the H⁻¹ metric, cond(H) ≈ 1e6 at T = 0.1) amplifies that rounding: measured worst
2.5e-6 V at T = 0.1.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from codegen.qp_c import emit_qp_c
from mpc_qp.active_set import STATUS_CODES, active_set_solve
from mpc_qp.explicit import EXPLICIT_STATUS_CODES, explicit_eval

from . import c_harness
from . import helpers as mh

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")]


def _params(T: float) -> np.ndarray:
    """300 box samples (20 % beyond the box: outside-box and infeasible cases too) and 300
    closed-loop parameters."""
    d = mh.motor_solver(T)

    def step(p, warm):
        r = active_set_solve(d, p, warm=warm)
        return r.u, r.active

    rng = np.random.default_rng(21)
    return np.vstack([mh.box_samples(rng, 300, 1.2 * mh.P_MIN, 1.2 * mh.P_MAX),
                      mh.closed_loop_params(mh.motor_delta_qp(T), T, 300, seed=22, solve=step)])


@pytest.fixture(scope="module")
def builds(tmp_path_factory):
    """(T, real) → the build with the explicit law (its online solver rolled); (T, real,
    "unrolled") → the online solver alone (written out)."""
    out = {}
    for T in mh.TS:
        d, tree = mh.motor_solver(T), mh.motor_tree(T)
        wd = tmp_path_factory.mktemp(f"qp_c_{T}")
        for real in ("double", "float"):
            src = emit_qp_c(d, tree, prefix="tq_", real=real)
            out[T, real] = c_harness.build(src, "tq_", wd / real, f"h_{real}")
        src = emit_qp_c(d, None, prefix="tq_")
        out[T, "double", "unrolled"] = c_harness.build(src, "tq_", wd / "unrolled", "h_u")
    return out


def _twin(T, P, warm_chain, max_iter=None):
    d = mh.motor_solver(T)
    rows, prev = [], ()
    for p in P:
        r = active_set_solve(d, p, warm=prev if warm_chain else None, max_iter=max_iter)
        prev = r
        rows.append((STATUS_CODES[r.status], r.iterations, r.u))
    return rows


@pytest.mark.parametrize("T", mh.TS)
@pytest.mark.parametrize("mode", [0, 1])
def test_double_c_equals_python_twin(builds, T, mode):
    """The online solver of the explicit build (rolled loops) and of the solver-only build
    (written out) against the twin, cold and warm, on parameters inside and outside the law's
    box (there the controller falls back to it); the two C forms agree bit for bit."""
    P = _params(T)
    c = c_harness.run(builds[T, "double"], P, mode)
    py = _twin(T, P, warm_chain=mode == 1)
    assert [r[:2] for r in c] == [r[:2] for r in py]
    err = max(abs(a[2] - b[2]) for a, b in zip(c, py, strict=True))
    assert err <= 1e-12
    assert sum(r[0] == STATUS_CODES["infeasible"] for r in c) > 0  # u_prev beyond ±2.7 V
    tree = mh.motor_tree(T)
    outside = np.any((P < tree.p_min) | (P > tree.p_max), axis=1)
    assert np.sum(outside & [r[0] == STATUS_CODES["optimal"] for r in c]) > 50
    assert c_harness.run(builds[T, "double", "unrolled"], P, mode) == c


@pytest.mark.parametrize("T", mh.TS)
def test_float_c_move_within_1e_5_of_double(builds, T):
    P = _params(T)
    cd = c_harness.run(builds[T, "double"], P, 0)
    cf = c_harness.run(builds[T, "float"], P, 0)
    worst = 0.0
    for a, b in zip(cd, cf, strict=True):
        assert a[0] == b[0]
        worst = max(worst, abs(a[2] - b[2]))
    assert worst <= 1e-5


@pytest.mark.parametrize("T", mh.TS)
def test_explicit_c_equals_python_twin(builds, T):
    P = _params(T)
    tree = mh.motor_tree(T)
    cd = c_harness.run(builds[T, "double"], P, 2)
    cf = c_harness.run(builds[T, "float"], P, 2)
    n_ok = 0
    for p, a, b in zip(P, cd, cf, strict=True):
        u, status = explicit_eval(tree, p)
        assert a[0] == EXPLICIT_STATUS_CODES[status]
        if status == "ok":
            n_ok += 1
            assert abs(a[2] - u) <= 1e-12
            if b[0] == a[0]:
                assert abs(b[2] - u) <= 1e-5
        else:
            assert a[2] == 0.0
    assert n_ok > 300


@pytest.mark.parametrize("real", ["double", "float"])
def test_explicit_tables_are_the_size_table_bytes_reports(tmp_path, real):
    """The explicit law's indexed tables in the compiled object (gcc, nm sizes) add up to
    ``ExplicitTree.table_bytes`` of the real type, at every T."""
    import subprocess

    tables = ("PMIN", "PMAX", "NODE", "PAIR", "LAW_K", "LAW_K0")
    for T in mh.TS:
        tree = mh.motor_tree(T)
        src = emit_qp_c(mh.motor_solver(T), tree, prefix="ts_", real=real)
        c = tmp_path / f"{T}_{src.source_name}"
        (tmp_path / src.header_name).write_text(src.header)
        c.write_text(src.source)
        subprocess.run(["gcc", "-O2", "-std=c99", "-c", str(c), "-o", str(c.with_suffix(".o"))],
                       check=True, capture_output=True, text=True)
        nm = subprocess.run(["nm", "-S", str(c.with_suffix(".o"))], check=True,
                            capture_output=True, text=True).stdout.split("\n")
        size = {ln.split()[3]: int(ln.split()[1], 16) for ln in nm if len(ln.split()) == 4}
        got = sum(size.get(f"ts_{t}", 0) for t in tables)
        assert "ts_NODE" in size and "ts_PAIR" in size
        assert got == tree.table_bytes(8 if real == "double" else 4), (T, size)


def test_cap_bad_input_and_infeasible_paths(tmp_path):
    T = 0.01
    d = mh.motor_solver(T)
    exe = c_harness.build(emit_qp_c(d, None, prefix="cap_", max_iter=1), "cap_", tmp_path,
                          "cap")
    P = mh.box_samples(np.random.default_rng(23), 200)
    c = c_harness.run(exe, P, 0)
    py = _twin(T, P, warm_chain=False, max_iter=1)
    assert [r[:2] for r in c] == [r[:2] for r in py]
    assert max(abs(a[2] - b[2]) for a, b in zip(c, py, strict=True)) <= 1e-12
    assert sum(r[0] == STATUS_CODES["cap"] for r in c) > 20
    qp = mh.motor_delta_qp(T)
    for (_st, _, u), p in zip(c, P, strict=True):
        lo1 = max(qp.u_min, p[2] + qp.du_min)
        hi1 = min(qp.u_max, p[2] + qp.du_max)
        assert lo1 <= u <= hi1
    bad = np.array([[np.nan, 0, 0, 0, 0, 0], [0, np.inf, 0, 0, 0, 0], [0, 0, 3.0, 0, 0, 0],
                    [0, 0, -3.0, 0, 0, 0]])
    c = c_harness.run(exe, bad, 0)
    assert [r[0] for r in c] == [STATUS_CODES["bad_input"]] * 2 + [STATUS_CODES["infeasible"]] * 2
    assert [r[2] for r in c] == [0.0, 0.0, qp.u_max, qp.u_min]


def test_saturation_is_mirrored_and_inactive_on_reachable_parameters(tmp_path):
    """The iterate saturation (mpc_qp.active_set_kernel.SATURATION) of the C and of the twin.

    With a saturation of 0.05 (far below the iterates, so it binds on most solves) the double
    C still equals the twin to 1e-12 with equal statuses and iteration counts (every saturated
    statement is mirrored) and the move stays in the first-move box.  With the float build's
    saturation (1e12) the twin's results equal those without saturation bit for bit on the
    box and closed-loop parameters: there it never binds."""
    from dataclasses import replace

    from mpc_qp.active_set import SATURATION

    T = mh.TS[0]
    d = mh.motor_solver(T)
    P = _params(T)
    small = replace(d, sat=0.05)
    exe = c_harness.build(emit_qp_c(small, prefix="ts_", real="double"), "ts_", tmp_path, "h")
    c = c_harness.run(exe, P, 1)
    rows, prev, changed = [], (), 0
    for p in P:
        r = active_set_solve(small, p, warm=prev)
        prev = r
        u = float(np.asarray(r.u).reshape(-1)[0])
        rows.append((STATUS_CODES[r.status], r.iterations, u))
        up = p[d.i_uprev]
        lo = max(float(d.u_min[0]), up + float(d.du_min[0]))
        hi = min(float(d.u_max[0]), up + float(d.du_max[0]))
        if r.status != "infeasible":
            assert lo - 1e-12 <= u <= hi + 1e-12
        changed += u != float(np.asarray(active_set_solve(d, p).u).reshape(-1)[0])
    assert [r[:2] for r in c] == [r[:2] for r in rows]
    assert max(abs(a[2] - b[2]) for a, b in zip(c, rows, strict=True)) <= 1e-12
    assert changed > 0  # the small saturation does bind
    fl = replace(d, sat=SATURATION["float"])
    for p in P:
        a, b = active_set_solve(d, p), active_set_solve(fl, p)
        assert (a.status, a.iterations) == (b.status, b.iterations)
        assert np.array_equal(np.asarray(a.u), np.asarray(b.u))


def test_explicit_move_clamp_is_mirrored(tmp_path):
    """The explicit law's first-move clamp (mpc_qp.explicit.MoveBox) of the C and of the twin:
    with a move box far tighter than the QP's (so the clamp binds on most parameters) the
    double C still equals the twin to 1e-12 and every move is inside the tightened box; with
    the tree's own box the clamped move is the online optimum (1e-9 V), whether the clamp
    removes only rounding or puts a clipped law onto its bound."""
    from dataclasses import replace

    T = mh.TS[1]
    d, tree = mh.motor_solver(T), mh.motor_tree(T)
    assert tree.move is not None and tree.move.u_max == float(d.u_max[0])
    tight = replace(tree, move=replace(tree.move, u_min=-0.3, u_max=0.4, du_min=-0.2,
                                       du_max=0.25))
    exe = c_harness.build(emit_qp_c(d, tight, prefix="tm_", real="double"), "tm_", tmp_path,
                          "h")
    P = _params(T)
    c = c_harness.run(exe, P, 2)
    bound = 0
    for p, a in zip(P, c, strict=True):
        u, status = explicit_eval(tight, p)
        assert a[0] == EXPLICIT_STATUS_CODES[status]
        if status != "ok":
            continue
        assert abs(a[2] - u) <= 1e-12
        assert -0.3 <= a[2] <= 0.4
        free, _ = explicit_eval(replace(tree, move=None), p)
        bound += int(free != u)
        assert abs(explicit_eval(tree, p)[0] - active_set_solve(d, p).u) <= 1e-9
    assert bound > 100
