"""CLI fuzz: random option values per option type never give a traceback or an internal error
(exit 1), and a failed run leaves pre-existing outputs byte-identical. Writes
fuzz_summary.json under the pytest temporary directory."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from sbw_design.cli.app import main

BAD_NUMBERS = ("nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "1e-300", "1e300", "abc",
               "", "99999999999999999999", "true")


def _cases(work, gains):
    missing, directory = str(work / "missing.json"), str(work)
    paths = (missing, directory, str(work / "no" / "such" / "dir.png"))
    base = {
        "plant show": (["plant", "show", "sbw2"], ["--T"]),
        "synth": (["synth", "--theorem", "5.2", "--T", "0.01"],
                  ["--T", "--decay", "--theta", "--seed", "--sweep-T"]),
        "mpc-step": (["mpc-step", "--plant", "sbw2", "--T", "0.01", "--x", "0,0", "--u-prev",
                      "0", "--r", "0.05"],
                     ["--T", "--Ny", "--Nu", "--lambda", "--umax", "--dumax", "--u-prev", "--r",
                      "--iters", "--x"]),
        "simulate": (["simulate", "--duration", "0.05"],
                     ["--T", "--duration", "--Ny", "--Nu", "--lambda"]),
        "simulate-gains": (["simulate", "--gains", gains, "--duration", "0.05"],
                           ["--duration", "--T"]),
        "step": (["step", "--gains", gains, "--target", "double", "--inputs",
                  str(work / "rows.txt"), "-o", str(work / "u.txt")],
                 ["--Ny", "--Nu", "--lambda", "--qp-iters", "--qp-restart"]),
        "codegen": (["codegen", "--gains", gains, "--target", "c-float", "-o",
                     str(work / "cdir"), "--force"],
                    ["--Ny", "--vectors", "--qp-iters", "--seed"]),
        "wordlength": (["wordlength", "--bits", "8", "--duration", "0.05"],
                       ["--T", "--duration", "--bits", "--tol", "--qp-iters"]),
    }
    rng = np.random.default_rng(7)
    out = []
    for name, (argv, opts) in base.items():
        for flag in opts:
            for v in BAD_NUMBERS:
                out.append((name, [*argv, flag, v]))
        for flag in ("--gains", "--plant", "--plot", "-o"):
            if name in ("simulate", "simulate-gains", "wordlength", "step", "codegen"):
                out.append((name, [*argv, flag, str(rng.choice(paths))]))
    for p in paths:
        out += [("verify", ["verify", p]), ("certify", ["certify", p, "-o", str(work / "n.json")]),
                ("plant show", ["plant", "show", p])]
    return out


@pytest.fixture(scope="module")
def work(valid_files_cli, tmp_path_factory):
    return valid_files_cli


@pytest.fixture(scope="module")
def valid_files_cli(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["synth", "--theorem", "5.2", "--T", "0.01", "-o", str(d / "g.json")]) == 0
    (d / "rows.txt").write_text("0 0.05\n0.01 0.05\n")
    return d


def test_fuzz_no_traceback(work, capsys, tmp_path_factory):
    cases = _cases(work, str(work / "g.json"))
    counts = {"cases": 0, "refused": 0, "ok": 0, "internal_error": 0}
    bad = []
    for _name, argv in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rc = main(argv)
        err = capsys.readouterr().err
        counts["cases"] += 1
        if rc == 1 or "Traceback" in err:
            counts["internal_error"] += 1
            bad.append((argv, err[-300:]))
        elif rc == 0:
            counts["ok"] += 1
        else:
            counts["refused"] += 1
    out = tmp_path_factory.getbasetemp() / "fuzz_summary.json"
    out.write_text(json.dumps(counts))
    print(f"fuzz summary: {out} {counts}")
    assert not bad, bad[:5]
    assert counts["cases"] >= 300


@pytest.mark.parametrize("argv", [
    ["plant", "show", "sbw2", "--T", "1e300"],
    ["plant", "show", "sbw2", "--T", "1e-300"],
    ["synth", "--theorem", "5.2", "--T", "1e-300"],
    ["synth", "--theorem", "5.2", "--T", "0.01", "--seed", "-1"],
    ["mpc-step", "--plant", "sbw2", "--T", "0.01", "--x", "0,0", "--u-prev", "0", "--r", "0",
     "--Ny", "100000"],
])
def test_known_bad_inputs_exit2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_zero_plant_and_no_authority_refused(tmp_path, capsys):
    for B, C, field in (("[[0.0], [0.0]]", "[[0.0, 1.0]]", "continuous.B"),
                        ("[[1.0], [0.0]]", "[[0.0, 0.0]]", "continuous.C")):
        f = tmp_path / "p.toml"
        f.write_text(f'name = "z"\n[continuous]\nA = [[0.0, 0.0], [1.0, 0.0]]\nB = {B}\n'
                     f"C = {C}\n")
        assert main(["plant", "show", str(f)]) == 2
        assert field in capsys.readouterr().err
    f.write_text('name = "z"\nfricton = 1.0\n[continuous]\nA = [[-1.0]]\nB = [[1.0]]\n'
                 'C = [[1.0]]\n[uncertanty]\n')
    assert main(["plant", "show", str(f)]) == 2
    assert "did you mean 'friction'" in capsys.readouterr().err


def test_step_nonfinite_output_names_the_row(work, tmp_path, capsys):
    rows = tmp_path / "r.txt"
    rows.write_text("0 0.05\n0 1e308\n")
    keep = tmp_path / "u.txt"
    keep.write_text("previous\n")
    assert main(["step", "--gains", str(work / "g.json"), "--target", "double", "--inputs",
                 str(rows), "-o", str(keep)]) == 2
    assert "row 2" in capsys.readouterr().err
    assert keep.read_text() == "previous\n"


def test_failed_runs_leave_existing_outputs(work, tmp_path):
    keep = tmp_path / "keep.csv"
    keep.write_bytes(b"old csv\n")
    md = tmp_path / "keep.md"
    md.write_bytes(b"old md\n")
    g = tmp_path / "g.json"
    g.write_bytes(b"old gains\n")
    runs = [
        ["simulate", "--duration", "0.05", "-o", str(keep), "--plot", str(tmp_path / "x.bmp")],
        ["simulate", "--duration", "0.05", "-o", str(keep), "--plot",
         str(md / "under-a-file.png")],
        ["wordlength", "--bits", "8", "--duration", "0.05", "-o", str(md), "--plot",
         str(tmp_path / "x.bmp")],
        ["synth", "--theorem", "5.2", "--form", "printed", "--T", "0.01", "-o", str(g)],
        ["certify", str(work / "missing.json"), "-o", str(g)],
        ["step", "--gains", str(work / "missing.json"), "--target", "double", "--inputs",
         str(work / "rows.txt"), "-o", str(keep)],
    ]
    for argv in runs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert main(argv) != 0, argv
    assert keep.read_bytes() == b"old csv\n" and md.read_bytes() == b"old md\n"
    assert g.read_bytes() == b"old gains\n"


def test_console_script_sample(work, cli):
    for argv in (["synth", "--theorem", "5.2", "--T", "nan"], ["verify", str(work)],
                 ["simulate", "--duration", "1e308"]):
        r = cli(*argv)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
