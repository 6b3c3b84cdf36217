"""The campaign spec (TOML, docs/formats.md §Campaign spec): parse, validate, name every error.

::

    name = "nightly"
    duration = 10.0        # s per run
    seeds = 20             # Monte Carlo draws per grid point
    engine = "c"           # any case key may be given once here (a scalar) ...
    [grid]                 # ... or in the grid as a list; every combination is run
    plant = ["sbw2", "my.toml"]
    controller = ["delta-mpc", "classic-mpc", "pd"]
    scenario = ["f1", "f2"]
    T = [0.01, 0.001]
    [uncertainty]          # what a seed draws
    a_variation = 0.1

Every unknown key is refused naming the key and the nearest valid spelling; every value is
checked (and every grid combination, e.g. a period that does not divide the duration) before
anything runs. Errors are :class:`~sbw_design.errors.InputError` (exit 2).
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mpc_qp.exceptions import SettingsError
from mpc_qp.settings import MPCSettings
from sbw_design.control.controllers import CONTROLLERS, SCHEMES
from sbw_design.errors import InputError
from sbw_design.io import read_input_bytes, read_toml
from sbw_design.model.plant import BUILTIN_NAMES, load_plant
from sbw_design.sim.faults import SECTIONS
from sbw_design.sim.faults import scenario as make_scenario

__all__ = ["CASE_KEYS", "TOP_KEYS", "UNCERTAINTY_KEYS", "ENGINES", "QP_METHODS", "BITS_RANGE",
           "Uncertainty", "CampaignSpec", "read_spec", "spec_from_dict", "nearest"]

#: case keys and their defaults (each may be a top-level scalar or a [grid] list)
CASE_KEYS: dict[str, Any] = {
    "plant": "sbw2", "controller": "delta-mpc", "scheme": "5.4", "scenario": "f1",
    "section": "5.4", "T": 0.01, "duration": 10.0, "Ny": 20, "Nu": 4, "lam": 1.0,
    "bits": "float", "engine": "python", "qp": "auto", "qp_iters": 40, "qp_restart": 10,
}
#: top-level keys besides the case keys
TOP_KEYS = ("name", "description", "seeds", "base_seed", "grid", "uncertainty")
UNCERTAINTY_KEYS = ("distribution", "a_variation", "a_variation_mode", "b_variation",
                    "friction_variation", "fault_scale", "fault_shift", "noise_sd")
ENGINES = ("python", "c")
QP_METHODS = ("auto", "daqp", "fgm", "exact")
#: word lengths the fixed-point evaluator takes (codegen.fixed.FixedConfig)
BITS_RANGE = (2, 64)
MAX_SEEDS = 10_000_000


def nearest(key: str, valid: Any) -> str | None:
    """The valid key closest to ``key`` (case-insensitive first, then difflib), or None."""
    valid = list(valid)
    for v in valid:
        if v.lower() == key.lower():
            return v
    got = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
    return got[0] if got else None


def _refuse_unknown(data: Mapping[str, Any], valid: Any, prefix: str) -> None:
    valid = list(valid)
    for key in data:
        if key not in valid:
            best = nearest(str(key), valid)
            hint = f"did you mean {best!r}?" if best else f"valid keys: {', '.join(valid)}"
            raise InputError(f"{prefix}{key}", f"unknown key; {hint}")


def _number(v: Any, where: str, *, lo: float | None = None, lo_open: bool = False,
            hi: float | None = None, hi_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(where, f"must be a finite number, got {v!r}")
    x = float(v)
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise InputError(where, f"must be {'>' if lo_open else '>='} {lo:g}, got {v!r}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        raise InputError(where, f"must be {'<' if hi_open else '<='} {hi:g}, got {v!r}")
    return x


def _integer(v: Any, where: str, lo: int, hi: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise InputError(where, f"must be an integer, got {v!r}")
    if v < lo or (hi is not None and v > hi):
        rng = f"{lo}…{hi}" if hi is not None else f">= {lo}"
        raise InputError(where, f"must be {rng}, got {v}")
    return int(v)


def _choice(v: Any, where: str, choices: Any) -> str:
    s = f"{v:g}" if isinstance(v, float) and not isinstance(v, bool) else v
    if not isinstance(s, str) or s not in choices:
        raise InputError(where, f"must be one of {', '.join(choices)}, got {v!r}")
    return s


def _bits(v: Any, where: str) -> int | None:
    if v == "float":
        return None
    lo, hi = BITS_RANGE
    if isinstance(v, bool) or not isinstance(v, int):
        raise InputError(where, f"must be \"float\" or an integer word length {lo}…{hi}, "
                                f"got {v!r}")
    if not lo <= v <= hi:
        raise InputError(where, f"word length {v} outside {lo}…{hi} bits")
    return int(v)


def _text(v: Any, where: str) -> str:
    if not isinstance(v, str) or not v.strip():
        raise InputError(where, f"must be a non-empty string, got {v!r}")
    return v


def check_value(key: str, v: Any, where: str) -> Any:
    """One case-key value, normalised (numbers to float/int, sections to "5.4", bits "float"
    to None); InputError naming ``where`` when invalid."""
    if key in ("plant", "scenario"):
        return _text(v, where)
    if key == "controller":
        return _choice(v, where, CONTROLLERS)
    if key == "scheme":
        return _choice(v, where, SCHEMES)
    if key == "section":
        return _choice(v, where, SECTIONS)
    if key in ("T", "duration"):
        return _number(v, where, lo=0.0, lo_open=True)
    if key in ("Ny", "Nu"):
        return _integer(v, where, 1, 2000)
    if key == "lam":
        return _number(v, where, lo=0.0)
    if key == "bits":
        return _bits(v, where)
    if key == "engine":
        return _choice(v, where, ENGINES)
    if key == "qp":
        return _choice(v, where, QP_METHODS)
    if key == "qp_iters":
        return _integer(v, where, 1, 100_000)
    if key == "qp_restart":
        return _integer(v, where, 0, 100_000)
    raise InputError(where, "unknown key")  # pragma: no cover - keys are checked first


@dataclass(frozen=True)
class Uncertainty:
    """What one seed draws (all spreads ≥ 0; 0 = not drawn).

    ``distribution``: "uniform" (a spread s draws ρ ~ U(−s, s)) or "normal" (ρ ~ N(0, s²),
    truncated at ±3s). ``a_variation``: A → (1 + ρ)A of the simulated plant
    (:func:`sbw_design.sim.faults.vary_A`, ``a_variation_mode`` "dynamics" or "all");
    ``b_variation``: actuator gain B, E → (1 + ρ)B, (1 + ρ)E; ``friction_variation``: Coulomb
    friction F_c → (1 + ρ)F_c; ``fault_scale``: every fault amplitude/offset/slope × (1 + ρ);
    ``fault_shift`` [s]: every fault start/end/pulse time + ρ; ``noise_sd`` [rad]: white output
    noise on the measured δ_f (not drawn: its sequence is, from the seed). The controllers are
    always designed on the nominal plant.
    """

    distribution: str = "uniform"
    a_variation: float = 0.0
    a_variation_mode: str = "dynamics"
    b_variation: float = 0.0
    friction_variation: float = 0.0
    fault_scale: float = 0.0
    fault_shift: float = 0.0
    noise_sd: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-able, the canonical form in case ids)."""
        return {k: getattr(self, k) for k in UNCERTAINTY_KEYS}

    @property
    def width(self) -> float:
        """Largest relative draw per unit spread (1 uniform, 3 normal)."""
        return 1.0 if self.distribution == "uniform" else 3.0


def uncertainty_from_dict(data: Any) -> Uncertainty:
    """Validate the ``[uncertainty]`` table."""
    if not isinstance(data, Mapping):
        raise InputError("uncertainty", "must be a table")
    _refuse_unknown(data, UNCERTAINTY_KEYS, "uncertainty.")
    kw: dict[str, Any] = {}
    if "distribution" in data:
        kw["distribution"] = _choice(data["distribution"], "uncertainty.distribution",
                                     ("uniform", "normal"))
    if "a_variation_mode" in data:
        kw["a_variation_mode"] = _choice(data["a_variation_mode"],
                                         "uncertainty.a_variation_mode", ("dynamics", "all"))
    width = 3.0 if kw.get("distribution") == "normal" else 1.0
    for key in ("a_variation", "b_variation", "friction_variation", "fault_scale"):
        if key in data:
            # a relative change must keep the factor (1 + ρ) positive at the widest draw
            kw[key] = _number(data[key], f"uncertainty.{key}", lo=0.0, hi=1.0 / width,
                              hi_open=True)
    if "fault_shift" in data:
        kw["fault_shift"] = _number(data["fault_shift"], "uncertainty.fault_shift", lo=0.0)
    if "noise_sd" in data:
        kw["noise_sd"] = _number(data["noise_sd"], "uncertainty.noise_sd", lo=0.0)
    return Uncertainty(**kw)


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec.

    ``grid``: ordered (key, values) of the [grid] table; ``fixed``: the case keys given once
    (top level) or defaulted; ``plant_files``/``scenario_files``: plant and fault TOML paths as
    written → (absolute path, SHA-256 of the bytes), resolved against the spec's directory.
    """

    name: str
    seeds: int
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    fixed: Mapping[str, Any]
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    base_seed: int = 0
    description: str = ""
    plant_files: Mapping[str, tuple[str, str]] = field(default_factory=dict)
    scenario_files: Mapping[str, tuple[str, str]] = field(default_factory=dict)

    @property
    def grid_keys(self) -> tuple[str, ...]:
        return tuple(k for k, _ in self.grid)

    def points(self) -> Iterator[dict[str, Any]]:
        """Every grid point (all case keys), in grid order (last key fastest)."""
        keys = self.grid_keys
        for combo in itertools.product(*(vals for _, vals in self.grid)):
            yield {**self.fixed, **dict(zip(keys, combo, strict=True))}

    @property
    def n_points(self) -> int:
        return math.prod(len(v) for _, v in self.grid)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (campaign.json), inverse of :func:`spec_from_dict` with ``resolved``."""
        return {"name": self.name, "description": self.description, "seeds": self.seeds,
                "base_seed": self.base_seed, **dict(self.fixed),
                "grid": {k: list(v) for k, v in self.grid},
                "uncertainty": self.uncertainty.to_dict(),
                "plant_files": {k: list(v) for k, v in self.plant_files.items()},
                "scenario_files": {k: list(v) for k, v in self.scenario_files.items()}}


def _file_ref(value: str, base: Path, where: str) -> tuple[str, str]:
    p = Path(value)
    p = p if p.is_absolute() else base / p
    raw = read_input_bytes(p, where, "TOML file")
    return str(p.resolve()), hashlib.sha256(raw).hexdigest()


def _is_file(value: str) -> bool:
    return value.endswith(".toml")


def _check_point(pt: Mapping[str, Any], where: Mapping[str, str],
                 scen: Mapping[str, str]) -> None:
    """Combination checks of one grid point (InputError naming the responsible key)."""
    T, dur = pt["T"], pt["duration"]
    n = round(dur / T)
    if n < 1 or abs(n * T - dur) > 1e-9 * max(1.0, dur):
        raise InputError(where["T"], f"T = {T:g} s does not divide the duration {dur:g} s")
    if pt["controller"] != "pd":
        try:
            MPCSettings(Ny=pt["Ny"], Nu=pt["Nu"], lam=pt["lam"])
        except SettingsError as exc:
            raise InputError(where.get(exc.field, exc.field), exc.problem) from None
    if pt["bits"] is not None and pt["engine"] == "c":
        raise InputError(where["bits"], "fixed point runs on engine \"python\" (codegen's "
                                        "fixed-point evaluator); engine \"c\" is float64")
    if pt["qp"] == "daqp" and pt["engine"] == "c":
        raise InputError(where["qp"], "engine \"c\" runs qp = \"exact\" (active set) or "
                                      "\"fgm\" (fixed-iteration), not DAQP")
    if pt["qp"] in ("daqp", "exact") and pt["bits"] is not None:
        raise InputError(where["qp"], "fixed point runs the embedded fixed-iteration QP "
                                      "(qp = \"fgm\" or \"auto\")")
    sc = scen.get(pt["scenario"], pt["scenario"])
    try:
        make_scenario(sc, pt["section"])
    except InputError as exc:
        raise InputError(where["scenario"], exc.problem) from None


def spec_from_dict(data: Mapping[str, Any], base: str | Path = ".") -> CampaignSpec:
    """Validate a parsed spec; relative plant/fault TOML paths are resolved against ``base``."""
    if not isinstance(data, Mapping):
        raise InputError("spec", "must be a TOML table")
    _refuse_unknown(data, (*TOP_KEYS, *CASE_KEYS), "")
    if "name" not in data:
        raise InputError("name", "missing (required key of a campaign spec)")
    name = _text(data["name"], "name")
    seeds = _integer(data.get("seeds", 1), "seeds", 1, MAX_SEEDS)
    base_seed = _integer(data.get("base_seed", 0), "base_seed", 0)
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise InputError("description", "must be a string")
    grid_raw = data.get("grid")
    if grid_raw is None:
        raise InputError("grid", "missing: give at least one key with a list of values")
    if not isinstance(grid_raw, Mapping):
        raise InputError("grid", "must be a table of lists")
    if not grid_raw:
        raise InputError("grid", "empty: give at least one key with a list of values")
    _refuse_unknown(grid_raw, CASE_KEYS, "grid.")
    where = {k: k for k in CASE_KEYS}
    grid: list[tuple[str, tuple[Any, ...]]] = []
    for key, vals in grid_raw.items():
        if key in data:
            raise InputError(f"grid.{key}", "also given at the top level; give it once")
        if not isinstance(vals, list):
            raise InputError(f"grid.{key}", f"must be a list of values, got {vals!r}")
        if not vals:
            raise InputError(f"grid.{key}", "empty list: give at least one value")
        norm = [check_value(key, v, f"grid.{key}") for v in vals]
        if len(set(map(repr, norm))) != len(norm):
            raise InputError(f"grid.{key}", "lists a value twice")
        grid.append((key, tuple(norm)))
        where[key] = f"grid.{key}"
    fixed = {k: check_value(k, data[k], k) if k in data else
             check_value(k, d, k) for k, d in CASE_KEYS.items() if k not in grid_raw}
    unc = uncertainty_from_dict(data.get("uncertainty", {}))
    base_p = Path(base)
    values = {k: set(v) for k, v in grid} | {k: {v} for k, v in fixed.items()}
    plant_files, scen_files = {}, {}
    for p in sorted(values["plant"]):
        if _is_file(p):
            plant_files[p] = _file_ref(p, base_p, where["plant"])
            load_plant(plant_files[p][0])  # a malformed plant file: PlantError naming the field
        elif p not in BUILTIN_NAMES:
            raise InputError(where["plant"], f"unknown plant {p!r}: a built-in "
                             f"({', '.join(BUILTIN_NAMES)}) or a .toml file")
    for s in sorted(values["scenario"]):
        if _is_file(s):
            scen_files[s] = _file_ref(s, base_p, where["scenario"])
    scen = {k: v[0] for k, v in scen_files.items()}
    spec = CampaignSpec(name=name, seeds=seeds, grid=tuple(grid), fixed=fixed, uncertainty=unc,
                        base_seed=base_seed, description=desc, plant_files=plant_files,
                        scenario_files=scen_files)
    for pt in spec.points():
        _check_point(pt, where, scen)
    return spec


def read_spec(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign spec TOML file."""
    p = Path(path)
    return spec_from_dict(read_toml(p, "spec", "campaign spec"), base=p.resolve().parent)
