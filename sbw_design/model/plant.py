"""Steer-by-wire plant models: the frozen :class:`Plant`, the built-in models and TOML loading.

Continuous-time LTI model (thesis (4-1)/(4-2), from the front-wheel model (3-10))::

    ẋ = A x + B u + E f + Bt τ,   y = C x

with u the front-wheel motor command voltage [V], f an actuator fault in the input channel
(E defaults to B, i.e. an additive input fault [V]), τ the load torque at the road wheel
[N·m] (self-aligning torque τ_a plus Coulomb friction τ_f, both entering with a minus sign,
(3-10)), y the front-wheel angle δ_f [rad].

Built-ins:

* ``sbw2``: the identified model (3-10), x = [δ̇_f, δ_f], J = 2.55 kg·m², b = 12.80 N·m·s/rad,
  H = 86 N·m/V, F_c = 2.8 N·m.
* ``sbw6``: our own 6-state actuation chain (motor, rack and road wheel on two compliances).
  The thesis gives no such model; every value is an assumption documented in
  :data:`SBW6_PARAMS`, chosen so that its low-frequency response equals sbw2's identified J, b, H.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sbw_design.errors import PlantError
from sbw_design.io import check_keys, read_toml, reject_bools

__all__ = [
    "Param",
    "Plant",
    "BUILTIN_NAMES",
    "builtin",
    "load_plant",
    "plant_from_toml",
    "plant_from_dict",
    "plant_record",
    "plant_from_record",
    "first_difference",
    "sbw2",
    "sbw6",
    "SBW2_PARAMS",
    "SBW6_PARAMS",
]


@dataclass(frozen=True)
class Param:
    """A physical parameter with its unit and where its value comes from."""

    name: str
    value: float
    unit: str
    source: str


def _matrix(value: Any, field_name: str) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        reject_bools(value, field_name, PlantError)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PlantError(field_name, f"not a numeric matrix ({exc})") from None
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1) if field_name.endswith(("B", "E", "Bt")) else arr.reshape(1, -1)
    if arr.ndim != 2 or arr.size == 0:
        raise PlantError(field_name, f"must be a non-empty 2-D matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PlantError(field_name, "contains non-finite numbers (nan or inf)")
    return arr


@dataclass(frozen=True)
class Plant:
    """Continuous-time LTI plant ẋ = A x + B u + E f + Bt τ, y = C x (SI units, rad).

    Use :meth:`create` (validates) rather than the raw constructor.
    """

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    Bt: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    state_units: tuple[str, ...] = ()
    description: str = ""
    params: tuple[Param, ...] = ()
    friction: float = 0.0
    uncertainty: Mapping[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def create(
        cls,
        name: str,
        A: Any,
        B: Any,
        C: Any,
        E: Any | None = None,
        Bt: Any | None = None,
        *,
        states: Sequence[str] | None = None,
        inputs: Sequence[str] | None = None,
        outputs: Sequence[str] | None = None,
        state_units: Sequence[str] | None = None,
        description: str = "",
        params: Sequence[Param] = (),
        friction: float = 0.0,
        uncertainty: Mapping[str, Any] | None = None,
        prefix: str = "",
    ) -> Plant:
        """Validate shapes and finiteness and build a plant; ``prefix`` qualifies field names."""
        A_ = _matrix(A, f"{prefix}A")
        n = A_.shape[0]
        if A_.shape != (n, n):
            raise PlantError(f"{prefix}A", f"must be square, got shape {A_.shape}")
        B_ = _matrix(B, f"{prefix}B")
        if B_.shape[0] != n:
            raise PlantError(f"{prefix}B", f"must have {n} rows (A is {n}x{n}), got {B_.shape}")
        C_ = _matrix(C, f"{prefix}C")
        if C_.shape[1] != n:
            raise PlantError(f"{prefix}C", f"must have {n} columns (A is {n}x{n}), got {C_.shape}")
        if not np.any(B_):
            raise PlantError(f"{prefix}B", "is zero: the input has no authority over the states "
                                           "(nothing to control)")
        if not np.any(C_):
            raise PlantError(f"{prefix}C", "is zero: no state is measured (nothing to observe)")
        E_ = B_.copy() if E is None else _matrix(E, f"{prefix}E")
        if E_.shape[0] != n:
            raise PlantError(f"{prefix}E", f"must have {n} rows (A is {n}x{n}), got {E_.shape}")
        Bt_ = np.zeros((n, 1)) if Bt is None else _matrix(Bt, f"{prefix}Bt")
        if Bt_.shape[0] != n:
            raise PlantError(f"{prefix}Bt", f"must have {n} rows (A is {n}x{n}), got {Bt_.shape}")
        st = tuple(states) if states is not None else tuple(f"x{i + 1}" for i in range(n))
        m, ny = B_.shape[1], C_.shape[0]
        ins = tuple(inputs) if inputs is not None else tuple(f"u{i + 1}" for i in range(m))
        outs = tuple(outputs) if outputs is not None else tuple(f"y{i + 1}" for i in range(ny))
        for fname, names, size in (("states", st, n), ("inputs", ins, B_.shape[1]),
                                   ("outputs", outs, C_.shape[0])):
            if len(names) != size:
                raise PlantError(fname, f"has {len(names)} names but the matrices imply {size}")
            if not all(isinstance(s, str) and s for s in names):
                raise PlantError(fname, "must be a list of non-empty strings")
        units = tuple(state_units) if state_units else ()
        if units and len(units) != n:
            raise PlantError("state_units", f"has {len(units)} entries, expected {n}")
        if not isinstance(name, str) or not name.strip():
            raise PlantError("name", f"must be a non-empty string, got {name!r}")
        if not isinstance(description, str):
            raise PlantError("description", "must be a string")
        if units and not all(isinstance(u, str) for u in units):
            raise PlantError("state_units", "must be a list of strings")
        if isinstance(friction, bool) or not isinstance(friction, int | float):
            raise PlantError("friction", f"must be a number (N·m), got {friction!r}")
        if not math.isfinite(friction) or friction < 0:
            raise PlantError("friction", f"must be a finite number >= 0, got {friction}")
        unc = {k: _matrix(v, f"uncertainty.{k}") for k, v in (uncertainty or {}).items()}
        return cls(name=name, A=A_, B=B_, C=C_, E=E_, Bt=Bt_, states=st, inputs=ins,
                   outputs=outs, state_units=units, description=description,
                   params=tuple(params), friction=float(friction), uncertainty=unc)

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    def param(self, name: str) -> float:
        """Value of a named physical parameter (KeyError if absent)."""
        for p in self.params:
            if p.name == name:
                return p.value
        raise KeyError(name)

    def to_statespace(self) -> Any:
        """``control.StateSpace(A, B, C, 0)`` from u to y (python-control interop)."""
        import control

        D = np.zeros((self.C.shape[0], self.B.shape[1]))
        return control.ss(self.A, self.B, self.C, D, inputs=list(self.inputs),
                          outputs=list(self.outputs), states=list(self.states), name=self.name)

    @classmethod
    def from_statespace(cls, sys: Any, name: str | None = None, E: Any | None = None) -> Plant:
        """Build a plant from a continuous ``control.StateSpace`` (D must be zero)."""
        if getattr(sys, "dt", 0) not in (0, None):
            raise PlantError("sys.dt", "must be a continuous-time system (dt = 0)")
        if np.any(np.asarray(sys.D) != 0):
            raise PlantError("sys.D", "must be zero (no direct feedthrough in an SbW actuator)")
        return cls.create(name or str(getattr(sys, "name", "statespace")), sys.A, sys.B, sys.C, E,
                          states=list(sys.state_labels), inputs=list(sys.input_labels),
                          outputs=list(sys.output_labels))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict: name, states, inputs, outputs and the continuous matrices."""
        return {"name": self.name, "states": list(self.states), "inputs": list(self.inputs),
                "outputs": list(self.outputs), "A": self.A.tolist(), "B": self.B.tolist(),
                "C": self.C.tolist(), "E": self.E.tolist()}


#: keys of a plant record in a gain file (schema v2, docs/formats.md): every Plant field
RECORD_KEYS = ("name", "description", "states", "inputs", "outputs", "state_units", "friction",
               "params", "continuous", "uncertainty")
PARAM_KEYS = ("name", "value", "unit", "source")


def plant_record(p: Plant) -> dict[str, Any]:
    """Every field of ``p`` as JSON-able data (the ``plant`` object of a v2 gain file)."""
    return {"name": p.name, "description": p.description, "states": list(p.states),
            "inputs": list(p.inputs), "outputs": list(p.outputs),
            "state_units": list(p.state_units), "friction": float(p.friction),
            "params": [{"name": q.name, "value": float(q.value), "unit": q.unit,
                        "source": q.source} for q in p.params],
            "continuous": {k: getattr(p, k).tolist() for k in CONTINUOUS_KEYS},
            "uncertainty": {k: np.asarray(v).tolist() for k, v in p.uncertainty.items()}}


def _strings(value: Any, field_name: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise PlantError(field_name, "must be a list of non-empty strings")
    return value


def plant_from_record(d: Any, where: str = "plant") -> Plant:
    """Inverse of :func:`plant_record`; every key required, unknown keys refused."""
    if not isinstance(d, Mapping):
        raise PlantError(where, "must be an object (the whole plant)")
    check_keys(d, RECORD_KEYS, where, PlantError, required=RECORD_KEYS)
    cont, unc, params = d["continuous"], d["uncertainty"], d["params"]
    if not isinstance(cont, Mapping):
        raise PlantError(f"{where}.continuous", "must be an object with A, B, C, E, Bt")
    check_keys(cont, CONTINUOUS_KEYS, f"{where}.continuous", PlantError,
               required=CONTINUOUS_KEYS)
    if not isinstance(unc, Mapping):
        raise PlantError(f"{where}.uncertainty", "must be an object ({} or E1, M1, …, M3)")
    check_keys(unc, UNCERTAINTY_KEYS, f"{where}.uncertainty", PlantError)
    if not isinstance(params, list):
        raise PlantError(f"{where}.params", "must be a list of {name, value, unit, source}")
    plist = []
    for i, q in enumerate(params):
        w = f"{where}.params[{i}]"
        if not isinstance(q, Mapping):
            raise PlantError(w, "must be an object")
        check_keys(q, PARAM_KEYS, w, PlantError, required=PARAM_KEYS)
        for key in ("name", "unit", "source"):
            if not isinstance(q[key], str):
                raise PlantError(f"{w}.{key}", "must be a string")
        v = q["value"]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise PlantError(f"{w}.value", f"must be a finite number, got {v!r}")
        plist.append(Param(q["name"], float(v), q["unit"], q["source"]))
    if not isinstance(d["name"], str):
        raise PlantError(f"{where}.name", "must be a non-empty string")
    return Plant.create(
        d["name"], cont["A"], cont["B"], cont["C"], cont["E"], cont["Bt"],
        states=_strings(d["states"], f"{where}.states"),
        inputs=_strings(d["inputs"], f"{where}.inputs"),
        outputs=_strings(d["outputs"], f"{where}.outputs"),
        state_units=(_strings(d["state_units"], f"{where}.state_units")
                     if d["state_units"] else None),
        description=d["description"], params=plist, friction=d["friction"],
        uncertainty=unc or None, prefix=f"{where}.continuous.")


def first_difference(a: Plant, b: Plant, rtol: float = 1e-12) -> str | None:
    """The first field in which plants ``a`` and ``b`` differ (a matrix entry is named with its
    indices, numbers compared to ``rtol``), or None when they are the same plant."""
    order = ("continuous", "uncertainty", "friction")
    ra, rb = ({k: r[k] for k in (*order, *[k for k in r if k not in order])}
              for r in (plant_record(a), plant_record(b)))

    def walk(x: Any, y: Any, path: str) -> str | None:
        if isinstance(x, dict) and isinstance(y, dict):
            for k in list(x) + [k for k in y if k not in x]:
                if k not in x or k not in y:
                    return f"{path}.{k} (present in only one)"
                r = walk(x[k], y[k], f"{path}.{k}")
                if r:
                    return r
            return None
        if isinstance(x, list) and isinstance(y, list):
            if len(x) != len(y):
                return f"{path} (length {len(x)} vs {len(y)})"
            for i, (u, v) in enumerate(zip(x, y, strict=True)):
                r = walk(u, v, f"{path}[{i}]")
                if r:
                    return r
            return None
        if isinstance(x, float | int) and isinstance(y, float | int):
            if abs(x - y) <= rtol * max(abs(x), abs(y)):
                return None
            return f"{path} = {x!r} vs {y!r}"
        return None if x == y else f"{path} = {x!r} vs {y!r}"

    return walk(ra, rb, "plant")


# --------------------------------------------------------------------------------------------
# sbw2: thesis (3-10)
SBW2_PARAMS: tuple[Param, ...] = (
    Param("J", 2.55, "kg·m²", "thesis (3-7), identified"),
    Param("b", 12.80, "N·m·s/rad", "thesis (3-7), identified"),
    Param("H", 86.0, "N·m/V", "thesis (3-3)"),
    Param("F_c", 2.8, "N·m", "thesis (3-8); unit not printed, N·m assumed"),
)


def sbw2() -> Plant:
    """Identified front-wheel model (3-10): J δ̈_f + b δ̇_f + τ_f + τ_a = H u, x = [δ̇_f, δ_f].

    Matrices as reconstructed from thesis §2.3: A = [[-b/J, 0], [1, 0]], B = [[H/J], [0]],
    C = [0, 1], E = B, Bt = [[-1/J], [0]] (τ = τ_a + τ_f in N·m).
    """
    J, b, H, Fc = (p.value for p in SBW2_PARAMS)
    return Plant.create(
        "sbw2",
        A=[[-b / J, 0.0], [1.0, 0.0]],
        B=[[H / J], [0.0]],
        C=[[0.0, 1.0]],
        Bt=[[-1.0 / J], [0.0]],
        states=("front_wheel_rate", "front_wheel_angle"),
        inputs=("motor_voltage",),
        outputs=("front_wheel_angle",),
        state_units=("rad/s", "rad"),
        description="Identified front-wheel model of thesis (3-10) (J=2.55, b=12.80, H=86).",
        params=SBW2_PARAMS,
        friction=Fc,
    )


# --------------------------------------------------------------------------------------------
# sbw6: our actuation chain, three inertias on two compliances, all referred to the road-wheel
# angle through the total ratio N (motor rad per road-wheel rad): θ_m' = θ_motor / N,
# J_m' = N² J_m, b_m' = N² b_m. The motor current is algebraic (L/R ≈ 0.7 ms ≪ any T used):
# as a state it would add a ~1400 rad/s mode that is practically unobservable from δ_f (PBH
# ratio ~1e-12), which makes a 6-gain observer ill-posed. Constraints tying it to sbw2:
#   J_m' + J_p + J_w = J = 2.55,  b_m' + N²K_t²/R + b_p + b_w = b = 12.80,  K_amp N K_t / R = H.
_N = 40.0
_KT = 0.03
_KAMP = 10.0
_R = _KAMP * _N * _KT / 86.0  # so that H = 86 exactly
_JM = 3.0e-4
_BM = 3.0e-4
_JP = 0.27
_BP = 0.5
_EMF = _N**2 * _KT * _KT / _R
SBW6_PARAMS: tuple[Param, ...] = (
    Param("K_amp", _KAMP, "V/V", "assumed: power stage of a 48 V SbW actuator, ±2.5 V -> ±25 V"),
    Param("R", _R, "Ω", "derived: K_amp·N·K_t/H so that the static gain equals thesis H = 86"),
    Param("K_t", _KT, "N·m/A", "assumed: EPS-class motor torque constant (K_e = K_t, SI)"),
    Param("N", _N, "rad/rad", "assumed: motor-to-road-wheel ratio (belt + ball screw + arm)"),
    Param("J_m", _JM, "kg·m²", "assumed: rotor + belt pulley inertia at the motor shaft"),
    Param("b_m", _BM, "N·m·s/rad", "assumed: motor bearing/belt viscous loss at the motor"),
    Param("k_1", 6000.0, "N·m/rad", "assumed: belt/ball-screw compliance, at the road wheel"),
    Param("c_1", 3.0, "N·m·s/rad", "assumed: damping of that compliance"),
    Param("J_p", _JP, "kg·m²", "assumed: rack and pinion inertia referred to the road wheel"),
    Param("b_p", _BP, "N·m·s/rad", "assumed: rack viscous friction referred to the road wheel"),
    Param("k_2", 3000.0, "N·m/rad", "assumed: tie-rod/knuckle compliance (resonance ≈ 11 Hz)"),
    Param("c_2", 6.0, "N·m·s/rad", "assumed: damping of that compliance"),
    Param("J_w", 2.55 - _N**2 * _JM - _JP, "kg·m²",
          "derived: J − N²J_m − J_p so that the total inertia is thesis J = 2.55"),
    Param("b_w", 12.80 - _N**2 * _BM - _EMF - _BP, "N·m·s/rad",
          "derived: b − N²b_m − N²K_t²/R − b_p so that the total damping is thesis b = 12.80"),
    Param("F_c", 2.8, "N·m", "thesis (3-8), applied at the road wheel as in sbw2"),
)


def sbw6() -> Plant:
    """Six-state front-wheel actuation chain (ours; the thesis never gives its 6-state model).

    Motor, rack and road wheel on two compliances, every angle referred to the road wheel::

        x = [ω_m, θ_m, ω_p, θ_p, δ̇_f, δ_f]
        J_m' ω̇_m = H u − (b_m' + N²K_t K_e/R) ω_m − k_1(θ_m − θ_p) − c_1(ω_m − ω_p)
        J_p  ω̇_p = k_1(θ_m − θ_p) + c_1(ω_m − ω_p) − k_2(θ_p − δ_f) − c_2(ω_p − δ̇_f) − b_p ω_p
        J_w  δ̈_f = k_2(θ_p − δ_f) + c_2(ω_p − δ̇_f) − b_w δ̇_f − τ
        y = δ_f,   H = K_amp N K_t / R  [N·m/V]

    At low frequency δ_f/u → H / (s (J s + b)) with sbw2's J, b, H; resonances near 11 and
    33 Hz. Every value and its source is in :data:`SBW6_PARAMS`.
    """
    p = {q.name: q.value for q in SBW6_PARAMS}
    N, Kt, R = p["N"], p["K_t"], p["R"]
    H = p["K_amp"] * N * Kt / R
    Jm, bm = N**2 * p["J_m"], N**2 * p["b_m"] + N**2 * Kt * Kt / R
    Jp, bp, Jw, bw = p["J_p"], p["b_p"], p["J_w"], p["b_w"]
    k1, c1, k2, c2 = p["k_1"], p["c_1"], p["k_2"], p["c_2"]
    A = np.array([
        [-(bm + c1) / Jm, -k1 / Jm, c1 / Jm, k1 / Jm, 0, 0],
        [1, 0, 0, 0, 0, 0],
        [c1 / Jp, k1 / Jp, -(c1 + c2 + bp) / Jp, -(k1 + k2) / Jp, c2 / Jp, k2 / Jp],
        [0, 0, 1, 0, 0, 0],
        [0, 0, c2 / Jw, k2 / Jw, -(c2 + bw) / Jw, -k2 / Jw],
        [0, 0, 0, 0, 1, 0],
    ])
    B = np.array([[H / Jm], [0], [0], [0], [0], [0]])
    return Plant.create(
        "sbw6", A, B, C=[[0, 0, 0, 0, 0, 1.0]], Bt=[[0], [0], [0], [0], [-1 / Jw], [0]],
        states=("motor_rate", "motor_angle", "rack_rate", "rack_angle",
                "front_wheel_rate", "front_wheel_angle"),
        inputs=("motor_voltage",), outputs=("front_wheel_angle",),
        state_units=("rad/s", "rad", "rad/s", "rad", "rad/s", "rad"),
        description="Six-state actuation chain (ours): motor, rack and road wheel on two "
                    "compliances; low-frequency response equal to sbw2.",
        params=SBW6_PARAMS, friction=p["F_c"],
    )


_BUILTINS = {"sbw2": sbw2, "sbw6": sbw6}
BUILTIN_NAMES: tuple[str, ...] = tuple(_BUILTINS)


def builtin(name: str) -> Plant:
    """A built-in plant by name (``sbw2``, ``sbw6``)."""
    try:
        return _BUILTINS[name]()
    except KeyError:
        raise PlantError("plant", f"unknown built-in plant {name!r}; known: "
                         f"{', '.join(BUILTIN_NAMES)} (or give a path to a .toml file)") from None


def plant_from_toml(path: str | Path) -> Plant:
    """Load a plant TOML file (format in docs/formats.md); errors name the offending field."""
    data = read_toml(path, "plant", error=PlantError)
    return plant_from_dict(data)


#: keys of a plant TOML file (docs/formats.md) and of its tables
PLANT_KEYS = ("name", "description", "states", "inputs", "outputs", "state_units", "friction",
              "continuous", "uncertainty")
CONTINUOUS_KEYS = ("A", "B", "C", "E", "Bt")
UNCERTAINTY_KEYS = ("E1", "M1", "E2", "M2", "E3", "M3")


def plant_from_dict(data: Mapping[str, Any]) -> Plant:
    """Build a plant from the parsed TOML mapping; unknown keys at any level are refused with
    the nearest valid spelling."""
    check_keys(data, PLANT_KEYS, error=PlantError)
    for key in ("name", "continuous"):
        if key not in data:
            raise PlantError(key, "missing (required key of a plant file)")
    cont = data["continuous"]
    if not isinstance(cont, Mapping):
        raise PlantError("continuous", "must be a table with A, B, C (and optional E, Bt)")
    for key in ("A", "B", "C"):
        if key not in cont:
            raise PlantError(f"continuous.{key}", "missing (required matrix)")
    check_keys(cont, CONTINUOUS_KEYS, "continuous", PlantError)
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise PlantError("name", "must be a non-empty string")
    friction = data.get("friction", 0.0)
    if isinstance(friction, bool) or not isinstance(friction, int | float):
        raise PlantError("friction", "must be a number (Coulomb friction, N·m)")
    unc = data.get("uncertainty")
    if unc is not None and not isinstance(unc, Mapping):
        raise PlantError("uncertainty", "must be a table of matrices E1, M1, E2, M2, E3, M3")
    if unc is not None:
        check_keys(unc, UNCERTAINTY_KEYS, "uncertainty", PlantError, required=UNCERTAINTY_KEYS,
                   missing="missing (all six matrices are required when the table is present)")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise PlantError("description", "must be a string")
    for key in ("states", "inputs", "outputs", "state_units"):
        if key in data and not isinstance(data[key], list):
            raise PlantError(key, "must be a list of strings")
    return Plant.create(
        name, cont["A"], cont["B"], cont["C"], cont.get("E"), cont.get("Bt"),
        states=data.get("states"), inputs=data.get("inputs"), outputs=data.get("outputs"),
        state_units=data.get("state_units"), description=desc,
        friction=friction, uncertainty=unc, prefix="continuous.",
    )


def load_plant(spec: str | Path) -> Plant:
    """A built-in name or a path to a plant TOML file."""
    s = str(spec)
    if s in _BUILTINS:
        return builtin(s)
    if s.endswith(".toml") or Path(s).exists():
        return plant_from_toml(s)
    return builtin(s)
