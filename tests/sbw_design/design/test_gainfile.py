"""Gain-file schema v1: round trip, validation, atomic writes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sbw_design.design.gainfile import SCHEMA, GainFile, read_gainfile, write_gainfile
from sbw_design.errors import GainFileError
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin


def _gf() -> GainFile:
    p = builtin("sbw2")
    d = c2delta(p, 0.01)
    return GainFile(theorem="5.1", form="repaired", T=0.01, plant_name="sbw2",
                    continuous={"A": p.A, "B": p.B, "C": p.C, "E": p.E},
                    delta={"A": d.A, "B": d.B, "C": d.C, "E": d.E},
                    gains={"L": np.array([[1.0], [2.0]]), "Gamma": np.array([[0.5]]),
                           "theta": np.array([[-1.0]])},
                    certificate={"holds": True}, provenance={"solver": "CLARABEL"})


def test_round_trip(tmp_path) -> None:
    f = tmp_path / "g.json"
    write_gainfile(f, _gf())
    data = json.loads(f.read_text())
    assert data["schema"] == SCHEMA and data["gains"]["L"] == [[1.0], [2.0]]
    assert "created" in data["provenance"] and "tool_version" in data["provenance"]
    g = read_gainfile(f)
    np.testing.assert_array_equal(g.gains["L"], [[1.0], [2.0]])
    assert g.T == 0.01 and g.plant_name == "sbw2"
    assert list(tmp_path.iterdir()) == [f]  # no temp files left behind


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.update(schema="v0"), "schema"),
        (lambda d: d.pop("gains"), "gains"),
        (lambda d: d.update(T=-1), "T"),
        (lambda d: d["gains"].update(L=[[1.0], ["x"]]), "gains.L"),
        (lambda d: d["plant"]["delta"].update(B=[[1.0]]), "plant.delta.B"),
        (lambda d: d["plant"]["continuous"].pop("A"), "plant.continuous.A"),
        (lambda d: d.update(theorem="9.9"), "theorem"),
    ],
)
def test_validation(tmp_path, edit, field: str) -> None:
    f = tmp_path / "g.json"
    write_gainfile(f, _gf())
    data = json.loads(f.read_text())
    edit(data)
    f.write_text(json.dumps(data))
    with pytest.raises(GainFileError) as exc:
        read_gainfile(f)
    assert field in str(exc.value)


def test_nonfinite_gain_rejected(tmp_path) -> None:
    f = tmp_path / "g.json"
    write_gainfile(f, _gf())
    text = f.read_text().replace("2.0", "NaN", 1)
    f.write_text(text)
    with pytest.raises(GainFileError, match="non-finite|gains"):
        read_gainfile(f)


def test_failed_write_leaves_nothing(tmp_path) -> None:
    bad = GainFile(**{**_gf().__dict__, "gains": {"L": np.array([[np.nan]])}})
    with pytest.raises(GainFileError):
        write_gainfile(tmp_path / "g.json", bad)
    assert list(tmp_path.iterdir()) == []
