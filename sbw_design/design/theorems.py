"""The theorem registry: one :class:`TheoremSpec` per LMI theorem, read by everything else.

A spec says what a theorem *is*: its gains and their shapes, its forms, the error-dynamics
matrix its certificate is about (thesis (5-3)/(5-4), (5-71)–(5-73), (5-87)–(5-95)), the numpy
certificate check (:mod:`lmi.certificate`), the error-dynamics blocks whose Lyapunov matrices
the verifier recomputes, the structural proof that the printed form is infeasible, the
synthesis entry points (printed, repaired, compiled sweep problem), its equations and title,
the controllers that use its gains and the derived quantities it reports (the θ-bias f̂/f of
Theorem 5.1). Adding a theorem is one :func:`register` call; synthesis, gain files,
verification, the controllers, the word-length study and the report look it up here.

All callables are pure functions of numpy arrays (a δ-model with ``A, B, C, E, T`` and a gain
mapping); units: T in s, decay in 1/s, gains δ-domain as in gain files.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lmi import certificate as cert
from lmi import theorem51, theorem52, theorem53
from lmi.core import Design
from lmi.exceptions import InfeasibleByConstruction
from lmi.uncertainty import Uncertainty
from sbw_design.errors import InputError

__all__ = ["Dims", "Uses", "Block", "SynthArgs", "TheoremSpec", "register", "unregister",
           "registered", "get", "keys", "specs", "for_controller", "controllers_of"]


@dataclass(frozen=True)
class Dims:
    """Sizes of a plant: n states, m inputs, p outputs, q faults (columns of E)."""

    n: int
    m: int
    p: int
    q: int

    @staticmethod
    def of(model: Any) -> Dims:
        A, B, C, E = (np.atleast_2d(np.asarray(getattr(model, k), dtype=float))
                      for k in ("A", "B", "C", "E"))
        return Dims(A.shape[0], B.shape[1], C.shape[0], E.shape[1])


@dataclass(frozen=True)
class Uses:
    """A controller (and scheme) built from this theorem's gains, and the gains it reads."""

    controller: str
    scheme: str
    gains: tuple[str, ...]


@dataclass(frozen=True)
class Block:
    """A diagonal block of the error dynamics with its own Lyapunov function.

    ``A``: the block's δ-domain matrix; ``kind``: "primal" (V = eᵀPe, the observer LMIs) or
    "dual" (X = P⁻¹, the state-feedback LMIs); ``name``: the key of the Lyapunov matrix in the
    theorem's certificate ("P_o", "X"); ``eps``: key of the Lemma-5.4 multiplier of the robust
    form (None when the block has no robust form).
    """

    name: str
    A: np.ndarray
    kind: str
    eps: str | None = None


@dataclass(frozen=True)
class SynthArgs:
    """Resolved design settings handed to a spec's synthesis callables.

    decay α [1/s]; theta θ [1/s] (theorems with a leak); operator "delta" | "shift"; margin
    None = solver default; seed/n_samples of the sampled robustness check; uncertainty of
    robust theorems (None otherwise).
    """

    solver: str = "clarabel"
    margin: float | None = None
    decay: float = 1.0
    theta: float = theorem51.THETA_THESIS
    operator: str = "delta"
    seed: int = 0
    n_samples: int = 200
    uncertainty: Uncertainty | None = None

    @property
    def kw(self) -> dict[str, Any]:
        return {"solver": self.solver, "margin": self.margin}


GainMap = Mapping[str, Any]


def _none(*_args: Any, **_kw: Any) -> dict[str, float]:
    return {}


@dataclass(frozen=True)
class TheoremSpec:
    """Everything about one theorem (see the module docstring); frozen, callables inside.

    Callables (model: anything with A, B, C, E, T as δ-model arrays; g: gains by name):

    * ``gain_shapes(dims) -> {name: (rows, cols)}``;
    * ``error_matrix(model, g) -> A_err``;
    * ``check(model, g, *, lyapunov, decay, uncertainty, rng, n_samples) -> Certificate``:
      the certificate (δ-stability of A_err; the theorem's LMIs at ``lyapunov`` if given);
    * ``blocks(model, g) -> tuple[Block, ...]``: the block-triangular parts of A_err;
    * ``printed_obstruction(T, settings) -> str | None``: structural infeasibility proof;
    * ``synth_printed`` / ``synth_repaired(model, T, args) -> Design``;
    * ``compile_repaired(model, args) -> problem`` and ``design_compiled(problem, model, T,
      args) -> Design``: a compiled problem re-solved over T (sweeps); None: no compiled form;
    * ``derived(model, g) -> {name: value}``: reported quantities (5.1: f̂/f).
    """

    key: str
    title: str
    section: str
    equations: Mapping[str, str]
    gain_names: tuple[str, ...]
    gain_shapes: Callable[[Dims], dict[str, tuple[int, int]]]
    error_matrix: Callable[[Any, GainMap], np.ndarray]
    check: Callable[..., cert.Certificate]
    blocks: Callable[[Any, GainMap], tuple[Block, ...]]
    printed_obstruction: Callable[[float, Mapping[str, Any]], str | None]
    synth_printed: Callable[[Any, float, SynthArgs], Design]
    synth_repaired: Callable[[Any, float, SynthArgs], Design]
    uses: tuple[Uses, ...] = ()
    compile_repaired: Callable[[Any, SynthArgs], Any] | None = None
    design_compiled: Callable[[Any, Any, float, SynthArgs], Design] | None = None
    forms: tuple[str, ...] = ("repaired", "printed")
    operators: tuple[str, ...] = ("delta",)
    fault_through_B: bool = False
    has_theta: bool = False
    robust: bool = False
    derived: Callable[[Any, GainMap], dict[str, float]] = _none
    gain_aliases: Mapping[str, str] = field(default_factory=dict)
    printed_expected_infeasible: bool = True

    def canonical(self, gains: GainMap) -> dict[str, np.ndarray]:
        """``gains`` with program-side names mapped to this theorem's (``gain_aliases``)."""
        out = {self.gain_aliases.get(k, k): np.atleast_2d(np.asarray(v, dtype=float))
               for k, v in gains.items()}
        return {k: out[k] for k in self.gain_names if k in out}


_REGISTRY: dict[str, TheoremSpec] = {}


def register(spec: TheoremSpec) -> TheoremSpec:
    """Add ``spec`` (a key may be registered once)."""
    if spec.key in _REGISTRY:
        raise ValueError(f"theorem {spec.key!r} is already registered")
    _REGISTRY[spec.key] = spec
    return spec


def unregister(key: str) -> None:
    """Remove a registered theorem (tests registering toy theorems)."""
    _REGISTRY.pop(key, None)


@contextmanager
def registered(spec: TheoremSpec) -> Iterator[TheoremSpec]:
    """``with registered(spec):`` the theorem is available inside the block only."""
    register(spec)
    try:
        yield spec
    finally:
        unregister(spec.key)


def keys() -> tuple[str, ...]:
    """Registered theorem keys, in registration order."""
    return tuple(_REGISTRY)


def specs() -> tuple[TheoremSpec, ...]:
    return tuple(_REGISTRY.values())


def get(key: Any, field_name: str = "theorem") -> TheoremSpec:
    """The spec of ``key``; InputError naming ``field_name`` (and the nearest key) otherwise."""
    if isinstance(key, str) and key in _REGISTRY:
        return _REGISTRY[key]
    near = difflib.get_close_matches(str(key), list(_REGISTRY), n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    raise InputError(field_name, f"unknown theorem {key!r} (known: {', '.join(_REGISTRY)})"
                                 f"{hint}")


def for_controller(controller: str, scheme: str) -> tuple[TheoremSpec, Uses] | None:
    """The theorem whose gains ``controller`` (``scheme``) is built from, or None."""
    for spec in _REGISTRY.values():
        for u in spec.uses:
            if u.controller == controller and u.scheme == scheme:
                return spec, u
    return None


def controllers_of(key: str) -> tuple[Uses, ...]:
    return get(key).uses


# --------------------------------------------------------------------------------------------
# the three thesis theorems


def _theta(g: GainMap) -> float:
    return float(np.asarray(g["theta"], dtype=float).ravel()[0])


def _obstruction(fn: Callable[[], None]) -> str | None:
    try:
        fn()
    except InfeasibleByConstruction as exc:
        return str(exc)
    return None


def _fault_gain_blocks(model: Any, g: GainMap, fault: str, robust: bool) -> tuple[Block, ...]:
    Ad, Bd, Cd = (np.atleast_2d(np.asarray(getattr(model, k), dtype=float)) for k in "ABC")
    n, m = Bd.shape
    K = np.asarray(g["K"], dtype=float).reshape(m, n)
    Ao, Co = cert.augmented_observer(Ad, Bd, Cd)
    La = np.vstack([np.asarray(g["L"], dtype=float).reshape(n, -1),
                    np.asarray(g[fault], dtype=float).reshape(m, -1)])
    return (Block("X", Ad - Bd @ K, "dual", "eps_K" if robust else None),
            Block("P_o", Ao - La @ Co, "primal", "eps_o" if robust else None))


def _check51(model: Any, g: GainMap, *, lyapunov: Any = None, decay: float = 0.0,
             **_: Any) -> cert.Certificate:
    return cert.check_theorem51(model.A, model.C, model.E, model.T, g["L"], g["Gamma"],
                                _theta(g), lyapunov=lyapunov if lyapunov and "P_o" in lyapunov
                                else None, decay=decay)


def _blocks51(model: Any, g: GainMap) -> tuple[Block, ...]:
    return (Block("P_o", _err51(model, g), "primal"),)


def _err51(model: Any, g: GainMap) -> np.ndarray:
    return cert.error_matrix_51(model.A, model.C, model.E, g["L"], g["Gamma"], _theta(g))


def _compile51(model: Any, a: SynthArgs) -> Any:
    return theorem51.Repaired51(model.C, np.atleast_2d(model.E).shape[1], theta=a.theta,
                                decay=a.decay, operator=a.operator, **a.kw)


THEOREM_51 = TheoremSpec(
    key="5.1", title="Theorem 5.1: δ-domain fault-estimation observer (§5.3)", section="5.3",
    equations={"observer": "(5-3)", "error": "(5-3)", "lmi": "(5-5)"},
    gain_names=("L", "Gamma", "theta"),
    gain_shapes=lambda d: {"L": (d.n, d.p), "Gamma": (d.q, d.p), "theta": (1, 1)},
    error_matrix=_err51, check=_check51, blocks=_blocks51,
    printed_obstruction=lambda T, s: _obstruction(lambda: theorem51.structural_check(
        T, float((s.get("eps") or theorem51.EPS_THESIS)[2]))),
    synth_printed=lambda m, T, a: theorem51.printed(m.A, m.B, m.C, m.E, T, theta=a.theta,
                                                    **a.kw),
    synth_repaired=lambda m, T, a: theorem51.repaired(m.A, m.B, m.C, m.E, T, theta=a.theta,
                                                      decay=a.decay, operator=a.operator,
                                                      **a.kw),
    compile_repaired=_compile51,
    design_compiled=lambda c, m, T, a: c.design(m.A, m.C, m.E, T),
    uses=(Uses("delta-mpc", "5.3", ("L", "Gamma", "theta")),
          Uses("q-mpc", "5.3", ("L", "Gamma", "theta")),
          Uses("classic-mpc", "5.3", ("L",))),
    operators=("delta", "shift"), has_theta=True,
    derived=lambda m, g: {"fault_estimate_dc_gain": cert.fault_estimate_dc_gain_51(
        m.A, m.C, m.E, g["L"], g["Gamma"], _theta(g))},
)


def _err52(model: Any, g: GainMap, fault: str = "G") -> np.ndarray:
    return cert.error_matrix_52(model.A, model.B, model.C, g["K"], g["L"], g[fault])


THEOREM_52 = TheoremSpec(
    key="5.2", title="Theorem 5.2: observer + FTC law (5-41) (§5.4)", section="5.4",
    equations={"observer": "(5-40)", "law": "(5-41)", "error": "(5-40), (5-41)",
               "lmi": "(5-76)"},
    gain_names=("K", "L", "G"),
    gain_shapes=lambda d: {"K": (d.m, d.n), "L": (d.n, d.p), "G": (d.m, d.p)},
    error_matrix=_err52,
    check=lambda m, g, *, lyapunov=None, decay=0.0, **_: cert.check_theorem52(
        m.A, m.B, m.C, m.T, g["K"], g["L"], g["G"], lyapunov=lyapunov, decay=decay),
    blocks=lambda m, g: _fault_gain_blocks(m, g, "G", robust=False),
    printed_obstruction=lambda T, s: _obstruction(lambda: theorem52.structural_check(T)),
    synth_printed=lambda m, T, a: theorem52.printed(m.A, m.B, m.C, None, T, **a.kw),
    synth_repaired=lambda m, T, a: theorem52.repaired(m.A, m.B, m.C, None, T, decay=a.decay,
                                                      operator=a.operator, **a.kw),
    compile_repaired=lambda m, a: theorem52.Repaired52(
        m.C, np.atleast_2d(m.B).shape[1], decay=a.decay, operator=a.operator, **a.kw),
    design_compiled=lambda c, m, T, a: c.design(m.A, m.B, m.C, T),
    uses=(Uses("delta-mpc", "5.4", ("K", "L", "G")), Uses("q-mpc", "5.4", ("K", "L", "G")),
          Uses("classic-mpc", "5.4", ("L",))),
    operators=("delta", "shift"), fault_through_B=True,
)


def _check53(m: Any, g: GainMap, *, lyapunov: Any = None, decay: float = 0.0,
             uncertainty: Uncertainty | None = None, rng: np.random.Generator | None = None,
             n_samples: int = 200) -> cert.Certificate:
    return cert.check_theorem53(m.A, m.B, m.C, m.T, g["K"], g["L"], g["H"],
                                uncertainty=uncertainty, lyapunov=lyapunov, decay=decay,
                                rng=rng, n_samples=n_samples)


THEOREM_53 = TheoremSpec(
    key="5.3", title="Theorem 5.3: non-fragile observer + FTC under gain perturbations (§5.5)",
    section="5.5",
    equations={"observer": "(5-87)", "law": "(5-89)", "error": "(5-87)–(5-95)",
               "lmi": "(5-96)"},
    gain_names=("K", "L", "H"),
    gain_shapes=lambda d: {"K": (d.m, d.n), "L": (d.n, d.p), "H": (d.m, d.p)},
    error_matrix=lambda m, g: _err52(m, g, "H"), check=_check53,
    blocks=lambda m, g: _fault_gain_blocks(m, g, "H", robust=True),
    printed_obstruction=lambda T, s: _obstruction(lambda: theorem53.structural_check(T)),
    synth_printed=lambda m, T, a: theorem53.printed(m.A, m.B, m.C, None, T,
                                                    uncertainty=a.uncertainty, **a.kw),
    synth_repaired=lambda m, T, a: theorem53.repaired(
        m.A, m.B, m.C, None, T, uncertainty=a.uncertainty, decay=a.decay,
        rng=np.random.default_rng(a.seed), n_samples=a.n_samples, **a.kw),
    compile_repaired=lambda m, a: theorem53.Repaired53(
        m.C, np.atleast_2d(m.B).shape[1], uncertainty=a.uncertainty, decay=a.decay, **a.kw),
    design_compiled=lambda c, m, T, a: c.design(m.A, m.B, m.C, T,
                                                rng=np.random.default_rng(a.seed),
                                                n_samples=a.n_samples),
    uses=(Uses("minimax", "5.4", ("K", "L", "H")), Uses("minimax", "5.3", ("K", "L", "H"))),
    fault_through_B=True, robust=True, gain_aliases={"G": "H"},
)

for _spec in (THEOREM_51, THEOREM_52, THEOREM_53):
    register(_spec)
