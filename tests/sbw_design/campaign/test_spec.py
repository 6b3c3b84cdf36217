"""Campaign spec: every bad key or value is refused naming it (and the nearest valid key)."""

from __future__ import annotations

import pytest

from sbw_design.campaign.case import enumerate_cases
from sbw_design.campaign.spec import CASE_KEYS, nearest, read_spec, spec_from_dict
from sbw_design.errors import InputError

BASE = {"name": "t", "duration": 1.0, "seeds": 2,
        "grid": {"controller": ["delta-mpc", "pd"], "T": [0.01, 0.005]}}


def spec(**over):
    d = {**BASE, **over}
    return spec_from_dict({k: v for k, v in d.items() if v is not None})


def refused(field: str, **over) -> str:
    with pytest.raises(InputError) as ei:
        spec(**over)
    assert ei.value.field == field, str(ei.value)
    return ei.value.problem


def test_grid_expands_to_every_combination_times_seeds():
    s = spec()
    assert s.n_points == 4
    cases = enumerate_cases(s)
    assert len(cases) == 8
    assert {(c.controller, c.T, c.seed) for c in cases} == {
        (c, T, k) for c in ("delta-mpc", "pd") for T in (0.01, 0.005) for k in (0, 1)}
    assert len({c.case_id for c in cases}) == 8


def test_defaults_fill_every_case_key():
    c = enumerate_cases(spec())[0]
    assert (c.plant, c.scenario, c.section, c.scheme, c.Ny, c.Nu) == ("sbw2", "f1", "5.4",
                                                                      "5.4", 20, 4)
    assert c.bits is None and c.engine == "python" and c.qp == "daqp"


def test_auto_qp_is_exact_in_the_kernel_and_fixed_iteration_for_fixed_point():
    assert enumerate_cases(spec(engine="c"))[0].qp == "exact"
    assert enumerate_cases(spec(bits=16))[0].qp == "fgm"
    assert enumerate_cases(spec(engine="c", qp="fgm"))[0].qp == "fgm"


@pytest.mark.parametrize(("where", "typo", "best"), [
    ("top", "seed", "seeds"), ("top", "durration", "duration"), ("grid", "controler",
                                                                 "controller"),
    ("grid", "ny", "Ny"), ("uncertainty", "noise", "noise_sd")])
def test_unknown_key_names_it_and_the_nearest_spelling(where, typo, best):
    if where == "top":
        problem = refused(typo, **{typo: 1})
    elif where == "grid":
        problem = refused(f"grid.{typo}", grid={**BASE["grid"], typo: [1]})
    else:
        problem = refused(f"uncertainty.{typo}", uncertainty={typo: 0.1})
    assert "unknown key" in problem and repr(best) in problem


def test_nearest_is_none_for_nonsense():
    assert nearest("zzzzzz", CASE_KEYS) is None


@pytest.mark.parametrize(("over", "field"), [
    ({"grid": {}}, "grid"),
    ({"grid": None}, "grid"),
    ({"grid": {"T": []}}, "grid.T"),
    ({"grid": {"T": 0.01}}, "grid.T"),
    ({"grid": {"controller": ["delta-mpc", "lqr"]}}, "grid.controller"),
    ({"grid": {"bits": [16, 1]}}, "grid.bits"),
    ({"grid": {"bits": [65]}}, "grid.bits"),
    ({"grid": {"bits": ["16"]}}, "grid.bits"),
    ({"grid": {"T": [0.01, 0.01]}}, "grid.T"),
    ({"grid": {"T": [0.003]}}, "grid.T"),
    ({"grid": {"scenario": ["f9"]}}, "grid.scenario"),
    ({"grid": {"section": ["6.1"]}}, "grid.section"),
    ({"grid": {"plant": ["sbw9"]}}, "grid.plant"),
    ({"grid": {"plant": ["missing.toml"]}}, "grid.plant"),
    ({"grid": {"Nu": [30]}}, "grid.Nu"),
    ({"grid": {"engine": ["gpu"]}}, "grid.engine"),
    ({"grid": {"T": [0.01]}, "T": 0.01}, "grid.T"),
    ({"grid": {"bits": [16]}, "engine": "c"}, "grid.bits"),
    ({"grid": {"engine": ["c"]}, "qp": "daqp"}, "qp"),
    ({"grid": {"bits": [16]}, "qp": "exact"}, "qp"),
    ({"grid": {"qp": ["osqp"]}}, "grid.qp"),
    ({"seeds": 0}, "seeds"),
    ({"seeds": 1.5}, "seeds"),
    ({"name": ""}, "name"),
    ({"duration": -1.0}, "duration"),
    ({"uncertainty": {"a_variation": 1.0}}, "uncertainty.a_variation"),
    ({"uncertainty": {"distribution": "cauchy"}}, "uncertainty.distribution"),
    ({"uncertainty": {"distribution": "normal", "b_variation": 0.4}}, "uncertainty.b_variation"),
    ({"uncertainty": {"noise_sd": -1e-3}}, "uncertainty.noise_sd"),
])
def test_bad_values_name_their_key(over, field):
    refused(field, **over)


def test_name_is_required():
    with pytest.raises(InputError) as ei:
        spec_from_dict({"grid": {"T": [0.01]}})
    assert ei.value.field == "name"


def test_sections_and_schemes_may_be_written_as_numbers():
    s = spec(grid={"section": [5.3, 5.4]}, scheme=5.3)
    assert [c.section for c in enumerate_cases(s)][::2] == ["5.3", "5.4"]
    assert enumerate_cases(s)[0].scheme == "5.3"


def test_plant_file_relative_to_the_spec_and_named_by_its_hash(tmp_path):
    src = tmp_path / "p.toml"
    src.write_text('name = "mine"\nfriction = 2.8\n[continuous]\n'
                   'A = [[-5.0, 0.0], [1.0, 0.0]]\nB = [[33.7], [0.0]]\nC = [[0.0, 1.0]]\n'
                   'Bt = [[-0.39], [0.0]]\n')
    (tmp_path / "s.toml").write_text('name = "f"\nseeds = 1\n[grid]\nplant = ["p.toml"]\n')
    a = enumerate_cases(read_spec(tmp_path / "s.toml"))[0]
    assert a.plant == "p.toml" and a.plant_ref.startswith("toml:")
    moved = tmp_path / "sub"
    moved.mkdir()
    src.rename(moved / "p.toml")
    (moved / "s.toml").write_text('name = "f"\nseeds = 1\n[grid]\nplant = ["p.toml"]\n')
    b = enumerate_cases(read_spec(moved / "s.toml"))[0]
    assert b.case_id == a.case_id  # moving the file keeps the id
    (moved / "p.toml").write_text((moved / "p.toml").read_text().replace("2.8", "3.0"))
    assert enumerate_cases(read_spec(moved / "s.toml"))[0].case_id != a.case_id
