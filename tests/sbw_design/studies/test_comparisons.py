"""Table 5-3 and Fig 5-12 comparisons: the thesis's claims as tests.

Where our run contradicts the thesis the test of that part is a strict xfail whose reason is
the measured explanation (docs/simulation.md §8); the explanation itself is tested
independently (closed-loop eigenvalues of the unconstrained MPC from our own shift-domain
prediction, scipy expm).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from mpc_qp.settings import MPCSettings
from sbw_design.model.plant import builtin
from sbw_design.sim.run import design_gains
from sbw_design.studies.comparisons import (
    fig5_12,
    plot_fig5_12,
    plot_table5_3,
    table5_3,
    table5_3_ordering,
)

T = 0.01
VARS = (0.05, 0.25)


@pytest.fixture(scope="module")
def plant():
    return builtin("sbw2")


@pytest.fixture(scope="module")
def gains(plant):
    return {"5.2": design_gains("5.2", plant, T), "5.3": design_gains("5.3", plant, T)}


@pytest.fixture(scope="module")
def rows_thesis(plant, gains):
    """The thesis's §5.5 setting: Ny = 6, Nu = 2."""
    return table5_3(plant, T=T, duration=10.0, variations=VARS, gains=gains)


@pytest.fixture(scope="module")
def rows_20_4(plant, gains):
    """Sensitivity: the §5.3/§5.4 horizons Ny = 20, Nu = 4 (stable nominal MPC)."""
    return table5_3(plant, T=T, duration=10.0, variations=VARS, gains=gains,
                    settings=MPCSettings(Ny=20, Nu=4))


def _closed_loop_radius(plant, T: float, Ny: int, Nu: int, lam: float = 1.0) -> float:
    """Spectral radius of the nominal unconstrained MPC loop, built independently of mpc_qp:
    ZOH shift model, y(t_{k+j}) j = 0…Ny, Nu + 1 moves held after, cost Σ e² + λ Σ Δu²."""
    A, B, C = (np.asarray(m, float) for m in (plant.A, plant.B, plant.C))
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A * T, B * T
    E = expm(M)
    Phi, Gam = E[:n, :n], E[:n, n:]
    Yx = np.vstack([C @ np.linalg.matrix_power(Phi, j) for j in range(Ny + 1)])
    Yu = np.zeros((Ny + 1, Nu + 1))
    for j in range(Ny + 1):
        for i in range(j):
            Yu[j, min(i, Nu)] += (C @ np.linalg.matrix_power(Phi, j - 1 - i) @ Gam)[0, 0]
    D = np.eye(Nu + 1) - np.eye(Nu + 1, k=-1)
    e0 = np.zeros((Nu + 1, 1))
    e0[0] = 1.0
    H = Yu.T @ Yu + lam * D.T @ D
    Kx = np.linalg.solve(H, Yu.T @ Yx)[:1]
    Ku = np.linalg.solve(H, -lam * D.T @ e0)[:1]
    Acl = np.block([[Phi - Gam @ Kx, -Gam @ Ku], [-Kx, -Ku]])
    return float(np.max(np.abs(np.linalg.eigvals(Acl))))


def test_thesis_numbers_beside_ours(rows_thesis) -> None:
    # verbatim from the thesis Table 5-3 (independent of thesis_data.py)
    printed = {("minimax", 0.05): (0.0015, 0.0033), ("minimax", 0.25): (0.0045, 0.0119),
               ("classic-mpc", 0.05): (0.0077, 0.0160), ("q-mpc", 0.25): (0.0061, 0.0126),
               ("pd", 0.05): (0.0247, 0.0307), ("pd", 0.25): (0.0210, 0.0359)}
    by = {(r["controller"], r["variation"]): r for r in rows_thesis}
    assert len(rows_thesis) == 4 * len(VARS)
    for key, (m, s) in printed.items():
        assert by[key]["thesis_mae"] == pytest.approx(m)
        assert by[key]["thesis_sd"] == pytest.approx(s)
    for r in rows_thesis:
        assert (r["Ny"], r["Nu"]) == (6, 2)
        assert np.isfinite(r["mae"]) and np.isfinite(r["sd"])


def test_variation_is_applied_to_the_plant_only(plant, gains) -> None:
    # same controllers (nominal design) but different true plants -> different runs
    rows = table5_3(plant, T=T, duration=10.0, variations=(0.0, 0.25), gains=gains,
                    controllers=("pd",))
    assert rows[0]["mae"] != rows[1]["mae"]
    assert rows[0]["thesis_mae"] is None and rows[1]["thesis_mae"] == pytest.approx(0.0210)


def test_thesis_horizon_is_unstable_for_our_plant(plant) -> None:
    # the explanation of the contradiction below: with Ny·T = 60 ms (< J/b = 0.2 s) the
    # output-only cost lets the nominal MPC loop diverge; Ny = 20, Nu = 4 is stable
    assert _closed_loop_radius(plant, T, 6, 2) > 1.0
    assert _closed_loop_radius(plant, T, 20, 4) < 0.95


@pytest.mark.xfail(strict=True, reason="Ny = 6, Nu = 2 at T = 0.01: every MPC variant is "
                   "unstable on sbw2 (test_thesis_horizon_is_unstable_for_our_plant) and "
                   "oscillates between the ±2.5 V limits; PD is the best method")
def test_table5_3_ordering_thesis_setting(rows_thesis) -> None:
    assert all(o["holds"] for o in table5_3_ordering(rows_thesis))


def test_thesis_setting_what_we_measure(rows_thesis) -> None:
    # the measured result, stated as a test: MPCs hit the input limit, PD tracks
    for r in rows_thesis:
        if r["controller"] == "pd":
            assert r["mae"] < 0.05
        else:
            assert r["mae"] > 0.5  # rad: sustained oscillation, not tracking
            assert r["u_max_abs"] == pytest.approx(2.5)


def test_table5_3_delta_beats_nominal_mpc_and_pd_at_20_4(rows_20_4) -> None:
    # the part of the thesis's ordering that holds (at the §5.4 horizons)
    for o in table5_3_ordering(rows_20_4):
        assert o["delta_lt_mpc"], o
        assert o["delta"] < o["PD"], o
    for r in rows_20_4:
        assert r["qp_failures"] == 0
        if r["controller"] != "pd":
            assert r["u_max_abs"] <= 2.5 + 1e-9 and r["du_max_abs"] <= 0.2 + 1e-9


@pytest.mark.xfail(strict=True, reason="nominal MPC (no fault information) carries the "
                   "0.2 sin t fault as a tracking error of ~0.02-0.03 rad MAE; our PD "
                   "(kp = 5, kd = 0.5, not the thesis's unknown gains) has ~0.017 rad")
def test_table5_3_nominal_mpc_beats_pd_at_20_4(rows_20_4) -> None:
    assert all(o["mpc_lt_pd"] for o in table5_3_ordering(rows_20_4))


def test_minimax_and_shift_mpc_nearly_equal_at_20_4(rows_20_4) -> None:
    # with input-only limits the tightened minimax QP is the nominal δ-MPC QP, and δ and q
    # forms are the same QP in exact arithmetic: only the gains (Thm 5.3 vs 5.2) differ
    by = {(r["controller"], r["variation"]): r for r in rows_20_4}
    for v in VARS:
        assert by[("minimax", v)]["mae"] == pytest.approx(by[("q-mpc", v)]["mae"], rel=0.05)


@pytest.fixture(scope="module")
def fig_rows(plant, gains):
    return fig5_12(plant, T=T, duration=10.0, Ny_values=(5, 10, 20), Nu_values=(1, 4),
                   gains=gains["5.2"])


def test_fig5_12_Ny_dominates_and_longer_Ny_reduces_sd(fig_rows) -> None:
    sd = {(r["Ny"], r["Nu"]): r["sd"] for r in fig_rows}
    assert all(r["ddof"] == 0 and r["qp_failures"] == 0 for r in fig_rows)
    # "increased Ny can result in ... decreased tracking error"
    for nu in (1, 4):
        assert sd[(20, nu)] < sd[(10, nu)] < sd[(5, nu)]
    # "Ny has dominant effect ... compared with Nu"
    spread_ny = min(max(sd[(ny, nu)] for ny in (5, 10, 20)) - min(sd[(ny, nu)]
                                                                     for ny in (5, 10, 20))
                    for nu in (1, 4))
    spread_nu = max(abs(sd[(ny, 4)] - sd[(ny, 1)]) for ny in (5, 10, 20))
    assert spread_ny > 5 * spread_nu


def test_fig5_12_sd_is_population_form(plant, gains) -> None:
    a = fig5_12(plant, T=T, duration=2.0, Ny_values=(10,), Nu_values=(2,), gains=gains["5.2"])
    b = fig5_12(plant, T=T, duration=2.0, Ny_values=(10,), Nu_values=(2,), gains=gains["5.2"],
                ddof=1)
    n = 200
    assert b[0]["sd"] == pytest.approx(a[0]["sd"] * np.sqrt(n / (n - 1)), rel=1e-12)


def test_plots_written_atomically(tmp_path, rows_20_4, fig_rows) -> None:
    p1 = plot_table5_3(rows_20_4, tmp_path / "t53.png")
    p2 = plot_fig5_12(fig_rows, tmp_path / "f512.png")
    for p in (p1, p2):
        assert p.exists() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f512.png", "t53.png"]
