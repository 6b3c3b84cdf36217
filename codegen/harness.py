"""The golden-vector harness ``test_main.c`` of both back ends, and shared C I/O marshalling.

One template, ``codegen/templates/test_main.c``, for both back ends: the float back end
(:mod:`codegen.build`) compares with a tolerance against the float64 reference, the fixed-point
back end (:mod:`codegen.fixed_c`) compares raw integers exactly.  The differences are the
sections of ``test_main_float.in`` / ``test_main_fixed.in``: a section ``@@ KEY`` replaces the
template line ``@KEY@`` (an empty section removes the line).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Mapping
from importlib import resources

from .exceptions import ProgramError

__all__ = ["HARNESSES", "DEFAULT_PREFIX", "MEASURED", "M4_FILES", "template", "substitutions",
           "harness_source", "harness_files",
           "pack_loops", "with_prefix", "io_split"]

#: C symbol and file prefix the emitters and templates are written with (``sbw_ctrl.c``,
#: ``sbw_ctrl_step``, ``SBW_NY``, ...); :func:`with_prefix` renames a generated file set
DEFAULT_PREFIX = "sbw"
#: name of the program input the generated step takes as its first argument (the measured
#: outputs, ``y``); every other input is a reference entry (``r``), in program order
MEASURED = "y"



def template(name: str) -> str:
    """The text of ``codegen/templates/<name>``."""
    return (resources.files("codegen") / "templates" / name).read_text(encoding="utf-8")


#: what every generated directory carries for the Cortex-M4F (qemu mps2-an386) build and timing
M4_FILES = ("startup_m4.c", "mps2_an386.ld", "m4_timing.h")


#: back end -> its substitution file
HARNESSES = {"float": "test_main_float.in", "fixed": "test_main_fixed.in"}


def substitutions(text: str) -> dict[str, str]:
    """Sections ``@@ KEY`` of a substitution file (text before the first one is a comment)."""
    out: dict[str, list[str]] = {}
    cur: list[str] | None = None
    for line in text.splitlines(keepends=True):
        if line.startswith("@@ "):
            cur = out.setdefault(line[3:].strip(), [])
        elif cur is not None:
            cur.append(line)
    return {k: "".join(v) for k, v in out.items()}


def harness_source(kind: str) -> str:
    """``test_main.c`` of back end ``kind`` ("float" or "fixed")."""
    subs = substitutions(template(HARNESSES[kind]))
    lines = []
    for line in template("test_main.c").splitlines(keepends=True):
        key = line.strip()
        if len(key) > 2 and key.startswith("@") and key.endswith("@"):
            lines.append(subs[key[1:-1]])
        else:
            lines.append(line)
    return "".join(lines)


def harness_files(kind: str) -> dict[str, str]:
    """The harness of back end ``kind``: ``test_main.c`` and the :data:`M4_FILES`."""
    return {"test_main.c": harness_source(kind), **{n: template(n) for n in M4_FILES}}


def pack_loops(names: Iterable[str], sizes: Mapping[str, int],
               line: Callable[[str, int], str]) -> list[str]:
    """C loops moving packed I/O vector entries, one loop per signal of ``names`` in order.

    ``line(name, pos)`` is the loop body (an assignment in terms of ``i``) for the signal whose
    entries start at ``pos`` of the packed vector; each loop runs ``i`` over the signal's size.
    """
    out = []
    pos = 0
    for n in names:
        out.append(f"    for (i = 0; i < {sizes[n]}; ++i) {line(n, pos)};\n")
        pos += sizes[n]
    return out


def io_split(input_names: Iterable[str], measured: str = MEASURED) -> tuple[list[str], list[str]]:
    """(measured inputs, reference inputs) of a program's inputs: the ``y`` and ``r`` arguments
    of the generated step (``measured`` alone, then the others in program order)."""
    names = list(input_names)
    return [n for n in names if n == measured], [n for n in names if n != measured]


def with_prefix(files: Mapping[str, str | bytes], prefix: str = DEFAULT_PREFIX,
                keep: Iterable[str] = ()) -> dict[str, str | bytes]:
    """The generated ``files`` (name -> text) with the C prefix ``sbw`` renamed to ``prefix``.

    Identifiers and file names starting with ``sbw_`` / ``SBW_`` get ``prefix_`` / ``PREFIX_``
    (file names in ``keep`` keep their name, their text is renamed).  ``prefix`` is a lower-case
    C identifier; the default returns the files unchanged.
    """
    if prefix == DEFAULT_PREFIX:
        return dict(files)
    if not re.fullmatch(r"[a-z][a-z0-9]*", prefix):
        raise ProgramError(f"prefix must be a lower-case C identifier without '_', got {prefix!r}")
    lo = re.compile(rf"\b{DEFAULT_PREFIX}_")
    up = re.compile(rf"\b{DEFAULT_PREFIX.upper()}_")

    def ren(s: str) -> str:
        return up.sub(prefix.upper() + "_", lo.sub(prefix + "_", s))
    keep = set(keep)
    return {(n if n in keep else ren(n)): (ren(v) if isinstance(v, str) else v)
            for n, v in files.items()}
