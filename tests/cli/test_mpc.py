"""CLI: ``mpc-step`` and ``qp export``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mpc_qp.condensed import delta_mpc, pack_p
from mpc_qp.solvers import solve
from sbw_design.cli.app import main
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin


def _run(capsys, args):
    rc = main(args)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.mark.parametrize("operator", ["delta", "q"])
@pytest.mark.parametrize("solver", ["clarabel", "osqp", "daqp", "embedded"])
def test_mpc_step_json(capsys, operator, solver):
    rc, out, _ = _run(capsys, ["mpc-step", "--plant", "sbw2", "--T", "0.01", "--operator",
                               operator, "--x", "0.5,0.05", "--u-prev", "2.45", "--r", "1.5",
                               "--f-hat", "0.05", "--solver", solver, "--json"])
    assert rc == 0
    d = json.loads(out)
    assert set(d) >= {"u", "u_sequence", "du_sequence", "cost", "status", "solver", "qp"}
    assert set(d["qp"]) >= {"H", "F", "A_in", "b"}
    dm = c2delta(builtin("sbw2"), 0.01)
    qp = delta_mpc(dm.A, dm.B, dm.C, dm.E, 0.01)
    ref = solve(qp, pack_p(qp, [0.5, 0.05], 2.45, 1.5, 0.05))
    assert abs(d["u"] - ref.u) < 1e-4
    z = np.array(d["qp"]["z"])
    A, b = np.array(d["qp"]["A_in"]), np.array(d["qp"]["b"])
    if solver != "embedded":
        assert np.all(A @ z <= b + 1e-6)


@pytest.mark.parametrize("T", [0.1, 0.01, 0.001])
@pytest.mark.parametrize("real,tol", [("double", 1e-6), ("float", 1e-5)])
def test_mpc_step_embedded_is_the_exact_c_solver_twin(capsys, T, real, tol):
    """--solver embedded (default --qp active-set) is exact: DAQP's move to 1e-6 V."""
    args = ["mpc-step", "--plant", "sbw2", "--T", str(T), "--x", "0.5,0.05", "--u-prev",
            "2.45", "--r", "1.5", "--f-hat", "0.05", "--solver", "embedded", "--real", real,
            "--json"]
    rc, out, _ = _run(capsys, args)
    assert rc == 0
    d = json.loads(out)
    assert d["status"] == "optimal" and 1 <= d["iterations"] <= 40
    dm = c2delta(builtin("sbw2"), T)
    qp = delta_mpc(dm.A, dm.B, dm.C, dm.E, T)
    ref = solve(qp, pack_p(qp, [0.5, 0.05], 2.45, 1.5, 0.05), "daqp")
    assert abs(d["u"] - ref.u) <= tol
    rc, out, _ = _run(capsys, args[:-1] + ["--qp", "fgm", "--json"])  # the old method
    assert rc == 0 and json.loads(out)["status"].startswith("fixed 40 iterations")


@pytest.mark.parametrize("args,field", [
    (["--x", "0,nan"], "--x"), (["--x", "1,2,3"], "--x"), (["--T", "0"], "--T"),
    (["--Nu", "30"], "--Nu"), (["--solver", "foo"], "--solver"), (["--umax", "-1"], "--umax"),
    (["--plant", "nope"], "plant"), (["--r", "inf"], "--r")])
def test_mpc_step_bad_input(capsys, args, field):
    base = {"--plant": "sbw2", "--T": "0.01", "--x": "0,0", "--u-prev": "0", "--r": "0.2"}
    for k, v in zip(args[::2], args[1::2], strict=True):
        base[k] = v
    argv = ["mpc-step"] + [t for kv in base.items() for t in kv]
    rc, _, err = _run(capsys, argv)
    assert rc == 2
    assert field in err and len(err.strip().splitlines()) == 1


def test_mpc_step_infeasible_exit3(capsys):
    # |y| = 1 rad now, |y| <= 0.1 demanded from the next sample on, |Δu| <= 0.2 V: no feasible
    # move (an out-of-range --u-prev is bad input, exit 2: tests/test_cli_badinput.py)
    rc, _, err = _run(capsys, ["mpc-step", "--plant", "sbw2", "--T", "0.01", "--x", "0,1",
                               "--u-prev", "0", "--r", "0", "--ymax", "0.1"])
    assert rc == 3 and "infeasible" in err


def test_qp_export_roundtrip(tmp_path, capsys):
    stem = tmp_path / "qp6"
    rc, _, _ = _run(capsys, ["qp", "export", "--plant", "sbw6", "--T", "0.001", "--out",
                             str(stem), "--iters", "50"])
    assert rc == 0
    z = np.load(f"{stem}.npz")
    js = json.loads((tmp_path / "qp6.json").read_text())
    dm = c2delta(builtin("sbw6"), 0.001)
    qp = delta_mpc(dm.A, dm.B, dm.C, dm.E, 0.001)
    assert np.allclose(z["H"], qp.H) and np.allclose(np.array(js["H"]), qp.H)
    assert json.loads(str(z["meta"]))["p_layout"][0] == ["x", 0, 6]
    assert "embedded_Gm" in z.files
