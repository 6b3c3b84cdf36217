"""Report section: the word-length study (thesis Tables 5-1, 5-2, 5-4) beside the thesis.

Runs :mod:`sbw_design.studies.wordlength` with its documented protocol (docs/wordlength.md):
the same
controller in δ and q form, float64 plant, per-matrix Q formats for the coefficients (W bits),
states and accumulators at 2W, round to nearest, saturation, scenario f3, 10 s, MPC move by the
closed-form law + saturation. Both readings of the thesis's RMSE are shown.
"""

from __future__ import annotations

from typing import Any

from sbw_design.io import save_figure
from sbw_design.report.doc import Check, Figure, Para, Section, Table

SCHEMES = (("5.3", "5-1"), ("5.4", "5-2"), ("5.5", "5-4"))


def _g(x: Any) -> str:
    if x is None:
        return "—"
    return f"{x:.3g}" if isinstance(x, float) else str(x)


def _cell(r: dict[str, Any], key: str) -> str:
    if r.get("error"):
        return "not realisable"
    v = _g(r[key])
    notes = [] if r["stable"] else ["not stable"]
    if r.get("overflows"):
        notes.append(f"{r['overflows']} overflows")
    return f"{v} ({', '.join(notes)})" if notes else v


def _delta_beats_q(d: dict[str, Any], q: dict[str, Any]) -> bool:
    """δ ranks above q: realisable beats not realisable, a δ-stable quantised loop beats an
    unstable one (a finite run's RMSE says little about a loop that is not δ-stable), and
    between equals the smaller rmse_vs_float wins."""
    if d.get("error") or d["rmse_vs_float"] is None:
        return False
    if q.get("error") or q["rmse_vs_float"] is None:
        return True
    if bool(d["stable"]) != bool(q["stable"]):
        return bool(d["stable"])
    return bool(d["rmse_vs_float"] < q["rmse_vs_float"])


def section_wordlength(ctx: Any) -> Section:
    """Word-length study: Tables 5-1, 5-2, 5-4 (δ vs q), sweeps, minimum bits, fragility."""
    from sbw_design.report.render_wordlength import sweep_figure
    from sbw_design.studies.wordlength import (
        StudyConfig,
        min_bits,
        prepare,
        run_study,
        sweep,
        thesis_rows,
    )

    sec = Section("tables", "Word length: Tables 5-1, 5-2, 5-4 (δ vs q in fixed point)")
    where = "#tables"
    sec.blocks.append(Para(
        "Protocol (docs/wordlength.md; where the thesis is silent the choice is ours): the same "
        "controller built in δ and in q form, run in float64 and at W bits on the same closed "
        "loop (plant in float64); every coefficient matrix in its own Q format of W bits "
        "(integer bits from its range), states and accumulators at 2W as on an MCU with a "
        "double-width accumulator, round to nearest, saturation; scenario f3 (gradual loss of "
        "effectiveness), 10 s; MPC move by the closed-form law (5-36)/(5-69) + saturation "
        "(no QP constraint is active in these runs); Ny = 0.2 s / T. rmse_vs_float: front-wheel "
        "angle of the quantised run vs the float run; rmse_tracking: tracking error of the "
        "quantised run. 'stable': spectral radius of the quantised linear loop < 1."))
    Ts = (0.01,) if ctx.quick else (0.01, 0.001)
    all_ratios: list[float] = []
    prepared: dict[tuple[str, float], Any] = {}  # design + float references, reused below
    for scheme, tid in SCHEMES:
        th = thesis_rows(scheme)
        for T in Ts:
            if ctx.quick and scheme != "5.4" and T != 0.01:
                continue
            cfg = StudyConfig(scheme=scheme, T=T, fragility=not ctx.quick)
            prepared[(scheme, T)] = prepare(cfg)
            st = run_study(cfg, ctx=prepared[(scheme, T)])
            key = f"table{tid}_T{T:g}"
            sec.results[key] = st.to_dict()
            bits = list(cfg.bits)
            rows = []
            for op, lab in (("delta", "δ"), ("q", "q")):
                rows.append((f"{lab} thesis (T = 0.01)", *(_g(th[op].get(b)) for b in bits)))
                rows.append((f"{lab} ours rmse_vs_float",
                             *(_cell(st.row(op, b), "rmse_vs_float") for b in bits)))
                rows.append((f"{lab} ours rmse_tracking",
                             *(_cell(st.row(op, b), "rmse_tracking") for b in bits)))
            sec.blocks.append(Table(("row", *(f"{b} bits" for b in bits)), tuple(rows),
                                    caption=f"Table {tid} (scheme {scheme}), T = {T:g} s, "
                                            "RMSE [rad]"))
            if cfg.fragility:
                frag = []
                for r in st.rows:
                    f = r.get("fragility")
                    if f and not r.get("error"):
                        frag.append((r["operator"], str(r["bits"]),
                                     "holds" if f["holds"] else "FAILS", f"{f['margin']:.3g}",
                                     "holds" if f["holds_decay"] else "FAILS"))
                if frag:
                    sec.blocks.append(Table(
                        ("operator", "bits", "certificate (α = 0)", "margin",
                         "certificate at the design α"), tuple(frag),
                        caption=f"Fragility, scheme {scheme}, T = {T:g} s: the LMI certificate "
                                "re-run with the quantised gains"))
            ok = [b for b in bits if b >= 12]
            better = all(_delta_beats_q(st.row("delta", b), st.row("q", b)) for b in ok)
            sec.checks.append(Check(
                f"Table {tid}, T = {T:g}: δ beats q at 12 and 16 bits (the thesis's trend)",
                "rmse_vs_float of the whole controller, δ vs q", better, where))
            if T == 0.01:
                ratios = []
                for op in ("delta", "q"):
                    for b in bits:
                        r = st.row(op, b)
                        if not r.get("error") and r["rmse_vs_float"]:
                            ratios.append(th[op][b] / r["rmse_vs_float"])
                all_ratios += ratios
                within = bool(ratios) and all(0.5 <= x <= 2 for x in ratios)
                sec.checks.append(Check(
                    f"Table {tid}: the thesis's RMSE values are reproduced (within a factor 2)",
                    "thesis value / our rmse_vs_float for every realisable cell", within, where,
                    f"ratios {min(ratios):.2g} … {max(ratios):.2g}" if ratios else
                    "no realisable cell"))
    sec.blocks.append(Para(
        "Cells list overflow events (saturations counted by the evaluator over the run) and "
        "loops that are not δ-stable: an 8-bit cell with hundreds of overflows is a saturated "
        "controller, not a small quantisation error. Fragility: with α = 0 the certificate is "
        "the δ-stability of the quantised error dynamics; at the design decay rate α it fails "
        "at every word length because the repaired LMIs are solved to a tight optimum (relative "
        "LMI margins 1e-4…1e-6 in float, Theorem sections), which any coefficient rounding "
        "uses up."))
    # per part at fast sampling: which part carries the δ advantage
    for part in ("observer", "mpc"):
        cfg = StudyConfig(scheme="5.4", T=0.001, quantize=part, fragility=False,
                          bits=(10, 12, 16), duration=2.0 if ctx.quick else 10.0)
        st = run_study(cfg)
        sec.results[f"{part}_only_T0.001"] = st.to_dict()
        sec.blocks.append(Table(("operator", *(f"{b} bits" for b in cfg.bits)),
                                tuple((op, *(_cell(st.row(op, b), "rmse_vs_float")
                                             for b in cfg.bits)) for op in ("delta", "q")),
                                caption=f"Only the {part} part in fixed point (rest float64), "
                                        "scheme 5.4, T = 0.001 s, rmse_vs_float [rad]"))
        ok = all(_delta_beats_q(st.row("delta", b), st.row("q", b)) for b in cfg.bits)
        sec.checks.append(Check(f"with only the {part} in fixed point at T = 0.001, δ beats q at "
                                "10, 12 and 16 bits", f"rmse_vs_float, {part} quantised", ok,
                                where))
    cfg = StudyConfig(scheme="5.4", T=0.001, quantize="observer", fragility=False,
                      bits=(8, 12, 16), coef_scaling="element",
                      duration=2.0 if ctx.quick else 10.0)
    st = run_study(cfg)
    sec.results["observer_only_element_T0.001"] = st.to_dict()
    sec.blocks.append(Table(("operator", *(f"{b} bits" for b in cfg.bits)),
                            tuple((op, *(_cell(st.row(op, b), "rmse_vs_float")
                                         for b in cfg.bits)) for op in ("delta", "q")),
                            caption="Observer only, block-floating-point coefficients "
                                    "(--coef-scaling element, as the generated fixed-point C "
                                    "stores them), scheme 5.4, T = 0.001 s, rmse_vs_float [rad]"))
    ok = all(_delta_beats_q(st.row("delta", b), st.row("q", b)) and st.row("delta", b)["stable"]
             for b in cfg.bits)
    sec.checks.append(Check("with block-floating-point coefficients and the observer in fixed "
                            "point at T = 0.001, δ beats q at 8, 12 and 16 bits (δ-stable)",
                            "rmse_vs_float, observer quantised, --coef-scaling element", ok,
                            where))
    sec.blocks.append(Para(
        "Under the per-matrix protocol T = 0.001 cannot be stored in 8 bits (every Q format has "
        "frac ≤ W, LSB 2^-8 > T), so T·δx̂ underflows and the 8-bit δ observer freezes; with "
        "one exponent per coefficient (block floating point) T keeps 8 significant bits and "
        "the δ observer beats q at 8 bits as well."))
    sec.blocks.append(Para(
        "The 'mpc' part includes the nominal model (5-38) that the §5.4 scheme integrates "
        "(δx = A x + B u in δ form, x⁺ = A_q x + B_q u in q form); the QP constants themselves "
        "are the same in δ and q. Each part alone favours δ at T = 0.001 (tables above), yet "
        "with the whole controller in fixed point q is ahead at 16 bits in all three schemes "
        "(the failed T = 0.001 checks). We have not isolated why: the errors of the two parts "
        "do not add (q's whole-controller error is smaller than its MPC-only error), and we "
        "report the cells as measured."))
    # sweep and minimum word length
    cfg = StudyConfig(scheme="5.4", T=0.01, fragility=False)
    c = prepared[("5.4", 0.01)]  # the Table 5-2 study's design and float runs (same settings)
    rows = sweep(cfg, ctx=c) if not ctx.quick else sweep(cfg, bits=(4, 8, 12, 16, 20, 24),
                                                         ctx=c)
    sec.results["sweep_5.4_T0.01"] = rows
    save_figure(sweep_figure(rows, thesis=thesis_rows("5.4"),
                             title="Scheme 5.4, T = 0.01 s: RMSE vs word length"),
                ctx.out / "wordlength_sweep.png")
    sec.blocks.append(Figure("wordlength_sweep.png", "RMSE vs word length (4 … 24 bits), δ and "
                                                      "q, both readings, thesis Table 5-2 marked"))
    mb = min_bits(cfg, 0.01, ctx=c, hi=24)
    sec.results["min_bits_tol0.01"] = mb
    sec.blocks.append(Para(
        "Minimum word length with rmse_vs_float ≤ 0.01 rad and a δ-stable quantised loop "
        f"(scheme 5.4, T = 0.01 s): δ {mb['delta']['min_bits']} bits, q "
        f"{mb['q']['min_bits']} bits."))
    sec.blocks.append(Para(
        "Where our results contradict the thesis (measured, not tuned; docs/wordlength.md §5): "
        f"our rmse_vs_float values at T = 0.01 s are {min(all_ratios):.2g}–"
        f"{max(all_ratios):.2g}× smaller than the thesis's, 4 bits is never realisable for the "
        "whole controller (the MPC parameter vector holds τ_a next to angles of ~0.03 rad in "
        "one format), and the MPC constants are identical in δ and q (the QP is multiplied out "
        "offline), so the δ advantage comes from the observer, whose q coefficients crowd near "
        "1, not from the optimisation. Evaluated the thesis's literal way (free response in "
        "δ-derivatives, `--law prediction`), the δ prediction matrices span 13 decades and δ "
        "is not realisable below 32 bits."))
    return sec
