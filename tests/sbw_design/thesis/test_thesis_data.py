"""Consistency checks of the thesis reference data and the errata.

Independent checks: the thesis text itself (the cited line ranges must contain the printed
numbers; skipped when the thesis extraction is not on disk), averages the thesis text states
(3.23 s, 71.9 %), cross-table equalities, and a separately computed δ-stability check of the
Theorem 5.3 gains (scipy expm, not sbw_design.model.delta).
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from sbw_design.thesis import errata as er
from sbw_design.thesis import tables as td

REPO = Path(__file__).resolve().parents[3]
THESIS = Path(os.environ.get("SBW_THESIS_TXT", REPO.parent / "shared" / "thesis" / "thesis.txt"))
SPEC_FILES = {"README.md", "anchors.md", "ch2-3.md", "ch4.md", "ch5-thm51.md", "ch5-thm52.md",
              "ch5-thm53.md"}


def _thesis_lines() -> list[str]:
    if not THESIS.exists():
        pytest.skip(f"thesis extraction not found at {THESIS}")
    return THESIS.read_text(encoding="utf-8").splitlines()


def _line_ranges(source: str) -> list[tuple[int, int]]:
    """Every 'lines a-b' / 'line a' / ', a-b' range cited after the word 'thesis'."""
    tail = source.split("thesis", 1)[1] if "thesis" in source else ""
    return [(int(a), int(b or a)) for a, b in re.findall(r"(\d{3,4})(?:-(\d{3,4}))?", tail)]


def _all_items():
    yield from td.REPORTED_GAINS
    yield from td.TABLES
    yield from td.SETTINGS
    yield from td.FAULTS
    yield from td.DISTURBANCES
    yield from td.FIGURE_CLAIMS


# -------------------------------------------------------------------------------- sources


@pytest.mark.parametrize("item", list(_all_items()), ids=lambda x: type(x).__name__)
def test_every_item_cites_spec_file_and_thesis_lines(item):
    src = item.source
    files = set(re.findall(r"(ch[\w-]+\.md|README\.md|anchors\.md)", src))
    assert files, f"no spec file in source {src!r}"
    assert files <= SPEC_FILES, f"unknown spec file in {src!r}"
    ranges = _line_ranges(src)
    assert ranges, f"no thesis line numbers in {src!r}"
    for a, b in ranges:
        assert 1 <= a <= b <= 8835, f"bad line range {a}-{b} in {src!r}"


def _digits(x: float) -> str:
    return f"{abs(x):.6f}".rstrip("0").rstrip(".")


@pytest.mark.parametrize("g", td.REPORTED_GAINS, ids=lambda g: f"thm{g.theorem}-T{g.T}")
def test_reported_gains_appear_in_cited_thesis_lines(g):
    lines = _thesis_lines()
    text = " ".join(" ".join(lines[a - 1:b]) for a, b in _line_ranges(g.source))
    for name, arr in g.gains.items():
        for v in arr.ravel():
            s = _digits(float(v))
            # the thesis prints e.g. "0.09570", "−0.005": match the digits as a prefix
            assert re.search(re.escape(s) + r"\d*", text), (name, s)


@pytest.mark.parametrize("t", td.TABLES, ids=lambda t: t.id)
def test_table_cells_appear_in_cited_thesis_lines(t):
    lines = _thesis_lines()
    text = "".join("".join(lines[a - 1:b]) for a, b in _line_ranges(t.source))
    text = text.replace(" ", "")
    for row in t.cells:
        for c in row:
            for num in re.findall(r"\d+\.\d+(?:e-?\d+)?", c):
                # re-joined split cells ("0.056⏎5") appear contiguous once newlines are removed
                assert num in text, (t.id, c, num)


@pytest.mark.parametrize("key, needles", [
    ("5.3", ("16", "3.6", "1.5", "20", "0.1", "−2.5 ≤ 𝑢 ≤ 2.5", "−100", "−1.1", "t = 10")),
    ("5.4", ("0.05", "N' = 20", "t = 10s", "3.6", "1.5", "20")),
    ("5.5", ("t = 10s", "1.6", "12", "0.2", "−37.7982")),
    ("5.5-robustness", ("5%, 15% and 25%", "0.05", "= 6", "= 2", "0.2")),
    ("4.3", ("−5 ≤ 𝑢 ≤ 5", "0.6", "2.5", "20 m/s", "3.7")),
    ("4.4", ("15", "2.05", "𝐺 = 10", "= 20", "5%, 15% and 25%")),
])
def test_section_settings_lines_mention_values(key, needles):
    lines = _thesis_lines()
    s = td.settings(key)
    text = " ".join(" ".join(lines[a - 1:b]) for a, b in _line_ranges(s.source))
    for needle in needles:
        assert needle in text, needle


# -------------------------------------------------------------------------------- gains


def test_gain_names_and_counts():
    names = {"5.1": {"L", "Gamma", "theta"}, "5.2": {"K", "L", "G"}, "5.3": {"K", "L", "H"}}
    assert {(g.theorem, g.T) for g in td.REPORTED_GAINS} == {
        ("5.1", 0.01), ("5.2", 0.01), ("5.2", 0.001), ("5.2", 0.1), ("5.3", 0.01)}
    for g in td.REPORTED_GAINS:
        assert set(g.gains) == names[g.theorem]


@pytest.mark.parametrize("g", td.REPORTED_GAINS, ids=lambda g: f"thm{g.theorem}-T{g.T}")
def test_gain_shapes_match_implied_plant(g):
    n, m, p = g.n_states, g.n_inputs, g.n_outputs
    assert g.gains["L"].shape == (n, p)
    if "K" in g.gains:
        assert g.gains["K"].shape == (m, n)
    for k in ("Gamma", "theta", "G", "H"):
        if k in g.gains:
            assert g.gains[k].shape == (1, 1)
    for arr in g.gains.values():
        assert np.all(np.isfinite(arr))
        assert not arr.flags.writeable
    # 6 entries for Theorems 5.1/5.2 (the model behind them is absent), 2 for Theorem 5.3
    assert n == (6 if g.theorem in ("5.1", "5.2") else 2)
    assert g.verifiable == (g.theorem == "5.3")


def test_reported_gains_lookup():
    assert td.reported_gains("5.2", 0.001).gains["G"][0, 0] == -56.3453
    with pytest.raises(KeyError):
        td.reported_gains("5.2", 0.05)


def _zoh_delta(A, B, T):
    """δ model by scipy's block expm, independent of sbw_design.model.delta."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * T, B * T
    E = scipy.linalg.expm(M)
    return (E[:n, :n] - np.eye(n)) / T, E[:n, n:] / T


def test_thm53_reported_gains_not_delta_stable_on_sbw2_as_erratum_says():
    """E5.5-17: with the printed conventions the reported gains do not δ-stabilise sbw2."""
    J, b, H_s, T = 2.55, 12.80, 86.0, 0.01
    A = np.array([[-b / J, 0.0], [1.0, 0.0]])
    B = np.array([[H_s / J], [0.0]])
    C = np.array([[0.0, 1.0]])
    Ad, Bd = _zoh_delta(A, B, T)
    g = td.reported_gains("5.3", T).gains
    K, L, Hg = g["K"], g["L"], g["H"]
    A_err = np.block([[Ad - Bd @ K, -Bd @ K, -Bd],
                      [np.zeros((2, 2)), Ad - L @ C, Bd],
                      [np.zeros((1, 2)), -Hg @ C, np.zeros((1, 1))]])
    rho = max(abs(np.linalg.eigvals(np.eye(5) + T * A_err)))
    rho_ctrl = max(abs(np.linalg.eigvals(np.eye(2) + T * (Ad - Bd @ K))))
    assert rho > 1.0
    assert rho_ctrl == pytest.approx(1.1045, abs=5e-4)
    assert "1.1045" in er.erratum("E5.5-17").summary


# -------------------------------------------------------------------------------- tables


@pytest.mark.parametrize("t", td.TABLES, ids=lambda t: t.id)
def test_tables_complete(t):
    assert t.cells and t.row_labels and t.col_labels and t.caption and t.reading and t.units
    assert len(t.cells) == len(t.row_labels)
    assert all(len(r) == len(t.col_labels) for r in t.cells)
    assert all(c.strip() for r in t.cells for c in r), "empty cell"
    assert len(set(t.row_names())) == len(t.row_names())
    assert len(set(t.col_names())) == len(t.col_names())
    assert t.values.shape == (len(t.row_labels), len(t.col_labels))
    for (i, j) in t.readings:
        assert 0 <= i < len(t.cells) and 0 <= j < len(t.col_labels)
        assert any(f"{t.cells[i][j]}" in u.what for u in t.uncertain), "reading not flagged"


def test_table_ids_unique_and_all_present():
    ids = [t.id for t in td.TABLES]
    assert ids == ["4-1", "4-2", "4-3", "4-4", "4-5", "4-6", "4-7", "5-1", "5-2", "5-3", "5-4"]


@pytest.mark.parametrize("tid", ["5-1", "5-2", "5-4"])
def test_word_length_tables_all_numeric(tid):
    t = td.table(tid)
    assert t.col_names() == ("Word length / 4 bits", "Word length / 8 bits",
                             "Word length / 12 bits", "Word length / 16 bits")
    assert t.row_names() == ("RMSE / δ-domain", "RMSE / q-domain")
    assert np.all(np.isfinite(t.values)) and np.all(t.values > 0)
    assert "RMSE" in t.reading and "floating" in t.reading


def test_table_5_1_erratum_backed_by_data():
    t = td.table("5-1")
    assert t.value("RMSE / q-domain", "Word length / 16 bits") < t.value(
        "RMSE / δ-domain", "Word length / 16 bits")
    assert er.erratum("E5.3-24").severity == "claim"


def test_table_4_1_average_detection_time_matches_text():
    t = td.table("4-1")
    times = [t.value(r, "Proposed MPC with FDI / FDI time") for r in t.row_names()]
    assert round(sum(times) / 3, 2) == 3.23


def test_table_4_2_average_dpp_matches_text():
    t = td.table("4-2")
    dpp = [t.value(r, "Proposed MPC with FDI / DPP") for r in t.row_names()]
    assert round(sum(dpp) / 3, 1) == 71.9
    assert t.value("Driver torque / 6 sint N.M", "Proposed MPC with FDI / SD") == 9.35e-4


def test_table_4_3_ranges_parse():
    t = td.table("4-3")
    c = t.cell("Driver torque / 6 sint N.M", "Proposed MPC with FDI / DPP")
    assert td.parse_cell(c) == (81.20, 86.58)
    assert math.isnan(t.value("Driver torque / 6 sint N.M", "Proposed MPC with FDI / DPP"))


def test_smpc_cpso_cross_table_equality():
    t44, t45, t47 = td.table("4-4"), td.table("4-5"), td.table("4-7")
    row = next(i for i, r in enumerate(t45.values) if tuple(r[:3]) == (20, 4, 10))
    assert t44.value("SMPC-CPSO / Mean", "D = 20") == t45.values[row, 4] == 0.0122
    assert t44.value("SMPC-CPSO / Std", "D = 20") == t45.values[row, 3] == 0.0441
    assert round(t45.values[row, 4], 3) == t47.value("MAE", "SMPC-CPSO")
    assert round(t45.values[row, 3], 3) == t47.value("SD", "SMPC-CPSO")


def test_table_5_3_ordering():
    t = td.table("5-3")
    for metric in ("MAE", "SD"):
        d, m, p = (t.values[t.row_names().index(f"{k} / {metric}")] for k in ("δ-MPC", "MPC",
                                                                              "PD"))
        assert np.all(d < m) and np.all(m < p)


def test_parse_cell():
    assert td.parse_cell("3.1s") == 3.1
    assert td.parse_cell("75.53%") == 75.53
    assert td.parse_cell("2.139e-4") == 2.139e-4
    assert td.parse_cell("√") is None and td.parse_cell("-") is None
    assert td.parse_cell("21.53% ~ 37.88%") == (21.53, 37.88)


# -------------------------------------------------------------------------------- settings


def test_settings_keys_and_key_values():
    keys = [s.key for s in td.SETTINGS]
    assert len(keys) == len(set(keys))
    s53, s54, s55 = td.settings("5.3"), td.settings("5.4"), td.settings("5.5")
    assert (s53.T[0], s53.Ny, s53.Nu, s53.lam, s53.u_max, s53.du_max) == (0.01, 20, 4, 1.0,
                                                                           2.5, 0.2)
    assert s53.theta == -1.1 and s53.eps["eps3"] == -100.0 and s53.V_x == 20.0
    assert (s54.Ny, s54.Nu, s54.duration, s54.V_x) == (20, 4, 10.0, 20.0)
    assert s55.V_x == 12.0
    rob = td.settings("5.5-robustness")
    assert (rob.Ny, rob.Nu) == (6, 2)
    assert rob.other["parameter_variation_A"] == (0.05, 0.15, 0.25)
    for s in td.SETTINGS:
        for fid in s.fault_ids:
            assert any(f.id == fid and f.section == s.key.split("-")[0]
                       or f.id == fid and f.section == s.key for f in td.FAULTS), (s.key, fid)


# -------------------------------------------------------------------------------- faults


def test_fault_sets_per_section():
    assert [f.id for f in td.faults("5.3")] == ["f1", "f2", "f3"]
    assert [f.id for f in td.faults("5.4")] == ["f1", "f2", "f3", "f4", "f5"]
    assert [f.id for f in td.faults("5.5")] == ["f1", "f2", "f3", "f4", "f5"]
    assert [f.id for f in td.faults("4.3")] == ["sc1", "sc2", "sc3"]
    with pytest.raises(KeyError):
        td.faults("9.9")
    keys = [(f.section, f.id) for f in td.FAULTS]
    assert len(keys) == len(set(keys))


REQUIRED_PARAMS = {
    "window": {"amplitude", "t_start", "t_end"},
    "step_sine": {"offset", "amplitude", "omega", "t_start"},
    "pulses": {"amplitude", "times"},
    "loe_ramp": {"rate"},
    "effectiveness": {"otherwise"},
}


@pytest.mark.parametrize("f", td.FAULTS, ids=lambda f: f"{f.section}-{f.id}")
def test_fault_params_consistent_with_formula(f):
    assert f.kind in td.FAULT_KINDS
    assert REQUIRED_PARAMS[f.kind] <= set(f.params)
    assert f.additive == (f.kind != "effectiveness")
    # every number of the structured reading appears in the printed formula
    nums = re.findall(r"\d+(?:\.\d+)?", f.formula)
    for k in ("amplitude", "offset", "rate", "t_start", "t_end"):
        v = f.params.get(k)
        if v:
            assert any(float(x) == v for x in nums), (k, v, f.formula)
    if f.kind == "pulses":
        assert all(any(float(x) == t for x in nums) for t in f.params["times"])


def test_loe_ramp_leaves_20_percent_at_10s():
    for f in td.FAULTS:
        if f.kind == "loe_ramp":
            assert 1 - f.params["rate"] * 10.0 == pytest.approx(0.2)


def test_disturbances_present():
    ids = {(d.section, d.id) for d in td.DISTURBANCES}
    assert {("5.4", "w1"), ("5.4", "w2"), ("5.5-robustness", "V"),
            ("5.5-robustness", "dA")} <= ids
    assert td.IDENTIFIED_PLANT["J"][0] == 2.55 and td.IDENTIFIED_PLANT["H"][0] == 86.0


# -------------------------------------------------------------------------------- errata


def test_errata_ids_unique_and_fields_nonempty():
    ids = [e.id for e in er.ERRATA]
    assert len(ids) == len(set(ids))
    for e in er.ERRATA:
        for name in ("id", "chapter", "equation", "summary", "evidence", "our_handling",
                     "severity"):
            assert getattr(e, name).strip(), (e.id, name)
        assert e.severity in er.SEVERITIES, e.id
        assert e.chapter in er.CHAPTERS, e.id
        assert re.fullmatch(r"E[\d.-]+-\d{2}", e.id), e.id
        assert "spec" in e.evidence, e.id


def test_errata_cover_structural_facts():
    blocking = {e.equation for e in er.ERRATA if e.severity == "blocking"}
    text = " ".join(blocking)
    for needle in ("(5-76)", "(5-96)", "(4-42)", "(5-36)", "(5-129)"):
        assert needle in text, needle
    summaries = " ".join(e.summary for e in er.ERRATA)
    for needle in ("best case", "Bilinear", "6-state model is never given", "16 bits",
                   "singular", "Ω(3,3)", "exactly 0"):
        assert needle in summaries, needle


def test_errata_doc_up_to_date():
    doc = REPO / "docs" / "errata.md"
    assert doc.read_text(encoding="utf-8") == er.errata_markdown(), (
        "docs/errata.md is stale: run `python -m sbw_design.thesis.errata docs/errata.md`")


def test_errata_markdown_lists_every_erratum():
    md = er.errata_markdown()
    for e in er.ERRATA:
        assert f"### {e.id}\n" in md
    assert f"{len(er.ERRATA)} inconsistencies" in md


def test_assumptions_doc_exists_and_points_to_sources():
    doc = (REPO / "docs" / "assumptions.md").read_text(encoding="utf-8")
    for needle in ("sbw6", "steering ratio", "Coulomb", "docs/simulation.md", "word length",
                   "plant.py"):
        assert needle in doc, needle
