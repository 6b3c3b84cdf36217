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

__all__ = ["ScaledBox", "Clip", "PairPlanes", "TreeBuilder", "bound_laws", "tree_items",
           "share_subtrees"]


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
        and a region of another law if the two agree within the law tolerance there (so
        near-equal laws, whose planes are ill-conditioned, need no split where they agree)."""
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
