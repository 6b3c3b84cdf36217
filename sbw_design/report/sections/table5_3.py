"""Section: Table 5-3 (robustness to A variation) and Fig 5-12 (SD vs horizons), ours beside
the thesis's."""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

from sbw_design.report.checks import outcome
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Figure, Para, Table
from sbw_design.report.shared import gains_of

ID = "table5-3"
TITLE = "Table 5-3 and Fig 5-12: robustness and horizons"
WHERE = "#table5-3"
SETTINGS = {"thesis horizons Ny = 6, Nu = 2": (6, 2),
            "our horizons Ny = 20, Nu = 4 (§5.3/§5.4 values)": (20, 4)}


def _g(x: float) -> str:
    return f"{x:.4g}"


def compute_table(ctx: Context, inputs: Mapping[str, Any], *, k: int) -> Computed:
    """Table 5-3 at the k-th horizon setting of :data:`SETTINGS`, with the orderings."""
    from mpc_qp.settings import MPCSettings
    from sbw_design.model.plant import builtin
    from sbw_design.studies.comparisons import table5_3, table5_3_ordering

    label, (Ny, Nu) = list(SETTINGS.items())[k]
    rows = table5_3(builtin("sbw2"), settings=MPCSettings(Ny=Ny, Nu=Nu),
                    gains={th: gains_of(inputs, th, 0.01) for th in ("5.2", "5.3")})
    orders = table5_3_ordering(rows, mpc="classic-mpc")
    q_orders = table5_3_ordering(rows, mpc="q-mpc")
    checks = (
        outcome(f"Table 5-3 ({label}): δ-MPC beats MPC at every variation",
                "MAE and SD, δ-MPC (minimax) vs nominal MPC",
                all(o["delta_lt_mpc"] for o in orders), WHERE),
        outcome(f"Table 5-3 ({label}): δ-MPC beats PD at every variation",
                "MAE and SD, δ-MPC (minimax) vs PD", all(o["delta"] < o["PD"] for o in orders),
                WHERE),
        outcome(f"Table 5-3 ({label}): δ-MPC beats the shift-operator MPC reading at every "
                "variation", "MAE and SD, δ-MPC (minimax, Theorem 5.3 gains) vs q-mpc "
                "(Theorem 5.2 gains)", all(o["delta_lt_mpc"] for o in q_orders), WHERE),
        outcome(f"Table 5-3 ({label}): MPC beats PD at every variation (thesis ordering δ-MPC "
                "< MPC < PD)", "MAE and SD, nominal MPC vs PD",
                all(o["mpc_lt_pd"] for o in orders), WHERE))
    data = {f"table5_3_Ny{Ny}_Nu{Nu}": rows, f"table5_3_ordering_Ny{Ny}_Nu{Nu}": orders}
    return Computed(data, checks, {f"table5_3_{k}.png": {"kind": "table5_3", "rows": rows}})


def compute_fig5_12(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Fig 5-12: SD of the tracking error over the (Ny, Nu) grid (f3, T = 0.01 s)."""
    from sbw_design.model.plant import builtin
    from sbw_design.studies.comparisons import fig5_12

    rows = fig5_12(builtin("sbw2"), Ny_values=(5, 10, 20) if ctx.quick else (5, 10, 20, 40),
                   Nu_values=(1, 2, 4), gains=gains_of(inputs, "5.2", 0.01))
    sd_at = {(r["Ny"], r["Nu"]): r["sd"] for r in rows}
    falls = all(sd_at[(5, nu)] > sd_at[(10, nu)] > sd_at[(20, nu)] for nu in (1, 2, 4))
    ny_spread = max(max(sd_at[(ny, nu)] for ny in (5, 10, 20)) -
                    min(sd_at[(ny, nu)] for ny in (5, 10, 20)) for nu in (1, 2, 4))
    nu_spread = max(max(sd_at[(ny, nu)] for nu in (1, 2, 4)) -
                    min(sd_at[(ny, nu)] for nu in (1, 2, 4)) for ny in (5, 10, 20))
    rises = (any(r["Ny"] == 40 for r in rows) and
             all(sd_at[(40, nu)] > sd_at[(20, nu)] for nu in (1, 2, 4)))
    checks = (
        outcome("Fig 5-12: a longer prediction horizon lowers SD from Ny = 5 to 20",
                "closed-loop SD over the grid", falls, WHERE,
                "SD rises again at Ny = 40 (table)" if rises else ""),
        outcome("Fig 5-12: Ny matters more than Nu", "SD spread over Ny vs over Nu",
                ny_spread > nu_spread, WHERE, f"{ny_spread:.3g} vs {nu_spread:.3g} rad"))
    return Computed({"fig5_12": rows}, checks, {"fig5_12.png": {"kind": "fig5_12", "rows": rows}})


PROTOCOL = (
    "Table 5-3 protocol (§5.5.3 scenario 2, docs/simulation.md §8): the (5-131) fault, "
    "r = 0.2 rad, the disturbance from t = 8 s, V = 12 m/s, T = 0.01 s, 10 s; A is varied by "
    "5/15/25 % in the simulated plant only (every controller designed on the nominal model). "
    "'δ-MPC' = Theorem 5.3 + minimax δ-MPC; the thesis's 'MPC' is ambiguous, so both readings "
    "run: nominal δ-MPC without fault information (classic-mpc) and the shift-operator MPC "
    "with fault information (q-mpc); PD gains kp = 5, kd = 0.5 (not printed in the thesis, not "
    "tuned). MAE and SD by (5-132).")
CONTRADICTION = (
    "Where our run contradicts the thesis (measured, not tuned away): at the thesis's Ny = 6, "
    "Nu = 2 every MPC variant saturates and fails to track on sbw2: with a cost on the output "
    "only and no terminal cost, a 60 ms horizon is shorter than the plant's 0.2 s time "
    "constant and the unconstrained nominal MPC loop is unstable (spectral radius 1.017, "
    "computed independently of mpc_qp in tests/test_comparisons.py); PD is then best. At "
    "Ny = 20, Nu = 4 δ-MPC beats nominal MPC and PD, but nominal MPC (no fault information) "
    "loses to PD (it carries the fault as tracking error), and the shift-operator reading "
    "(q-mpc, the same FTC structure with Theorem 5.2 gains) is about 1 % better than δ-MPC: in "
    "exact arithmetic δ and q are the same controller, so that difference comes from the gains "
    "(Theorem 5.3 vs 5.2), not from the operator.")


def _opt(v: float | None) -> str:
    return "-" if v is None else _g(v)


def render(data: Mapping[str, Any]) -> list[Block]:
    """Both Table 5-3 settings (table + bars), the contradiction note, Fig 5-12."""
    out: list[Block] = [Para(PROTOCOL)]
    for k, (label, (Ny, Nu)) in enumerate(SETTINGS.items()):
        rows = data[f"table5_3_Ny{Ny}_Nu{Nu}"]
        out.append(Table(
            ("A variation", "method", "controller", "MAE ours", "MAE thesis", "SD ours",
             "SD thesis", "max|u| [V]"),
            tuple((f"{r['variation']:.0%}", r["method"], r["controller"], _g(r["mae"]),
                   _opt(r["thesis_mae"]), _g(r["sd"]), _opt(r["thesis_sd"]),
                   _g(r["u_max_abs"])) for r in rows), caption=f"Table 5-3, {label} [rad]"))
        out.append(Figure(f"table5_3_{k}.png", f"Table 5-3 bars, {label}: ours (solid) vs "
                                               "thesis (hatched), log scale"))
    rows = data["fig5_12"]
    out += [Para(CONTRADICTION),
            Table(("Ny", "Nu", "SD [rad]", "MAE [rad]", "max|u| [V]"),
                  tuple((str(r["Ny"]), str(r["Nu"]), _g(r["sd"]), _g(r["mae"]),
                         _g(r["u_max_abs"])) for r in rows),
                  caption="Fig 5-12 grid (f3, scheme 5.4, T = 0.01 s, population SD)"),
            Figure("fig5_12.png", "Fig 5-12: SD of the tracking error vs Ny and Nu")]
    return out


PARTS = (Task("table5-3:Ny6", partial(compute_table, k=0), ("designs:5.2", "designs:5.3"),
              weight=5.0),
         Task("table5-3:Ny20", partial(compute_table, k=1), ("designs:5.2", "designs:5.3"),
              weight=5.0),
         Task("table5-3:fig5-12", compute_fig5_12, ("designs:5.2",), weight=5.0))
