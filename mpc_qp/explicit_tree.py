"""Search tree of the explicit law (:mod:`mpc_qp.explicit`): box-scaled coordinates, the
bound pseudo-laws, the law-pair planes of the region facets, the clipping test and the greedy
tree construction over those planes (see that module's docstring for the method)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .exceptions import QPParameterError
from .polytope import chebyshev, normalise, vertices

if TYPE_CHECKING:
    from .explicit import MoveBox, Region

__all__ = ["ScaledBox", "Clip", "PairPlanes", "TreeBuilder", "NodeWords", "bound_laws",
           "tree_items", "share_subtrees", "condition_pairs", "pack_nodes"]


class ScaledBox:
    """p = centre + half ⊙ p̃, p̃ ∈ [−1, 1]^np."""

    def __init__(self, p_min: np.ndarray, p_max: np.ndarray) -> None:
        self.lo = np.asarray(p_min, dtype=float).reshape(-1)
        self.hi = np.asarray(p_max, dtype=float).reshape(-1)
        if self.lo.shape != self.hi.shape or not np.all(self.hi > self.lo):
            raise QPParameterError("explicit: need p_min < p_max entrywise (same length)")
        self.c = 0.5 * (self.lo + self.hi)
        self.h = 0.5 * (self.hi - self.lo)
        n = self.c.size
        self.A = np.vstack([np.eye(n), -np.eye(n)])
        self.b = np.ones(2 * n)

    def to_scaled(self, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows A p ≤ b in p̃ (then unit-normalised)."""
        An, bn, _ = normalise(A * self.h[None, :], b - A @ self.c)
        return An, bn

    def to_raw(self, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Ar = A / self.h[None, :]
        return Ar, b + Ar @ self.c

    def law_gap(self, K1: np.ndarray, k1: float, K2: np.ndarray, k2: float) -> float:
        """Largest |(K1 − K2)·p + k1 − k2| over the box, bounded as Σ|ΔK|·half + |Δ(k + K·c)|
        (input units): laws closer than a tolerance are one law."""
        return (float(np.abs((K1 - K2) * self.h).sum())
                + abs(k1 + float(K1 @ self.c) - k2 - float(K2 @ self.c)))


@dataclass(frozen=True)
class _Item:
    """The part of region ``reg`` inside a node cell: scaled H-rep and vertices."""

    reg: int
    law: int
    A: np.ndarray
    b: np.ndarray
    V: np.ndarray


def _clip(it: _Item, h: np.ndarray, c: float, r_min: float) -> _Item | None:
    """it ∩ {h·x ≤ c} (None if not full dimensional or Qhull fails on it)."""
    A = np.vstack([it.A, h[None, :]])
    b = np.concatenate([it.b, [c]])
    ch = chebyshev(A, b)
    if not ch.radius > r_min:
        return None
    vt = vertices(A, b, ch.center)
    if vt is None:
        return _Item(it.reg, it.law, A, b, it.V)  # keep the unclipped vertices: conservative
    return _Item(it.reg, it.law, A[vt[1]], b[vt[1]], vt[0])


def bound_laws(mv: MoveBox, npar: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first-move box's bounds as affine pseudo-laws u = g·p + g0 (raw p): rows u_max,
    u_min, u_prev + du_max, u_prev + du_min (g (4, np), g0 (4,)), and their sides (+1: upper,
    −1: lower)."""
    e = np.zeros(npar)
    e[mv.i_uprev] = 1.0
    g = np.vstack([np.zeros(npar), np.zeros(npar), e, e])
    return g, np.array([mv.u_max, mv.u_min, mv.du_max, mv.du_min]), np.array([1, -1, 1, -1])


class Clip:
    """Which laws put the move on a bound of the first-move box (side +1: u_max or u_prev +
    du_max, −1: u_min or u_prev + du_min, 0: free), and the test that a law serves such a
    region once clamped (Kvasnica & Fikar 2012, clipping): laws in box-scaled coordinates."""

    def __init__(self, mv: MoveBox, K: np.ndarray, k: np.ndarray, box: ScaledBox, tol: float):
        self.Ks = K * box.h[None, :]
        self.ks = k + K @ box.c
        g, g0, sides = bound_laws(mv, box.c.size)
        self.side = np.zeros(K.shape[0] + 1, dtype=int)  # the last: the pseudo-law "none"
        for i in range(K.shape[0]):
            for j in range(g0.size):
                if box.law_gap(K[i], float(k[i]), g[j], float(g0[j])) <= tol:
                    self.side[i] = sides[j]
        self.tol = tol

    def serves(self, law: int, bound_law: int, V: np.ndarray) -> bool:
        """Does clamp(law) equal the bound law ``bound_law`` on the vertices V (scaled)?"""
        sd = int(self.side[bound_law])
        if sd == 0:
            return False
        gap = V @ (self.Ks[law] - self.Ks[bound_law]) + (self.ks[law] - self.ks[bound_law])
        return bool(np.all(sd * gap >= -self.tol))


    def agrees(self, law: int, other: int, V: np.ndarray) -> bool:
        """Do the two laws agree within the tolerance on the vertices V (scaled)?"""
        gap = V @ (self.Ks[law] - self.Ks[other]) + (self.ks[law] - self.ks[other])
        return bool(np.all(np.abs(gap) <= self.tol))


class PairPlanes:
    """The planes ℓ_a(p) = ℓ_b(p) between two entries of the pair table (the laws, then the
    bound pseudo-laws of :func:`bound_laws`) in box-scaled coordinates, unit normal: the node
    test of pair (a, b) is (K_a − K_b)·p ≤ k_b − k_a (child 0: ℓ_a ≤ ℓ_b).  A law on a bound of
    the first-move box is named by that bound (its alias), so that one plane is one pair."""

    def __init__(self, K: np.ndarray, k: np.ndarray, n_laws: int, box: ScaledBox,
                 tol_law: float, tol_plane: float = 1e-7) -> None:
        self.Ks = K * box.h[None, :]
        self.ks = k + K @ box.c
        self.n_laws = n_laws
        self.alias = np.arange(K.shape[0])
        for i in range(n_laws):
            for j in range(n_laws, K.shape[0]):
                if box.law_gap(K[i], float(k[i]), K[j], float(k[j])) <= tol_law:
                    self.alias[i] = j
        self.names = np.unique(self.alias)
        self.tol = tol_plane

    def plane(self, a: int, b: int) -> tuple[np.ndarray, float]:
        """(h, c): the plane of pair (a, b) as h·p̃ ≤ c, ‖h‖ = 1."""
        h = self.Ks[a] - self.Ks[b]
        nrm = float(np.linalg.norm(h))
        return h / nrm, float(self.ks[b] - self.ks[a]) / nrm

    def facet_pair(self, law: int, h: np.ndarray, c: float) -> tuple[int, int] | None:
        """The pair (a < b) whose plane is the facet h·p̃ ≤ c (unit normal) of a region of law
        ``law`` (≥ n_laws: the infeasible pseudo-region, whose facets lie between two
        bounds), or None: no law differs from the region's across it (a facet between
        regions of one law, never needed as a split)."""
        own = [int(self.alias[law])] if law < self.n_laws else list(
            range(self.n_laws, self.Ks.shape[0]))
        best, pair = self.tol, None
        for a in own:
            others = self.names[self.names != a]
            N, d, zero = normalise(self.Ks[a] - self.Ks[others], self.ks[others] - self.ks[a])
            for sg in (1.0, -1.0):
                gap = np.maximum(np.abs(N - sg * h).max(axis=1), np.abs(d - sg * c))
                gap[zero] = np.inf
                j = int(np.argmin(gap))
                if gap[j] <= best:
                    best, pair = float(gap[j]), (a, int(others[j]))
        return None if pair is None else (min(pair), max(pair))


#: vertex side tolerance of the tree builder (box-scaled): a law-pair plane lies within about
#: 1e-8 of its facet (near-equal laws at T = 0.001 s), so a region reaching less far across
#: it counts on one side only (a piece thinner than r_min is dropped in any case)
TOL_SIDE = 1e-7


def _balance(nl: np.ndarray, nr: np.ndarray, gl: np.ndarray, gr: np.ndarray,
             n: int) -> np.ndarray:
    """Split score (lowest wins): fewest classes on the larger side, then fewest on both,
    then fewest regions on the larger side."""
    return (np.maximum(gl, gr) * 4 * n + gl + gr) * 16 * n + np.maximum(nl, nr)


class TreeBuilder:
    """Greedy search-tree construction over the law-pair planes of the region facets (see
    module docstring); ``facets[reg]``: (pairs (m, 2), their planes H (m, np), c (m,))."""

    def __init__(self, facets: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                 none_law: int, tol_v: float, r_min: float, max_depth: int,
                 clip: Clip | None) -> None:
        self.facets = facets
        self.none_law = none_law
        self.clip = clip
        self.tol_v, self.r_min, self.max_depth = tol_v, r_min, max_depth
        self.pair: list[tuple[int, int]] = []
        self.next: list[list[int]] = []
        self.depth = 0
        self.unresolved = 0

    def _candidates(self, items: list[_Item]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The distinct pairs (with their planes) of the facets of the regions in the cell."""
        prs = np.vstack([self.facets[it.reg][0] for it in items])
        Hs = np.vstack([self.facets[it.reg][1] for it in items])
        cs = np.concatenate([self.facets[it.reg][2] for it in items])
        _, first = np.unique(prs, axis=0, return_index=True)
        return prs[first], Hs[first], cs[first]

    def _score(self, items: list[_Item], Hs: np.ndarray, cs: np.ndarray):
        """Per candidate: regions meeting each side (nl, nr) and classes meeting each side
        (gl, gr; a class is a law, the laws on one bound of the first-move box count once)."""
        L = np.zeros((len(items), len(cs)), dtype=bool)
        R = np.zeros((len(items), len(cs)), dtype=bool)
        for i, it in enumerate(items):
            s = it.V @ Hs.T - cs[None, :]
            L[i] = s.min(axis=0) < -self.tol_v
            R[i] = s.max(axis=0) > self.tol_v
        cls = np.array([self._class(it.law) for it in items])
        gl = np.zeros(len(cs), dtype=int)
        gr = np.zeros(len(cs), dtype=int)
        for g in np.unique(cls):
            gl += L[cls == g].any(axis=0)
            gr += R[cls == g].any(axis=0)
        return L.sum(axis=0), R.sum(axis=0), gl, gr

    def _pick(self, items: list[_Item], Hs: np.ndarray, cs: np.ndarray) -> int | None:
        """The candidate to split on (None: none leaves fewer regions on both sides)."""
        nl, nr, gl, gr = self._score(items, Hs, cs)
        ok = (nl < len(items)) & (nr < len(items))
        if not np.any(ok):
            return None
        raw = _balance(nl, nr, gl, gr, len(items))
        return int(np.argmin(np.where(ok, raw, np.iinfo(np.int64).max)))

    def _class(self, law: int) -> int:
        if self.clip is None or self.clip.side[law] == 0:
            return law
        return -2 if self.clip.side[law] > 0 else -3

    def _leaf_law(self, items: list[_Item]) -> int | None:
        """The one law serving every region of the cell, or None (split further).  With a
        clip, a law serves a region whose move sits on a bound if it lies beyond that bound
        at every vertex of the region's part in the cell (the clamp then gives the bound),
        and a region of another law if the two agree within the law tolerance there (near
        equal laws of tiny regions: their plane is ill-conditioned in float)."""
        laws = {it.law for it in items}
        if len(laws) <= 1:
            return laws.pop() if laws else self.none_law
        if self.clip is None or self.none_law in laws:
            return None
        free = {lw for lw in laws if self.clip.side[lw] == 0}
        cl = self.clip
        for lw in sorted(free) if free else sorted(laws):
            if all(it.law == lw or cl.serves(lw, it.law, it.V) or cl.agrees(lw, it.law, it.V)
                   for it in items):
                return lw
        return None

    def build(self, items: list[_Item], depth: int) -> int:
        """Child code of the subtree for ``items`` (the regions meeting this cell)."""
        leaf = self._leaf_law(items)
        if leaf is not None:
            self.depth = max(self.depth, depth)
            return -(leaf + 1)
        prs, Hs, cs = self._candidates(items)
        j = self._pick(items, Hs, cs) if depth < self.max_depth else None
        if j is None:
            self.unresolved += 1
            self.depth = max(self.depth, depth)
            return -(self.none_law + 1)
        h, c = Hs[j], float(cs[j])
        node = len(self.pair)
        self.pair.append((int(prs[j, 0]), int(prs[j, 1])))
        self.next.append([0, 0])
        for side, (hh, cc) in enumerate(((h, c), (-h, -c))):
            child = []
            for it in items:
                s = it.V @ hh - cc
                if s.max() <= self.tol_v:
                    child.append(it)  # entirely on this side
                elif s.min() < -self.tol_v:
                    cl = _clip(it, hh, cc, self.r_min)
                    if cl is not None:
                        child.append(cl)
            self.next[node][side] = self.build(child, depth + 1)
        return node


def tree_items(regions: list[Region], box: ScaledBox, planes: PairPlanes
               ) -> tuple[list[_Item], list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """The regions as tree items (scaled) and, per region, the pairs of its inner facets with
    their planes (:meth:`PairPlanes.facet_pair`; facets against a region of the same law
    have none)."""
    items = []
    facets = []
    for i, r in enumerate(regions):
        As, bs = box.to_scaled(r.A, r.b)
        ch = chebyshev(As, bs)
        vt = vertices(As, bs, ch.center)
        if vt is None:
            raise QPParameterError(f"explicit: no vertices for region {i} (radius {ch.radius})")
        As, bs = As[vt[1]], bs[vt[1]]
        inner = ~((np.abs(As).max(axis=1) > 1 - 1e-12) & (np.abs(bs - 1.0) < 1e-12))
        found = {planes.facet_pair(r.law, h, float(c)) for h, c in zip(As[inner], bs[inner],
                                                                        strict=True)}
        prs = sorted(pr for pr in found if pr is not None)
        hc = [planes.plane(a, b) for a, b in prs]
        facets.append((np.array(prs, dtype=int).reshape(-1, 2),
                       np.array([h for h, _ in hc]).reshape(-1, box.c.size),
                       np.array([c for _, c in hc], dtype=float)))
        items.append(_Item(i, r.law, As, bs, vt[0]))
    return items, facets


def share_subtrees(test: np.ndarray, nxt: np.ndarray, root: int
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """The tree as a DAG: equal subtrees (the same node test ``test[i]``, e.g. a law pair, bit
    for bit, over equal children) stored once.  Nodes are numbered parents before children (as
    :class:`TreeBuilder` makes them), so one pass from the last node up finds every repeat;
    the walk and every child code stay as they were for each point.  Returns (tests, children,
    root code) of the DAG."""
    canon: dict[tuple[bytes, int, int], int] = {}
    n = test.shape[0]
    to = np.arange(n)
    for i in range(n - 1, -1, -1):
        kids = [int(to[k]) if k >= 0 else int(k) for k in nxt[i]]
        to[i] = canon.setdefault((test[i].tobytes(), *kids), i)
    keep = np.unique(to)
    new = np.full(n, -1)
    new[keep] = np.arange(len(keep))
    code = lambda k: int(new[to[k]]) if k >= 0 else int(k)  # noqa: E731
    nx = np.array([[code(k) for k in nxt[i]] for i in keep], dtype=int).reshape(-1, 2)
    return test[keep], nx, code(root)


#: largest float32 misrouting band of a node test (box-scaled distance from its plane): a
#: pair of near-equal laws, whose difference float32 rounding of the two laws' coefficients
#: leaves with a few bits, names their difference instead (:func:`condition_pairs`)
MAX_BAND = 1e-4


def float_band(K: np.ndarray, k: np.ndarray, a: np.ndarray, b: np.ndarray,
               box: ScaledBox) -> np.ndarray:
    """Per pair (a, b) of the pair table (K, k): the box-scaled distance from its plane
    within which float32 rounding of the two laws' coefficients can flip the node test,
    2^−24 (Σ_j (|K_aj| + |K_bj|) max|p_j| + |k_a| + |k_b|) / ‖(K_a − K_b) ⊙ half‖."""
    pm = np.maximum(np.abs(box.lo), np.abs(box.hi))
    err = (np.abs(K[a]) + np.abs(K[b])) @ pm + np.abs(k[a]) + np.abs(k[b])
    grad = np.linalg.norm((K[a] - K[b]) * box.h[None, :], axis=1)
    return 2.0 ** -24 * err / np.maximum(grad, 1e-300)


def condition_pairs(pairs: np.ndarray, K: np.ndarray, k: np.ndarray, box: ScaledBox
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes whose pair (a, b) has a float band beyond :data:`MAX_BAND` name (d, z) instead:
    d a new pseudo-law ℓ_a − ℓ_b (formed in double), z the zero law, so that the test
    (K_d − 0)·p ≤ 0 − k_d is the same plane, bit for bit in double, and well conditioned in
    float.  Returns (pairs, new pseudo-law gains, offsets), the new rows numbered after K."""
    if not pairs.size:
        return pairs, np.zeros((0, K.shape[1])), np.zeros(0)
    bad = float_band(K, k, pairs[:, 0], pairs[:, 1], box) > MAX_BAND
    ill = sorted({(int(a), int(b)) for a, b in pairs[bad]})
    if not ill:
        return pairs, np.zeros((0, K.shape[1])), np.zeros(0)
    zero = K.shape[0]
    row = {pr: zero + 1 + i for i, pr in enumerate(ill)}
    out = pairs.copy()
    for i in np.flatnonzero(bad):
        out[i] = (row[(int(pairs[i, 0]), int(pairs[i, 1]))], zero)
    dK = np.vstack([np.zeros(K.shape[1])] + [K[a] - K[b] for a, b in ill])
    dk = np.concatenate([[0.0], [k[a] - k[b] for a, b in ill]])
    return out, dK, dk


@dataclass(frozen=True)
class NodeWords:
    """The node table of the emitted C (:mod:`codegen.qp_c_explicit`): the distinct pairs
    ``pairs`` (nq, 2) and one unsigned word per node, ``words[i]`` = v0 | v1 << bc | q << 2 bc:
    v0, v1 its children as child values (v < nn a node, else the leaf of law v − nn), q the
    index of the node's pair, in the top bits, so that the largest word holds the largest q
    (a range analysis then bounds q by the table).  ``word_bytes`` 4 or 8, ``pair_bytes`` 1
    or 2 (entries of the pair table, laws and pseudo-laws, addressed by one or two bytes)."""

    pairs: np.ndarray
    words: tuple[int, ...]
    bq: int
    bc: int
    word_bytes: int
    pair_bytes: int

    def table_bytes(self) -> int:
        """Bytes of the node word and pair tables (one dummy entry each if empty)."""
        return (max(len(self.words), 1) * self.word_bytes
                + max(self.pairs.shape[0], 1) * 2 * self.pair_bytes)


def child_value(code: int, nn: int) -> int:
    """A child code (≥ 0 node, < 0 leaf of law −code − 1) as the C's unsigned child value."""
    return int(code) if code >= 0 else nn - int(code) - 1


def pack_nodes(node_pair: np.ndarray, node_next: np.ndarray, n_laws: int, n_table: int
               ) -> NodeWords:
    """The packed node table (:class:`NodeWords`) of a tree with ``n_laws`` laws (leaf law
    ``n_laws``: none) over a pair table of ``n_table`` entries."""
    nn = node_pair.shape[0]
    pairs, q = np.unique(node_pair.reshape(-1, 2), axis=0, return_inverse=True)
    bq = max(1, (pairs.shape[0] - 1).bit_length())
    bc = max(1, (nn + n_laws).bit_length())
    if bq + 2 * bc > 64:
        raise QPParameterError(f"explicit: {nn} nodes do not pack into 64-bit words")
    words = tuple(child_value(int(c0), nn) | child_value(int(c1), nn) << bc | int(qi) << 2 * bc
                  for qi, (c0, c1) in zip(np.asarray(q).reshape(-1), node_next, strict=True))
    return NodeWords(pairs.astype(np.int64), words, bq, bc, 4 if bq + 2 * bc <= 32 else 8,
                     1 if n_table <= 256 else 2)
