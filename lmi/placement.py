"""Pole placement in the δ domain: a reference design and Lyapunov coordinates for the LMIs.

For a pair (A, B) of a δ-model at sampling period T (s) and a decay α (1/s), the repaired
LMIs certify |1 + Tλ|² ≤ 1 − αT for every closed-loop eigenvalue λ, i.e. every shift-domain
pole z = 1 + Tλ in the disc |z| ≤ ρ_α = √(1 − αT). :func:`place` picks poles inside that disc
(:func:`target_poles`: real, distinct, a little inside the disc, open-loop poles already
inside kept) and
returns the gain, the decay it reaches (:func:`lmi.certificate.achieved_decay`) and a
Lyapunov matrix of the placed loop (:func:`lmi.certificate.lyapunov_matrix`).

Two uses: (1) *coordinates*: an LMI that ends inaccurate or with an unconfirmed
"infeasible" in balanced coordinates is solved again in the coordinates in which this
Lyapunov matrix is the identity (a congruence: same feasible set of gains); (2) *diagnosis*:
"pole placement reaches α_pp" is independent evidence that a design exists.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from lmi.certificate import achieved_decay, lyapunov_matrix

#: the placed poles lie in [KEEP·z_max, z_max]
KEEP = 0.8


@dataclass(frozen=True)
class Placement:
    """A pole-placement design: ``gain`` (A − B·gain), the decay it reaches [1/s] and a
    Lyapunov matrix of the loop at the asked decay (None if the loop does not reach it)."""

    gain: np.ndarray
    decay_reached: float
    lyapunov: np.ndarray | None


def target_poles(A: np.ndarray, T: float, decay: float) -> np.ndarray:
    """Real, distinct δ-domain poles λ = (z − 1)/T with 0 < z ≤ z_max = √(1 − α'T), where
    α'T = min(max(1.5αT, 0.02), (1 + αT)/2) (a little faster than asked, never deadbeat): an
    open-loop real pole already inside keeps its place; the others are spread over
    [KEEP·z_max, z_max]."""
    aT = min(max(1.5 * decay * T, 0.02), 0.5 * (1.0 + decay * T))
    rho = float(np.sqrt(1.0 - aT))
    z = 1.0 + T * np.linalg.eigvals(np.asarray(A, dtype=float))
    keep = sorted({round(float(zi.real), 12) for zi in z
                   if abs(zi.imag) < 1e-12 and 0.05 * rho < zi.real <= rho})
    free = len(z) - len(keep)
    if free < 0:  # pragma: no cover - a set is never larger than its source
        free = 0
    cand = list(np.linspace(KEEP * rho, rho, max(free, 1) + 2)[1:-1]) if free else []
    out = list(keep)
    for c in cand:
        while any(abs(c - o) < 0.02 * rho for o in out):
            c *= 0.93
        out.append(c)
    out = out[:len(z)]
    while len(out) < len(z):  # pragma: no cover - only if candidates collapsed
        out.append(0.1 * rho * (1 + len(out)))
    return (np.array(out, dtype=float) - 1.0) / T


def place(A: np.ndarray, B: np.ndarray, T: float, decay: float, kind: str = "dual"
          ) -> Placement | None:
    """Pole placement for A − B·K (``kind="dual"``, state feedback; Lyapunov X = P⁻¹) or, with
    ``A, B`` = ``A_oᵀ, C_oᵀ`` and ``kind="primal"``, for the observer A_o − L C_o (gain Lᵀ,
    Lyapunov P). None when scipy cannot place the poles (uncontrollable pair)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    try:
        poles = target_poles(A, T, decay)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "tolerance not reached": the result is checked
            res = scipy.signal.place_poles(A, B, poles, method="YT", maxiter=50)
    except (ValueError, np.linalg.LinAlgError):
        return None
    K = np.asarray(res.gain_matrix, dtype=float)
    Acl = A - B @ K
    if not np.all(np.isfinite(Acl)):
        return None
    reached = achieved_decay(Acl, T)
    with warnings.catch_warnings():  # an ill-conditioned placed loop: its P is checked below
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        lyap = lyapunov_matrix(Acl if kind == "dual" else Acl.T, T, decay,
                               "dual" if kind == "dual" else "primal") if reached > decay else None
    return Placement(K, float(reached), lyap)
