"""Section: condensed QPs — δ-MPC vs q-MPC, Hessian conditioning, and the §5.5 minimax."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sbw_design.report.checks import Check, outcome
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Para, Table

ID = "mpc"
TITLE = "δ-MPC, q-MPC and their conditioning"
W_MAX = 0.05
COSTS = ("J_printed", "J_nominal", "J_wc_opt", "J_wc_tightened")


def _g(x: float) -> str:
    return f"{x:.4g}"


def _agreement(rng: Any) -> tuple[dict[str, Any], list[Check]]:
    """δ-MPC and q-MPC moves at 20 random states per T, and cond(H) per decision basis."""
    from mpc_qp.condensed import delta_mpc, pack_p, q_mpc
    from mpc_qp.coordinates import conditioning
    from mpc_qp.settings import MPCSettings
    from mpc_qp.solvers import solve
    from sbw_design.model.delta import c2delta
    from sbw_design.model.plant import builtin

    p = builtin("sbw2")
    res, checks = {}, []
    for T in (0.1, 0.01, 0.001):
        m = c2delta(p, T)
        q = m.shift()
        qd = delta_mpc(m.A, m.B, m.C, m.E, T, MPCSettings())
        qq = q_mpc(q.A, q.B, q.C, q.E, MPCSettings(), T=T)
        diffs = []
        for _ in range(20):
            x = rng.normal(0, [1.0, 0.1]).reshape(-1, 1)
            args = dict(u_prev=float(rng.uniform(-1, 1)), r=float(rng.uniform(-0.2, 0.2)),
                        f_hat=float(rng.uniform(-0.5, 0.5)))
            ud = solve(qd, pack_p(qd, x, **args), "clarabel").u
            uq = solve(qq, pack_p(qq, x, **args), "clarabel").u
            diffs.append(abs(ud - uq))
        res[f"T={T:g}"] = {"max_move_difference": max(diffs), **conditioning(qd)}
        checks.append(outcome(f"δ-MPC and q-MPC give the same move at T = {T:g} (float64)",
                              "20 random states, Clarabel on both QPs", max(diffs) < 1e-6,
                              "#mpc", f"max |Δu| = {max(diffs):.1e}"))
    return res, checks


def _minimax(rng: Any, quick: bool) -> tuple[dict[str, Any], list[Check]]:
    """Printed (best case) vs exact min-max vs the code-generatable tightened QP at random
    states (Ny = 6, Nu = 2, T = 0.01 s, |w| ≤ W_MAX through the input channel)."""
    from mpc_qp import minimax as mm
    from mpc_qp.condensed import pack_p
    from mpc_qp.settings import MPCSettings
    from sbw_design.model.delta import c2delta
    from sbw_design.model.plant import builtin

    m = c2delta(builtin("sbw2"), 0.01)
    mp = mm.minimax_problem(m.A, m.B, m.C, m.B, 0.01, MPCSettings(Ny=6, Nu=2), w_max=W_MAX,
                            Ed=m.E)
    costs, excess, exact_gap, order_ok = [], [], [], True
    for _ in range(5 if quick else 20):
        x = rng.normal(0, [1.0, 0.1]).reshape(-1, 1)
        pv = pack_p(mp.qp, x, u_prev=float(rng.uniform(-1, 1)), r=float(rng.uniform(-0.2, 0.2)),
                    f_hat=float(rng.uniform(-0.05, 0.05)))
        c = mm.conservatism(mp, pv)
        v = mm.worst_case(mp, pv, method="vertex")
        exact_gap.append(abs(v.cost - c["J_wc_opt"]) / max(v.cost, 1e-12))
        excess.append(c["rel_excess"])
        order_ok &= c["J_printed"] <= c["J_nominal"] + 1e-9 <= c["J_wc_opt"] + 2e-9
        costs.append({k: float(c[k]) for k in COSTS})
    checks = [
        outcome("cutting-plane minimax equals full vertex enumeration",
                "worst_case(cutting_plane) vs worst_case(vertex), random states",
                max(exact_gap) < 1e-6, "#mpc", f"max rel. gap {max(exact_gap):.1e}"),
        outcome("the printed §5.5 QCQP is the best case, not the worst case",
                "J_printed ≤ J_nominal ≤ J_min-max at every sampled state", bool(order_ok),
                "#mpc")]
    return {"Ny": 6, "Nu": 2, "w_max": W_MAX, "rel_excess": excess,
            "cutting_plane_vs_vertex_rel_gap": exact_gap, "costs": costs}, checks


def compute(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Move agreement and conditioning per T, then the minimax comparison (one generator)."""
    rng = ctx.rng(1)
    data, checks = _agreement(rng)
    data["minimax"], mchecks = _minimax(rng, ctx.quick)
    return Computed(data, tuple(checks + mchecks))


def render(data: Mapping[str, Any]) -> list[Block]:
    """Agreement/conditioning table and the minimax cost table."""
    per_T = {k: v for k, v in data.items() if k.startswith("T=")}
    cond_keys = [k for k in next(iter(per_T.values())) if k != "max_move_difference"]
    mm = data["minimax"]
    return [
        Para("Ny = 20, Nu = 4, λ = 1, |u| ≤ 2.5 V, |Δu| ≤ 0.2 V (thesis §5.3). The cost is on "
             "output samples, so δ-MPC and q-MPC are the same problem in exact arithmetic; the "
             "raw δ coordinates of the thesis make the Hessian's condition number grow like "
             "T^(−2Nu), which is why we solve in a T-scaled basis."),
        Table(("T [s]", "max |u_δ − u_q|", *cond_keys),
              tuple((k.removeprefix("T="), f"{v['max_move_difference']:.2e}",
                     *(_g(v[c]) for c in cond_keys)) for k, v in per_T.items()),
              caption="Move agreement and cond(H) per decision basis (sbw2)"),
        Para("Minimax δ-MPC of §5.5 (5-105…5-130), Ny = 6, Nu = 2 (the thesis's Table 5-3 "
             f"horizons), T = 0.01 s, a disturbance through the input channel with |w| ≤ "
             f"{mm['w_max']} V (our assumption: the thesis gives neither G nor w_max). The "
             "printed QCQP (5-129)/(5-130) minimises over u and w jointly, i.e. it is the best "
             "case; the exact min-max is solved by cutting planes and checked against full "
             "vertex enumeration (2^6 vertices). Measured: the move of the nominal/tightened "
             "QP (the one the controller and the generated C use) has a worst-case cost within "
             "the relative excess below of the exact min-max optimum: with input-only "
             "constraints and an additive disturbance the min-max move is practically the "
             "nominal move."),
        Table(("J printed (best case)", "J nominal", "J min-max (exact)",
               "J worst of tightened move", "relative excess"),
              tuple((*(_g(c[k]) for k in COSTS), f"{e:.1e}")
                    for c, e in zip(mm["costs"], mm["rel_excess"], strict=True)),
              caption="Minimax costs at random states (sbw2, T = 0.01 s)"),
    ]


PARTS = (Task("mpc", compute, weight=5.0),)
