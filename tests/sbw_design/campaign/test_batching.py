"""Task sizing: every case once and in order, tasks of about the target time, a short tail."""

from __future__ import annotations

import math

import pytest

from sbw_design.campaign.batching import MAX_CASES, TAIL_SPREAD, BatchPlanner
from sbw_design.campaign.case import enumerate_cases
from sbw_design.campaign.runner import run_batch
from sbw_design.campaign.spec import spec_from_dict


def cases(seeds: int, grid: dict | None = None, **top):
    grid = grid or {"controller": ["delta-mpc"]}
    d = {"name": "b", "duration": 2.0, "T": 0.001, "seeds": seeds, "engine": "c", **top}
    d = {k: v for k, v in d.items() if k not in grid}
    return enumerate_cases(spec_from_dict({**d, "grid": grid}))


def drain(planner: BatchPlanner, seconds_per_case: float | None = None) -> list[list]:
    """All batches; with ``seconds_per_case`` every batch 'returns' at once with that time."""
    out = []
    while b := planner.next_batch():
        out.append(b)
        if seconds_per_case is not None:
            planner.observe([{"case_id": c.case_id, "status": "ok", "runtime_s":
                              seconds_per_case, "steps": 2000} for c in b], b)
    return out


def test_every_case_once_in_order_across_grid_points():
    cs = cases(7, {"controller": ["delta-mpc", "pd"], "T": [0.001, 0.01]})
    batches = drain(BatchPlanner(cs, threads=2), 1e-3)
    assert [c.case_id for b in batches for c in b] == [c.case_id for c in cs]
    assert any(len({c.cell_id for c in b}) > 1 for b in batches)  # a task may span cells


def test_measured_cost_sets_the_task_size_and_the_tail_shrinks():
    cs = cases(4000)
    p = BatchPlanner(cs, threads=2, task_seconds=0.5)
    first = p.next_batch()
    p.observe([{"case_id": c.case_id, "status": "ok", "runtime_s": 0.004, "steps": 2000}
               for c in first], first)
    sizes = [len(b) for b in drain(p, 0.004)]
    assert sizes[0] == 125  # 0.5 s / 4 ms
    assert sum(sizes) + len(first) == 4000
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 1
    # guided tail: no task takes more than 1/(TAIL_SPREAD·threads) of what was left
    left = 4000 - len(first)
    for s in sizes:
        assert s <= math.ceil(left / (TAIL_SPREAD * 2))
        left -= s


def test_the_median_ignores_the_first_case_that_built_the_kernel():
    cs = cases(400)
    p = BatchPlanner(cs, threads=1, task_seconds=0.1)
    b = p.next_batch()
    times = [2.0] + [0.002] * (len(b) - 1)  # compile + load in the first case
    p.observe([{"case_id": c.case_id, "status": "ok", "runtime_s": t, "steps": 2000}
               for c, t in zip(b, times, strict=True)], b)
    assert p.estimate(cs[-1]) == pytest.approx(0.002)
    assert len(p.next_batch()) == 50


def test_cost_of_an_unseen_grid_point_from_the_seconds_per_sample_of_its_kind():
    cs = cases(3, {"T": [0.001, 0.01]})
    p = BatchPlanner(cs, threads=1)
    a = [c for c in cs if c.T == 0.001]
    p.observe([{"case_id": c.case_id, "status": "ok", "runtime_s": 0.004} for c in a], a)
    b = next(c for c in cs if c.T == 0.01)
    assert p.estimate(b) == pytest.approx(0.004 / 2000 * 200)
    # error rows and foreign ids teach nothing
    p2 = BatchPlanner(cs, threads=1)
    before = p2.estimate(a[0])
    p2.observe([{"case_id": a[0].case_id, "status": "error: X", "runtime_s": 9.0},
                {"case_id": "other", "status": "ok", "runtime_s": 9.0}], a)
    assert p2.estimate(a[0]) == before


def test_fixed_size_and_the_cap():
    cs = cases(10)
    assert [len(b) for b in drain(BatchPlanner(cs, threads=4, size=3))] == [3, 3, 3, 1]
    big = BatchPlanner(cases(2 * MAX_CASES * TAIL_SPREAD), threads=1, task_seconds=1e9)
    assert len(big.next_batch()) == MAX_CASES
    with pytest.raises(ValueError):
        BatchPlanner(cs, threads=1, size=0)


def test_a_batch_runs_each_case_with_its_own_grid_points_resources(monkeypatch):
    import sbw_design.campaign.runner as runner

    cs = cases(2, {"T": [0.001, 0.01]})
    seen = []
    monkeypatch.setattr(runner, "run_case", lambda c, r: seen.append((c.T, r)) or {})
    res = {c.cell_id: f"res-{c.T}" for c in cs}
    run_batch(cs, res)
    assert seen == [(c.T, f"res-{c.T}") for c in cs]
