"""Section: the generated C, proven equal to the Python reference, and its figures.

Runs what an embedded engineer runs (``sbw-design synth``, ``codegen``, ``step``, then ``make
test`` / ``make mcu-test`` inside each output directory) on the δ-MPC FTC of §5.4 (sbw2,
T = 0.01 s, repaired Theorem 5.2 gains), and measures instructions per step (callgrind on the
host, qemu -icount on the Cortex-M4) and flash/RAM (arm-none-eabi-size, -fstack-usage).

The gain file and the ``codegen`` directories are shared tasks; :func:`build_target` (one
shared task per target) builds and measures one directory, :func:`compute` turns them into
checks. A check whose toolchain is missing here is SKIPPED with the install command.
"""

from __future__ import annotations

import subprocess
from collections.abc import Mapping
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from sbw_design.report.checks import Check, missing, outcome, skipped
from sbw_design.report.compute import Computed, Context, Task
from sbw_design.report.doc import Block, Code, Para, Table
from sbw_design.report.shared import cli

ID = "codegen"
TITLE = "Generated C for the Cortex-M4"
WHERE = "#codegen"
# the controller's budget on the Cortex-M4: 16 KiB flash, 2 KiB RAM, 20 000 instructions/step
FLASH_MAX, RAM_MAX, INSTR_MAX = 16 * 1024, 2 * 1024, 20_000
HOST, ARM, VALGRIND = ("gcc", "make"), ("arm-none-eabi-gcc", "qemu-system-arm", "make"), \
    ("valgrind", "gcc", "make")
N_ROWS = 300


def targets(quick: bool) -> tuple[str, ...]:
    """The C targets of the section."""
    return ("c-float", "c-fixed16") if quick else ("c-double", "c-float", "c-fixed16",
                                                   "c-fixed32")


def _make(d: Path, target: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["make", "-s", "-C", str(d), target], capture_output=True, text=True,
                          timeout=900)


def rows_file(path: Path, rng: np.random.Generator, n: int) -> np.ndarray:
    """A steering-like input sequence: y follows r with noise, τ_a of a few N·m."""
    t = np.arange(n) * 0.01
    r = 0.034 * np.sin(t) + rng.normal(0, 0.002, n)
    y = r + rng.normal(0, 0.003, n)
    tau = 20 * np.sin(t) + rng.normal(0, 1, n)
    rows = np.column_stack([y, r, tau])
    path.write_text("\n".join(" ".join(f"{v:.17g}" for v in row) for row in rows) + "\n")
    return rows


def _read_u(text: str, column: int) -> np.ndarray:
    return np.array([float(ln.split()[column]) for ln in text.splitlines() if ln.strip()])


def _step(ctx: Context, gains: str, tgt: str, d: Path) -> tuple[Path, np.ndarray]:
    """The input rows (same seed for every target) and ``sbw-design step`` on them."""
    inputs = d.parent / f"rows-{tgt}.txt"
    rows_file(inputs, ctx.rng(7), N_ROWS)
    out = d.parent / f"step-{tgt}.txt"
    s = cli("step", "--gains", gains, "--target", tgt.removeprefix("c-"), "--inputs",
            str(inputs), "-o", str(out), cwd=d.parent)
    if s.returncode != 0:
        raise RuntimeError(f"step {tgt} failed: {s.stderr.strip()[-300:]}")
    return inputs, _read_u(out.read_text(), 0)


def build_target(ctx: Context, inputs: Mapping[str, Any], *, target: str) -> dict[str, Any]:
    """Build, run and measure one generated directory with the tools this machine has."""
    from codegen import measure

    d = Path(inputs[f"cdir:delta-mpc:{target}"]["path"])
    rows, py = _step(ctx, inputs["gains"]["path"], target, d)
    res: dict[str, Any] = {"u_step": py.tolist(), "missing": {
        "host": missing(HOST), "arm": missing(ARM), "valgrind": missing(VALGRIND)}}
    if not res["missing"]["host"]:
        res["golden_host_asan"] = _make(d, "test").returncode == 0
        h = subprocess.run([str(d / "build" / "host" / "test_main"), str(rows)],
                           capture_output=True, text=True, timeout=300)
        c_u = _read_u(h.stdout, 1 if target.startswith("c-fixed") else 0)
        res["c_vs_step_max_abs"] = (float(np.max(np.abs(c_u - py))) if c_u.size == py.size
                                    else float("inf"))
    if not res["missing"]["arm"]:
        res["golden_mcu"] = _make(d, "mcu-test").returncode == 0
        res["instructions_m4"] = measure.qemu_instructions(d).per_step
        size = measure.mcu_size(d)
        res["size"] = size.__dict__
        res["flash_bytes"] = size.text + size.data
        res["ram_bytes"] = size.state + size.data + size.bss + size.stack
    if not res["missing"]["valgrind"]:
        res["instructions_host"] = measure.callgrind_instructions(d).per_step
    return res


def _target_checks(tgt: str, r: Mapping[str, Any]) -> list[Check]:
    fixed = tgt.startswith("c-fixed")
    exact = "bit-exact (0)" if fixed else "within 1e-9 V (double) / 2e-3 V (float)"
    tol = 0.0 if fixed else (1e-9 if tgt == "c-double" else 2e-3)
    claim = f"{tgt}: generated C equals the Python reference, {exact}"
    how = ("make test (host gcc + -fsanitize=address,undefined, golden vectors) and the host "
           f"binary on a {N_ROWS}-row input file vs `sbw-design step`")
    mcu = (f"{tgt}: the same golden vectors pass on the emulated Cortex-M4",
           "make mcu-test (qemu-system-arm -M mps2-an386, semihosting)")
    out = [skipped(claim, how, WHERE, r["missing"]["host"]) if r["missing"]["host"] else
           outcome(claim, how, r["golden_host_asan"] and r["c_vs_step_max_abs"] <= tol, WHERE,
                   f"max |C − step| = {r['c_vs_step_max_abs']:.2e} V")]
    out.append(skipped(*mcu, WHERE, r["missing"]["arm"]) if r["missing"]["arm"] else
               outcome(*mcu, r["golden_mcu"], WHERE))
    return out


def _budget_checks(mcu_t: str, v: Mapping[str, Any]) -> list[Check]:
    size = (f"{mcu_t} controller under 16 KiB flash and 2 KiB RAM on the Cortex-M4",
            "arm-none-eabi-size of the controller objects, sizeof(sbw_ctrl_state), "
            "-fstack-usage")
    out = [skipped(*size, WHERE, v["missing"]["arm"]) if v["missing"]["arm"] else
           outcome(*size, v["flash_bytes"] < FLASH_MAX and v["ram_bytes"] < RAM_MAX, WHERE,
                   f"{v['flash_bytes']} B flash, {v['ram_bytes']} B RAM")]
    for key, how, need in (("instructions_host", "callgrind on the host build", "valgrind"),
                           ("instructions_m4", "qemu -icount on the Cortex-M4 build", "arm")):
        claim = f"{mcu_t} step under 20 000 instructions ({how})"
        out.append(skipped(claim, how, WHERE, v["missing"][need]) if v["missing"][need] else
                   outcome(claim, how, v[key] < INSTR_MAX, WHERE,
                           f"{v[key]:,.0f} instructions per step"))
    return out


def compute(ctx: Context, inputs: Mapping[str, Any]) -> Computed:
    """Per-target equality checks, what the word length costs, the Cortex-M4 budget."""
    tg = targets(ctx.quick)
    built = {t: inputs[f"cbuild:{t}"] for t in tg}
    checks: list[Check] = []
    res: dict[str, Any] = {}
    for t in tg:
        checks += _target_checks(t, built[t])
        res[t] = {k: v for k, v in built[t].items() if k != "u_step"}
    if "c-float" in built:  # float vs fixed on the same rows: what the word length costs
        u_f = np.asarray(built["c-float"]["u_step"])
        for t in ("c-fixed16", "c-fixed32"):
            if t in built:
                res[t]["vs_float_max_abs"] = float(np.max(np.abs(np.asarray(
                    built[t]["u_step"]) - u_f)))
    mcu_t = "c-float" if "c-float" in built else tg[0]
    checks += _budget_checks(mcu_t, built[mcu_t])
    cmds = [inputs["gains"]["command"]] + [
        f"{inputs[f'cdir:delta-mpc:{t}']['command']} && make -C delta-mpc-{t} test mcu-test size"
        for t in tg]
    return Computed({"targets": res, "commands": cmds, "mcu_target": mcu_t}, tuple(checks))


def _dash(v: Any, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _ok(v: bool | None) -> str:
    return "-" if v is None else ("PASS" if v else "FAIL")


def render(data: Mapping[str, Any]) -> list[Block]:
    """Commands, the per-target table, the word-length cost and the M4 notes."""
    res = data["targets"]
    rows = tuple((t, _ok(v.get("golden_host_asan")), _ok(v.get("golden_mcu")),
                  _dash(v.get("c_vs_step_max_abs"), ".1e"),
                  _dash(v.get("instructions_host"), ",.0f"),
                  _dash(v.get("instructions_m4"), ",.0f"), _dash(v.get("flash_bytes"), ","),
                  _dash(v.get("ram_bytes"), ",")) for t, v in res.items())
    out: list[Block] = [
        Para("The δ-MPC FTC of §5.4 (sbw2, T = 0.01 s, Ny = 20, Nu = 4, repaired Theorem 5.2 "
             "gains) with the QP as `sbw-design codegen` realises it by default: c-double and "
             "c-float call the generated exact dual active-set solver (warm-started from the "
             "previous step's working set, iteration cap 40 with a feasible fallback move); "
             "c-fixed16/32 run the explicit law in integers (box test, search tree, affine "
             "law; outside its box the parameter is clipped onto it), the fixed-point default "
             "where the law has at most 400 regions, else the fixed-iteration dual fast "
             "gradient (40 iterations, momentum restart every 10). Commands run (in a "
             "temporary directory):"),
        Code("\n".join(data["commands"])),
        Table(("target", "make test (host + asan/ubsan)", "make mcu-test (qemu M4)",
               "max |C − step| [V]", "instr/step host (callgrind -O2)", "instr/step M4 (qemu)",
               "flash [B]", "RAM [B] (state+static+stack)"), rows,
              caption="Generated C vs the Python reference and its figures ('-': not run on "
                      "this machine, see the skipped checks)")]
    fx = [(t, v["vs_float_max_abs"]) for t, v in res.items() if "vs_float_max_abs" in v]
    if fx:
        out.append(Para(
            f"What the word length costs on the same {N_ROWS} rows, max |u_fixed − u_float|: "
            + ", ".join(f"{t}: {e:.3g} V" for t, e in fx)
            + ". c-fixed16: 16-bit coefficients, each with its own exponent (block floating "
              "point), 16-bit I/O words with one Q format per channel, 32-bit signals and "
              "states, 64-bit accumulators; c-fixed32: 32-bit coefficients and signals "
              "(codegen/fixed_c.py). See the word-length section for which part of the "
              "controller needs the bits."))
    out.append(Para(
        "c-double on the Cortex-M4F runs double arithmetic in software (the FPU is single "
        "precision), so its M4 count is large; c-float is the MCU target. The exact QP's "
        "instruction counts per T (median and worst over closed-loop and box samples), the "
        "explicit law and DAQP's own C on the same QP are measured by "
        "`python benchmarks/run.py` (reports/qp-benchmarks.md). The fixed-iteration QP of the "
        "fixed-point targets is not exact when the Δu limits bind at T = 0.1 s (up to 5 V off "
        "the exact move there): raise --qp-iters for those targets."))
    return out


def shared_tasks(quick: bool) -> list[Task]:
    """One build-and-measure task per target."""
    return [Task(f"cbuild:{t}", partial(build_target, target=t),
                 ("gains", f"cdir:delta-mpc:{t}"), weight=7.0) for t in targets(quick)]


def parts(quick: bool) -> tuple[Task, ...]:
    """The section's part: it needs every target's build."""
    return (Task("codegen", compute, ("gains",) + tuple(
        f"cdir:delta-mpc:{t}" for t in targets(quick)) + tuple(
        f"cbuild:{t}" for t in targets(quick)), weight=0.2),)
