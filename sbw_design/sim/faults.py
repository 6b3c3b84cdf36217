"""Fault, disturbance and parameter-variation scenarios of the thesis, plus user faults (TOML).

Fault model (one for both chapters)::

    u_applied(t) = ρ(t) · u(t) + f_add(t)          [V]

* additive faults f_add (Ch. 5: δx = A_δ x + B_δ u + E_δ f with E_δ = B_δ) enter through the
  plant's E matrix;
* loss of effectiveness ρ(t) = 1 + γ(t) (Ch. 4 (4-9): F = 1 + γ, −1 ≤ γ ≤ 0; Ch. 5 f₃ = −0.08t·u,
  i.e. ρ = 1 − 0.08 t). The additive-equivalent fault that an estimator with E = B sees is
  (ρ − 1)·u + f_add; the closed loop records that signal.

Every fault is a pure function of time (vectorised over numpy arrays). Single-instant faults
printed as "f(t) = a at t = t₀" are one-sample pulses: active where |t − t₀| < T/2 for the
sample period T passed to the evaluators. Intervals "t₀ ≤ t ≤ t₁" are closed.

Names are per section: ``scenario("f3", section="5.4")`` (default section 5.4); "none" is the
fault-free run of every section. The catalogue with thesis references: :data:`CATALOGUE`, read
from ``sbw_design/thesis/data/faults.toml``, and docs/simulation.md §5.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from sbw_design.errors import InputError
from sbw_design.io import check_keys, read_toml
from sbw_design.model.driver import ConstantReference, Driver, driver_for_section
from sbw_design.thesis import load as thesis

__all__ = [
    "SHAPES",
    "Term",
    "Fault",
    "Disturbance",
    "Scenario",
    "SECTIONS",
    "CATALOGUE",
    "fault",
    "disturbance",
    "scenario",
    "scenario_names",
    "fault_from_dict",
    "load_fault",
    "vary_A",
]

SHAPES = ("step", "pulse", "sine", "ramp", "linear")
_INF = math.inf


def _tol(t: np.ndarray) -> np.ndarray:
    return 1e-9 * np.maximum(1.0, np.abs(t))


def _sum_of(terms: Any, t: Any, T: float | None) -> np.ndarray:
    """Σ term(t, T) over ``terms`` (zeros shaped like t when there are none)."""
    t = np.asarray(t, dtype=float)
    out = np.zeros_like(t)
    for term in terms:
        out = out + term(t, T)
    return out


@dataclass(frozen=True)
class Term:
    """One time profile; the sum of a fault's terms is its signal.

    * ``step``: amplitude on [start, end] (closed), 0 elsewhere;
    * ``pulse``: amplitude for one sample at each time in ``times`` (|t − tᵢ| < T/2);
    * ``sine``: offset + amplitude·sin(omega·t + phase) on [start, end] (absolute t, as printed);
    * ``ramp``: amplitude·(t − start)/(end − start) on [start, end], amplitude after end;
    * ``linear``: slope·t on [start, end] (absolute t, as printed for f₃ = −0.08t·u).
    """

    shape: str
    amplitude: float = 0.0
    start: float = 0.0
    end: float = _INF
    omega: float = 1.0
    phase: float = 0.0
    offset: float = 0.0
    slope: float = 0.0
    times: tuple[float, ...] = ()

    def __call__(self, t: Any, T: float | None = None) -> np.ndarray:
        """Value at times t [s]; T [s] is the pulse width (the sample period)."""
        t = np.asarray(t, dtype=float)
        tol = _tol(t)
        inside = (t >= self.start - tol) & (t <= self.end + tol)
        if self.shape == "step":
            return np.where(inside, self.amplitude, 0.0)
        if self.shape == "sine":
            return np.where(inside, self.offset + self.amplitude
                            * np.sin(self.omega * t + self.phase), 0.0)
        if self.shape == "linear":
            return np.where(inside, self.slope * t, 0.0)
        if self.shape == "ramp":
            frac = np.clip((t - self.start) / (self.end - self.start), 0.0, 1.0)
            return np.where(t >= self.start - tol, self.amplitude * frac, 0.0)
        if self.shape == "pulse":
            if T is None:
                raise InputError("T", "a pulse fault needs the sample period T (pulse width)")
            out = np.zeros_like(t)
            for ti in self.times:
                out = np.where(np.abs(t - ti) < T / 2.0, self.amplitude, out)
            return out
        raise InputError("shape", f"unknown shape {self.shape!r}")  # pragma: no cover

    @property
    def onset(self) -> float:
        """First time [s] the term may be non-zero."""
        if self.shape == "pulse":
            return min(self.times) if self.times else _INF
        return self.start

    def to_dict(self) -> dict[str, Any]:
        """Only the fields that matter for the shape (JSON/TOML-able)."""
        keys = {"step": ("amplitude", "start", "end"), "pulse": ("amplitude", "times"),
                "sine": ("amplitude", "offset", "omega", "phase", "start", "end"),
                "ramp": ("amplitude", "start", "end"), "linear": ("slope", "start", "end")}
        d: dict[str, Any] = {"shape": self.shape}
        for k in keys[self.shape]:
            v = getattr(self, k)
            if isinstance(v, float) and math.isinf(v):
                continue
            d[k] = list(v) if isinstance(v, tuple) else v
        return d


@dataclass(frozen=True)
class Fault:
    """An actuator fault: additive terms f_add(t) [V] and effectiveness terms γ(t) (ρ = 1 + Σγ).

    ρ is clipped to [0, ∞) (an actuator cannot deliver negative effectiveness).  ``channel``:
    the actuator (input column of B, and fault column of E, counted from 0) the fault hits;
    the other actuators stay healthy.  Default 0, the first (the only one of a SISO plant).
    """

    name: str
    section: str = ""
    description: str = ""
    source: str = ""
    additive: tuple[Term, ...] = ()
    effectiveness: tuple[Term, ...] = ()
    channel: int = 0

    @property
    def kind(self) -> str:
        """"none", "additive", "multiplicative" or "mixed"."""
        if self.additive and self.effectiveness:
            return "mixed"
        if self.additive:
            return "additive"
        return "multiplicative" if self.effectiveness else "none"

    def additive_fault(self, t: Any, T: float | None = None) -> np.ndarray:
        """f_add(t) [V] (the E-channel fault)."""
        return _sum_of(self.additive, t, T)

    def effectiveness_factor(self, t: Any, T: float | None = None) -> np.ndarray:
        """ρ(t) = max(0, 1 + Σ γ-terms) [-] (1 = healthy)."""
        t = np.asarray(t, dtype=float)
        out = np.ones_like(t)
        for term in self.effectiveness:
            out = out + term(t, T)
        return np.maximum(out, 0.0)

    def equivalent_additive(self, t: Any, u: Any, T: float | None = None) -> np.ndarray:
        """(ρ(t) − 1)·u + f_add(t) [V]: the fault an E = B estimator sees."""
        return (self.effectiveness_factor(t, T) - 1.0) * np.asarray(u, float) \
            + self.additive_fault(t, T)

    @property
    def onset(self) -> float:
        """First time [s] the fault may act (inf when fault-free)."""
        terms = self.additive + self.effectiveness
        return min((tm.onset for tm in terms), default=_INF)

    def to_dict(self) -> dict[str, Any]:
        """The TOML/JSON form (see :func:`fault_from_dict`)."""
        out = {"name": self.name, "description": self.description,
               "additive": [t.to_dict() for t in self.additive],
               "effectiveness": [t.to_dict() for t in self.effectiveness]}
        if self.channel:
            out["channel"] = self.channel
        return out


@dataclass(frozen=True)
class Disturbance:
    """A state disturbance w(t) = profile(t)·ones(n, 1) added to ẋ (thesis w₁, w₂, V(t_k)).

    The thesis adds w to the δ-model δx = A_δ x + … + w; held over a sample this is ẋ += w.
    """

    name: str
    terms: tuple[Term, ...]
    description: str = ""
    source: str = ""

    def __call__(self, t: Any, T: float | None = None) -> np.ndarray:
        """Scalar profile of every state component at t [state unit / s]."""
        return _sum_of(self.terms, t, T)


@dataclass(frozen=True)
class Scenario:
    """Everything a closed-loop run needs besides plant and controller."""

    name: str
    section: str
    fault: Fault
    V: float
    reference: Driver | ConstantReference
    disturbance: Disturbance | None = None
    a_variation: float = 0.0
    a_variation_mode: str = "dynamics"
    duration: float = 10.0
    T: float = 0.01
    u_limit: float = 2.5
    du_limit: float = 0.2
    output_noise_mean: float = 0.0
    output_noise_sd: float = 0.0
    use_vehicle: bool = True
    description: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)

    def describe(self) -> dict[str, Any]:
        """Settings as a JSON-able dict."""
        return {"scenario": self.name, "section": self.section, "fault": self.fault.to_dict(),
                "fault_kind": self.fault.kind, "V": self.V,
                "reference": self.reference.describe(),
                "disturbance": self.disturbance.name if self.disturbance else None,
                "a_variation": self.a_variation, "a_variation_mode": self.a_variation_mode,
                "u_limit": self.u_limit, "du_limit": self.du_limit,
                "output_noise": [self.output_noise_mean, self.output_noise_sd],
                "use_vehicle": self.use_vehicle,
                "description": self.description, "notes": list(self.notes)}


# ----------------------------------------------------------------------------------------------
# catalogue: the thesis's faults and disturbances are data (sbw_design/thesis/data/faults.toml,
# disturbances.toml; speeds and durations from settings.toml), one definition each. The two
# dicts are filled at the end of this module, by the term reader user fault files use.

#: section -> fault name -> Fault: "none" (fault-free), then the thesis's faults in file order.
CATALOGUE: dict[str, dict[str, Fault]] = {}
#: name -> robustness disturbance: w1, w2, w1+w2 (§5.4), v (§5.5), all ·ones(n, 1).
DISTURBANCES: dict[str, Disturbance] = {}

SECTIONS: tuple[str, ...] = thesis.fault_sections()
#: §4.3 prints no duration; its runs last as long as §4.4's (docs/assumptions.md §2).
_DURATION_NOT_PRINTED = 15.0
_SECTION_V = {sec: thesis.settings(sec).V_x for sec in SECTIONS}
_SECTION_DURATION = {sec: thesis.settings(sec).duration or _DURATION_NOT_PRINTED
                     for sec in SECTIONS}


def _thesis_terms(terms: tuple[Mapping[str, Any], ...], where: str) -> tuple[Term, ...]:
    """Terms of the thesis data, read (and checked) like a user fault file's."""
    return tuple(_term_from_dict({k: list(v) if isinstance(v, tuple) else v
                                  for k, v in t.items()}, f"{where}[{i}]")
                 for i, t in enumerate(terms))


def _catalogue() -> dict[str, dict[str, Fault]]:
    """CATALOGUE from sbw_design/thesis/data/faults.toml."""
    out: dict[str, dict[str, Fault]] = {}
    for sec in SECTIONS:
        out[sec] = {"none": Fault("none", sec, "fault-free", thesis.settings(sec).source)}
        for f in thesis.faults(sec):
            where = f"faults.toml {sec} {f.name}"
            out[sec][f.name] = Fault(
                name=f.name, section=sec, description=f.description, source=f.source,
                additive=_thesis_terms(f.additive, f"{where}.additive"),
                effectiveness=_thesis_terms(f.effectiveness, f"{where}.effectiveness"))
    return out


def _disturbances() -> dict[str, Disturbance]:
    """DISTURBANCES from sbw_design/thesis/data/disturbances.toml (``combine`` sums terms)."""
    defs = thesis.disturbances()
    terms = {d.name: _thesis_terms(d.terms, f"disturbances.toml {d.name}") for d in defs}
    out = {}
    for d in defs:
        own = terms[d.name] or tuple(t for name in d.combine for t in terms[name])
        out[d.name] = Disturbance(d.name, own, d.description, d.source)
    return out


def _section(section: Any) -> str:
    sec = str(section)
    if sec not in CATALOGUE:
        raise InputError("section", f"unknown section {sec!r}; known: {', '.join(SECTIONS)}")
    return sec


def scenario_names(section: str = "5.4") -> tuple[str, ...]:
    """Fault names defined for a section."""
    return tuple(CATALOGUE[_section(section)])


def fault(name: str, section: str = "5.4") -> Fault:
    """A thesis fault by section and name, or a user fault from a ``.toml`` path."""
    sec = _section(section)
    s = str(name)
    if s.endswith(".toml"):
        return load_fault(s)
    try:
        return CATALOGUE[sec][s]
    except KeyError:
        known = ", ".join(CATALOGUE[sec])
        raise InputError("scenario", f"unknown scenario {s!r} in section {sec}; known: {known} "
                                     "(or a .toml fault file)") from None


def disturbance(name: str) -> Disturbance:
    """A thesis robustness disturbance: w1, w2, w1+w2 (§5.4), v (§5.5)."""
    try:
        return DISTURBANCES[str(name)]
    except KeyError:
        raise InputError("disturbance", f"unknown disturbance {name!r}; known: "
                                        f"{', '.join(DISTURBANCES)}") from None


def scenario(name: str, section: str = "5.4", *, disturbance_name: str | None = None,
             a_variation: float | None = None, a_variation_mode: str = "dynamics",
             driver_amplitude: float | None = None, V: float | None = None,
             channel: int | None = None) -> Scenario:
    """The closed-loop scenario of a thesis section (defaults as printed, see docs).

    ``name``: a fault of :data:`CATALOGUE` [section] or a ``.toml`` fault file.
    ``channel``: the actuator the fault hits (None: the fault's own, default the first).
    ``disturbance_name``: w1, w2, w1+w2, v. ``a_variation``: relative change of A
    (§5.5: 0.05, 0.15, 0.25). ``driver_amplitude``: Ch. 4 uses 6, 16, 22 N·m.
    """
    sec = _section(section)
    flt = fault(name, sec)
    if channel is not None:
        if isinstance(channel, bool) or not isinstance(channel, int) or channel < 0:
            raise InputError("channel", f"must be an integer >= 0, got {channel!r}")
        flt = replace(flt, channel=channel)
    speed = _SECTION_V[sec] if V is None else float(V)
    if not math.isfinite(speed) or speed <= 0:
        raise InputError("V", f"must be a finite speed > 0 m/s, got {V!r}")
    notes: list[str] = []
    ref: Driver | ConstantReference = driver_for_section(sec, V=speed, amplitude=driver_amplitude)
    dist = disturbance(disturbance_name) if disturbance_name else None
    var = 0.0
    use_vehicle = True
    if flt.name == "table5-3":
        ref = ConstantReference(0.2)
        dist = dist or DISTURBANCES["v"]
        var = 0.05
        use_vehicle = False
        notes.append("Table 5-3 also uses N_y = 6, N_u = 2 (controller settings)")
        notes.append("no vehicle/τ_a by default: r = 0.2 rad at 12 m/s would need ≈ 650 N·m of "
                     "aligning torque (≈ 7.5 V > 2.5 V); pass a vehicle to include it")
    if a_variation is not None:
        try:
            var = float(a_variation)
        except (TypeError, ValueError):
            raise InputError("a_variation", f"must be a number, got {a_variation!r}") from None
        if not math.isfinite(var) or var <= -1:
            raise InputError("a_variation", f"must be a finite number > -1, got {a_variation!r}")
    if a_variation_mode not in ("all", "dynamics"):
        raise InputError("a_variation_mode", f"must be 'all' or 'dynamics', got "
                                             f"{a_variation_mode!r}")
    return Scenario(name=flt.name, section=sec, fault=flt, V=speed, reference=ref,
                    disturbance=dist, a_variation=var, a_variation_mode=a_variation_mode,
                    duration=_SECTION_DURATION[sec], use_vehicle=use_vehicle,
                    description=flt.description,
                    notes=tuple(notes))


def vary_A(plant: Any, rho: float, mode: str = "dynamics") -> Any:
    """The plant with A → (1 + ρ)A (§5.5 "parameter variations of A").

    ``mode="all"`` scales every entry (literal reading); ``"dynamics"`` (default) leaves the
    pure kinematic rows (a single entry 1, e.g. d δ_f/dt = δ̇_f) unchanged, which for sbw2
    scales only −b/J.
    """
    if mode not in ("all", "dynamics"):
        raise InputError("a_variation_mode", f"must be 'all' or 'dynamics', got {mode!r}")
    A = np.array(plant.A, dtype=float)
    scale = np.full(A.shape, 1.0 + rho)
    if mode == "dynamics":
        for i, row in enumerate(A):
            nz = np.flatnonzero(row)
            if nz.size == 1 and row[nz[0]] == 1.0:
                scale[i] = 1.0
    if rho == 0:
        return plant
    return replace(plant, A=A * scale, name=f"{plant.name}(A{rho:+.0%},{mode})")


# ----------------------------------------------------------------------------------------------
# user faults (TOML)

_TERM_KEYS = {"step": ({"amplitude"}, {"start", "end"}),
              "pulse": ({"amplitude", "times"}, set()),
              "sine": ({"amplitude"}, {"offset", "omega", "phase", "start", "end"}),
              "ramp": ({"amplitude", "start", "end"}, set()),
              "linear": ({"slope"}, {"start", "end"})}


def _num(value: Any, field_name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(field_name, f"must be a number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not field_name.endswith(".end")):
        raise InputError(field_name, f"must be finite, got {value!r}")
    return v


def _term_from_dict(d: Any, where: str) -> Term:
    if not isinstance(d, Mapping):
        raise InputError(where, "must be a table with a 'shape' key")
    shape = d.get("shape")
    if shape not in SHAPES:
        raise InputError(f"{where}.shape", f"must be one of {', '.join(SHAPES)}, got {shape!r}")
    required, optional = _TERM_KEYS[shape]
    check_keys(d, ("shape", *sorted(required | optional)), where)
    for key in sorted(required):
        if key not in d:
            raise InputError(f"{where}.{key}", f"missing (required for shape '{shape}')")
    kw: dict[str, Any] = {"shape": shape}
    for key, val in d.items():
        if key == "shape":
            continue
        if key == "times":
            if not isinstance(val, list) or not val:
                raise InputError(f"{where}.times", "must be a non-empty list of times [s]")
            kw["times"] = tuple(_num(v, f"{where}.times[{i}]") for i, v in enumerate(val))
        else:
            kw[key] = _num(val, f"{where}.{key}")
    term = Term(**kw)
    if term.end < term.start or (shape == "ramp" and term.end <= term.start):
        raise InputError(f"{where}.end", f"must be {'>' if shape == 'ramp' else '>='} start "
                                         f"({term.start}), got {term.end}")
    if shape == "sine" and term.omega < 0:
        raise InputError(f"{where}.omega", f"must be >= 0 rad/s, got {term.omega}")
    return term


def fault_from_dict(data: Mapping[str, Any], source: str = "") -> Fault:
    """Build a user fault from a parsed TOML mapping (format: docs/simulation.md §5.3).

    Keys: ``name`` (str, required), ``description`` (str), ``channel`` (int ≥ 0, the actuator
    hit, default 0), ``[[additive]]`` and ``[[effectiveness]]`` arrays of terms, each with
    ``shape`` in :data:`SHAPES` and its numbers.
    """
    if not isinstance(data, Mapping):
        raise InputError("fault", "must be a table")
    check_keys(data, ("name", "description", "channel", "additive", "effectiveness"))
    channel = data.get("channel", 0)
    if isinstance(channel, bool) or not isinstance(channel, int) or channel < 0:
        raise InputError("channel", f"must be an integer >= 0 (0: the first actuator), got "
                                    f"{channel!r}")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise InputError("name", "missing or not a non-empty string")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise InputError("description", "must be a string")
    parts: dict[str, tuple[Term, ...]] = {}
    for key in ("additive", "effectiveness"):
        raw = data.get(key, [])
        if not isinstance(raw, list):
            raise InputError(key, f"must be an array of tables ([[{key}]])")
        parts[key] = tuple(_term_from_dict(d, f"{key}[{i}]") for i, d in enumerate(raw))
    if not parts["additive"] and not parts["effectiveness"]:
        raise InputError("additive", "a fault needs at least one [[additive]] or "
                                     "[[effectiveness]] term")
    return Fault(name=name, section="user", description=desc, source=source or "user file",
                 additive=parts["additive"], effectiveness=parts["effectiveness"],
                 channel=channel)


def load_fault(path: str | Path) -> Fault:
    """Read a user fault TOML file; errors name the offending field."""
    p = Path(path)
    data = read_toml(p, "scenario", what="fault file")
    return fault_from_dict(data, source=str(p))


FaultFunction = Callable[[np.ndarray, float], np.ndarray]

CATALOGUE.update(_catalogue())
DISTURBANCES.update(_disturbances())
