"""δ-stability and its margin (lmi.certificate): |1 + Tγ| < 1 for every eigenvalue γ of A_δ,
checked against the spectral radius of the shift twin I + T A_δ computed by numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmi.certificate import delta_margin, delta_radius


@pytest.mark.parametrize("gam, stable", [(-1.0, True), (-199.0, True), (-201.0, False),
                                         (0.0, False), (0.5, False)])
def test_scalar_definition(gam: float, stable: bool) -> None:
    T = 0.01
    A = np.array([[gam]])
    assert math.isclose(delta_radius(A, T), abs(1 + T * gam), rel_tol=1e-12)
    assert (delta_radius(A, T) < 1) is stable
    assert (delta_margin(A, T) > 0) is stable


@pytest.mark.parametrize("T", [0.1, 1e-3, 1e-5])
def test_radius_equals_shift_spectral_radius(T: float) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        A = rng.normal(size=(5, 5)) * 30
        rho_q = np.max(np.abs(np.linalg.eigvals(np.eye(5) + T * A)))
        assert math.isclose(delta_radius(A, T), rho_q, rel_tol=1e-9)
        assert math.isclose(delta_margin(A, T), 1 - rho_q, rel_tol=1e-6, abs_tol=1e-12)


def test_margin_has_no_cancellation_for_small_T() -> None:
    # A_δ = −1: 1 − |1 − T| = T exactly; 1 − ρ computed naively loses all digits at T = 1e-15
    T = 1e-15
    assert math.isclose(delta_margin(np.array([[-1.0]]), T), T, rel_tol=1e-9)
