"""Check outcomes of the verification report: PASS, FAIL or SKIPPED, and the tools they need.

A check that cannot run on this machine (a toolchain is missing) is not dropped: it is a
``SKIPPED`` row naming what is missing and the ``apt-get install`` line (Debian package names)
that brings it, so every report lists the same claims whatever machine wrote it.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

__all__ = ["PASS", "FAIL", "SKIPPED", "STATUSES", "Check", "Tool", "TOOLS", "missing",
           "install_command", "outcome", "skipped", "counts"]

PASS, FAIL, SKIPPED = "PASS", "FAIL", "SKIPPED"
STATUSES = (PASS, FAIL, SKIPPED)


@dataclass(frozen=True)
class Tool:
    """An external program a check needs: the executable, its Debian package(s), and an
    optional file that must exist as well (e.g. a C library the compiler links)."""

    name: str
    packages: tuple[str, ...]
    file: str = ""

    def present(self) -> bool:
        """True when the executable is on PATH (and the extra file exists)."""
        if shutil.which(self.name) is None:
            return False
        return not self.file or Path(self.file).exists()


TOOLS: dict[str, Tool] = {t.name: t for t in (
    Tool("gcc", ("gcc",)),
    Tool("make", ("make",)),
    Tool("valgrind", ("valgrind",)),
    Tool("arm-none-eabi-gcc", ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi"),
         "/usr/lib/arm-none-eabi/newlib/libc.a"),
    Tool("qemu-system-arm", ("qemu-system-arm",)),
    Tool("frama-c", ("frama-c-base",)),
    Tool("chromium", ("chromium",)),
)}


def missing(names: Iterable[str]) -> list[str]:
    """The tools of ``names`` (keys of :data:`TOOLS`) that are not usable here, in order."""
    return [n for n in names if not TOOLS[n].present()]


def install_command(names: Iterable[str]) -> str:
    """``apt-get install …`` for the tools ``names`` (Debian package names, no duplicates)."""
    pkgs = list(dict.fromkeys(p for n in names for p in TOOLS[n].packages))
    return "apt-get install " + " ".join(pkgs) if pkgs else ""


@dataclass(frozen=True)
class Check:
    """One claim, the check that establishes it, its status and where the report shows it.

    ``detail``: what was measured (PASS/FAIL) or why it did not run (SKIPPED); ``install``: the
    command that installs what a SKIPPED check needs (empty otherwise).
    """

    claim: str
    check: str
    status: str
    where: str
    detail: str = ""
    install: str = ""

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"check status must be one of {STATUSES}, got {self.status!r}")

    @property
    def passed(self) -> bool:
        """True for PASS (a SKIPPED check has not passed)."""
        return self.status == PASS

    def to_dict(self, section: str) -> dict[str, Any]:
        """The results.json form (with the section id)."""
        return {"section": section, **asdict(self), "passed": self.passed}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Check:
        """Inverse of :meth:`to_dict`."""
        return cls(d["claim"], d["check"], d["status"], d["where"], d.get("detail", ""),
                   d.get("install", ""))


def outcome(claim: str, check: str, ok: bool, where: str, detail: str = "") -> Check:
    """A check that ran: PASS when ``ok``, FAIL otherwise."""
    return Check(claim, check, PASS if ok else FAIL, where, detail)


def skipped(claim: str, check: str, where: str, tools: Iterable[str]) -> Check:
    """A check that could not run because ``tools`` are missing on this machine."""
    tools = list(tools)
    return Check(claim, check, SKIPPED, where,
                 f"not run: {', '.join(tools)} not installed on this machine",
                 install_command(tools))


def counts(checks: Iterable[Mapping[str, Any]]) -> dict[str, int]:
    """Number of checks per status (results.json form), with the total."""
    checks = list(checks)
    out = {s.lower(): sum(1 for c in checks if c["status"] == s) for s in STATUSES}
    return {"total": len(checks), **out}
