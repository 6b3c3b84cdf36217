"""Cases: stable ids, pure seeded draws (common random numbers), perturbations."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sbw_design.campaign.case import (
    case_from_definition,
    draws,
    enumerate_cases,
    perturb_plant,
    perturb_scenario,
)
from sbw_design.campaign.spec import spec_from_dict
from sbw_design.model.plant import builtin
from sbw_design.sim.faults import scenario

UNC = {"a_variation": 0.1, "b_variation": 0.05, "friction_variation": 0.2,
       "fault_scale": 0.3, "fault_shift": 0.5, "noise_sd": 1e-4}


def cases(**over):
    d = {"name": "t", "duration": 1.0, "seeds": 3, "uncertainty": UNC,
         "grid": {"controller": ["delta-mpc", "pd"], "T": [0.01, 0.005]}, **over}
    return enumerate_cases(spec_from_dict(d))


def test_case_id_is_a_stable_hash_of_the_definition():
    a, b = cases(), cases()
    assert [c.case_id for c in a] == [c.case_id for c in b]
    # the canonical form is frozen: this id changes only if the definition's meaning does
    assert a[0].case_id == "983a484a28e9214d02a1"
    assert cases(name="other")[0].case_id == a[0].case_id  # the campaign name is no identity
    assert cases(base_seed=1)[0].case_id != a[0].case_id
    assert cases(uncertainty={**UNC, "noise_sd": 2e-4})[0].case_id != a[0].case_id


def test_definition_round_trips():
    for c in cases():
        assert case_from_definition(c.definition()) == c


def test_draws_are_pure_and_shared_across_grid_points():
    cs = cases()
    by_seed: dict[int, set] = {}
    for c in cs:
        by_seed.setdefault(c.seed, set()).add(draws(c))
    assert all(len(v) == 1 for v in by_seed.values())  # common random numbers
    assert len({next(iter(v)) for v in by_seed.values()}) == 3  # seeds differ
    assert draws(cs[0]) == draws(dataclasses.replace(cs[0]))


def test_spreads_scale_their_own_variate_only():
    base = draws(cases()[0])
    other = draws(cases(uncertainty={**UNC, "fault_scale": 0.0})[0])
    assert other.fault_scale == 0.0
    assert (other.a, other.b, other.friction, other.fault_shift, other.noise_seed) == (
        base.a, base.b, base.friction, base.fault_shift, base.noise_seed)
    d = draws(cases()[0])
    assert abs(d.a) <= 0.1 and abs(d.b) <= 0.05 and abs(d.friction) <= 0.2
    assert abs(d.fault_scale) <= 0.3 and abs(d.fault_shift) <= 0.5


def test_uniform_draws_cover_the_interval():
    cs = enumerate_cases(spec_from_dict({"name": "t", "duration": 1.0, "seeds": 400,
                                         "uncertainty": {"a_variation": 0.2},
                                         "grid": {"T": [0.01]}}))
    a = np.array([draws(c).a for c in cs])
    assert a.min() < -0.18 and a.max() > 0.18 and abs(a.mean()) < 0.02


def test_perturbed_plant_changes_A_B_E_friction_only_of_the_simulated_plant():
    p = builtin("sbw2")
    d = draws(cases()[0])
    q = perturb_plant(p, d)
    assert q.A[0, 0] == pytest.approx(p.A[0, 0] * (1 + d.a))
    assert q.A[1, 0] == p.A[1, 0]  # the kinematic row is kept ("dynamics" mode)
    np.testing.assert_allclose(q.B, p.B * (1 + d.b))
    np.testing.assert_allclose(q.E, p.E * (1 + d.b))
    assert q.friction == pytest.approx(p.friction * (1 + d.friction))
    zero = dataclasses.replace(d, a=0.0, b=0.0, friction=0.0)
    assert perturb_plant(p, zero) is p


def test_perturbed_scenario_scales_and_shifts_the_fault_and_adds_noise():
    sc = scenario("f1", "5.4")  # f = 0.02 on [4, 8]
    d = dataclasses.replace(draws(cases()[0]), fault_scale=0.5, fault_shift=-1.0)
    s2 = perturb_scenario(sc, d, 1e-4)
    t = np.arange(0, 10, 0.01)
    f = s2.fault.additive_fault(t, 0.01)
    assert f.max() == pytest.approx(0.03)
    assert t[np.argmax(f > 0)] == pytest.approx(3.0)
    assert s2.output_noise_sd == 1e-4
    none = dataclasses.replace(d, fault_scale=0.0, fault_shift=0.0)
    assert perturb_scenario(sc, none, 0.0) is sc
