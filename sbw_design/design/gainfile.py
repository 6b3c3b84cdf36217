"""Self-contained gain files (schema ``sbw-design/gains/v2``): strict JSON, a digest, atomic
writes; v1 files are still read (converted).

Layout (every field in docs/formats.md)::

    {"schema": "sbw-design/gains/v2", "theorem": "5.2", "form": "repaired", "T": 0.01,
     "plant": {every Plant field: name, description, states, inputs, outputs, state_units,
               friction, params, continuous {A, B, C, E, Bt}, uncertainty},
     "delta": {A, B, C, E, Bt},             derived: c2δ(plant, T), checked on read
     "gains": {name: matrix},
     "design": {decay, decay_rule, theta, operator, solver, margin, seed, n_samples,
                [decay_search], [scaling], [uncertainty]},
     "claims": {spectral_radius, decay_achieved, [fault_estimate_dc_gain], [robust]},
     "certificate": {...},                  the solver's record: reported, never trusted
     "provenance": {tool_version, created, command, inputs_sha256, [certified_from],
                    [converted_from]},
     "digest": {"algorithm": "sha256", "sha256": hex, "fields": {top-level key: hex}}}

The digest is SHA-256 over :func:`canonical` of the object without ``digest`` (sorted keys, no
whitespace, floats as Python ``repr``, UTF-8); ``fields`` holds the same per top-level field so
an edit is reported by name. Matrices are nested lists (2-D, row-major).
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
from sbw_design.design import theorems
from sbw_design.errors import GainFileError, InputError, VerificationFailed
from sbw_design.io import check_keys, jsonable, read_json, reject_bools
from sbw_design.model.plant import (
    BUILTIN_NAMES,
    Plant,
    builtin,
    plant_from_record,
    plant_record,
)

SCHEMA = "sbw-design/gains/v2"
SCHEMA_V1 = "sbw-design/gains/v1"
FORMS = ("printed", "repaired")
TOP_KEYS = ("schema", "theorem", "form", "T", "plant", "delta", "gains", "design", "claims",
            "certificate", "provenance", "digest")
DELTA_KEYS = ("A", "B", "C", "E", "Bt")
DESIGN_KEYS = ("decay", "decay_rule", "theta", "operator", "solver", "margin", "seed",
               "n_samples")
#: optional design fields of a plant-aware design (sbw_design.design.plant_aware): the decay
#: search (target, omega, trials), the unit-free scalings and the Theorem 5.3 uncertainty used
DESIGN_OPTIONAL_KEYS = ("decay_search", "scaling", "uncertainty")
CLAIM_KEYS = ("spectral_radius", "decay_achieved", "fault_estimate_dc_gain", "robust")
ROBUST_KEYS = ("delta_stable_for_all_F", "worst_sampled_radius")
CERT_KEYS = ("theorem", "holds", "spectral_radius", "margins", "lmi_max_eig", "robust",
             "reasons", "solver", "status", "solve_time", "wall_time", "solves", "operator",
             "lyapunov", "settings", "fault_estimate_dc_gain", "verifier")
PROVENANCE_KEYS = ("tool_version", "created", "command", "inputs_sha256", "certified_from",
                   "converted_from", "solver", "options")
DIGEST_KEYS = ("algorithm", "sha256", "fields")

__all__ = ["SCHEMA", "SCHEMA_V1", "GainFile", "read_gainfile", "load_gainfile",
           "write_gainfile", "gainfile_to_dict", "gainfile_from_dict", "canonical", "digest_of",
           "check_digest", "inputs_sha256", "tool_version", "jsonable", "gain_shapes"]


def tool_version() -> str:
    """Installed sbw-design version (or 0+unknown when running from a bare tree)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sbw-design")
    except PackageNotFoundError:
        return "0+unknown"


@dataclass(frozen=True)
class GainFile:
    """In-memory gain file (v2). Matrices are 2-D float arrays; ``read_as`` is the schema the
    file was read in (v1 files are converted) and ``notes`` say what conversion did."""

    theorem: str
    form: str
    T: float
    plant: Plant
    gains: Mapping[str, np.ndarray]
    design: Mapping[str, Any]
    delta: Mapping[str, np.ndarray] = field(default_factory=dict)
    claims: Mapping[str, Any] = field(default_factory=dict)
    certificate: Mapping[str, Any] = field(default_factory=dict)
    provenance: Mapping[str, Any] = field(default_factory=dict)
    read_as: str = SCHEMA
    notes: tuple[str, ...] = ()

    @property
    def plant_name(self) -> str:
        return self.plant.name

    @property
    def continuous(self) -> dict[str, np.ndarray]:
        return {k: getattr(self.plant, k) for k in DELTA_KEYS}


def inputs_sha256(continuous: Mapping[str, Any], T: float, options: Mapping[str, Any]) -> str:
    """SHA-256 of the design inputs (continuous plant, T, options) in canonical JSON."""
    return hashlib.sha256(canonical({"continuous": continuous, "T": T, "options": options})
                          .encode()).hexdigest()


def canonical(obj: Any) -> str:
    """Canonical JSON of ``obj``: sorted keys, no whitespace, floats as ``repr``, UTF-8 text,
    NaN/Infinity refused. Two files that parse to the same JSON value have the same text."""
    return json.dumps(jsonable(obj), sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False)


def _sha(obj: Any) -> str:
    return hashlib.sha256(canonical(obj).encode("utf-8")).hexdigest()


def digest_of(data: Mapping[str, Any]) -> dict[str, Any]:
    """The ``digest`` object of a gain-file dict (everything but ``digest`` itself)."""
    body = {k: v for k, v in data.items() if k != "digest"}
    return {"algorithm": "sha256", "sha256": _sha(body),
            "fields": {k: _sha(v) for k, v in sorted(body.items())}}


def check_digest(data: Mapping[str, Any], source: str = "gain file") -> None:
    """Refuse (VerificationFailed, exit 4) a v2 gain-file dict edited after it was written:
    names the first top-level field whose digest differs, or that was added or deleted."""
    dg = data.get("digest")
    if not isinstance(dg, Mapping) or not isinstance(dg.get("fields"), Mapping) \
            or not isinstance(dg.get("sha256"), str) or dg.get("algorithm") != "sha256":
        raise VerificationFailed(f"{source}: edited after synthesis: field digest is missing or "
                                 "malformed (sbw-design certify re-certifies a deliberate edit)")
    want, have = dg["fields"], digest_of(data)
    for key in sorted(set(want) | set(have["fields"])):
        if key not in have["fields"]:
            problem = f"field {key} was deleted"
        elif key not in want:
            problem = f"field {key} was added (not covered by the digest)"
        elif want[key] != have["fields"][key]:
            problem = f"field {key} differs from its digest"
        else:
            continue
        raise VerificationFailed(f"{source}: edited after synthesis: {problem} (sbw-design "
                                 "certify FILE -o NEW re-certifies a deliberate edit)")
    if dg["sha256"] != have["sha256"] or set(dg) != set(DIGEST_KEYS):
        raise VerificationFailed(f"{source}: edited after synthesis: field digest differs "
                                 "from its digest")


def gain_shapes(theorem: str, n: int, m: int, p: int, q: int) -> dict[str, tuple[int, int]]:
    """Required gains of ``theorem`` and their shapes (from the theorem registry)."""
    return theorems.get(theorem).gain_shapes(theorems.Dims(n, m, p, q))


def gainfile_to_dict(gf: GainFile, *, command: str = "synth",
                     provenance: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The JSON object of a gain file, digest included."""
    prov = {"tool_version": tool_version(),
            "created": datetime.now(UTC).isoformat(timespec="seconds"), "command": command,
            **dict(gf.provenance), **dict(provenance or {})}
    data = jsonable({
        "schema": SCHEMA, "theorem": gf.theorem, "form": gf.form, "T": float(gf.T),
        "plant": plant_record(gf.plant),
        "delta": {k: np.asarray(gf.delta[k]) for k in DELTA_KEYS if k in gf.delta},
        "gains": {k: np.atleast_2d(v) for k, v in gf.gains.items()},
        "design": dict(gf.design), "claims": dict(gf.claims),
        "certificate": dict(gf.certificate), "provenance": prov})
    data["digest"] = digest_of(data)
    return data


def write_gainfile(path: str | Path, gf: GainFile, **kw: Any) -> Path:
    """Validate and write atomically (temp file + rename); never writes what it cannot read."""
    data = gainfile_to_dict(gf, **kw)
    gainfile_from_dict(json.loads(json.dumps(data)))
    return write_text(path, json.dumps(data, indent=2, ensure_ascii=False) + "\n")


# -------------------------------------------------------------------------------- reading


def _mat(value: Any, where: str) -> np.ndarray:
    reject_bools(value, where, GainFileError)
    if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
        raise GainFileError(where, "must be a non-empty matrix (list of rows of numbers)")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise GainFileError(where, "must be a matrix of numbers (nested lists)") from None
    if arr.ndim != 2 or arr.size == 0:
        raise GainFileError(where, f"must be a non-empty 2-D matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GainFileError(where, "contains non-finite numbers")
    return arr


def _num(value: Any, where: str, *, allow_none: bool = False, integer: bool = False) -> Any:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value) or (integer and int(value) != value):
        kind = "an integer" if integer else "a finite number"
        raise GainFileError(where, f"must be {kind}, got {value!r}")
    return int(value) if integer else float(value)


def _obj(value: Any, where: str, keys: tuple[str, ...]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise GainFileError(where, "must be an object")
    check_keys(value, keys, where, GainFileError)
    return value


def _design(raw: Any) -> dict[str, Any]:
    d = _obj(raw, "design", DESIGN_KEYS + DESIGN_OPTIONAL_KEYS)
    for key in DESIGN_KEYS:
        if key not in d:
            raise GainFileError(f"design.{key}", "missing")
    out = {"decay": _num(d["decay"], "design.decay"),
           "theta": _num(d["theta"], "design.theta", allow_none=True),
           "margin": _num(d["margin"], "design.margin", allow_none=True),
           "seed": _num(d["seed"], "design.seed", integer=True),
           "n_samples": _num(d["n_samples"], "design.n_samples", integer=True)}
    for key in ("decay_rule", "operator", "solver"):
        if not isinstance(d[key], str) or not d[key]:
            raise GainFileError(f"design.{key}", f"must be a non-empty string, got {d[key]!r}")
        out[key] = d[key]
    for key in DESIGN_OPTIONAL_KEYS:
        if key in d:
            if not isinstance(d[key], Mapping):
                raise GainFileError(f"design.{key}", "must be an object")
            out[key] = dict(d[key])
    if out["seed"] < 0:
        raise GainFileError("design.seed", f"must be >= 0, got {out['seed']}")
    if not 0 <= out["n_samples"] <= 100_000:
        raise GainFileError("design.n_samples", f"must lie in 0…100000, got {out['n_samples']}")
    return out


def _claims(raw: Any) -> dict[str, Any]:
    c = _obj(raw, "claims", CLAIM_KEYS)
    out: dict[str, Any] = {}
    for key in ("spectral_radius", "decay_achieved", "fault_estimate_dc_gain"):
        if key in c:
            out[key] = _num(c[key], f"claims.{key}")
    if "robust" in c:
        r = _obj(c["robust"], "claims.robust", ROBUST_KEYS)
        if r.get("delta_stable_for_all_F") is not True:
            raise GainFileError("claims.robust.delta_stable_for_all_F", "must be true")
        out["robust"] = {"delta_stable_for_all_F": True, "worst_sampled_radius": _num(
            r.get("worst_sampled_radius"), "claims.robust.worst_sampled_radius")}
    return out


def _header(data: Mapping[str, Any]) -> tuple[theorems.TheoremSpec, str, float]:
    try:
        spec = theorems.get(data["theorem"])
    except InputError as exc:
        raise GainFileError(exc.field, exc.problem) from None
    if data["form"] not in spec.forms:
        raise GainFileError("form", f"must be one of {', '.join(spec.forms)}, "
                                    f"got {data['form']!r}")
    T = data["T"]
    if isinstance(T, bool) or not isinstance(T, int | float) or not math.isfinite(T) or T <= 0:
        raise GainFileError("T", f"must be a finite number > 0, got {T!r}")
    return spec, data["form"], float(T)


def _gains(spec: theorems.TheoremSpec, raw: Any, plant: Plant) -> dict[str, np.ndarray]:
    if not isinstance(raw, Mapping) or not raw:
        raise GainFileError("gains", "must be a non-empty object of matrices")
    dims = theorems.Dims(plant.n, plant.B.shape[1], plant.C.shape[0], plant.E.shape[1])
    want = spec.gain_shapes(dims)
    check_keys(raw, tuple(want), "gains", GainFileError)
    out = {}
    for key, shape in want.items():
        if key not in raw:
            raise GainFileError(f"gains.{key}", f"missing (Theorem {spec.key} needs "
                                                f"{', '.join(want)})")
        g = _mat(raw[key], f"gains.{key}")
        if g.shape != shape:
            raise GainFileError(f"gains.{key}", f"must have shape {shape[0]}×{shape[1]} "
                                f"({dims}), got {g.shape[0]}×{g.shape[1]}")
        out[key] = g
    return out


def gainfile_from_dict(data: Any) -> GainFile:
    """Validate a parsed v2 gain-file object: every key known and present, types, shapes,
    finiteness (the digest is checked separately, :func:`check_digest`)."""
    if not isinstance(data, Mapping):
        raise GainFileError("gain file", "must be a JSON object")
    if data.get("schema") != SCHEMA:
        raise GainFileError("schema", f"expected {SCHEMA!r} (or {SCHEMA_V1!r}), got "
                                      f"{data.get('schema')!r}")
    check_keys(data, TOP_KEYS, error=GainFileError)
    for key in TOP_KEYS:
        if key not in data:
            raise GainFileError(key, "missing")
    spec, form, T = _header(data)
    try:
        plant = plant_from_record(data["plant"])
    except InputError as exc:
        raise GainFileError(exc.field, exc.problem) from None
    delta_raw = _obj(data["delta"], "delta", DELTA_KEYS)
    delta = {}
    for key in DELTA_KEYS:
        if key not in delta_raw:
            raise GainFileError(f"delta.{key}", "missing")
        delta[key] = _mat(delta_raw[key], f"delta.{key}")
    cert = _obj(data["certificate"], "certificate", CERT_KEYS)
    prov = _obj(data["provenance"], "provenance", PROVENANCE_KEYS)
    return GainFile(theorem=spec.key, form=form, T=T, plant=plant,
                    gains=_gains(spec, data["gains"], plant), design=_design(data["design"]),
                    delta=delta, claims=_claims(data["claims"]), certificate=dict(cert),
                    provenance=dict(prov))


def _v1_plant(raw: Any) -> tuple[Plant, str]:
    if not isinstance(raw, Mapping) or not isinstance(raw.get("name"), str):
        raise GainFileError("plant", "must be an object with name, continuous, delta")
    check_keys(raw, ("name", "continuous", "delta"), "plant", GainFileError)
    cont = _obj(raw.get("continuous"), "plant.continuous", ("A", "B", "C", "E"))
    mats = {k: _mat(cont.get(k), f"plant.continuous.{k}") for k in ("A", "B", "C", "E")}
    name = raw["name"]
    if name in BUILTIN_NAMES:
        b = builtin(name)
        if all(mats[k].shape == getattr(b, k).shape and np.allclose(mats[k], getattr(b, k),
                                                                     rtol=1e-12, atol=0)
               for k in mats):
            return b, f"plant {name!r}: the built-in (v1 stores only A, B, C, E)"
    try:
        p = Plant.create(name, mats["A"], mats["B"], mats["C"], mats["E"],
                         prefix="plant.continuous.")
    except InputError as exc:
        raise GainFileError(exc.field, exc.problem) from None
    return p, f"plant {name!r}: A, B, C, E from the file; Bt = 0, friction 0, default names"


def gainfile_from_v1(data: Mapping[str, Any]) -> GainFile:
    """A v1 file converted to v2 (plant completed from the built-in of the same name when the
    matrices match, else Bt = 0 and friction 0; design settings from its certificate)."""
    check_keys(data, ("schema", "theorem", "form", "T", "plant", "gains", "certificate",
                      "provenance"), error=GainFileError)
    for key in ("theorem", "form", "T", "plant", "gains"):
        if key not in data:
            raise GainFileError(key, "missing")
    spec, form, T = _header(data)
    plant, note = _v1_plant(data["plant"])
    rec = data.get("certificate") or {}
    if not isinstance(rec, Mapping):
        raise GainFileError("certificate", "must be an object")
    settings = rec.get("settings") or {}
    if not isinstance(settings, Mapping):
        raise GainFileError("certificate.settings", "must be an object")
    gains = _gains(spec, data["gains"], plant)
    if spec.robust and settings.get("uncertainty") and not plant.uncertainty:
        plant = Plant.create(plant.name, plant.A, plant.B, plant.C, plant.E, plant.Bt,
                             states=plant.states, inputs=plant.inputs, outputs=plant.outputs,
                             state_units=plant.state_units, description=plant.description,
                             params=plant.params, friction=plant.friction,
                             uncertainty=settings["uncertainty"])
    theta = float(gains["theta"][0, 0]) if "theta" in gains else None
    design = {"decay": _num(settings.get("decay", 0.0), "certificate.settings.decay"),
              "decay_rule": "from the v1 certificate", "theta": theta,
              "operator": str(rec.get("operator") or "delta"),
              "solver": str(rec.get("solver") or "unknown").lower(),
              "margin": None, "seed": 0, "n_samples": 200}
    return GainFile(theorem=spec.key, form=form, T=T, plant=plant, gains=gains, design=design,
                    certificate={}, provenance={"converted_from": SCHEMA_V1},
                    read_as=SCHEMA_V1,
                    notes=(f"converted from {SCHEMA_V1} (no digest, no claims: re-verified "
                           f"from the plant and gains); {note}",))


def load_gainfile(path: str | Path, *, digest: bool = True) -> tuple[GainFile, bytes]:
    """(gain file, raw bytes) of ``path``: size and file-type checks before parsing, strict
    JSON, the digest (``digest=False`` only for ``certify``), strict structure."""
    data, raw = read_json(path, "--gains", "gain file", GainFileError)
    if isinstance(data, Mapping) and data.get("schema") == SCHEMA_V1:
        return gainfile_from_v1(data), raw
    if not isinstance(data, Mapping):
        raise GainFileError("gain file", "must be a JSON object")
    if data.get("schema") == SCHEMA and digest:
        check_digest(data, str(path))
    return gainfile_from_dict(data), raw


def read_gainfile(path: str | Path) -> GainFile:
    """Read a gain file (digest checked); errors name the offending field."""
    return load_gainfile(path)[0]
