"""A box that bounds every controller state of every step, from a linear abstraction.

:func:`state_box` bounds the reachable states of a :class:`~codegen.program.Program` driven by
inputs inside their declared ranges (``Input.max_abs``), for all steps of an unbounded run.
:mod:`codegen.prove` hands the box to Frama-C EVA, which checks one step from any state in it.

Method (documented limits: see :class:`StateBox`)
-------------------------------------------------
1. *Linear abstraction of one step.*  The ops are walked once with every signal an affine form
   over the state entries and *disturbance symbols* (fresh for each step, each with an
   interval):

   - each input entry is a symbol in [-max_abs, max_abs];
   - a :class:`~codegen.program.Clamp` with finite bounds is a symbol in [lo, hi] (sound
     whatever its input: this is what cuts the QP solver's iterations out of the analysis),
     narrowed to the interval of its input, except for the in-place clamp of a state (a
     declared state limit: the box of that state is then [lo, hi] at once, and the fixed
     point of 3. needs no iterations to reach it); a one-sided clamp uses the interval of its
     input, clamped;
   - the embedded QP's last move ``u = u_prev + clamp(u1 − u_prev, du_lo, du_hi)`` with
     du_lo ≤ 0 ≤ du_hi lies between u_prev and u1: a symbol on the hull of their intervals
     (the u1 side widened by a rounding allowance: in floating point the sum may pass u1 by
     a few roundings, but never pass u_prev, so the allowance does not accumulate);
   - a :class:`~codegen.program.Mul` ``a ⊙ b`` is a symbol on the interval product
     [min, max] of {a_lo, a_hi} × {b_lo, b_hi} of its operands' intervals (sound, widened by
     the rounding allowance of 4.; the correlation of the operands is lost, and ⊤ if either is ⊤);
   - a :class:`~codegen.program.Step` (a comparison, 0 or 1) is a symbol in [0, 1] whatever its
     input (also when the input is ⊤);
   - anything a :class:`~codegen.program.Loop` writes is unknown (⊤); ⊤ reaching a state means
     "no bound".

   The step is then ``x⁺ = M x + N w + c`` with w in a box W.
2. *Reachable set.*  x_k = M^k x_0 + Σ_{j<k} M^j (N w + c).  With q = ‖M^J‖_∞ < 1 for some J
   (found by doubling J up to 2^14), |M^k| ≤ |M^J|^m |M^l| (k = mJ + l) gives the rigorous
   elementwise bounds Σ_j |M^j N| r_W ≤ (I − |M^J|)⁻¹ Σ_{l<J} |M^l N| r_W and likewise for
   the centre sequence around its limit z∞ = (I − M)⁻¹ (N w_c + c).  No such J (an eigenvalue
   of modulus ≥ 1, e.g. an integrator) → the states involved get no bound.
3. *Fixed point.*  The hull and one-sided clamp intervals depend on the state box, so the box
   is iterated from the initial state until the reachable box is inside the box it was
   computed from (then, by induction over the steps, every reachable state is inside it).
4. *Floating point.*  Each step's rounding is taken as an extra disturbance of γ·(|M| B +
   |N| |W| + |c|) per state entry, γ = 4·n_ops·(n_terms + 1)·u (u = unit roundoff of the
   target's real type, a generous version of the classic γ_n bound of a dot product), and the
   final box is widened by a relative 1e-6 and an absolute 1e-9.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .exceptions import ProgramError
from .program import (
    Affine,
    Assign,
    Clamp,
    Integrate,
    Loop,
    Mul,
    Program,
    QPSolve,
    Step,
    expand_qp,
)

__all__ = ["StateBox", "state_box", "UNIT_ROUNDOFF", "interval_product"]

#: unit roundoff of the targets' real types
UNIT_ROUNDOFF = {"double": 2.0 ** -53, "float": 2.0 ** -24}
_MAX_DOUBLINGS = 14
_MAX_FIXPOINT = 60


@dataclass(frozen=True)
class StateBox:
    """Per state: lo/hi per entry (None for an entry without a bound), and why not.

    ``bounded[name]`` is False when some entry of the state has no bound from the linear
    abstraction (``reasons`` says why).  ``unit_roundoff`` is the rounding allowance used.
    """

    lo: dict[str, list[float | None]]
    hi: dict[str, list[float | None]]
    bounded: dict[str, bool]
    reasons: list[str] = field(default_factory=list)
    method: str = "linear reachability (codegen.ranges)"
    unit_roundoff: float = 0.0
    #: spectral radius of |M| on the bounded entries (x⁺ = M x + N w): ≥ 1 means that no
    #: axis-aligned box is mapped into itself by one step (|M| B + r ≤ B has no solution B > 0)
    rho_abs: float = 0.0

    def to_json(self) -> dict[str, Any]:
        """The JSON form stored in ``sbw_meta.json``."""
        return {"method": self.method, "unit_roundoff": self.unit_roundoff,
                "rho_abs": self.rho_abs,
                "reasons": list(self.reasons),
                "states": {n: {"bounded": self.bounded[n], "lo": self.lo[n], "hi": self.hi[n]}
                           for n in self.bounded}}


class _Forms:
    """Affine forms of the signals over [states | disturbances] plus a constant."""

    def __init__(self, n_x: int) -> None:
        self.n_x = n_x
        self.d_lo: list[float] = []
        self.d_hi: list[float] = []
        self.vals: dict[str, tuple[np.ndarray, np.ndarray] | None] = {}
        self.version: dict[str, int] = {}
        self.diff: dict[str, tuple[str, int, str, int, np.ndarray]] = {}

    def fresh(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = lo.shape[0]
        k0 = len(self.d_lo)
        self.d_lo += [float(v) for v in lo]
        self.d_hi += [float(v) for v in hi]
        F = np.zeros((n, self.n_x + k0 + n))
        F[np.arange(n), self.n_x + k0 + np.arange(n)] = 1.0
        return F, np.zeros(n)

    def set(self, name: str, v: tuple[np.ndarray, np.ndarray] | None) -> None:
        self.vals[name] = v
        self.version[name] = self.version.get(name, 0) + 1
        self.diff.pop(name, None)

    def width(self, F: np.ndarray) -> np.ndarray:
        cols = self.n_x + len(self.d_lo)
        if F.shape[1] < cols:
            F = np.hstack([F, np.zeros((F.shape[0], cols - F.shape[1]))])
        return F

    def interval(self, v: tuple[np.ndarray, np.ndarray], x_lo: np.ndarray,
                 x_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        F, c = v
        F = self.width(F)
        lo = np.concatenate([x_lo, self.d_lo])
        hi = np.concatenate([x_hi, self.d_hi])
        fin = np.isfinite(lo) & np.isfinite(hi)
        mid = (lo[fin] + hi[fin]) / 2
        centre = F[:, fin] @ mid + c
        r = np.abs(F[:, fin]) @ ((hi - lo)[fin] / 2)
        r[(F[:, ~fin] != 0).any(axis=1)] = np.inf
        return centre - r, centre + r


def _absmul(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """|A| v with 0 · inf = 0 (an entry that does not depend on an unbounded one stays finite)."""
    fin = np.isfinite(v)
    out = np.abs(A[:, fin]) @ v[fin]
    out[(A[:, ~fin] != 0).any(axis=1)] = np.inf
    return out


def _hull_source(f: _Forms, op: Affine) -> tuple[str, str, np.ndarray] | None:
    """(d, a, E) if ``op`` is ``out = E a + I d`` with d = clamp(b − E a) recorded unchanged."""
    if len(op.terms) != 2 or op.bias is not None:
        return None
    for (Md, d), (Ma, a) in (op.terms, op.terms[::-1]):
        if d in f.diff and Md.ndim == 2 and Md.shape == (1, 1) and Md[0, 0] == 1.0:
            b, vb, a0, va, E = f.diff[d]
            if (a0 == a and Ma.ndim == 2 and Ma.shape == E.shape and np.array_equal(Ma, E)
                    and f.version.get(a) == va and f.version.get(b) == vb):
                return d, a, E
    return None


def _diff_source(f: _Forms, op: Affine) -> tuple[str, int, str, int, np.ndarray] | None:
    """(b, ver b, a, ver a, E) if ``op`` is ``out = I b − E a`` (scalar out)."""
    if len(op.terms) != 2 or op.bias is not None:
        return None
    for (Mb, b), (Ma, a) in (op.terms, op.terms[::-1]):
        if (Mb.ndim == 2 and Mb.shape == (1, 1) and Mb[0, 0] == 1.0 and Ma.ndim == 2
                and Ma.shape[0] == 1 and b != a and b != op.out and a != op.out):
            return b, f.version.get(b, 0), a, f.version.get(a, 0), -Ma
    return None


class _Walk:
    """One abstract step of the program (see the module docstring, 1.)."""

    def __init__(self, prog: Program, x_lo: np.ndarray, x_hi: np.ndarray, gamma: float):
        self.prog, self.x_lo, self.x_hi, self.gamma = prog, x_lo, x_hi, gamma
        self.offs: dict[str, int] = {}
        off = 0
        for s in prog.states:
            self.offs[s.name] = off
            off += s.size
        self.f = _Forms(off)

    def run(self) -> _Forms:
        f = self.f
        for s in self.prog.states:
            F = np.zeros((s.size, f.n_x))
            F[np.arange(s.size), self.offs[s.name] + np.arange(s.size)] = 1.0
            f.vals[s.name] = (F, np.zeros(s.size))
        for x in self.prog.inputs:
            if x.max_abs is None:
                raise ProgramError(f"ranges: input {x.name!r} has no declared range (max_abs)")
            m = np.full(int(x.size), float(x.max_abs))
            f.set(x.name, f.fresh(-m, m))
        for op in self.prog.ops:
            self.op(op)
        return f

    def op(self, op: Any) -> None:
        f = self.f
        if isinstance(op, Affine):
            self.affine(op)
        elif isinstance(op, Clamp):
            self.clamp(op)
        elif isinstance(op, Integrate):
            s, r = f.vals[op.state], f.vals[op.rate]
            if s is None or r is None:
                f.set(op.state, None)
            else:
                f.set(op.state, (f.width(s[0]) + op.T * f.width(r[0]), s[1] + op.T * r[1]))
        elif isinstance(op, Assign):
            f.set(op.out, f.vals[op.inp])
        elif isinstance(op, Mul):
            self.mul(op)
        elif isinstance(op, Step):  # 0 or 1, whatever its input
            n = self.prog.sizes[op.out]
            f.set(op.out, f.fresh(np.zeros(n), np.ones(n)))
        elif isinstance(op, Loop):
            for w in op.writes:
                f.set(w, None)
        elif isinstance(op, QPSolve):
            f.set(op.out, None)
        else:  # pragma: no cover - Program validates the op types
            raise ProgramError(f"ranges: unknown op {op!r}")

    def affine(self, op: Affine) -> None:
        f = self.f
        hull = _hull_source(f, op)
        if hull is not None:
            d, a, E = hull
            b = f.diff[d][0]
            va, vb = f.vals[a], f.vals[b]
            if va is not None and vb is not None:
                a_lo, a_hi = f.interval((E @ f.width(va[0]), E @ va[1]), self.x_lo, self.x_hi)
                b_lo, b_hi = f.interval(vb, self.x_lo, self.x_hi)
                # rounding: fl(a + fl(b − a)) may pass b by γ(|a| + |b|), never a (no creep)
                slack = 4 * self.gamma * (np.maximum(np.abs(a_lo), np.abs(a_hi))
                                          + np.maximum(np.abs(b_lo), np.abs(b_hi)))
                lo = np.minimum(a_lo, b_lo - slack)
                hi = np.maximum(a_hi, b_hi + slack)
                f.set(op.out, f.fresh(lo, hi))
                return
        diff = _diff_source(f, op)
        acc_F: np.ndarray | None = None
        acc_c = np.zeros(self.prog.sizes[op.out]) if op.bias is None else op.bias[:, 0].copy()
        for M, name in op.terms:
            v = f.vals[name]
            if v is None or M.ndim == 1:
                f.set(op.out, None)
                return
            F = M @ f.width(v[0])
            acc_F = F if acc_F is None else f.width(acc_F) + f.width(F)
            acc_c = acc_c + M @ v[1]
        if acc_F is None:
            acc_F = np.zeros((acc_c.shape[0], f.n_x + len(f.d_lo)))
        f.set(op.out, (acc_F, acc_c))
        if diff is not None:
            f.diff[op.out] = diff

    def mul(self, op: Mul) -> None:
        """A fresh symbol on the interval product of the operands (a (1,1) side broadcast)."""
        f = self.f
        va, vb = f.vals[op.a], f.vals[op.b]
        if va is None or vb is None:
            f.set(op.out, None)
            return
        n = self.prog.sizes[op.out]
        (a_lo, a_hi), (b_lo, b_hi) = (
            (np.broadcast_to(lo, (n,)), np.broadcast_to(hi, (n,)))
            for lo, hi in (f.interval(v, self.x_lo, self.x_hi) for v in (va, vb)))
        lo, hi = interval_product(a_lo, a_hi, b_lo, b_hi)
        slack = self.gamma * np.maximum(np.abs(lo), np.abs(hi))  # the product's own rounding
        f.set(op.out, f.fresh(lo - slack, hi + slack))

    def clamp(self, op: Clamp) -> None:
        f = self.f
        n = self.prog.sizes[op.out]
        lo = np.broadcast_to(op.lo, (n, 1))[:, 0]
        hi = np.broadcast_to(op.hi, (n, 1))[:, 0]
        v = f.vals[op.inp]
        diff = f.diff.get(op.inp)
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            if v is not None and not (op.inp == op.out and op.out in self.offs):
                v_lo, v_hi = f.interval(v, self.x_lo, self.x_hi)
                lo, hi = np.clip(v_lo, lo, hi), np.clip(v_hi, lo, hi)
            f.set(op.out, f.fresh(lo, hi))
        elif v is None:
            f.set(op.out, None)
        elif np.all(np.isinf(lo)) and np.all(np.isinf(hi)):
            f.set(op.out, v)
        else:
            v_lo, v_hi = f.interval(v, self.x_lo, self.x_hi)
            f.set(op.out, f.fresh(np.clip(v_lo, lo, hi), np.clip(v_hi, lo, hi)))
        if diff is not None and np.all(op.lo <= 0) and np.all(op.hi >= 0):
            f.diff[op.out] = diff


def interval_product(a_lo: np.ndarray, a_hi: np.ndarray, b_lo: np.ndarray,
                     b_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[lo, hi] of {a·b : a ∈ [a_lo, a_hi], b ∈ [b_lo, b_hi]} elementwise (the four corner
    products; 0·inf is taken as 0)."""
    with np.errstate(invalid="ignore"):
        c = np.stack([a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi])
    c = np.nan_to_num(c, nan=0.0, posinf=np.inf, neginf=-np.inf)
    return c.min(axis=0), c.max(axis=0)


def _contraction(M: np.ndarray) -> tuple[int, np.ndarray] | None:
    """(J, M^J) with ‖M^J‖_∞ < 1, J a power of two ≤ 2^_MAX_DOUBLINGS, else None."""
    P, J = M.copy(), 1
    for _ in range(_MAX_DOUBLINGS + 1):
        if np.max(np.abs(P).sum(axis=1), initial=0.0) < 0.999:
            return J, P
        P, J = P @ P, 2 * J
        if not np.all(np.isfinite(P)):
            return None
    return None


def _series(M: np.ndarray, J: int, PJ: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Elementwise bound of Σ_{k≥0} |M^k| v (v ≥ 0, ‖M^J‖_∞ < 1)."""
    acc, P = np.zeros_like(v), np.eye(M.shape[0])
    for _ in range(J):
        acc += np.abs(P) @ v
        P = P @ M
    return np.linalg.solve(np.eye(M.shape[0]) - np.abs(PJ), acc)


def _reach(M: np.ndarray, N: np.ndarray, c: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray,
           x0: np.ndarray, rnd: np.ndarray, rows: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray] | None:
    """Box of all x_k on the index set ``rows`` (a closed sub-system), or None."""
    Ms, Ns, cs = M[np.ix_(rows, rows)], N[rows], c[rows]
    con = _contraction(Ms) if rows.size else (1, np.zeros((0, 0)))
    if con is None:
        return None
    J, PJ = con
    wc, wr = (w_lo + w_hi) / 2, (w_hi - w_lo) / 2
    z_inf = np.linalg.solve(np.eye(rows.size) - Ms, Ns @ wc + cs)
    dev = _series(Ms, J, PJ, np.abs(Ns) @ wr + rnd[rows])
    trans = _series(Ms, J, PJ, np.abs(x0[rows] - z_inf))
    lo = np.minimum(z_inf - trans, x0[rows]) - dev
    hi = np.maximum(z_inf + trans, x0[rows]) + dev
    return lo, hi


def _closure(M: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Indices reachable from ``seeds`` along M's non-zeros (x_i depends on x_j)."""
    dep = np.abs(M) > 0
    mark = seeds.copy()
    while True:
        new = mark | dep[:, mark].any(axis=1)
        if np.array_equal(new, mark):
            return mark
        mark = new


def _split(prog: Program, f: _Forms, offs: dict[str, int]
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M, N, c, top) of x⁺ = M x + N w + c; ``top`` marks state entries with no form."""
    n_x, n_d = f.n_x, len(f.d_lo)
    M, N, c = np.zeros((n_x, n_x)), np.zeros((n_x, n_d)), np.zeros(n_x)
    top = np.zeros(n_x, dtype=bool)
    for s in prog.states:
        rows = slice(offs[s.name], offs[s.name] + s.size)
        v = f.vals[s.name]
        if v is None:
            top[rows] = True
            continue
        F = f.width(v[0])
        M[rows], N[rows], c[rows] = F[:, :n_x], F[:, n_x:], v[1]
    return M, N, c, top


def state_box(program: Program, real: str = "double") -> StateBox:
    """The state box of ``program`` (QP expanded first if needed); see the module docstring."""
    prog = expand_qp(program) if any(isinstance(o, QPSolve) for o in program.ops) else program
    u = UNIT_ROUNDOFF[real]
    if not prog.states:  # a stateless step: nothing to bound
        return StateBox({}, {}, {}, unit_roundoff=u)
    n_terms = max([len(op.terms) for fo in prog.flat() if isinstance(op := fo.op, Affine)]
                  + [1])
    gamma = 4.0 * len(list(prog.flat())) * (n_terms + 1) * u
    x0 = np.concatenate([s.init[:, 0] for s in prog.states])
    lo, hi = x0.copy(), x0.copy()
    bad = np.zeros(x0.shape, dtype=bool)
    reasons: dict[str, str] = {}
    for _ in range(_MAX_FIXPOINT):
        walk = _Walk(prog, np.where(bad, -np.inf, lo), np.where(bad, np.inf, hi), gamma)
        f = walk.run()
        M, N, c, top = _split(prog, f, walk.offs)
        if top.any():
            reasons.setdefault("top", f"{_names(prog, walk.offs, top)}: depend on a value that "
                               "no clamp bounds (e.g. a QP iterate)")
        bad_now, r = _bounded_rows(prog, walk.offs, M, N, c, f, x0, lo, hi, gamma,
                                   top | bad, reasons)
        good = ~bad_now
        new_lo, new_hi = np.minimum(r[0], lo), np.maximum(r[1], hi)
        grow = ((new_lo < lo) | (new_hi > hi)) & good
        if not grow.any() and np.array_equal(bad_now, bad):
            bad = bad_now
            break
        bad = bad_now
        pad = 1e-9 * np.maximum(np.abs(new_lo), np.abs(new_hi))
        lo, hi = np.where(good, new_lo - pad, x0), np.where(good, new_hi + pad, x0)
    else:
        bad = np.ones(lo.shape, dtype=bool)
        reasons["fix"] = "the state box did not converge (hull/clamp intervals keep growing)"
    good = np.flatnonzero(~bad)
    sub = np.abs(M[np.ix_(good, good)])
    rho = float(np.max(np.abs(np.linalg.eigvals(sub)), initial=0.0)) if good.size else 0.0
    return _result(prog, walk.offs, lo, hi, bad, list(reasons.values()), u, rho)


def _bounded_rows(prog: Program, offs: dict[str, int], M: np.ndarray, N: np.ndarray,
                  c: np.ndarray, f: _Forms, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  gamma: float, bad: np.ndarray, reasons: dict[str, str]
                  ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """(unbounded mask, reachable box) of one fixed-point iteration: drops the entries that
    depend on an unbounded one, on an unstable mode or on an unbounded disturbance."""
    w_lo, w_hi = np.array(f.d_lo), np.array(f.d_hi)
    xm = np.where(bad, np.inf, np.maximum(np.abs(lo), np.abs(hi)))
    mag = _absmul(M, xm) + _absmul(N, np.maximum(np.abs(w_lo), np.abs(w_hi))) + np.abs(c)
    # a state that is a plain copy of one symbol (Assign/Clamp: exact in floating point, the
    # hull allowance is in the symbol) has no rounding of its own
    copy = (~(M != 0).any(axis=1)) & (c == 0) & ((N != 0).sum(axis=1) == 1) & (
        np.abs(N).max(axis=1, initial=0.0) == 1.0)
    mag[copy] = 0.0
    wfin = np.isfinite(w_lo) & np.isfinite(w_hi)
    bad = bad | (N[:, ~wfin] != 0).any(axis=1)
    out_lo, out_hi = np.full(x0.shape, -np.inf), np.full(x0.shape, np.inf)
    for _ in range(x0.size + 1):
        bad = _closure(M, bad)
        rows = np.flatnonzero(~bad)
        Nw = N[:, wfin]
        r = _reach(M, Nw, c, w_lo[wfin], w_hi[wfin], x0, gamma * mag, rows)
        if r is not None and np.all(np.isfinite(r[0])) and np.all(np.isfinite(r[1])):
            out_lo[rows], out_hi[rows] = r
            return bad, (out_lo, out_hi)
        sub = M[np.ix_(rows, rows)]
        ev, V = np.linalg.eig(sub)
        big = np.abs(ev) >= 0.999
        if not big.any():
            bad = np.ones_like(bad)
            break
        mark = np.zeros_like(bad)
        mark[rows[(np.abs(V[:, big]) > 1e-9).any(axis=1)]] = True
        lam = ", ".join(f"{complex(e):.6g}" for e in ev[big])
        reasons.setdefault("eig", f"{_names(prog, offs, mark)}: the state update, with the "
                           f"clamped signals as bounded disturbances, has eigenvalue(s) {lam} "
                           "of modulus ≥ 1 there (no bound from this method)")
        bad = bad | mark
    return bad, (out_lo, out_hi)


def _names(prog: Program, offs: dict[str, int], mask: np.ndarray) -> str:
    out = [f"{s.name}[{i}]" for s in prog.states for i in range(s.size)
           if mask[offs[s.name] + i]]
    return ", ".join(out)


def _result(prog: Program, offs: dict[str, int], lo: np.ndarray, hi: np.ndarray,
            bad: np.ndarray, reasons: list[str], u: float, rho: float) -> StateBox:
    los: dict[str, list[float | None]] = {}
    his: dict[str, list[float | None]] = {}
    bounded: dict[str, bool] = {}
    pad = 1e-6 * np.maximum(np.abs(lo), np.abs(hi)) + 1e-9
    for s in prog.states:
        idx = range(offs[s.name], offs[s.name] + s.size)
        bounded[s.name] = not bad[list(idx)].any()
        los[s.name] = [None if bad[i] else float(lo[i] - pad[i]) for i in idx]
        his[s.name] = [None if bad[i] else float(hi[i] + pad[i]) for i in idx]
    return StateBox(los, his, bounded, reasons, unit_roundoff=u, rho_abs=rho)
