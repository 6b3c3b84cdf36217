"""`sbw-design reproduce`: atomic build, --force, and the committed report is not stale."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import run_cli

COMMITTED = Path(__file__).resolve().parents[3] / "reports" / "thesis-reproduction"


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "r"
    r = run_cli("reproduce", "--quick", "-o", str(out))
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.slow
def test_report_files_and_checks(quick_report) -> None:
    for name in ("index.html", "report.md", "results.json", "plant_bode.png", "poles_thm51.png",
                 "freq_thm52.png"):
        assert (quick_report / name).is_file(), name
    res = json.loads((quick_report / "results.json").read_text())
    assert res["schema"] == "sbw-design/report/v1"
    html = (quick_report / "index.html").read_text()
    # failed checks are shown as failed, never hidden
    n_fail = sum(not c["passed"] for c in res["checks"])
    assert html.count('class="fail"') == n_fail
    assert "http://" not in html and "https://" not in html  # self-contained


@pytest.mark.slow
def test_committed_report_is_current(quick_report) -> None:
    """Structural fields of the committed results.json match a fresh --quick run."""
    committed = json.loads((COMMITTED / "results.json").read_text())
    fresh = json.loads((quick_report / "results.json").read_text())
    assert committed["schema"] == fresh["schema"]
    assert list(committed["sections"]) == list(fresh["sections"])
    assert committed["tool_version"] == fresh["tool_version"]
    claims = {c["claim"] for c in committed["checks"]}
    for c in fresh["checks"]:  # every quick-run claim appears in the committed (full) report
        assert c["claim"] in claims, c["claim"]


def test_existing_dir_that_is_not_a_report_needs_force(tmp_path) -> None:
    out = tmp_path / "r"
    out.mkdir()
    (out / "keep.txt").write_text("not a report")
    r = run_cli("reproduce", "--quick", "-o", str(out))
    assert r.returncode == 2 and "--force" in r.stderr
    assert (out / "keep.txt").read_text() == "not a report"


def test_previous_report_is_recognised(tmp_path) -> None:
    from sbw_design.report.build import is_report

    assert is_report(COMMITTED)
    assert not is_report(tmp_path)
    (tmp_path / "results.json").write_text('{"schema": "something else"}')
    assert not is_report(tmp_path)
