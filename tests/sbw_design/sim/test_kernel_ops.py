"""The compiled closed-loop kernel's op translation refuses what it does not compile."""

from __future__ import annotations

import pytest

from codegen.exceptions import ProgramError
from codegen.program import Input, Mul, Program
from sbw_design.sim.kernel_ops import program_sources


def test_signal_product_is_refused_with_the_python_engine_named():
    prog = Program((Input("y", 1, 1.0), Input("r", 1, 1.0)), (), (Mul("u", "y", "r"),),
                   ("u",), 0.01, "delta", name="product")
    with pytest.raises(ProgramError, match="no Mul op: run this controller on the python"):
        program_sources(prog)
