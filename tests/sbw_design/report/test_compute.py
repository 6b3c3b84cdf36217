"""The report's task graph: shared values reach their users, failures propagate, results do not
depend on the worker count; checks are PASS/FAIL/SKIPPED."""

from __future__ import annotations

import pytest

from sbw_design.report.checks import FAIL, PASS, SKIPPED, Check, counts, install_command, skipped
from sbw_design.report.compute import Computed, Context, Task, merge, run_tasks
from tests.sbw_design.report import helpers


def test_shared_value_reaches_its_user_and_progress_is_reported() -> None:
    seen = []
    done = run_tasks(Context(quick=True), [
        Task("part", helpers.uses_square, ("square",)), Task("square", helpers.square)],
        workers=2, progress=seen.append)
    assert done["square"].value == 49 and done["part"].value.data["v"] == 50
    assert seen[-1].done == seen[-1].total == 2 and seen[-1].weight_done == 2.0
    assert {p.finished for p in seen} >= {"square", "part"}


def test_a_failed_task_is_reported_and_its_users_do_not_run() -> None:
    done = run_tasks(Context(quick=True), [
        Task("square", helpers.boom), Task("part", helpers.uses_square, ("square",))],
        workers=1)
    assert "RuntimeError: boom" in done["square"].error
    assert done["part"].error == "needs square, which failed" and done["part"].value is None


def test_unknown_need_and_cycle_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown"):
        run_tasks(Context(quick=True), [Task("a", helpers.square, ("nope",))], workers=1)
    with pytest.raises(ValueError, match="cycle"):
        run_tasks(Context(quick=True), [Task("a", helpers.square, ("b",)),
                                        Task("b", helpers.square, ("a",))], workers=1)


def test_seeded_draws_do_not_depend_on_the_worker_count() -> None:
    tasks = [Task("square", helpers.square), Task("part", helpers.uses_square, ("square",))]
    one = run_tasks(Context(quick=True), tasks, workers=1)["part"].value
    two = run_tasks(Context(quick=True), tasks, workers=2)["part"].value
    assert one == two


def test_merge_keeps_part_order_and_refuses_clashes() -> None:
    a = Computed({"x": 1}, (Check("a", "c", PASS, "#s"),), {"a.png": {"kind": "k"}})
    b = Computed({"y": 2}, (Check("b", "c", FAIL, "#s"),))
    m = merge([a, b])
    assert m.data == {"x": 1, "y": 2} and [c.claim for c in m.checks] == ["a", "b"]
    with pytest.raises(ValueError, match="both set"):
        merge([a, a])


def test_check_statuses_and_the_install_command() -> None:
    with pytest.raises(ValueError):
        Check("c", "k", "MAYBE", "#s")
    s = skipped("runs on the M4", "make mcu-test", "#codegen", ["arm-none-eabi-gcc",
                                                                "qemu-system-arm"])
    assert s.status == SKIPPED and not s.passed
    assert s.install == ("apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi "
                         "qemu-system-arm")
    assert "arm-none-eabi-gcc, qemu-system-arm not installed" in s.detail
    assert install_command(["frama-c"]) == "apt-get install frama-c-base"
    assert Check.from_dict(s.to_dict("codegen")) == s
    assert counts([s.to_dict("x"), Check("a", "b", PASS, "#x").to_dict("x")]) == {
        "total": 2, "pass": 1, "fail": 0, "skipped": 1}
