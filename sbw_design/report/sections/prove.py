"""Section: the generated C proven free of runtime errors (Frama-C EVA).

For every C target and controller, :func:`codegen.prove.prove` runs Frama-C's EVA on a
directory written by ``sbw-design codegen`` (the shared ``cdir:*`` tasks) through a generated
analysis driver. Fixed-point targets: every raw value of every input on every step of an
unbounded run from ``sbw_ctrl_init``. Float targets: one step from the state box of the range
analysis, inputs in their declared ranges, and the box shown invariant (by induction every
step of every run). The verdict is taken as ``codegen.prove`` states it: "proven", or "not
proven" with the claims that were shown and the reason the rest was not.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from pathlib import Path
from typing import Any

from sbw_design.report.checks import missing, outcome, skipped
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Code, Para, Table
from sbw_design.report.shared import C_TARGETS

ID = "prove"
TITLE = "Generated C proven free of runtime errors (Frama-C EVA)"
WHERE = "#prove"
LABELS = {"delta-mpc": "δ-MPC (scheme 5.4)", "q-mpc": "shift-operator MPC (scheme 5.4)",
          "classic-mpc": "classic MPC", "pd": "PD"}
#: CPU seconds of one proof (measured on the thesis controllers, Frama-C 25)
_MPC = {"c-double": 9.0, "c-float": 9.0, "c-fixed16": 2.0, "c-fixed32": 2.0}
WEIGHTS = {"delta-mpc": _MPC, "q-mpc": _MPC, "classic-mpc": _MPC,
           "pd": dict.fromkeys(C_TARGETS, 0.6)}


def runs(quick: bool) -> tuple[tuple[str, str], ...]:
    """(controller, target) of every proof."""
    if quick:
        return (("delta-mpc", "c-fixed16"), ("delta-mpc", "c-float"), ("pd", "c-fixed32"))
    return tuple((c, t) for c in LABELS for t in C_TARGETS)


def _claim(controller: str, target: str) -> str:
    return (f"{target} {LABELS[controller]}: the generated C is proven free of runtime errors "
            "(Frama-C EVA)")


def _how(target: str) -> str:
    if target.startswith("c-fixed"):
        return ("sbw-design prove: EVA over every raw input value, every step of an unbounded "
                "run from sbw_ctrl_init; 0 alarms and every statement of sbw_ctrl_step reached")
    return ("sbw-design prove: EVA over one step from the range analysis's state box, inputs in "
            "their declared ranges; 0 alarms, return code 0, finite outputs and the box shown "
            "invariant")


def compute(ctx: Context, inputs: Mapping[str, Any], *, controller: str,
            target: str) -> Computed:
    """One proof: verdict, claims shown, alarms, the analysed ranges and the rerun command."""
    key = f"{controller}/{target}"
    need = missing(("frama-c",))
    if need:
        return Computed({key: {"skipped": True}},
                        (skipped(_claim(controller, target), _how(target), WHERE, need),))
    from codegen.prove import prove

    cdir = inputs[f"cdir:{controller}:{target}"]
    r = prove(cdir["path"])
    name = Path(cdir["path"]).name
    rerun = r.command.replace(f"cd {r.directory} ", f"cd {name} ")
    data = {"verdict": r.verdict, "reasons": r.reasons, "claims": r.claims,
            "alarms": [a.__dict__ for a in r.alarms], "analyser": r.analyser,
            "step_coverage": r.step_coverage, "seconds": r.seconds,
            "inputs": r.assumptions.get("inputs", []), "steps": r.assumptions.get("steps", ""),
            "commands": [cdir["command"], f"sbw-design prove {name}"], "frama_c": rerun}
    detail = "proven" if r.proven else r.verdict[:200]
    return Computed({key: data}, (outcome(_claim(controller, target), _how(target), r.proven,
                                          WHERE, f"{detail} ({r.analyser})"),))


def _ranges(d: Mapping[str, Any]) -> str:
    """The analysed input ranges in words."""
    parts = []
    for ch in d["inputs"]:
        if "raw_min" in ch:
            scale = f", i.e. ±{ch['raw_max'] / 2 ** ch['frac']:.4g} with {ch['frac']} " \
                    "fraction bits" if ch.get("frac") is not None else ""
            parts.append(f"{ch['channel']} ∈ [{ch['raw_min']}, {ch['raw_max']}] "
                         f"(raw{scale})")
        else:
            parts.append(f"{ch['channel']} ∈ [{ch['min']:.4g}, {ch['max']:.4g}]")
    return "; ".join(parts) + f"; steps: {d['steps']}"


def _statement(key: str, d: Mapping[str, Any]) -> str:
    controller, target = key.split("/")
    head = f"{target} {LABELS[controller]}: "
    if d["verdict"] == "proven":
        shown = "" if target.startswith("c-fixed") else f" Shown: {'; '.join(d['claims'])}."
        return (head + f"proven free of runtime errors by {d['analyser']} over {_ranges(d)}."
                + shown)
    shown = "; ".join(d["claims"]) or "nothing"
    alarms = f"{len(d['alarms'])} alarm(s); " if d["alarms"] else ""
    return (head + f"{alarms}{d['verdict']}. What EVA did show: {shown}. Ranges: "
            f"{_ranges(d)}.")


def render(data: Mapping[str, Any]) -> list[Block]:
    """Verdict table, one statement per run, the rerun commands."""
    done = {k: v for k, v in data.items() if not v.get("skipped")}
    out: list[Block] = [Para(
        "Each generated directory (the δ-MPC FTC of §5.4, its shift-operator twin, classic MPC "
        "and the PD law, sbw2, T = 0.01 s, repaired Theorem 5.2 gains, each target's default "
        "QP realisation; the minimax controller needs Theorem 5.3 gains and is proven by "
        "benchmarks/prove_times.py) is analysed by Frama-C EVA through a "
        "generated driver (codegen/prove.py): signed overflow, value-changing conversions, "
        "shifts of negative values, invalid memory accesses, uninitialised reads and "
        "non-finite floats are alarms. On the float MPC targets the program proven is the one "
        "with its declared state limits (in-place clamps of the nominal model (5-38) and the "
        "observer (5-40) states, sbw_design/control/limits.py; they make the state box "
        "invariant by construction and do not bind in the thesis scenarios), and the exact "
        "QP solver's work storage is part of the induction (docs/mpc.md). A verdict other "
        "than proven is stated as codegen.prove gives it.")]
    if not done:
        out.append(Para("No proof ran on this machine (Frama-C is not installed): see the "
                        "skipped checks for the install command."))
        return out
    out.append(Table(("controller", "target", "verdict", "alarms", "sbw_ctrl_step coverage",
                      "EVA time [s]"),
                     tuple((k.split("/")[0], k.split("/")[1],
                            "proven" if v["verdict"] == "proven" else "not proven",
                            str(len(v["alarms"])), f"{100 * v['step_coverage']:.1f} %",
                            f"{v['seconds']:.1f}") for k, v in done.items()),
                     caption="Frama-C EVA on the generated C"))
    out += [Para(_statement(k, v)) for k, v in done.items()]
    out.append(Para("To rerun one proof (from a directory holding gains.json, see the generated-C "
                    "section for the synth command):"))
    out.append(Code("\n".join(f"{v['commands'][0]} && {v['commands'][1]}"
                              for v in done.values())))
    if done:
        first = next(iter(done.values()))
        out.append(Para("The EVA command sbw-design prove runs (here for the first directory):"))
        out.append(Code(first["frama_c"]))
    return out


def parts(quick: bool) -> tuple[Task, ...]:
    """One part per proof (without Frama-C the C directories are not generated for it)."""
    have = not missing(("frama-c",))
    return tuple(Task(f"prove:{c}:{t}", partial(compute, controller=c, target=t),
                      (f"cdir:{c}:{t}",) if have else (), weight=WEIGHTS[c][t])
                 for c, t in runs(quick))
