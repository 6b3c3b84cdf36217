"""Explicit MPC: the CondensedQP solved as a multiparametric QP over a box of parameters.

Method (our implementation of the textbook mpQP approach: Bemporad, Morari, Dua &
Pistikopoulos 2002 for critical regions, Gupta, Bhartiya & Nataraj 2011 for the combinatorial
enumeration with pruning, Tøndel, Johansen & Bemporad 2003 for the search tree):

* Formulation: the scaled least-distance form of ``mpc_qp.active_set`` (two-sided rows,
  Gram matrix Ĝ, bounds d(p) = d0 + E p).  For a working set W of (row, side) pairs with
  Ĝ_W positive definite (LICQ) the optimal multipliers and the move are affine in p,
  μ(p) = −Ĝ_W⁻¹ d̂_W(p), u(p) = K p + k, z(p) = K_z p + k_z, and the critical region is the
  polytope {p in box : μ(p) ≥ 0, every other row satisfied} (H-representation in p).
* Enumeration: depth-first over sets sorted by row index (each set once, |W| ≤ nz).  A set
  whose rows are dependent, or for which no (w, p) with p in the box satisfies its rows with
  equality and all other rows, is pruned with all its supersets (both properties are
  inherited).  A region is kept when its Chebyshev radius in box-scaled coordinates
  (p̃ = (p − centre)/half-width ∈ [−1, 1]^np) exceeds ``r_min``; lower-dimensional sets
  (degenerate, e.g. parallel rows u_0 / Δu_0 both active) are thus dropped, and dual
  degenerate duplicates (same law) merge below.
* Merging: regions with the same first-move law (max |ΔK|·half-width + |Δk| ≤ ``tol_law``,
  input units) share one law; only u is stored.
* Point location: a binary search tree whose nodes name two entries a, b of the pair table
  (the laws, then pseudo-laws that are never leaves: the bounds u_max, u_min, u_prev + du_max,
  u_prev + du_min of the first-move box) and test (K_a − K_b)·p ≤ k_b − k_a, i.e.
  ℓ_a(p) ≤ ℓ_b(p): the law is continuous, so a facet between regions of different laws lies
  on the plane ℓ_a = ℓ_b, and one against a region whose move sits on a bound on ℓ_a = that
  bound; no plane is stored.  The candidates at a node are the pair planes of the facets of
  the regions meeting its cell (:meth:`mpc_qp.explicit_tree.PairPlanes.facet_pair`: the pair
  whose plane is the facet; a facet between regions of one law has none and is never needed
  as a split); the one taken minimises the larger child, counted in law classes, then in
  regions, whose part inside the node cell is full dimensional, tested on the vertices of
  region ∩ cell; a leaf is a cell where one law serves every region.  With one input the
  evaluated move is clamped to the first-move box (:class:`MoveBox`), so a law also serves a
  region whose move sits on a bound of that box (u_max or u_prev + du_max, likewise below)
  when it lies beyond that bound at every vertex of the region's part in the cell (clipping,
  Kvasnica & Fikar 2012, "Clipping-based complexity reduction in explicit MPC"), and a region
  of another law that agrees with it there within ``tol_law``; the laws on one bound form one
  class.  Equal subtrees are stored once (:func:`mpc_qp.explicit_tree.share_subtrees`).  Two
  near-equal laws (at T = 0.001 s laws 3e-7 apart in their gains) leave a plane that float32
  rounding of their coefficients would tilt across the box: such a node names their
  difference, formed in double, against the zero law instead
  (:func:`mpc_qp.explicit_tables.condition_pairs`; the same plane bit for bit in double).
  Parameters with u_prev outside [u_min − du_max, u_max − du_min] make the QP infeasible and
  get the pseudo-law "none".
* Storage (:mod:`mpc_qp.explicit_tables`): the gains keep only the parameter columns they
  depend on (:class:`~mpc_qp.explicit_tables.Reduction`: the δ-MPC law sees angle and
  reference only through their difference, f̂ and τ_a through one combination: 4 of 6
  columns); a node is one 32-bit word, two children of ⌈log₂(nodes + laws + 1)⌉ bits and the
  index of its pair in a table of distinct pairs (two bytes each).  On the δ-MPC FTC (Ny 20,
  Nu 4) over the boxes of ``benchmarks/qp_peers.py``: 471 regions, 143 laws, 1 269 nodes
  (990 with equal subtrees shared), 437 distinct pairs, depth 14 at T = 0.1 (the facet-plane
  tree had 1 079 nodes over 464 stored planes); 222 nodes, depth 13 at T = 0.01; 26 nodes,
  depth 6 at T = 0.001.  Tables (:meth:`ExplicitTree.table_bytes`, float): 7.8 kB, 3.1 kB and
  0.9 kB (the plane tree's were 23.5 kB at T = 0.1).

Evaluation (:func:`explicit_eval`, twin of the emitted C): box test, the reduced parameters
q (:meth:`~mpc_qp.explicit_tables.Reduction.q`), at most ``depth`` node tests
Σ_t (K_at − K_bt)·q_t ≤ k_b − k_a, one affine law over q, its move clamped to the first-move
box (:class:`MoveBox`: inside a region it removes only rounding, or puts a clipped law onto
its bound).  Statuses: "ok", "outside_box"
(also NaN) and "no_region" (infeasible parameter, or an unresolved cell): the caller falls
back to the online solver.  Where it blows up: the candidate count Σ_{k ≤ nz} C(nr, k) 2^k
(12 585 for nz = 5, nr = 10) and the number of regions grow combinatorially with Nu (and with
output rows); the enumeration costs one or two small LPs per surviving candidate.  Measured on
the motor δ-MPC at T = 0.01 (np = 6, loaded host): Nu = 2: 41 regions, 4 s; Nu = 3: 83, 20 s;
Nu = 4: 145 regions (3 277 sets visited, 5 128 LPs), 13 s; Nu = 5: 223 regions (13 661 sets,
21 506 LPs), 408 s; the search tree then adds about as much again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .active_set import NO_BOUND, ActiveSetData, active_set_matrices
from .condensed import CondensedQP
from .exceptions import ExplicitTooLarge, QPParameterError
from .explicit_tables import NodeWords, Reduction, condition_pairs, pack_nodes, reduce_columns
from .explicit_tree import (
    TOL_SIDE,
    Clip,
    PairPlanes,
    ScaledBox,
    TreeBuilder,
    bound_laws,
    share_subtrees,
    tree_items,
)
from .polytope import chebyshev, feasible_with_equalities, vertices

__all__ = ["Region", "MoveBox", "ExplicitTree", "explicit_mpc", "explicit_eval",
           "enumerate_regions", "EXPLICIT_STATUS_CODES", "ExplicitTooLarge"]

#: status string -> integer code returned by the emitted C evaluator
EXPLICIT_STATUS_CODES = {"ok": 0, "outside_box": 1, "no_region": 2}


@dataclass(frozen=True)
class Region:
    """A critical region {p : A p ≤ b} (raw p, non-redundant rows incl. box faces).

    ``active``: the working set ((row, side), …); u = K·p + k (input units); z = Kz p + kz;
    ``law``: index of the merged u-law (−1 before merging; n_laws for the infeasible
    pseudo-regions); ``radius``: Chebyshev radius in box-scaled coordinates.
    """

    active: tuple[tuple[int, int], ...]
    A: np.ndarray
    b: np.ndarray
    K: np.ndarray
    k: float
    Kz: np.ndarray
    kz: np.ndarray
    radius: float
    law: int = -1


@dataclass(frozen=True)
class MoveBox:
    """The first-move box of a single-input QP the law's move is clamped to: with u_prev =
    p[``i_uprev``], u = clamp(clamp(u, u_prev + du_min, u_prev + du_max), u_min, u_max) (the
    amplitude limits win, as in the online solver's infeasible case).  The exact law of a
    region satisfies these rows, so the clamp is inactive there up to rounding, except where
    the tree serves a region on a bound with a clipped neighbour's law (module doc): there it
    gives the bound.  It keeps the emitted C's move within [u_min, u_max] for every parameter
    in the box, which ``codegen.prove`` needs."""

    i_uprev: int
    u_min: float
    u_max: float
    du_min: float
    du_max: float

    @staticmethod
    def of(data: ActiveSetData) -> MoveBox | None:
        """The box of ``data``'s input (None unless there is exactly one input)."""
        if data.m != 1:
            return None
        return MoveBox(int(data.i_uprev), float(data.u_min[0]), float(data.u_max[0]),
                       float(data.du_min[0]), float(data.du_max[0]))

    def clamp(self, u: float, p: list[float]) -> float:
        """The clamped move (twin of the emitted C, same operation order)."""
        up = p[self.i_uprev]
        a, b = up + self.du_min, up + self.du_max
        u = a if u < a else u
        u = b if u > b else u
        u = self.u_min if u < self.u_min else u
        return self.u_max if u > self.u_max else u


@dataclass(frozen=True)
class ExplicitTree:
    """Explicit law with its search tree (raw p coordinates).

    ``p_min``, ``p_max`` (np,): the box; ``law_K`` (nl, np), ``law_k`` (nl,): the laws
    u = K·p + k (the leaves); ``pseudo_K`` (nb, np), ``pseudo_k`` (nb,): pseudo-laws, never
    leaves: the bounds of the first-move box (:func:`mpc_qp.explicit_tree.bound_laws`), then
    (if any node needs them, :func:`mpc_qp.explicit_tables.condition_pairs`) the zero law and
    differences ℓ_a − ℓ_b of near-equal laws; laws and pseudo-laws are the pair table
    (:attr:`pair_K`, :attr:`pair_k`, laws first);
    ``node_pair`` (nn, 2): node i tests the plane between two pair-table entries a, b,
    (K_a − K_b)·p ≤ k_b − k_a (ℓ_a(p) ≤ ℓ_b(p)): true goes to child 0, else child 1;
    ``node_next`` (nn, 2) child codes: ≥ 0 node index, < 0 leaf with law −code − 1 (law
    ``n_laws`` = none); ``root`` the code of the root; ``depth``: longest root-to-leaf path in
    nodes; ``regions``: the critical regions found; ``n_unresolved``: cells the tree could not
    split (evaluated as "no_region"); ``offline_s``: wall time of the whole construction [s];
    ``move``: the first-move box the law's move is clamped to (:class:`MoveBox`; None: no
    clamp); ``reduction``: the parameter columns the pair table's gains depend on
    (:class:`mpc_qp.explicit_tables.Reduction`; None: all), over which the law is evaluated.
    """

    p_min: np.ndarray
    p_max: np.ndarray
    node_pair: np.ndarray
    node_next: np.ndarray
    root: int
    law_K: np.ndarray
    law_k: np.ndarray
    pseudo_K: np.ndarray
    pseudo_k: np.ndarray
    depth: int
    regions: tuple[Region, ...]
    n_unresolved: int
    offline_s: float
    move: MoveBox | None = None
    reduction: Reduction | None = None

    n_laws = property(lambda self: int(self.law_K.shape[0]), doc="distinct affine laws")
    n_nodes = property(lambda self: int(self.node_pair.shape[0]), doc="search-tree nodes")
    pair_K = property(lambda self: np.vstack([self.law_K, self.pseudo_K]),
                      doc="gains of the pair table: the laws, then the bound pseudo-laws")
    pair_k = property(lambda self: np.concatenate([self.law_k, self.pseudo_k]),
                      doc="offsets of the pair table")

    @property
    def node_h(self) -> np.ndarray:
        """(nn, np): the node normals K_a − K_b (derived from the pairs)."""
        K = self.pair_K
        return K[self.node_pair[:, 0]] - K[self.node_pair[:, 1]]

    @property
    def node_c(self) -> np.ndarray:
        """(nn,): the node thresholds k_b − k_a (derived from the pairs)."""
        k = self.pair_k
        return k[self.node_pair[:, 1]] - k[self.node_pair[:, 0]]

    @property
    def n_planes(self) -> int:
        """Distinct node planes, i.e. distinct law pairs."""
        return int(np.unique(self.node_pair, axis=0).shape[0]) if self.n_nodes else 0

    @property
    def columns(self) -> Reduction:
        """The reduction the law is evaluated over (all columns if none was found)."""
        if self.reduction is not None:
            return self.reduction
        return Reduction(tuple(range(self.p_min.shape[0])))

    def node_words(self) -> NodeWords:
        """The packed node table of the emitted C (:func:`mpc_qp.explicit_tables.pack_nodes`)."""
        return pack_nodes(self.node_pair, self.node_next, self.n_laws,
                          self.n_laws + self.pseudo_k.shape[0])

    def table_bytes(self, real_bytes: int = 8) -> int:
        """Size of the C's indexed tables (:mod:`codegen.qp_c_explicit`): box, pair table
        (laws and pseudo-laws: gains over the kept columns, offsets), node words and their
        pairs.  The first-move box and the fold coefficients (at most np + 4 constants, read
        at fixed indices) the compiler folds into the code."""
        npar = self.p_min.shape[0]
        rows = max(self.n_laws + self.pseudo_k.shape[0], 1)
        reals = 2 * npar + rows * (max(len(self.columns.keep), 1) + 1)
        return reals * real_bytes + self.node_words().table_bytes()


# --------------------------------------------------------------------------------------------
# critical regions
# --------------------------------------------------------------------------------------------


def _law(data: ActiveSetData, W: tuple[tuple[int, int], ...]):
    """Affine μ(p), slack-row and u/z laws of working set W (None if Ĝ_W is not PD)."""
    idx = np.array([r for r, _ in W], dtype=int)
    s = np.array([sd for _, sd in W], dtype=float)
    Gw = data.G[np.ix_(idx, idx)] * np.outer(s, s)
    try:
        Lc = np.linalg.cholesky(Gw)
    except np.linalg.LinAlgError:
        return None
    if np.min(np.diag(Lc)) ** 2 <= data.eps_dep:
        return None
    d0 = np.where(s > 0, data.dhi0[idx], data.dlo0[idx])
    Gi = np.linalg.inv(Gw)
    Mmu = -Gi @ (s[:, None] * data.E[idx])
    mmu = -Gi @ (s * d0)
    Sy = np.diag(s)  # y = s ⊙ μ on the rows of W
    Mw = -data.G[:, idx] @ Sy @ Mmu
    mw = -data.G[:, idx] @ Sy @ mmu
    ks = data.ku[0, idx] * s
    K = data.ku_p[0] - ks @ Mmu
    k = -float(ks @ mmu)
    Zs = data.Zr[:, idx] * s[None, :]
    return idx, Mmu, mmu, Mw, mw, K, k, data.Zp - Zs @ Mmu, -Zs @ mmu


def _region_rows(data: ActiveSetData, idx, Mmu, mmu, Mw, mw) -> tuple[np.ndarray, np.ndarray]:
    """Raw rows A p ≤ b of the critical region (without the box)."""
    rows = [-Mmu]
    rhs = [mmu]
    free = np.setdiff1d(np.arange(data.nr), idx)
    rows.append(Mw[free] - data.E[free])
    rhs.append(data.dhi0[free] - mw[free])
    lo = free[data.dlo0[free] > -0.5 * NO_BOUND]
    rows.append(data.E[lo] - Mw[lo])
    rhs.append(mw[lo] - data.dlo0[lo])
    return np.vstack(rows), np.concatenate(rhs)


def _primal_feasible(data: ActiveSetData, Ahat: np.ndarray, W, box: ScaledBox) -> bool:
    """Exists (w, p̃ ∈ [−1,1]) with the rows of W at equality and every row satisfied?"""
    nz, npar = data.nz, data.np_
    Eh = data.E * box.h[None, :]
    Ec = data.E @ box.c
    idx = np.array([r for r, _ in W], dtype=int)
    s = np.array([sd for _, sd in W], dtype=float)
    d0 = np.where(s > 0, data.dhi0[idx], data.dlo0[idx])
    Aeq = np.hstack([Ahat[idx], -Eh[idx]])
    beq = d0 + Ec[idx]
    lo = np.flatnonzero(data.dlo0 > -0.5 * NO_BOUND)
    Aub = np.vstack([np.hstack([Ahat, -Eh]), np.hstack([-Ahat[lo], Eh[lo]]),
                     np.hstack([np.zeros((2 * npar, nz)), box.A])])
    bub = np.concatenate([data.dhi0 + Ec, -(data.dlo0[lo] + Ec[lo]), box.b])
    return feasible_with_equalities(Aeq, beq, Aub, bub)


def _make_region(data: ActiveSetData, W, box: ScaledBox, r_min: float
                 ) -> tuple[Region | None, bool]:
    """(region or None, LICQ holds)."""
    law = _law(data, W)
    if law is None:
        return None, False
    idx, Mmu, mmu, Mw, mw, K, k, Kz, kz = law
    A, b = _region_rows(data, idx, Mmu, mmu, Mw, mw)
    As, bs = box.to_scaled(A, b)
    As = np.vstack([As, box.A])
    bs = np.concatenate([bs, box.b])
    ch = chebyshev(As, bs)
    if not ch.radius > r_min:
        return None, True
    vt = vertices(As, bs, ch.center)
    if vt is not None:
        As, bs = As[vt[1]], bs[vt[1]]
    Ar, br = box.to_raw(As, bs)
    return Region(active=tuple(W), A=Ar, b=br, K=K, k=k, Kz=Kz, kz=kz,
                  radius=ch.radius), True


def enumerate_regions(qp: CondensedQP, p_min, p_max, *, data: ActiveSetData | None = None,
                      r_min: float = 1e-7, max_regions: int | None = None
                      ) -> tuple[list[Region], dict[str, int]]:
    """All full-dimensional critical regions of ``qp`` over the box (see module docstring).

    Returns (regions, counts) with counts of visited sets, LICQ failures, pruned sets and LPs.
    ``max_regions``: stop with :class:`ExplicitTooLarge` as soon as more regions are found
    (a caller that falls back to an online method need not pay for the whole enumeration).
    """
    data = active_set_matrices(qp) if data is None else data
    if data.m != 1:
        raise QPParameterError(f"explicit law: built for one input; this QP has {data.m} "
                               "(use the online active-set solver)")
    box = ScaledBox(p_min, p_max)
    if box.c.size != data.np_:
        raise QPParameterError(f"explicit: box has {box.c.size} entries, p has {data.np_}")
    Ahat = qp.A_in[data.rows[:, 0]] * data.row_scale[:, None]
    paired = data.dlo0 > -0.5 * NO_BOUND
    regions: list[Region] = []
    cnt = {"visited": 0, "dependent": 0, "pruned": 0, "lp": 0}
    stack: list[tuple[tuple[int, int], ...]] = [()]
    while stack:
        W = stack.pop()
        cnt["visited"] += 1
        if W:
            reg, licq = _make_region(data, W, box, r_min)
            cnt["lp"] += 1 if licq else 0
            if not licq:
                cnt["dependent"] += 1
                continue
            if reg is not None:
                regions.append(reg)
                if max_regions is not None and len(regions) > max_regions:
                    raise ExplicitTooLarge(f"explicit law: more than {max_regions} critical "
                                           f"regions over the box")
            else:
                cnt["lp"] += 1
                if not _primal_feasible(data, Ahat, W, box):
                    cnt["pruned"] += 1
                    continue
        else:
            reg = _unconstrained_region(data, box, r_min)
            if reg is not None:
                regions.append(reg)
        if len(W) >= data.nz:
            continue
        start = W[-1][0] + 1 if W else 0
        for j in range(data.nr - 1, start - 1, -1):
            sides = (1, -1) if paired[j] else (1,)
            for sd in sides:
                stack.append((*W, (j, sd)))
    return regions, cnt


def _unconstrained_region(data: ActiveSetData, box: ScaledBox, r_min: float) -> Region | None:
    """W = ∅: z = Zp p where every row holds."""
    lo = np.flatnonzero(data.dlo0 > -0.5 * NO_BOUND)
    A = np.vstack([-data.E, data.E[lo]])
    b = np.concatenate([data.dhi0, -data.dlo0[lo]])
    As, bs = box.to_scaled(A, b)
    As = np.vstack([As, box.A])
    bs = np.concatenate([bs, box.b])
    ch = chebyshev(As, bs)
    if not ch.radius > r_min:
        return None
    vt = vertices(As, bs, ch.center)
    if vt is not None:
        As, bs = As[vt[1]], bs[vt[1]]
    Ar, br = box.to_raw(As, bs)
    return Region(active=(), A=Ar, b=br, K=data.ku_p[0].copy(), k=0.0, Kz=data.Zp.copy(),
                  kz=np.zeros(data.nz), radius=ch.radius)


# --------------------------------------------------------------------------------------------
# merging and the search tree
# --------------------------------------------------------------------------------------------


def _merge_laws(regions: list[Region], box: ScaledBox, tol_law: float
                ) -> tuple[list[Region], np.ndarray, np.ndarray]:
    """Give every region the index of its u-law (equal within ``tol_law`` over the box)."""
    Ks: list[np.ndarray] = []
    ks: list[float] = []
    out = []
    for r in regions:
        hit = -1
        for i, (K, k) in enumerate(zip(Ks, ks, strict=True)):
            if box.law_gap(r.K, r.k, K, k) <= tol_law:
                hit = i
                break
        if hit < 0:
            Ks.append(r.K)
            ks.append(r.k)
            hit = len(Ks) - 1
        out.append(replace(r, law=hit))
    return out, np.array(Ks).reshape(len(Ks), box.c.size), np.array(ks)


def _infeasible_pseudo(data: ActiveSetData, box: ScaledBox, law: int) -> list[Region]:
    """Parts of the box with u_prev outside [u_min − du_max, u_max − du_min] (QP infeasible)."""
    out = []
    npar = box.c.size
    e = np.zeros(npar)
    e[data.i_uprev] = 1.0
    umin, umax = float(data.u_min[0]), float(data.u_max[0])
    dumin, dumax = float(data.du_min[0]), float(data.du_max[0])
    for a, b in ((-e, -(umax - dumin)), (e, umin - dumax)):
        As, bs = box.to_scaled(a[None, :], np.array([b]))
        As = np.vstack([As, box.A])
        bs = np.concatenate([bs, box.b])
        ch = chebyshev(As, bs)
        if ch.radius > 1e-9:
            Ar, br = box.to_raw(As, bs)
            out.append(Region(active=(), A=Ar, b=br, K=np.zeros(npar), k=0.0,
                              Kz=np.zeros((data.nz, npar)), kz=np.zeros(data.nz),
                              radius=ch.radius, law=law))
    return out


def explicit_mpc(qp: CondensedQP, p_min, p_max, *, data: ActiveSetData | None = None,
                 r_min: float = 1e-7, tol_law: float = 1e-9, max_depth: int = 64,
                 max_regions: int | None = None) -> ExplicitTree:
    """Explicit first-move law of ``qp`` over the box [p_min, p_max] with its search tree.

    ``r_min``: smallest kept Chebyshev radius (box-scaled); ``tol_law``: law merge tolerance
    (input units, over the box); ``max_depth``: tree depth guard (deeper cells "no_region").
    """
    t0 = time.perf_counter()
    data = active_set_matrices(qp) if data is None else data
    box = ScaledBox(p_min, p_max)
    regions, _ = enumerate_regions(qp, box.lo, box.hi, data=data, r_min=r_min,
                                   max_regions=max_regions)
    regions, law_K, law_k = _merge_laws(regions, box, tol_law)
    nl = law_K.shape[0]
    regions += _infeasible_pseudo(data, box, nl)
    mv = MoveBox.of(data)
    bK, bk, _ = bound_laws(mv, box.c.size) if mv is not None else (
        np.zeros((0, box.c.size)), np.zeros(0), None)
    pair_K, pair_k = np.vstack([law_K, bK]), np.concatenate([law_k, bk])  # the pair table
    planes = PairPlanes(pair_K, pair_k, nl, box, tol_law)
    items, facets = tree_items(regions, box, planes)
    clip = None if mv is None else Clip(mv, law_K, law_k, box, tol_law)
    tb = TreeBuilder(facets, nl, TOL_SIDE, r_min, max_depth, clip)
    root = tb.build(items, 0)
    pairs, nxt, root = share_subtrees(np.array(tb.pair, dtype=np.int64).reshape(-1, 2),
                                      np.array(tb.next, dtype=int).reshape(-1, 2), root)
    pairs, dK, dk = condition_pairs(pairs, pair_K, pair_k, box)
    bK, bk = np.vstack([bK, dK]), np.concatenate([bk, dk])
    reduction = reduce_columns(np.vstack([pair_K, dK]), box)
    return ExplicitTree(p_min=box.lo, p_max=box.hi, node_pair=pairs, node_next=nxt, root=root,
                        law_K=law_K, law_k=law_k, pseudo_K=bK, pseudo_k=bk, depth=tb.depth,
                        regions=tuple(regions), n_unresolved=tb.unresolved,
                        offline_s=time.perf_counter() - t0, move=mv, reduction=reduction)


def _sum(terms: list[float]) -> float:
    """acc = terms[0]; acc = acc + terms[1]; … (0 if none): the C's unrolled sum."""
    acc = terms[0] if terms else 0.0
    for t in terms[1:]:
        acc = acc + t
    return acc


def explicit_eval(tree: ExplicitTree, p) -> tuple[float, str]:
    """u = K_law·q + k_law at the leaf of p, clamped to ``tree.move`` (twin of the emitted C;
    NaN u unless "ok"); q: the reduced parameters (:attr:`ExplicitTree.columns`), the gains
    over them.  Node test of pair (a, b): Σ_t (K_at − K_bt)·q_t ≤ k_b − k_a."""
    pc = [float(v) for v in np.asarray(p, dtype=float).reshape(-1)]
    npar = tree.p_min.shape[0]
    if len(pc) != npar:
        raise QPParameterError(f"p has {len(pc)} entries, expected {npar}")
    for k in range(npar):
        if not (pc[k] >= float(tree.p_min[k]) and pc[k] <= float(tree.p_max[k])):
            return float("nan"), "outside_box"
    red = tree.columns
    q = red.q(pc)
    K, k0 = tree.pair_K[:, list(red.keep)].tolist(), tree.pair_k.tolist()
    code = tree.root
    for _ in range(tree.depth):
        if code < 0:
            break
        a, b = int(tree.node_pair[code, 0]), int(tree.node_pair[code, 1])
        acc = _sum([(K[a][t] - K[b][t]) * q[t] for t in range(len(q))])
        code = int(tree.node_next[code, 0 if acc <= k0[b] - k0[a] else 1])
    law = -code - 1
    if code >= 0 or law >= tree.n_laws:
        return float("nan"), "no_region"
    u = _sum([K[law][t] * q[t] for t in range(len(q))]) + k0[law]
    return (u if tree.move is None else tree.move.clamp(u, pc)), "ok"
