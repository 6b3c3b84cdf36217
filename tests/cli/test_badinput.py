"""Bad input and output paths through the real console script (reviewer's defect list).

Every bad input must exit 2 with a one-line ``error: FIELD: problem`` naming the option and no
traceback; outputs must get the permissions ``open``/``mkdir`` would give (0644/0755 under
umask 022), not mkstemp's 0600/0700.  Expected shapes and modes below are derived from the
plant's matrix sizes and the umask, not taken from the code under test.
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path

import pytest

from tests.conftest import file_mode, run_cli

ROOT = Path(__file__).resolve().parents[2]


def _mode(p: Path) -> int:
    return file_mode(p)


def _bad(r, *needles: str) -> None:
    """Exit 2, one error line naming every needle, no traceback."""
    text = r.stdout + r.stderr
    assert r.returncode == 2, text
    assert "Traceback" not in text, text
    assert "error:" in r.stderr, text
    for n in needles:
        assert n in r.stderr, (n, text)


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("badinput")
    old = os.umask(0o022)
    try:
        r = run_cli("synth", "--theorem", "5.2", "--T", "0.01", "-o", str(d / "g52.json"))
    finally:
        os.umask(old)
    assert r.returncode == 0, r.stdout + r.stderr
    (d / "adir").mkdir()
    (d / "in.txt").write_text("0.0 0.1\n0.01 0.1\n")
    return d


# 1. permissions ---------------------------------------------------------------------------

def test_synth_gain_file_is_world_readable(work):
    # written by the fixture's synth under umask 022
    assert _mode(work / "g52.json") == 0o644




def test_codegen_pd_dir_modes_and_no_qp_mention(work, umask022):
    out = work / "c_pd"
    r = run_cli("codegen", "--gains", str(work / "g52.json"), "--target", "c-double",
                "--controller", "pd", "-o", str(out), "--vectors", "5")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "QP" not in r.stdout, r.stdout                                   # 8.
    assert _mode(out) == 0o755
    assert {_mode(f) for f in out.iterdir() if f.is_file()} <= {0o644, 0o755}


# 2. reproduce never deletes a regular file ---------------------------------------------------

def test_reproduce_force_refuses_regular_file(work):
    f = work / "somefile.json"
    f.write_text("{}\n")
    r = run_cli("reproduce", "--quick", "-o", str(f), "--force")
    _bad(r, "--out", "exists and is not a directory")
    assert f.is_file() and f.read_text() == "{}\n"




# 3./4. output or input path that is a directory, bad plot suffix -----------------------------

@pytest.mark.parametrize("args, field", [
    (("synth", "--theorem", "5.2", "--T", "0.01", "-o", "{adir}"), "--output"),
    (("simulate", "--duration", "0.1", "-o", "{adir}"), "--out"),
    (("simulate", "--duration", "0.1", "--plot", "{adir}"), "--plot"),
    (("wordlength", "--duration", "0.1", "-o", "{adir}"), "--out"),
    (("step", "--gains", "{g}", "--target", "double", "--inputs", "{inp}", "-o", "{adir}"),
     "--output"),
])
def test_output_path_is_directory(work, args, field):
    sub = {"adir": str(work / "adir"), "g": str(work / "g52.json"), "inp": str(work / "in.txt")}
    r = run_cli(*(a.format(**sub) for a in args))
    _bad(r, field, "directory")




def test_verify_directory(work):
    _bad(run_cli("verify", str(work / "adir")), "directory")


def test_simulate_plot_bad_suffix(work):
    r = run_cli("simulate", "--duration", "0.1", "--plot", str(work / "x.xyz"))
    _bad(r, "--plot", "png", "pdf", "svg")
    assert not (work / "x.xyz").exists()


# 5. messages ----------------------------------------------------------------------------------

def _edited(work: Path, name: str, edit) -> Path:
    """``edit`` applied and the digest recomputed, so the structural check is what refuses."""
    from sbw_design.design.gainfile import digest_of

    data = json.loads((work / "g52.json").read_text())
    edit(data)
    data["digest"] = digest_of(data)
    p = work / name
    p.write_text(json.dumps(data))
    return p


def test_gain_shape_named(work):
    def k13(d):
        d["gains"]["K"] = [[0.1, 0.2, 0.3]]

    data = json.loads((work / "g52.json").read_text())
    n = len(data["plant"]["continuous"]["A"])
    m = len(data["plant"]["continuous"]["B"][0])
    assert (m, n) == (1, 2)
    r = run_cli("verify", str(_edited(work, "k13.json", k13)))
    _bad(r, "gains.K", f"{m}×{n}")
    assert "broadcast" not in r.stderr


def test_unknown_gain_key_refused(work):
    def extra(d):
        d["gains"]["Z"] = [[1.0]]

    _bad(run_cli("verify", str(_edited(work, "z.json", extra))), "gains.Z")


def test_bad_theorem_listed_plainly(work):
    def th(d):
        d["theorem"] = "9.9"

    r = run_cli("verify", str(_edited(work, "th.json", th)))
    _bad(r, "theorem", "5.1, 5.2, 5.3")


def test_lambda_named_as_option():
    _bad(run_cli("simulate", "--duration", "0.1", "--lambda", "-1"), "--lambda")


def test_wordlength_help_lists_every_law():
    from sbw_design.studies.wordlength import LAWS

    r = run_cli("wordlength", "--help")
    assert r.returncode == 0
    law_help = r.stdout[r.stdout.index("--law"):r.stdout.index("--split-p")]
    for law in LAWS:
        assert law in law_help, (law, law_help)


def test_step_unverified_says_no_output(work):
    def unstable(d):
        d["gains"]["K"] = [[100.0, 100.0]]

    out = work / "u.txt"
    r = run_cli("step", "--gains", str(_edited(work, "bad.json", unstable)), "--target",
                "double", "--inputs", str(work / "in.txt"), "-o", str(out))
    assert r.returncode == 4, r.stdout + r.stderr
    assert "(no output written)" in r.stderr and "code" not in r.stderr
    assert not out.exists()


# 6./7. MPC commands ---------------------------------------------------------------------------

def test_mpc_step_u_prev_beyond_limit():
    r = run_cli("mpc-step", "--plant", "sbw2", "--T", "0.01", "--x", "0,0", "--u-prev", "5",
                "--r", "0")
    _bad(r, "--u-prev", "2.5")


def test_qp_export_short_o(work):
    r = run_cli("qp", "export", "--plant", "sbw2", "--T", "0.01", "-o", str(work / "qp"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert (work / "qp.npz").is_file() and (work / "qp.json").is_file()


# 9./10./11. help, timings, warnings -----------------------------------------------------------

def test_reproduce_help_states_no_stale_duration():
    """--quick's help says what it drops, not a wall time that goes stale with the machine."""
    r = run_cli("reproduce", "--help")
    text = " ".join(r.stdout.split())
    assert "--quick" in text and "minute" not in text, text


def test_wordlength_time_says_what_it_covers(work, umask022):
    md = work / "wl.md"
    r = run_cli("wordlength", "--bits", "8", "--duration", "0.5", "--no-fragility",
                "-o", str(md))
    assert r.returncode == 0, r.stdout + r.stderr
    text = " ".join(r.stdout.split())
    assert "study" in text and "(design, float references, fixed runs)" in text, text
    assert "total" in text
    assert _mode(md) == 0o644


def test_infeasible_synth_no_solver_warning():
    # decay·T = 0.9999: the solver claims infeasibility, unproven: undecided (exit 5)
    r = run_cli("synth", "--theorem", "5.2", "--T", "0.01", "--decay", "99.99")
    assert r.returncode == 5, r.stdout + r.stderr
    assert "undecided" in r.stderr and "Diagnosis" in r.stderr
    assert "Warning" not in r.stderr and ".py:" not in r.stderr, r.stderr
    assert r.stderr.strip().startswith("error:")


# 12. docs/formats.md plant example is complete -----------------------------------------------

def test_formats_doc_plant_example_runs_theorem53(tmp_path):
    from sbw_design.design.synth import plant_uncertainty
    from sbw_design.model.plant import load_plant

    doc = (ROOT / "docs" / "formats.md").read_text(encoding="utf-8")
    block = doc.split("```toml", 1)[1].split("```", 1)[0]
    assert set(tomllib.loads(block)["uncertainty"]) == {"E1", "M1", "E2", "M2", "E3", "M3"}
    assert "all six" in doc
    f = tmp_path / "doc.toml"
    f.write_text(block)
    unc = plant_uncertainty(load_plant(str(f)))
    assert unc.E2.shape[0] == 2 and unc.M2.shape[1] == 1   # n×r2, r2×p for the n = 2 example
