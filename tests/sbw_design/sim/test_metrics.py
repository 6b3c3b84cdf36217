"""Metrics against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sbw_design.errors import InputError
from sbw_design.sim.metrics import (
    detection_time,
    fault_estimation_rmse,
    mae,
    mse,
    rmse,
    sd,
    steering_performance,
    tracking_error,
)


def test_basic_metrics_by_hand() -> None:
    y = [0.0, 1.0, 2.0, 4.0]
    r = [1.0, 1.0, 1.0, 1.0]
    e = tracking_error(y, r)  # r − y = [1, 0, −1, −3]
    np.testing.assert_array_equal(e, [1.0, 0.0, -1.0, -3.0])
    assert mae(e) == pytest.approx(5 / 4)
    # mean −0.75; squared deviations 3.0625, 0.5625, 0.0625, 5.0625 → sum 8.75
    assert sd(e) == pytest.approx(math.sqrt(8.75 / 3))  # (5-132), n − 1
    assert sd(e, ddof=0) == pytest.approx(math.sqrt(8.75 / 4))  # Ch. 4 population
    assert mse(e) == pytest.approx(11 / 4)
    assert rmse(e) == pytest.approx(math.sqrt(11 / 4))


def test_fault_estimation_rmse_skips_missing_estimates() -> None:
    assert fault_estimation_rmse([0, 1, 2], [0.5, np.nan, 1.0]) == pytest.approx(
        math.sqrt((0.25 + 1.0) / 2))
    assert math.isnan(fault_estimation_rmse([0, 1], [np.nan, np.nan]))


def test_detection_time_rule() -> None:
    t = np.arange(10) * 0.5
    f = np.where(t >= 2.0, 1.0, 0.0)  # onset at 2.0 s
    fh = np.array([0, 0, 0.1, 0, 0.3, 0.6, 0.4, 0.7, 0.8, 0.9])
    d = detection_time(t, f, fh)  # ε = 0.5
    assert (d.onset, d.time, d.delay, d.threshold, d.false_alarm) == (2.0, 2.5, 0.5, 0.5, False)
    d2 = detection_time(t, f, fh, hold=2)  # needs two consecutive: 3.5, 4.0 → 4.0
    assert d2.time == 4.0
    d3 = detection_time(t, f, np.r_[0.6, fh[1:]], threshold=0.55)
    assert d3.false_alarm and d3.time == 2.5
    none = detection_time(t, f, np.zeros(10))
    assert not none.detected and math.isnan(none.time)


def test_steering_performance_ratio() -> None:
    t = np.linspace(0, 10, 1001)
    r = np.sin(t)
    y = 0.8 * np.sin(t)
    assert steering_performance(y, r) == pytest.approx(80.0)
    assert steering_performance(y, r, kind="peak") == pytest.approx(80.0)
    y2 = np.where(t < 5, r, 0.5 * r)
    assert steering_performance(y2, r, t=t, window=(5.0, 10.0)) == pytest.approx(50.0)
    assert steering_performance(y2, r, kind="mean_abs", t=t, window=(6.0, 9.0)) == \
        pytest.approx(50.0)


def test_metric_input_errors() -> None:
    with pytest.raises(InputError, match="^y"):
        tracking_error([1, 2], [1])
    with pytest.raises(InputError, match="^kind"):
        steering_performance([1], [1], kind="median")
    with pytest.raises(InputError, match="^ddof"):
        sd([1, 2, 3], ddof=2)
    with pytest.raises(InputError, match="^e"):
        mae([])
    with pytest.raises(InputError, match="^threshold"):
        detection_time([0, 1], [0, 1], [0, 1], threshold=-1)
