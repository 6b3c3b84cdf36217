"""CLI fuzz: random option values per option type never give a traceback or an internal error
(exit 1), and a failed run leaves pre-existing outputs byte-identical. Writes
fuzz_summary.json under the pytest temporary directory."""

from __future__ import annotations

import warnings

import pytest

from sbw_design.cli import fuzz
from sbw_design.cli.app import main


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


def test_fuzz_no_traceback(work):
    counts = fuzz.run(fuzz.cases(work, str(work / "g.json")))
    print(f"fuzz summary: {counts}")
    assert counts["internal_error"] == 0, counts["failures"][:5]
    assert counts["cases"] >= 300 and counts["refused"] > counts["ok"]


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
