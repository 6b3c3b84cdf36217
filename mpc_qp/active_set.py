"""Exact dual active-set solver for a CondensedQP (dual active set with recursive LDLᵀ).

Method (written for this package; the ideas are those of Goldfarb & Idnani 1983 and of the
DAQP solver of Arnström, Bemporad & Axehill 2022): with z = Z0 p + w, Z0 = −H⁻¹F (the
unconstrained optimum), the QP becomes the least-distance problem in the H-metric

    min_w ½ wᵀHw   s.t.  dlo_j(p) ≤ â_j w ≤ dhi_j(p),   j = 0 … nr−1,

on the nr two-sided rows (a one-sided row and its negation with opposite p-shift are one row,
see ``solvers._pair_rows``), each scaled so that â_j H⁻¹ â_jᵀ = 1.  Its dual is

    min_{μ ≥ 0}  ½ μᵀ Ĝ_W μ + d̂_Wᵀ μ,     Ĝ = Â H⁻¹ Âᵀ  (unit diagonal),  d(p) = d0 + E p,

on a working set W of (row, side) pairs; side +1 is â_j w ≤ dhi_j, side −1 is −â_j w ≤ −dlo_j
(signed rows s·â_j, signed right-hand sides d̂ = dhi or −dlo).  The solver keeps Ĝ_W = L D Lᵀ
(unit lower L, D > 0) and changes it by one row at a time:

* add (row, side): one forward substitution (O(|W|²)), the new pivot D_new is the squared
  H⁻¹-distance of the row from the span of W; D_new ≤ ``eps_dep`` means linearly dependent;
* remove entry k: the trailing block is updated by the rank-one update of Gill, Golub, Murray
  & Saunders (1974, method C1), O(|W|²), every pivot stays ≥ its old value > 0.

One *iteration* is one pass of the loop (one add, one remove, one dependent-row dual step, or
the final optimality check):

1. if a violated row j is pending (it was dependent on W), take the dual step along the null
   direction (−c, 1), Ĝ_W c = ĝ_j, to the first blocking entry (c_i > 0), remove that entry
   and try to add j again (with its multiplier t); nothing blocking means the dual is
   unbounded, i.e. the QP is infeasible;
2. else solve Ĝ_W μ* = −d̂_W; if some μ*_i < 0 step μ ← μ + α(μ* − μ) to the first blocking
   entry and remove it, together with every other entry with μ*_i < 0 and μ_i = 0 (they
   block at the same step; dropping an entry whose μ_i is 0 leaves the dual point as it is);
   else μ = μ*, find the most violated row (primal residual on the
   scaled rows > ``tol_primal``; none: optimal) and add it (μ_j = 0), or mark it pending if
   it is dependent on W.  The μ* of the next pass after such an add needs no new solve: with
   Ĝ_W c = ĝ_j (one back substitution with the l of the add), μ*_j = v_j / D_j (v_j the
   violation found) and μ*_W = μ_W − μ*_j c (Goldfarb & Idnani's step, full length).

The slacks never need w: â_j w = −Σ_i s_i μ_i Ĝ[j, r_i].  With m inputs the first move u = u(t_k) =
u_z z + u_p p ∈ R^m (thesis (5-36)/(5-69) per input; z sample-major) is u = ku_p p − Σ_i s_i μ_i
ku[:, r_i] (ku_p (m, np), ku (m, nr); or, if the row of u_q(t_k) or of Δu_q(t_k) is active, u_q is
that bound exactly), clamped per input q to the first-move box [lo1_q, hi1_q] = [max(u_min,q,
u_prev,q + du_min,q), min(u_max,q, u_prev,q + du_max,q)] (input units, e.g. V; the clamp only
removes rounding at an optimum).  Every u/Δu row of the condensed QP acts on one input, so this box
is a product of m intervals.  Divisions are guarded (a pivot D or dn ≤ eps_dep, a dual ratio
denominator μ_i − μ*_i ≤ DEN_MIN gives 0, which the invariants D > eps_dep, μ ≥ 0 > μ*_i rule out;
the ratio μ_i/(μ_i − μ*_i) is clamped to [0, 1], where it lies; multipliers are taken from μ* ≥ 0 as
max(μ*, 0)), and every stored iterate is saturated to ±``data.sat`` (SATURATION of the C type, far
above the values of any reachable solve): inactive in every run we know of, these make every float
of the iteration finite for any parameter with |p_k| ≤ P_LIMIT, which ``codegen.prove`` needs.

Guarantees of the returned move (``ActiveSetResult.status``):

* ``"optimal"``: the exact QP optimum (up to rounding and ``tol_primal`` on the scaled rows);
* ``"cap"``: the iteration cap was hit: u = clamp(ku_p p, lo1, hi1) per input, the unconstrained
  optimum's first move clamped to the first-move box.  lo1 ≤ hi1 (every input) is checked before, so
  this u satisfies u_min ≤ u ≤ u_max and du_min ≤ u − u_prev ≤ du_max; holding it over the horizon
  (z = Zhold u + Zhold_p p returned) satisfies every u/Δu row of the QP as well (Δu = 0 after the
  first move, which needs du_min ≤ 0 ≤ du_max);
* ``"infeasible"``: lo1 > hi1 for some input (u_prev outside [u_min − du_max, u_max − du_min]: no
  u/Δu-feasible move exists, an exact certificate for the u/Δu QP) or the dual was found unbounded:
  u = clamp(clamp(ku_p p, u_prev + du_min, u_prev + du_max), u_min, u_max) per input — the amplitude
  limits win over the rate limits.

Faithful twin.  :func:`active_set_solve` runs on Python floats with the loop structure, the
operation order and the guards of the C emitted by ``codegen.qp_c``, so the C double build
reproduces it to the last bits (the C test checks 1e-12).  Nothing in the hot path uses numpy.
Warm start with μ = 0 (dual feasible) on the previous working set: from the previous result its
factor is reused (the C keeps it in static storage), from a bare list of (row, side) the set
is re-factored row by row (dependent rows skipped); the entries whose μ* < 0 are then all
dropped in the first iteration (μ = 0 on each of them, a zero dual step), where they used to
be dropped one per iteration (the worst closed-loop steps of the δ-MPC FTC, whose warm set
had turned wholly wrong, took 3–4 iterations more).

Chain warm set (``ActiveSetData.chain_s``, ``chain_rows``; the u/Δu rows of every input sample,
the usual MPC rows): the unconstrained optimum's input samples s_k = u(t_{k+j}) are clipped one
after the other, s_k to [max(u_min, s_{k−1} + du_min), min(u_max, s_{k−1} + du_max)] (s_{−1} =
u_prev, per input), and the rows where a clip binds (the u row where its bound is the tighter,
else the Δu row, on that side) form a set, one row per sample at most, so never dependent.  A
first pass that does not end optimal (some μ* < 0 on the warm set, or a violated row) replaces W
by that set (re-factored, μ = 0) instead of its dual step or add, unless W is that set already
or, after a violated row, a non-empty W within it (the adds then grow it); a cold call (W = ∅)
thus starts from it after its first pass too.  With the chain set a blocking dual step removes
its blocking entry only (a wholly wrong warm set is replaced instead; without it every entry
with μ* < 0 and μ = 0 is dropped, as above).  On the δ-MPC FTC the answer then differs from
that set in one or two rows where the previous step's set needed up to 14 iterations (its rows
changing side one by one, or all dropped at once).  The switch comes before the dual step of
that first pass (its ratio test and step would be dropped with W).  Each sample is read off its
u row's bound, s = (dhi_r − dhi0_r)·chain_k (that row's E p is −s / chain_k), not from an
nch × np product.

Structure of the u/Δu rows (with the chain tables, each checked offline to 1e-9): the E p of
the Δu row of sample c follows from the u rows of c and of the sample before (Δu_c = s_c −
s_{c−m}, s_{−m…−1} = u_prev), two products instead of np (``ep_src``, ``ep_coef``), and the
unconstrained first move is read off the u rows' E p likewise; the violation scan sums
a = Σ s μ Ĝ[r, :] over the Δu rows only and sets the u rows from them by prefix sums per input
(u = u_prev + Σ Δu: a_u(c) = rs_u Σ_{l≤c} a_du(l) / rs_du, ``sum_k``).  A value ≥ 0 by
construction (a pivot, α of the rank-one update, a multiplier after its max(·, 0) test, the
dual ratio μ/(μ − μ*)) is saturated on one side only.

Measured (``benchmarks/qp_peers.py``, Cortex-M4F float under qemu -icount, 1 000 golden
closed-loop steps, warm): the QP call takes median / worst 1 240 / 4 760 instructions at T = 0.1
(1 520 / 5 920 before these changes and the written-out loops of ``codegen.qp_c_unroll``),
1 240 / 3 360 at T = 0.01 and 560 / 2 880 at T = 0.001; the whole c-float controller step
1 440 / 5 000, 1 440 / 3 560 and 800 / 3 160 (1 760 / 6 160, 1 720 / 4 280, 1 000 / 3 800
before; iterations unchanged, worst 6 at T = 0.1), its objects 16 032 B of flash in the
linked image (the sections ``--gc-sections`` keeps).

Iteration cap: ``2·nc`` until :func:`calibrate_cap` sets 2 × the measured worst case.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sl

from .active_set_kernel import (
    DEN_MIN,
    P_LIMIT,
    SATURATION,
    _add_row,
    _clamp,
    _first_box,
    _iterate,
    _params_ep,
    _u_unconstrained,
    _Work,
)
from .condensed import CondensedQP
from .exceptions import QPParameterError
from .solvers import _pair_rows

__all__ = ["ActiveSetData", "ActiveSetResult", "active_set_matrices", "active_set_solve",
           "calibrate_cap", "with_cap", "without_chain", "NO_BOUND", "P_LIMIT", "STATUS_CODES",
           "DEN_MIN", "SATURATION", "saturation"]

#: stands for ±∞ on an unpaired row (finite so that float32 C tables can hold it)
NO_BOUND = 1e30


def saturation(real: str) -> float:
    """The iterate saturation of a C build of type ``real`` ("double" or "float")."""
    return SATURATION[real]


#: status string -> integer code returned by the emitted C
STATUS_CODES = {"optimal": 0, "cap": 1, "infeasible": 2, "bad_input": 3}


@dataclass(frozen=True)
class ActiveSetData:
    """Offline constants of the dual active-set solver (float64; emitted verbatim into C).

    Two-sided rows j = 0 … nr−1 (scaled, see module docstring):
    ``G`` (nr, nr) Gram matrix Ĝ = Â H⁻¹ Âᵀ, unit diagonal; ``E`` (nr, np) parameter map;
    ``dhi0``, ``dlo0`` (nr,) constant bounds (dhi = dhi0 + E p, dlo = dlo0 + E p, dlo0 =
    −NO_BOUND on an unpaired row); ``ku_p`` (m, np), ``ku`` (m, nr): u = ku_p p − Σ s μ ku[:, r];
    ``Zp`` (nz, np), ``Zr`` (nz, nr): z = Zp p − Σ s μ Zr[:, r] (Python only, not emitted);
    ``Zhold`` (nz, m), ``Zhold_p`` (nz, np): z = Zhold u + Zhold_p p of the move u held
    over the horizon (cap/infeasible result);
    ``rows`` (nr, 2) one-sided indices (upper, lower; −1 none); ``row_scale`` (nr,) scale of
    each two-sided row; ``i_uprev`` index of u_prev[0] in p (u_prev = p[i_uprev:i_uprev+m]);
    ``u_min``, ``u_max``, ``du_min``, ``du_max`` (m,) per-input bounds in input units;
    ``tol_primal`` violation tolerance on the scaled rows (units √(cost)); ``eps_dep``
    dependency threshold on a new pivot D (dimensionless, Ĝ has unit diagonal);
    ``tol_ratio`` smallest null-direction entry c_i taken as blocking; ``max_iter`` cap;
    ``nc`` number of one-sided rows of the QP; ``first_kind`` (nr,) int: 1 for the row
    u_min,i ≤ u_i(t_k) ≤ u_max,i, 2 for du_min,i ≤ u_i(t_k) − u_prev,i ≤ du_max,i, else 0, and
    ``first_input`` (nr,) int: that input i — when such a row is active u_i is set to its
    bound exactly (instead of through the multipliers, whose rounding is amplified when the
    active rows are nearly dependent in the H⁻¹ metric).
    """

    G: np.ndarray
    E: np.ndarray
    dhi0: np.ndarray
    dlo0: np.ndarray
    ku_p: np.ndarray
    ku: np.ndarray
    Zp: np.ndarray
    Zr: np.ndarray
    Zhold: np.ndarray
    Zhold_p: np.ndarray
    rows: np.ndarray
    row_scale: np.ndarray
    i_uprev: int
    u_min: np.ndarray
    u_max: np.ndarray
    du_min: np.ndarray
    du_max: np.ndarray
    tol_primal: float
    eps_dep: float
    tol_ratio: float
    max_iter: int
    nc: int
    first_kind: np.ndarray
    first_input: np.ndarray
    #: saturation of the stored iterates (active_set_kernel.SATURATION of the C real type)
    sat: float = SATURATION["double"]
    #: chain warm set (module docstring): ``chain_s`` (nch, np) the input samples of the
    #: unconstrained optimum, s = chain_s p, row k·m + i = u_i(t_{k+j}) (nch = (Nu+1)·m);
    #: ``chain_rows`` (nch, 2) the two-sided rows of u_i and of Δu_i at that sample (side +1
    #: the max bound); nch = 0 (rows not recognised): no chain warm set; ``chain_k`` (nch,)
    #: −1 / row_scale of each sample's u row: the sample is s = (dhi_r − dhi0_r)·chain_k (the
    #: u row's E p, so the solver reads it off its bounds instead of an nch × np product)
    chain_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    chain_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=int))
    chain_k: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: rows whose E p follows from earlier ones (with the chain tables; the Δu row of a sample
    #: from the u rows of it and of the sample before, or u_prev): ``ep_src`` (nr, 3) int
    #: (ra, rb, kp), ``ep_coef`` (nr, 2): E_j p = A·(E p)_ra + B·((E p)_rb, or p_kp if rb < 0);
    #: ra = −1: E_j p summed over p (empty tables: every row so)
    ep_src: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=int))
    ep_coef: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    #: (nch, 2) [1 / rs of the sample's Δu row, rs of its u row]: the violation scan sets the
    #: u rows' values from the Δu rows' (prefix sums per input); empty: every row summed
    sum_k: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    m = property(lambda self: int(self.ku_p.shape[0]), doc="number of inputs")
    nz = property(lambda self: int(self.Zp.shape[0]), doc="number of QP variables")
    nr = property(lambda self: int(self.G.shape[0]), doc="number of one-sided rows")
    np_ = property(lambda self: int(self.E.shape[1]), doc="number of parameters")


@dataclass(frozen=True)
class ActiveSetResult:
    """One solve: z (nz,) in the qp's basis, u = u(t_k) (input units; a float for one input,
    the (m,) array for m inputs), the working set as
    ((two-sided row, side ±1), …) — the warm start for the next call (empty after "cap" /
    "infeasible") —, its multipliers ``mu`` (≥ 0, scaled rows), ``dual`` (nc,) multipliers of
    the one-sided unscaled rows A_in z ≤ b, iteration count and status (see module docstring).
    ``factor``: the final L D Lᵀ of the working set (optimal only), reused by a warm start
    from this result (the C keeps it in its static work storage likewise).
    """

    z: np.ndarray
    u: float | np.ndarray
    active: tuple[tuple[int, int], ...]
    mu: tuple[float, ...]
    dual: np.ndarray
    iterations: int
    status: str
    factor: _Work | None = field(default=None, repr=False, compare=False)


def active_set_matrices(qp: CondensedQP, *, tol_primal: float = 1e-9, eps_dep: float = 1e-10,
                        tol_ratio: float = 1e-12, max_iter: int | None = None
                        ) -> ActiveSetData:
    """Precompute the solver constants for ``qp`` (Cholesky of H; see module docstring).

    Any number of inputs m ≥ 1 (sample-major z, per-input limits).  Needs positive definite
    H, rows paired as in ``solvers._pair_rows`` (unpaired rows get dlo0 = −NO_BOUND), and per
    input u_min < u_max, du_min ≤ 0 ≤ du_max for the cap guarantee.
    """
    m = qp.m
    lim = {k: np.asarray(qp.settings.vector(k, m), dtype=float).reshape(m)
           for k in ("u_min", "u_max", "du_min", "du_max")}
    if not (np.all(lim["du_min"] <= 0.0) and np.all(0.0 <= lim["du_max"])):
        raise QPParameterError("active set: need du_min <= 0 <= du_max (held move feasible)")
    try:
        cf = sl.cho_factor(qp.H, lower=True)
    except np.linalg.LinAlgError as exc:
        raise QPParameterError("active set: H is not positive definite") from exc
    Z0 = -sl.cho_solve(cf, qp.F)
    pairs = _pair_rows(qp)
    iu = np.array([i for i, _ in pairs], dtype=int)
    A = qp.A_in[iu]
    HiA = sl.cho_solve(cf, A.T)  # H⁻¹ Aᵀ (nz, nr)
    g = np.einsum("ij,ji->i", A, HiA)
    if np.any(g <= 0):
        raise QPParameterError("active set: a constraint row is zero")
    rs = 1.0 / np.sqrt(g)
    Zr = HiA * rs[None, :]
    G = (A * rs[:, None]) @ Zr
    G = 0.5 * (G + G.T)
    np.fill_diagonal(G, 1.0)
    E = rs[:, None] * (qp.S[iu] - A @ Z0)
    dhi0 = rs * qp.b0[iu, 0]
    dlo0 = np.array([-rs[k] * qp.b0[j, 0] if j >= 0 else -NO_BOUND
                     for k, (_, j) in enumerate(pairs)])
    Uzi = np.linalg.inv(qp.U_z)
    hold = np.kron(np.ones((qp.Nu + 1, 1)), np.eye(m))  # U = [u; u; …] (sample-major)
    kind, inp = _first_kinds(qp, iu)
    chain_s, chain_rows = _chain_tables(qp, pairs, Z0)
    chain_k = -1.0 / rs[chain_rows[:, 0]]
    if not np.allclose(E[chain_rows[:, 0]] * chain_k[:, None], chain_s, rtol=1e-9,
                       atol=1e-9 * max(1.0, float(np.abs(chain_s).max(initial=0.0)))):
        chain_s, chain_rows, chain_k = np.zeros((0, qp.np_)), np.zeros((0, 2), dtype=int), \
            np.zeros(0)
    ep_src, ep_coef = _derived_rows(E, rs, chain_rows, m, qp.slice_of("u_prev").start)
    nc = qp.nc
    return ActiveSetData(
        G=G, E=E, dhi0=dhi0, dlo0=dlo0, ku_p=qp.u_z @ Z0 + qp.u_p,
        ku=qp.u_z @ Zr, Zp=Z0, Zr=Zr, Zhold=Uzi @ hold,
        Zhold_p=-Uzi @ qp.U_p, rows=np.array(pairs, dtype=int).reshape(-1, 2), row_scale=rs,
        i_uprev=qp.slice_of("u_prev").start, u_min=lim["u_min"], u_max=lim["u_max"],
        du_min=lim["du_min"], du_max=lim["du_max"], tol_primal=float(tol_primal),
        eps_dep=float(eps_dep), tol_ratio=float(tol_ratio),
        max_iter=int(2 * nc if max_iter is None else max_iter), nc=nc,
        first_kind=kind, first_input=inp, chain_s=chain_s, chain_rows=chain_rows,
        chain_k=chain_k, ep_src=ep_src, ep_coef=ep_coef, sum_k=_prefix_rows(G, rs, chain_rows, m))


def _first_kinds(qp: CondensedQP, iu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(kind, input) per two-sided row: kind 1 / 2 for the rows whose upper row is the u_max /
    du_max row of u_i(t_k) ("u_max[0]" for m = 1, "u_max[0,i]" otherwise), checked to act on
    u_i(t_k) alone (A row = u_z[i], S row = −u_p[i] resp. e_{u_prev,i} − u_p[i]); else 0."""
    kind = np.zeros(len(iu), dtype=int)
    inp = np.zeros(len(iu), dtype=int)
    n_up = qp.slice_of("u_prev").start
    names = {}
    for i in range(qp.m):
        sfx = "[0]" if qp.m == 1 else f"[0,{i}]"
        names[f"u_max{sfx}"] = (1, i)
        names[f"du_max{sfx}"] = (2, i)
    for j, r in enumerate(iu):
        lab = qp.row_labels[r] if r < len(qp.row_labels) else ""
        if lab not in names:
            continue
        kd, i = names[lab]
        if not np.allclose(qp.A_in[r], qp.u_z[i]):
            continue
        e = np.zeros(qp.np_)
        if kd == 2:
            e[n_up + i] = 1.0
        if np.allclose(qp.S[r], e - qp.u_p[i]):
            kind[j], inp[j] = kd, i
    return kind, inp


def _chain_tables(qp: CondensedQP, pairs: list[tuple[int, int]], Z0: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(chain_s, chain_rows) of the chain warm set: the unconstrained samples U_z Z0 + U_p and,
    per sample k and input i, the two-sided rows "u_max[k(,i)]"/"u_min[…]" and
    "du_max[…]"/"du_min[…]" (upper row first), checked to act on that sample (A row = U_z row
    resp. dU_z row); a QP without all of them gets empty tables (no chain warm set)."""
    m, n1 = qp.m, qp.Nu + 1
    by_upper = {qp.row_labels[u]: (j, lo) for j, (u, lo) in enumerate(pairs)
                if u < len(qp.row_labels)}
    rows = np.zeros((n1 * m, 2), dtype=int)
    for k in range(n1):
        for i in range(m):
            sfx = f"[{k}]" if m == 1 else f"[{k},{i}]"
            for c, (name, A) in enumerate((("u", qp.U_z), ("du", qp.dU_z))):
                j, lo = by_upper.get(f"{name}_max{sfx}", (-1, -1))
                if (j < 0 or lo < 0 or qp.row_labels[lo] != f"{name}_min{sfx}"
                        or not np.allclose(qp.A_in[pairs[j][0]], A[k * m + i])):
                    return np.zeros((0, qp.np_)), np.zeros((0, 2), dtype=int)
                rows[k * m + i, c] = j
    return qp.U_z @ Z0 + qp.U_p, rows


def _derived_rows(E: np.ndarray, rs: np.ndarray, chain_rows: np.ndarray, m: int, i_up: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(ep_src, ep_coef): the Δu row d of sample c from the u rows (Δu_c = s_c − s_{c−m},
    s_c = −(E p)_u / rs_u; s_{−m…−1} = u_prev), checked on E (1e-9 relative; else, or without
    chain rows, empty tables)."""
    nr = E.shape[0]
    src = np.full((nr, 3), -1, dtype=int)
    coef = np.zeros((nr, 2))
    for c, (ru, rd) in enumerate(chain_rows):
        src[rd, 0], coef[rd, 0] = ru, rs[rd] / rs[ru]
        if c >= m:
            rp = chain_rows[c - m][0]
            src[rd, 1], coef[rd, 1] = rp, -rs[rd] / rs[rp]
            pred = coef[rd, 0] * E[ru] + coef[rd, 1] * E[rp]
        else:
            src[rd, 2], coef[rd, 1] = i_up + c, rs[rd]
            pred = coef[rd, 0] * E[ru]
            pred[i_up + c] += rs[rd]
        if not np.allclose(pred, E[rd], rtol=0.0, atol=1e-9 * np.abs(E[rd]).max()):
            return np.zeros((0, 3), dtype=int), np.zeros((0, 2))
    derived = src[:, 0] >= 0
    used = src[derived, :2]
    if chain_rows.shape[0] == 0 or np.any(derived[used[used >= 0]]):  # sources summed over p
        return np.zeros((0, 3), dtype=int), np.zeros((0, 2))
    return src, coef


def _prefix_rows(G: np.ndarray, rs: np.ndarray, chain_rows: np.ndarray, m: int) -> np.ndarray:
    """sum_k: Ĝ's column of the u row of sample c is rs_u Σ_{l≤c, same input} Ĝ[:, du_l] /
    rs_du (u = u_prev + Σ Δu), checked to 1e-9; else (or no chain rows) empty."""
    n = chain_rows.shape[0]
    k = np.column_stack([1.0 / rs[chain_rows[:, 1]], rs[chain_rows[:, 0]]]) if n else None
    cum = np.zeros((m, G.shape[0]))
    for c in range(n):
        cum[c % m] += G[:, chain_rows[c, 1]] * k[c, 0]
        if not np.allclose(cum[c % m] * k[c, 1], G[:, chain_rows[c, 0]], rtol=0.0, atol=1e-9):
            return np.zeros((0, 2))
    return k if n else np.zeros((0, 2))


def without_chain(data: ActiveSetData) -> ActiveSetData:
    """A copy of ``data`` without the chain warm set (the earlier warm-start rule; smaller C,
    e.g. for the fallback beside an explicit law)."""
    return replace(data, chain_s=np.zeros((0, data.np_)), chain_rows=np.zeros((0, 2), dtype=int),
                   chain_k=np.zeros(0), ep_src=np.zeros((0, 3), dtype=int),
                   ep_coef=np.zeros((0, 2)), sum_k=np.zeros((0, 2)))


def with_cap(data: ActiveSetData, max_iter: int) -> ActiveSetData:
    """A copy of ``data`` with another iteration cap (≥ 1)."""
    if max_iter < 1:
        raise QPParameterError("max_iter must be >= 1")
    return replace(data, max_iter=int(max_iter))


def active_set_solve(data: ActiveSetData, p,
                     warm: ActiveSetResult | Sequence[tuple[int, int]] | None = None,
                     max_iter: int | None = None) -> ActiveSetResult:
    """Solve the QP at p exactly (dual active set), warm-started from ``warm``.

    ``warm``: the previous result (its factor is reused, as the C does when called with the
    working set it returned last time) or a working set ((row, side), …), re-factored with
    repeated, out-of-range or dependent rows skipped.  ``max_iter``: cap (default
    ``data.max_iter``).  Raises QPParameterError on a bad/NaN p (the C returns "bad_input").
    See the module docstring for what each status returns.
    """
    cap = data.max_iter if max_iter is None else int(max_iter)
    if cap < 1:
        raise QPParameterError("max_iter must be >= 1")
    pc, dhi, dlo, ep = _params_ep(data, p)
    a, b, lo1, hi1 = _first_box(data, pc)
    u_unc = _u_unconstrained(data, pc, ep)
    if not all(lo1[i] <= hi1[i] for i in range(data.m)):
        return _fallback(data, pc, _clamp_box(u_unc, a, b, data), "infeasible", 0)
    wk = _warm_work(data, warm)
    status, iters = _iterate(data, wk, dhi, dlo, cap, pc)
    if status == "infeasible":
        return _fallback(data, pc, _clamp_box(u_unc, a, b, data), status, iters)
    if status != "optimal":
        u = [_clamp(u_unc[i], lo1[i], hi1[i]) for i in range(data.m)]
        return _fallback(data, pc, u, status, iters)
    u = _move(data, wk, u_unc, a, b)
    u = [_clamp(u[i], lo1[i], hi1[i]) for i in range(data.m)]
    return _result(data, pc, wk, u, iters)


def _clamp_box(u: list[float], a: list[float], b: list[float],
               data: ActiveSetData) -> list[float]:
    """Infeasible move: per input clamp to [u_prev + du_min, u_prev + du_max] (= [a, b]),
    then to [u_min, u_max] (the amplitude limits win over the rate limits)."""
    return [_clamp(_clamp(u[i], a[i], b[i]), float(data.u_min[i]), float(data.u_max[i]))
            for i in range(data.m)]


def _move(data: ActiveSetData, wk: _Work, u_unc: list[float], a: list[float],
          b: list[float]) -> list[float]:
    """Optimal move u_i = u_unc,i − Σ_W s μ ku[i, r] (input units); an active first-move row
    of input i (``first_kind``) fixes u_i to its bound exactly."""
    out = []
    for ii in range(data.m):
        acc = u_unc[ii]
        kr = data.ku[ii]
        for i in range(wk.nw):
            t = wk.mu[i] * float(kr[wk.wr[i]])
            acc = acc - t if wk.ws[i] > 0 else acc + t
        out.append(acc)
    for i in range(wk.nw):
        kd = int(data.first_kind[wk.wr[i]])
        ii = int(data.first_input[wk.wr[i]])
        if kd == 1:
            out[ii] = float(data.u_max[ii]) if wk.ws[i] > 0 else float(data.u_min[ii])
        if kd == 2:
            out[ii] = b[ii] if wk.ws[i] > 0 else a[ii]
    return out


def _as_u(data: ActiveSetData, u: list[float]) -> float | np.ndarray:
    """The move as returned: a float for one input, the (m,) array otherwise."""
    return float(u[0]) if data.m == 1 else np.array(u, dtype=float)


def _warm_work(data: ActiveSetData, warm) -> _Work:
    """The starting factor: a copy of the previous result's (μ = 0) or W re-factored."""
    if isinstance(warm, ActiveSetResult):
        f = warm.factor
        if f is not None and f.nz == data.nz and f.nr == data.nr:
            wk = f.copy()
            for i in range(wk.nw):
                wk.mu[i] = 0.0
            return wk
        warm = warm.active
    wk = _Work(data.nz, data.nr, data.sat)
    G = data.G.tolist()
    for row, side in warm or ():
        if 0 <= row < data.nr and side in (1, -1) and not wk.inw[row]:
            _add_row(wk, G, int(row), int(side), 0.0, data.nz, data.eps_dep)
    return wk


def _result(data: ActiveSetData, pc: list[float], wk: _Work, u: list[float],
            iters: int) -> ActiveSetResult:
    """Optimal result: z = Zp p − Σ s μ Zr[:, r] and the one-sided multipliers (numpy)."""
    pa = np.asarray(pc)
    y = np.zeros(data.nr)
    for i in range(wk.nw):
        y[wk.wr[i]] = wk.mu[i] if wk.ws[i] > 0 else -wk.mu[i]
    z = data.Zp @ pa - data.Zr @ y
    dual = np.zeros(data.nc)
    for j, (iu, il) in enumerate(data.rows):
        if y[j] > 0:
            dual[iu] = y[j] * data.row_scale[j]
        elif y[j] < 0 and il >= 0:
            dual[il] = -y[j] * data.row_scale[j]
    active = tuple((wk.wr[i], wk.ws[i]) for i in range(wk.nw))
    return ActiveSetResult(z=z, u=_as_u(data, u), active=active, mu=tuple(wk.mu[:wk.nw]),
                           dual=dual,
                           iterations=iters, status="optimal", factor=wk)


def _fallback(data: ActiveSetData, pc: list[float], u: list[float], status: str,
              iters: int) -> ActiveSetResult:
    """Cap / infeasible result: the held move u over the horizon, empty working set."""
    z = data.Zhold @ np.asarray(u, dtype=float) + data.Zhold_p @ np.asarray(pc)
    return ActiveSetResult(z=z, u=_as_u(data, u), active=(), mu=(), dual=np.zeros(data.nc),
                           iterations=iters, status=status)


def calibrate_cap(data: ActiveSetData, p_samples: Iterable, *, warm_chain: bool = True,
                  factor: float = 2.0) -> tuple[int, dict[str, float]]:
    """Iteration cap = max(nz + 1, ⌈factor × worst measured count⌉) over ``p_samples``.

    Every sample is solved cold; with ``warm_chain`` also warm-started from the previous
    sample's working set (the samples then act as a trajectory).  The probing solves use a
    cap of 50·nr so that the worst case is seen.  Returns (cap, info) with the worst and
    median counts and the number of samples; infeasible samples are counted but skipped.
    """
    probe = 50 * data.nr
    cold: list[int] = []
    warm_counts: list[int] = []
    prev: ActiveSetResult | None = None
    n_cap = 0
    for p in p_samples:
        r = active_set_solve(data, p, max_iter=probe)
        if r.status == "infeasible":
            continue
        n_cap += r.status == "cap"
        cold.append(r.iterations)
        if warm_chain:
            rw = active_set_solve(data, p, warm=prev, max_iter=probe)
            n_cap += rw.status == "cap"
            warm_counts.append(rw.iterations)
            prev = rw
    if not cold:
        raise QPParameterError("calibrate_cap: no feasible sample")
    worst = max(cold + warm_counts)
    cap = max(data.nz + 1, int(np.ceil(factor * worst)))
    info = {"worst_cold": float(max(cold)), "median_cold": float(np.median(cold)),
            "worst_warm": float(max(warm_counts)) if warm_counts else float("nan"),
            "median_warm": float(np.median(warm_counts)) if warm_counts else float("nan"),
            "n_samples": float(len(cold)), "n_probe_cap": float(n_cap)}
    return cap, info
