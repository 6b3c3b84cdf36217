"""Storage of the explicit law (:mod:`mpc_qp.explicit`) for its C: the pair table's
conditioning (near-equal laws name their difference), the parameter columns the gains depend
on (:class:`Reduction`) and the packed node words (:class:`NodeWords`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import QPParameterError
from .explicit_tree import ScaledBox

__all__ = ["MAX_BAND", "float_band", "condition_pairs", "Reduction", "reduce_columns",
           "NodeWords", "child_value", "pack_nodes"]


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


#: largest error, input units over the box, of folding a gain column into another
TOL_FOLD = 1e-12


@dataclass(frozen=True)
class Reduction:
    """The parameters the pair table's gains depend on: q_t = p[keep[t]], then for each fold
    (t, j, c) in order q_t = q_t + c·p_j (column j of every gain row is c times column
    keep[t]: e.g. u depends on an angle and its reference only through their difference);
    a column of zeros is dropped.  The gains over q are the kept columns."""

    keep: tuple[int, ...]
    fold: tuple[tuple[int, int, float], ...] = ()

    def q(self, p: list[float]) -> list[float]:
        """The reduced parameters (twin of the emitted C, same operation order)."""
        q = [p[i] for i in self.keep]
        for t, j, c in self.fold:
            q[t] = q[t] + c * p[j]
        return q


def reduce_columns(K: np.ndarray, box: ScaledBox, tol: float = TOL_FOLD) -> Reduction:
    """Columns of K in order: all zero, dropped; c times an earlier kept column (within
    ``tol`` over the box, the closest such column), folded into it; else kept."""
    keep: list[int] = []
    fold: list[tuple[int, int, float]] = []
    for j in range(K.shape[1]):
        col = K[:, j]
        if not np.any(col):
            continue
        best = None
        for t, i in enumerate(keep):
            c = float(col @ K[:, i]) / float(K[:, i] @ K[:, i])
            err = float(np.max(np.abs(col - c * K[:, i]))) * float(box.h[j] + abs(box.c[j]))
            if err <= tol and (best is None or err < best[0]):
                best = (err, t, c)
        if best is None:
            keep.append(j)
        else:
            fold.append((best[1], j, best[2]))
    return Reduction(tuple(keep), tuple(fold))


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
