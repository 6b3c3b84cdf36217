"""Report section: the generated C, proven equal to the Python reference, and its figures.

Runs what an embedded engineer runs (``sbw-design synth``, ``codegen``, ``step``, then ``make
test`` / ``make mcu-test`` inside each output directory) on the δ-MPC FTC of §5.4 (sbw2,
T = 0.01 s, repaired Theorem 5.2 gains), and measures instructions per step (callgrind on the
host, qemu -icount on the Cortex-M4) and flash/RAM (arm-none-eabi-size, -fstack-usage).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from sbw_design.report.doc import Check, Code, Para, Section, Table

FLASH_MAX, RAM_MAX, INSTR_MAX = 16 * 1024, 2 * 1024, 20_000  # issue 7 figures


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "sbw_design", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=900)


def _make(d: Path, target: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["make", "-s", "-C", str(d), target], capture_output=True, text=True,
                          timeout=900)


def _rows_file(path: Path, rng: np.random.Generator, n: int) -> np.ndarray:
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


def section_codegen(ctx: Any) -> Section:
    """Generated C: golden vectors, C = Python reference, instructions, flash and RAM."""
    from codegen import measure

    sec = Section("codegen", "Generated C for the Cortex-M4")
    where = "#codegen"
    targets = ("c-float", "c-fixed16") if ctx.quick else ("c-double", "c-float", "c-fixed16",
                                                          "c-fixed32")
    have_arm = measure.have_tools("arm-none-eabi-gcc", "qemu-system-arm")
    have_vg = measure.have_tools("valgrind")
    work = Path(tempfile.mkdtemp(prefix="sbw-report-c-"))
    cmds = []
    try:
        gains = work / "gains.json"
        args = ("synth", "--theorem", "5.2", "--plant", "sbw2", "--T", "0.01", "--decay", "30",
                "-o", str(gains))
        r = _cli(*args, cwd=work)
        cmds.append("sbw-design " + " ".join(args[:-1]) + " gains.json")
        if r.returncode != 0:
            raise RuntimeError(f"synth failed: {r.stderr.strip()[-300:]}")
        inputs = work / "rows.txt"
        _rows_file(inputs, ctx.rng(7), 300)
        rows, res, u_ref = [], {}, {}
        for tgt in targets:
            d = work / tgt
            cargs = ("codegen", "--gains", str(gains), "--target", tgt, "-o", str(d))
            cmds.append(f"sbw-design codegen --gains gains.json --target {tgt} -o {tgt} && "
                        f"make -C {tgt} test mcu-test size")
            r = _cli(*cargs, cwd=work)
            if r.returncode != 0:
                raise RuntimeError(f"codegen {tgt} failed: {r.stderr.strip()[-300:]}")
            golden = _make(d, "test")
            mcu = _make(d, "mcu-test") if have_arm else None
            # C on the user's rows vs `sbw-design step` (the Python reference)
            step_t = tgt.removeprefix("c-")
            out = work / f"{step_t}.txt"
            s = _cli("step", "--gains", str(gains), "--target", step_t, "--inputs", str(inputs),
                     "-o", str(out), cwd=work)
            if s.returncode != 0:
                raise RuntimeError(f"step {step_t} failed: {s.stderr.strip()[-300:]}")
            py = _read_u(out.read_text(), 0)
            h = subprocess.run([str(d / "build" / "host" / "test_main"), str(inputs)],
                               capture_output=True, text=True, timeout=300)
            fixed = tgt.startswith("c-fixed")
            c_u = _read_u(h.stdout, 1 if fixed else 0)
            diff = float(np.max(np.abs(c_u - py))) if c_u.size == py.size else float("inf")
            u_ref[tgt] = py
            ins = measure.callgrind_instructions(d) if have_vg else None
            qins = measure.qemu_instructions(d) if have_arm else None
            size = measure.mcu_size(d) if have_arm else None
            flash = size.text + size.data if size else None
            ram = size.state + size.data + size.bss + size.stack if size else None
            res[tgt] = {"golden_host_asan": golden.returncode == 0,
                        "golden_mcu": None if mcu is None else mcu.returncode == 0,
                        "c_vs_step_max_abs": diff,
                        "instructions_host": ins.per_step if ins else None,
                        "instructions_m4": qins.per_step if qins else None,
                        "flash_bytes": flash, "ram_bytes": ram,
                        "size": None if size is None else size.__dict__}
            rows.append((tgt, "PASS" if golden.returncode == 0 else "FAIL",
                         "-" if mcu is None else ("PASS" if mcu.returncode == 0 else "FAIL"),
                         f"{diff:.1e}", "-" if ins is None else f"{ins.per_step:,.0f}",
                         "-" if qins is None else f"{qins.per_step:,.0f}",
                         "-" if flash is None else f"{flash:,}",
                         "-" if ram is None else f"{ram:,}"))
            exact = "bit-exact (0)" if fixed else "within 1e-9 V (double) / 2e-3 V (float)"
            tol = 0.0 if fixed else (1e-9 if tgt == "c-double" else 2e-3)
            sec.checks.append(Check(
                f"{tgt}: generated C equals the Python reference, {exact}",
                "make test (host gcc + -fsanitize=address,undefined, golden vectors) and the "
                "host binary on a 300-row input file vs `sbw-design step`",
                golden.returncode == 0 and diff <= tol, where, f"max |C − step| = {diff:.2e} V"))
            if mcu is not None:
                sec.checks.append(Check(f"{tgt}: the same golden vectors pass on the emulated "
                                        "Cortex-M4", "make mcu-test (qemu-system-arm -M "
                                        "mps2-an386, semihosting)", mcu.returncode == 0, where))
        # float vs fixed on the same rows: what the word length costs
        if "c-float" in u_ref:
            for tgt in ("c-fixed16", "c-fixed32"):
                if tgt in u_ref:
                    e = float(np.max(np.abs(u_ref[tgt] - u_ref["c-float"])))
                    res[tgt]["vs_float_max_abs"] = e
        sec.results.update(res)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    sec.blocks.append(Para(
        "The δ-MPC FTC of §5.4 (sbw2, T = 0.01 s, Ny = 20, Nu = 4, repaired Theorem 5.2 gains, "
        "embedded dual fast-gradient QP with the CLI default of 40 iterations and a momentum "
        "restart every 10). Commands run (in a temporary directory):"))
    sec.blocks.append(Code("\n".join(cmds)))
    sec.blocks.append(Table(
        ("target", "make test (host + asan/ubsan)", "make mcu-test (qemu M4)",
         "max |C − step| [V]", "instr/step host (callgrind -O2)", "instr/step M4 (qemu)",
         "flash [B]", "RAM [B] (state+static+stack)"), tuple(rows),
        caption="Generated C vs the Python reference and its figures"))
    fx = [(t, v["vs_float_max_abs"]) for t, v in res.items() if "vs_float_max_abs" in v]
    if fx:
        sec.blocks.append(Para(
            "What the word length costs on the same 300 rows, max |u_fixed − u_float|: "
            + ", ".join(f"{t}: {e:.3g} V" for t, e in fx)
            + ". c-fixed16: 16-bit coefficients, each with its own exponent (block floating "
              "point), 16-bit I/O words with one Q format per channel, 32-bit signals and "
              "states, 64-bit accumulators; c-fixed32: 32-bit coefficients and signals "
              "(codegen/fixed_c.py). See the word-length section for which part of the "
              "controller needs the bits."))
    mcu_t = "c-float" if "c-float" in res else targets[0]
    v = res.get(mcu_t, {})
    if v.get("flash_bytes") is not None:
        sec.checks.append(Check(
            f"{mcu_t} controller under 16 KiB flash and 2 KiB RAM on the Cortex-M4",
            "arm-none-eabi-size of the controller objects, sizeof(sbw_ctrl_state), "
            "-fstack-usage", v["flash_bytes"] < FLASH_MAX and v["ram_bytes"] < RAM_MAX, where,
            f"{v['flash_bytes']} B flash, {v['ram_bytes']} B RAM"))
    for key, how in (("instructions_host", "callgrind on the host build"),
                     ("instructions_m4", "qemu -icount on the Cortex-M4 build")):
        if v.get(key) is not None:
            sec.checks.append(Check(
                f"{mcu_t} step under 20 000 instructions ({how})", how,
                v[key] < INSTR_MAX, where, f"{v[key]:,.0f} instructions per step"))
    sec.blocks.append(Para(
        "c-double on the Cortex-M4F runs double arithmetic in software (the FPU is single "
        "precision), so its M4 count is large; c-float is the MCU target. At T = 0.1 s the "
        "40-iteration QP is not accurate when the Δu limits bind (reports/codegen-figures.md "
        "has the per-T figures): raise --qp-iters there."))
    return sec
