"""One case: engines, determinism, error rows, fixed point, replay."""

from __future__ import annotations

import dataclasses
import json

import pytest

from sbw_design.campaign import store
from sbw_design.campaign.case import enumerate_cases
from sbw_design.campaign.designs import design_all
from sbw_design.campaign.replay import replay_case
from sbw_design.campaign.runner import METRIC_COLUMNS, resources_for, run_case
from sbw_design.campaign.spec import spec_from_dict

UNC = {"a_variation": 0.1, "fault_scale": 0.3, "fault_shift": 0.3, "noise_sd": 1e-4}


def cases(grid, **top):
    d = {"name": "t", "duration": 1.0, "seeds": 1, "uncertainty": UNC, "grid": grid, **top}
    return enumerate_cases(spec_from_dict(d))


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("campaign")


def run(case, out):
    return run_case(case, resources_for(case, design_all([case], out)))


def test_engines_agree_and_a_case_is_deterministic(out):
    named = {"py": cases({"qp": ["daqp"]})[0], "fgm": cases({"qp": ["fgm"]})[0],
             "exact": cases({"qp": ["exact"]})[0], "c": cases({"engine": ["c"]})[0],
             "c-fgm": cases({"engine": ["c"]}, qp="fgm")[0]}
    assert named["c"].qp == "exact"
    rows = {k: run(x, out) for k, x in named.items()}
    assert all(r["status"] == "ok" for r in rows.values()), rows
    for k in ("mae", "rmse", "sd", "u_max_abs"):
        assert rows["c"][k] == pytest.approx(rows["exact"][k], rel=1e-9)
        assert rows["c"][k] == pytest.approx(rows["py"][k], rel=1e-9)
        assert rows["c-fgm"][k] == pytest.approx(rows["fgm"][k], rel=1e-9)
        assert rows["c-fgm"][k] == pytest.approx(rows["py"][k], rel=1e-6)
    again = run(named["c"], out)
    for k in METRIC_COLUMNS:
        assert repr(again[k]) == repr(rows["c"][k])  # bit-identical, NaN included
    assert rows["c"]["draw_a"] == rows["py"]["draw_a"] != 0.0  # common random numbers


def test_a_failing_case_is_a_row_with_its_error(out):
    case = cases({"controller": ["delta-mpc"]})[0]
    res = dataclasses.replace(resources_for(case, design_all([case], out)), gain_text=None,
                              design_error="design of Theorem 5.2 failed: infeasible")
    r = run_case(case, res)
    assert r["status"].startswith("error: ") and "infeasible" in r["status"]
    assert r["case_id"] == case.case_id and r["steps"] == 0


def test_tampered_gains_fail_verification_on_the_worker(out):
    case = cases({"controller": ["delta-mpc"]})[0]
    res = resources_for(case, design_all([case], out))
    d = json.loads(res.gain_text)
    d["gains"]["L"] = [[-1.0], [0.0]]
    r = run_case(case, dataclasses.replace(res, gain_text=json.dumps(d)))
    assert r["status"].startswith("error: VerificationFailed")


def test_fixed_point_controller_in_the_loop(out):
    c16, c6 = cases({"bits": [16, 6]}, controller="pd")
    r16, r6 = run(c16, out), run(c6, out)
    assert r16["status"] == "ok" and r16["fx_overflows"] is not None
    ref = run(cases({"qp": ["fgm"]}, controller="pd")[0], out)
    assert r16["mae"] == pytest.approx(ref["mae"], rel=0.05)
    assert r6["status"] == "ok" and r6["bits"] == 6
    mpc16 = run(cases({"bits": [16]}, controller="delta-mpc")[0], out)
    mpc = run(cases({"qp": ["fgm"]}, controller="delta-mpc")[0], out)
    assert mpc16["status"] == "ok" and mpc16["mae"] == pytest.approx(mpc["mae"], rel=0.01)


def test_replay_reproduces_the_stored_row_bit_for_bit(out):
    cs = cases({"controller": ["delta-mpc", "pd"]}, seeds=2)
    rows = [run(c, out) for c in cs]
    store.write_part(out, rows)
    for c in (cs[1], cs[2]):
        rp = replay_case(out, c.case_id)
        assert rp.case == c and rp.matches is True
