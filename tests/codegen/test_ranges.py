"""codegen.ranges (state box), codegen.meta (sbw_meta.json) and the generated EVA drivers,
without Frama-C."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from codegen.build import emit_float_c
from codegen.fixed_c import emit_fixed_c
from codegen.floateval import FloatController
from codegen.meta import META_FILE, state_limits
from codegen.program import Clamp, Integrate
from codegen.prove import driver_source
from codegen.ranges import state_box

from .fixtures import ANGLE, QP_ITERS, TAU, expanded


def test_pd_box_is_the_error_range() -> None:
    b = state_box(expanded("pd"), "float")
    assert b.bounded == {"e_prev": True}
    assert -2 * ANGLE - 1e-4 < b.lo["e_prev"][0] < -2 * ANGLE < 2 * ANGLE < b.hi["e_prev"][0]
    assert b.rho_abs == 0.0


def test_observer_box_bounds_a_worst_case_run() -> None:
    prog = expanded("delta-mpc-5.3")
    b = state_box(prog, "double")
    assert all(b.bounded.values()) and not b.reasons
    assert b.rho_abs > 1.0  # no box is one-step invariant: the prover must say so
    fc = FloatController(prog)
    rng = np.random.default_rng(1)
    for k in range(1500):  # bang-bang inputs at the range limits
        s = 1.0 if (k // 37) % 2 else -1.0
        fc.step(y=np.array([[s * ANGLE]]), r=np.array([[-s * ANGLE]]),
                tau=np.array([[rng.choice([-TAU, TAU])]]))
        for name in prog.state_names:
            v = fc.value(name)[:, 0]
            assert np.all(v >= np.array(b.lo[name])) and np.all(v <= np.array(b.hi[name]))


def test_nominal_model_angle_has_no_bound() -> None:
    b = state_box(expanded("delta-mpc-5.4"), "float")
    assert b.bounded["xn"] is False and b.lo["xn"][0] is not None and b.lo["xn"][1] is None
    assert any("xn[1]" in r and "eigenvalue" in r for r in b.reasons)
    assert b.bounded["un_prev"] and b.hi["un_prev"][0] < 2.51


def test_in_place_clamp_of_a_state_is_its_box() -> None:
    """The same fixture with the nominal model clamped in place (a declared limit): xn's box
    is the limit at once (no eigenvalue reason), un_prev's bound is unchanged (up to the
    rounding allowance), and the metadata lists the limit."""
    prog = expanded("delta-mpc-5.4")
    at = next(i for i, op in enumerate(prog.ops)
              if isinstance(op, Integrate) and op.state == "xn")
    lim = np.array([[60.0], [1.6]])
    ops = (*prog.ops[:at + 1], Clamp("xn", "xn", -lim, lim), *prog.ops[at + 1:])
    limited = replace(prog, ops=ops)
    b, b0 = state_box(limited, "float"), state_box(prog, "float")
    assert all(b.bounded.values()) and not b.reasons
    for i in range(2):
        assert lim[i, 0] <= b.hi["xn"][i] <= lim[i, 0] * (1 + 1e-5) + 1e-8
        assert b.lo["xn"][i] == -b.hi["xn"][i]
    # (the rounding allowance grows with the op count: one op more)
    assert b.hi["un_prev"][0] == pytest.approx(b0.hi["un_prev"][0], rel=1e-4)
    assert state_limits(limited) == {"xn": {"label": "", "lo": [-60.0, -1.6],
                                            "hi": [60.0, 1.6]}}
    assert state_limits(prog) == {}


def test_meta_and_drivers(tmp_path: Path) -> None:
    prog = expanded("delta-mpc-5.4")
    d = emit_fixed_c(prog, None, None, tmp_path / "fx", "c-fixed16", n_vectors=5,
                     qp_iters=QP_ITERS)
    meta = json.loads((d / META_FILE).read_text(encoding="utf-8"))
    assert [c["signal"] for c in meta["inputs"]] == ["y", "r", "tau"]
    assert [c["arg"] for c in meta["inputs"]] == ["y", "r", "r"]
    src, assumed = driver_source(meta)
    assert "while (Frama_C_nondet(0, 1))" in src and "widen_hints sbw_s.v_xn," in src
    assert assumed["inputs"][0]["raw_min"] == -32768
    d = emit_float_c(prog, tmp_path / "fl", "c-float", n_vectors=5, qp_iters=QP_ITERS)
    assert "#define SBW_IN_MAX_ABS_2 400.0" in (d / "sbw_ctrl.h").read_text(encoding="utf-8")
    meta = json.loads((d / META_FILE).read_text(encoding="utf-8"))
    assert "xn" in meta["state_box"]["fallback"]["states"]
    src, assumed = driver_source(meta)
    assert "Frama_C_make_unknown" in src and "assert sbw_box_" in src
    assert {b["source"] for b in assumed["state_box"]} == {"bound", "fallback"}


def test_stateless_program_has_an_empty_box() -> None:
    from codegen.program import Affine, Input, Program
    from codegen.ranges import state_box

    prog = Program((Input("x", 1, 1.0),), (), (Affine("u", ((np.eye(1), "x"),)),), ("u",),
                   0.01, "delta")
    box = state_box(prog)
    assert box.lo == {} and box.hi == {} and box.bounded == {}
