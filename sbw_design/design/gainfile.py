"""Versioned gain files (schema ``sbw-design/gains/v1``): JSON, validated on load, atomic writes.

Layout::

    {"schema": "sbw-design/gains/v1", "theorem": "5.2", "form": "repaired", "T": 0.01,
     "plant": {"name", "continuous": {A, B, C, E}, "delta": {A, B, C, E}},
     "gains": {name: matrix}, "certificate": {...},
     "provenance": {"tool_version", "created", "solver", "options", "inputs_sha256"}}

Matrices are nested lists of floats (row-major, 2-D).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from codegen.atomic import write_text
from sbw_design.errors import GainFileError
from sbw_design.io import jsonable

SCHEMA = "sbw-design/gains/v1"
THEOREMS = ("5.1", "5.2", "5.3")
FORMS = ("printed", "repaired")

__all__ = ["SCHEMA", "GainFile", "read_gainfile", "write_gainfile", "gainfile_to_dict",
           "gainfile_from_dict", "inputs_sha256", "tool_version", "jsonable"]


def tool_version() -> str:
    """Installed sbw-design version (or 0+unknown when running from a bare tree)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sbw-design")
    except PackageNotFoundError:
        return "0+unknown"




@dataclass(frozen=True)
class GainFile:
    """In-memory gain file; matrices are 2-D float arrays."""

    theorem: str
    form: str
    T: float
    plant_name: str
    continuous: Mapping[str, np.ndarray]
    delta: Mapping[str, np.ndarray]
    gains: Mapping[str, np.ndarray]
    certificate: Mapping[str, Any] = field(default_factory=dict)
    provenance: Mapping[str, Any] = field(default_factory=dict)


def inputs_sha256(continuous: Mapping[str, Any], T: float, options: Mapping[str, Any]) -> str:
    """SHA-256 of the design inputs (continuous plant, T, options) in canonical JSON."""
    blob = json.dumps(jsonable({"continuous": continuous, "T": T, "options": options}),
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def gainfile_to_dict(gf: GainFile) -> dict[str, Any]:
    """The JSON object of a gain file."""
    return jsonable({
        "schema": SCHEMA, "theorem": gf.theorem, "form": gf.form, "T": gf.T,
        "plant": {"name": gf.plant_name, "continuous": dict(gf.continuous),
                  "delta": dict(gf.delta)},
        "gains": dict(gf.gains), "certificate": dict(gf.certificate),
        "provenance": {"tool_version": tool_version(),
                       "created": datetime.now(UTC).isoformat(timespec="seconds"),
                       **dict(gf.provenance)},
    })


def write_gainfile(path: str | Path, gf: GainFile) -> Path:
    """Validate and write atomically (temp file + rename)."""
    data = gainfile_to_dict(gf)
    gainfile_from_dict(data)  # never write what we could not read back
    return write_text(path, json.dumps(data, indent=2) + "\n")


def _mat(value: Any, where: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise GainFileError(where, "must be a matrix of numbers (nested lists)") from None
    if arr.ndim != 2 or arr.size == 0:
        raise GainFileError(where, f"must be a non-empty 2-D matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GainFileError(where, "contains non-finite numbers")
    return arr


def _model(block: Any, where: str) -> dict[str, np.ndarray]:
    if not isinstance(block, Mapping):
        raise GainFileError(where, "must be an object with A, B, C, E")
    out = {}
    for key in ("A", "B", "C", "E"):
        if key not in block:
            raise GainFileError(f"{where}.{key}", "missing")
        out[key] = _mat(block[key], f"{where}.{key}")
    n = out["A"].shape[0]
    if out["A"].shape != (n, n):
        raise GainFileError(f"{where}.A", f"must be square, got {out['A'].shape}")
    for key, axis in (("B", 0), ("E", 0), ("C", 1)):
        if out[key].shape[axis] != n:
            raise GainFileError(f"{where}.{key}", f"shape {out[key].shape} does not fit n = {n}")
    return out


def gain_shapes(theorem: str, n: int, m: int, p: int, q: int) -> dict[str, tuple[int, int]]:
    """Required gains of ``theorem`` and their shapes for n states, m inputs, p outputs and q
    faults (the LMI variables' sizes in lmi/theorem5x.py): 5.1 L (n, p), Γ (q, p), θ (1, 1);
    5.2 K (m, n), L (n, p), G (m, p) (observer 5-40, FTC law 5-41); 5.3 K (m, n), L (n, p),
    H (m, p)."""
    return {"5.1": {"L": (n, p), "Gamma": (q, p), "theta": (1, 1)},
            "5.2": {"K": (m, n), "L": (n, p), "G": (m, p)},
            "5.3": {"K": (m, n), "L": (n, p), "H": (m, p)}}[theorem]


def _check_gains(theorem: str, gains: Mapping[str, np.ndarray],
                 cont: Mapping[str, np.ndarray]) -> None:
    n, m = cont["B"].shape
    p, q = cont["C"].shape[0], cont["E"].shape[1]
    want = gain_shapes(theorem, n, m, p, q)
    for key in gains:
        if key not in want:
            raise GainFileError(f"gains.{key}", f"unknown gain for Theorem {theorem} "
                                f"(expected {', '.join(want)})")
    for key, shape in want.items():
        if key not in gains:
            raise GainFileError(f"gains.{key}", f"missing (Theorem {theorem} needs "
                                f"{', '.join(want)})")
        if gains[key].shape != shape:
            raise GainFileError(f"gains.{key}", f"must have shape {shape[0]}×{shape[1]} "
                                f"(n = {n}, m = {m}, p = {p}, q = {q}), got "
                                f"{gains[key].shape[0]}×{gains[key].shape[1]}")


def gainfile_from_dict(data: Any) -> GainFile:
    """Validate a parsed gain-file object (schema, keys, shapes, finiteness)."""
    if not isinstance(data, Mapping):
        raise GainFileError("gain file", "must be a JSON object")
    if data.get("schema") != SCHEMA:
        raise GainFileError("schema", f"expected {SCHEMA!r}, got {data.get('schema')!r}")
    for key in ("theorem", "form", "T", "plant", "gains", "certificate", "provenance"):
        if key not in data:
            raise GainFileError(key, "missing")
    if data["theorem"] not in THEOREMS:
        raise GainFileError("theorem", f"must be one of {', '.join(THEOREMS)}, "
                                       f"got {data['theorem']!r}")
    if data["form"] not in FORMS:
        raise GainFileError("form", f"must be one of {', '.join(FORMS)}, got {data['form']!r}")
    T = data["T"]
    if not isinstance(T, int | float) or not math.isfinite(T) or T <= 0:
        raise GainFileError("T", f"must be a finite number > 0, got {T!r}")
    plant = data["plant"]
    if not isinstance(plant, Mapping) or "name" not in plant:
        raise GainFileError("plant", "must be an object with name, continuous, delta")
    cont = _model(plant.get("continuous"), "plant.continuous")
    dlt = _model(plant.get("delta"), "plant.delta")
    if cont["A"].shape != dlt["A"].shape:
        raise GainFileError("plant.delta.A", "shape differs from plant.continuous.A")
    gains_raw = data["gains"]
    if not isinstance(gains_raw, Mapping) or not gains_raw:
        raise GainFileError("gains", "must be a non-empty object of matrices")
    gains = {k: _mat(v, f"gains.{k}") for k, v in gains_raw.items()}
    _check_gains(data["theorem"], gains, cont)
    if not isinstance(data["certificate"], Mapping):
        raise GainFileError("certificate", "must be an object")
    if not isinstance(data["provenance"], Mapping):
        raise GainFileError("provenance", "must be an object")
    return GainFile(theorem=data["theorem"], form=data["form"], T=float(T),
                    plant_name=str(plant["name"]), continuous=cont, delta=dlt, gains=gains,
                    certificate=dict(data["certificate"]), provenance=dict(data["provenance"]))


def read_gainfile(path: str | Path) -> GainFile:
    """Read and validate a gain file; errors name the offending field."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise GainFileError("gains", f"file {str(p)!r} not found") from None
    except IsADirectoryError:
        raise GainFileError("gains", f"{str(p)!r} is a directory, not a gain file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise GainFileError(str(p), f"not valid JSON ({exc})") from None
    except OSError as exc:
        raise GainFileError(str(p), f"cannot be read ({exc.strerror or exc})") from None
    return gainfile_from_dict(data)
