"""``sbw-design campaign`` refuses bad specs with exit 2 naming the key; nothing is written."""

from __future__ import annotations

import pytest

from sbw_design.cli.app import main

GOOD = 'name = "t"\nduration = 0.1\nseeds = 1\n'


@pytest.mark.parametrize(("body", "needle"), [
    (GOOD + '[grid]\ncontroler = ["pd"]\n', "grid.controler: unknown key; did you mean "
                                           "'controller'?"),
    (GOOD + "[grid]\n", "grid: empty"),
    (GOOD, "grid: missing"),
    (GOOD + '[grid]\ncontroller = ["pd", "lqr"]\n', "grid.controller: must be one of"),
    (GOOD + "[grid]\nbits = [16, 80]\n", "grid.bits: word length 80 outside 2…64 bits"),
    (GOOD + "[grid]\nbits = [1]\n", "grid.bits: word length 1 outside"),
    (GOOD + "sedes = 3\n[grid]\nT = [0.01]\n", "sedes: unknown key; did you mean 'seeds'?"),
    (GOOD + "[grid]\nT = [0.01]\n[uncertainty]\nfault_scal = 0.1\n",
     "uncertainty.fault_scal: unknown key; did you mean 'fault_scale'?"),
    ("name = \n", "malformed TOML"),
])
def test_bad_spec_exits_2_naming_the_key(tmp_path, capsys, body, needle):
    spec = tmp_path / "s.toml"
    spec.write_text(body, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["campaign", str(spec), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_missing_spec_and_bad_options_exit_2(tmp_path, capsys):
    assert main(["campaign", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "o")]) == 2
    assert "not found" in capsys.readouterr().err
    spec = tmp_path / "s.toml"
    spec.write_text(GOOD + "[grid]\nT = [0.01]\n")
    assert main(["campaign", str(spec), "-o", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err


def test_case_option_names_unknown_cases(tmp_path, capsys):
    assert main(["simulate", "--case", str(tmp_path), "0123"]) == 2
    assert "--case: no case '0123'" in capsys.readouterr().err
    assert main(["simulate", "--case", str(tmp_path / "nope"), "0123"]) == 2
    assert "not a campaign directory" in capsys.readouterr().err
