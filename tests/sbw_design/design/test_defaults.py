"""Design defaults: the decay rate follows T, and the Theorem 5.1 bias figure is right.

The bias f̂_ss/f is checked against a plain time-stepping of the observer error equations
(5-3) with a constant fault, independent of the closed-form κ/(κ + θ).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from sbw_design.design.synth import DesignOptions, default_decay, design, sweep
from sbw_design.model.delta import c2delta
from sbw_design.model.plant import builtin
from tests.conftest import run_cli


@pytest.mark.parametrize("T", [0.1, 0.01, 0.001])
def test_default_decay_is_recorded_and_certified(T: float) -> None:
    p = builtin("sbw2")
    gf = design(p, "5.2", "repaired", T)
    a = gf.design["decay"]
    assert gf.design["decay_rule"] == "default min(30, 0.5/T)"
    assert a == pytest.approx(min(30.0, 0.5 / T))
    m = c2delta(p, T)
    K, L, G = (gf.gains[k] for k in ("K", "L", "G"))
    A_err = np.block([[m.A - m.B @ K, -m.B @ K, -m.B],
                      [np.zeros((2, 2)), m.A - L @ m.C, m.B],
                      [np.zeros((1, 2)), -G @ m.C, np.zeros((1, 1))]])
    lam = np.linalg.eigvals(A_err)
    assert np.max(np.abs(1 + T * lam)) ** 2 <= 1 - a * T + 1e-9


def test_sweep_uses_the_default_decay_per_T() -> None:
    rows = sweep(builtin("sbw2"), "5.1", "repaired", [0.1, 0.01, 0.001], DesignOptions())
    assert [r["decay"] for r in rows] == [default_decay(T) for T in (0.1, 0.01, 0.001)]
    assert all(r["holds"] for r in rows)


def _simulated_bias(m, L, Gamma, theta, steps: int = 200_000) -> float:
    """Step the δ error equations with f = 1 until rest: f̂(∞)/f."""
    T = m.T
    ex = np.zeros((2, 1))
    fh = 0.0
    for _ in range(steps):
        dex = (m.A - L @ m.C) @ ex + m.E * (1.0 - fh)
        dfh = theta * fh - (Gamma @ m.C @ ex).item()
        ex, fh = ex + T * dex, fh + T * dfh
    return fh


@pytest.mark.parametrize("decay", [1.0, 30.0])
def test_theorem51_bias_matches_time_stepping(decay: float) -> None:
    p = builtin("sbw2")
    gf = design(p, "5.1", "repaired", 0.01, DesignOptions(decay=decay))
    m = c2delta(p, 0.01)
    sim = _simulated_bias(m, gf.gains["L"], gf.gains["Gamma"], float(gf.gains["theta"][0, 0]),
                          steps=20_000)
    assert gf.certificate["fault_estimate_dc_gain"] == pytest.approx(sim, rel=1e-6)


def test_synth_warns_about_a_biased_estimator(tmp_path) -> None:
    out = tmp_path / "g.json"
    r = run_cli("synth", "--theorem", "5.1", "--T", "0.01", "--decay", "1", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "warning" in r.stderr and "biased" in r.stderr
    bias = json.loads(out.read_text())["certificate"]["fault_estimate_dc_gain"]
    assert bias < 0.9


def test_verify_rejects_a_certificate_filed_under_the_printed_form(tmp_path) -> None:
    """The printed 5.2 LMI is infeasible by construction, so a file claiming a certified
    printed 5.2 design is inconsistent: verify fails (exit 4) and codegen refuses it."""
    good = tmp_path / "k.json"
    assert run_cli("synth", "--theorem", "5.2", "--T", "0.01", "-o", str(good)).returncode == 0
    d = json.loads(good.read_text())
    d["form"] = "printed"
    from sbw_design.design.gainfile import digest_of

    d["digest"] = digest_of(d)  # the forged file also forges its digest
    bad = tmp_path / "kp.json"
    bad.write_text(json.dumps(d))
    r = run_cli("verify", str(bad))
    assert r.returncode == 4 and "infeasible by construction" in r.stdout + r.stderr
    assert run_cli("verify", str(good)).returncode == 0
    r = run_cli("codegen", "--gains", str(bad), "--target", "c-float", "-o",
                str(tmp_path / "c"))
    assert r.returncode == 4 and not (tmp_path / "c").exists()
