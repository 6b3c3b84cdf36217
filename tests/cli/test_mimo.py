"""The command line on a 2-input 2-output plant (examples/two_motor_rack.toml).

The gain files come from ``sbw-design synth`` on the user TOML plant; every later command is
given the gain file alone (no ``--plant``).  References: a CVXPY MPC written here on a scipy
ZOH of the plant (mpc-step), the compiled C harness against ``step`` (double to 1e-9, fixed
point bit-exact), and the golden vectors the generated Makefile checks on the host and, marked
slow, on Cortex-M4 under qemu.
"""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg as sl

from sbw_design.model.plant import load_plant
from tests.cli.harness import host_harness
from tests.conftest import run_cli

PLANT = str(Path(__file__).resolve().parents[2] / "examples" / "two_motor_rack.toml")
HAVE_GCC = shutil.which("gcc") is not None and shutil.which("make") is not None
HAVE_M4 = shutil.which("arm-none-eabi-gcc") is not None and shutil.which("qemu-system-arm")
needs_gcc = pytest.mark.skipif(not HAVE_GCC, reason="gcc/make not installed")
ROWS = "".join(f"{0.1 * np.sin(0.3 * k):.6f} {0.09 * np.sin(0.3 * k):.6f} 0.2 0.2 "
               f"{10.0 * np.cos(0.2 * k):.4f}\n" for k in range(30)) + "0.01 0.0 0.1 0.1\n"


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("cli_mimo")
    for th in ("5.1", "5.2"):
        r = run_cli("synth", "--theorem", th, "--plant", PLANT, "--T", "0.01",
                    "-o", str(d / f"g{th}.json"))
        assert r.returncode == 0, r.stdout + r.stderr
    (d / "rows.txt").write_text(ROWS)
    return d


def _cvx_move(x0, u_prev, r, umax, dumax, Ny=8, Nu=2, lam=1.0, T=0.01):
    """First move of min Σ‖y_j − r‖² + λΣ‖Δu_j‖² (shift model from scipy's expm)."""
    p = load_plant(PLANT)
    n, m = p.B.shape
    M = sl.expm(np.block([[p.A, p.B], [np.zeros((m, n + m))]]) * T)
    Aq, Bq = M[:n, :n], M[:n, n:]
    U = cp.Variable((Nu + 1, m))
    x, J, prev, cons = np.asarray(x0, float), 0, np.asarray(u_prev, float), []
    for j in range(Ny + 1):
        J = J + cp.sum_squares(p.C @ x - r)
        if j < Ny:
            x = Aq @ x + Bq @ U[min(j, Nu)]
    for j in range(Nu + 1):
        J = J + lam * cp.sum_squares(U[j] - prev)
        cons += [cp.abs(U[j]) <= umax, cp.abs(U[j] - prev) <= dumax]
        prev = U[j]
    cp.Problem(cp.Minimize(J), cons).solve(solver=cp.CLARABEL)
    return U.value


def test_mpc_step_takes_vectors_and_equals_cvxpy():
    r = run_cli("mpc-step", "--plant", PLANT, "--T", "0.01", "--x", "0.1,0.01,0,0.02",
                "--u-prev", "0.1,-0.05", "--r", "0.3,0.25", "--umax", "2.5,1.0",
                "--dumax", "0.2,0.05", "--Ny", "8", "--Nu", "2", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout)
    Uref = _cvx_move([0.1, 0.01, 0, 0.02], [0.1, -0.05], np.array([0.3, 0.25]),
                     np.array([2.5, 1.0]), np.array([0.2, 0.05]))
    np.testing.assert_allclose(out["u"], Uref[0], atol=2e-5)
    np.testing.assert_allclose(out["u_sequence"], Uref, atol=2e-5)
    assert np.isclose(abs(out["du_sequence"][0][1]), 0.05, atol=1e-6)  # input 2's own limit


MOVE_ARGS = ("--x", "0.1,0.01,0,0.02", "--u-prev", "0.1,-0.05", "--r", "0.3,0.25",
             "--umax", "2.5,1.0", "--dumax", "0.2,0.05", "--Ny", "8", "--Nu", "2")


def test_mpc_step_embedded_is_the_exact_active_set():
    """--solver embedded (default --qp active-set) on two inputs: DAQP's move to 1e-8 V."""
    outs = {}
    for solver in ("embedded", "daqp"):
        r = run_cli("mpc-step", "--plant", PLANT, "--T", "0.01", *MOVE_ARGS, "--solver",
                    solver, "--json")
        assert r.returncode == 0, r.stdout + r.stderr
        outs[solver] = json.loads(r.stdout)
    assert outs["embedded"]["solver"] == "embedded active-set (double)"
    np.testing.assert_allclose(outs["embedded"]["u"], outs["daqp"]["u"], rtol=0, atol=1e-8)
    Uref = _cvx_move([0.1, 0.01, 0, 0.02], [0.1, -0.05], np.array([0.3, 0.25]),
                     np.array([2.5, 1.0]), np.array([0.2, 0.05]))
    np.testing.assert_allclose(outs["embedded"]["u"], Uref[0], atol=2e-5)
    bad = run_cli("mpc-step", "--plant", PLANT, "--T", "0.01", *MOVE_ARGS, "--solver",
                  "embedded", "--qp", "explicit", "--qp-box", "0:1")
    assert bad.returncode == 2 and "--qp" in bad.stderr and "one input" in bad.stderr


def test_codegen_refuses_the_explicit_law_for_two_inputs(work, tmp_path):
    r = run_cli("codegen", "--gains", str(work / "g5.2.json"), "--target", "c-double",
                "--qp", "explicit", "-o", str(tmp_path / "x"))
    assert r.returncode == 2 and "one input" in r.stderr, r.stdout + r.stderr


@pytest.mark.parametrize("flag,value,msg", [("--u-prev", "0.1", "expected 2"),
                                            ("--r", "0.1,0.2,0.3", "expected 2"),
                                            ("--umax", "1,2,3", "3 entries")])
def test_mpc_step_wrong_vector_sizes_are_refused(flag, value, msg):
    args = {"--u-prev": "0,0", "--r": "0.1,0.1", "--umax": "2.5"}
    args[flag] = value
    r = run_cli("mpc-step", "--plant", PLANT, "--T", "0.01", "--x", "0,0,0,0",
                *[a for kv in args.items() for a in kv])
    assert r.returncode == 2 and flag in r.stderr and msg in r.stderr, r.stderr


def test_simulate_from_the_gain_file_alone(work, tmp_path):
    out = tmp_path / "run.csv"
    r = run_cli("simulate", "--gains", str(work / "g5.2.json"), "--duration", "1.0",
                "--fault-channel", "1", "-o", str(out), "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads(r.stdout)
    assert s["settings"]["plant"] == "two_motor_rack"
    assert s["metrics"]["rmse"] < 0.05
    rows = list(csv.reader(out.read_text().splitlines()))
    assert rows[0][-4:] == ["u1", "u2", "y1", "y2"] and len(rows) == 101
    bad = run_cli("simulate", "--gains", str(work / "g5.2.json"), "--duration", "0.1",
                  "--fault-channel", "2")
    assert bad.returncode == 2 and "--fault-channel" in bad.stderr


def test_wordlength_from_the_gain_file_alone(work):
    r = run_cli("wordlength", "--gains", str(work / "g5.1.json"), "--scheme", "5.3",
                "--bits", "16", "--duration", "0.5", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = json.loads(r.stdout)["rows"]
    assert {row["operator"] for row in rows} == {"delta", "q"}
    assert all(row["stable"] for row in rows)




def _codegen_and_step(work: Path, gains: str, target: str) -> tuple[Path, np.ndarray]:
    d = work / f"c_{gains}_{target}"
    r = run_cli("codegen", "--gains", str(work / f"{gains}.json"), "--target", f"c-{target}",
                "-o", str(d), "--vectors", "40", "--force")
    assert r.returncode == 0, r.stdout + r.stderr
    r = run_cli("step", "--gains", str(work / f"{gains}.json"), "--target", target,
                "--inputs", str(work / "rows.txt"), "-o", str(work / f"u_{gains}_{target}.txt"))
    assert r.returncode == 0, r.stdout + r.stderr
    return d, np.loadtxt(work / f"u_{gains}_{target}.txt", ndmin=2)


@needs_gcc
@pytest.mark.parametrize("gains", ["g5.1", "g5.2"])
def test_double_c_equals_step_and_golden(work, gains):
    d, py = _codegen_and_step(work, gains, "double")
    # the default for a float target is the exact active-set solver, here for 2 inputs
    assert "#define sbw_qp0_NM 2" in (d / "sbw_qp0_qp.h").read_text()
    assert "sbw_qp0_qp_solve_ws(" in (d / "sbw_ctrl.c").read_text()
    assert "#define SBW_NY 2" in (d / "sbw_ctrl.h").read_text()
    assert "#define SBW_NU 2" in (d / "sbw_ctrl.h").read_text()
    c = host_harness(d, work / "rows.txt", build_timeout=180)  # the last row has no τ: 0
    assert py.shape == c.shape == (31, 2)
    assert np.max(np.abs(py)) > 0.05
    np.testing.assert_allclose(c, py, rtol=0, atol=1e-9)
    if gains == "g5.2":  # golden vectors, host and sanitizer builds (once: it is slow)
        m = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                           timeout=300)
        assert m.returncode == 0 and m.stdout.count("PASS") == 2, m.stdout + m.stderr


@needs_gcc
def test_float_c_exact_qp_passes_its_golden_vectors(work):
    """c-float: the 2-input active set in float32 against the double twin's golden vectors
    (host and sanitizer builds)."""
    d = work / "c_g5.2_float"
    r = run_cli("codegen", "--gains", str(work / "g5.2.json"), "--target", "c-float",
                "-o", str(d), "--vectors", "40", "--force")
    assert r.returncode == 0 and "exact QP (active-set)" in r.stdout, r.stdout + r.stderr
    assert "#define sbw_qp0_NM 2" in (d / "sbw_qp0_qp.h").read_text()
    m = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                       timeout=300)
    assert m.returncode == 0 and m.stdout.count("PASS") == 2, m.stdout + m.stderr


@needs_gcc
@pytest.mark.parametrize("target", ["fixed16", "fixed32"])
def test_fixed_c_bit_exact_with_step(work, target):
    d, py = _codegen_and_step(work, "g5.2", target)
    # per row: raw u1 u2, u1 u2 as doubles, raw inputs
    c = host_harness(d, work / "rows.txt", build_timeout=180)
    np.testing.assert_array_equal(c[:, 2:4], py)
    if target == "fixed32":  # golden vectors, host and sanitizer builds (once: it is slow)
        m = subprocess.run(["make", "-s", "test"], cwd=d, capture_output=True, text=True,
                           timeout=300)
        assert m.returncode == 0 and "bit-exact, 0 mismatches" in m.stdout, m.stdout + m.stderr


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_M4, reason="arm-none-eabi-gcc or qemu-system-arm not installed")
@pytest.mark.parametrize("target", ["double", "float", "fixed32"])  # exact QP: double, float
def test_mimo_c_on_cortex_m4_under_qemu(work, target):
    d = work / f"m4_{target}"
    r = run_cli("codegen", "--gains", str(work / "g5.2.json"), "--target", f"c-{target}",
                "-o", str(d), "--vectors", "40", "--force")
    assert r.returncode == 0, r.stdout + r.stderr
    m = subprocess.run(["make", "-s", "mcu-test"], cwd=d, capture_output=True, text=True,
                       timeout=600)
    assert m.returncode == 0 and "PASS" in m.stdout, m.stdout + m.stderr
