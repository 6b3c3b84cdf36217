"""A controller step as an explicit program: typed ops on named column-vector signals.

One definition, four back ends (``codegen.floateval`` float64 reference, ``codegen.fixed``
integer evaluator, the CasADi C and fixed-point C emitters).  A step reads the *inputs*
(e.g. y, r, τ_a), runs the *ops* in order and returns the *outputs* (e.g. u); *states*
(observer x̂, fault estimate f̂, u_prev, solver warm start, …) persist from step to step and
start from their declared initial values.  Every signal is a real column vector (n, 1).

Ops (all frozen dataclasses; ``group`` tags let the fixed-point study quantise only a part of
the controller, e.g. ``"observer"``, ``"mpc"``, ``"ftc"``; a Loop's body ops inherit the Loop's
group when their own is empty):

- :class:`Affine` ``out = Σ_i M_i · in_i (+ bias)`` with constant matrices (also covers Sub/Add/
  Scale: use ±I or s·I).  All terms are evaluated from the values *before* the op, so an Affine
  may write one of its own inputs (``x ← A x + B u`` is one op).
- :class:`Clamp` ``out = min(max(inp, lo), hi)`` elementwise, constant bounds (±inf allowed).
- :class:`Integrate` ``state ← state + T · rate``: the δ-form integrator x(t_{k+1}) = x + T δx
  (thesis (5-2), δ = (q − 1)/T).  Kept as its own op because in fixed point the T·rate increment
  can round to zero (the δ form's known weak point, anchors.md §3): the fixed evaluator counts it.
- :class:`Assign` ``out ← inp`` (copy, with re-quantisation in fixed point), e.g. end-of-step
  updates x̂ ← x̂_next, u_prev ← u.
- :class:`Mul` ``out = a ⊙ b`` elementwise product of two signals (a (1,1) signal broadcast over
  the other's size): the one signal × signal op (products of states, e.g. a covariance
  recursion; in fixed point one integer multiply and a rounding shift).
- :class:`Step` ``out = 1 where inp ≥ threshold else 0`` elementwise, a constant threshold: the
  one comparison op (a hypothesis test, e.g. the ATSKF alarm h ≥ ε (4-45); a latch is then
  ``clamp(alarm + step, 0, 1)`` with Affine and Clamp).  Its value is piecewise constant:
  :mod:`codegen.linearize` gives it derivative 0; in fixed point the raw integer is compared
  with the threshold rounded up (ceil) into inp's format, which is the exact test of the
  represented value (at equality, 1).
- :class:`Loop` ``repeat iters times: body`` (a fixed iteration count; the body is primitive ops).
  The embedded QP solver is expressed this way (see :func:`qp_ops`), so no back end needs to know
  about QPs.

Ops execute strictly in order; a temporary must be written before it is read (inside a Loop
body, by an earlier body op or before the Loop).  Inputs are read-only.  Shapes and names are
checked when the :class:`Program` is built (:class:`~codegen.exceptions.ProgramError`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from .exceptions import ProgramError
from .signals import FlatOp, Input, State, _as_column, _as_matrix, _check_name, _frozen

__all__ = [
    "Affine",
    "Clamp",
    "Integrate",
    "Assign",
    "Mul",
    "Step",
    "Loop",
    "Op",
    "Input",
    "State",
    "Program",
    "FlatOp",
    "sub",
    "qp_ops",
    "QPSolve",
    "expand_qp",
]


# --------------------------------------------------------------------------------------------
# ops
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Op:
    """What every op has: a ``group`` tag and a ``label`` (keyword-only), and the reads/writes
    of an op whose signals are plain fields: ``_reads`` and ``_writes`` name them,
    ``_optional`` those that may hold "" (absent); names are checked once, here."""

    group: str = field(default="", kw_only=True)
    label: str = field(default="", kw_only=True)

    _reads: ClassVar[tuple[str, ...]] = ()
    _writes: ClassVar[tuple[str, ...]] = ("out",)
    _optional: ClassVar[tuple[str, ...]] = ()
    _positive: ClassVar[tuple[str, ...]] = ()  # float fields: finite and > 0
    _finite_fields: ClassVar[tuple[str, ...]] = ()  # float fields: finite

    def __post_init__(self) -> None:
        self._check_names()
        for name in self._positive:
            self._finite(name, positive=True)
        for name in self._finite_fields:
            self._finite(name)

    def _finite(self, name: str, positive: bool = False) -> None:
        """Field ``name`` as a finite float (and > 0 with ``positive``), else ProgramError."""
        given = getattr(self, name)
        v = float(given)
        if not np.isfinite(v) or (positive and v <= 0):
            raise ProgramError(f"{type(self).__name__} {self.writes[0]}: {name} must be finite"
                               f"{' and > 0' if positive else ''}, got {given}")
        object.__setattr__(self, name, v)

    def _check_names(self) -> None:
        for f in self._reads + self._writes:
            v = getattr(self, f)
            if v != "" or f not in self._optional:
                _check_name(v, f"{type(self).__name__}.{f}")

    @property
    def reads(self) -> tuple[str, ...]:
        return tuple(v for v in (getattr(self, f) for f in self._reads) if v)

    @property
    def writes(self) -> tuple[str, ...]:
        return tuple(getattr(self, f) for f in self._writes)


@dataclass(frozen=True, eq=False)
class Affine(_Op):
    """out = Σ_i M_i · in_i + bias (constant M_i, bias (n_out, 1)).

    A term coefficient M_i is either a 2-D matrix (n_out, n_in_i) or, inside a :class:`Loop`
    only, a *schedule* β of shape (iters,): the term is β_k · in_i (β_k times identity, so
    n_out = n_in_i) at iteration k = 0 … iters−1 of the innermost enclosing Loop (e.g. the
    FISTA momentum of the embedded QP solver).  A Python scalar is a (1,1) matrix.
    """

    out: str
    terms: tuple[tuple[np.ndarray, str], ...]
    bias: np.ndarray | None = None

    def __post_init__(self) -> None:
        _check_name(self.out, "Affine.out")
        terms = []
        for i, t in enumerate(self.terms):
            try:
                M, name = t
            except (TypeError, ValueError):
                raise ProgramError(
                    f"Affine {self.out}: term {i} must be (matrix, input_name)") from None
            what = f"Affine {self.out} term {i}"
            a = np.asarray(M, dtype=float)
            if a.ndim == 1:
                if a.size == 0 or not np.all(np.isfinite(a)):
                    raise ProgramError(f"{what}: schedule must be non-empty and finite")
                a = _frozen(a)
            else:
                a = _as_matrix(a, what)
            terms.append((a, _check_name(name, what)))
        object.__setattr__(self, "terms", tuple(terms))
        if self.bias is not None:
            object.__setattr__(self, "bias", _as_column(self.bias, f"Affine {self.out} bias"))
        if not terms and self.bias is None:
            raise ProgramError(f"Affine {self.out}: needs at least one term or a bias")
        rows = {M.shape[0] for M, _ in terms if M.ndim == 2}
        if self.bias is not None:
            rows.add(self.bias.shape[0])
        if len(rows) > 1:
            raise ProgramError(f"Affine {self.out}: terms/bias have different row counts {rows}")

    @property
    def reads(self) -> tuple[str, ...]:
        return tuple(n for _, n in self.terms)

    @property
    def writes(self) -> tuple[str, ...]:
        return (self.out,)

    @property
    def scheduled(self) -> bool:
        """True if some term is an iteration schedule (1-D)."""
        return any(M.ndim == 1 for M, _ in self.terms)


@dataclass(frozen=True, eq=False)
class Clamp(_Op):
    """out = min(max(inp, lo), hi) elementwise; lo, hi scalars or (n,1), ±inf allowed."""

    _reads: ClassVar[tuple[str, ...]] = ("inp",)

    out: str
    inp: str
    lo: Any = -np.inf
    hi: Any = np.inf

    def __post_init__(self) -> None:
        super().__post_init__()
        lo = _as_column(self.lo, f"Clamp {self.out} lo", allow_inf=True)
        hi = _as_column(self.hi, f"Clamp {self.out} hi", allow_inf=True)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)


@dataclass(frozen=True, eq=False)
class Integrate(_Op):
    """state ← state + T · rate  (δ-form integrator, thesis (5-2); T in s, rate in units/s)."""

    _reads: ClassVar[tuple[str, ...]] = ("state", "rate")
    _writes: ClassVar[tuple[str, ...]] = ("state",)
    _positive: ClassVar[tuple[str, ...]] = ("T",)

    state: str
    rate: str
    T: float


@dataclass(frozen=True, eq=False)
class Assign(_Op):
    """out ← inp (copy; re-quantised into out's format in fixed point)."""

    _reads: ClassVar[tuple[str, ...]] = ("inp",)

    out: str
    inp: str


@dataclass(frozen=True, eq=False)
class Mul(_Op):
    """out = a ⊙ b elementwise (equal sizes, or one of them (1,1): broadcast)."""

    _reads: ClassVar[tuple[str, ...]] = ("a", "b")

    out: str
    a: str
    b: str


@dataclass(frozen=True, eq=False)
class Step(_Op):
    """out = 1 where inp ≥ threshold else 0, elementwise (finite scalar threshold)."""

    _reads: ClassVar[tuple[str, ...]] = ("inp",)
    _finite_fields: ClassVar[tuple[str, ...]] = ("threshold",)

    out: str
    inp: str
    threshold: float



@dataclass(frozen=True, eq=False)
class Loop(_Op):
    """Run ``body`` ``iters`` times (fixed count ≥ 1; bounded loop in C)."""

    body: tuple[Any, ...]
    iters: int

    def __post_init__(self) -> None:
        body = tuple(self.body)
        if not body:
            raise ProgramError("Loop: empty body")
        for op in body:
            if not isinstance(op, _OP_TYPES):
                raise ProgramError(f"Loop: body element {op!r} is not an op")
        object.__setattr__(self, "body", body)
        if isinstance(self.iters, bool) or int(self.iters) != self.iters or self.iters < 1:
            raise ProgramError(f"Loop: iters must be an integer ≥ 1, got {self.iters!r}")
        object.__setattr__(self, "iters", int(self.iters))

    @property
    def reads(self) -> tuple[str, ...]:
        return tuple(n for op in self.body for n in op.reads)

    @property
    def writes(self) -> tuple[str, ...]:
        return tuple(n for op in self.body for n in op.writes)


@dataclass(frozen=True, eq=False)
class QPSolve(_Op):
    """out = first move u(t_k) (m entries) of the condensed QP ``qp`` at parameter ``p``
    (declarative).

    ``qp`` is a :class:`mpc_qp.condensed.CondensedQP`. The float evaluator solves it with a
    reference solver (``FloatController(qp_solver=...)``; on a :class:`mpc_qp.QPError` it holds
    the previous move, signal ``hold`` (default ``p[u_prev]``), and counts the failure). Back
    ends that need primitive ops
    (fixed point, C) call :func:`expand_qp`, which replaces it by the embedded fixed-iteration
    method (:func:`qp_ops`). One controller definition serves both.

    ``solver``: None, or the generated exact solver of the op
    (:class:`codegen.qp_embed.EmbeddedQP`, set by :func:`codegen.qp_embed.embed_qp`): the
    float evaluator then runs its Python twin and the CasADi C back end emits a call to it.
    """

    _reads: ClassVar[tuple[str, ...]] = ("p", "hold")
    _optional: ClassVar[tuple[str, ...]] = ("hold",)

    out: str
    p: str
    qp: Any
    hold: str = ""
    group: str = field(default="mpc", kw_only=True)
    label: str = field(default="qp: solve condensed QP", kw_only=True)
    solver: Any = None


Op = Affine | Clamp | Integrate | Assign | Mul | Step | Loop | QPSolve
_OP_TYPES = (Affine, Clamp, Integrate, Assign, Mul, Step, Loop, QPSolve)


def sub(out: str, a: str, b: str, n: int, group: str = "", label: str = "") -> Affine:
    """out = a − b for two n-vectors (an Affine with +I, −I)."""
    eye = np.eye(n)
    return Affine(out, ((eye, a), (-eye, b)), group=group, label=label)


# --------------------------------------------------------------------------------------------
# signals and program
# --------------------------------------------------------------------------------------------



@dataclass(frozen=True, eq=False)
class Program:
    """A controller step: inputs, states (with initial values), ops, outputs, metadata.

    ``T``: sampling period in s; ``operator``: ``"delta"`` or ``"q"`` (the realisation);
    ``ranges``: optional max-|value| hints for any signal (used by the fixed-point plan);
    ``meta``: free-form provenance (plant name, gain-file hash, …).
    """

    inputs: tuple[Input, ...]
    states: tuple[State, ...]
    ops: tuple[Any, ...]
    outputs: tuple[str, ...]
    T: float
    operator: str
    name: str = "controller"
    ranges: Mapping[str, float] = field(default_factory=dict)
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for attr in ("inputs", "states", "ops", "outputs"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        object.__setattr__(self, "ranges", MappingProxyType(dict(self.ranges)))
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))
        if self.operator not in ("delta", "q"):
            raise ProgramError(f"Program {self.name}: operator must be 'delta' or 'q', "
                               f"got {self.operator!r}")
        T = float(self.T)
        if not np.isfinite(T) or T <= 0:
            raise ProgramError(f"Program {self.name}: T must be finite and > 0")
        object.__setattr__(self, "T", T)
        for x in self.inputs:
            if not isinstance(x, Input):
                raise ProgramError(f"Program {self.name}: inputs must be Input, got {x!r}")
        for s in self.states:
            if not isinstance(s, State):
                raise ProgramError(f"Program {self.name}: states must be State, got {s!r}")
        if not self.ops:
            raise ProgramError(f"Program {self.name}: no ops")
        for op in self.ops:
            if not isinstance(op, _OP_TYPES):
                raise ProgramError(f"Program {self.name}: {op!r} is not an op")
        sizes: dict[str, int] = {}
        for x in self.inputs:
            self._declare(sizes, x.name, int(x.size), "input")
        for s in self.states:
            self._declare(sizes, s.name, s.size, "state")
        object.__setattr__(self, "_inputs", frozenset(x.name for x in self.inputs))
        object.__setattr__(self, "_states", frozenset(s.name for s in self.states))
        order: list[str] = [x.name for x in self.inputs] + [s.name for s in self.states]
        defined = set(order)
        self._check_ops(self.ops, sizes, defined, order, "", None)
        if not self.outputs:
            raise ProgramError(f"Program {self.name}: no outputs")
        for o in self.outputs:
            if o not in sizes:
                raise ProgramError(f"Program {self.name}: output {o!r} is never defined")
        for k, v in self.ranges.items():
            if k not in sizes:
                raise ProgramError(f"Program {self.name}: ranges names unknown signal {k!r}")
            if not (np.isfinite(v) and v >= 0):
                raise ProgramError(f"Program {self.name}: range of {k!r} must be finite ≥ 0")
        object.__setattr__(self, "_sizes", MappingProxyType(sizes))
        object.__setattr__(self, "_order", tuple(order))

    # ---- validation ---------------------------------------------------------------------
    def _declare(self, sizes: dict[str, int], name: str, n: int, what: str) -> None:
        if name in sizes:
            raise ProgramError(f"Program {self.name}: {what} {name!r} declared twice")
        sizes[name] = n

    def _size_of(self, sizes: dict[str, int], defined: set[str], name: str, where: str) -> int:
        if name not in defined:
            raise ProgramError(f"{where}: reads {name!r} before it is defined")
        return sizes[name]

    def _write(self, sizes: dict[str, int], defined: set[str], order: list[str], name: str,
               n: int, where: str) -> None:
        if name in self._inputs:
            raise ProgramError(f"{where}: writes the input {name!r}")
        if name in sizes and sizes[name] != n:
            raise ProgramError(f"{where}: writes {name!r} with size {n}, "
                               f"but it has size {sizes[name]}")
        if name not in sizes:
            sizes[name] = n
            order.append(name)
        defined.add(name)

    def _check_ops(self, ops: tuple[Any, ...], sizes: dict[str, int], defined: set[str],
                   order: list[str], prefix: str, iters: int | None) -> None:
        for i, op in enumerate(ops):
            where = f"Program {self.name} op {prefix}{i} ({type(op).__name__})"
            if isinstance(op, Affine):
                rows = {M.shape[0] for M, _ in op.terms if M.ndim == 2}
                if op.bias is not None:
                    rows.add(op.bias.shape[0])
                for j, (M, name) in enumerate(op.terms):
                    n = self._size_of(sizes, defined, name, where)
                    if M.ndim == 1:
                        if iters is None:
                            raise ProgramError(f"{where}: term {j} is a schedule outside a Loop")
                        if M.shape[0] != iters:
                            raise ProgramError(f"{where}: term {j} schedule has {M.shape[0]} "
                                               f"entries, the Loop runs {iters} iterations")
                        rows.add(n)
                    elif M.shape[1] != n:
                        raise ProgramError(f"{where}: term {j} matrix has {M.shape[1]} columns "
                                           f"but {name!r} has size {n}")
                if len(rows) != 1:
                    raise ProgramError(f"{where}: terms give different output sizes {rows}")
                self._write(sizes, defined, order, op.out, rows.pop(), where)
            elif isinstance(op, Clamp):
                n = self._size_of(sizes, defined, op.inp, where)
                for bnd, nm in ((op.lo, "lo"), (op.hi, "hi")):
                    if bnd.shape[0] not in (1, n):
                        raise ProgramError(f"{where}: {nm} has {bnd.shape[0]} rows, "
                                           f"{op.inp!r} has size {n}")
                if np.any(op.lo > op.hi):
                    raise ProgramError(f"{where}: lo > hi")
                self._write(sizes, defined, order, op.out, n, where)
            elif isinstance(op, Integrate):
                if op.state not in self._states:
                    raise ProgramError(f"{where}: {op.state!r} is not a declared state")
                n = self._size_of(sizes, defined, op.rate, where)
                if n != sizes[op.state]:
                    raise ProgramError(f"{where}: rate {op.rate!r} has size {n}, "
                                       f"state {op.state!r} has size {sizes[op.state]}")
            elif isinstance(op, (Assign, Step)):
                n = self._size_of(sizes, defined, op.inp, where)
                self._write(sizes, defined, order, op.out, n, where)
            elif isinstance(op, Mul):
                na, nb = (self._size_of(sizes, defined, x, where) for x in (op.a, op.b))
                if 1 not in (na, nb) and na != nb:
                    raise ProgramError(f"{where}: sizes {na} and {nb} (equal, or one is 1)")
                self._write(sizes, defined, order, op.out, max(na, nb), where)
            elif isinstance(op, Loop):
                self._check_ops(op.body, sizes, defined, order, f"{prefix}{i}.", op.iters)
            elif isinstance(op, QPSolve):
                if op.hold:
                    self._size_of(sizes, defined, op.hold, where)
                n = self._size_of(sizes, defined, op.p, where)
                if n != op.qp.np_:
                    raise ProgramError(f"{where}: {op.p!r} has size {n}, the QP expects "
                                       f"{op.qp.np_} parameters")
                self._write(sizes, defined, order, op.out, op.qp.m, where)
            else:  # pragma: no cover - guarded in __post_init__
                raise ProgramError(f"{where}: unknown op")

    # ---- queries ------------------------------------------------------------------------
    @property
    def sizes(self) -> Mapping[str, int]:
        """Size n of every signal (inputs, states, temporaries)."""
        return self._sizes  # type: ignore[attr-defined]

    @property
    def signals(self) -> tuple[str, ...]:
        """All signal names: inputs, states, then temporaries in first-write order."""
        return self._order  # type: ignore[attr-defined]

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(x.name for x in self.inputs)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    def is_state(self, name: str) -> bool:
        return name in self._states  # type: ignore[attr-defined]

    def is_input(self, name: str) -> bool:
        return name in self._inputs  # type: ignore[attr-defined]

    def flat(self) -> Iterator[FlatOp]:
        """Primitive ops in program order (Loop bodies listed once, inside their Loop)."""

        def walk(ops: tuple[Any, ...], prefix: str, group: str,
                 loop: str | None) -> Iterator[FlatOp]:
            for i, op in enumerate(ops):
                uid = f"{prefix}{i}"
                g = op.group or group
                if isinstance(op, Loop):
                    yield from walk(op.body, uid + ".", g, uid)
                else:
                    yield FlatOp(uid, op, g, loop)

        yield from walk(self.ops, "", "", None)

    @property
    def groups(self) -> frozenset[str]:
        """Effective group tags used by the primitive ops."""
        return frozenset(f.group for f in self.flat())

    def input_max_abs(self, name: str) -> float | None:
        for x in self.inputs:
            if x.name == name:
                return x.max_abs
        return None

    def declared_range(self, name: str) -> float | None:
        """max |value| hint: ``ranges`` entry, else the Input/State ``max_abs``."""
        if name in self.ranges:
            return float(self.ranges[name])
        for x in self.inputs:
            if x.name == name:
                return x.max_abs
        for s in self.states:
            if s.name == name:
                return s.max_abs
        return None


# the QP macros live in codegen.qp_macro; re-exported here, where every caller imports them
from .qp_macro import expand_qp, qp_ops  # noqa: E402
