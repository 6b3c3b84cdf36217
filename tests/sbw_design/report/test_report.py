"""`sbw-design reproduce`: atomic build, --force, the results.json schema, rendering again from
a saved results.json, SKIPPED checks on a machine without a tool, worker-count independence.

The whole report (its files, its checks, that the committed copy is current) is checked on the
report the README's first command writes, in ``tests/e2e/test_readme.py``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sbw_design.report.build import SCHEMA, compute_results, is_report, load_results, write_report
from sbw_design.report.render import markdown_of
from tests.conftest import run_cli
from tests.sbw_design.report.helpers import path_without

COMMITTED = Path(__file__).resolve().parents[3] / "reports" / "thesis-reproduction"
CHEAP = ("plant", "thm51", "mpc", "errata")


@pytest.fixture(scope="module")
def cheap(tmp_path_factory):
    """A few fast sections, computed on 2 workers and written as a report."""
    res = compute_results(quick=True, workers=2, only=CHEAP)
    out = tmp_path_factory.mktemp("cheap") / "r"
    write_report(res, out)
    return res, out


def _numbers(res: dict) -> tuple:
    """What must not depend on the worker count: every section's data and every check."""
    strip = {k: {kk: vv for kk, vv in v["data"].items() if kk != "repaired"}
             for k, v in res["sections"].items()}
    return strip, res["checks"]


def test_results_do_not_depend_on_the_worker_count(cheap) -> None:
    one = compute_results(quick=True, workers=1, only=CHEAP)
    assert _numbers(one) == _numbers(cheap[0])
    rep = lambda r: {k: {kk: vv for kk, vv in v.items() if kk != "solve_time"}  # noqa: E731
                     for k, v in r["sections"]["thm51"]["data"]["repaired"].items()}
    assert rep(one) == rep(cheap[0])  # designs equal except the solver's wall time
    assert one["timing"]["workers"] == 1 and cheap[0]["timing"]["workers"] == 2


def test_schema_and_timings(cheap) -> None:
    res, out = cheap
    assert res["schema"] == SCHEMA == "sbw-design/report/v2"
    assert list(res["sections"]) == list(CHEAP)
    assert set(res["timing"]["sections"]) == set(CHEAP)
    assert all(t["seconds"] >= 0 for t in res["timing"]["tasks"].values())
    assert res["summary"]["total"] == len(res["checks"])
    for c in res["checks"]:
        assert c["status"] in ("PASS", "FAIL", "SKIPPED") and c["section"] in CHEAP
    assert is_report(out)


def test_a_saved_results_json_renders_the_same_report(cheap, tmp_path) -> None:
    _, out = cheap
    saved = load_results(out)
    assert markdown_of(saved) == (out / "report.md").read_text(encoding="utf-8")
    again = tmp_path / "again"
    write_report(saved, again)  # figures redrawn from the stored data alone
    assert sorted(p.name for p in again.glob("*.png")) == sorted(p.name
                                                                  for p in out.glob("*.png"))
    assert (again / "report.md").read_text() == (out / "report.md").read_text()


def test_skipped_checks_are_listed_with_their_install_command(cheap) -> None:
    res = json.loads(json.dumps(cheap[0]))
    c = res["checks"][0]
    c.update(status="SKIPPED", passed=False, detail="not run: valgrind not installed on this "
             "machine", install="apt-get install valgrind")
    md = markdown_of(res)
    top = md.split("## Requirements to evidence")[0]
    assert "Skipped checks" in top and f"[{c['claim']}](#{c['section']})" in top
    assert "apt-get install valgrind" in top


@pytest.mark.slow
def test_missing_frama_c_gives_skipped_proofs(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("PATH", path_without({"frama-c"}, tmp_path / "bin"))
    res = compute_results(quick=True, workers=2, only=("prove",))
    assert res["checks"] and all(c["status"] == "SKIPPED" for c in res["checks"])
    assert {c["install"] for c in res["checks"]} == {"apt-get install frama-c-base"}
    assert res["tools"]["frama-c"] is False
    md = markdown_of(res)
    assert "No proof ran on this machine" in md and "SKIPPED" in md


@pytest.mark.slow
def test_missing_cortex_m4_toolchain_gives_skipped_rows(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("PATH", path_without({"arm-none-eabi-gcc", "qemu-system-arm"},
                                            tmp_path / "bin"))
    res = compute_results(quick=True, workers=2, only=("codegen",))
    by = {c["claim"]: c for c in res["checks"]}
    mcu = [c for k, c in by.items() if "emulated Cortex-M4" in k or "flash" in k
           or "qemu -icount" in k]
    assert len(mcu) == 4 and all(c["status"] == "SKIPPED" for c in mcu)
    assert all("gcc-arm-none-eabi" in c["install"] for c in mcu)
    host = [c for k, c in by.items() if "equals the Python reference" in k]
    assert len(host) == 2 and all(c["status"] == "PASS" for c in host), host


def test_existing_dir_that_is_not_a_report_needs_force(tmp_path) -> None:
    out = tmp_path / "r"
    out.mkdir()
    (out / "keep.txt").write_text("not a report")
    r = run_cli("reproduce", "--quick", "-o", str(out))
    assert r.returncode == 2 and "--force" in r.stderr
    assert (out / "keep.txt").read_text() == "not a report"


def test_previous_report_is_recognised(tmp_path) -> None:
    assert is_report(COMMITTED)
    assert not is_report(tmp_path)
    (tmp_path / "results.json").write_text('{"schema": "something else"}')
    assert not is_report(tmp_path)
