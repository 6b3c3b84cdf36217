"""Figures of merit of the thesis runs (pure functions of 1-D arrays).

* tracking error e = r − y (reference minus front-wheel angle, Ch. 4 §4.3.4) [rad];
* MAE = (1/n) Σ |e_i|                                          Ch. 4, (5-132)
* SD  = sqrt(Σ (e_i − ē)² / (n − ddof)); ddof = 1 is (5-132) (default), ddof = 0 the
  population form of Ch. 4 / §5.4 Fig. 5-12
* RMSE = sqrt((1/n) Σ e_i²)                                     Tables 5-1, 5-4
* fault-estimation RMSE = sqrt(mean((f̂ − f)²)) over the samples with an estimate
* detection time (our rule, the thesis's ε is not printed): the first sample at or after the
  fault onset at which |f̂| ≥ ε for ``hold`` consecutive samples; ε = rel·max|f| (default
  rel = 0.5) unless an absolute threshold is given; an exceedance before the onset is a
  false alarm;
* steering performance [%] (undefined in Ch. 5; Ch. 4's "proportion of actual front wheel
  angle to the reference front wheel angle"): 100·‖y‖/‖r‖ over a window, ‖·‖ = RMS (default),
  peak or mean-absolute.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sbw_design.errors import InputError

__all__ = [
    "tracking_error",
    "mae",
    "sd",
    "mse",
    "rmse",
    "fault_estimation_rmse",
    "Detection",
    "detection_time",
    "steering_performance",
    "PERFORMANCE_KINDS",
]

PERFORMANCE_KINDS = ("rms", "peak", "mean_abs")


def _arr(x: Any, field: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.size == 0:
        raise InputError(field, "must be a non-empty array")
    return a


def tracking_error(y: Any, r: Any) -> np.ndarray:
    """e = r − y [rad]."""
    y_, r_ = _arr(y, "y"), _arr(r, "r")
    if y_.shape != r_.shape:
        raise InputError("y", f"has {y_.size} samples but r has {r_.size}")
    return r_ - y_


def mae(e: Any) -> float:
    """Mean absolute error (1/n) Σ |e_i|."""
    return float(np.mean(np.abs(_arr(e, "e"))))


def sd(e: Any, ddof: int = 1) -> float:
    """Standard deviation of e: sqrt(Σ (e_i − ē)²/(n − ddof)); ddof = 1 is (5-132)."""
    a = _arr(e, "e")
    if ddof not in (0, 1):
        raise InputError("ddof", f"must be 0 (Ch. 4 population SD) or 1 ((5-132)), got {ddof!r}")
    if a.size - ddof <= 0:
        raise InputError("e", f"needs more than {ddof} samples for ddof = {ddof}")
    return float(math.sqrt(float(np.sum((a - a.mean()) ** 2)) / (a.size - ddof)))


def mse(e: Any) -> float:
    """Mean squared error (1/n) Σ e_i² (Ch. 4's "SD" columns look like this)."""
    a = _arr(e, "e")
    return float(np.mean(a * a))


def rmse(e: Any) -> float:
    """Root mean squared error sqrt((1/n) Σ e_i²)."""
    return math.sqrt(mse(e))


def fault_estimation_rmse(f: Any, f_hat: Any) -> float:
    """sqrt(mean((f̂ − f)²)) over samples where f̂ is finite; NaN when there is no estimate."""
    f_, fh = _arr(f, "fault"), _arr(f_hat, "fault_estimate")
    if f_.shape != fh.shape:
        raise InputError("fault_estimate", f"has {fh.size} samples but fault has {f_.size}")
    ok = np.isfinite(fh)
    if not ok.any():
        return math.nan
    d = fh[ok] - f_[ok]
    return float(math.sqrt(float(np.mean(d * d))))


@dataclass(frozen=True)
class Detection:
    """Outcome of the detection rule: times in s (NaN when not applicable)."""

    time: float
    delay: float
    onset: float
    threshold: float
    false_alarm: bool

    @property
    def detected(self) -> bool:
        """True when the fault was flagged after its onset."""
        return math.isfinite(self.time)


def _first_run(mask: np.ndarray, hold: int) -> int | None:
    if hold == 1:
        idx = np.flatnonzero(mask)
        return int(idx[0]) if idx.size else None
    run = np.convolve(mask.astype(int), np.ones(hold, dtype=int), mode="valid")
    idx = np.flatnonzero(run == hold)
    return int(idx[0]) if idx.size else None


def detection_time(t: Any, f: Any, f_hat: Any, *, threshold: float | None = None,
                   rel: float = 0.5, hold: int = 1) -> Detection:
    """Detection time of a fault from its estimate (rule in the module docstring).

    ``t`` sample times [s], ``f`` true (additive-equivalent) fault, ``f_hat`` its estimate
    (NaN = no estimate). ``threshold`` absolute ε; else ε = rel·max|f|.
    """
    t_, f_, fh = _arr(t, "t"), _arr(f, "fault"), _arr(f_hat, "fault_estimate")
    if not (t_.shape == f_.shape == fh.shape):
        raise InputError("fault_estimate", "t, fault and fault_estimate must have equal length")
    if not isinstance(hold, int) or hold < 1:
        raise InputError("hold", f"must be an integer >= 1, got {hold!r}")
    peak = float(np.max(np.abs(f_)))
    if threshold is None:
        if not (isinstance(rel, int | float) and 0 < rel <= 1):
            raise InputError("rel", f"must be in (0, 1], got {rel!r}")
        eps = rel * peak
    else:
        eps = float(threshold)
        if not math.isfinite(eps) or eps <= 0:
            raise InputError("threshold", f"must be a finite number > 0, got {threshold!r}")
    active = np.flatnonzero(np.abs(f_) > 0)
    onset_i = int(active[0]) if active.size else None
    alarm = np.isfinite(fh) & (np.abs(np.nan_to_num(fh)) >= eps) if eps > 0 else \
        np.zeros_like(fh, dtype=bool)
    if onset_i is None:
        first = _first_run(alarm, hold)
        return Detection(math.nan, math.nan, math.nan, eps, first is not None)
    before = _first_run(alarm[:onset_i], hold) if onset_i >= hold else None
    after = _first_run(alarm[onset_i:], hold)
    onset = float(t_[onset_i])
    if after is None:
        return Detection(math.nan, math.nan, onset, eps, before is not None)
    td = float(t_[onset_i + after + hold - 1])
    return Detection(td, td - onset, onset, eps, before is not None)


def steering_performance(y: Any, r: Any, *, kind: str = "rms", t: Any = None,
                         window: tuple[float, float] | None = None) -> float:
    """100·‖y‖/‖r‖ [%] over ``window`` = (t_start, t_end) [s] (default: whole run).

    kind: "rms" (default), "peak" (max |·|) or "mean_abs".
    """
    y_, r_ = _arr(y, "y"), _arr(r, "r")
    if y_.shape != r_.shape:
        raise InputError("y", f"has {y_.size} samples but r has {r_.size}")
    if kind not in PERFORMANCE_KINDS:
        raise InputError("kind", f"must be one of {', '.join(PERFORMANCE_KINDS)}, got {kind!r}")
    if window is not None:
        if t is None:
            raise InputError("t", "needed with a window")
        t_ = _arr(t, "t")
        sel = (t_ >= window[0]) & (t_ <= window[1])
        if not sel.any():
            raise InputError("window", f"{window} contains no samples")
        y_, r_ = y_[sel], r_[sel]
    if kind == "rms":
        num, den = math.sqrt(float(np.mean(y_ * y_))), math.sqrt(float(np.mean(r_ * r_)))
    elif kind == "peak":
        num, den = float(np.max(np.abs(y_))), float(np.max(np.abs(r_)))
    else:
        num, den = float(np.mean(np.abs(y_))), float(np.mean(np.abs(r_)))
    if den == 0:
        return math.nan
    return 100.0 * num / den
