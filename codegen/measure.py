"""Cost figures of an emitted C output directory: host instructions, MCU size, qemu count.

All three build the directory's own ``Makefile`` targets (``codegen.build``) in a private copy
(the caller's ``build/`` is never touched) and run the golden-vector harness, which calls
``sbw_ctrl_step`` once per golden vector (``SBW_GOLDEN_N`` in ``sbw_golden.h``):

* :func:`callgrind_instructions` — valgrind/callgrind on the host build with
  ``--toggle-collect=sbw_ctrl_step``: only instructions executed inside ``sbw_ctrl_step`` and
  its callees are counted (x86-64, compile flags ``CFLAGS``, default ``-O2``).
* :func:`callgrind_per_step` — the same count for every call separately (``--dump-after``):
  the worst step of a controller whose cost varies per step (the explicit law's tree path).
* :func:`mcu_size` — ``arm-none-eabi-size`` of the controller objects of the Cortex-M4F build
  (``-Os``, every object except the harness, golden vectors and startup): flash = text + data,
  static RAM = data + bss; plus ``sizeof(sbw_ctrl_state)`` (printed by the host harness) and
  the worst-case stack of ``sbw_ctrl_step`` (``-fstack-usage``: its frame plus the largest
  frame of the functions it calls — the generated call graph is one level deep).  Object
  sizes include CasADi's unused query functions (checkout, sparsity, …) that the linker's
  ``--gc-sections`` drops, so ``flash`` is an upper bound of the linked code.
* :func:`qemu_instructions` — the Cortex-M4 image under ``qemu-system-arm -icount shift=0``
  (each instruction advances virtual time by 1 ns); the harness times every step with SysTick
  and a calibration loop of a known instruction count (2 × 100 000), so instructions =
  ticks × calib_instructions / calib_ticks.

Each raises :class:`ToolMissing` when its tools are not installed and
:class:`~codegen.exceptions.ProgramError` when a build or tool run fails; a harness whose golden
comparison fails still gives its count (``Instructions.passed`` is then False).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from .exceptions import ProgramError

__all__ = ["ToolMissing", "Instructions", "McuSize", "callgrind_instructions",
           "callgrind_per_step", "mcu_size", "qemu_instructions", "have_tools"]

_HARNESS = {"test_main.o", "sbw_golden.o", "startup_m4.o"}


class ToolMissing(ProgramError):
    """A tool (valgrind, arm-none-eabi-gcc, qemu-system-arm, make) is not installed."""


@dataclass(frozen=True)
class Instructions:
    """Instructions executed in ``sbw_ctrl_step`` (and callees) over ``steps`` calls."""

    total: int
    steps: int
    how: str
    passed: bool = True  # the harness's golden comparison passed during the measured run

    @property
    def per_step(self) -> float:
        return self.total / self.steps


@dataclass(frozen=True)
class McuSize:
    """Cortex-M4F sizes in bytes (controller objects only)."""

    text: int
    data: int
    bss: int
    state: int  # sizeof(sbw_ctrl_state), allocated by the caller
    stack: int  # worst-case stack of one sbw_ctrl_step call
    objects: tuple[str, ...]

    @property
    def flash(self) -> int:
        return self.text + self.data

    @property
    def ram(self) -> int:
        """Static RAM + the caller's state + the step's stack."""
        return self.data + self.bss + self.state + self.stack


def have_tools(*names: str) -> bool:
    """True when every executable in ``names`` is on PATH."""
    return all(shutil.which(n) for n in names)


def _need(*names: str) -> None:
    missing = [n for n in names if not shutil.which(n)]
    if missing:
        raise ToolMissing(f"measure: not installed: {', '.join(missing)}")


@contextmanager
def _copy(build_dir: str | os.PathLike[str]) -> Iterator[Path]:
    src = Path(build_dir)
    if not (src / "Makefile").is_file():
        raise ProgramError(f"measure: {src} has no Makefile (not a codegen output directory)")
    tmp = Path(tempfile.mkdtemp(prefix="sbw-measure-"))
    try:
        dst = tmp / "d"
        shutil.copytree(src, dst, ignore=shutil.ignore_patterns("build"))
        yield dst
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _run(cmd: list[str], cwd: Path, timeout: float,
         ok: tuple[int, ...] = (0,)) -> subprocess.CompletedProcess[str]:
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if r.returncode not in ok:
        raise ProgramError(f"measure: {' '.join(cmd)} failed ({r.returncode}):\n"
                           f"{r.stdout[-2000:]}{r.stderr[-2000:]}")
    return r


def _golden_n(d: Path) -> int:
    m = re.search(r"#define SBW_GOLDEN_N (\d+)", (d / "sbw_golden.h").read_text())
    if not m:
        raise ProgramError("measure: SBW_GOLDEN_N not found in sbw_golden.h")
    return int(m.group(1))


def callgrind_instructions(build_dir: str | os.PathLike[str], cflags: str = "-O2",
                           timeout: float = 300) -> Instructions:
    """Host instructions of ``sbw_ctrl_step`` under callgrind (build with ``cflags``)."""
    _need("make", "valgrind")
    with _copy(build_dir) as d:
        _run(["make", "-s", f"CFLAGS={cflags}", "build/host/test_main"], d, timeout)
        out = d / "callgrind.out"
        r = _run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                  "--toggle-collect=sbw_ctrl_step", "./build/host/test_main"], d, timeout,
                 ok=(0, 1))
        m = re.search(r"Collected\s*:\s*(\d+)", r.stderr)
        if not m:
            raise ProgramError("measure: no 'Collected' line in callgrind output")
        return Instructions(int(m.group(1)), _golden_n(d), f"callgrind x86-64 {cflags}",
                            r.returncode == 0)


def callgrind_per_step(build_dir: str | os.PathLike[str], cflags: str = "-O2",
                       timeout: float = 600) -> tuple[int, ...]:
    """Host instructions of every ``sbw_ctrl_step`` call (one callgrind dump per call), in
    golden-vector order: the worst step is their max (a law's tree path varies per step).
    A failing golden comparison raises (ProgramError)."""
    _need("make", "valgrind")
    with _copy(build_dir) as d:
        _run(["make", "-s", f"CFLAGS={cflags}", "build/host/test_main"], d, timeout)
        out = d / "cg.out"
        _run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
              "--collect-atstart=no", "--toggle-collect=sbw_ctrl_step",
              "--dump-after=sbw_ctrl_step", "--dump-instr=no", "./build/host/test_main"], d,
             timeout)
        dumps = sorted(d.glob("cg.out.*"), key=lambda f: int(f.name.rsplit(".", 1)[-1]))
        counts = []
        for f in dumps:
            m = re.search(r"^summary:\s*(\d+)", f.read_text(), re.M)
            if m:
                counts.append(int(m.group(1)))
        if len(counts) != _golden_n(d):
            raise ProgramError(f"measure: {len(counts)} callgrind dumps for "
                               f"{_golden_n(d)} steps")
        return tuple(counts)


def _stack(d: Path) -> int:
    frames: dict[str, int] = {}
    for su in (d / "build" / "m4").glob("*.su"):
        if su.stem + ".o" in _HARNESS:
            continue
        for line in su.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) >= 2:
                frames[parts[0].rsplit(":", 1)[-1]] = int(parts[1])
    step = frames.get("sbw_ctrl_step", 0)
    callees = [v for k, v in frames.items() if k != "sbw_ctrl_step"]
    return step + (max(callees) if callees else 0)


def mcu_size(build_dir: str | os.PathLike[str], timeout: float = 300) -> McuSize:
    """Flash/RAM of the controller objects of the Cortex-M4F build (see module docstring)."""
    _need("make", "arm-none-eabi-gcc", "arm-none-eabi-size")
    with _copy(build_dir) as d:
        _run(["make", "-s", "build/m4/test_main.elf"], d, timeout)
        objs = sorted(p.name for p in (d / "build" / "m4").glob("*.o")
                      if p.name not in _HARNESS)
        r = _run(["arm-none-eabi-size", "-t", *[f"build/m4/{o}" for o in objs]], d, timeout)
        tot = [ln for ln in r.stdout.splitlines() if "(TOTALS)" in ln]
        if not tot:
            raise ProgramError("measure: no TOTALS line from arm-none-eabi-size")
        text, data, bss = (int(v) for v in tot[0].split()[:3])
        h = _run(["make", "-s", "test-host"], d, timeout, ok=(0, 2))
        m = re.search(r"sizeof\(sbw_ctrl_state\) = (\d+)", h.stdout)
        if not m:
            raise ProgramError("measure: the harness did not print sizeof(sbw_ctrl_state)")
        return McuSize(text, data, bss, int(m.group(1)), _stack(d), tuple(objs))


def qemu_instructions(build_dir: str | os.PathLike[str], timeout: float = 300) -> Instructions:
    """Cortex-M4 instructions of ``sbw_ctrl_step`` under ``qemu -icount shift=0``."""
    _need("make", "arm-none-eabi-gcc", "qemu-system-arm")
    with _copy(build_dir) as d:
        _run(["make", "-s", "build/m4/test_main.elf"], d, timeout)
        r = _run(["make", "-s", "mcu-count"], d, timeout, ok=(0, 2))  # make: 2 = harness fail
        m = re.search(r"sbw timing: steps (\d+) step_ticks (\d+) calib_ticks (\d+) "
                      r"calib_instructions (\d+)", r.stdout)
        if not m:
            raise ProgramError("measure: no 'sbw timing' line from the MCU harness")
        steps, ticks, cticks, cins = (int(v) for v in m.groups())
        if cticks <= 0:
            raise ProgramError("measure: calibration loop took 0 ticks")
        return Instructions(round(ticks * cins / cticks), steps,
                            "qemu-system-arm mps2-an386 -icount shift=0, Thumb-2 -Os",
                            r.returncode == 0)
