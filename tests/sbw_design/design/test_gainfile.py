"""Gain-file schema v2: round trip, digest, strict validation, v1 conversion, atomic writes."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from sbw_design.design.gainfile import (
    SCHEMA,
    canonical,
    digest_of,
    load_gainfile,
    read_gainfile,
    write_gainfile,
)
from sbw_design.design.verify import verify_gainfile
from sbw_design.errors import GainFileError, VerificationFailed
from sbw_design.model.plant import builtin, first_difference


def test_round_trip(valid_files, tmp_path) -> None:
    data = json.loads(valid_files["5.1"].read_text())
    assert data["schema"] == SCHEMA and set(data["gains"]) == {"L", "Gamma", "theta"}
    assert data["digest"] == digest_of(data)
    g = read_gainfile(valid_files["5.1"])
    assert first_difference(g.plant, builtin("sbw2")) is None  # the whole plant is stored
    assert g.T == pytest.approx(0.01, rel=1e-15) and g.design["theta"] == pytest.approx(-1.1)
    again = write_gainfile(tmp_path / "again.json", g)
    assert verify_gainfile(read_gainfile(again)).holds


def test_canonical_is_order_and_whitespace_free() -> None:
    a = {"b": [1.0, 0.1], "a": {"y": 2, "x": -0.0}}
    assert canonical(a) == canonical(json.loads(json.dumps(a, indent=3)))
    assert canonical(a) == '{"a":{"x":-0.0,"y":2},"b":[1.0,0.1]}'


def _edited(src, tmp_path, edit, *, redigest: bool = True):
    data = json.loads(src.read_text())
    edit(data)
    if redigest:
        data["digest"] = digest_of(data)
    f = tmp_path / "e.json"
    f.write_text(json.dumps(data))
    return f


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.update(schema="v0"), "schema"),
        (lambda d: d.pop("gains"), "gains"),
        (lambda d: d.update(T=-1), "T"),
        (lambda d: d.update(T=True), "T"),
        (lambda d: d["gains"].update(L=[[1.0], ["x"]]), "gains.L"),
        (lambda d: d["gains"].update(L=[[True], [1.0]]), "gains.L[0][0]"),
        (lambda d: d["plant"]["continuous"].pop("A"), "plant.continuous.A"),
        (lambda d: d["plant"].update(fricton=1.0), "plant.fricton"),
        (lambda d: d["plant"].update(name=None), "name"),
        (lambda d: d.update(theorem="9.9"), "theorem"),
        (lambda d: d["design"].update(decayy=1.0), "design.decayy"),
    ],
)
def test_validation(valid_files, tmp_path, edit, field: str) -> None:
    with pytest.raises(GainFileError) as exc:
        read_gainfile(_edited(valid_files["5.1"], tmp_path, edit))
    assert field in str(exc.value)


def test_stored_delta_model_checked(valid_files, tmp_path) -> None:
    gf = read_gainfile(_edited(valid_files["5.1"], tmp_path, lambda d: d["delta"].update(
        B=[[1.0]])))
    v = verify_gainfile(gf)
    assert not v.holds and any("delta.B" in r for r in v.reasons)


def test_unknown_key_suggests_the_spelling(valid_files, tmp_path) -> None:
    with pytest.raises(GainFileError, match="did you mean 'friction'"):
        read_gainfile(_edited(valid_files["5.2"], tmp_path,
                              lambda d: d["plant"].update(fricton=1.0)))


def test_nan_literal_and_duplicate_keys_rejected(valid_files, tmp_path) -> None:
    text = valid_files["5.1"].read_text()
    f = tmp_path / "n.json"
    f.write_text(text.replace('"T": 0.01', '"T": NaN'))
    with pytest.raises(GainFileError, match="not valid JSON"):
        read_gainfile(f)
    f.write_text(text.replace('"T": 0.01', '"T": 0.01, "T": 0.02'))
    with pytest.raises(GainFileError, match="duplicate key"):
        read_gainfile(f)


def test_stale_digest_names_the_field(valid_files, tmp_path) -> None:
    f = _edited(valid_files["5.3"], tmp_path, lambda d: d["gains"]["H"][0].__setitem__(0, 1.0),
                redigest=False)
    with pytest.raises(VerificationFailed, match="field gains differs from its digest"):
        read_gainfile(f)
    gf, _ = load_gainfile(f, digest=False)  # certify reads it anyway
    assert gf.gains["H"][0, 0] == 1.0


def test_v1_file_converted_and_reverified(valid_files, tmp_path) -> None:
    data = json.loads(valid_files["5.2"].read_text())
    v1 = {"schema": "sbw-design/gains/v1", "theorem": "5.2", "form": "repaired", "T": 0.01,
          "plant": {"name": "sbw2", "continuous": {k: data["plant"]["continuous"][k]
                                                   for k in "ABCE"},
                    "delta": {k: data["delta"][k] for k in "ABCE"}},
          "gains": data["gains"], "certificate": {"settings": {"decay": 30.0}},
          "provenance": {}}
    f = tmp_path / "v1.json"
    f.write_text(json.dumps(v1))
    gf = read_gainfile(f)
    assert gf.read_as.endswith("v1") and "converted" in gf.notes[0]
    assert first_difference(gf.plant, builtin("sbw2")) is None
    assert verify_gainfile(gf).holds


def test_failed_write_leaves_nothing(valid_files, tmp_path) -> None:
    from dataclasses import replace

    gf = read_gainfile(valid_files["5.1"])
    bad = replace(gf, gains={**gf.gains, "L": np.array([[np.nan], [0.0]])})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(GainFileError):
            write_gainfile(tmp_path / "g.json", bad)
    assert list(tmp_path.iterdir()) == []
