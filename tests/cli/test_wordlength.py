"""``sbw-design wordlength`` through the real console script: bad input exits 2 with a one-line
message naming the field; --json schema; -o table.md and --plot written; --min-bits."""

from __future__ import annotations

import json

import pytest

from tests.conftest import run_cli

FAST = ("--duration", "1", "--no-fragility")


@pytest.mark.parametrize("args,field", [
    (("--bits", "1,8"), "--bits"),
    (("--bits", "8,65"), "--bits"),
    (("--bits", "8,x"), "--bits"),
    (("--bits", ","), "--bits"),
    (("--mode", "all", "--bits", "63"), "--bits"),
    (("--scheme", "5.9"), "--scheme"),
    (("--quantize", "plant"), "--quantize"),
    (("--mode", "exact"), "--mode"),
    (("--T", "0"), "--T"),
    (("--min-bits", "--tol", "-1"), "--tol"),
    (("--plot", "wl.txt"), "--plot"),
    (("--law", "embedded", "--qp", "active-set"), "--qp"),
])
def test_bad_input_exits_2_naming_the_field(args, field):
    r = run_cli("wordlength", *args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in r.stderr


def test_json_schema_markdown_and_plot(tmp_path):
    md, png = tmp_path / "table.md", tmp_path / "wl.png"
    r = run_cli("wordlength", "--bits", "8,16", *FAST, "--json", "-o", str(md),
                "--plot", str(png))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert set(d) >= {"rows", "settings"}
    assert [(x["operator"], x["bits"]) for x in d["rows"]] == [
        ("delta", 8), ("delta", 16), ("q", 8), ("q", 16)]
    for x in d["rows"]:
        assert isinstance(x["rmse_vs_float"], float) and isinstance(x["rmse_tracking"], float)
        assert isinstance(x["overflows"], int) and isinstance(x["stable"], bool)
    s = d["settings"]
    assert s["T"] == 0.01 and s["scheme"] == "5.4" and s["bits"] == [8, 16]
    assert s["mode"] == "coefficients" and s["quantize"] == "all" and s["scenario"] == "f3"
    assert d["thesis"]["rows"]["delta"]["12"] == 0.0234
    assert [x["bits"] for x in d["sweep"] if x["operator"] == "q"] == list(range(4, 25))
    text = md.read_text()
    assert "Table 5-2" in text and "δ thesis" in text and "q ours rmse_vs_float" in text
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.md", "wl.png"]


def test_min_bits_and_quantize_observer():
    r = run_cli("wordlength", "--bits", "12", *FAST, "--quantize", "observer", "--min-bits",
                "--tol", "0.01", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["settings"]["quantize"] == "observer"
    for op in ("delta", "q"):
        mb = d["min_bits"][op]
        assert mb["tol"] == 0.01 and mb["scanned"][-1]["ok"]
        assert mb["min_bits"] == mb["scanned"][-1]["bits"]


def test_table_output_default_text():
    r = run_cli("wordlength", "--bits", "8", *FAST, "--scheme", "5.3")
    assert r.returncode == 0, r.stderr
    assert "Table 5-1" in r.stdout and "delta" in r.stdout


def test_embedded_qp_as_explicit_law():
    """--law embedded --qp explicit: the explicit law in integers in both operators' loops;
    the error against float64 falls with the word length, the linear loop stays stable."""
    r = run_cli("wordlength", "--bits", "12,16", *FAST, "--law", "embedded", "--qp",
                "explicit", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["settings"]["qp"] == "explicit" and "explicit law" in d["settings"]["mpc_move"]
    rows = {(x["operator"], x["bits"]): x for x in d["rows"]}
    for op in ("delta", "q"):
        assert rows[(op, 12)]["error"] is None and rows[(op, 16)]["stable"]
        assert 0 < rows[(op, 16)]["rmse_vs_float"] < rows[(op, 12)]["rmse_vs_float"] < 0.01
