"""Tamper suite: every field of valid 5.1, 5.2, 5.3 gain files mutated, each mutant through
the gates of verify, codegen, step, simulate and wordlength; refused, or listed as
meaning-preserving (sbw_design.design.tamper). Writes tamper_summary.json under the pytest
temporary directory (path printed) for the report."""

from __future__ import annotations

import json
import warnings

import pytest

from sbw_design.cli.app import main
from sbw_design.design import tamper


@pytest.fixture(scope="module")
def study(valid_files, tmp_path_factory):
    wd = tmp_path_factory.mktemp("mutants")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return tamper.run(valid_files, wd, max_per_path=2, seed=1, full_gates_every=5)


def test_no_mutant_accepted(study, tmp_path_factory):
    out = tmp_path_factory.getbasetemp() / "tamper_summary.json"
    summary = {k: v for k, v in study.items() if k not in ("neutral_cases",)}
    summary["neutral_examples"] = study["neutral_cases"][:20]
    out.write_text(json.dumps(summary, indent=1))
    print(f"tamper summary: {out}")
    assert study["accepted"] == 0, study["accepted_cases"][:20]
    assert study["mutations"] >= 1000
    assert study["refused"] + study["neutral_accepted"] == study["mutations"]
    for th in ("5.1", "5.2", "5.3"):
        assert study["by_theorem"][th]["refused"] > 200


def test_neutral_mutations_are_the_listed_kinds(study):
    for case in study["neutral_cases"]:
        label = case.split(" ", 1)[1]
        assert (label.startswith(("text:", "certificate", "provenance", "design.margin",
                                  "design.seed", "design.n_samples"))
                or label.startswith(("plant.name [relabel:myplant", "plant.name [value:alter"))
                ), case


def test_stale_digest_names_the_field(valid_files, tmp_path, capsys):
    data = json.loads(valid_files["5.2"].read_text())
    data["gains"]["K"][0][0] *= 1.01
    f = tmp_path / "edited.json"
    f.write_text(json.dumps(data))
    for argv in (["verify", str(f)],
                 ["codegen", "--gains", str(f), "--target", "c-float", "-o", str(tmp_path / "c")],
                 ["simulate", "--gains", str(f), "--duration", "0.1"],
                 ["wordlength", "--gains", str(f), "--bits", "8", "--duration", "0.1"]):
        assert main(argv) == 4
        err = capsys.readouterr().err
        assert "edited after synthesis: field gains differs from its digest" in err
    assert not (tmp_path / "c").exists()


def test_certify_reissues_an_honest_file(valid_files, tmp_path, capsys):
    data = json.loads(valid_files["5.2"].read_text())
    data["gains"]["K"][0][0] *= 1.001  # a deliberate retune
    f = tmp_path / "retuned.json"
    f.write_text(json.dumps(data))
    new = tmp_path / "new.json"
    assert main(["certify", str(f), "-o", str(new)]) == 0
    assert main(["verify", str(new)]) == 0
    prov = json.loads(new.read_text())["provenance"]
    assert prov["command"] == "certify"
    assert prov["certified_from"]["digest"].startswith("edited: field gains")
    # a destabilising edit is not certified and nothing is written
    data["gains"]["K"] = [[-50.0, -50.0]]
    f.write_text(json.dumps(data))
    bad = tmp_path / "bad.json"
    assert main(["certify", str(f), "-o", str(bad)]) == 4
    assert not bad.exists()


def test_summary_function(tmp_path):
    s = tamper.summary(tmp_path, max_per_path=1)
    assert s["accepted"] == 0, s["accepted_cases"]
    assert s["mutations"] > 300
