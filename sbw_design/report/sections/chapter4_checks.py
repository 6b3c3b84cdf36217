"""Checks of the Chapter 4 section: the orderings the thesis claims for Tables 4-1 … 4-7, each
tested on our runs, with the thesis's own values (read from the data file) in the detail.

Every ordering here holds in the thesis's printed table (a test verifies that on the data),
so a FAIL is a difference between our runs and the thesis, explained in the section.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sbw_design.report.checks import Check, outcome

__all__ = ["DETECT_TOL", "checks_43", "checks_44", "checks_45", "checks_46", "checks_47",
           "constraint_check", "delta_limits_check", "thesis_43", "thesis_swarms",
           "thesis_sweep", "thesis_47",
           "FDI", "CONV"]

WHERE = "#chapter4"
#: |our alarm time − the printed FDI time| allowed [s]: the length of Scenario 1's fault
DETECT_TOL = 1.0
FDI, CONV = "Proposed MPC with FDI", "Conventional MPC without FDI"


def _g(x: float) -> str:
    return f"{x:.3g}"


def thesis_43(table_id: str) -> dict[float, dict[str, Any]]:
    """Table 4-1/4-2/4-3 by driver amplitude [N·m]: {'fdi'|'conv': {MAE, SD, DPP, time}}
    (DPP a number or a (lo, hi) range, None where not printed; time None for '-')."""
    from sbw_design.studies.chapter4 import amplitude_of
    from sbw_design.thesis.load import parse_cell, table

    t = table(table_id)
    out: dict[float, dict[str, Any]] = {}
    for r in t.row_names():
        row: dict[str, Any] = {}
        for key, head in (("fdi", FDI), ("conv", CONV)):
            cols = {c.split(" / ")[1]: c for c in t.col_names() if c.startswith(head)}
            row[key] = {"MAE": t.value(r, cols["MAE"]), "SD": t.value(r, cols["SD"]),
                        "time": parse_cell(t.cell(r, cols["FDI time"])),
                        "alarm": t.cell(r, cols["FDI alarm"]),
                        "DPP": parse_cell(t.cell(r, cols["DPP"])) if "DPP" in cols else None}
        out[amplitude_of(r)] = row
    return out


def thesis_swarms() -> dict[str, dict[str, float]]:
    """Table 4-4, column D = 20: optimiser row label -> {'MAE', 'SD'}."""
    from sbw_design.thesis.load import table

    t = table("4-4")
    col = t.col_names()[0]
    labels = dict.fromkeys(r.split(" / ")[0] for r in t.row_names())
    return {lab: {"MAE": t.value(f"{lab} / Mean", col), "SD": t.value(f"{lab} / Std", col)}
            for lab in labels}


def thesis_sweep(table_id: str) -> dict[tuple[int, int, int], dict[str, float]]:
    """Table 4-5 or 4-6: (Np, Nc, particles) -> {'SD', 'MAE', 'Max error'}."""
    from sbw_design.thesis.load import table

    t = table(table_id)
    return {tuple(int(t.value(r, c)) for c in ("Np", "Nc", "particles")):
            {c: t.value(r, c) for c in ("SD", "MAE", "Max error")} for r in t.row_names()}


def thesis_47() -> dict[str, dict[str, float]]:
    """Table 4-7: method -> {'SD', 'MAE'}."""
    from sbw_design.thesis.load import table

    t = table("4-7")
    return {m: {p: t.value(p, m) for p in t.row_names()} for m in t.col_names()}


def _pairs(rows: Sequence[Mapping[str, Any]]) -> list[tuple[Mapping[str, Any], Mapping[str, Any]]]:
    by = {(r["amplitude"], r["controller"]): r for r in rows}
    return [(by[(a, "atskf-mpc")], by[(a, "ch4-mpc")])
            for a in sorted({r["amplitude"] for r in rows})]


def _ordering(tid: str, pairs: list, metric: str, label: str) -> Check:
    ok = all(f[metric] < c[metric] for f, c in pairs)
    detail = "; ".join(f"{f['amplitude']:g} sin t: {_g(f[metric])} vs {_g(c[metric])}"
                       for f, c in pairs)
    return outcome(f"Table {tid}: FDI-MPC has a lower {label} than MPC without FDI at every "
                   "driver torque", f"{label} of the tracking error, FDI-MPC vs conventional MPC",
                   ok, WHERE, detail)


def checks_43(rows: Mapping[str, list[dict[str, Any]]],
              free: list[dict[str, Any]]) -> list[Check]:
    """Tables 4-1 … 4-3: MAE and SD orderings, detection (√, time), DPP ordering; no false
    alarm without a fault, no alarm of the MPC without FDI (×)."""
    out: list[Check] = []
    for tid, rs in rows.items():
        pairs, th = _pairs(rs), thesis_43(tid)
        out += [_ordering(tid, pairs, "mae", "MAE"), _ordering(tid, pairs, "sd", "SD")]
        ok, det = True, []
        for f, _ in pairs:
            want = th[f["amplitude"]]["fdi"]["time"]
            a = f["alarm"]
            ok &= a is not None and a >= f["onset"] and abs(a - want) <= DETECT_TOL
            det.append(f"{f['amplitude']:g} sin t: {'none' if a is None else f'{a:.2f} s'} vs "
                       f"{want:g} s")
        out.append(outcome(f"Table {tid}: the FDI alarm is raised after the fault onset, within "
                           f"{DETECT_TOL:g} s of the printed FDI time, at every driver torque",
                           "first alarm of the hypothesis test (4-43)…(4-45) vs the thesis",
                           ok, WHERE, "; ".join(det)))
        if any(th[a]["fdi"]["DPP"] is not None for a in th):
            out.append(outcome(f"Table {tid}: FDI-MPC keeps a higher DPP than MPC without FDI "
                               "at every driver torque", "DPP = 100·RMS(δ_f)/RMS(r) after the "
                               "onset", all(f["dpp"] > c["dpp"] for f, c in pairs), WHERE,
                               "; ".join(f"{f['dpp']:.1f} % vs {c['dpp']:.1f} %"
                                         for f, c in pairs)))
    conv = [r for rs in rows.values() for r in rs if r["controller"] == "ch4-mpc"]
    out.append(outcome("Chapter 4 FDI raises no false alarm, and the MPC without FDI none at all",
                       "alarms of the fault-free runs (every driver torque) and of the "
                       "conventional MPC", all(r["alarm"] is None for r in free + conv), WHERE,
                       f"{len(free)} fault-free and {len(conv)} conventional runs"))
    return out


def _best(values: Mapping[str, float]) -> str:
    return min(values, key=values.__getitem__)


def checks_44(runs: list[dict[str, Any]], qp: Mapping[str, Any]) -> list[Check]:
    """Table 4-4: the thesis's best MAE, best SD and MAE ranking among the swarms (median run
    over the seeds); no swarm below the exact optimum; the exact QP below every swarm."""
    from sbw_design.report.sections.chapter4 import SWARMS
    from sbw_design.studies.chapter4 import median_by_mae

    th = thesis_swarms()
    med = {lab: median_by_mae([r for r in runs if r["optimizer"] == opt])
           for lab, opt in SWARMS.items()}
    ours = {m: {lab: med[lab][m.lower()] for lab in SWARMS} for m in ("MAE", "SD")}
    out = []
    for m in ("MAE", "SD"):
        want = _best({lab: th[lab][m] for lab in SWARMS})
        got = _best(ours[m])
        out.append(outcome(f"Table 4-4: {want} has the lowest {m} of the five swarms",
                           f"{m} of the median-MAE run over the seeds", got == want, WHERE,
                           f"lowest here: {got} ({_g(ours[m][got])} vs {_g(ours[m][want])})"))
    rank_th = sorted(SWARMS, key=lambda lab: th[lab]["MAE"])
    rank = sorted(SWARMS, key=lambda lab: ours["MAE"][lab])
    out.append(outcome("Table 4-4: the swarms rank " + " < ".join(rank_th) + " in MAE",
                       "MAE ranking of the median runs", rank == rank_th, WHERE,
                       "ours: " + " < ".join(rank)))
    low = min(r["min_rel_gap"] for r in runs)
    out.append(outcome("No swarm move has a lower SMPC cost (4-68) than the exact QP optimum",
                       "min over samples and runs of (J_swarm − J_QP)/J_QP", low >= -1e-6, WHERE,
                       f"{low:.2e}"))
    best = min(r["mae"] for r in runs)
    out.append(outcome("The exact QP of the same SMPC problem tracks better than every swarm",
                       "MAE, exact QP vs the best swarm run", qp["mae"] < best, WHERE,
                       f"{_g(qp['mae'])} vs {_g(best)}"))
    return out


def _cpso(rows: list[dict[str, Any]]) -> dict[tuple[int, int], dict[str, Any]]:
    return {(r["Np"], r["Nc"]): r for r in rows if r["optimizer"] == "cpso"}


def checks_45(rows: list[dict[str, Any]]) -> list[Check]:
    """Table 4-5: the shortest Np is worst, the longest worse than the nominal, and Np matters
    more than Nc (SMPC-CPSO MAE; the exact QP's in the detail)."""
    from sbw_design.report.sections.chapter4 import NOMINAL

    Np0, Nc0, _ = NOMINAL
    cp, qp = _cpso(rows), {(r["Np"], r["Nc"]): r for r in rows if r["optimizer"] == "qp"}
    nps = sorted(np_ for np_, nc in cp if nc == Nc0)
    ncs = sorted(nc for np_, nc in cp if np_ == Np0)

    def mae(d: Mapping[tuple[int, int], Any], key: tuple[int, int]) -> float:
        return d[key]["mae"]

    def qp_detail(keys: list[tuple[int, int]]) -> str:
        return "exact QP: " + ", ".join(f"{k}: {_g(mae(qp, k))}" for k in keys if k in qp)

    short, long_ = (nps[0], Nc0), (nps[-1], Nc0)
    others = [(n, Nc0) for n in nps[1:]]
    spread_np = max(mae(cp, (n, Nc0)) for n in nps) - min(mae(cp, (n, Nc0)) for n in nps)
    spread_nc = max(mae(cp, (Np0, c)) for c in ncs) - min(mae(cp, (Np0, c)) for c in ncs)
    return [
        outcome(f"Table 4-5: the shortest prediction horizon (Np = {nps[0]}) gives the largest "
                f"SMPC-CPSO error (Nc = {Nc0})", "MAE over Np",
                all(mae(cp, short) > mae(cp, k) for k in others), WHERE,
                f"Np = {nps[0]}: {_g(mae(cp, short))}, others ≤ "
                f"{_g(max(mae(cp, k) for k in others))}; " + qp_detail([short, (Np0, Nc0)])),
        outcome(f"Table 4-5: Np = {nps[-1]} gives a larger SMPC-CPSO error than Np = {Np0}",
                "MAE", mae(cp, long_) > mae(cp, (Np0, Nc0)), WHERE,
                f"{_g(mae(cp, long_))} vs {_g(mae(cp, (Np0, Nc0)))}; "
                + qp_detail([long_, (Np0, Nc0)])),
        outcome("Table 4-5: the prediction horizon matters more than the control horizon",
                f"spread of the SMPC-CPSO MAE over Np (Nc = {Nc0}) vs over Nc (Np = {Np0})",
                spread_np > spread_nc, WHERE, f"{_g(spread_np)} vs {_g(spread_nc)}")]


def checks_46(rows: list[dict[str, Any]]) -> list[Check]:
    """Table 4-6: the error falls over the three smallest swarms; from the nominal 10
    particles on it stays below the error of the next smaller swarm."""
    from sbw_design.report.sections.chapter4 import NOMINAL

    by = {r["particles"]: r["mae"] for r in rows}
    ns = sorted(by)
    first = ns[:3]
    big = [n for n in ns if n >= NOMINAL[2]]
    below = max(n for n in ns if n < NOMINAL[2])
    det = ", ".join(f"{n}: {_g(by[n])}" for n in ns)
    return [
        outcome(f"Table 4-6: the SMPC-CPSO error falls from {first[0]} to {first[1]} to "
                f"{first[2]} particles", "MAE over the swarm size",
                all(by[a] > by[b] for a, b in zip(first, first[1:], strict=False)), WHERE, det),
        outcome(f"Table 4-6: from {NOMINAL[2]} particles on the error stays below that with "
                f"{below}", "MAE", all(by[n] < by[below] for n in big), WHERE, det)]


def checks_47(t47: Mapping[str, Mapping[str, Any]]) -> list[Check]:
    """Table 4-7: SMPC-CPSO < SMPC < MPC in MAE and in SD (MPC = the §4.3 FDI-MPC, SMPC = the
    same SMPC problem solved exactly)."""
    def both(a: str, b: str) -> tuple[bool, str]:
        x, y = t47[a], t47[b]
        return (x["mae"] < y["mae"] and x["sd"] < y["sd"],
                f"MAE {_g(x['mae'])} vs {_g(y['mae'])}, SD {_g(x['sd'])} vs {_g(y['sd'])}")

    out = []
    for a, b, la, lb in (("smpc", "mpc", "SMPC", "MPC"), ("smpc_cpso", "smpc", "SMPC-CPSO", "SMPC"),
                         ("smpc_cpso", "mpc", "SMPC-CPSO", "MPC")):
        ok, det = both(a, b)
        out.append(outcome(f"Table 4-7: {la} beats {lb} in MAE and SD (Case III)",
                           "MAE and SD of the tracking error", ok, WHERE, det))
    return out


def constraint_check(what: str, rows: Sequence[Mapping[str, Any]]) -> list[Check]:
    """Every run within the Chapter 4 actuator limits (§4.3.4.1), with no QP failure."""
    from sbw_design.thesis.load import settings

    s = settings("4.3")
    umax = max(r["u_max_abs"] for r in rows)
    dumax = max(r["du_max_abs"] for r in rows)
    fails = sum(r["qp_failures"] + r["nonfinite_u"] for r in rows)
    ok = umax <= s.u_max + 1e-9 and dumax <= s.du_max + 1e-9 and fails == 0
    return [outcome(f"Chapter 4 limits hold in the {what}",
                    f"max |u| ≤ {s.u_max:g} V, max |Δu| ≤ {s.du_max:g} V per sample, no QP "
                    "failure", ok, WHERE,
                    f"{len(rows)} runs: {umax:.3g} V, {dumax:.3g} V, {fails} failures")]


def delta_limits_check(where: str, rows: Sequence[Mapping[str, Any]]) -> list[Check]:
    """The Chapter 5 δ-FTC runs on Chapter 4 scenarios within its own limits (MPCSettings)."""
    from mpc_qp.settings import MPCSettings

    s = MPCSettings()
    d = [r for r in rows if r["controller"] == "delta-mpc"]
    umax, dumax = max(r["u_max_abs"] for r in d), max(r["du_max_abs"] for r in d)
    fails = sum(r["qp_failures"] + r["nonfinite_u"] for r in d)
    return [outcome(f"Chapter 5 δ-FTC stays within its limits on the {where}",
                    f"max |u| ≤ {s.u_max:g} V, max |Δu| ≤ {s.du_max:g} V per sample, no QP "
                    "failure", umax <= s.u_max + 1e-9 and dumax <= s.du_max + 1e-9 and fails == 0,
                    WHERE, f"{len(d)} runs: {umax:.3g} V, {dumax:.3g} V, {fails} failures")]
