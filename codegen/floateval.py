"""Float64 reference evaluator of a :class:`codegen.program.Program`.

``FloatController(program)`` compiles the ops once into a flat list of closures over a slot
table (no dict look-ups, no shape checks per step); ``.reset()`` restores the declared initial
states, ``.step(y, r, ...)`` runs one controller step (the program's inputs, positionally or by
name) and returns the output(s).  ``run_float(program, inputs)`` runs a whole input sequence
open-loop and returns the outputs, the end-of-step value of every signal and the max-|value| of
every signal over all writes (including every Loop iteration: the ranges a fixed-point plan
needs).  Ops never modify arrays in place, so no aliasing can occur between signals.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exceptions import InputsError
from .program import Affine, Assign, Clamp, Integrate, Loop, Mul, Program, QPSolve, Step

__all__ = ["FloatController", "FloatRun", "run_float", "as_input_sequence"]


def _affine_closure(vals: list, o: int, terms: list[tuple[Any, int]], bias: Any,
                    it: list[int]) -> Callable[[], None]:
    """Specialised closures for the common term counts (per-step overhead matters)."""
    sched = [M.ndim == 1 for M, _ in terms]
    if any(sched):
        def f() -> None:
            k = it[-1]
            acc = bias
            for (M, s), sc in zip(terms, sched, strict=True):
                v = M[k] * vals[s] if sc else M @ vals[s]
                acc = v if acc is None else acc + v
            vals[o] = acc
        return f
    n = len(terms)
    if n == 0:
        def f0() -> None:
            vals[o] = bias
        return f0
    if n == 1:
        (M1, s1), = terms
        if bias is None:
            def f1() -> None:
                vals[o] = M1 @ vals[s1]
        else:
            def f1() -> None:
                vals[o] = M1 @ vals[s1] + bias
        return f1
    if n == 2:
        (M1, s1), (M2, s2) = terms
        if bias is None:
            def f2() -> None:
                vals[o] = M1 @ vals[s1] + M2 @ vals[s2]
        else:
            def f2() -> None:
                vals[o] = M1 @ vals[s1] + M2 @ vals[s2] + bias
        return f2

    def fn() -> None:
        acc = terms[0][0] @ vals[terms[0][1]]
        for M, s in terms[1:]:
            acc = acc + M @ vals[s]
        vals[o] = acc if bias is None else acc + bias
    return fn


def loop_closure(body: Sequence[Callable[[], None]], iters: int,
                 it: list[int]) -> Callable[[], None]:
    """Run the compiled ``body`` ``iters`` times, exposing the iteration index as ``it[-1]``
    (nested loops push their own entry); shared by the float and fixed-point evaluators."""
    def f() -> None:
        it.append(0)
        for k in range(iters):
            it[-1] = k
            for g in body:
                g()
        it.pop()
    return f


@dataclass(frozen=True)
class FloatRun:
    """Result of :func:`run_float`.

    ``outputs``: name → (N, n) array (row k = output of step k);
    ``trace``: name → (N, n) end-of-step value of every signal;
    ``ranges``: name → max |value| over every write and every input sample.
    """

    outputs: dict[str, np.ndarray]
    trace: dict[str, np.ndarray]
    ranges: dict[str, float]


class FloatController:
    """Compiled float64 controller: ``reset()``, ``step(*inputs, **inputs) -> output(s)``.

    ``track_ranges=True`` records max |value| of every signal over all writes (``ranges()``);
    it costs one reduction per op and is off by default.
    """

    def __init__(self, program: Program, track_ranges: bool = False,
                 qp_solver: str = "daqp") -> None:
        self.program = program
        self.qp_solver = qp_solver
        self.qp_failures = 0
        self.qp_status = 0
        self.qp_iters = 0
        self._twins: list[Any] = []
        self._names = list(program.signals)
        self._slot = {n: i for i, n in enumerate(self._names)}
        self._vals: list[Any] = [None] * len(self._names)
        self._it: list[int] = [0]
        self._track = track_ranges
        self._max = np.zeros(len(self._names))
        self._in_slots = [self._slot[n] for n in program.input_names]
        self._in_sizes = [program.sizes[n] for n in program.input_names]
        self._out_slots = [self._slot[n] for n in program.outputs]
        self._ops = self._compile(program.ops)
        self.reset()

    # ---- compilation --------------------------------------------------------------------
    def _compile(self, ops: Sequence[Any]) -> list[Callable[[], None]]:
        vals, slot, it = self._vals, self._slot, self._it
        out: list[Callable[[], None]] = []
        for op in ops:
            if isinstance(op, Affine):
                terms = [(M, slot[n]) for M, n in op.terms]
                f = _affine_closure(vals, slot[op.out], terms, op.bias, it)
                w = slot[op.out]
            elif isinstance(op, Clamp):
                lo, hi, i, w = op.lo, op.hi, slot[op.inp], slot[op.out]

                def f(lo=lo, hi=hi, i=i, w=w) -> None:
                    vals[w] = np.minimum(np.maximum(vals[i], lo), hi)
            elif isinstance(op, Integrate):
                s, r, T = slot[op.state], slot[op.rate], op.T
                w = s

                def f(s=s, r=r, T=T) -> None:
                    vals[s] = vals[s] + T * vals[r]
            elif isinstance(op, Assign):
                i, w = slot[op.inp], slot[op.out]

                def f(i=i, w=w) -> None:
                    vals[w] = vals[i]
            elif isinstance(op, Mul):
                a, b, w = slot[op.a], slot[op.b], slot[op.out]

                def f(a=a, b=b, w=w) -> None:
                    vals[w] = vals[a] * vals[b]
            elif isinstance(op, Step):
                i, w, t = slot[op.inp], slot[op.out], op.threshold

                def f(i=i, w=w, t=t) -> None:
                    vals[w] = (vals[i] >= t).astype(float)
            elif isinstance(op, Loop):
                out.append(loop_closure(self._compile(op.body), op.iters, it))
                continue
            elif isinstance(op, QPSolve):
                f = self._qp_closure(op)
                w = slot[op.out]
            else:  # pragma: no cover - Program validates op types
                raise TypeError(op)
            if self._track:
                out.append(f)
                def track(w=w, mx=self._max) -> None:
                    m = float(np.max(np.abs(vals[w])))
                    if m > mx[w]:
                        mx[w] = m
                out.append(track)
            else:
                out.append(f)
        return out

    def _qp_closure(self, op: QPSolve) -> Callable[[], None]:
        """Solve the QP with the reference solver; on QPError hold u_prev and count it."""
        from mpc_qp.exceptions import QPError
        from mpc_qp.solvers import solve

        vals, qp, solver = self._vals, op.qp, self.qp_solver
        ps, w = self._slot[op.p], self._slot[op.out]
        i_prev = qp.slice_of("u_prev")
        hs = self._slot[op.hold] if op.hold else None
        if op.solver is not None:  # the generated solver: run its Python twin
            from .qp_embed import QPTwin

            twin = QPTwin(op.solver)
            self._twins.append(twin)

            def g() -> None:
                r = twin.solve(vals[ps])
                self.qp_status, self.qp_iters = r.status, r.iterations
                vals[w] = np.asarray(r.u, dtype=float).reshape(-1, 1)
            return g

        def f() -> None:
            p = vals[ps]
            try:
                u = qp.first_move(solve(qp, p, solver).z, p).reshape(-1, 1)
            except QPError:
                self.qp_failures += 1
                u = np.array(vals[hs] if hs is not None else p[i_prev], dtype=float)
                u = np.where(np.isfinite(u), u, 0.0).reshape(-1, 1)
            vals[w] = u
        return f

    # ---- running ------------------------------------------------------------------------
    def reset(self) -> None:
        """Restore the initial states (temporaries are cleared, QP twins cold-started)."""
        self.qp_failures = 0
        for t in self._twins:
            t.reset()
        for i in range(len(self._vals)):
            self._vals[i] = None
        for s in self.program.states:
            self._vals[self._slot[s.name]] = s.init.copy()
        self._max[:] = 0.0
        if self._track:
            for s in self.program.states:
                j = self._slot[s.name]
                self._max[j] = float(np.max(np.abs(s.init)))

    def set_inputs(self, *args: Any, **kwargs: Any) -> None:
        names = self.program.input_names
        if len(args) > len(names):
            raise InputsError(f"step: {len(args)} positional inputs, program has {len(names)}")
        given = dict(zip(names, args, strict=False))
        for k, v in kwargs.items():
            if k not in self._slot or not self.program.is_input(k):
                raise InputsError(f"step: unknown input {k!r} (inputs: {', '.join(names)})")
            if k in given:
                raise InputsError(f"step: input {k!r} given twice")
            given[k] = v
        for name, s, n in zip(names, self._in_slots, self._in_sizes, strict=True):
            if name not in given:
                raise InputsError(f"step: missing input {name!r}")
            v = np.asarray(given[name], dtype=float).reshape(-1, 1)
            if v.shape[0] != n:
                raise InputsError(f"step: input {name!r} has {v.shape[0]} entries, expected {n}")
            self._vals[s] = v
            if self._track:
                m = float(np.max(np.abs(v)))
                if m > self._max[s]:
                    self._max[s] = m

    def step(self, *args: Any, **kwargs: Any) -> Any:
        """One step; returns the output array (n,1), or a tuple if there are several."""
        self.set_inputs(*args, **kwargs)
        for f in self._ops:
            f()
        outs = self._out_slots
        if len(outs) == 1:
            return self._vals[outs[0]]
        return tuple(self._vals[o] for o in outs)

    def value(self, name: str) -> np.ndarray:
        """Current value of a signal (after the last step)."""
        return self._vals[self._slot[name]]

    def ranges(self) -> dict[str, float]:
        """max |value| per signal since reset (requires ``track_ranges=True``)."""
        if not self._track:
            raise InputsError("ranges(): construct the controller with track_ranges=True")
        return {n: float(self._max[i]) for i, n in enumerate(self._names)}


def as_input_sequence(program: Program,
                      inputs: Mapping[str, Any] | Sequence[Mapping[str, Any]]
                      ) -> tuple[int, dict[str, np.ndarray]]:
    """Normalise an input sequence to (N, {name: (N, n) float array}).

    Accepts a mapping name → array of shape (N,), (N, n) or (N, n, 1), or a sequence of per-step
    mappings.  Raises :class:`InputsError` on missing/unknown names, inconsistent N, bad sizes or
    non-finite values.
    """
    if not isinstance(inputs, Mapping):
        steps = list(inputs)
        if not steps:
            raise InputsError("empty input sequence")
        inputs = {n: np.array([np.asarray(s[n], dtype=float).reshape(-1) for s in steps])
                  for n in program.input_names if all(n in s for s in steps)}
    out: dict[str, np.ndarray] = {}
    N = None
    for k in inputs:
        if not program.is_input(k):
            raise InputsError(f"unknown input {k!r} (inputs: {', '.join(program.input_names)})")
    for name in program.input_names:
        if name not in inputs:
            raise InputsError(f"missing input {name!r}")
        a = np.asarray(inputs[name], dtype=float)
        n = program.sizes[name]
        a = a.reshape(a.shape[0], -1) if a.ndim >= 1 else a.reshape(1, 1)
        if a.shape[1] != n:
            raise InputsError(f"input {name!r}: {a.shape[1]} entries per step, expected {n}")
        if not np.all(np.isfinite(a)):
            raise InputsError(f"input {name!r}: NaN/inf values")
        if N is None:
            N = a.shape[0]
        elif a.shape[0] != N:
            raise InputsError(f"input {name!r}: {a.shape[0]} steps, others have {N}")
        out[name] = a
    assert N is not None
    return N, out


def run_float(program: Program,
              inputs: Mapping[str, Any] | Sequence[Mapping[str, Any]]) -> FloatRun:
    """Run ``program`` from its initial states over an input sequence (open loop)."""
    N, seq = as_input_sequence(program, inputs)
    ctl = FloatController(program, track_ranges=True)
    names = program.signals
    trace = {n: np.full((N, program.sizes[n]), np.nan) for n in names}
    in_names = program.input_names
    for k in range(N):
        ctl.step(**{n: seq[n][k] for n in in_names})
        for n in names:
            v = ctl.value(n)
            if v is not None:
                trace[n][k] = v[:, 0]
    outputs = {n: trace[n] for n in program.outputs}
    return FloatRun(outputs=outputs, trace=trace, ranges=ctl.ranges())
