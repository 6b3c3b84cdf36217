"""``sbw-design codegen`` / ``sbw-design step`` through the real console script.

The gain file comes from ``sbw-design synth`` (Theorem 5.2, repaired, sbw2, T = 0.01 s); the
generated C is built and run by its own Makefile, and ``step`` (the Python evaluator) is
compared with the compiled harness replaying the same user input file: two implementations
(numpy evaluator vs CasADi-generated C, or FixedController vs integer C) of one controller.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.cli.harness import host_harness
from tests.conftest import run_cli

HAVE_GCC = shutil.which("gcc") is not None and shutil.which("make") is not None
needs_gcc = pytest.mark.skipif(not HAVE_GCC, reason="gcc/make not installed")

ROWS = """# y [rad]  r [rad]  (tau [N m] optional)
0.0 0.1
0.01, 0.1
0.02 0.1 15.0

0.04 -0.2 -30
0.03 -0.2
0.0 0.3 0.0
"""


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("cli_codegen")
    r = run_cli("synth", "--theorem", "5.2", "--plant", "sbw2", "--T", "0.01",
                "-o", str(d / "gains.json"))
    assert r.returncode == 0, r.stdout + r.stderr
    rows = ROWS + "".join(f"{0.3 * np.sin(0.2 * k):.6f} 0.25 {20.0 * np.cos(0.1 * k):.4f}\n"
                          for k in range(40))
    (d / "rows.txt").write_text(rows)
    return d


def _codegen(work: Path, target: str, name: str, *extra: str):
    return run_cli("codegen", "--gains", str(work / "gains.json"), "--target", target,
                   "-o", str(work / name), "--vectors", "60", *extra)




def _step(work: Path, target: str, out: str) -> np.ndarray:
    r = run_cli("step", "--gains", str(work / "gains.json"), "--target", target,
                "--inputs", str(work / "rows.txt"), "-o", str(work / out))
    assert r.returncode == 0, r.stdout + r.stderr
    return np.loadtxt(work / out, ndmin=1)


@needs_gcc
def test_codegen_double_make_test_passes(work):
    r = _codegen(work, "c-double", "c_double")
    assert r.returncode == 0, r.stdout + r.stderr
    d = work / "c_double"
    assert {"sbw_ctrl.c", "sbw_ctrl.h", "sbw_golden.c", "Makefile", "test_main.c"} <= {
        p.name for p in d.iterdir()}
    m = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert m.returncode == 0, m.stdout + m.stderr
    assert m.stdout.count("PASS") == 2  # host and sanitizer builds


@needs_gcc
@pytest.mark.parametrize("target,tol", [("double", 1e-9), ("float", 2e-3)])
def test_step_equals_c_harness_on_user_rows(work, target, tol):
    name = f"c_{target}_rows"
    r = _codegen(work, f"c-{target}", name)
    assert r.returncode == 0, r.stdout + r.stderr
    c_u = host_harness(work / name, work / "rows.txt")[:, 0]
    py_u = _step(work, target, f"u_{target}.txt")
    assert py_u.shape == c_u.shape == (46,)
    assert np.max(np.abs(py_u)) > 0.1  # the controller really moves
    np.testing.assert_allclose(c_u, py_u, rtol=0, atol=tol)
    if target == "float":  # float32 really is used
        assert np.max(np.abs(c_u - py_u)) > 1e-9


def _rows3(work: Path) -> Path:
    """ROWS with all of y r tau on each row (what the fixed harness reads)."""
    rows = work / "rows3.txt"
    data = [ln for ln in ROWS.splitlines() if ln.strip() and not ln.startswith("#")]
    rows.write_text("".join(" ".join((ln.replace(",", " ").split() + ["0"])[:3]) + "\n"
                            for ln in data))
    return rows


@needs_gcc
def test_step_equals_fixed_c_harness(work):
    try:
        import codegen.fixed_c  # noqa: F401
    except ImportError:
        r = _codegen(work, "c-fixed16", "c_fx")
        assert r.returncode == 2 and "not available yet" in r.stderr
        return
    r = _codegen(work, "c-fixed16", "c_fx16")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "fixed-point explicit law" in r.stdout  # the default where the law is small
    assert "qp_status" in (work / "c_fx16" / "sbw_ctrl.h").read_text()
    rows = _rows3(work)
    out = host_harness(work / "c_fx16", rows)
    py = run_cli("step", "--gains", str(work / "gains.json"), "--target", "fixed16",
                 "--inputs", str(rows), "-o", str(work / "u_fx.txt"))
    assert py.returncode == 0, py.stdout + py.stderr
    np.testing.assert_array_equal(np.loadtxt(work / "u_fx.txt", ndmin=1), out[:, 1])


def _tampered(work: Path) -> Path:
    data = json.loads((work / "gains.json").read_text())
    data["gains"]["K"] = [[50.0 * v for v in row] for row in data["gains"]["K"]]
    p = work / "tampered.json"
    p.write_text(json.dumps(data))
    return p


def test_tampered_gain_file_refused_and_dir_untouched(work):
    out = work / "existing"
    out.mkdir(exist_ok=True)
    (out / "keep.txt").write_text("mine")
    bad = _tampered(work)
    for target in ("c-double", "c-fixed16"):
        r = run_cli("codegen", "--gains", str(bad), "--target", target, "-o", str(out),
                    "--force")
        assert r.returncode == 4, r.stdout + r.stderr
        assert "edited after synthesis: field gains" in r.stderr
        assert "Traceback" not in r.stderr
    r = run_cli("step", "--gains", str(bad), "--target", "double",
                "--inputs", str(work / "rows.txt"), "-o", str(work / "never.txt"))
    assert r.returncode == 4
    assert not (work / "never.txt").exists()
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    assert (out / "keep.txt").read_text() == "mine"
    assert not [p for p in work.iterdir() if p.name.startswith(".existing")]


def test_bad_input_exit_2_names_field(work):
    g = str(work / "gains.json")
    r = run_cli("codegen", "--gains", g, "--target", "c-fixed8", "-o", str(work / "x"))
    assert r.returncode == 2 and "--target" in r.stderr and "Traceback" not in r.stderr
    r = run_cli("step", "--gains", g, "--target", "c-double", "--inputs",
                str(work / "rows.txt"), "-o", str(work / "x.txt"))
    assert r.returncode == 2 and "--target" in r.stderr
    (work / "badrows.txt").write_text("0.1 0.2\n0.1 zebra\n")
    r = run_cli("step", "--gains", g, "--target", "double", "--inputs",
                str(work / "badrows.txt"), "-o", str(work / "x.txt"))
    assert r.returncode == 2 and "--inputs" in r.stderr and "line 2" in r.stderr
    r = run_cli("codegen", "--gains", g, "--target", "c-double", "-o", str(work / "x"),
                "--qp-iters", "0")
    assert r.returncode == 2 and "--qp-iters" in r.stderr
    r = run_cli("codegen", "--gains", str(work / "missing.json"), "--target", "c-double",
                "-o", str(work / "x"))
    assert r.returncode == 2 and "not found" in r.stderr
    assert not (work / "x").exists() and not (work / "x.txt").exists()


def test_existing_dir_needs_force(work):
    out = work / "taken"
    out.mkdir(exist_ok=True)
    (out / "keep.txt").write_text("mine")
    r = run_cli("codegen", "--gains", str(work / "gains.json"), "--target", "c-double",
                "-o", str(out), "--vectors", "5")
    assert r.returncode == 2 and "--force" in r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


@needs_gcc
def test_codegen_qp_realisations(work):
    """--qp: the exact solver by default (its file, its call, its status in the state),
    --qp fgm the fixed-iteration method (no solver file); fixed targets take the explicit law by
    default and the fast gradient with --qp fgm, and refuse --qp active-set;
    'step' with the same --qp is the reference of that C (rows replayed, 1e-9 V; bit-exact)."""
    r = _codegen(work, "c-double", "qp_default")
    assert r.returncode == 0 and "exact QP (active-set)" in r.stdout, r.stdout + r.stderr
    d = work / "qp_default"
    assert (d / "sbw_qp0_qp.c").exists() and "qp_status" in (d / "sbw_ctrl.h").read_text()
    r = _codegen(work, "c-double", "qp_fgm", "--qp", "fgm")
    assert r.returncode == 0 and "QP 40 iterations" in r.stdout, r.stdout + r.stderr
    assert not list((work / "qp_fgm").glob("sbw_qp*"))
    c_u = host_harness(work / "qp_fgm", work / "rows.txt")[:, 0]
    s = run_cli("step", "--gains", str(work / "gains.json"), "--target", "double", "--inputs",
                str(work / "rows.txt"), "-o", str(work / "u_fgm.txt"), "--qp", "fgm")
    assert s.returncode == 0, s.stderr
    np.testing.assert_allclose(c_u, np.loadtxt(work / "u_fgm.txt", ndmin=1), rtol=0,
                               atol=1e-9)
    r = run_cli("codegen", "--gains", str(work / "gains.json"), "--target", "c-fixed16",
                "-o", str(work / "qp_fx"), "--qp", "active-set")
    assert r.returncode == 2 and "--qp" in r.stderr and not (work / "qp_fx").exists()
    r = _codegen(work, "c-fixed16", "qp_fx_fgm", "--qp", "fgm")
    assert r.returncode == 0 and "QP 40 iterations" in r.stdout, r.stdout + r.stderr
    assert "explicit law" not in (work / "qp_fx_fgm" / "sbw_ctrl.c").read_text()
    rows = _rows3(work)
    c_u = host_harness(work / "qp_fx_fgm", rows)[:, 1]
    s = run_cli("step", "--gains", str(work / "gains.json"), "--target", "fixed16", "--inputs",
                str(rows), "-o", str(work / "u_fx_fgm.txt"), "--qp", "fgm")
    assert s.returncode == 0, s.stderr
    np.testing.assert_array_equal(np.loadtxt(work / "u_fx_fgm.txt", ndmin=1), c_u)
    r = _codegen(work, "c-double", "qp_bad", "--qp", "simplex")
    assert r.returncode == 2 and "--qp" in r.stderr
