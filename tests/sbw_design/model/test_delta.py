"""c2delta against independent computations (power series, python-control c2d)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from sbw_design.errors import InputError
from sbw_design.model.delta import (
    c2delta,
    conditioning_report,
    delta_to_q,
    q_to_delta,
)
from sbw_design.model.plant import builtin

TS = [0.1, 0.01, 1e-3, 1e-4, 1e-5]


def series_delta(A: np.ndarray, B: np.ndarray, T: float, terms: int = 60):
    """A_δ = Σ A^{k+1} T^k/(k+1)!,  B_δ = Σ A^k T^k/(k+1)! B (converges fast for ‖A‖T < 1)."""
    n = A.shape[0]
    S = np.zeros((n, n))
    term = np.eye(n)  # A^k T^k / k!
    for k in range(terms):
        S += term / (k + 1)
        term = term @ A * T / (k + 1)
    return A @ S, S @ B


@pytest.mark.parametrize("name", ["sbw2", "sbw6"])
@pytest.mark.parametrize("T", TS)
def test_c2delta_matches_independent(name: str, T: float) -> None:
    p = builtin(name)
    d = c2delta(p, T)
    if np.linalg.norm(p.A, 2) * T < 0.5:
        A_s, B_s = series_delta(p.A, p.B, T)
        _, E_s = series_delta(p.A, p.E, T)
        np.testing.assert_allclose(d.A, A_s, rtol=1e-10, atol=1e-12 * np.abs(p.A).max())
        np.testing.assert_allclose(d.B, B_s, rtol=1e-10, atol=1e-12 * np.abs(p.B).max())
        np.testing.assert_allclose(d.E, E_s, rtol=1e-10, atol=1e-12 * np.abs(p.B).max())
    # the q twin against python-control's ZOH c2d (an independent code path)
    sysd = control.c2d(p.to_statespace(), T, method="zoh")
    q = d.shift()
    np.testing.assert_allclose(q.A, sysd.A, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(q.B, sysd.B, rtol=1e-9, atol=1e-14 * max(1.0, np.abs(sysd.B).max()))
    np.testing.assert_array_equal(q.C, p.C)


@pytest.mark.parametrize("name", ["sbw2", "sbw6"])
def test_T_to_zero_limit(name: str) -> None:
    p = builtin(name)
    errs = [np.abs(c2delta(p, T).A - p.A).max() for T in (1e-5, 1e-6, 1e-7)]
    # first-order convergence A_δ = A + A²T/2 + O(T²): error shrinks ~10x per decade, no blow-up
    scale = np.abs(p.A @ p.A).max()
    for T, e in zip((1e-5, 1e-6, 1e-7), errs, strict=True):
        assert e <= scale * T, (T, e)
    assert errs[2] < errs[0] / 50


@pytest.mark.parametrize("T", TS)
def test_q_delta_round_trip(T: float) -> None:
    p = builtin("sbw2")
    d = c2delta(p, T)
    Aq, Bq = delta_to_q(d.A, d.B, T)
    A2, B2 = q_to_delta(Aq, Bq, T)
    np.testing.assert_allclose(A2, d.A, rtol=1e-6, atol=1e-15 / T)
    np.testing.assert_allclose(B2, d.B, rtol=1e-9)
    back = d.shift().delta()
    np.testing.assert_allclose(back.A, d.A, rtol=1e-6, atol=1e-15 / T)


def test_conditioning_delta_O1_q_crowds_at_one() -> None:
    """§5.2: as T → 0 the δ coefficients tend to A (O(1)); the q ones crowd at I."""
    p = builtin("sbw2")
    rows = conditioning_report(p, [0.1, 0.01, 1e-3, 1e-4, 1e-5])
    amax = np.abs(p.A).max()
    for r in rows:
        assert 0.5 * amax < r.delta_max_abs < 1.5 * amax
        # q: every off-identity coefficient is within T·‖A‖·e^{T‖A‖} of I
        assert r.q_dist_identity <= r.T * amax * math.exp(r.T * amax)
    # the bits a q word spends before resolving its coefficients grow like log2(1/T);
    # the δ word's stay constant
    q_bits = [r.q_bits for r in rows]
    d_bits = [r.delta_bits for r in rows]
    assert all(b2 - b1 > 3.0 for b1, b2 in zip(q_bits, q_bits[1:], strict=False))
    assert max(d_bits) - min(d_bits) < 0.5
    assert rows[-1].q_bits > 15 > rows[-1].delta_bits + 10




@pytest.mark.parametrize("bad", [0.0, -0.01, math.nan, math.inf, "abc"])
def test_bad_T(bad) -> None:
    with pytest.raises(InputError, match="T"):
        c2delta(builtin("sbw2"), bad)
