"""Plant models: sbw2 per (3-10), sbw6 minimal and matching sbw2 at low frequency, TOML, interop."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.linalg import matrix_balance

from sbw_design.errors import PlantError
from sbw_design.model.plant import BUILTIN_NAMES, Plant, builtin, load_plant, plant_from_toml

pytestmark = pytest.mark.smoke


def test_sbw2_is_thesis_3_10() -> None:
    p = builtin("sbw2")
    J, b, H = 2.55, 12.80, 86.0
    # (3-10) with x = [δ̇_f, δ_f]: δ̈ = (−b δ̇ + H u − τ)/J
    x = np.array([[0.3], [0.1]])
    u, tau = 0.7, 1.5
    xdot = p.A @ x + p.B * u + p.Bt * tau
    assert xdot[0, 0] == pytest.approx((-b * 0.3 + H * u - tau) / J)
    assert xdot[1, 0] == pytest.approx(0.3)
    np.testing.assert_array_equal(p.E, p.B)
    assert p.friction == 2.8
    assert np.allclose(p.C, [[0, 1]])


def _pbh_ok(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[float, float]:
    """Worst PBH margins (smallest relative singular value) on a balanced realisation."""
    Ab, T = matrix_balance(A, permute=False, separate=False)
    Tinv = np.linalg.inv(T)
    Bb, Cb = Tinv @ B, C @ T
    n = A.shape[0]
    cmin = omin = np.inf
    for lam in np.linalg.eigvals(Ab):
        sc = np.linalg.svd(np.hstack([Ab - lam * np.eye(n), Bb]), compute_uv=False)
        so = np.linalg.svd(np.vstack([Ab - lam * np.eye(n), Cb]), compute_uv=False)
        cmin, omin = min(cmin, sc[-1] / sc[0]), min(omin, so[-1] / so[0])
    return cmin, omin


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_builtin_controllable_observable(name: str) -> None:
    p = builtin(name)
    cmin, omin = _pbh_ok(p.A, p.B, p.C)
    assert cmin > 1e-9 and omin > 1e-9
    # SISO: minimal iff no pole/zero cancellation in δ_f(s)/u(s)
    poles = np.linalg.eigvals(p.A)
    zeros = control.zeros(p.to_statespace())
    for z in np.atleast_1d(zeros):
        assert np.min(np.abs(poles - z)) > 1e-3 * max(1.0, abs(z))


def test_sbw6_shape_and_low_frequency_match() -> None:
    p6, p2 = builtin("sbw6"), builtin("sbw2")
    assert p6.A.shape == (6, 6) and p6.B.shape == (6, 1) and p6.C.shape == (1, 6)
    g6, g2 = p6.to_statespace(), p2.to_statespace()
    w = np.logspace(-3, 0, 20)
    r6 = np.array([g6(1j * wi) for wi in w]).ravel()
    r2 = np.array([g2(1j * wi) for wi in w]).ravel()
    np.testing.assert_allclose(np.abs(r6) / np.abs(r2), 1.0, atol=2e-3)
    np.testing.assert_allclose(np.angle(r6 / r2), 0.0, atol=3e-3)
    # velocity constant H/b and dominant pole -b/J exactly as identified
    J, b, H = 2.55, 12.80, 86.0
    assert (1j * 1e-6 * g6(1j * 1e-6)).real == pytest.approx(H / b, rel=1e-6)
    slow = sorted(np.linalg.eigvals(p6.A), key=abs)[1]
    assert slow.real == pytest.approx(-b / J, rel=0.03)
    # parameter provenance for every value
    assert all(q.source for q in p6.params)
    J6 = p6.param("J_w") + p6.param("N") ** 2 * p6.param("J_m") + p6.param("J_p")
    assert J6 == pytest.approx(J)


def test_statespace_round_trip() -> None:
    p = builtin("sbw6")
    q = Plant.from_statespace(p.to_statespace())
    np.testing.assert_array_equal(q.A, p.A)
    np.testing.assert_array_equal(q.B, p.B)
    assert q.states == p.states
    step = control.step_response(builtin("sbw2").to_statespace(), T=np.linspace(0, 1, 50))
    assert np.all(np.diff(step.outputs) >= -1e-12)  # type-1 plant: angle ramps up


TOML_OK = """
name = "myplant"
description = "two states"
states = ["rate", "angle"]
inputs = ["voltage"]
outputs = ["angle"]
[continuous]
A = [[-5.02, 0.0], [1.0, 0.0]]
B = [[33.7], [0.0]]
C = [[0.0, 1.0]]
"""


def test_toml_loads(tmp_path) -> None:
    f = tmp_path / "p.toml"
    f.write_text(TOML_OK)
    p = load_plant(f)
    assert p.name == "myplant" and p.states == ("rate", "angle")
    np.testing.assert_array_equal(p.E, p.B)
    assert plant_from_toml(f).A[0, 0] == -5.02


@pytest.mark.parametrize(
    ("mutation", "field"),
    [
        (lambda s: s.replace("[continuous]", "[continuous"), "malformed TOML"),
        (lambda s: s.replace('name = "myplant"', ""), "name"),
        (lambda s: s.replace("B = [[33.7], [0.0]]", ""), "continuous.B"),
        (lambda s: s.replace("-5.02", "nan"), "continuous.A"),
        (lambda s: s.replace("33.7", "inf"), "continuous.B"),
        (lambda s: s.replace("C = [[0.0, 1.0]]", "C = [[0.0, 1.0, 2.0]]"), "continuous.C"),
        (lambda s: s.replace('states = ["rate", "angle"]', 'states = ["rate"]'), "states"),
    ],
)
def test_toml_errors_name_the_field(tmp_path, mutation, field: str) -> None:
    f = tmp_path / "p.toml"
    f.write_text(mutation(TOML_OK))
    with pytest.raises(PlantError) as exc:
        load_plant(f)
    assert field in str(exc.value)


def test_unknown_builtin_lists_known() -> None:
    with pytest.raises(PlantError, match="sbw2, sbw6"):
        builtin("sbw99")
