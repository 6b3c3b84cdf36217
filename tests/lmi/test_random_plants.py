"""Plants nobody hand-picked: honest outcomes and plant-aware defaults of the repaired designs.

Every claim is re-checked here with independent numpy/scipy code: the δ-model from the
matrix exponential, the error matrices written out by hand, eigenvalues by numpy, pole
placement by scipy, ranks by numpy's SVD.
"""

from __future__ import annotations

import json
import warnings

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from lmi.core import block_matrix, solve, solve_strict
from lmi.exceptions import ProvenInfeasible, SolverFailed
from lmi.farkas import MIN_RADIUS, check_certificate
from sbw_design.design.gainfile import digest_of, read_gainfile, write_gainfile
from sbw_design.design.synth import (
    DesignInfeasible,
    DesignOptions,
    DesignUndecided,
    design_verified,
    synthesize,
)
from sbw_design.design.verify import verify_gainfile
from sbw_design.errors import SbwError
from sbw_design.model.plant import Plant, builtin

THETA = -1.1


def _c2d(A, B, T):
    """δ-model by the matrix exponential of [[A, B], [0, 0]]·T (independent of the code)."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    Phi = scipy.linalg.expm(M * T)
    return (Phi[:n, :n] - np.eye(n)) / T, Phi[:n, n:] / T


def _err(theorem, Ad, Bd, Cd, Ed, g):
    """A_err written out by hand (5.1: [[A−LC, E], [ΓC, θI]]; 5.2/5.3: block triangular)."""
    n, m = Bd.shape
    if theorem == "5.1":
        q = Ed.shape[1]
        return np.block([[Ad - g["L"] @ Cd, Ed], [g["Gamma"] @ Cd, THETA * np.eye(q)]])
    F = g["G"] if "G" in g else g["H"]
    Z = np.zeros
    return np.block([[Ad - Bd @ g["K"], -Bd @ g["K"], -Bd],
                     [Z((n, n)), Ad - g["L"] @ Cd, Bd],
                     [Z((m, n)), -F @ Cd, Z((m, m))]])


def _detectable(A, C, T) -> bool:
    """Every δ-eigenvalue with |1 + Tλ| ≥ 1 observable (numpy rank of [A − λI; C])."""
    for lam in np.linalg.eigvals(A):
        if abs(1 + T * lam) >= 1 - 1e-9:
            M = np.vstack([A - lam * np.eye(A.shape[0]), C.astype(complex)])
            s = np.linalg.svd(M, compute_uv=False)
            if s[-1] < 1e-6 * max(s[0], 1.0):
                return False
    return True


def _relevant_pairs_ok(theorem, A, B, C, T) -> bool:
    Ad, Bd = _c2d(A, B, T)
    m = B.shape[1]
    if theorem == "5.1":
        Ao = np.block([[Ad, Bd], [np.zeros((m, A.shape[0])), THETA * np.eye(m)]])
    else:
        Ao = np.block([[Ad, Bd], [np.zeros((m, A.shape[0] + m))]])
    Co = np.hstack([C, np.zeros((C.shape[0], m))])
    ok = _detectable(Ao, Co, T)
    if theorem != "5.1":
        ok = ok and _detectable(Ad.T, Bd.T, T)  # stabilisable (A, B)
    return ok


def _check_certified(theorem, plant, T, d):
    """Independent re-check of a certified design: |1 + Tλ|² ≤ 1 − αT for every λ."""
    Ad, Bd = _c2d(plant.A, plant.B, T)
    Cd = plant.C
    Ed = _c2d(plant.A, plant.E, T)[1]
    g = {k: np.atleast_2d(v) for k, v in d.gains.items()}
    lam = np.linalg.eigvals(_err(theorem, Ad, Bd, Cd, Ed, g))
    alpha = float(d.settings["decay"])
    worst = np.max(np.abs(1 + T * lam) ** 2)
    assert worst < 1.0
    assert worst <= 1 - alpha * T * (1 - 1e-6) + 1e-9
    return lam


def dc_motor(scale_current: float = 1.0) -> Plant:
    """3-state DC-motor actuator: current [A], rate [rad/s], angle [rad]; fast current loop
    (R/L = 1000 1/s), voltage input, angle measured, fault through the input."""
    R, Lm, K, J, b = 1.0, 1e-3, 0.05, 1e-4, 1e-4
    A = np.array([[-R / Lm, -K / Lm, 0.0], [K / J, -b / J, 0.0], [0.0, 1.0, 0.0]])
    B = np.array([[1 / Lm], [0.0], [0.0]])
    C = np.array([[0.0, 0.0, 1.0]])
    return Plant.create("dcmotor", A, B, C, B)


def lightly_damped() -> Plant:
    """A lightly damped mode (ζ = 0.005, 20 rad/s) behind a first-order actuator."""
    w, z = 20.0, 0.005
    A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * z * w, 1.0], [0.0, 0.0, -50.0]])
    B = np.array([[0.0], [0.0], [50.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    return Plant.create("resonant", A, B, C, B)


def scaled(p: Plant, sx, su, sy, name: str) -> Plant:
    """The same plant in other units: x' = Sx x, u' = Su u, y' = Sy y (f in input units)."""
    Sx, Su, Sy = np.diag(sx), np.diag(su), np.diag(sy)
    Sxi, Sui = np.linalg.inv(Sx), np.linalg.inv(Su)
    return Plant.create(name, Sx @ p.A @ Sxi, Sx @ p.B @ Sui, Sy @ p.C @ Sxi, Sx @ p.E @ Sui)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


# ----------------------------------------------------------------------------- concrete cases


@pytest.mark.parametrize("T", [0.01, 0.001])
@pytest.mark.parametrize("theorem", ["5.1", "5.2", "5.3"])
def test_dc_motor_certifies_at_default_settings(theorem, T):
    p = dc_motor()
    gf, v = design_verified(p, theorem, "repaired", T, DesignOptions(auto=True))
    assert v.holds, v.reasons
    d = synthesize(p, theorem, "repaired", T, DesignOptions(auto=True))
    _check_certified(theorem, p, T, d)
    # the asked decay is not above what scipy's pole placement reaches (independent evidence)
    Ad, Bd = _c2d(p.A, p.B, T)
    alpha = gf.design["decay"]
    z = np.sqrt(1 - alpha * T) * np.array([0.5, 0.6, 0.7])
    K = scipy.signal.place_poles(Ad, Bd, (z - 1) / T).gain_matrix
    assert np.max(np.abs(1 + T * np.linalg.eigvals(Ad - Bd @ K)) ** 2) < 1 - alpha * T
    assert gf.design["decay_rule"].startswith("plant:")
    assert 30.0 <= alpha <= gf.design["decay_search"]["target"] == pytest.approx(0.5 / T)



@pytest.mark.parametrize("theorem", ["5.1", "5.2", "5.3"])
def test_lightly_damped_mode_certifies(theorem):
    p, T = lightly_damped(), 0.01
    d = synthesize(p, theorem, "repaired", T, DesignOptions(auto=True))
    _check_certified(theorem, p, T, d)


@pytest.mark.parametrize("theorem", ["5.1", "5.2", "5.3"])
def test_units_do_not_change_the_closed_loop(theorem):
    """The front wheel (sbw2) in mrad, and in random units: same closed-loop eigenvalues."""
    base, T = builtin("sbw2"), 0.01
    n, m, p = base.n, base.B.shape[1], base.C.shape[0]
    rng = np.random.default_rng(7)
    variants = [scaled(base, [1e3] * n, [1.0] * m, [1e3] * p, "sbw2-mrad"),
                scaled(base, 10 ** rng.uniform(-3, 3, n), 10 ** rng.uniform(-2, 2, m),
                       10 ** rng.uniform(-3, 3, p), "sbw2-random-units")]
    ref = np.sort_complex(_check_certified(theorem, base, T, synthesize(
        base, theorem, "repaired", T, DesignOptions(auto=True))))
    for q in variants:
        d = synthesize(q, theorem, "repaired", T, DesignOptions(auto=True))
        lam = np.sort_complex(_check_certified(theorem, q, T, d))
        assert np.max(np.abs(lam - ref) / np.maximum(np.abs(ref), 1e-12)) < 1e-6


# ----------------------------------------------------------------------------- honest outcomes


def test_unobservable_unstable_mode_is_proven_infeasible_and_the_proof_checks():
    """An unstable mode C does not see: no L moves it (numpy), and the solver's Farkas
    certificate is accepted only after the numpy check (radius ≥ MIN_RADIUS, c0 < 0)."""
    A = np.array([[0.5, 0.0], [0.0, -1.0]])
    C = np.array([[0.0, 1.0]])
    rng = np.random.default_rng(0)
    for _ in range(5):  # independent: the eigenvalue 0.5 stays for every L
        L = rng.standard_normal((2, 1))
        assert np.min(np.abs(np.linalg.eigvals(A - L @ C) - 0.5)) < 1e-12
    P = cp.Variable((2, 2), symmetric=True)
    Z = cp.Variable((2, 1))
    S = P @ A - Z @ C
    M = block_matrix([[S + S.T]])
    prob = cp.Problem(cp.Minimize(0), [M << -1e-6 * np.eye(2), P >> np.eye(2)])
    with pytest.raises(ProvenInfeasible) as ei:
        solve(prob, "clarabel", "toy observer", 1e-6)
    c = ei.value.certificate
    assert c.proven and c.c0 < 0 and c.radius >= MIN_RADIUS
    assert "no point" in str(ei.value)


def test_bogus_duals_are_no_proof():
    """A feasible problem with hand-made duals: the check refuses them (c0 > 0)."""
    x = cp.Variable((2, 2), symmetric=True)
    cons = [x >> np.eye(2), x << 2 * np.eye(2)]
    prob = cp.Problem(cp.Minimize(0), cons)
    prob.solve(solver="CLARABEL")
    for con in cons:
        con.dual_variables[0].save_value(np.eye(2))
    c = check_certificate(prob)
    assert c is not None and not c.proven and c.c0 > 0


def test_an_active_bound_is_no_infeasibility():
    """min λ_max(bound+1 − X) over ‖X‖ ≤ bound is 1 > 0 only because of the box."""
    X = cp.Variable((2, 2), symmetric=True)
    M = block_matrix([[101.0 * np.eye(2) - X]])
    with pytest.raises(SolverFailed) as ei:
        solve_strict(M, [X >> np.eye(2)], (X,), "clarabel", "toy", 1e-6, bound=100.0)
    assert ei.value.status == "bound_active"


def test_undecided_is_exit_5_with_a_diagnosis(capsys):
    from sbw_design.cli.app import main

    assert main(["synth", "--theorem", "5.2", "--T", "0.01", "--decay", "99.99"]) == 5
    err = capsys.readouterr().err
    assert "undecided" in err and "pole placement reaches" in err and "Try:" in err
    assert main(["synth", "--help"]) == 0
    assert "5 undecided" in " ".join(capsys.readouterr().out.split())


def test_plant_aware_gain_file_verifies_and_tampering_is_refused(tmp_path):
    gf, v = design_verified(dc_motor(), "5.3", "repaired", 0.01, DesignOptions(auto=True))
    assert v.holds
    f = write_gainfile(tmp_path / "g.json", gf)
    assert verify_gainfile(read_gainfile(f)).holds
    data = json.loads(f.read_text())
    data["design"]["decay_search"]["target"] *= 2  # edited: digest refuses
    (tmp_path / "a.json").write_text(json.dumps(data))
    with pytest.raises(SbwError):
        read_gainfile(tmp_path / "a.json")
    data["digest"] = digest_of(data)  # edited and re-digested: the recomputed target refuses
    (tmp_path / "b.json").write_text(json.dumps(data))
    with pytest.raises(SbwError, match="decay_search.target"):
        verify_gainfile(read_gainfile(tmp_path / "b.json"))


# ----------------------------------------------------------------------------- random plants


def random_plant(kind: str, n: int, m: int, p: int, seed: int) -> Plant:
    """A plant of class ``kind`` (stable, unstable, stiff, resonant), in random units."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    shift = np.max(np.linalg.eigvals(A).real)
    if kind == "stable":
        A = A - (shift + rng.uniform(0.5, 5)) * np.eye(n)
    elif kind == "unstable":
        A = A - (shift - rng.uniform(0.1, 3)) * np.eye(n)
    elif kind == "stiff":
        A = -np.diag(10 ** rng.uniform(0, 3, n)) + 0.3 * A
    else:  # resonant: a lightly damped pair plus random stable rest
        A = A - (shift + 1.0) * np.eye(n)
        if n >= 2:
            w, z = rng.uniform(2, 50), rng.uniform(0.002, 0.05)
            A[:2, :2] = [[0.0, 1.0], [-w * w, -2 * z * w]]
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    P0 = Plant.create("random", A, B, C, B)
    return scaled(P0, 10 ** rng.uniform(-2, 2, n), 10 ** rng.uniform(-1, 1, m),
                  10 ** rng.uniform(-2, 2, p), f"random-{kind}-{seed}")


def _one_random(theorem, kind, n, m, p, seed, T):
    plant = random_plant(kind, n, m, p, seed)
    assume(_relevant_pairs_ok(theorem, plant.A, plant.B, plant.C, T))
    try:
        d = synthesize(plant, theorem, "repaired", T, DesignOptions(auto=True))
    except DesignUndecided as exc:  # allowed, with a diagnosis the test confirms
        dg = exc.diagnosis
        assert dg is not None and "Diagnosis" in str(exc)
        Ad, Bd = _c2d(plant.A, plant.B, T)
        if dg.controllability is not None:  # PBH margin recomputed here
            s = min(np.linalg.svd(np.hstack([Ad - lam * np.eye(n), Bd]), compute_uv=False)[-1]
                    for lam in np.linalg.eigvals(Ad))
            assert dg.controllability == pytest.approx(
                s / np.linalg.norm(np.hstack([Ad, Bd]), 2), rel=1e-6, abs=1e-14)
        return "undecided"
    except DesignInfeasible as exc:  # a proof on a stabilisable, detectable plant is false
        pytest.fail(f"false 'proven infeasible' on a stabilisable, detectable plant: {exc}")
    _check_certified(theorem, plant, T, d)
    return "certified"


CASES = st.tuples(st.sampled_from(["5.1", "5.2", "5.3"]),
                  st.sampled_from(["stable", "unstable", "stiff", "resonant"]),
                  st.integers(1, 6), st.integers(1, 2), st.integers(1, 2),
                  st.integers(0, 10_000), st.sampled_from([0.01, 0.001]))


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(CASES)
def test_random_plants_certify_or_are_honestly_undecided(case):
    _one_random(*case)


@pytest.mark.slow
@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(CASES)
def test_random_plants_many(case):
    _one_random(*case)


def test_plant_class_table_is_plain_data():
    from sbw_design.design.plant_classes import markdown, summary, table

    rows = table(classes=("dc-motor",), theorems=("5.2",), periods=(0.01,))
    assert rows[0]["outcome"] == "certified" and rows[0]["decay"] == pytest.approx(50.0)
    assert json.loads(json.dumps(rows)) == rows  # plain data
    assert summary(rows)["certified_percent"] == 100.0
    assert "| dc-motor | 5.2 | 0.01 | certified |" in markdown(rows)
