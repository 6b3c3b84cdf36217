"""Typed errors of the ``codegen`` package.

Hierarchy::

    CodegenError
    ├── ProgramError          a controller program is malformed (names, shapes, order of ops)
    ├── FixedPointError       a bad fixed-point parameter (word outside 2…64, frac > word, mode)
    │   └── Int64OverflowRisk a fixed-point configuration could overflow the int64 evaluator
    ├── InputsError           inputs handed to an evaluator have the wrong names/shapes/values
    └── OutputError           an output path cannot be written (names the path)

The ``*Error`` classes that describe bad user input also derive from :class:`ValueError` so
that the CLI can map them to exit code 2.
"""

from __future__ import annotations


class CodegenError(Exception):
    """Base class of all errors raised by :mod:`codegen`."""


class ProgramError(CodegenError, ValueError):
    """A :class:`codegen.program.Program` (or one of its ops) is malformed."""


class FixedPointError(CodegenError, ValueError):
    """A fixed-point format or mode is invalid (word outside 2…64, frac > word, …)."""


class Int64OverflowRisk(FixedPointError):
    """The worst case of some intermediate value of the integer evaluator exceeds int64.

    Raised when the plan is built (never silently at run time); the message names the op and
    the quantity, and the bound in bits.
    """


class InputsError(CodegenError, ValueError):
    """Inputs given to an evaluator do not match the program's declared inputs."""


class OutputError(CodegenError, ValueError):
    """An output file or directory cannot be written where it was asked for (names the path)."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"{path}: {problem}")
