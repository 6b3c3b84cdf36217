"""Theorems 5.1-5.3: printed forms infeasible (structure and solver), repaired forms certified."""

import warnings

import numpy as np
import pytest

from lmi import theorem51, theorem52, theorem53
from lmi.certificate import augmented_observer, check_theorem53, observer_lmi
from lmi.exceptions import Infeasible, InfeasibleByConstruction, SolverFailed
from lmi.uncertainty import Uncertainty
from sbw_design.design.synth import DesignOptions, default_decay, sweep, synthesize
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin
from sbw_design.thesis.load import reported_gains

warnings.simplefilter("ignore")
TS = (0.1, 0.01, 0.001, 1e-4)


def _rho(Aerr, T):  # independent of lmi.certificate: plain eigenvalues of I + T A_err
    return float(np.max(np.abs(np.linalg.eigvals(np.eye(Aerr.shape[0]) + T * Aerr))))


def _aerr(dm, K, L, G):
    A, B, C = dm.A, dm.B, dm.C
    n, m = B.shape
    return np.block([[A - B @ K, -B @ K, -B], [np.zeros((n, n)), A - L @ C, B],
                     [np.zeros((m, n)), -G @ C, np.zeros((m, m))]])


@pytest.mark.parametrize("plant", ["sbw2", "sbw6"])
@pytest.mark.parametrize("T", TS)
def test_repaired_51_52_certified(plant, T):
    dm = c2delta(builtin(plant), T)
    d1 = theorem51.repaired(dm.A, dm.B, dm.C, dm.E, T)
    assert d1.certificate.holds
    L, Gam, th = d1.gains["L"], d1.gains["Gamma"], float(d1.gains["theta"][0, 0])
    A1 = np.block([[dm.A - L @ dm.C, dm.E], [Gam @ dm.C, th * np.eye(1)]])
    assert _rho(A1, T) ** 2 <= 1 - 1.0 * T + 1e-12       # decay α = 1 certified
    d2 = theorem52.repaired(dm.A, dm.B, dm.C, dm.E, T)
    assert d2.certificate.holds
    rho = _rho(_aerr(dm, d2.gains["K"], d2.gains["L"], d2.gains["G"]), T)
    assert rho < 1 and rho == pytest.approx(d2.certificate.spectral_radius, abs=1e-9)


@pytest.mark.parametrize("plant", ["sbw2", "sbw6"])
@pytest.mark.parametrize("T", TS)
def test_repaired_53_robust(plant, T):
    dm = c2delta(builtin(plant), T)
    d = theorem53.repaired(dm.A, dm.B, dm.C, dm.E, T, rng=np.random.default_rng(5))
    assert all(s.status == "optimal" for s in d.solver)  # Clarabel, no fallback
    assert d.certificate.holds
    u = Uncertainty.default(dm.A.shape[0], 1, 1)
    rng = np.random.default_rng(123)  # own sampling, independent of the certificate's
    K, L, H = d.gains["K"], d.gains["L"], d.gains["H"]
    for _ in range(50):
        F = [np.sign(rng.standard_normal()) * np.ones((1, 1)) for _ in range(3)]
        dK, dL, dH = u.E1 @ F[0] @ u.M1, u.E2 * F[1] @ u.M2, u.E3 @ F[2] @ u.M3
        assert _rho(_aerr(dm, K + dK, L + dL, H + dH), T) < 1


def _aerr51(dm, d):
    L, Gam, th = d.gains["L"], d.gains["Gamma"], float(d.gains["theta"][0, 0])
    return np.block([[dm.A - L @ dm.C, dm.E], [Gam @ dm.C, th * np.eye(1)]])


@pytest.mark.parametrize("plant", ["sbw2", "sbw6"])
@pytest.mark.parametrize("T", TS)
def test_application_decay_certified(plant, T):
    """simulate.default_decay (min(30, 0.5/T)) is feasible for 5.1/5.2/5.3, Clarabel optimal."""
    a = default_decay(T)
    dm = c2delta(builtin(plant), T)
    for mod in (theorem51, theorem52, theorem53):
        d = mod.repaired(dm.A, dm.B, dm.C, dm.E, T, decay=a)
        assert [s.status for s in d.solver] == ["optimal"] * len(d.solver)
        assert d.certificate.holds, d.certificate.reasons
        A = _aerr51(dm, d) if mod is theorem51 else _aerr(dm, *(d.gains[k] for k in (
            "K", "L", "G" if mod is theorem52 else "H")))
        assert _rho(A, T) ** 2 <= 1 - a * T + 1e-9  # certified decay, plain eigenvalues


@pytest.mark.parametrize("theorem", ["5.1", "5.3"])
def test_sweep_reuse_equals_fresh_solve_sbw6(theorem):
    """Re-solving the compiled problem gives the fresh-solve design at every T (was: sbw6 5.1
    at 1e-4 failed its re-check in the sweep because Clarabel's data update kept the previous
    T's equilibration)."""
    p = builtin("sbw6")
    rows = sweep(p, theorem, "repaired", list(TS))
    for r in rows:
        assert r["holds"], r
        fresh = synthesize(p, theorem, "repaired", r["T"], DesignOptions())
        assert fresh.certificate.holds
        for k, v in fresh.gains.items():
            assert r["gain_norms"][k] == pytest.approx(float(np.linalg.norm(v)), rel=1e-7)


@pytest.mark.parametrize("T", (0.1, 0.01, 0.001))
def test_printed_structural_proofs(T):
    dm = c2delta(builtin("sbw2"), T)
    for mod, eq in ((theorem52, "(5-76)"), (theorem53, "(5-96)")):
        with pytest.raises(InfeasibleByConstruction) as ei:
            mod.printed(dm.A, dm.B, dm.C, dm.E, T)
        assert ei.value.equation == eq and ei.value.block
    if T in (0.1, 0.01):  # 1 + Tε₃ ≤ 0 with the thesis's ε₃ = −100
        with pytest.raises(InfeasibleByConstruction, match=r"\(3,3\)"):
            theorem51.printed(dm.A, dm.B, dm.C, dm.E, T)
    else:
        with pytest.raises(Infeasible):
            theorem51.printed(dm.A, dm.B, dm.C, dm.E, T)


def test_printed_numeric_block_really_psd():
    """The blocks the structural checks name are ⪰ 0 for random P₂ ≻ 0 (independent check)."""
    dm = c2delta(builtin("sbw2"), 0.01)
    rng = np.random.default_rng(0)
    for _ in range(20):
        R = rng.standard_normal((2, 2))
        P2 = R @ R.T + 1e-3 * np.eye(2)
        assert np.linalg.eigvalsh(0.01 * dm.B.T @ P2 @ dm.B).min() >= 0


@pytest.mark.parametrize("plant", ["sbw2", "sbw6"])
@pytest.mark.parametrize("T", (0.1, 0.01, 0.001))
def test_printed_infeasible_by_solver(plant, T):
    """Clarabel: min λ_max of printed (5-76) / (5-96) slots 2-6 is ≥ 0 > −margin (optimal).

    Over the solver's box |V| ≤ 1e3 the minimum may sit on the box; then the outcome is a
    solver failure "bound_active" (a bound is no proof), else "infeasible". Either way the
    number is ≥ 0, as the structural proof says."""
    dm = c2delta(builtin(plant), T)
    for mod in (theorem52, theorem53):
        with pytest.raises((Infeasible, SolverFailed), match="min λ_max") as ei:
            mod.printed(dm.A, dm.B, dm.C, dm.E, T, check_structure=False)
        if isinstance(ei.value, SolverFailed):
            assert ei.value.status == "bound_active"
        s_min = float(str(ei.value).split("min λ_max = ")[1].split(" ")[0])
        assert s_min >= 0  # a zero (5.3) / ⪰ 0 (5.2) diagonal block: λ_max ≥ 0 for every point


def test_printed_infeasible_second_solver():
    dm = c2delta(builtin("sbw2"), 0.1)
    for mod in (theorem52, theorem53):
        with pytest.raises((Infeasible, SolverFailed), match="min λ_max"):
            mod.printed(dm.A, dm.B, dm.C, dm.E, 0.1, check_structure=False, solver="scs")
        # (an active box would be SolverFailed "bound_active", never "infeasible")


def test_thesis_53_gains_fail_certificate():
    dm = c2delta(builtin("sbw2"), 0.01)
    g = dict(reported_gains("5.3", 0.01).gains)
    c = check_theorem53(dm.A, dm.B, dm.C, 0.01, g["K"], g["L"], g["H"])
    assert not c.holds
    assert _rho(_aerr(dm, g["K"], g["L"], g["H"]), 0.01) > 1  # erratum E5.5-17: 1.1045


@pytest.mark.parametrize("plant", ["sbw2", "sbw6"])
def test_shift_vs_delta_conditioning_at_1e4(plant):
    """Same designs at T = 1e-4 in δ and q form; the q LMI is far worse conditioned.

    Outcomes of the q form are printed, not hidden (docs/lmi.md records them): on sbw6 the
    Theorem 5.2 q-form observer LMI ends "optimal_inaccurate" (SolverFailed).
    """
    T = 1e-4
    dm = c2delta(builtin(plant), T)
    for mod, keys in ((theorem51, ("L", "Gamma")), (theorem52, ("K", "L", "G"))):
        dd = mod.repaired(dm.A, dm.B, dm.C, dm.E, T)
        assert dd.certificate.holds
        try:
            dq = mod.repaired(dm.A, dm.B, dm.C, dm.E, T, operator="shift")
            rel = {k: float(np.linalg.norm(dq.gains[k] - dd.gains[k]) / np.linalg.norm(
                dd.gains[k])) for k in keys}
            print(f"{plant} {mod.__name__} shift form: certified={dq.certificate.holds}, "
                  f"rel. gain diff {rel}")
        except SolverFailed as exc:  # reported, not hidden
            print(f"{plant} {mod.__name__} shift form failed: {exc}")
    # conditioning at a common point: the δ solution of 5.1, mapped to q variables
    dd = theorem51.repaired(dm.A, dm.B, dm.C, dm.E, T)
    P = dd.lyapunov["P_o"]
    Ao, Co = augmented_observer(dm.A, dm.E, dm.C, -1.1)
    La = np.vstack([dd.gains["L"], -dd.gains["Gamma"]])
    Md = observer_lmi(Ao, Co, T, La, P, 1.0)
    S_q = P @ (np.eye(Ao.shape[0]) + T * (Ao - La @ Co))
    Mq = np.block([[-(1 - T) * P, S_q.T], [S_q, -P]])
    assert np.linalg.eigvalsh(Md).max() < 0 and np.linalg.eigvalsh(Mq).max() < 0
    cd, cq = np.linalg.cond(Md), np.linalg.cond(Mq)
    print(f"{plant}: cond δ LMI {cd:.3g}, cond q LMI {cq:.3g}")
    assert cq > 100 * cd
