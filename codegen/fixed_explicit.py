"""The explicit MPC law in fixed point: box test, search tree and affine law on integers.

A :class:`~codegen.program.QPSolve` op whose solver is the explicit law
(:class:`codegen.qp_embed.EmbeddedQP` with method "explicit", tree of :mod:`mpc_qp.explicit`)
is planned by :func:`plan_explicit` into an :class:`ExplicitPlan` and run by
:func:`explicit_fixed_step` (the bit-true twin of the C of :mod:`codegen.fixed_c_explicit`):
comparisons against the tree's hyperplanes (materialised from its law pairs,
``ExplicitTree.node_h``/``node_c``) and one affine law, integers only.

Arithmetic (p: the QP parameter signal in its format Q(Wp, Fp), raw integers p_j; u: the
move signal in Q(Wu, Fu); W = the config's coefficient ``word``)
-------------------------------------------------------------------------------------------
1. Box: lo_j = ⌈p_min_j 2^Fp⌉, hi_j = ⌊p_max_j 2^Fp⌋ (inward, inside p's format).  A p with
   some p_j outside [lo_j, hi_j] gets status 1 ("outside_box") and is *clipped* entrywise onto
   the box: the law runs at the nearest box point (there is no online exact solver in fixed
   point; the first-move box of the clipped point need not hold for the true u_prev, so the
   move is also limited to [u_min, u_max], step 4).
2. Coefficients (hyperplane normals h and law gains K, each a row a over p): column shifts
   ls_j = B − e_j ≥ 0, e_j the binary exponent of max(|p_min_j|, |p_max_j|) and B = max e_j;
   the scaled row â_j = a_j 2^−ls_j takes the normalised total fraction F = Wc − (⌊log₂ max|â|⌋
   + 2) of ``coef_scaling = "element"`` and â_j is quantised to Wc-bit integers (config
   rounding, saturate); the stored integer is A_j = R(â_j 2^F) · 2^ls_j.  So every product
   A_j p_j has F + Fp fraction bits (the row product Σ A_j p_j is exact), and each row keeps Wc
   significant bits relative to its largest entry *as it meets p* (a τ_a column ~1/400 of the
   angle columns keeps its bits).  Wc = W, less the bits the int64 budget needs
   (Σ_j |A_j| max|p_j| < 2^62 for every row, checked at plan time); a law's F is also at most
   60 − Fp − e(k_l) so that its offset k_l 2^(F + Fp) fits (a law with K ≈ 0 is a constant;
   with K = 0, e.g. u = u_max, F is that bound).
3. Node test: S = Σ_j H_qj p_j, child 0 iff S ≤ C_q, C_q = ⌊c_q 2^(F_q + Fp)⌋ (clipped to
   ±(2^62 − 1)).  For an integer S, S ≤ ⌊x⌋ ⇔ S ≤ x: the threshold is exact, only the
   quantised normal (and p's own quantisation) moves a point across a plane.
4. Law l: acc = Σ_j K_lj p_j + k_l, k_l = R(k 2^(F_l + Fp)); v = round_shift(acc, F_l + Fp −
   Fu) is limited to the rate box [up + du_lo, up + du_hi] (up = round_shift(p_uprev, Fp −
   Fu), du_lo/du_hi the rate limits quantised inward into u's format; the float law's
   first-move clamp, which a clipped law needs, see mpc_qp.explicit), u = fit(v, Wu)
   (counted: store_overflow), then min/max with [u_min, u_max] quantised inward (counted, with
   the rate limit: clamp_active).
5. No region (the infeasible pseudo-law or an unresolved cell): status 2 ("no_region"), u =
   the u_prev entry of the (clipped) p brought into u's format and limited to [u_min, u_max]:
   the previous move is held.

Effect of the quantised planes on u (:func:`error_bound`)
---------------------------------------------------------
At a p that the integer tests route like the float tree, |u − u_float(p)| ≤ e_law =
max_l Σ_j δK_lj |p_j|max + δk_l + δu, δ one LSB of each quantised value (the largest error of
any rounding mode).  A test can flip only inside the slab |h_q·p − c_q| ≤ ε_q = Σ_j δH_qj |p_j|max;
the point then lands in a neighbouring cell at Euclidean distance ≤ ε_q/‖h_q‖₂ (one flipped
plane), and because the mpQP law u*(p) is continuous and piecewise affine its error there is at
most 2·max_l ‖K_l‖₂ · ε_q/‖h_q‖₂ (the neighbour's law and u* each move by at most their
gradient norm times the distance).  :func:`error_bound` returns e_law + that routing term,
from the plan's formats alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exceptions import FixedPointError, Int64OverflowRisk
from .fixed_core import _LIM, FixedConfig, QFormat, round_shift

__all__ = ["ExplicitPlan", "plan_explicit", "explicit_fixed_step", "error_bound",
           "EXPLICIT_FIXED_STATUS"]

#: status of one fixed-point explicit step (the C ``sbw_ctrl_state.qp_status``)
EXPLICIT_FIXED_STATUS = {"ok": 0, "outside_box": 1, "no_region": 2}


@dataclass(frozen=True, eq=False)
class ExplicitPlan:
    """Integer tables of the explicit law of one QPSolve op (module doc).

    ``lo``/``hi`` (np,): the box in p's raw integers; ``plane_h`` (nq, np) and ``plane_c``
    (nq,): the distinct node hyperplanes (stored integers, fraction ``plane_frac`` + Fp);
    ``node_plane`` (nn,), ``node_next`` (nn, 2), ``root``, ``depth``: the tree (child codes
    ≥ 0 nodes, < 0 leaf −law − 1); ``law_K`` (nl, np), ``law_k`` (nl,), ``law_shift`` (nl,):
    the laws and their store shifts F_l + Fp − Fu; ``u_lo``/``u_hi``: the input limits in u's
    format; ``i_uprev``: index of u_prev in p, ``hold_shift`` = Fp − Fu; ``coef_bits``: Wc;
    ``col_shift`` (np,): ls_j; ``du_lo``/``du_hi``: the rate limits in u's format;
    ``tree``: the float law it realises.
    """

    uid: str
    out: str
    inp: str
    in_q: QFormat
    out_q: QFormat
    lo: np.ndarray
    hi: np.ndarray
    plane_h: np.ndarray
    plane_c: np.ndarray
    plane_frac: np.ndarray
    node_plane: np.ndarray
    node_next: np.ndarray
    root: int
    depth: int
    law_K: np.ndarray
    law_k: np.ndarray
    law_frac: np.ndarray
    law_shift: np.ndarray
    u_lo: int
    u_hi: int
    i_uprev: int
    hold_shift: int
    coef_bits: int
    col_shift: np.ndarray
    rounding: str
    du_lo: int
    du_hi: int
    tree: Any

    @property
    def n_laws(self) -> int:
        return int(self.law_K.shape[0])

    def table_bytes(self) -> int:
        """Bytes of the emitted C tables (:mod:`codegen.fixed_c_explicit` element types)."""
        from .fixed_c_explicit import table_bytes

        return table_bytes(self)


def _rows_q(A: np.ndarray, ls: np.ndarray, bits: int, rounding: str,
            fmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stored integers and total fraction F ≤ ``fmax`` per row of A (module doc, step 2)."""
    As = np.ldexp(A, -ls[None, :])
    out = np.zeros(A.shape, dtype=np.int64)
    fr = np.zeros(A.shape[0], dtype=np.int64)
    for i, row in enumerate(As):
        m = float(np.max(np.abs(row))) if row.size else 0.0
        F = min(bits - (math.frexp(m)[1] + 1), int(fmax[i])) if m > 0 else int(fmax[i])
        base = min(F, bits)
        raw = QFormat(bits, base).to_int(np.ldexp(row, F - base), rounding, "saturate")
        out[i] = raw << ls
        fr[i] = F
    return out, fr


def _row_bound(M: np.ndarray, pmax: np.ndarray) -> int:
    """max_row Σ_j |M_ij| · pmax_j in exact integers."""
    if not M.size:
        return 0
    a = np.abs(M.astype(object))
    return int(max(sum(int(v) * int(w) for v, w in zip(r, pmax, strict=True)) for r in a))


def _big(x: np.ndarray, frac: np.ndarray, rounding: str) -> np.ndarray:
    """round(x 2^frac) per entry as int64, clipped to ±(2^62 − 1)."""
    v = np.ldexp(np.asarray(x, dtype=float), frac.astype(int))
    r = {"floor": np.floor, "ceil": np.ceil, "trunc": np.trunc, "fix": np.trunc,
         "around": np.around}[rounding](v)
    return np.clip(r, -(_LIM - 1), _LIM - 1).astype(np.int64)


def _box_ints(tree: Any, in_q: QFormat) -> tuple[np.ndarray, np.ndarray]:
    lo = in_q.to_int(tree.p_min, "ceil", "saturate")
    hi = in_q.to_int(tree.p_max, "floor", "saturate")
    if np.any(lo > hi):
        raise FixedPointError("explicit law: the box is narrower than one LSB of p's format")
    return lo, hi


def plan_explicit(uid: str, op: Any, in_q: QFormat, out_q: QFormat,
                  cfg: FixedConfig) -> ExplicitPlan:
    """The integer tables of the explicit law of QPSolve ``op`` (module doc)."""
    tree = op.solver.tree
    qp = op.qp
    if qp.m != 1:
        raise FixedPointError("explicit law: one input only")
    lo, hi = _box_ints(tree, in_q)
    pmax = np.maximum(np.abs(lo), np.abs(hi))
    e = np.array([math.frexp(max(abs(a), abs(b)))[1]
                  for a, b in zip(tree.p_min, tree.p_max, strict=True)])
    ls = (e.max() - e).astype(np.int64)
    nn = tree.n_nodes
    H = tree.node_h if nn else np.zeros((0, qp.np_))
    c = tree.node_c if nn else np.zeros(0)
    planes, which = np.unique(np.hstack([H, c.reshape(-1, 1)]), axis=0, return_inverse=True)
    K = tree.law_K.reshape(tree.n_laws, qp.np_)
    # a row's offset must fit too: F_l ≤ 60 − Fp − e(k_l) (a law with K ≈ 0 is a constant)
    kcap = np.array([60 - in_q.frac - math.frexp(max(abs(v), 1.0))[1] for v in tree.law_k])
    hcap = np.full(planes.shape[0], 1 << 20)
    for bits in range(cfg.word, 1, -1):
        Hq, hf = _rows_q(planes[:, :-1], ls, bits, cfg.rounding, hcap)
        Kq, kf = _rows_q(K, ls, bits, cfg.rounding, kcap)
        k0 = _big(tree.law_k, kf + in_q.frac, cfg.rounding)
        lb = _row_bound(Kq, pmax) + (int(np.max(np.abs(k0))) if k0.size else 0)
        if max(_row_bound(Hq, pmax), lb) < _LIM:
            break
    else:  # pragma: no cover - 2-bit coefficients always fit
        raise Int64OverflowRisk(f"op {uid}: explicit law products cannot be kept below 2^62")
    Cq = np.floor(np.ldexp(planes[:, -1], (hf + in_q.frac).astype(int)))
    Cq = np.clip(Cq, -(_LIM - 1), _LIM - 1).astype(np.int64)
    sh = (kf + in_q.frac - out_q.frac).astype(np.int64)
    if sh.size and sh.min() < 1:
        raise FixedPointError(f"op {uid}: explicit law store shift {int(sh.min())} < 1 "
                              f"(u's format is finer than the law's products)")
    i_up = qp.slice_of("u_prev").start
    ulo = int(out_q.to_int(np.array([qp.u_min]).reshape(-1)[:1], "ceil", "saturate")[0])
    uhi = int(out_q.to_int(np.array([qp.u_max]).reshape(-1)[:1], "floor", "saturate")[0])
    dlo = int(out_q.to_int(np.array([qp.du_min]).reshape(-1)[:1], "ceil", "saturate")[0])
    dhi = int(out_q.to_int(np.array([qp.du_max]).reshape(-1)[:1], "floor", "saturate")[0])
    return ExplicitPlan(
        uid, op.out, op.p, in_q, out_q, lo, hi, Hq, Cq, hf,
        np.asarray(which, dtype=np.int64).reshape(-1), tree.node_next.reshape(nn, 2),
        int(tree.root), int(tree.depth), Kq, k0, kf, sh, ulo, uhi, int(i_up),
        in_q.frac - out_q.frac, bits, ls, cfg.rounding, dlo, dhi, tree)


def _fit(v: int, q: QFormat, overflow: str) -> tuple[int, bool]:
    if q.min_int <= v <= q.max_int:
        return v, False
    if overflow == "saturate":
        return min(max(v, q.min_int), q.max_int), True
    m = 1 << q.word
    w = v % m
    return (w - m if w >= m >> 1 else w), True


def explicit_fixed_step(p: ExplicitPlan, praw: Any, overflow: str = "saturate"
                        ) -> tuple[int, int, dict[str, int]]:
    """(raw u, status, counter increments) of the law at raw parameter ``praw`` (np ints)."""
    x = [int(v) for v in np.asarray(praw).reshape(-1)]
    status = 0
    for j, (a, b) in enumerate(zip(p.lo, p.hi, strict=True)):
        if x[j] < a or x[j] > b:
            status = EXPLICIT_FIXED_STATUS["outside_box"]
            x[j] = min(max(x[j], int(a)), int(b))
    code = p.root
    for _ in range(p.depth):
        if code < 0:
            break
        q = int(p.node_plane[code])
        s = sum(int(h) * v for h, v in zip(p.plane_h[q], x, strict=True))
        code = int(p.node_next[code, 0 if s <= int(p.plane_c[q]) else 1])
    law = -code - 1
    cnt = {"store_overflow": 0, "clamp_active": 0}
    up = int(round_shift(np.array([x[p.i_uprev]], dtype=np.int64), p.hold_shift,
                         p.rounding)[0])
    if code >= 0 or law >= p.n_laws:
        status = EXPLICIT_FIXED_STATUS["no_region"]
        v = up
    else:
        acc = int(p.law_k[law]) + sum(int(k) * v for k, v in zip(p.law_K[law], x, strict=True))
        a = int(round_shift(np.array([acc], dtype=np.int64), int(p.law_shift[law]),
                            p.rounding)[0])
        v = min(max(a, up + p.du_lo), up + p.du_hi)
        cnt["clamp_active"] += int(v != a)
    v, ov = _fit(v, p.out_q, overflow)
    cnt["store_overflow"] += int(ov)
    c = min(max(v, p.u_lo), p.u_hi)
    cnt["clamp_active"] += int(c != v)
    return c, status, cnt


def _lsb(frac: np.ndarray) -> np.ndarray:
    """One LSB at ``frac`` fraction bits: the largest error of a value rounded there in any
    mode (saturating a rounded-up row maximum included)."""
    return np.ldexp(1.0, -np.asarray(frac, dtype=int))


def error_bound(p: ExplicitPlan) -> float:
    """Bound on |u_fixed − u_float_law| at a represented parameter inside the box (module doc:
    law quantisation e_law plus the routing term of one flipped plane)."""
    pm = np.ldexp(np.maximum(np.abs(p.lo), np.abs(p.hi)).astype(float), -p.in_q.frac)
    sc = np.ldexp(1.0, p.col_shift.astype(int))
    dK = _lsb(p.law_frac)[:, None] * sc[None, :]
    e_law = float(np.max(dK @ pm + _lsb(p.law_frac + p.in_q.frac)))
    # one LSB of u for the store, two more for the rate box (up's rounding, du's inward
    # rounding; a clamp moves by at most the largest change of its value and bounds)
    e_law += 3.0 * float(_lsb(np.array([p.out_q.frac]))[0])
    if not p.plane_h.size:
        return e_law
    dH = _lsb(p.plane_frac)[:, None] * sc[None, :]
    Hf = np.ldexp(p.plane_h.astype(float), -p.plane_frac[:, None].astype(int))
    eps = dH @ pm / np.maximum(np.linalg.norm(Hf, axis=1), 1e-300)
    # the clamped law's gradient: a law's, or a rate bound's (u_prev's entry, norm 1)
    lip = max(float(np.max(np.linalg.norm(p.tree.law_K, axis=1))) if p.n_laws else 0.0, 1.0)
    return e_law + 2.0 * lip * float(np.max(eps))
