"""Section: Chapter 4 — Tables 4-1 … 4-7 (FDI-MPC, SMPC with swarms) beside the thesis's, the
orderings the thesis claims as checks, and the Chapter 5 δ-FTC on the same fault scenarios.

Compute only (plain data and checks); :mod:`.chapter4_render` renders. The thesis values are
read from ``sbw_design/thesis/data/tables.toml`` (:func:`sbw_design.thesis.load.table`), here
to derive the configurations and the orderings, in the renderer to print them beside ours.
The swarm runs that several tables use are shared tasks (one per seed), so each runs once.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import partial
from typing import Any

from sbw_design.report.checks import Check
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.sections import chapter4_checks as chk
from sbw_design.report.sections.chapter4_render import render
from sbw_design.report.shared import gains_of

__all__ = ["ID", "TITLE", "parts", "shared_tasks", "render", "plan", "Plan", "SCENARIOS_43",
           "SWARMS"]

ID = "chapter4"
TITLE = "Chapter 4: FDI-MPC and SMPC-CPSO (Tables 4-1 … 4-7), and the Chapter 5 δ-FTC beside them"
WHERE = "#" + ID
#: Tables 4-1 … 4-3 -> the §4.3.4.1 scenario each reports (sbw_design/thesis/data/faults.toml)
SCENARIOS_43 = {"4-1": "f1", "4-2": "f2", "4-3": "f3"}
#: Table 4-4 row label -> optimiser of sbw_design.control.ch4.pso
SWARMS = {"SMPC-PSO": "pso", "SMPC-CPSO": "cpso", "SMPC-CLPSO": "clpso",
          "SMPC-HCLPSO": "hclpso", "SMPC-DE": "de"}
#: the nominal §4.4 configuration (Np, Nc, particles) of SMPCSettings / Tables 4-5, 4-6
NOMINAL = (20, 4, 10)
SIGNAL_EVERY = 5  # figure signals: every 5th sample (20 Hz)


def _thesis_rows(table_id: str) -> list[tuple[int, ...]]:
    """(Np, Nc, particles) of every row of Table 4-5 or 4-6, read from the data file."""
    from sbw_design.thesis.load import table

    t = table(table_id)
    return [tuple(int(t.value(r, c)) for c in ("Np", "Nc", "particles")) for r in t.row_names()]


@dataclass(frozen=True)
class Plan:
    """What one run mode computes: driver amplitudes of Tables 4-1 … 4-3, run lengths [s],
    the swarm seeds of Table 4-4, the (Np, Nc, particles) of Tables 4-5 and 4-6."""

    amplitudes: tuple[float, ...]
    duration_43: float
    duration_44: float
    seeds: tuple[int, ...]
    horizons: tuple[tuple[int, int, int], ...]
    particles: tuple[int, ...]


def plan(quick: bool) -> Plan:
    """The full plan: every printed row, 15 s runs (§4.4.4 Case III), 3 seeds. ``--quick``:
    16 sin t only, 8 s §4.4 runs (the Case III fault is over at 7 s), one seed, the extreme
    and nominal horizons and 2/6/10 particles."""
    from sbw_design.studies.chapter4 import amplitude_of
    from sbw_design.thesis.load import table

    amps = tuple(amplitude_of(r) for r in table("4-1").row_names())
    hz = tuple(_thesis_rows("4-5"))
    parts = tuple(p for _, _, p in _thesis_rows("4-6"))
    if not quick:
        return Plan(amps, 15.0, 15.0, (0, 1, 2), hz, parts)
    nps = [np_ for np_, nc, _ in hz if nc == NOMINAL[1]]
    keep = {(min(nps), NOMINAL[1]), (max(nps), NOMINAL[1]), NOMINAL[:2],
            (NOMINAL[0], min(nc for _, nc, _ in hz))}
    return Plan((16.0,), 15.0, 8.0, (0,), tuple(h for h in hz if h[:2] in keep),
                tuple(p for p in parts if p <= NOMINAL[2]))


def _plant() -> Any:
    from sbw_design.model.plant import builtin

    return builtin("sbw2")


# ---- shared tasks -------------------------------------------------------------------------

def swarm_runs(ctx: Context, inputs: Mapping[str, Any], *, seed: int) -> list[dict[str, Any]]:
    """Table 4-4: every swarm of :data:`SWARMS` at the nominal configuration, swarm seed
    ``seed``, with the per-sample cost gap to the exact QP."""
    from sbw_design.studies.chapter4 import smpc_row, smpc_settings

    dur = plan(ctx.quick).duration_44
    return [smpc_row(_plant(), smpc_settings(opt, compare_qp=True), seed=seed, duration=dur)
            for opt in SWARMS.values()]


def exact_qp_run(ctx: Context, inputs: Mapping[str, Any]) -> dict[str, Any]:
    """The same SMPC problem solved exactly as a QP each sample (nominal configuration)."""
    from sbw_design.studies.chapter4 import smpc_row, smpc_settings

    return smpc_row(_plant(), smpc_settings("qp"), seed=0, duration=plan(ctx.quick).duration_44)


def horizon_runs(ctx: Context, inputs: Mapping[str, Any], *, half: int) -> list[dict[str, Any]]:
    """Table 4-5 (every other row, ``half`` = 0 or 1): SMPC-CPSO and the exact QP at each
    (Np, Nc), seed 0; the nominal row comes from the Table 4-4 runs."""
    from sbw_design.studies.chapter4 import smpc_row, smpc_settings

    pl = plan(ctx.quick)
    rows = []
    for Np, Nc, n in [h for h in pl.horizons if h != NOMINAL][half::2]:
        for opt in ("cpso", "qp"):
            rows.append(smpc_row(_plant(), smpc_settings(opt, Np=Np, Nc=Nc, particles=n),
                                 seed=0, duration=pl.duration_44))
    return rows


def shared_tasks(quick: bool) -> list[Task]:
    """The section's shared tasks (weights: CPU seconds, measured on one core)."""
    pl = plan(quick)
    w = pl.duration_44 / 15.0
    out = [Task(f"ch4:swarms:s{s}", partial(swarm_runs, seed=s), weight=23.0 * w)
           for s in pl.seeds]
    out.append(Task("ch4:smpc-qp", exact_qp_run, weight=0.6 * w))
    out += [Task(f"ch4:horizons:{k}", partial(horizon_runs, half=k), weight=20.0 * w)
            for k in (0, 1)]
    return out


# ---- parts ---------------------------------------------------------------------------------

def compute_43(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Tables 4-1 … 4-3 (FDI-MPC and MPC without FDI at each driver torque), fault-free runs
    (false alarms), and the Chapter 5 δ-FTC and the SMPC on the same §4.3 scenarios."""
    from sbw_design.studies.chapter4 import fdi_row, run_row

    pl, p = plan(ctx.quick), _plant()
    rows = {}
    for tid, f in SCENARIOS_43.items():
        rows[tid] = [fdi_row(p, c, f, a, pl.duration_43,
                             SIGNAL_EVERY if (f == "f2" and a == 16.0) else 0)
                     for a in pl.amplitudes for c in ("atskf-mpc", "ch4-mpc")]
    free = [fdi_row(p, "atskf-mpc", "none", a, pl.duration_43) for a in pl.amplitudes]
    g = gains_of(inputs, "5.2", 0.01)
    ch5 = [run_row(p, c, "4.3", f, duration=pl.duration_43, gains=g,
                   signal_every=SIGNAL_EVERY if f == "f2" else 0)
           for f in SCENARIOS_43.values() for c in ("delta-mpc", "smpc-qp")]
    data = {"t43": rows, "t43_free": free, "ch5_43": ch5, "plan": pl.__dict__}
    checks = chk.checks_43(rows, free) + chk.constraint_check(
        "§4.3 runs", [r for v in rows.values() for r in v] + free)
    checks += chk.delta_limits_check("§4.3 scenarios", ch5)
    return Computed(data, tuple(checks), {"chapter4_ch5.png": _figure(rows, ch5)})


def _figure(rows: Mapping[str, list[dict[str, Any]]], ch5: list[dict[str, Any]]
            ) -> dict[str, Any]:
    """Figure data: MAE per §4.3 scenario and method (16 sin t), and e(t) on Scenario 2."""
    at16 = [r for v in rows.values() for r in v if r["amplitude"] == 16.0]
    runs = [{"method": r["controller"], "fault": r["fault"], "mae": r["mae"],
             **({"t": r["t"], "e": r["e"]} if "e" in r else {})} for r in at16 + ch5]
    onset = next(r["onset"] for r in at16 if r["fault"] == "f2")
    return {"kind": "chapter4_ch5", "runs": runs, "signal_fault": "f2", "onset": onset}


def compute_44(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Table 4-4: the swarms at the nominal configuration over the seeds, beside the exact QP."""
    seeds = plan(ctx.quick).seeds
    runs = [r for s in seeds for r in inputs[f"ch4:swarms:s{s}"]]
    qp = inputs["ch4:smpc-qp"]
    checks = chk.checks_44(runs, qp) + chk.constraint_check("Table 4-4 runs", runs + [qp])
    return Computed({"t44_runs": runs, "t44_qp": qp}, tuple(checks))


def _nominal_cpso(inputs: Mapping[str, Any]) -> dict[str, Any]:
    return next(r for r in inputs["ch4:swarms:s0"] if r["optimizer"] == "cpso")


def compute_45(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Table 4-5: SMPC-CPSO (and the exact QP) over the prediction and control horizons."""
    rows = inputs["ch4:horizons:0"] + inputs["ch4:horizons:1"]
    rows += [_nominal_cpso(inputs), inputs["ch4:smpc-qp"]]
    rows.sort(key=lambda r: (r["Nc"] != NOMINAL[1], r["Nc"], r["Np"], r["optimizer"]))
    checks = chk.checks_45(rows) + chk.constraint_check("Table 4-5 runs", rows)
    return Computed({"t45": rows}, tuple(checks))


def compute_46_47(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Table 4-6 (swarm size), Table 4-7 (MPC vs SMPC vs SMPC-CPSO, Case III) and the
    Chapter 5 δ-FTC on the same Case III scenario."""
    from sbw_design.studies.chapter4 import run_row, smpc_row, smpc_settings

    pl, p = plan(ctx.quick), _plant()
    Np, Nc, n0 = NOMINAL
    t46 = [smpc_row(p, smpc_settings("cpso", particles=n, compare_qp=True), seed=0,
                    duration=pl.duration_44)
           for n in pl.particles if n != n0]
    t46 = sorted(t46 + [_nominal_cpso(inputs)], key=lambda r: r["particles"])
    mpc = [run_row(p, c, "4.4", "f1", duration=pl.duration_44) for c in ("atskf-mpc", "ch4-mpc")]
    t47 = {"mpc": mpc[0], "mpc_conv": mpc[1], "smpc": inputs["ch4:smpc-qp"],
           "smpc_cpso": _nominal_cpso(inputs)}
    ch5 = [run_row(p, "delta-mpc", "4.4", "f1", duration=pl.duration_44,
                   gains=gains_of(inputs, "5.2", 0.01))]
    checks: list[Check] = chk.checks_46(t46) + chk.checks_47(t47)
    checks += chk.constraint_check("Table 4-6 and 4-7 runs", t46 + mpc)
    checks += chk.delta_limits_check("§4.4 Case III scenario", ch5)
    return Computed({"t46": t46, "t47": t47, "ch5_44": ch5}, tuple(checks))


def parts(quick: bool) -> tuple[Task, ...]:
    """The section's parts (weights: CPU seconds on one core)."""
    w = plan(quick).duration_44 / 15.0
    return (Task("chapter4:4.3", compute_43, ("designs:5.2",), weight=7.0 if quick else 16.0),
            Task("chapter4:4-4", compute_44, tuple(f"ch4:swarms:s{s}" for s in plan(quick).seeds)
                 + ("ch4:smpc-qp",), weight=0.1),
            Task("chapter4:4-5", compute_45, ("ch4:horizons:0", "ch4:horizons:1",
                                               "ch4:swarms:s0", "ch4:smpc-qp"), weight=0.1),
            Task("chapter4:4-6-4-7", compute_46_47, ("designs:5.2", "ch4:swarms:s0",
                                                      "ch4:smpc-qp"), weight=12.0 * w))

