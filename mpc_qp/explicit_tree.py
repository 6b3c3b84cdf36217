"""Search tree of the explicit law (:mod:`mpc_qp.explicit`): box-scaled coordinates, the
clipping test and the greedy tree construction over region facets (see that module's
docstring for the method)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .exceptions import QPParameterError
from .polytope import chebyshev, normalise, vertices

if TYPE_CHECKING:
    from .explicit import MoveBox, Region

__all__ = ["ScaledBox", "Clip", "TreeBuilder", "tree_items", "share_subtrees"]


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


class Clip:
    """Which laws put the move on a bound of the first-move box (side +1: u_max or u_prev +
    du_max, −1: u_min or u_prev + du_min, 0: free), and the test that a law serves such a
    region once clamped (Kvasnica & Fikar 2012, clipping): laws in box-scaled coordinates."""

    def __init__(self, mv: MoveBox, K: np.ndarray, k: np.ndarray, box: ScaledBox, tol: float):
        self.Ks = K * box.h[None, :]
        self.ks = k + K @ box.c
        e = np.zeros(box.c.size)
        e[mv.i_uprev] = 1.0
        bounds = ((np.zeros_like(e), mv.u_max, 1), (np.zeros_like(e), mv.u_min, -1),
                  (e, mv.du_max, 1), (e, mv.du_min, -1))
        self.side = np.zeros(K.shape[0] + 1, dtype=int)  # the last: the pseudo-law "none"
        for i in range(K.shape[0]):
            for g, g0, sd in bounds:
                if box.law_gap(K[i], float(k[i]), g, g0) <= tol:
                    self.side[i] = sd
        self.tol = tol

    def serves(self, law: int, bound_law: int, V: np.ndarray) -> bool:
        """Does clamp(law) equal the bound law ``bound_law`` on the vertices V (scaled)?"""
        sd = int(self.side[bound_law])
        if sd == 0:
            return False
        gap = V @ (self.Ks[law] - self.Ks[bound_law]) + (self.ks[law] - self.ks[bound_law])
        return bool(np.all(sd * gap >= -self.tol))


class TreeBuilder:
    """Greedy search-tree construction over region facets (see module docstring)."""

    def __init__(self, facets: list[tuple[np.ndarray, np.ndarray]], none_law: int,
                 tol_v: float, r_min: float, max_depth: int, clip: Clip | None) -> None:
        self.facets = facets
        self.none_law = none_law
        self.clip = clip
        self.tol_v, self.r_min, self.max_depth = tol_v, r_min, max_depth
        self.h: list[np.ndarray] = []
        self.c: list[float] = []
        self.next: list[list[int]] = []
        self.depth = 0
        self.unresolved = 0

    def _candidates(self, items: list[_Item]) -> tuple[np.ndarray, np.ndarray]:
        Hs = np.vstack([self.facets[it.reg][0] for it in items])
        cs = np.concatenate([self.facets[it.reg][1] for it in items])
        key = np.round(np.hstack([Hs, cs[:, None]]), 9)
        _, first = np.unique(key, axis=0, return_index=True)
        return Hs[first], cs[first]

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

    def _class(self, law: int) -> int:
        if self.clip is None or self.clip.side[law] == 0:
            return law
        return -2 if self.clip.side[law] > 0 else -3

    def _leaf_law(self, items: list[_Item]) -> int | None:
        """The one law serving every region of the cell, or None (split further).  With a
        clip, a law serves a region whose move sits on a bound if it lies beyond that bound
        at every vertex of the region's part in the cell (the clamp then gives the bound)."""
        laws = {it.law for it in items}
        if len(laws) <= 1:
            return laws.pop() if laws else self.none_law
        if self.clip is None:
            return None
        free = {lw for lw in laws if self.clip.side[lw] == 0}
        if len(free) > 1 or self.none_law in laws:
            return None
        for lw in sorted(free) if free else sorted(laws):
            if all(it.law == lw or self.clip.serves(lw, it.law, it.V) for it in items):
                return lw
        return None

    def build(self, items: list[_Item], depth: int) -> int:
        """Child code of the subtree for ``items`` (the regions meeting this cell)."""
        leaf = self._leaf_law(items)
        if leaf is not None:
            self.depth = max(self.depth, depth)
            return -(leaf + 1)
        Hs, cs = self._candidates(items)
        nl, nr, gl, gr = self._score(items, Hs, cs)
        ok = (nl < len(items)) & (nr < len(items))
        if depth >= self.max_depth or not np.any(ok):
            self.unresolved += 1
            self.depth = max(self.depth, depth)
            return -(self.none_law + 1)
        # fewest classes on the larger side, then fewest on both, then fewest regions
        n = len(items)
        raw = (np.maximum(gl, gr) * 4 * n + gl + gr) * 16 * n + np.maximum(nl, nr)
        score = np.where(ok, raw, np.iinfo(int).max)
        j = int(np.argmin(score))
        h, c = Hs[j], float(cs[j])
        node = len(self.h)
        self.h.append(h)
        self.c.append(c)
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


def tree_items(regions: list[Region], box: ScaledBox) -> tuple[list[_Item], list]:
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
        facets.append((As[inner], bs[inner]))
        items.append(_Item(i, r.law, As, bs, vt[0]))
    return items, facets


def share_subtrees(h: np.ndarray, c: np.ndarray, nxt: np.ndarray, root: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The tree as a DAG: equal subtrees (the same plane, bit for bit, over equal children)
    stored once.  Nodes are numbered parents before children (as :class:`TreeBuilder` makes
    them), so one pass from the last node up finds every repeat; the walk and every child
    code stay as they were for each point."""
    canon: dict[tuple[bytes, int, int], int] = {}
    to = np.arange(len(c))
    for i in range(len(c) - 1, -1, -1):
        kids = [int(to[k]) if k >= 0 else int(k) for k in nxt[i]]
        to[i] = canon.setdefault((h[i].tobytes() + c[i:i + 1].tobytes(), *kids), i)
    keep = np.unique(to)
    new = np.full(len(c), -1)
    new[keep] = np.arange(len(keep))
    code = lambda k: int(new[to[k]]) if k >= 0 else int(k)  # noqa: E731
    nx = np.array([[code(k) for k in nxt[i]] for i in keep], dtype=int).reshape(-1, 2)
    return h[keep], c[keep], nx, code(root)
