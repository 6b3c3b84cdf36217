"""The bit-true integer evaluator of a :class:`~codegen.fixed_plan.FixedPlan`.

:class:`FixedController` replicates the arithmetic contract of :mod:`codegen.fixed`'s module doc
(what the fixed-point C emitter implements) in numpy int64; :func:`run_fixed` runs it open loop.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exceptions import FixedPointError, InputsError
from .fixed_core import COUNTERS, QFormat, _wrap, floor_shift, round_shift
from .fixed_explicit import ExplicitPlan, explicit_fixed_step
from .fixed_mul import MulPlan
from .fixed_plan import AffinePlan, AssignPlan, ClampPlan, FixedPlan, FloatOpPlan, IntegratePlan
from .fixed_step import StepPlan
from .floateval import as_input_sequence, loop_closure
from .program import Affine, Assign, Clamp, Integrate, Mul, QPSolve, Step

__all__ = ["FixedController", "FixedRun", "run_fixed"]

@dataclass
class _Counts:
    arr: np.ndarray  # (n_ops, len(COUNTERS))


def _stored(env: list[Any], slot: int, value: Callable[[], np.ndarray],
            log: Callable[[np.ndarray], None] | None) -> Callable[[], None]:
    """The closure of an op that writes ``value()`` into ``env[slot]`` (and logs it)."""

    def f() -> None:
        v = value()
        env[slot] = v
        if log is not None:
            log(v)
    return f


class FixedController:
    """Compiled integer evaluator of a :class:`FixedPlan` (``reset()``, ``step(...)``).

    ``step`` returns the output(s) as float arrays (represented values); ``step_raw`` the raw
    integers of fixed-domain outputs.  ``log=True`` records, per step, every op execution as
    ``(uid, iteration, signal, values, qformat_or_None)`` (raw int64 values for fixed ops,
    plus ``"<out>#acc"`` accumulator entries of Affine ops) in ``self.log``.  ``qp_status``:
    status of the last explicit-law op of the step (:mod:`codegen.fixed_explicit`; 0 without).
    """

    def __init__(self, plan: FixedPlan, log: bool = False) -> None:
        self.plan = plan
        prog = plan.program
        self.program = prog
        self._names = list(prog.signals)
        self._slot = {n: i for i, n in enumerate(self._names)}
        n = len(self._names)
        self._F: list[Any] = [None] * n  # float-domain values
        self._I: list[Any] = [None] * n  # fixed-domain raw ints
        self._it: list[int] = [0]
        self._log_on = log
        self.qp_status = 0
        self._twins: list[Any] = []
        self.log: list[list[tuple[Any, ...]]] = []
        self._cur: list[tuple[Any, ...]] = []
        self._uids = [p.uid for p in plan.flat]
        self._uidx = {u: i for i, u in enumerate(self._uids)}
        self._cnt = np.zeros((len(self._uids) + 1, len(COUNTERS)), dtype=np.int64)
        cfg = plan.config
        self._rounding, self._overflow = cfg.rounding, cfg.overflow
        # inputs needing conversion to ints (read by fixed ops)
        fixed_reads: set[str] = set()
        for p in plan.flat:
            if not isinstance(p, FloatOpPlan):
                fixed_reads.update(_plan_reads(p))
        self._in = [(self._slot[x], prog.sizes[x], plan.formats[x], x in fixed_reads)
                    for x in prog.input_names]
        self._ops = self._compile(plan.ops)
        self._outs = [(self._slot[o], plan.domain[o], plan.formats[o]) for o in prog.outputs]
        self.reset()

    # ---- helpers ------------------------------------------------------------------------
    def _fit(self, v: np.ndarray, q: QFormat, k: int, c: int) -> np.ndarray:
        # fast path: one abs + one reduction (|v| ≤ max is sufficient for signed formats)
        if q.signed and np.abs(v).max() <= q.max_int:
            return v
        lo, hi = q.min_int, q.max_int
        if v.max() > hi or v.min() < lo:
            self._cnt[k, c] += int(np.count_nonzero((v > hi) | (v < lo)))
            if self._overflow == "saturate":
                return np.clip(v, lo, hi)
            return _wrap(v, q.word, q.signed)
        return v

    def _store(self, v: np.ndarray, sh: int, q: QFormat, k: int) -> np.ndarray:
        """fit(round_shift(v, sh), q); a left shift (sh < 0) tests the range *before* shifting,
        which gives the same result as shifting in unbounded integers and then fitting."""
        if sh >= 0:
            if sh and self._rounding == "floor" and sh <= 62:
                return self._fit(v >> sh, q, k, 1)
            return self._fit(round_shift(v, sh, self._rounding), q, k, 1)
        ls = -sh
        hi = q.max_int >> ls
        lo = -((-q.min_int) >> ls)
        if np.abs(v).max() <= hi:
            return v << ls
        if v.max() > hi or v.min() < lo:
            over, under = v > hi, v < lo
            self._cnt[k, 1] += int(np.count_nonzero(over | under))
            if self._overflow == "saturate":
                inside = np.where(over | under, 0, v) << ls
                return np.where(over, q.max_int, np.where(under, q.min_int, inside))
            return _wrap(v, q.word - ls, q.signed) << ls
        return v << ls

    def _get_int(self, name: str) -> Callable[[], np.ndarray]:
        s = self._slot[name]
        I, F = self._I, self._F
        if self.plan.domain[name] == "fixed" or self.program.is_input(name):
            return lambda: I[s]
        q = self.plan.formats[name]
        k = len(self._uids)  # boundary conversions counted on the extra row
        rnd, ovf = self._rounding, self._overflow

        def conv() -> np.ndarray:
            v = F[s]
            raw = q.to_int(v, rnd, ovf)
            over = (v > q.max_value) | (v < q.min_value)
            if over.any():
                self._cnt[k, 2] += int(np.count_nonzero(over))
            return raw
        return conv

    def _get_float(self, name: str) -> Callable[[], np.ndarray]:
        s = self._slot[name]
        I, F = self._I, self._F
        if self.plan.domain[name] == "float" or self.program.is_input(name):
            return lambda: F[s]
        fr = -self.plan.formats[name].frac
        return lambda: np.ldexp(I[s].astype(float), fr)

    # ---- compilation --------------------------------------------------------------------
    def _compile(self, ops: Sequence[Any]) -> list[Callable[[], None]]:
        out: list[Callable[[], None]] = []
        for p in ops:
            if isinstance(p, tuple):  # loop
                _, uid, iters, body_plans = p
                out.append(loop_closure(self._compile(body_plans), iters, self._it))
            elif isinstance(p, FloatOpPlan):
                out.append(self._compile_float(p))
            else:
                out.append(self._compile_fixed(p))
        return out

    def _logger(self, uid: str, name: str, q: QFormat | None) -> Callable[[np.ndarray], None]:
        cur_ref = self
        it = self._it

        def lg(v: np.ndarray) -> None:
            cur_ref._cur.append((uid, it[-1] if len(it) > 1 else -1, name,
                                 v[:, 0].copy(), q))
        return lg

    def _compile_fixed(self, p: Any) -> Callable[[], None]:
        if isinstance(p, AffinePlan):
            return self._compile_affine(p)
        if isinstance(p, (ClampPlan, AssignPlan)):
            return self._compile_move(p)
        if isinstance(p, IntegratePlan):
            return self._compile_integrate(p)
        if isinstance(p, MulPlan):
            return self._compile_mul(p)
        if isinstance(p, StepPlan):
            return self._compile_step(p)
        if isinstance(p, ExplicitPlan):
            return self._compile_explicit(p)
        raise FixedPointError(f"unknown plan {p!r}")  # pragma: no cover

    def _compile_explicit(self, p: ExplicitPlan) -> Callable[[], None]:
        I, cnt = self._I, self._cnt
        k, o, get = self._uidx[p.uid], self._slot[p.out], self._get_int(p.inp)
        lg = self._logger(p.uid, p.out, p.out_q) if self._log_on else None
        col = {c: i for i, c in enumerate(COUNTERS)}
        ovf = self._overflow

        def f() -> None:
            u, st, inc = explicit_fixed_step(p, get(), ovf)
            for name, v in inc.items():
                cnt[k, col[name]] += v
            I[o] = np.array([[u]], dtype=np.int64)
            self.qp_status = st
            if lg is not None:
                lg(I[o])
        return f

    def _compile_affine(self, p: AffinePlan) -> Callable[[], None]:
        I = self._I
        k = self._uidx[p.uid]
        fit, store, it = self._fit, self._store, self._it
        o = self._slot[p.out]
        terms = [(self._get_int(t.input), t.coef, t.pre_shift, t.align_shift, t.scheduled)
                 for t in p.terms]
        bias = p.bias_acc
        aq, oq, sh = p.acc_q, p.out_q, p.store_shift
        lg = self._logger(p.uid, p.out, oq) if self._log_on else None
        lga = self._logger(p.uid, p.out + "#acc", aq) if self._log_on else None
        n_out = self.program.sizes[p.out]
        zero = np.zeros((n_out, 1), dtype=np.int64)

        def f() -> None:
            acc = bias if bias is not None else zero
            for get, M, d, s, sch in terms:
                x = get()
                if d:
                    x = x >> d
                pr = M[it[-1]] * x if sch else M @ x
                if s > 0:
                    pr = pr >> s if s <= 62 else floor_shift(pr, s)
                elif s < 0:
                    pr = pr << -s
                acc = acc + pr
            acc = fit(acc, aq, k, 0)
            v = store(acc, sh, oq, k)
            I[o] = v
            if lg is not None:
                lga(acc)
                lg(v)
        return f

    def _compile_move(self, p: ClampPlan | AssignPlan) -> Callable[[], None]:
        I = self._I
        k = self._uidx[p.uid]
        store = self._store
        o = self._slot[p.out]
        get = self._get_int(p.inp)
        oq, sh = p.out_q, p.shift
        lg = self._logger(p.uid, p.out, oq) if self._log_on else None
        if isinstance(p, AssignPlan):
            def f() -> None:
                v = store(get(), sh, oq, k)
                I[o] = v
                if lg is not None:
                    lg(v)
            return f
        lo, hi = p.lo, p.hi
        cnt = self._cnt

        def f() -> None:
            v = store(get(), sh, oq, k)
            c = np.minimum(np.maximum(v, lo), hi)
            nchg = np.count_nonzero(c != v)
            if nchg:
                cnt[k, 4] += nchg
            I[o] = c
            if lg is not None:
                lg(c)
        return f

    def _compile_mul(self, p: MulPlan) -> Callable[[], None]:
        """out = fit(round_shift((a >> da)·(b >> db), shift)) (:mod:`codegen.fixed_mul`)."""
        I, store = self._I, self._store
        k, o = self._uidx[p.uid], self._slot[p.out]
        ga, gb = self._get_int(p.a), self._get_int(p.b)
        da, db, sh, oq = p.pre_a, p.pre_b, p.shift, p.out_q
        lg = self._logger(p.uid, p.out, oq) if self._log_on else None

        def value() -> np.ndarray:
            a, b = ga(), gb()
            return store((a >> da if da else a) * (b >> db if db else b), sh, oq, k)
        return _stored(I, o, value, lg)

    def _compile_step(self, p: StepPlan) -> Callable[[], None]:
        """out = 2^Fo where inp_raw ≥ ⌈t 2^Fi⌉ else 0 (:mod:`codegen.fixed_step`)."""
        I, o, get = self._I, self._slot[p.out], self._get_int(p.inp)
        t, one = p.t_raw, np.int64(p.one)
        lg = self._logger(p.uid, p.out, p.out_q) if self._log_on else None
        return _stored(I, o, lambda: np.where(get() >= t, one, np.int64(0)).astype(np.int64), lg)

    def _compile_integrate(self, p: IntegratePlan) -> Callable[[], None]:
        I = self._I
        k = self._uidx[p.uid]
        rnd, fit = self._rounding, self._fit
        st = self._slot[p.state]
        get = self._get_int(p.rate)
        Tint, d, s, sq = np.int64(p.T_int), p.pre_shift, p.shift, p.state_q
        lg = self._logger(p.uid, p.state, sq) if self._log_on else None
        cnt = self._cnt

        def f() -> None:
            r = get()
            x = r >> d if d else r
            inc = round_shift(Tint * x, s, rnd)
            und = np.count_nonzero((inc == 0) & (r != 0))
            if und:
                cnt[k, 3] += und
            v = fit(I[st] + inc, sq, k, 1)
            I[st] = v
            if lg is not None:
                lg(v)
        return f

    def _compile_float(self, p: FloatOpPlan) -> Callable[[], None]:
        op, F = p.op, self._F
        if isinstance(op, QPSolve) and op.solver is not None:  # a float QP among fixed ops
            return self._compile_float_qp(op)
        lg = self._logger(p.uid, op.writes[0], None) if self._log_on else None
        return _stored(F, self._slot[op.writes[0]], self._float_value(op), lg)

    def _float_value(self, op: Any) -> Callable[[], np.ndarray]:
        """The float64 value an op (outside the quantised groups) writes, as a function."""
        g, it = self._get_float, self._it
        if isinstance(op, Affine):
            terms = [(g(n), M, M.ndim == 1) for M, n in op.terms]
            bias = op.bias

            def affine() -> np.ndarray:
                acc = bias
                for get, M, sch in terms:
                    v = M[it[-1]] * get() if sch else M @ get()
                    acc = v if acc is None else acc + v
                return acc
            return affine
        if isinstance(op, Clamp):
            get, lo, hi = g(op.inp), op.lo, op.hi
            return lambda: np.minimum(np.maximum(get(), lo), hi)
        if isinstance(op, Assign):
            return g(op.inp)
        if isinstance(op, Mul):
            ga, gb = g(op.a), g(op.b)
            return lambda: ga() * gb()
        if isinstance(op, Step):
            get, t = g(op.inp), op.threshold
            return lambda: (get() >= t).astype(float)
        if isinstance(op, Integrate):
            st, get, T = self._get_float(op.state), g(op.rate), op.T
            return lambda: st() + T * get()
        raise FixedPointError(f"unknown op {op!r}")  # pragma: no cover

    def _compile_float_qp(self, op: QPSolve) -> Callable[[], None]:
        """The Python twin of the generated QP call, in float64 (``quantize_groups`` without
        the QP's group); its warm start is cleared by :meth:`reset`."""
        from .qp_embed import QPTwin

        twin = QPTwin(op.solver)
        self._twins.append(twin)
        o, get, F = self._slot[op.out], self._get_float(op.p), self._F

        def f() -> None:
            F[o] = np.asarray(twin.solve(get()).u, dtype=float).reshape(-1, 1)
        return f

    # ---- running ------------------------------------------------------------------------
    def reset(self) -> None:
        """Initial states (quantised into their formats for fixed-domain states); counters 0."""
        for i in range(len(self._names)):
            self._F[i] = None
            self._I[i] = None
        for s in self.program.states:
            j = self._slot[s.name]
            if self.plan.domain[s.name] == "fixed":
                self._I[j] = self.plan.formats[s.name].to_int(s.init, self._rounding, "saturate")
            else:
                self._F[j] = s.init.copy()
        self._cnt[:] = 0
        self.qp_status = 0
        for t in self._twins:
            t.reset()
        self.log = []

    def _set_inputs(self, args: tuple[Any, ...], kwargs: Mapping[str, Any]) -> None:
        names = self.program.input_names
        if len(args) > len(names):
            raise InputsError(f"step: {len(args)} positional inputs, program has {len(names)}")
        given = dict(zip(names, args, strict=False))
        for k2, v in kwargs.items():
            if not self.program.is_input(k2) or k2 in given:
                raise InputsError(f"step: unknown or repeated input {k2!r}")
            given[k2] = v
        kb = len(self._uids)
        for name, (s, n, q, conv) in zip(names, self._in, strict=True):
            if name not in given:
                raise InputsError(f"step: missing input {name!r}")
            v = np.asarray(given[name], dtype=float).reshape(-1, 1)
            if v.shape[0] != n or not np.all(np.isfinite(v)):
                raise InputsError(f"step: input {name!r} must be {n} finite values")
            self._F[s] = v
            if conv:
                over = (v > q.max_value) | (v < q.min_value)
                if over.any():
                    self._cnt[kb, 2] += int(np.count_nonzero(over))
                self._I[s] = q.to_int(v, self._rounding, self._overflow)

    def step(self, *args: Any, **kwargs: Any) -> Any:
        """One step; output(s) as represented float values ((n,1) or a tuple)."""
        self._run(args, kwargs)
        vals = []
        for s, dom, q in self._outs:
            vals.append(self._F[s] if dom == "float" else q.to_float(self._I[s]))
        return vals[0] if len(vals) == 1 else tuple(vals)

    def step_raw(self, *args: Any, **kwargs: Any) -> Any:
        """One step; raw integers of the output(s) (float arrays for float-domain outputs)."""
        self._run(args, kwargs)
        vals = [self._F[s] if dom == "float" else self._I[s] for s, dom, _ in self._outs]
        return vals[0] if len(vals) == 1 else tuple(vals)

    def _run(self, args: tuple[Any, ...], kwargs: Mapping[str, Any]) -> None:
        self._set_inputs(args, kwargs)
        if self._log_on:
            self._cur = []
            for name, (s, _, q, conv) in zip(self.program.input_names, self._in, strict=True):
                self._cur.append(("in", -1, name, self._I[s][:, 0].copy() if conv
                                  else self._F[s][:, 0].copy(), q if conv else None))
        for f in self._ops:
            f()
        if self._log_on:
            self.log.append(self._cur)

    def value(self, name: str) -> np.ndarray:
        """Current represented (float) value of a signal."""
        s = self._slot[name]
        if self.plan.domain.get(name) == "fixed":
            return self.plan.formats[name].to_float(self._I[s]) if self._I[s] is not None \
                else None  # type: ignore[return-value]
        return self._F[s]

    def raw(self, name: str) -> np.ndarray:
        """Current raw integer value of a fixed-domain signal."""
        return self._I[self._slot[name]]

    @property
    def counters(self) -> dict[str, int]:
        """Totals since reset: acc_overflow, store_overflow, input_overflow, underflow,
        clamp_active, plus ``overflows`` (the sum of the three overflow kinds)."""
        tot = self._cnt.sum(axis=0)
        d = {c: int(v) for c, v in zip(COUNTERS, tot, strict=True)}
        d["overflows"] = d["acc_overflow"] + d["store_overflow"] + d["input_overflow"]
        return d

    def counters_by_op(self) -> dict[str, dict[str, int]]:
        """Per-op counters (uid → counts; "boundary" for input/float→fixed conversions)."""
        out = {}
        for i, u in enumerate(self._uids + ["boundary"]):
            row = self._cnt[i]
            if row.any():
                out[u] = {c: int(v) for c, v in zip(COUNTERS, row, strict=True)}
        return out


def _plan_reads(p: Any) -> tuple[str, ...]:
    if isinstance(p, AffinePlan):
        return tuple(t.input for t in p.terms)
    if isinstance(p, (ClampPlan, AssignPlan)):
        return (p.inp,)
    if isinstance(p, IntegratePlan):
        return (p.rate, p.state)
    if isinstance(p, MulPlan):
        return (p.a, p.b)
    if isinstance(p, StepPlan):
        return (p.inp,)
    if isinstance(p, ExplicitPlan):
        return (p.inp,)
    return ()


@dataclass(frozen=True)
class FixedRun:
    """Result of :func:`run_fixed`: outputs (represented values, (N, n) per name), raw output
    integers, counters, the per-step bit-true log (if asked) and the plan."""

    outputs: dict[str, np.ndarray]
    raw_outputs: dict[str, np.ndarray]
    counters: dict[str, int]
    log: list[list[tuple[Any, ...]]]
    plan: FixedPlan


def run_fixed(plan: FixedPlan, inputs: Mapping[str, Any] | Iterable[Mapping[str, Any]],
              log: bool = True) -> FixedRun:
    """Run ``plan`` from the initial states over an input sequence (open loop)."""
    prog = plan.program
    N, seq = as_input_sequence(prog, inputs)  # type: ignore[arg-type]
    ctl = FixedController(plan, log=log)
    outs = {o: np.zeros((N, prog.sizes[o])) for o in prog.outputs}
    raws = {o: np.zeros((N, prog.sizes[o]), dtype=np.int64 if plan.domain[o] == "fixed"
                        else float) for o in prog.outputs}
    names = prog.input_names
    for k in range(N):
        ctl._run((), {n: seq[n][k] for n in names})
        for o in prog.outputs:
            s = ctl._slot[o]
            if plan.domain[o] == "fixed":
                raws[o][k] = ctl._I[s][:, 0]
                outs[o][k] = plan.formats[o].to_float(ctl._I[s])[:, 0]
            else:
                raws[o][k] = ctl._F[s][:, 0]
                outs[o][k] = ctl._F[s][:, 0]
    return FixedRun(outs, raws, ctl.counters, ctl.log, plan)
