"""Section: the word-length study (thesis Tables 5-1, 5-2, 5-4) beside the thesis.

Runs :mod:`sbw_design.studies.wordlength` with its documented protocol (docs/wordlength.md):
the same controller in δ and q form, float64 plant, per-matrix Q formats for the coefficients
(W bits), states and accumulators at 2W, round to nearest, saturation, scenario f3, 10 s, MPC
move by the closed-form law + saturation. Both readings of the thesis's RMSE are shown.

The study is split into parts (one table and sampling period each, the part-only studies, the
sweep, the minimum word length) that run in parallel; the Table 5-2 preparation (design,
programs, float references) is the shared ``wl-prep:5.4@0.01`` task, reused by the sweep and
the minimum-bits search.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

from sbw_design.report.checks import Check, outcome
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Figure, Para, Table
from sbw_design.report.shared import part_duration, prepare_from

ID = "tables"
TITLE = "Word length: Tables 5-1, 5-2, 5-4 (δ vs q in fixed point)"
WHERE = "#tables"
SCHEMES = (("5.3", "5-1"), ("5.4", "5-2"), ("5.5", "5-4"))
PART_BITS = (10, 12, 16)
ELEMENT_BITS = (8, 12, 16)
_THEOREM = {"5.3": "5.1", "5.4": "5.2", "5.5": "5.3"}  # scheme -> theorem of its gains


def row(study: Mapping[str, Any], operator: str, bits: int) -> dict[str, Any]:
    """The row of a stored study (``Study.to_dict()``) for ``operator`` at ``bits``."""
    for r in study["rows"]:
        if r["operator"] == operator and r["bits"] == bits:
            return r
    raise KeyError((operator, bits))


def delta_beats_q(d: Mapping[str, Any], q: Mapping[str, Any]) -> bool:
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


def thesis_columns(scheme: str, bits: tuple[int, ...]) -> dict[str, list[float | None]]:
    """The thesis table of ``scheme`` aligned with ``bits`` (None where it has no cell)."""
    from sbw_design.studies.wordlength import thesis_rows

    th = thesis_rows(scheme)
    return {op: [th[op].get(b) for b in bits] for op in ("delta", "q")}


def _table_cfg(ctx: Context, scheme: str, T: float) -> Any:
    from sbw_design.studies.wordlength import StudyConfig

    return StudyConfig(scheme=scheme, T=T, fragility=not ctx.quick)


def compute_table(ctx: Context, inputs: Mapping[str, Any], *, scheme: str, tid: str,
                  T: float) -> Computed:
    """One thesis table at one T: δ and q at every word length (with fragility in the full
    run), the trend check, and at T = 0.01 s the thesis-value check."""
    from sbw_design.studies.wordlength import run_study

    cfg = _table_cfg(ctx, scheme, T)
    prep = inputs.get(f"wl-prep:{scheme}@{T:g}") or prepare_from(cfg, inputs)
    st = run_study(cfg, ctx=prep).to_dict()
    bits = tuple(cfg.bits)
    th = thesis_columns(scheme, bits)
    st["thesis"] = th
    checks: list[Check] = [outcome(
        f"Table {tid}, T = {T:g}: δ beats q at 12 and 16 bits (the thesis's trend)",
        "rmse_vs_float of the whole controller, δ vs q",
        all(delta_beats_q(row(st, "delta", b), row(st, "q", b)) for b in bits if b >= 12),
        WHERE)]
    data: dict[str, Any] = {f"table{tid}_T{T:g}": st}
    if T == 0.01:
        ratios = []
        for op in ("delta", "q"):
            for b, t in zip(bits, th[op], strict=True):
                r = row(st, op, b)
                if not r.get("error") and r["rmse_vs_float"]:
                    ratios.append(t / r["rmse_vs_float"])
        data[f"ratios_table{tid}"] = ratios
        checks.append(outcome(
            f"Table {tid}: the thesis's RMSE values are reproduced (within a factor 2)",
            "thesis value / our rmse_vs_float for every realisable cell",
            bool(ratios) and all(0.5 <= x <= 2 for x in ratios), WHERE,
            f"ratios {min(ratios):.2g} … {max(ratios):.2g}" if ratios else
            "no realisable cell"))
    return Computed(data, tuple(checks))


def compute_part_only(ctx: Context, inputs: Mapping[str, Any], *, part: str) -> Computed:
    """Only the observer or only the MPC part in fixed point (scheme 5.4, T = 0.001 s)."""
    from sbw_design.studies.wordlength import StudyConfig, run_study

    cfg = StudyConfig(scheme="5.4", T=0.001, quantize=part, fragility=False, bits=PART_BITS,
                      duration=part_duration(ctx.quick))
    st = run_study(cfg, ctx=inputs["wl-prep:5.4@0.001"]).to_dict()
    ok = all(delta_beats_q(row(st, "delta", b), row(st, "q", b)) for b in cfg.bits)
    return Computed({f"{part}_only_T0.001": st}, (outcome(
        f"with only the {part} in fixed point at T = 0.001, δ beats q at 10, 12 and 16 bits",
        f"rmse_vs_float, {part} quantised", ok, WHERE),))


def compute_element(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Observer only with block-floating-point coefficients (as the fixed-point C stores them)."""
    from sbw_design.studies.wordlength import StudyConfig, run_study

    cfg = StudyConfig(scheme="5.4", T=0.001, quantize="observer", fragility=False,
                      bits=ELEMENT_BITS, coef_scaling="element",
                      duration=part_duration(ctx.quick))
    st = run_study(cfg, ctx=inputs["wl-prep:5.4@0.001"]).to_dict()
    ok = all(delta_beats_q(row(st, "delta", b), row(st, "q", b)) and row(st, "delta", b)["stable"]
             for b in cfg.bits)
    return Computed({"observer_only_element_T0.001": st}, (outcome(
        "with block-floating-point coefficients and the observer in fixed point at T = 0.001, "
        "δ beats q at 8, 12 and 16 bits (δ-stable)",
        "rmse_vs_float, observer quantised, --coef-scaling element", bool(ok), WHERE),))


def compute_sweep(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """RMSE vs word length (scheme 5.4, T = 0.01 s) from the shared Table 5-2 preparation."""
    from sbw_design.studies.wordlength import StudyConfig, sweep, thesis_rows

    cfg = StudyConfig(scheme="5.4", T=0.01, fragility=False)
    c = inputs["wl-prep:5.4@0.01"]
    rows = sweep(cfg, ctx=c) if not ctx.quick else sweep(cfg, bits=(4, 8, 12, 16, 20, 24), ctx=c)
    th = {op: sorted(v.items()) for op, v in thesis_rows("5.4").items()}
    fig = {"kind": "wordlength_sweep", "title": "Scheme 5.4, T = 0.01 s: RMSE vs word length",
           "rows": [{k: r.get(k) for k in ("operator", "bits", "rmse_vs_float",
                                           "rmse_tracking")} for r in rows],
           "thesis": th}
    return Computed({"sweep_5.4_T0.01": rows}, (), {"wordlength_sweep.png": fig})


def compute_min_bits(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Smallest word length with rmse_vs_float ≤ 0.01 rad and a δ-stable loop."""
    from sbw_design.studies.wordlength import StudyConfig, min_bits

    cfg = StudyConfig(scheme="5.4", T=0.01, fragility=False)
    mb = min_bits(cfg, 0.01, ctx=inputs["wl-prep:5.4@0.01"], hi=24)
    return Computed({"min_bits_tol0.01": mb})


def parts(quick: bool) -> tuple[Task, ...]:
    """The study's parts, in the report's order (weights: seconds on one core, measured)."""
    Ts = (0.01,) if quick else (0.01, 0.001)
    out = []
    for scheme, tid in SCHEMES:
        for T in Ts:
            needs = [f"designs:{_THEOREM[scheme]}"]
            if scheme == "5.4":  # the shared preparation (same settings, see shared.py)
                needs.append(f"wl-prep:5.4@{T:g}")
            out.append(Task(f"tables:{tid}@{T:g}",
                            partial(compute_table, scheme=scheme, tid=tid, T=T), tuple(needs),
                            weight=5.0 if T == 0.01 else 28.0))
    out += [Task(f"tables:{p}-only", partial(compute_part_only, part=p),
                 ("wl-prep:5.4@0.001",), weight=5.0 if quick else 22.0)
            for p in ("observer", "mpc")]
    out.append(Task("tables:element", compute_element, ("wl-prep:5.4@0.001",),
                    weight=5.0 if quick else 25.0))
    out.append(Task("tables:sweep", compute_sweep, ("wl-prep:5.4@0.01",),
                    weight=8.0 if quick else 25.0))
    out.append(Task("tables:min-bits", compute_min_bits, ("wl-prep:5.4@0.01",), weight=14.0))
    return tuple(out)



# --------------------------------------------------------------------------------------------
# render
# --------------------------------------------------------------------------------------------


def _g(x: Any) -> str:
    if x is None:
        return "—"
    return f"{x:.3g}" if isinstance(x, float) else str(x)


def _cell(r: Mapping[str, Any], key: str) -> str:
    if r.get("error"):
        return "not realisable"
    v = _g(r[key])
    notes = [] if r["stable"] else ["not stable"]
    if r.get("overflows"):
        notes.append(f"{r['overflows']} overflows")
    return f"{v} ({', '.join(notes)})" if notes else v


PROTOCOL = (
    "Protocol (docs/wordlength.md; where the thesis is silent the choice is ours): the same "
    "controller built in δ and in q form, run in float64 and at W bits on the same closed loop "
    "(plant in float64); every coefficient matrix in its own Q format of W bits (integer bits "
    "from its range), states and accumulators at 2W as on an MCU with a double-width "
    "accumulator, round to nearest, saturation; scenario f3 (gradual loss of effectiveness), "
    "10 s; MPC move by the closed-form law (5-36)/(5-69) + saturation (no QP constraint is "
    "active in these runs); Ny = 0.2 s / T. rmse_vs_float: front-wheel angle of the quantised "
    "run vs the float run; rmse_tracking: tracking error of the quantised run. 'stable': "
    "spectral radius of the quantised linear loop < 1.")
NOTES = (
    "Cells list overflow events (saturations counted by the evaluator over the run) and loops "
    "that are not δ-stable: an 8-bit cell with hundreds of overflows is a saturated controller, "
    "not a small quantisation error. Fragility: with α = 0 the certificate is the δ-stability "
    "of the quantised error dynamics; at the design decay rate α it fails at every word length "
    "because the repaired LMIs are solved to a tight optimum (relative LMI margins 1e-4…1e-6 "
    "in float, Theorem sections), which any coefficient rounding uses up.")
UNDERFLOW = (
    "Under the per-matrix protocol T = 0.001 cannot be stored in 8 bits (every Q format has "
    "frac ≤ W, LSB 2^-8 > T), so T·δx̂ underflows and the 8-bit δ observer freezes; with one "
    "exponent per coefficient (block floating point) T keeps 8 significant bits and the δ "
    "observer beats q at 8 bits as well.")
PARTS_NOTE = (
    "The 'mpc' part includes the nominal model (5-38) that the §5.4 scheme integrates "
    "(δx = A x + B u in δ form, x⁺ = A_q x + B_q u in q form); the QP constants themselves are "
    "the same in δ and q. Each part alone favours δ at T = 0.001 (tables above), yet with the "
    "whole controller in fixed point q is ahead at 16 bits in all three schemes (the failed "
    "T = 0.001 checks). We have not isolated why: the errors of the two parts do not add (q's "
    "whole-controller error is smaller than its MPC-only error), and we report the cells as "
    "measured.")


def _table_blocks(st: Mapping[str, Any], scheme: str, tid: str, T: float) -> list[Block]:
    bits = list(st["settings"]["bits"])
    rows = []
    for op, lab in (("delta", "δ"), ("q", "q")):
        rows.append((f"{lab} thesis (T = 0.01)", *(_g(v) for v in st["thesis"][op])))
        rows.append((f"{lab} ours rmse_vs_float",
                     *(_cell(row(st, op, b), "rmse_vs_float") for b in bits)))
        rows.append((f"{lab} ours rmse_tracking",
                     *(_cell(row(st, op, b), "rmse_tracking") for b in bits)))
    out: list[Block] = [Table(("row", *(f"{b} bits" for b in bits)), tuple(rows),
                              caption=f"Table {tid} (scheme {scheme}), T = {T:g} s, RMSE [rad]")]
    if st["settings"]["fragility"]:
        frag = [(r["operator"], str(r["bits"]), "holds" if f["holds"] else "FAILS",
                 f"{f['margin']:.3g}", "holds" if f["holds_decay"] else "FAILS")
                for r in st["rows"] if (f := r.get("fragility")) and not r.get("error")]
        if frag:
            out.append(Table(("operator", "bits", "certificate (α = 0)", "margin",
                              "certificate at the design α"), tuple(frag),
                             caption=f"Fragility, scheme {scheme}, T = {T:g} s: the LMI "
                                     "certificate re-run with the quantised gains"))
    return out


def _ops_table(st: Mapping[str, Any], caption: str) -> Table:
    bits = list(st["settings"]["bits"])
    return Table(("operator", *(f"{b} bits" for b in bits)),
                 tuple((op, *(_cell(row(st, op, b), "rmse_vs_float") for b in bits))
                       for op in ("delta", "q")), caption=caption)


def render(data: Mapping[str, Any]) -> list[Block]:
    """The three tables (and fragility), part-only tables, sweep, minimum bits, contradictions."""
    out: list[Block] = [Para(PROTOCOL)]
    for scheme, tid in SCHEMES:
        for T in (0.01, 0.001):
            if f"table{tid}_T{T:g}" in data:
                out += _table_blocks(data[f"table{tid}_T{T:g}"], scheme, tid, T)
    out.append(Para(NOTES))
    for part in ("observer", "mpc"):
        out.append(_ops_table(data[f"{part}_only_T0.001"],
                              f"Only the {part} part in fixed point (rest float64), scheme 5.4, "
                              "T = 0.001 s, rmse_vs_float [rad]"))
    out.append(_ops_table(data["observer_only_element_T0.001"],
                          "Observer only, block-floating-point coefficients (--coef-scaling "
                          "element, as the generated fixed-point C stores them), scheme 5.4, "
                          "T = 0.001 s, rmse_vs_float [rad]"))
    out += [Para(UNDERFLOW), Para(PARTS_NOTE),
            Figure("wordlength_sweep.png", "RMSE vs word length (4 … 24 bits), δ and q, both "
                                           "readings, thesis Table 5-2 marked")]
    mb = data["min_bits_tol0.01"]
    out.append(Para("Minimum word length with rmse_vs_float ≤ 0.01 rad and a δ-stable quantised "
                    f"loop (scheme 5.4, T = 0.01 s): δ {mb['delta']['min_bits']} bits, q "
                    f"{mb['q']['min_bits']} bits."))
    ratios = [x for _, tid in SCHEMES for x in data.get(f"ratios_table{tid}", [])]
    span = f"{min(ratios):.2g}–{max(ratios):.2g}× smaller" if ratios else "not comparable"
    out.append(Para(
        "Where our results contradict the thesis (measured, not tuned; docs/wordlength.md §5): "
        f"our rmse_vs_float values at T = 0.01 s are {span} than the thesis's, 4 bits is never "
        "realisable for the whole controller (the MPC parameter vector holds τ_a next to angles "
        "of ~0.03 rad in one format), and the MPC constants are identical in δ and q (the QP is "
        "multiplied out offline), so the δ advantage comes from the observer, whose q "
        "coefficients crowd near 1, not from the optimisation. Evaluated the thesis's literal "
        "way (free response in δ-derivatives, `--law prediction`), the δ prediction matrices "
        "span 13 decades and δ is not realisable below 32 bits."))
    return out
