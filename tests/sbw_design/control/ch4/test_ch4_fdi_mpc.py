"""FDI-based reconfigurable MPC (thesis §4.3) in closed loop on sbw2 and the §4.3 scenarios."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_qp.chapter4 import chapter4_mpc
from mpc_qp.exceptions import SettingsError
from mpc_qp.settings import MPCSettings
from sbw_design.control.ch4.fdi_mpc import FDIMPC, FDIMPCSettings, conventional_settings
from sbw_design.errors import InputError
from sbw_design.model.plant import sbw2
from sbw_design.sim.closedloop import simulate_loop
from sbw_design.sim.faults import scenario
from sbw_design.sim.metrics import mae
from sbw_design.thesis.load import settings as thesis_settings

PLANT = sbw2()


@pytest.fixture(scope="module")
def runs_f2():
    sc = scenario("f2", "4.3", driver_amplitude=16.0)
    fdi = FDIMPC(PLANT, 0.01)
    conv = FDIMPC(PLANT, 0.01, conventional_settings())
    return fdi, simulate_loop(PLANT, fdi, sc), conv, simulate_loop(PLANT, conv, sc)


def test_limits_come_from_the_thesis_settings():
    th = thesis_settings("4.3")
    s = FDIMPCSettings()
    assert (s.mpc.u_max, s.mpc.du_max) == (th.u_max, th.du_max) == (5.0, 0.2)


def test_scenario2_detects_reconfigures_and_beats_conventional_mpc(runs_f2):
    fdi, res, conv, res_c = runs_f2
    assert 3.7 <= fdi.alarm_time <= 4.3  # Table 4-2: 4.2-4.3 s (onset 3.7 s)
    assert conv.alarm_time == np.inf
    k = int(round(fdi.alarm_time / 0.01))
    assert fdi.log.F_model[k - 1] == 1.0 and fdi.log.F_model[k] < 0.7
    assert fdi.log.gamma[-1] == pytest.approx(-0.5, abs=0.02)
    e, e_c = res.reference - res.delta_f, res_c.reference - res_c.delta_f
    assert mae(e) < 0.9 * mae(e_c)
    for r in (res, res_c):
        assert np.max(np.abs(r.u)) <= 5.0 + 1e-6
        assert np.max(np.abs(np.diff(r.u))) <= 0.2 + 1e-6
        assert r.qp_failures == 0
    assert res.has_estimate and not res_c.has_estimate


def test_no_false_alarm_without_fault():
    c = FDIMPC(PLANT, 0.01)
    simulate_loop(PLANT, c, scenario("none", "4.3", driver_amplitude=22.0))
    assert c.alarm_time == np.inf
    assert max(c.log.h) < c.settings.filter.threshold / 2
    assert all(F == 1.0 for F in c.log.F_model)


def test_reconfigured_qp_is_the_chapter4_qp_with_scaled_input(runs_f2):
    fdi = runs_f2[0]
    qp = fdi.qp_for(0.5)
    ref = chapter4_mpc(fdi.A, 0.5 * fdi.B, fdi.C, MPCSettings(Ny=20, Nu=3, u_max=5.0, du_max=0.2))
    np.testing.assert_allclose(qp.H, ref.H)
    np.testing.assert_allclose(qp.F, ref.F)


def test_reset_reproduces_a_run():
    sc = scenario("f1", "4.3", driver_amplitude=6.0)
    c = FDIMPC(PLANT, 0.01)
    a = simulate_loop(PLANT, c, sc, duration=4.0)
    b = simulate_loop(PLANT, c, sc, duration=4.0)
    np.testing.assert_array_equal(a.u, b.u)
    assert len(c.log.gamma) == a.u.size


def test_ungated_reconfiguration_follows_the_estimate():
    c = FDIMPC(PLANT, 0.01, FDIMPCSettings(gate_on_alarm=False))
    simulate_loop(PLANT, c, scenario("f2", "4.3"), duration=5.0)
    F = np.array(c.log.F_model)
    g = np.clip(1.0 + np.array(c.log.gamma), 0.05, 1.0)
    np.testing.assert_allclose(F, g)


def test_bad_settings():
    with pytest.raises(InputError):
        FDIMPCSettings(F_min=0.0)
    with pytest.raises(SettingsError):
        FDIMPCSettings(mpc=MPCSettings(du_max=-0.2))
