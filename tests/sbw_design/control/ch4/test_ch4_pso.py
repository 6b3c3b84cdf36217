"""Seeded swarm optimisers (thesis (4-89), (4-90) and the Table 4-4 family)."""

from __future__ import annotations

import numpy as np
import pytest

from sbw_design.control.ch4.pso import (
    OPTIMIZERS,
    SwarmSettings,
    logistic_map,
    minimize,
)
from sbw_design.errors import InputError

CENTRE = np.array([0.1, -0.05, 0.25, 0.0])  # 0.25 lies outside the box: optimum on a bound
LO, HI = -0.2 * np.ones(4), 0.2 * np.ones(4)
OPT = np.clip(CENTRE, LO, HI)


def quad(X: np.ndarray) -> np.ndarray:
    return np.sum((np.atleast_2d(X) - CENTRE) ** 2, axis=1)


@pytest.mark.parametrize("method", sorted(OPTIMIZERS))
def test_same_generator_state_same_result(method):
    s = SwarmSettings(iterations=15)
    a = minimize(method, quad, LO, HI, np.random.default_rng(42), s)
    b = minimize(method, quad, LO, HI, np.random.default_rng(42), s)
    c = minimize(method, quad, LO, HI, np.random.default_rng(43), s)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    assert not np.array_equal(a.x, c.x)
    assert a.method == method


@pytest.mark.parametrize("method", sorted(OPTIMIZERS))
def test_converges_to_the_boxed_optimum(method):
    # DE/rand/1 with 10 individuals can stagnate (its difference vectors collapse); 20 do not
    P = 20 if method == "de" else 10
    s = SwarmSettings(particles=P, iterations=200)
    res = minimize(method, quad, LO, HI, np.random.default_rng(0), s)
    assert res.f - quad(OPT)[0] < 1e-4
    np.testing.assert_allclose(res.x, OPT, atol=2e-2)
    assert np.all(np.diff(res.history) <= 0)
    assert res.history.size == 201 and res.evaluations == P * 201


@pytest.mark.parametrize("method", sorted(OPTIMIZERS))
def test_every_evaluated_point_is_inside_the_box(method):
    seen = []

    def f(X):
        seen.append(np.array(X, copy=True))
        return quad(X)

    minimize(method, f, LO, HI, np.random.default_rng(1), SwarmSettings(iterations=30),
             x0=[[5.0, 5.0, -5.0, 0.0]])
    pts = np.vstack(seen)
    assert np.all(pts >= LO) and np.all(pts <= HI)


@pytest.mark.parametrize("method", sorted(OPTIMIZERS))
def test_no_global_random_state_is_used(method):
    before = np.random.get_state()  # noqa: NPY002  (the legacy global generator)
    minimize(method, quad, LO, HI, np.random.default_rng(7), SwarmSettings(iterations=10))
    after = np.random.get_state()  # noqa: NPY002
    np.testing.assert_array_equal(before[1], after[1])
    assert before[2] == after[2]


def test_logistic_map_stays_chaotic():
    rng = np.random.default_rng(0)
    chi = np.array([[0.3, 0.5, 0.75, 0.9999999999]])
    for _ in range(2000):
        chi = logistic_map(chi, rng)
        assert np.all((chi > 0) & (chi < 1))
        for p in (0.25, 0.5, 0.75):
            assert np.all(np.abs(chi - p) >= 1e-10)
    x = np.array([0.3])
    np.testing.assert_allclose(logistic_map(x, rng), 4 * 0.3 * 0.7)


def test_chaos_per_coordinate_option():
    s = SwarmSettings(iterations=100, chaos="coordinate")
    res = minimize("cpso", quad, LO, HI, np.random.default_rng(3), s)
    assert res.f - quad(OPT)[0] < 1e-4


@pytest.mark.parametrize("kw", [dict(particles=1), dict(iterations=0), dict(chaos="x"),
                                dict(w_min=0.9, w_max=0.5)])
def test_bad_settings(kw):
    with pytest.raises(InputError):
        SwarmSettings(**kw)


def test_bad_calls():
    with pytest.raises(InputError):
        minimize("de", quad, LO, HI, np.random.default_rng(0), SwarmSettings(particles=3))
    res = minimize("cpso", quad, LO, HI, np.random.default_rng(0), SwarmSettings(particles=2))
    assert res.evaluations == 2 * 41  # Table 4-6 runs 2 particles
    with pytest.raises(InputError):
        minimize("epso", quad, LO, HI, np.random.default_rng(0))
    with pytest.raises(InputError):
        minimize("cpso", quad, LO, HI, 0)  # a seed is not a Generator
    with pytest.raises(InputError):
        minimize("cpso", quad, HI, LO, np.random.default_rng(0))
