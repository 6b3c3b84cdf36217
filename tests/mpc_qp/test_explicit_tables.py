"""Storage of the explicit law (mpc_qp.explicit_tables): the packed node words, the parameter
reduction and the conditioning of near-equal law pairs, on small hand-made cases and on the
motor trees."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_qp.explicit_tables import (
    MAX_BAND,
    condition_pairs,
    float_band,
    pack_nodes,
    reduce_columns,
)
from mpc_qp.explicit_tree import ScaledBox

from .helpers import TS, motor_tree


def _decode(nw, nn: int) -> tuple[np.ndarray, np.ndarray]:
    """(node_pair, node_next) back from the words (the C's field extraction)."""
    mask = (1 << nw.bc) - 1
    code = lambda v: v if v < nn else -(v - nn) - 1  # noqa: E731
    pairs = np.array([nw.pairs[w >> 2 * nw.bc] for w in nw.words]).reshape(-1, 2)
    nxt = np.array([[code(w & mask), code((w >> nw.bc) & mask)] for w in nw.words])
    return pairs, nxt.reshape(-1, 2)


@pytest.mark.parametrize("T", TS)
def test_node_words_decode_to_the_tree(T):
    """Every node word gives back the node's pair and children; the words fit their type."""
    tree = motor_tree(T)
    nw = tree.node_words()
    pairs, nxt = _decode(nw, tree.n_nodes)
    assert np.array_equal(pairs, tree.node_pair) and np.array_equal(nxt, tree.node_next)
    assert max(nw.words) < 1 << (8 * nw.word_bytes)
    assert nw.pairs.shape[0] == tree.n_planes
    assert nw.pairs.max() < (1 << (8 * nw.pair_bytes))


def test_pack_nodes_widths():
    """Three nodes over five pairs-table rows, two laws: children need 3 bits (values up to
    nn + n_laws = 5), two distinct pairs 1 bit; the leaf of law 1 is child value nn + 1."""
    pairs = np.array([[0, 3], [1, 2], [0, 3]])
    nxt = np.array([[1, 2], [-1, -2], [-3, -1]])
    nw = pack_nodes(pairs, nxt, 2, 5)
    assert (nw.bc, nw.word_bytes, nw.pair_bytes) == (3, 4, 1)
    assert nw.words[1] == 3 | 4 << 3 | 1 << 6
    assert np.array_equal(_decode(nw, 3)[1], nxt)


def test_reduce_columns_folds_drops_and_keeps():
    """Columns [a, −a, 0, b, 2.5 b]: a and b kept, −a and 2.5 b folded, the zero column dropped;
    the reduced sum equals the full K·p."""
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=7), rng.normal(size=7)
    K = np.column_stack([a, -a, np.zeros(7), b, 2.5 * b])
    box = ScaledBox(-np.ones(5), np.ones(5))
    red = reduce_columns(K, box)
    assert red.keep == (0, 3)
    assert [(t, j) for t, j, _ in red.fold] == [(0, 1), (1, 4)]
    p = rng.uniform(-1, 1, 5)
    q = np.array(red.q(list(p)))
    assert np.allclose(K[:, list(red.keep)] @ q, K @ p, rtol=0, atol=1e-14)
    K[0, 4] += 1e-6  # no longer proportional: kept
    assert reduce_columns(K, box).keep == (0, 3, 4)


@pytest.mark.parametrize("T", TS)
def test_reduction_of_the_motor_laws(T):
    """The δ-MPC law depends on the angle and its reference only through their difference:
    the reduction folds the reference column, and the reduced law equals K·p to 1e-12 V."""
    tree = motor_tree(T)
    red = tree.columns
    assert (1, 3, -1.0) in red.fold
    K = tree.pair_K
    rng = np.random.default_rng(4)
    for p in rng.uniform(tree.p_min, tree.p_max, size=(200, tree.p_min.size)):
        q = np.array(red.q(list(p)))
        assert np.max(np.abs(K[:, list(red.keep)] @ q - K @ p)) <= 1e-12


def test_condition_pairs_names_the_difference_of_near_equal_laws():
    """Two laws 1e-9 apart in one gain: their float band is beyond MAX_BAND, so the node names
    (difference, zero) instead, the same plane bit for bit; a well-separated pair stays."""
    K = np.array([[1.0, 2.0], [1.0 + 1e-9, 2.0], [0.0, 1.0]])
    k = np.array([0.5, 0.5, 0.0])
    box = ScaledBox(-np.ones(2), np.ones(2))
    pairs = np.array([[0, 1], [0, 2]])
    assert float_band(K, k, pairs[:, 0], pairs[:, 1], box)[0] > MAX_BAND
    out, dK, dk = condition_pairs(pairs, K, k, box)
    assert out.tolist() == [[4, 3], [0, 2]]
    K2, k2 = np.vstack([K, dK]), np.concatenate([k, dk])
    assert np.array_equal(K2[4] - K2[3], K[0] - K[1]) and k2[3] - k2[4] == k[1] - k[0]
    assert float_band(K2, k2, out[:, 0], out[:, 1], box).max() <= MAX_BAND
