"""Consistency checks of the thesis reference data (sbw_design/thesis/data/*.toml).

Everything here reads only the repository: the data's internal consistency (shapes, complete
tables, numeric cells, cross references), facts the data backs (the errata that cite a table,
a separately computed δ-stability check of the Theorem 5.3 gains with scipy's expm, not
sbw_design.model.delta), the simulator's catalogue against the data it is built from, and the
generated pages against their generator.
"""

from __future__ import annotations

import functools
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from sbw_design.thesis import load as th
from sbw_design.thesis import render

REPO = Path(__file__).resolve().parents[3]
DATA = REPO / "sbw_design" / "thesis" / "data"


def _sourced_items():
    yield from th.all_reported_gains()
    yield from th.all_tables()
    yield from th.all_settings()
    for sec in th.fault_sections():
        yield from th.faults(sec)
    yield from th.disturbances()
    yield from th.metrics()


# -------------------------------------------------------------------------------- files


def test_every_data_file_is_loaded_and_valid():
    assert sorted(p.name for p in DATA.glob("*.toml")) == sorted(th.DATA_FILES)
    th.load_all()


@pytest.mark.parametrize("item", list(_sourced_items()), ids=lambda x: type(x).__name__)
def test_every_item_cites_the_thesis(item):
    src = item.source
    assert src.startswith("thesis "), src
    assert re.search(r"§\d|\(\d-\d+\)|\bline|Table \d|Fig \d", src), src
    for a, b in re.findall(r"(\d{3,4})-(\d{3,4})", src):
        assert int(a) <= int(b), f"bad line range {a}-{b} in {src!r}"


_FORBIDDEN = re.compile(r"\.\./shared|\bspec/|\bspec\b|\bissues? #?\d+|#\d+\b|\btracker\b",
                        re.IGNORECASE)


@pytest.mark.parametrize("path", [*sorted(DATA.glob("*.toml")), REPO / "docs" / "errata.md",
                                  REPO / "docs" / "assumptions.md"], ids=lambda p: p.name)
def test_product_text_stands_alone(path):
    """No data file or generated page points outside the product: the thesis itself is the
    only source cited."""
    text = path.read_text(encoding="utf-8")
    hits = [m.group(0) for m in _FORBIDDEN.finditer(text)]
    assert not hits, f"{path.name} mentions {hits[:5]}"


@pytest.mark.parametrize("name, old, new, loader, message", [
    ("tables.toml", 'units = "rad (not printed)"', 'unit = "rad (not printed)"',
     "all_tables", "unknown key 'unit'"),
    ("tables.toml", '"0.0015"', '"0.OO15"', "all_tables", "not a number"),
    ("tables.toml", '["0.0015", "0.0030", "0.0045"]', '["0.0015", "0.0030"]', "all_tables",
     "rows of 3 cells"),
    ("reported_gains.toml", "L = [[0.6469], [0.9184]]", "L = [[0.6469, 0.9184]]",
     "all_reported_gains", "shape must be (2, 1)"),
    ("faults.toml", 'flags = ["pulse-width"]', 'flags = ["pulse-widht"]', "fault_sections",
     "no flag 'pulse-widht'"),
    ("errata.toml", 'severity = "blocking"', 'severity = "blocker"', "errata",
     "unknown severity"),
    ("errata.toml", 'handling = "@qp"', 'handling = "@qpp"', "errata", "no phrase 'qpp'"),
    ("settings.toml", "V_x = 12.0", "Vx = 12.0", "all_settings", "unknown key 'Vx'"),
    ("tables.toml", '"3.1s"', '"3.1 sec"', "all_tables", "is not a number"),
    ("tables.toml", 'what = "row 6 sint, FDI SD printed \'9.35e4\'"', 'what = "row 6, SD"',
     "all_tables", "not flagged"),
])
def test_a_typo_in_a_data_file_fails_on_load(monkeypatch, name, old, new, loader, message):
    from sbw_design.thesis import _schema

    text = (DATA / name).read_text(encoding="utf-8")
    assert old in text
    parsed = tomllib.loads(text.replace(old, new, 1))
    real = _schema.read_data
    monkeypatch.setattr(_schema, "read_data", functools.cache(
        lambda n: parsed if n == name else real(n)))
    th.clear_cache()
    try:
        with pytest.raises(th.ThesisDataError, match=re.escape(message)):
            getattr(th, loader)()
    finally:
        monkeypatch.undo()
        th.clear_cache()


def test_data_is_read_through_the_package_resources():
    """importlib.resources, so a wheel (no source tree) has the data."""
    from sbw_design.thesis import _schema

    assert "resources.files" in Path(_schema.__file__).read_text(encoding="utf-8")
    assert "Path(__file__)" not in Path(_schema.__file__).read_text(encoding="utf-8")


# -------------------------------------------------------------------------------- gains


def test_gain_names_and_counts():
    gains = th.all_reported_gains()
    assert {(g.theorem, g.T) for g in gains} == {
        ("5.1", 0.01), ("5.2", 0.01), ("5.2", 0.001), ("5.2", 0.1), ("5.3", 0.01)}
    for g in gains:
        assert tuple(g.gains) == th.GAIN_NAMES[g.theorem]


@pytest.mark.parametrize("g", th.all_reported_gains(), ids=lambda g: f"thm{g.theorem}-T{g.T}")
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


def test_reported_gains_lookup_and_design_params():
    assert th.reported_gains("5.2", 0.001).gains["G"][0, 0] == -56.3453
    assert th.reported_gains("5.1", 0.01).design_params["eps3"] == -100.0
    assert th.reported_gains("5.1", 0.01).gains["theta"][0, 0] == -1.1
    with pytest.raises(KeyError):
        th.reported_gains("5.2", 0.05)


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
    g = th.reported_gains("5.3", T).gains
    K, L, Hg = g["K"], g["L"], g["H"]
    A_err = np.block([[Ad - Bd @ K, -Bd @ K, -Bd],
                      [np.zeros((2, 2)), Ad - L @ C, Bd],
                      [np.zeros((1, 2)), -Hg @ C, np.zeros((1, 1))]])
    rho = max(abs(np.linalg.eigvals(np.eye(5) + T * A_err)))
    rho_ctrl = max(abs(np.linalg.eigvals(np.eye(2) + T * (Ad - Bd @ K))))
    assert rho > 1.0
    assert rho_ctrl == pytest.approx(1.1045, abs=5e-4)
    assert "1.1045" in th.erratum("E5.5-17").summary
    assert "1.1045" in th.reported_gains("5.3", T).note


# -------------------------------------------------------------------------------- tables


@pytest.mark.parametrize("t", th.all_tables(), ids=lambda t: t.id)
def test_tables_complete(t):
    assert t.cells and t.row_labels and t.col_labels and t.caption and t.reading and t.units
    assert len(t.cells) == len(t.row_labels)
    assert all(len(r) == len(t.col_labels) for r in t.cells)
    assert len(set(t.row_names())) == len(t.row_names())
    assert len(set(t.col_names())) == len(t.col_names())
    assert t.values.shape == (len(t.row_labels), len(t.col_labels))
    assert not t.values.flags.writeable
    for i, row in enumerate(t.cells):
        for j, c in enumerate(row):
            v = th.parse_cell(c)
            if (i, j) in t.readings:  # a corrupt printed cell: its reading, flagged
                assert t.values[i, j] == t.readings[(i, j)]
                assert any(c in u.what for u in t.uncertain)
            elif isinstance(v, float):
                assert t.values[i, j] == v
            else:  # a symbol or a range
                assert math.isnan(t.values[i, j]) and (v is None or len(v) == 2)
    if t.id.startswith("5-"):
        assert np.all(np.isfinite(t.values))


def test_table_ids():
    assert [t.id for t in th.all_tables()] == ["4-1", "4-2", "4-3", "4-4", "4-5", "4-6", "4-7",
                                               "5-1", "5-2", "5-3", "5-4"]
    with pytest.raises(KeyError):
        th.table("4-8")


def test_parse_cell():
    assert th.parse_cell("3.1s") == 3.1
    assert th.parse_cell("75.53%") == 75.53
    assert th.parse_cell("2.139e-4") == 2.139e-4
    assert th.parse_cell("√") is None and th.parse_cell("-") is None
    assert th.parse_cell("21.53% ~ 37.88%") == (21.53, 37.88)
    with pytest.raises(ValueError):
        th.parse_cell("0.O5")


def test_table_4_1_average_detection_time_matches_text():
    t = th.table("4-1")
    times = [t.value(r, "Proposed MPC with FDI / FDI time") for r in t.row_names()]
    assert round(sum(times) / 3, 2) == 3.23


def test_table_4_2_average_dpp_matches_text():
    t = th.table("4-2")
    dpp = [t.value(r, "Proposed MPC with FDI / DPP") for r in t.row_names()]
    assert round(sum(dpp) / 3, 1) == 71.9
    assert t.value("Driver torque / 6 sint N.M", "Proposed MPC with FDI / SD") == 9.35e-4


def test_table_4_3_ranges_and_the_text_claim_erratum():
    """E4-18: the text's 77.60-83.95 % is not the table's range."""
    t = th.table("4-3")
    ranges = [th.parse_cell(t.cell(r, "Proposed MPC with FDI / DPP")) for r in t.row_names()]
    assert ranges[0] == (81.20, 86.58)
    assert min(lo for lo, _ in ranges) == 73.69 and max(hi for _, hi in ranges) == 86.58
    assert math.isnan(t.value("Driver torque / 6 sint N.M", "Proposed MPC with FDI / DPP"))


def test_smpc_cpso_cross_table_equality():
    t44, t45, t47 = th.table("4-4"), th.table("4-5"), th.table("4-7")
    row = next(i for i, r in enumerate(t45.values) if tuple(r[:3]) == (20, 4, 10))
    assert t44.value("SMPC-CPSO / Mean", "D = 20") == t45.values[row, 4] == 0.0122
    assert t44.value("SMPC-CPSO / Std", "D = 20") == t45.values[row, 3] == 0.0441
    assert round(t45.values[row, 4], 3) == t47.value("MAE", "SMPC-CPSO")
    assert round(t45.values[row, 3], 3) == t47.value("SD", "SMPC-CPSO")


@pytest.mark.parametrize("tid", ["5-1", "5-2", "5-4"])
def test_word_length_tables(tid):
    t = th.table(tid)
    assert t.col_names() == ("Word length / 4 bits", "Word length / 8 bits",
                             "Word length / 12 bits", "Word length / 16 bits")
    assert t.row_names() == ("RMSE / δ-domain", "RMSE / q-domain")
    assert np.all(t.values > 0)
    assert "RMSE" in t.reading and "floating" in t.reading


def test_table_5_1_erratum_backed_by_data():
    t = th.table("5-1")
    assert t.value("RMSE / q-domain", "Word length / 16 bits") < t.value(
        "RMSE / δ-domain", "Word length / 16 bits")
    assert th.erratum("E5.3-24").severity == "claim"


def test_table_5_2_erratum_backed_by_data():
    """E5.4-18: neither row is monotone in word length."""
    t = th.table("5-2")
    for row in t.values:
        assert np.any(np.diff(row) > 0)


def test_table_5_3_ordering():
    t = th.table("5-3")
    for metric in ("MAE", "SD"):
        d, m, p = (t.values[t.row_names().index(f"{k} / {metric}")] for k in ("δ-MPC", "MPC",
                                                                              "PD"))
        assert np.all(d < m) and np.all(m < p)
    assert t.col_names() == ("5%", "15%", "25%")


# -------------------------------------------------------------------------------- settings


def test_settings_keys_and_key_values():
    keys = [s.key for s in th.all_settings()]
    assert keys == ["4.3", "4.4", "5.3", "5.4", "5.5"]
    s53, s54, s55 = th.settings("5.3"), th.settings("5.4"), th.settings("5.5")
    assert (s53.T[0], s53.Ny, s53.Nu, s53.lam, s53.u_max, s53.du_max) == (0.01, 20, 4, 1.0,
                                                                           2.5, 0.2)
    assert s53.V_x == 20.0 and s53.pd_gains == {"k_p": 3.6, "k_d": 1.5}
    assert (s54.Ny, s54.Nu, s54.duration, s54.V_x) == (20, 4, 10.0, 20.0)
    assert s55.V_x == 12.0 and th.settings("4.3").duration is None
    assert "duration" in th.settings("4.3").not_given


def test_every_fault_section_has_settings_the_simulator_needs():
    for sec in th.fault_sections():
        assert th.settings(sec).V_x is not None


# -------------------------------------------------------------------------------- faults


def test_fault_sets_per_section():
    names = {sec: [f.name for f in th.faults(sec)] for sec in th.fault_sections()}
    assert names == {"4.3": ["f1", "f2", "f3"], "4.4": ["f1", "f2"],
                     "5.3": ["f1", "f2", "f3"], "5.4": ["f1", "f2", "f3", "f4", "f4-step", "f5"],
                     "5.5": ["f1", "f2", "f3", "f4", "f5", "table5-3"]}
    with pytest.raises(KeyError):
        th.faults("9.9")
    alt = th.faults("5.4")[4]
    assert alt.reading_of == "f4" and alt.formula == th.faults("5.4")[3].formula


def _numbers(text: str) -> set[float]:
    """Every number in a printed formula, and every percentage as a fraction."""
    out = {float(x) for x in re.findall(r"\d+(?:\.\d+)?", text)}
    return out | {float(x) / 100 for x in re.findall(r"(\d+(?:\.\d+)?)\s*%", text)}


def _all_faults():
    return [f for sec in th.fault_sections() for f in th.faults(sec)]


@pytest.mark.parametrize("f", _all_faults(), ids=lambda f: f"{f.section}-{f.name}")
def test_fault_terms_agree_with_the_printed_formula(f):
    """Every number of the reading appears in the formula as printed (the Case II sine, a
    flagged re-reading of a garbled formula, only by its interval)."""
    nums = _numbers(f.formula)
    for t in f.additive:
        for k in ("amplitude", "offset", "start", "end"):
            if t.get(k):
                assert abs(t[k]) in nums, (k, t[k], f.formula)
        assert all(x in nums for x in t.get("times", ()))
    for t in f.effectiveness:
        for k in ("start", "end"):
            if t.get(k):
                assert t[k] in nums, (k, t[k], f.formula)
        if t["shape"] in ("step", "ramp"):
            assert round(1 + t["amplitude"], 12) in nums, (t, f.formula)
        if t["shape"] == "linear":
            assert -t["slope"] in nums
            assert 1 + t["slope"] * 10.0 == pytest.approx(0.2)  # "20 % at t = 10 s"
    if f.effectiveness and any(t["shape"] == "sine" for t in f.effectiveness):
        assert f.uncertain, "a re-read formula must carry its flag"


def test_simulator_catalogue_is_the_data():
    from sbw_design.sim import faults as sim

    assert sim.SECTIONS == th.fault_sections()
    for sec in th.fault_sections():
        assert list(sim.CATALOGUE[sec]) == ["none", *(f.name for f in th.faults(sec))]
        for f in th.faults(sec):
            got = sim.CATALOGUE[sec][f.name]
            assert (got.description, got.source) == (f.description, f.source)
            for part in ("additive", "effectiveness"):
                terms, data = getattr(got, part), getattr(f, part)
                assert len(terms) == len(data)
                for term, d in zip(terms, data, strict=True):
                    assert all(getattr(term, k) == v for k, v in d.items()), (term, d)
        assert sim.scenario("none", sec).V == th.settings(sec).V_x


def test_disturbances():
    ds = {d.name: d for d in th.disturbances()}
    assert list(ds) == ["w1", "w2", "w1+w2", "v"]
    assert ds["w1+w2"].combine == ("w1", "w2")
    for d in ds.values():
        for t in d.terms:
            nums = _numbers(d.formula)
            assert all(t[k] in nums for k in ("amplitude", "start", "omega") if t.get(k, 1) != 1)
    assert any("ones(6,1)" in u.what for u in ds["v"].uncertain)


def test_metrics():
    names = [m.name for m in th.metrics()]
    assert names[:3] == ["MAE", "SD (population)", "SD (sample)"]


# -------------------------------------------------------------------------------- errata


def test_errata_fields():
    errs = th.errata()
    assert len({e.id for e in errs}) == len(errs) == 102
    for e in errs:
        for name in ("id", "chapter", "equation", "summary", "evidence", "handling",
                     "severity"):
            assert getattr(e, name).strip(), (e.id, name)
        assert e.severity in th.severities() and e.chapter in th.chapters(), e.id
        assert re.fullmatch(r"E[\d.-]+-\d{2}", e.id), e.id
        assert re.search(r"\bline|\(\d-\d+\)|Table|Fig|§|Theorem|Lemma|Algorithm",
                         e.evidence), (e.id, e.evidence)
        assert "@" not in e.handling, e.id


def test_errata_cover_structural_facts():
    errs = th.errata()
    text = " ".join(e.equation for e in errs if e.severity == "blocking")
    for needle in ("(5-76)", "(5-96)", "(4-42)", "(5-36)", "(5-129)"):
        assert needle in text, needle
    summaries = " ".join(e.summary for e in errs)
    for needle in ("best case", "Bilinear", "6-state model is never given", "16 bits",
                   "singular", "Ω(3,3)", "exactly 0"):
        assert needle in summaries, needle
    assert "InfeasibleByConstruction" in th.erratum("E5.4-01").handling


# -------------------------------------------------------------------------------- pages


def test_generated_pages_are_current():
    stale = render.render(REPO / "docs", check=True)
    assert not stale, (f"{[p.name for p in stale]} stale: run "
                       "`python -m sbw_design.thesis.render docs/`")


def test_errata_markdown_lists_every_erratum():
    md = render.errata_markdown()
    for e in th.errata():
        assert f"### {e.id}\n" in md
        assert f"](#{e.id.lower().replace('.', '')})" in md
    assert f"{len(th.errata())} inconsistencies" in md


def test_assumptions_markdown_has_every_row_and_the_metric_definitions():
    md = render.assumptions_markdown()
    for needle in ("sbw6", "steering ratio", "Coulomb", "docs/simulation.md", "word length",
                   "model/plant.py", "(5-132)"):
        assert needle in md, needle
    for sec in th.assumptions().sections:
        assert f"## {sec.title}\n" in md
        for row in sec.rows:
            assert row[0].replace("|", "\\|") in md
    assert all(m.formula.replace("|", "\\|") in md for m in th.metrics())


def test_report_reads_assumptions_from_the_data():
    from sbw_design.report.sections import assumption_tables

    tables = assumption_tables()
    assert [h for h, _, _ in tables] == [s.title for s in th.assumptions().sections]
    assert sum(len(rows) for _, _, rows in tables) > 50
    assert not any("pending" in r[-1].lower() for _, _, rows in tables for r in rows)


def test_render_main_check_and_write(tmp_path, capsys):
    assert render.main(["--check", str(tmp_path)]) == 1
    assert "stale:" in capsys.readouterr().out
    assert render.main([str(tmp_path)]) == 0
    assert render.main(["--check", str(tmp_path)]) == 0
    assert (tmp_path / "errata.md").read_text(encoding="utf-8") == render.errata_markdown()


def test_data_files_are_package_data():
    """pyproject ships data/*.toml with sbw_design.thesis, so a non-editable install has them."""
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    assert "data/*.toml" in cfg["tool"]["setuptools"]["package-data"]["sbw_design.thesis"]
