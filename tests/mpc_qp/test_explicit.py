"""Explicit MPC (mpc_qp.explicit): the law and its search tree against the online solver.

Tolerance 1e-9 V between the explicit move and the exact online move: both are exact
(the law is μ(p) = −Ĝ_W⁻¹d̂_W(p) formed once offline, the online solver solves the same
system at p), so only rounding separates them (measured ≤ 1.1e-14 over 2e4 samples); the
bound also absorbs the online solver's tol_primal = 1e-9 on scaled rows.  Points are kept
1e-4 (box-scaled) away from facets except in the boundary test, where both neighbouring laws
are evaluated at the facet itself (continuity of the mpQP solution).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from mpc_qp.active_set import active_set_matrices, active_set_solve
from mpc_qp.explicit import explicit_eval, explicit_mpc

from .helpers import (
    P_MAX,
    P_MIN,
    TS,
    box_samples,
    closed_loop_params,
    motor_delta_qp,
    motor_solver,
    motor_tree,
)


def _tree(T: float):
    return motor_delta_qp(T), motor_solver(T), motor_tree(T)


def _region_of(tree, p, tol=1e-9):
    return [i for i, r in enumerate(tree.regions) if np.all(r.A @ p <= r.b + tol)]


@pytest.mark.parametrize("T", TS)
def test_tree_statistics(T):
    _, _, tree = _tree(T)
    print(f"T={T}: regions {len(tree.regions)}, laws {tree.n_laws}, nodes {tree.n_nodes}, "
          f"depth {tree.depth}, tables {tree.table_bytes(8)} B (double) "
          f"{tree.table_bytes(4)} B (float), offline {tree.offline_s:.1f} s")
    assert tree.n_unresolved == 0
    assert 10 <= len(tree.regions) and tree.n_laws <= len(tree.regions)
    assert tree.depth <= 30
    assert tree.node_next.min() >= -(tree.n_laws + 1)
    assert tree.node_next.max() < tree.n_nodes


@pytest.mark.parametrize("T", TS)
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(q=st.tuples(*[st.floats(-1.0, 1.0) for _ in range(6)]))
def test_law_equals_online_inside_box(T, q):
    _, d, tree = _tree(T)
    p = 0.5 * (P_MIN + P_MAX) + 0.5 * (P_MAX - P_MIN) * np.asarray(q)
    u, status = explicit_eval(tree, p)
    ref = active_set_solve(d, p)
    assert status == "ok" and ref.status == "optimal"
    assert abs(u - ref.u) <= 1e-9


@pytest.mark.parametrize("T", TS)
def test_law_equals_online_on_closed_loop_and_box_samples(T):
    qp, d, tree = _tree(T)

    def step(p, warm):
        r = active_set_solve(d, p, warm=warm)
        return r.u, r.active

    P = np.vstack([box_samples(np.random.default_rng(8), 2000),
                   closed_loop_params(qp, T, 1000, seed=9, solve=step)])
    worst, n_ok = 0.0, 0
    for p in P:
        u, status = explicit_eval(tree, p)
        inside = bool(np.all(p >= P_MIN) and np.all(p <= P_MAX))
        assert (status == "ok") == inside
        if inside:
            worst = max(worst, abs(u - active_set_solve(d, p).u))
            n_ok += 1
    assert n_ok > 2500 and worst <= 1e-9


def _facet_point(r, i):
    """Chebyshev centre of facet i of region r (raw coordinates), or None."""
    a, b = r.A[i], r.b[i]
    others = np.delete(np.arange(len(r.b)), i)
    Ao = r.A[others]
    nrm = np.linalg.norm(Ao, axis=1)
    res = linprog(np.r_[np.zeros(len(a)), -1.0], A_ub=np.c_[Ao, nrm], b_ub=r.b[others],
                  A_eq=np.r_[a, 0.0][None, :], b_eq=[b],
                  bounds=[(None, None)] * len(a) + [(None, 1.0)], method="highs")
    return res.x[:-1] if res.status == 0 and res.x[-1] > 1e-7 else None


@pytest.mark.parametrize("T", TS)
def test_neighbouring_laws_agree_on_shared_facets(T):
    _, d, tree = _tree(T)
    rng = np.random.default_rng(10)
    half = 0.5 * (P_MAX - P_MIN)
    checked = 0
    for ri in rng.permutation(len(tree.regions))[:40]:
        r = tree.regions[ri]
        for i in range(len(r.b)):
            a = r.A[i]
            if np.count_nonzero(a) == 1 and np.isclose(abs(a @ half), abs(r.b[i] - a @
                                                                          (P_MAX + P_MIN) / 2)):
                continue  # a box face
            pf = _facet_point(r, i)
            if pf is None:
                continue
            step = 1e-4 * half * (a * half) / np.linalg.norm(a * half)
            # the region across the facet: contains pf and a point just beyond it
            nb = [j for j in _region_of(tree, pf + 1e-3 * step) if tree.regions[j].law != r.law
                  and np.all(tree.regions[j].A @ pf <= tree.regions[j].b + 1e-9)]
            if not nb:
                continue
            n = tree.regions[nb[0]]
            u_r = r.K @ pf + r.k
            u_n = n.K @ pf + n.k
            assert abs(u_r - u_n) <= 1e-9 * (1.0 + abs(u_r))
            for q in (pf, pf - step, pf + step):
                if np.any(q < P_MIN) or np.any(q > P_MAX):
                    continue  # the facet runs close to a box face
                u, status = explicit_eval(tree, q)
                assert status == "ok" and abs(u - active_set_solve(d, q).u) <= 1e-9
            checked += 1
    assert checked >= 10


def _unit_scaled(A, b, tree):
    """Rows A p ≤ b in box-scaled coordinates with unit normals, as [h, c] rows."""
    half, mid = 0.5 * (tree.p_max - tree.p_min), 0.5 * (tree.p_max + tree.p_min)
    As, bs = A * half[None, :], b - A @ mid
    n = np.linalg.norm(As, axis=1)
    return np.hstack([As / n[:, None], (bs / n)[:, None]])


@pytest.mark.parametrize("T", TS)
def test_every_node_plane_is_a_facet_where_its_two_laws_agree(T):
    """The plane of each node pair (a, b), (K_a − K_b)·p ≤ k_b − k_a, is the hyperplane of a
    facet of some critical region (unit normals in box-scaled coordinates within 1e-6, either
    orientation), and at that facet's centre the two entries of the pair table agree: the
    facet lies on ℓ_a = ℓ_b (the law is continuous), which is why a node need store no
    plane."""
    _, _, tree = _tree(T)
    rows = [(ri, i) for ri, r in enumerate(tree.regions) for i in range(len(r.b))]
    F = np.vstack([_unit_scaled(r.A, r.b, tree) for r in tree.regions])
    K, k = tree.pair_K, tree.pair_k
    for a, b in np.unique(tree.node_pair, axis=0):
        hc = _unit_scaled((K[a] - K[b])[None, :], np.array([k[b] - k[a]]), tree)[0]
        gap = np.minimum(np.abs(F - hc).max(axis=1), np.abs(F + hc).max(axis=1))
        j = int(np.argmin(gap))
        assert gap[j] <= 1e-6, (a, b, gap[j])
        ri, i = rows[j]
        pf = _facet_point(tree.regions[ri], i)
        assert pf is not None
        la, lb = K[a] @ pf + k[a], K[b] @ pf + k[b]
        assert abs(la - lb) <= 1e-9 * (1.0 + abs(la))


def _leaf_law(tree, p) -> int:
    """The law index of the leaf holding p (a walk of the tree written here, not the
    module's)."""
    code = tree.root
    while code >= 0:
        code = int(tree.node_next[code, 0 if tree.node_h[code] @ p <= tree.node_c[code] else 1])
    return -code - 1


def test_clipped_laws_serve_bound_regions_exactly():
    """Where a leaf's law, unclamped, lies beyond the first-move box (the tree serves a region
    on a bound with a neighbour's law), the clamped move is the online optimum and the
    interior-point solver's; such leaves exist (the clipping is used)."""
    from mpc_qp.solvers import solve

    clipped = 0
    for T in TS:
        qp, d, tree = _tree(T)
        for p in box_samples(np.random.default_rng(13), 1500):
            law = _leaf_law(tree, p)
            raw = float(tree.law_K[law] @ p + tree.law_k[law])
            u, status = explicit_eval(tree, p)
            if status != "ok" or abs(raw - u) < 1e-3:
                continue
            clipped += 1
            assert abs(u - active_set_solve(d, p).u) <= 1e-9
            if clipped % 25 == 1:
                assert abs(u - solve(qp, p, "clarabel").u) <= 5e-5
    assert clipped > 50


def test_outside_box_and_nan_are_reported():
    _, _, tree = _tree(0.01)
    p = 0.5 * (P_MIN + P_MAX)
    for k in range(6):
        for sgn, bound in ((1.0, P_MAX), (-1.0, P_MIN)):
            q = p.copy()
            q[k] = bound[k] + sgn * 1e-9 * max(1.0, abs(bound[k]))
            assert explicit_eval(tree, q)[1] == "outside_box"
            q[k] = bound[k]
            assert explicit_eval(tree, q)[1] == "ok"
    q = p.copy()
    q[3] = np.nan
    u, status = explicit_eval(tree, q)
    assert status == "outside_box" and np.isnan(u)


def test_infeasible_parameters_have_no_region():
    """A box with u_prev up to ±3 V: beyond ±2.7 V the QP is infeasible ("no_region")."""
    qp = motor_delta_qp(0.001)
    d = active_set_matrices(qp)
    lo, hi = P_MIN.copy(), P_MAX.copy()
    lo[2], hi[2] = -3.0, 3.0
    tree = explicit_mpc(qp, lo, hi, data=d)
    assert tree.n_unresolved == 0
    rng = np.random.default_rng(12)
    seen = {"ok": 0, "no_region": 0}
    for p in box_samples(rng, 1500, lo, hi):
        u, status = explicit_eval(tree, p)
        ref = active_set_solve(d, p)
        if abs(abs(p[2]) - 2.7) < 1e-6:
            continue
        if abs(p[2]) > 2.7:
            assert status == "no_region" and ref.status == "infeasible"
        else:
            assert status == "ok" and abs(u - ref.u) <= 1e-9
        seen[status] += 1
    assert min(seen.values()) > 100


def test_without_torque_five_parameters():
    """τ_a is optional: p = [rate, angle, u_prev, r, f̂] (np = n + 3 = 5)."""
    qp = motor_delta_qp(0.001, with_tau=False)
    d = active_set_matrices(qp)
    tree = explicit_mpc(qp, P_MIN[:5], P_MAX[:5], data=d)
    assert tree.n_unresolved == 0 and tree.node_h.shape[1] == 5
    for p in box_samples(np.random.default_rng(13), 1000, P_MIN[:5], P_MAX[:5]):
        u, status = explicit_eval(tree, p)
        assert status == "ok" and abs(u - active_set_solve(d, p).u) <= 1e-9


def test_shared_subtrees_route_every_point_as_the_tree():
    """share_subtrees on a tree whose two halves repeat one subtree (planes x1 ≤ 0 and
    x1 ≤ 0.5 under x0 ≤ 0 and x0 > 0): 5 nodes become 3, and every grid point reaches the
    same leaf through the DAG as through the tree."""
    from mpc_qp.explicit_tree import share_subtrees

    e0, e1 = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    h = np.array([e0, e1, e1, e1, e1])
    c = np.array([0.0, 0.0, 0.5, 0.0, 0.5])
    nxt = np.array([[1, 3], [-1, 2], [-2, -3], [-1, 4], [-2, -3]])

    def walk(h, c, nxt, code, p):
        while code >= 0:
            code = int(nxt[code, 0 if h[code] @ p <= c[code] else 1])
        return code

    t2, n2, r2 = share_subtrees(np.hstack([h, c[:, None]]), nxt, 0)
    h2, c2 = t2[:, :-1], t2[:, -1]
    assert len(c2) == 3 and n2[r2, 0] == n2[r2, 1]
    for p in np.stack(np.meshgrid(np.linspace(-1, 1, 9), np.linspace(-1, 1, 9)), -1
                      ).reshape(-1, 2):
        assert walk(h2, c2, n2, r2, p) == walk(h, c, nxt, 0, p)
