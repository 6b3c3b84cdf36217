"""Report sections: MPC QPs, closed loop, Table 5-3, errata (also report_theorems.py,
report_wordlength.py, report_codegen.py).

Each builder runs the tool and writes what it saw; thesis values are shown beside ours and never
claimed as reproduced unless the run shows it.
"""

from __future__ import annotations

from sbw_design.report.doc import Check, Figure, Para, Section, Table


def _g(x: float) -> str:
    return f"{x:.4g}"


def section_mpc(ctx) -> Section:
    """Condensed QPs: δ-MPC vs q-MPC equality and Hessian conditioning as T shrinks."""
    from mpc_qp.condensed import conditioning, delta_mpc, pack_p, q_mpc
    from mpc_qp.settings import MPCSettings
    from mpc_qp.solvers import solve
    from sbw_design.model.delta import c2delta
    from sbw_design.model.plant import builtin

    sec = Section("mpc", "δ-MPC, q-MPC and their conditioning")
    p = builtin("sbw2")
    rng = ctx.rng(1)
    rows, res = [], {}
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
        cd = conditioning(qd)
        res[f"T={T:g}"] = {"max_move_difference": max(diffs), **cd}
        rows.append((f"{T:g}", f"{max(diffs):.2e}", *(_g(v) for v in cd.values())))
        sec.checks.append(Check(f"δ-MPC and q-MPC give the same move at T = {T:g} (float64)",
                                "20 random states, Clarabel on both QPs", max(diffs) < 1e-6,
                                "#mpc", f"max |Δu| = {max(diffs):.1e}"))
    sec.blocks.append(Para(
        "Ny = 20, Nu = 4, λ = 1, |u| ≤ 2.5 V, |Δu| ≤ 0.2 V (thesis §5.3). The cost is on "
        "output samples, so δ-MPC and q-MPC are the same problem in exact arithmetic; the raw "
        "δ coordinates of the thesis make the Hessian's condition number grow like T^(−2Nu), "
        "which is why we solve in a T-scaled basis."))
    sec.blocks.append(Table(("T [s]", "max |u_δ − u_q|", *cd.keys()), tuple(rows),
                            caption="Move agreement and cond(H) per decision basis (sbw2)"))
    # §5.5 minimax: printed (best case) vs exact min-max vs the code-generatable tightened QP
    from mpc_qp import minimax as mm
    from mpc_qp.settings import MPCSettings

    m = c2delta(p, 0.01)
    w_max = 0.05
    mp = mm.minimax_problem(m.A, m.B, m.C, m.B, 0.01, MPCSettings(Ny=6, Nu=2), w_max=w_max,
                             Ed=m.E)
    mrows, excess, exact_gap, order_ok = [], [], [], True
    for _ in range(5 if ctx.quick else 20):
        x = rng.normal(0, [1.0, 0.1]).reshape(-1, 1)
        pv = pack_p(mp.qp, x, u_prev=float(rng.uniform(-1, 1)), r=float(rng.uniform(-0.2, 0.2)),
                    f_hat=float(rng.uniform(-0.05, 0.05)))
        c = mm.conservatism(mp, pv)
        v = mm.worst_case(mp, pv, method="vertex")
        exact_gap.append(abs(v.cost - c["J_wc_opt"]) / max(v.cost, 1e-12))
        excess.append(c["rel_excess"])
        order_ok &= c["J_printed"] <= c["J_nominal"] + 1e-9 <= c["J_wc_opt"] + 2e-9
        mrows.append(tuple(_g(c[k]) for k in ("J_printed", "J_nominal", "J_wc_opt",
                                               "J_wc_tightened")) + (f"{c['rel_excess']:.1e}",))
    sec.results["minimax"] = {"Ny": 6, "Nu": 2, "w_max": w_max, "rel_excess": excess,
                              "cutting_plane_vs_vertex_rel_gap": exact_gap}
    sec.blocks.append(Para(
        "Minimax δ-MPC of §5.5 (5-105…5-130), Ny = 6, Nu = 2 (the thesis's Table 5-3 horizons), "
        f"T = 0.01 s, a disturbance through the input channel with |w| ≤ {w_max} V (our "
        "assumption: the thesis gives neither G nor w_max). The printed QCQP (5-129)/(5-130) "
        "minimises over u and w jointly, i.e. it is the best case; the exact min-max is solved "
        "by cutting planes and checked against full vertex enumeration (2^6 vertices). "
        "Measured: the move of the nominal/tightened QP (the one the controller and the "
        "generated C use) has a worst-case cost within the relative excess below of the exact "
        "min-max optimum: with input-only constraints and an additive disturbance the min-max "
        "move is practically the nominal move."))
    sec.blocks.append(Table(("J printed (best case)", "J nominal", "J min-max (exact)",
                             "J worst of tightened move", "relative excess"), tuple(mrows),
                            caption="Minimax costs at random states (sbw2, T = 0.01 s)"))
    sec.checks.append(Check("cutting-plane minimax equals full vertex enumeration",
                            "worst_case(cutting_plane) vs worst_case(vertex), random states",
                            max(exact_gap) < 1e-6, "#mpc", f"max rel. gap {max(exact_gap):.1e}"))
    sec.checks.append(Check("the printed §5.5 QCQP is the best case, not the worst case",
                            "J_printed ≤ J_nominal ≤ J_min-max at every sampled state", order_ok,
                            "#mpc"))
    sec.results.update(res)
    return sec


def section_closed_loop(ctx) -> Section:
    """Closed loop (Fig 5-5 style): δ-MPC vs q-MPC vs classic MPC across sampling periods."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sbw_design.io import save_figure
    from sbw_design.model.plant import builtin
    from sbw_design.sim.closedloop import run_figure
    from sbw_design.sim.run import run_controller
    from sbw_design.studies.comparisons import compare_operators

    sec = Section("closed-loop", "Closed-loop simulation: FTC δ-MPC, q-MPC, classic MPC")
    p = builtin("sbw2")
    Ts = (0.01, 0.1) if ctx.quick else (0.001, 0.01, 0.1)
    dur = 10.0
    rows = compare_operators(p, "f1", Ts, duration=dur)
    sec.results["fig5_5"] = rows
    sec.blocks.append(Para(
        "Scenario §5.4 f1 (thesis fault definitions, docs/simulation.md), 10 s, driver torque "
        "16 sin(t) N·m, V = 20 m/s, gains from the repaired Theorem 5.2 at each T. The thesis's "
        "T = 1 s case is omitted: Ny·T = 20 s exceeds the run."))
    if 0.1 in Ts:  # what the T = 0.1 runs actually do (measured here, not assumed)
        coarse = [(r["controller"], r["delta_f_max_abs"], r["reference_rms"], r["u_max_abs"])
                  for r in rows if r["T"] == 0.1 and r["controller"] != "q-mpc"]
        sec.results["T0.1_tracking"] = coarse
        prm = {q.name: q.value for q in p.params}
        fc, H = prm["F_c"], prm["H"]
        sec.blocks.append(Para(
            "At T = 0.1 s no controller tracks: "
            + "; ".join(f"{c}: max |δ_f| = {d:.2g} rad, max |u| = {u:.2g} V (motor torque "
                        f"H·u ≤ {H * u:.2g} N·m)" for c, d, _, u in coarse)
            + f", against a reference of RMS {coarse[0][2]:.3g} rad and a Coulomb friction of "
              f"{fc:g} N·m. Both RMSEs are therefore close to the reference's own RMS, and the "
              "FTC-vs-classic check at T = 0.1 s compares two loops that do not follow the "
              "driver; its failure says nothing about fault tolerance."))
    sec.blocks.append(Table(("T [s]", "controller", "RMSE [rad]", "MAE [rad]", "SD [rad]",
                             "max|u| [V]", "QP failures"),
                            tuple((f"{r['T']:g}", r["controller"], _g(r["rmse"]), _g(r["mae"]),
                                   _g(r["sd"]), _g(r["u_max_abs"]), str(r["qp_failures"]))
                                  for r in rows), caption="Fig 5-5 comparison (ours)"))
    fig, ax = plt.subplots(figsize=(7, 4))
    for ctrl in ("delta-mpc", "q-mpc", "classic-mpc"):
        xs = [r["T"] for r in rows if r["controller"] == ctrl]
        ys = [r["rmse"] for r in rows if r["controller"] == ctrl]
        ax.semilogx(xs, ys, "o-", label=ctrl)
    ax.set_xlabel("T [s]")
    ax.set_ylabel("tracking RMSE [rad]")
    ax.legend()
    ax.grid(alpha=0.3)
    sec.blocks.append(Figure(ctx.savefig(fig, "fig5_5.png"),
                             "Tracking RMSE vs sampling period (scenario f1, §5.4)"))
    for T in Ts:
        by = {r["controller"]: r for r in rows if r["T"] == T}
        ftc, cls = by["delta-mpc"]["rmse"], by["classic-mpc"]["rmse"]
        sec.checks.append(Check(f"FTC δ-MPC beats classic MPC on fault f1 at T = {T:g}",
                                "closed-loop RMSE", ftc < cls, "#closed-loop",
                                f"{ftc:.4g} vs {cls:.4g}"))
        sec.checks.append(Check(f"δ-MPC and q-MPC closed loops coincide at T = {T:g}",
                                "|RMSE_δ − RMSE_q|",
                                abs(by["delta-mpc"]["rmse"] - by["q-mpc"]["rmse"]) < 1e-6,
                                "#closed-loop"))
    # §5.5: Theorem 5.3 + minimax (tightened) δ-MPC vs the §5.4 FTC and classic MPC
    mrows, mres = [], {}
    for scen in ("f2", "f4"):
        for ctrl in ("minimax", "delta-mpc", "classic-mpc"):
            run = run_controller(p, ctrl, scen, T=0.01, duration=dur, section="5.5")
            mt = run.summary["metrics"]
            mres[f"{ctrl}/{scen}"] = {"rmse": mt["rmse"], "mae": mt["mae"], "sd": mt["sd"]}
            mrows.append((scen, ctrl, _g(mt["rmse"]), _g(mt["mae"]), _g(mt["sd"]),
                          str(run.summary["constraints"]["qp_failures"])))
        better = mres[f"minimax/{scen}"]["rmse"] < mres[f"classic-mpc/{scen}"]["rmse"]
        sec.checks.append(Check(f"§5.5 minimax FTC beats classic MPC on fault {scen}",
                                "closed-loop RMSE, T = 0.01 s, V = 12 m/s", better,
                                "#closed-loop", f"{mres[f'minimax/{scen}']['rmse']:.4g} vs "
                                f"{mres[f'classic-mpc/{scen}']['rmse']:.4g}"))
    sec.results["section_5_5"] = mres
    sec.blocks.append(Para(
        "§5.5 scenarios (V = 12 m/s): the minimax controller is the Theorem 5.3 non-fragile "
        "observer + FTC law with the tightened minimax QP (equal to the nominal QP with "
        "input-only limits; see the MPC section for how close its move is to the exact min-max "
        "optimum); 'delta-mpc' is the §5.4 design with Theorem 5.2 gains."))
    sec.blocks.append(Table(("scenario", "controller", "RMSE [rad]", "MAE [rad]", "SD [rad]",
                             "QP failures"), tuple(mrows),
                            caption="§5.5 faults, T = 0.01 s (ours; the thesis shows figures "
                                    "only)"))
    for scen in ("f1", "f3") if ctx.quick else ("f1", "f2", "f3", "f4", "f5"):
        run = run_controller(p, "delta-mpc", scen, T=0.01, duration=dur)
        name = f"run_{scen}.png"
        save_figure(run_figure(run.result, f"FTC δ-MPC (scheme 5.4), {scen}, T = 0.01 s"),
                    ctx.out / name)
        sec.blocks.append(Figure(name, f"Scenario {scen}: fault vs estimate, reference vs "
                                       "front-wheel angle, u and Δu with limits, aligning torque"))
        c = run.summary["constraints"]
        sec.checks.append(Check(f"input constraints hold at every step ({scen})",
                                "max |u| ≤ 2.5 V and max |Δu| ≤ 0.2 V over the run",
                                c["u_max_abs"] <= 2.5 + 1e-9 and c["du_max_abs"] <= 0.2 + 1e-9,
                                "#closed-loop", f"{c['u_max_abs']:.3f} V, {c['du_max_abs']:.3f} V"))
    return sec


def section_table5_3(ctx) -> Section:
    """Table 5-3 (robustness to A variation) and Fig 5-12 (SD vs horizons), ours vs thesis."""
    from mpc_qp.settings import MPCSettings
    from sbw_design.model.plant import builtin
    from sbw_design.studies.comparisons import (
        fig5_12,
        plot_fig5_12,
        plot_table5_3,
        table5_3,
        table5_3_ordering,
    )

    sec = Section("table5-3", "Table 5-3 and Fig 5-12: robustness and horizons")
    p = builtin("sbw2")
    sec.blocks.append(Para(
        "Table 5-3 protocol (§5.5.3 scenario 2, docs/simulation.md §8): the (5-131) fault, "
        "r = 0.2 rad, the disturbance from t = 8 s, V = 12 m/s, T = 0.01 s, 10 s; A is varied "
        "by 5/15/25 % in the simulated plant only (every controller designed on the nominal "
        "model). 'δ-MPC' = Theorem 5.3 + minimax δ-MPC; the thesis's 'MPC' is ambiguous, so "
        "both readings run: nominal δ-MPC without fault information (classic-mpc) and the "
        "shift-operator MPC with fault information (q-mpc); PD gains kp = 5, kd = 0.5 (not "
        "printed in the thesis, not tuned). MAE and SD by (5-132)."))
    settings = {"thesis horizons Ny = 6, Nu = 2": MPCSettings(Ny=6, Nu=2),
                "our horizons Ny = 20, Nu = 4 (§5.3/§5.4 values)": MPCSettings(Ny=20, Nu=4)}
    for k, (label, st) in enumerate(settings.items()):
        rows = table5_3(p, settings=st)
        sec.results[f"table5_3_Ny{st.Ny}_Nu{st.Nu}"] = rows
        sec.blocks.append(Table(
            ("A variation", "method", "controller", "MAE ours", "MAE thesis", "SD ours",
             "SD thesis", "max|u| [V]"),
            tuple((f"{r['variation']:.0%}", r["method"], r["controller"], _g(r["mae"]),
                   "-" if r["thesis_mae"] is None else _g(r["thesis_mae"]), _g(r["sd"]),
                   "-" if r["thesis_sd"] is None else _g(r["thesis_sd"]), _g(r["u_max_abs"]))
                  for r in rows), caption=f"Table 5-3, {label} [rad]"))
        name = f"table5_3_{k}.png"
        plot_table5_3(rows, ctx.out / name)
        sec.blocks.append(Figure(name, f"Table 5-3 bars, {label}: ours (solid) vs thesis "
                                       "(hatched), log scale"))
        orders = table5_3_ordering(rows, mpc="classic-mpc")
        sec.results[f"table5_3_ordering_Ny{st.Ny}_Nu{st.Nu}"] = orders
        d_mpc = all(o["delta_lt_mpc"] for o in orders)
        mpc_pd = all(o["mpc_lt_pd"] for o in orders)
        d_pd = all(o["delta"] < o["PD"] for o in orders)
        where = "#table5-3"
        sec.checks.append(Check(f"Table 5-3 ({label}): δ-MPC beats MPC at every variation",
                                "MAE and SD, δ-MPC (minimax) vs nominal MPC", d_mpc, where))
        sec.checks.append(Check(f"Table 5-3 ({label}): δ-MPC beats PD at every variation",
                                "MAE and SD, δ-MPC (minimax) vs PD", d_pd, where))
        q_orders = table5_3_ordering(rows, mpc="q-mpc")
        sec.checks.append(Check(f"Table 5-3 ({label}): δ-MPC beats the shift-operator MPC "
                                "reading at every variation", "MAE and SD, δ-MPC (minimax, "
                                "Theorem 5.3 gains) vs q-mpc (Theorem 5.2 gains)",
                                all(o["delta_lt_mpc"] for o in q_orders), where))
        sec.checks.append(Check(f"Table 5-3 ({label}): MPC beats PD at every variation "
                                "(thesis ordering δ-MPC < MPC < PD)",
                                "MAE and SD, nominal MPC vs PD", mpc_pd, where))
    sec.blocks.append(Para(
        "Where our run contradicts the thesis (measured, not tuned away): at the thesis's "
        "Ny = 6, Nu = 2 every MPC variant saturates and fails to track on sbw2: with a cost on "
        "the output only and no terminal cost, a 60 ms horizon is shorter than the plant's "
        "0.2 s time constant and the unconstrained nominal MPC loop is unstable (spectral "
        "radius 1.017, computed independently of mpc_qp in tests/test_comparisons.py); PD is "
        "then best. At Ny = 20, Nu = 4 δ-MPC beats nominal MPC and PD, but nominal MPC (no "
        "fault information) loses to PD (it carries the fault as tracking error), and the "
        "shift-operator reading (q-mpc, the same FTC structure with Theorem 5.2 gains) is "
        "about 1 % better than δ-MPC: in exact arithmetic δ and q are the same controller, so "
        "that difference comes from the gains (Theorem 5.3 vs 5.2), not from the operator."))
    rows = fig5_12(p, Ny_values=(5, 10, 20) if ctx.quick else (5, 10, 20, 40),
                   Nu_values=(1, 2, 4))
    sec.results["fig5_12"] = rows
    plot_fig5_12(rows, ctx.out / "fig5_12.png")
    sec.blocks.append(Table(("Ny", "Nu", "SD [rad]", "MAE [rad]", "max|u| [V]"),
                            tuple((str(r["Ny"]), str(r["Nu"]), _g(r["sd"]), _g(r["mae"]),
                                   _g(r["u_max_abs"])) for r in rows),
                            caption="Fig 5-12 grid (f3, scheme 5.4, T = 0.01 s, population SD)"))
    sec.blocks.append(Figure("fig5_12.png", "Fig 5-12: SD of the tracking error vs Ny and Nu"))
    sd_at = {(r["Ny"], r["Nu"]): r["sd"] for r in rows}
    falls = all(sd_at[(5, nu)] > sd_at[(10, nu)] > sd_at[(20, nu)] for nu in (1, 2, 4))
    ny_spread = max(max(sd_at[(ny, nu)] for ny in (5, 10, 20)) -
                    min(sd_at[(ny, nu)] for ny in (5, 10, 20)) for nu in (1, 2, 4))
    nu_spread = max(max(sd_at[(ny, nu)] for nu in (1, 2, 4)) -
                    min(sd_at[(ny, nu)] for nu in (1, 2, 4)) for ny in (5, 10, 20))
    rises = ([r for r in rows if r["Ny"] == 40] and
             all(sd_at[(40, nu)] > sd_at[(20, nu)] for nu in (1, 2, 4)))
    sec.checks.append(Check("Fig 5-12: a longer prediction horizon lowers SD from Ny = 5 to 20",
                            "closed-loop SD over the grid", falls, "#table5-3",
                            "SD rises again at Ny = 40 (table)" if rises else ""))
    sec.checks.append(Check("Fig 5-12: Ny matters more than Nu", "SD spread over Ny vs over Nu",
                            ny_spread > nu_spread, "#table5-3",
                            f"{ny_spread:.3g} vs {nu_spread:.3g} rad"))
    return sec


def section_errata(ctx) -> Section:
    """Assumptions and thesis errata."""
    from sbw_design.thesis.load import errata

    errs = errata()
    sec = Section("errata", "Thesis errata and our assumptions")
    sec.blocks.append(Para(
        f"{len(errs)} thesis inconsistencies, each with its equation and our handling "
        "(sbw_design/thesis/data/errata.toml; docs/errata.md is generated from it). Every value "
        "the thesis does not give is listed with its source in docs/assumptions.md; plant "
        "values are in the plant section above."))
    sec.blocks.append(Table(("id", "chapter", "equation", "severity", "summary", "our handling"),
                            tuple((e.id, e.chapter, e.equation, e.severity, e.summary,
                                   e.handling) for e in errs)))
    sec.results["n_errata"] = len(errs)
    n = 0
    for heading, header, rows in assumption_tables():
        sec.blocks.append(Table(header, rows, caption=f"Assumptions: {heading}"))
        n += len(rows)
    sec.results["n_assumptions"] = n
    pending = sum(1 for _, _, rows in assumption_tables() for r in rows
                  if "pending" in r[-1].lower())
    sec.checks.append(Check("every value the thesis does not give is listed with its source, "
                            "none left pending", "docs/assumptions.md tables",
                            pending == 0 and n > 0, "#errata",
                            f"{n} assumptions, {pending} pending"))
    return sec


def assumption_tables() -> list[tuple[str, tuple[str, ...], tuple[tuple[str, ...], ...]]]:
    """The assumption tables (sbw_design/thesis/data/assumptions.toml, the source of
    docs/assumptions.md) as (section heading, header, rows)."""
    from sbw_design.thesis.load import assumptions

    return [(s.title, s.columns, s.rows) for s in assumptions().sections]
