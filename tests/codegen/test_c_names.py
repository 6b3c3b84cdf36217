"""C names as emitter inputs: the symbol/file prefix and the measured input's name."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.build import emit_float_c
from codegen.exceptions import ProgramError
from codegen.fixed_c import emit_fixed_c
from codegen.harness import io_split, with_prefix
from codegen.program import Affine, Input, Program

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                               reason="gcc/make not installed")


def _program(measured: str) -> Program:
    """u = -2 meas + 0.5 ref: one measured input under the name ``measured``."""
    return Program((Input(measured, 1, 1.0), Input("ref", 1, 1.0)), (),
                   (Affine("u", ((np.array([[-2.0]]), measured), (np.array([[0.5]]), "ref"))),),
                   ("u",), 0.01, "delta", name="gain")


def test_io_split_puts_the_measured_input_first() -> None:
    assert io_split(["a", "m", "b"], "m") == (["m"], ["a", "b"])


def test_with_prefix_renames_symbols_and_files_but_keeps_the_default() -> None:
    files = {"sbw_ctrl.c": '#include "sbw_ctrl.h"\nint sbw_x; /* SBW_NY sbw-design */\n',
             "sbw_meta.json": '{"file": "sbw_ctrl.c"}'}
    assert with_prefix(files) == files
    out = with_prefix(files, "acme", keep=("sbw_meta.json",))
    assert out == {"acme_ctrl.c": '#include "acme_ctrl.h"\nint acme_x; /* ACME_NY sbw-design */\n',
                   "sbw_meta.json": '{"file": "acme_ctrl.c"}'}
    with pytest.raises(ProgramError):
        with_prefix(files, "Bad_")


@needs_gcc
@pytest.mark.parametrize("target", ["c-double", "c-fixed32"])
def test_prefixed_directory_builds_and_passes(tmp_path: Path, target: str) -> None:
    prog = _program("meas")
    if target.startswith("c-fixed"):
        d = emit_fixed_c(prog, None, None, tmp_path / "out", target, n_vectors=20,
                         prefix="acme", measured="meas")
    else:
        d = emit_float_c(prog, tmp_path / "out", target, n_vectors=20, prefix="acme",
                         measured="meas")
    names = sorted(p.name for p in d.iterdir())
    assert "acme_ctrl.c" in names and "acme_ctrl.h" in names
    assert not [n for n in names if n.startswith("sbw_") and n != "sbw_meta.json"]
    assert "acme_ctrl_step" in (d / "acme_ctrl.h").read_text()
    r = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and "PASS" in r.stdout, r.stdout + r.stderr


def test_missing_measured_input_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ProgramError, match="'meas'"):
        emit_float_c(_program("y"), tmp_path / "o", "c-double", n_vectors=2, measured="meas")
