"""Benchmark case of benchmarks/run.py: the fixed-point evaluator against fxpmath."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.c_cases import Ctrl, _iters, controller
from benchmarks.common import (
    Result,
    Sizes,
    _median_time,
    _ratio,
)


def _ranges(ctrl: Ctrl) -> dict[str, float]:
    from codegen.floateval import FloatController

    fc = FloatController(ctrl.expanded, track_ranges=True)
    for k in range(ctrl.n_in):
        fc.step(**{n: ctrl.inputs[n][k] for n in ctrl.expanded.input_names})
    return fc.ranges()


def fixed_equal(plan: Any, inputs: dict[str, np.ndarray], steps: int) -> dict[str, Any]:
    """Run FixedController and the fxpmath peer over ``steps`` inputs; compare every signal."""
    from benchmarks.fxpmath_peer import FxpPeer
    from codegen.fixed import FixedController

    prog = plan.program
    ours, peer = FixedController(plan), FxpPeer(plan)
    mism: list[str] = []
    n_cmp = 0
    outs = []
    for k in range(steps):
        kw = {n: inputs[n][k] for n in prog.input_names}
        a = np.asarray(ours.step_raw(**kw))
        b = np.asarray(peer.step_raw(**kw))
        outs.append(a.reshape(-1).tolist())
        if not np.array_equal(a, b):
            mism.append(f"step {k}: output {a.ravel().tolist()} vs {b.ravel().tolist()}")
        for name in prog.signals:
            if prog.is_input(name) or name not in peer.env:
                continue
            n_cmp += 1
            x, y = ours.raw(name), np.asarray(peer.env[name].val, dtype=np.int64)
            if x is None or not np.array_equal(np.asarray(x).reshape(-1), y.reshape(-1)):
                mism.append(f"step {k}: signal {name}")
    return {"equal": not mism, "mismatches": mism[:10], "signals_compared": n_cmp,
            "raw_outputs": outs}


def case_fixed(sz: Sizes) -> list[Result]:
    from benchmarks.fxpmath_peer import FxpPeer
    from codegen.fixed import FixedConfig, FixedController, plan_fixed

    ctrl = controller(sz)
    plan = plan_fixed(ctrl.expanded, FixedConfig(16), _ranges(ctrl))
    steps = min(sz.fixed_steps, ctrl.n_in)
    eq = fixed_equal(plan, ctrl.inputs, steps)
    names = ctrl.expanded.input_names
    seq = [{n: ctrl.inputs[n][k] for n in names} for k in range(steps)]
    ours, peer = FixedController(plan), FxpPeer(plan)

    def run(c: Any) -> Callable[[], None]:
        def f() -> None:
            c.reset()
            for kw in seq:
                c.step_raw(**kw)
        return f

    t_o, _ = _median_time(run(ours), sz.repeats)
    t_p, _ = _median_time(run(peer), max(1, min(sz.repeats, 3)))
    to, tp = t_o / steps, t_p / steps
    sp_ = _ratio(tp, to) if eq["equal"] else None
    return [Result(
        "fixed_point_eval", to, "fxpmath 0.4.10 (benchmarks/fxpmath_peer.py)", tp, "s/step", sp_,
        "≥ 20× faster than fxpmath, raw integers equal",
        bool(eq["equal"] and sp_ is not None and sp_ >= 20),
        "one controller step (observer, FTC law, nominal model, expanded dual-FGM QP) of the "
        "same FixedPlan (FixedConfig(16): 16-bit coefficients, 32-bit signals/accumulators, "
        "floor, saturate), from reset over the same inputs, per-step mean, median over repeats",
        {"integers_equal": eq["equal"], "mismatches": eq["mismatches"],
         "signal_comparisons": eq["signals_compared"], "steps": steps,
         "qp_iters": _iters(sz)})]


# --------------------------------------------------------------------------------- simulation


