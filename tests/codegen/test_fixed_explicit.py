"""The fixed-point explicit law (codegen.fixed_explicit) against compiled C, the float law and
Clarabel.

Controller: the scheme 5.4 fixture (tests.codegen.fixtures: Ny 10, Nu 2, sbw plant at T = 0.01;
27 regions, built in < 1 s) with its QP as the explicit law over the box of
codegen.fixed_qp.range_box.  Checks: the generated integer C (gcc, then -fsanitize=address,
undefined) equals the evaluator bit for bit on golden sequences, inside and outside the box,
and reports the same status per step; the integer law equals the float law and Clarabel (an
interior-point solver, independent of this code) within ``error_bound`` — a bound computed
from the plan's word lengths, not tuned — on box samples and on points pushed onto the tree's
hyperplanes (where quantised planes can route a point into a neighbouring region); outside
the box p is clipped; where the QP is infeasible u_prev is held.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.build import golden_inputs
from codegen.fixed import FixedController
from codegen.fixed_c import emit_fixed_c, fixed_c_plan
from codegen.fixed_explicit import (
    EXPLICIT_FIXED_STATUS,
    ExplicitPlan,
    error_bound,
    explicit_fixed_step,
)
from codegen.fixed_qp import fixed_qp_program, plane_table_bytes, range_box
from codegen.program import QPSolve
from codegen.qp_embed import embed_qp
from mpc_qp.explicit import explicit_eval, explicit_mpc
from mpc_qp.solvers import solve
from tests.codegen.fixtures import scheme54

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                               reason="gcc/make not installed")
TARGETS = ("c-fixed16", "c-fixed32")
N_VEC = 150
#: accuracy of Clarabel's move at its default tolerances on this QP (V)
CLARABEL_TOL = 5e-5

_STATUS_MAIN = r"""
#include <stdio.h>
#include "sbw_ctrl.h"
#include "sbw_golden.h"
int main(void)
{
    sbw_ctrl_state s;
    sbw_real u[SBW_NU];
    int k;
    sbw_ctrl_init(&s);
    for (k = 0; k < SBW_GOLDEN_N; ++k) {
        sbw_ctrl_step(&s, &sbw_golden_y[k * SBW_NY], &sbw_golden_r[k * SBW_NR], u);
        printf("%d %ld\n", (int)s.qp_status, (long)u[0]);
    }
    return 0;
}
"""


def _law_program(shrink: float = 1.0, max_depth: int = 64):
    """The fixture with its QP as the explicit law over range_box × ``shrink`` (a tree cut at
    ``max_depth``: deeper cells are unresolved, "no_region")."""
    prog = scheme54()
    op = next(o for o in prog.ops if isinstance(o, QPSolve))
    lo, hi = range_box(prog, op)
    tree = explicit_mpc(op.qp, lo * shrink, hi * shrink, max_depth=max_depth)
    return embed_qp(prog, "explicit", "double", tree=tree), op.qp


@pytest.fixture(scope="module")
def law():
    return _law_program()


def _eplan(plan) -> ExplicitPlan:
    return next(p for p in plan.flat if isinstance(p, ExplicitPlan))


def _statuses(plan, n: int, seed: int) -> tuple[list[int], np.ndarray]:
    ctl = FixedController(plan)
    seq = golden_inputs(plan.program, n, seed)
    st, u = [], []
    for k in range(n):
        u.append(int(ctl.step_raw(**{x: seq[x][k] for x in plan.program.input_names})[0, 0]))
        st.append(ctl.qp_status)
    return st, np.array(u)


def _c_statuses(d: Path) -> np.ndarray:
    (d / "status_main.c").write_text(_STATUS_MAIN)
    exe = d / "status_main"
    subprocess.run(["gcc", "-std=c99", "-O1", "-Wall", "-Werror", "-fsanitize=address,undefined",
                    "-fno-sanitize-recover=all", "-o", str(exe), "sbw_ctrl.c", "sbw_golden.c",
                    "status_main.c"], cwd=d, check=True, capture_output=True, timeout=120)
    r = subprocess.run([str(exe)], cwd=d, capture_output=True, text=True, timeout=60,
                       check=True)
    return np.array([[int(v) for v in ln.split()] for ln in r.stdout.splitlines()])


@needs_gcc
@pytest.mark.parametrize("target", TARGETS)
@pytest.mark.parametrize(("shrink", "depth"), [(1.0, 64), (0.3, 64), (1.0, 2)])
def test_c_bit_exact_with_status(tmp_path, target, shrink, depth):
    """make test (host + sanitizers) bit-exact; per-step status and u equal in C and Python;
    with the box shrunk to 0.3 × the operating range steps leave it (status 1); with the tree
    cut at depth 2 steps land in unresolved cells (status 2, u_prev held)."""
    prog, _ = _law_program(shrink, depth)
    d = emit_fixed_c(prog, None, None, tmp_path / "c", target, n_vectors=N_VEC, seed=3)
    assert "explicit law of p" in (d / "sbw_ctrl.c").read_text()
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count(f"{N_VEC} steps, bit-exact, 0 mismatches") == 2, r.stdout
    plan = fixed_c_plan(prog, None, None, target)
    st, u = _statuses(plan, N_VEC, 3)
    c = _c_statuses(d)
    np.testing.assert_array_equal(c[:, 0], st)
    assert len(set(u.tolist())) > 10  # the move really varies
    assert (1 in st) == (shrink < 1.0)
    assert (2 in st) == (depth < 64)


@pytest.mark.parametrize("target", TARGETS)
def test_integer_law_within_bound_of_float_law_and_clarabel(law, target):
    prog, qp = law
    ep = _eplan(fixed_c_plan(prog, None, None, target))
    bound = error_bound(ep)
    # the bound is meaningful: far below the input range (2.5 V) and shrinking with the word
    assert bound < (1e-2 if target == "c-fixed16" else 1e-6)
    tree = ep.tree
    rng = np.random.default_rng(7)
    P = rng.uniform(tree.p_min, tree.p_max, size=(300, tree.p_min.size))
    # points pushed onto node hyperplanes (± a few LSB of p): where routing can flip
    for q in rng.integers(0, tree.n_nodes, size=300):
        h, c = tree.node_h[q], tree.node_c[q]
        p = rng.uniform(tree.p_min, tree.p_max)
        p = p - (h @ p - c) / (h @ h) * h + rng.normal() * ep.in_q.lsb * h / np.linalg.norm(h)
        P = np.vstack([P, np.clip(p, tree.p_min, tree.p_max)])
    worst_f = worst_c = worst_ref = 0.0
    for p in P:
        raw = ep.in_q.to_int(p, "floor")
        pr = ep.in_q.to_float(raw)
        uf, st = explicit_eval(tree, pr)
        ui, sti, _ = explicit_fixed_step(ep, raw)
        if st != "ok":
            continue
        assert sti == EXPLICIT_FIXED_STATUS["ok"]
        u = float(ep.out_q.to_float(np.array([ui]))[0])
        worst_f = max(worst_f, abs(u - uf))
        ucl = solve(qp, pr, "clarabel").u
        worst_c = max(worst_c, abs(u - ucl))
        worst_ref = max(worst_ref, abs(uf - ucl))
    assert worst_f <= bound
    # Clarabel (default tolerances) is an interior-point solution: its move is accurate to
    # CLARABEL_TOL against the exact float law, so the integer law is within bound + that
    assert worst_ref <= CLARABEL_TOL
    assert worst_c <= bound + CLARABEL_TOL
    assert worst_f > 0.0  # quantisation is really there


def test_outside_box_is_clipped_and_no_region_holds_u_prev(law):
    prog, qp = law
    ep = _eplan(fixed_c_plan(prog, None, None, "c-fixed16"))
    tree = ep.tree
    p = 0.5 * (tree.p_min + tree.p_max)
    p[0] = 3.0 * tree.p_max[0]  # far outside the box
    raw = ep.in_q.to_int(p, "floor")
    ui, st, _ = explicit_fixed_step(ep, raw)
    assert st == EXPLICIT_FIXED_STATUS["outside_box"]
    pc = np.clip(ep.in_q.to_float(raw), tree.p_min, tree.p_max)
    u = float(ep.out_q.to_float(np.array([ui]))[0])
    assert abs(u - solve(qp, pc, "clarabel").u) <= error_bound(ep) + CLARABEL_TOL
    assert abs(u) <= 2.5
    # a box with u_prev beyond u_max + |du_min|: the QP has no feasible move there
    op = next(o for o in prog.ops if isinstance(o, QPSolve))
    lo, hi = tree.p_min.copy(), tree.p_max.copy()
    iu = qp.slice_of("u_prev").start
    lo[iu], hi[iu] = -3.5, 3.5
    wide = embed_qp(scheme54(), "explicit", "double", tree=explicit_mpc(op.qp, lo, hi))
    ew = _eplan(fixed_c_plan(wide, None, None, "c-fixed16"))
    p = 0.5 * (lo + hi)
    p[iu] = 3.2
    assert explicit_eval(ew.tree, p)[1] == "no_region"
    ui, st, _ = explicit_fixed_step(ew, ew.in_q.to_int(p, "floor"))
    assert st == EXPLICIT_FIXED_STATUS["no_region"]
    assert float(ew.out_q.to_float(np.array([ui]))[0]) == pytest.approx(2.5, abs=2 * ew.out_q.lsb)


def test_default_realisation_and_limits():
    prog, m = fixed_qp_program(scheme54(), None)
    assert m == "explicit"
    assert any(isinstance(op, QPSolve) and op.solver.tree is not None for op in prog.ops)
    small, m = fixed_qp_program(scheme54(), None, max_regions=5)
    assert m == "fgm" and small.meta.get("qp_expanded")
    small, m = fixed_qp_program(scheme54(), None, max_table_bytes=100)
    assert m == "fgm"
    ex, m = fixed_qp_program(scheme54(), "explicit", max_regions=5)  # asked for: no limit
    assert m == "explicit"
    op = next(o for o in scheme54().ops if isinstance(o, QPSolve))
    lo, hi = range_box(scheme54(), op)
    given, m = fixed_qp_program(scheme54(), "explicit", box=(0.5 * lo, 0.5 * hi))
    tree = next(o for o in given.ops if isinstance(o, QPSolve)).solver.tree
    np.testing.assert_array_equal(tree.p_max, 0.5 * hi)
    fg, m = fixed_qp_program(scheme54(), "fgm", iters=20)
    assert m == "fgm" and fg.meta["qp_iters"] == 20


def test_table_limit_measures_the_fixed_point_tables(law):
    """The default's table limit is taken on the tables the fixed-point C stores (one plane
    per distinct node plane): the estimate at 4-byte coefficients and 2-byte indices is within
    25 % of the c-fixed16 plan's own tables, and above the float law's pair tables, which store
    no planes (on the fixture: 752 B, against 857 B and 448 B)."""
    prog, _ = law
    tree = next(o for o in prog.ops if isinstance(o, QPSolve)).solver.tree
    real = _eplan(fixed_c_plan(prog, None, None, "c-fixed16")).table_bytes()
    est = plane_table_bytes(tree)
    assert 0.75 * real <= est <= 1.25 * real, (est, real)
    assert est > tree.table_bytes(4)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None
                    or shutil.which("qemu-system-arm") is None,
                    reason="arm-none-eabi-gcc or qemu-system-arm not installed")
@pytest.mark.parametrize("target", TARGETS)
def test_mcu_under_qemu_bit_exact(tmp_path, law, target):
    """The Cortex-M4 build (no FPU) replays the golden vectors bit-exactly under qemu, and the
    step needs no run-time library routine (no float, no 64-bit division)."""
    d = emit_fixed_c(law[0], None, None, tmp_path / "c", target, n_vectors=N_VEC, seed=3)
    r = subprocess.run(["make", "-s", "mcu-test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{N_VEC} steps, bit-exact, 0 mismatches" in r.stdout and "PASS" in r.stdout
    nm = subprocess.run(["arm-none-eabi-nm", "-u", str(d / "build" / "m4" / "sbw_ctrl.o")],
                        capture_output=True, text=True, check=True)
    undefined = {ln.split()[-1] for ln in nm.stdout.splitlines() if ln.strip()}
    assert undefined <= {"memset", "memcpy"}, undefined


def test_qp_left_in_float_runs_the_float_twin(law):
    """quantize_groups without "mpc": the explicit-law QP runs as its float twin among integer
    ops; with 32-bit words the run stays within 1e-4 V of the float64 evaluator."""
    from codegen.fixed import FixedConfig, plan_fixed
    from codegen.fixed_c import fill_ranges
    from codegen.floateval import FloatController

    prog, _ = law
    cfg = FixedConfig(32, quantize_groups=frozenset({"observer", "ftc"}))
    plan = plan_fixed(prog, cfg, fill_ranges(prog, None))
    assert not any(isinstance(p, ExplicitPlan) for p in plan.flat)
    ctl, ref = FixedController(plan), FloatController(prog)
    seq = golden_inputs(prog, 100, 5)
    d = [abs(float(ctl.step(**{x: seq[x][k] for x in prog.input_names})[0, 0])
             - float(ref.step(**{x: seq[x][k] for x in prog.input_names})[0, 0]))
         for k in range(100)]
    assert 0 < max(d) <= 1e-4
