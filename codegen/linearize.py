"""A controller program linearised at the origin, and the gains a (quantised) program realises.

* :func:`controller_jacobian`: one step of a program as next-state and output rows over
  [states; inputs] (forward mode; a Clamp passes the derivative where its float input lies
  strictly inside the bounds; a Mul a ⊙ b gives b ⊙ da + a ⊙ db with the values at the
  origin; a Step (piecewise constant) has derivative 0 and the value of its test at the
  origin, also at the threshold itself, where it is not differentiable; an explicit-law QP is
  the affine law of its region at p = 0),
  with the constants of a fixed-point plan's ops replaced by the values they represent.
* :func:`closed_loop_matrix` / :func:`closed_loop_radius`: with a ZOH plant x⁺ = A_q x + B_q u,
  y = C x, the one-step matrix of the linear loop and its δ-stability (lmi.certificate).
* :func:`coefficient` and :func:`read_gains`: the represented coefficient of one term, and the
  gains a program realises, read back through the program's ``meta["gain_terms"]`` (recorded by
  whoever built the program: gain name → where it sits), so nothing here knows signal names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from lmi.certificate import delta_margin

from .fixed_explicit import ExplicitPlan
from .fixed_plan import AffinePlan, FixedPlan, FloatOpPlan, IntegratePlan
from .harness import MEASURED
from .program import Affine, Assign, Clamp, Integrate, Loop, Mul, Program, QPSolve, Step

__all__ = ["controller_jacobian", "closed_loop_matrix", "closed_loop_radius", "coefficient",
           "read_gains", "GainTerm"]

#: one realised gain: (op output, term input, scale, offset): gain = (coefficient − offset) · scale
GainTerm = tuple[str, str, float, float]


def _term_value(t: Any) -> np.ndarray:
    """Represented value of a plan term: raw · 2^−(frac + block exponent)."""
    return np.ldexp(t.coef.astype(float), -(t.coef_q.frac + t.coef_exp))


def _represented_terms(op: Affine, p: AffinePlan) -> list[np.ndarray]:
    """The represented coefficient of each of ``op``'s terms, in ``op.terms`` order: with
    per-matrix scaling one plan term per program term; with element scaling a term is split
    into blocks (same input, disjoint entries), which sum back to the represented matrix."""
    if len(p.terms) == len(op.terms):
        return [_term_value(t) for t in p.terms]
    names = [n for _, n in op.terms]
    if len(set(names)) != len(names):  # pragma: no cover - the controllers never repeat one
        raise ValueError(f"op {op.out!r}: repeated input with split coefficient blocks")
    out = []
    for M, n in op.terms:
        acc = np.zeros(np.shape(M))
        for t in p.terms:
            if t.input == n:
                acc = acc + _term_value(t)
        out.append(acc)
    return out


def _origin_law(op: QPSolve, p: Any) -> tuple[np.ndarray, np.ndarray]:
    """(represented, float) gain row of the explicit law of ``op`` in the region of p = 0
    (clipped onto the box); zero for the infeasible pseudo-law; a bound's gradient where the
    first-move clamp is active.  ``p``: its ExplicitPlan or
    None (float)."""
    tree = op.solver.tree
    x = np.clip(np.zeros(tree.p_min.shape), tree.p_min, tree.p_max)
    code = tree.root
    while code >= 0:
        code = int(tree.node_next[code, 0 if tree.node_h[code] @ x <= tree.node_c[code] else 1])
    law = -code - 1
    if law >= tree.n_laws:
        z = np.zeros((1, x.size))
        return z, z
    K = tree.law_K[law].reshape(1, -1)
    mv = tree.move
    u = float(K[0] @ x) + float(tree.law_k[law])
    uc = u if mv is None else mv.clamp(u, list(x))
    if uc != u:  # a clipped law: the bound's gradient
        g = np.zeros((1, x.size))
        if uc not in (mv.u_min, mv.u_max):
            g[0, mv.i_uprev] = 1.0
        return g, g
    if isinstance(p, ExplicitPlan):
        return np.ldexp(p.law_K[law].astype(float), -int(p.law_frac[law])).reshape(1, -1), K
    return K, K


def _lin_tree(program: Program, plan: FixedPlan | None) -> list[Any]:
    """Op tree for :func:`_controller_jacobian`: ("aff", out, [(Mj, Mv, inp, sched)], bias),
    ("int", state, rate, Tj, Tv), ("clamp", out, inp, lo, hi), ("copy", out, inp),
    ("mul", out, a, b), ("step", out, inp, threshold),
    ("loop", iters, body). ``Mj``/``Tj`` (Jacobian constants) are the represented (quantised)
    values for the fixed-domain ops of ``plan``; ``Mv``/``Tv``, biases and clamp bounds (the
    operating point) are always the program's float64 values."""
    ops_by_uid = {f.uid: f.op for f in program.flat()}

    def from_op(op: Any, p: Any = None) -> Any:
        if isinstance(op, Affine):
            Mj = (_represented_terms(op, p) if isinstance(p, AffinePlan)
                  else [M for M, _ in op.terms])
            return ("aff", op.out, [(mj, M, n, M.ndim == 1)
                                    for mj, (M, n) in zip(Mj, op.terms, strict=True)], op.bias)
        if isinstance(op, Integrate):
            Tj = (math.ldexp(float(p.T_int), -(p.T_q.frac + p.T_exp))
                  if isinstance(p, IntegratePlan) else op.T)
            return ("int", op.state, op.rate, Tj, op.T)
        if isinstance(op, Clamp):
            return ("clamp", op.out, op.inp, op.lo, op.hi)
        if isinstance(op, Assign):
            return ("copy", op.out, op.inp)
        if isinstance(op, Mul):
            return ("mul", op.out, op.a, op.b)
        if isinstance(op, Step):
            return ("step", op.out, op.inp, op.threshold)
        if isinstance(op, QPSolve) and getattr(op.solver, "tree", None) is not None:
            Kj, Kv = _origin_law(op, p)  # the explicit law is affine around the origin
            return ("aff", op.out, [(Kj, Kv, op.p, False)], None)
        raise TypeError(op)  # pragma: no cover

    def walk_prog(ops: Sequence[Any]) -> list[Any]:
        return [("loop", op.iters, walk_prog(op.body)) if isinstance(op, Loop) else from_op(op)
                for op in ops]

    if plan is None:
        return walk_prog(program.ops)

    def walk_plan(ops: Sequence[Any]) -> list[Any]:
        out = []
        for p in ops:
            if isinstance(p, tuple):
                out.append(("loop", p[2], walk_plan(p[3])))
            else:
                out.append(from_op(ops_by_uid[p.uid], p))
        return out

    return walk_plan(plan.ops)


def controller_jacobian(program: Program, plan: FixedPlan | None
                         ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """One controller step linearised at the origin (states, y, r, τ_a all 0; forward-mode:
    a Clamp passes the derivative where its float64 input lies strictly inside the bounds,
    else 0, so the QP's dual projections give multipliers 0 and the input/rate clamps are
    inactive there): next states S and output row U over z = [states; inputs]."""
    names = [s.name for s in program.states] + list(program.input_names)
    sizes = [program.sizes[n] for n in names]
    nz = int(sum(sizes))
    J: dict[str, np.ndarray] = {}
    V: dict[str, np.ndarray] = {}
    off = 0
    for n, k in zip(names, sizes, strict=True):
        E = np.zeros((k, nz))
        E[:, off:off + k] = np.eye(k)
        J[n] = E
        V[n] = np.zeros((k, 1))
        off += k
    it = [0]

    def run(tree: list[Any]) -> None:
        for t in tree:
            kind = t[0]
            if kind == "aff":
                n_out = program.sizes[t[1]]
                acc = np.zeros((n_out, nz))
                val = np.zeros((n_out, 1)) if t[3] is None else np.array(t[3], dtype=float)
                for Mj, Mv, n, sch in t[2]:
                    if sch:
                        acc = acc + Mj[it[-1]] * J[n]
                        val = val + Mv[it[-1]] * V[n]
                    else:
                        acc = acc + Mj @ J[n]
                        val = val + Mv @ V[n]
                J[t[1]], V[t[1]] = acc, val
            elif kind == "int":
                J[t[1]] = J[t[1]] + t[3] * J[t[2]]
                V[t[1]] = V[t[1]] + t[4] * V[t[2]]
            elif kind == "clamp":
                v, lo, hi = V[t[2]], t[3], t[4]
                inside = ((v > lo) & (v < hi)).astype(float)
                J[t[1]] = inside * J[t[2]]
                V[t[1]] = np.minimum(np.maximum(v, lo), hi)
            elif kind == "copy":
                J[t[1]], V[t[1]] = J[t[2]], V[t[2]]
            elif kind == "mul":  # d(a ⊙ b) = b ⊙ da + a ⊙ db at the operating point
                a, b = t[2], t[3]
                J[t[1]], V[t[1]] = V[b] * J[a] + V[a] * J[b], V[a] * V[b]
            elif kind == "step":  # piecewise constant: derivative 0 (module doc)
                J[t[1]] = np.zeros_like(J[t[2]])
                V[t[1]] = (V[t[2]] >= t[3]).astype(float)
            else:
                it.append(0)
                for k in range(t[1]):
                    it[-1] = k
                    run(t[2])
                it.pop()

    run(_lin_tree(program, plan))
    S = np.vstack([J[s.name] for s in program.states])
    U = J[program.outputs[0]]
    return S, U, names


def closed_loop_matrix(program: Program, Aq: np.ndarray, Bq: np.ndarray, C: np.ndarray,
                       plan: FixedPlan | None = None, measured: str = MEASURED) -> np.ndarray:
    """One-step matrix Φ of the linear loop: ZOH plant x⁺ = A_q x + B_q u, y = C x (float64,
    the design model) with the controller linearised at the origin (:func:`controller_jacobian`:
    clamps inactive, QP multipliers 0), its constants quantised as in ``plan`` (float64 if
    None); r and τ_a are exogenous and left out; y is the input ``measured``.  State order
    [x; controller states]."""
    S, U, names = controller_jacobian(program, plan)
    ns = sum(program.sizes[s.name] for s in program.states)
    names = list(program.input_names)
    iy = ns + sum(program.sizes[n] for n in names[:names.index(measured)])
    py = program.sizes[measured]
    Ss, Sy = S[:, :ns], S[:, iy:iy + py]
    Us, Uy = U[:, :ns], U[:, iy:iy + py]
    return np.block([[Aq + Bq @ Uy @ C, Bq @ Us], [Sy @ C, Ss]])


def closed_loop_radius(program: Program, Aq: np.ndarray, Bq: np.ndarray, C: np.ndarray,
                       plan: FixedPlan | None = None) -> tuple[float, float]:
    """(ρ, δ-margin): ρ = spectral radius of :func:`closed_loop_matrix` = max |1 + Tλ| over the
    eigenvalues λ of the δ-form loop matrix A_cl = (Φ − I)/T; margin = 1 − ρ computed in the δ
    form (lmi.certificate.delta_margin). δ-stable ⇔ ρ < 1 ⇔ margin > 0."""
    Phi = closed_loop_matrix(program, Aq, Bq, C, plan)
    if not np.all(np.isfinite(Phi)):
        return math.inf, -math.inf
    T = program.T
    Acl = (Phi - np.eye(Phi.shape[0])) / T
    m = delta_margin(Acl, T)
    rho = float(np.max(np.abs(np.linalg.eigvals(Phi))))
    return rho, m


# --------------------------------------------------------------------------------------------
# fragility: the LMI certificate with the quantised gains
# --------------------------------------------------------------------------------------------


def coefficient(program: Program, plan: FixedPlan | None, out: str, inp: str) -> np.ndarray:
    """Represented coefficient of input ``inp`` in the (top-level) Affine writing ``out``."""
    if plan is not None:
        for p in plan.flat:
            if isinstance(p, AffinePlan) and p.out == out:
                vals = [_term_value(t) for t in p.terms if t.input == inp]
                if vals:
                    return np.sum(vals, axis=0)
            if isinstance(p, FloatOpPlan) and isinstance(p.op, Affine) and p.op.out == out:
                for M, n in p.op.terms:
                    if n == inp:
                        return np.asarray(M, dtype=float)
    for op in program.ops:
        if isinstance(op, Affine) and op.out == out:
            for M, n in op.terms:
                if n == inp:
                    return np.asarray(M, dtype=float)
    raise KeyError(f"no term {inp!r} in the op writing {out!r}")


def read_gains(program: Program, plan: FixedPlan | None = None) -> dict[str, np.ndarray]:
    """The gains the (quantised) program realises: for every entry (name → (out, inp, scale,
    offset)) of ``program.meta["gain_terms"]``, (coefficient(out, inp) − offset)·scale. With
    floor rounding Q(−K) ≠ −Q(K), so a gain applied twice with opposite signs may read back
    one LSB apart from its twin; the entry names the term that is read.  The offset is a
    multiple of the identity for a square coefficient (θ of the q form: I + Tθ); an entry with
    a fifth element "scalar" is a scalar gain applied as a multiple of the identity (θ I_q)
    and reads back as its (1,1) entry."""
    terms: dict[str, tuple[Any, ...]] = dict(program.meta.get("gain_terms") or {})
    out: dict[str, np.ndarray] = {}
    for name, (op_out, inp, scale, offset, *rest) in terms.items():
        c = coefficient(program, plan, op_out, inp)
        c = c - offset * (np.eye(c.shape[0]) if c.ndim == 2 and c.shape[0] == c.shape[1] else 1.0)
        c = c * scale
        out[name] = c[:1, :1] if rest and rest[0] == "scalar" else c
    return out
