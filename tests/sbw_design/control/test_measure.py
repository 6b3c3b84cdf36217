"""codegen.measure returns sane numbers: instructions grow with the QP iterations (by a plausible
per-iteration cost), the MCU sizes are consistent with the emitted struct, and the qemu count
agrees in order of magnitude with callgrind.  Each test skips when its tools are missing."""

from __future__ import annotations

import pytest

from codegen.build import emit_float_c
from codegen.casadi_c import emit_c
from codegen.measure import (
    ProgramError,
    callgrind_instructions,
    have_tools,
    mcu_size,
    qemu_instructions,
)

from .c_dirs import placed_delta_mpc

T = 0.01
LOW, HIGH = 5, 25


def _program(iters: int):
    return placed_delta_mpc(T, iters, 10)


@pytest.fixture(scope="module")
def dirs(tmp_path_factory):
    base = tmp_path_factory.mktemp("measure")
    return {it: emit_float_c(_program(it), base / f"it{it}", "c-float", n_vectors=20, seed=1)
            for it in (LOW, HIGH)}


@pytest.mark.skipif(not have_tools("valgrind", "make", "gcc"), reason="valgrind/gcc missing")
def test_callgrind_grows_with_iterations(dirs):
    lo, hi = (callgrind_instructions(dirs[k]) for k in (LOW, HIGH))
    assert lo.steps == hi.steps == 20
    assert 0 < lo.per_step < hi.per_step
    per_iter = (hi.per_step - lo.per_step) / (HIGH - LOW)
    # one iteration of the two-sided dual step on nr = 10 rows: a 10x10 product, momentum,
    # clamp: at least one instruction per multiply, far less than an unrolled 20x20 product x10
    assert 100 < per_iter < 4000
    # the build directory of the caller is not touched
    assert not (dirs[LOW] / "build").exists()


@pytest.mark.skipif(not have_tools("arm-none-eabi-gcc", "arm-none-eabi-size", "make", "gcc"),
                    reason="arm toolchain missing")
def test_mcu_size_consistent_with_emission(dirs):
    s = mcu_size(dirs[HIGH])
    em = emit_c(_program(HIGH), "c-float")
    # sizeof(sbw_ctrl_state) = (env + tmp + w) floats + iw ints, all 4 bytes on both ABIs
    assert s.state == 4 * (em.n_env + em.n_tmp + em.sz_w + em.sz_iw)
    assert set(s.objects) == {"sbw_ctrl.o", "sbw_casadi.o"}
    assert 500 < s.flash < 64 * 1024 and s.bss == 0
    assert 0 < s.stack < 1024 and s.ram == s.data + s.bss + s.state + s.stack
    assert mcu_size(dirs[LOW]).flash <= s.flash + 64  # iterations live in a loop, not unrolled


@pytest.mark.skipif(not have_tools("arm-none-eabi-gcc", "qemu-system-arm", "make"),
                    reason="arm toolchain or qemu missing")
@pytest.mark.skipif(not have_tools("valgrind"), reason="valgrind missing")
def test_qemu_count_grows_and_matches_callgrind_order(dirs):
    lo, hi = (qemu_instructions(dirs[k]) for k in (LOW, HIGH))
    assert lo.steps == hi.steps == 20 and 0 < lo.per_step < hi.per_step
    cg = callgrind_instructions(dirs[HIGH])
    assert 0.3 < hi.per_step / cg.per_step < 3.0  # Thumb-2 vs x86-64, same C


@pytest.mark.skipif(not have_tools("valgrind", "make"), reason="valgrind missing")
def test_not_an_output_dir(tmp_path):
    with pytest.raises(ProgramError, match="Makefile"):
        callgrind_instructions(tmp_path)
