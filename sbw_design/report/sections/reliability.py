"""Section: reliability of the tool's own inputs: the gain-file tamper study and the
command-line bad-input study (what was tried, what was refused, nothing accepted)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sbw_design.report.checks import outcome
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Para, Table

ID = "reliability"
TITLE = "Reliability: tampered gain files and bad input"


def tamper(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Mutate every field of valid 5.1/5.2/5.3 gain files (sbw2, T = 0.01 s) and feed every
    mutant to every command that reads gain files (:mod:`sbw_design.design.tamper`)."""
    from sbw_design.design.tamper import summary

    s = summary(full_gates_every=40 if ctx.quick else 10)
    data = {k: s[k] for k in ("mutations", "gate_runs", "refused", "neutral_accepted",
                              "accepted", "by_theorem", "seconds")}
    data["accepted_cases"] = list(s["accepted_cases"])[:20]
    data["neutral_examples"] = sorted(set(s["neutral_cases"]))[:12]
    return Computed({"tamper": data}, (outcome(
        "no edited or forged gain file is accepted by verify, certify, codegen, step, simulate "
        "or wordlength", "tamper study: every field mutated, stale and recomputed digests",
        s["accepted"] == 0 and s["mutations"] > 1000, f"#{ID}",
        f"{s['mutations']} mutations, {s['refused']} refused, {s['neutral_accepted']} "
        f"meaning-preserving, {s['accepted']} accepted"),))


def bad_input(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Every numeric option of every command with non-finite, huge, negative, zero and text
    values, and path options with missing files and directories (:mod:`sbw_design.cli.fuzz`)."""
    from sbw_design.cli import fuzz

    s = fuzz.summary()
    data = {k: s[k] for k in ("cases", "refused", "ok", "internal_error")}
    data["failures"] = s["failures"][:10]
    return Computed({"fuzz": data}, (outcome(
        "bad input never gives a traceback or an internal error: a one-line refusal naming "
        "the field, or a run when the value is acceptable", "command-line bad-input study",
        s["internal_error"] == 0 and s["cases"] >= 300, f"#{ID}",
        f"{s['cases']} cases, {s['refused']} refused, {s['ok']} accepted as valid, "
        f"{s['internal_error']} internal errors"),))


def render(data: Mapping[str, Any]) -> list[Block]:
    """The two studies' counts, per theorem for the tamper study."""
    t, f = data["tamper"], data["fuzz"]
    rows = tuple((th, str(v["mutations"]), str(v["refused"]), str(v["neutral_accepted"]),
                  str(v["accepted"])) for th, v in t["by_theorem"].items())
    out: list[Block] = [
        Para("A gain file is the artefact that crosses from design to the microcontroller. "
             "Every field of valid repaired 5.1, 5.2 and 5.3 files was mutated (values scaled, "
             "negated, zeroed, made huge, text, booleans, nulls; shapes; deletions; misspelt "
             "additions; relabelled T, theorem and plant), each mutant once with its stale "
             "digest and once with a recomputed one (a forged file), and fed to the commands "
             "that read gain files. A mutation counts as meaning-preserving only when it "
             "parses to the same values or edits a record the verifier never reads, and "
             "verification gives the same result."),
        Table(("theorem", "mutations", "refused", "meaning-preserving", "accepted"), rows,
              caption=f"Tamper study: {t['mutations']} mutations, {t['gate_runs']} command "
                      f"runs, {t['accepted']} accepted"),
        Para("Meaning-preserving examples: " + "; ".join(t["neutral_examples"])),
        Para(f"Bad input: {f['cases']} command lines with bad numbers and paths; {f['refused']} "
             f"refused with a one-line message naming the field, {f['ok']} were acceptable "
             f"values and ran, {f['internal_error']} internal errors or tracebacks.")]
    if t["accepted_cases"] or f["failures"]:
        out.append(Para("Accepted or failing cases: " + "; ".join(
            [*t["accepted_cases"], *(" ".join(x["argv"]) for x in f["failures"])])))
    return out


PARTS = (Task("reliability:tamper", tamper, weight=55.0),
         Task("reliability:fuzz", bad_input, weight=30.0))
