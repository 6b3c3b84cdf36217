"""The δ-operator discretisation: one place for c2δ, the shift twin, δ-stability, conditioning.

Thesis §5.2: with the shift model x_{k+1} = A_q x_k + B_q u_k
(ZOH, (4-7)/(4-56)) the δ model is δx_k = (x_{k+1} − x_k)/T = A_δ x_k + B_δ u_k with

    A_δ = (e^{AT} − I)/T = A·Ψ,   B_δ = Ψ B,   Ψ = (1/T) ∫₀^T e^{Aη} dη,

and A_q = I + T A_δ, B_q = T B_δ. Ψ is taken from one block matrix exponential
expm([[A, I], [0, 0]]·T) = [[e^{AT}, T Ψ], [0, I]], so A_δ never suffers the (e^{AT} − I)/T
cancellation as T → 0 (A_δ → A).

δ-stability (every eigenvalue γ of A_δ inside |1 + Tγ| < 1) and its margin have one home,
:func:`lmi.certificate.delta_radius` / :func:`lmi.certificate.delta_margin`.

Sampling rule (:func:`check_sampling`, applied by every c2δ): with ε = 2⁻⁵² the float64
resolution, a δ-model is refused when

* T·‖A‖₂ < 2^:data:`RESOLUTION_BITS`·ε ≈ 1.5e-8 (T far below the plant's time scales): the
  per-sample update T·A_δx is then resolved with fewer than 26 of the 52 mantissa bits of x,
  the shift twin A_q = I + T A_δ is the identity to half precision and ρ(I + T A_err) prints as
  1.0000000000 — a "certified" design that does nothing (A = 0 is refused by the same rule);
* T·max|λ(A)| > :data:`EXP_LIMIT` = 700 (T far above them): e^{λT} of the fastest mode leaves
  the float64 range (e⁷⁰⁹ ≈ 1.8e308), so A_δ = (e^{AT} − I)/T is not representable.

Units: T in s; A_δ in 1/s; B_δ, E_δ, Bt_δ in (state unit)/(input unit)/s; C unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import expm

from sbw_design.errors import InputError

__all__ = [
    "DeltaModel",
    "ShiftModel",
    "ConditioningRow",
    "check_T",
    "check_sampling",
    "zoh_psi",
    "c2delta_arrays",
    "c2delta",
    "delta_to_q",
    "q_to_delta",
    "conditioning_report",
]


def check_T(T: Any, field: str = "T", what: str = "sampling period") -> float:
    """Validate a time in seconds (a sampling period by default): a finite number > 0.

    The one validator of sampling periods and durations; the libraries below take T as given.
    """
    if isinstance(T, bool):
        raise InputError(field, f"must be a number of seconds, got {T!r}")
    try:
        t = float(T)
    except (TypeError, ValueError):
        raise InputError(field, f"must be a number of seconds, got {T!r}") from None
    if not math.isfinite(t) or t <= 0:
        raise InputError(field, f"must be a finite {what} > 0 s, got {T!r}")
    return t


#: mantissa bits the per-sample update T·A_δx must keep (of float64's 52)
RESOLUTION_BITS = 26
#: largest T·max|λ(A)| (e^{λT} within float64)
EXP_LIMIT = 700.0


def check_sampling(A: Any, T: float, field: str = "T") -> float:
    """Refuse a T at which the δ-model of ``A`` is not numerically meaningful (module doc);
    returns T·‖A‖₂."""
    A = np.asarray(A, dtype=float)
    norm = float(np.linalg.norm(A, 2)) if A.size else 0.0
    floor = 2.0**RESOLUTION_BITS * np.finfo(float).eps
    if not T * norm >= floor:
        what = "A = 0: the plant has no dynamics" if norm == 0 else (
            f"T·‖A‖ = {T * norm:.3g} < {floor:.2g}: T is far below the plant's time scale "
            f"1/‖A‖ = {1 / norm:.3g} s, so x + T·δx keeps fewer than {RESOLUTION_BITS} of the "
            "52 float64 mantissa bits of the dynamics (the δ-model is numerically the identity)")
        raise InputError(field, f"T = {T:g} s refused: {what}")
    omega = float(np.max(np.abs(np.linalg.eigvals(A))))
    if T * omega > EXP_LIMIT:
        raise InputError(field, f"T = {T:g} s refused: T·max|λ(A)| = {T * omega:.3g} > "
                                f"{EXP_LIMIT:g}: T is far above the plant's time scale "
                                f"1/max|λ| = {1 / omega:.3g} s (e^(λT) overflows float64)")
    return T * norm


def zoh_psi(A: np.ndarray, T: float) -> np.ndarray:
    """Ψ = (1/T) ∫₀^T e^{Aη} dη from one block matrix exponential (no cancellation)."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = A * T
    M[:n, n:] = np.eye(n) * T
    return expm(M)[:n, n:] / T


def c2delta_arrays(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_δ, B_δ) of ẋ = A x + B u under ZOH at period T [s] (thesis §5.2)."""
    T = check_T(T)
    check_sampling(A, T)
    psi = zoh_psi(A, T)
    return np.asarray(A, float) @ psi, psi @ np.asarray(B, float)


@dataclass(frozen=True)
class _Sampled:
    """The matrices of a sampled model (A, B, C, E, Bt) at period T [s]."""

    T: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    Bt: np.ndarray


@dataclass(frozen=True)
class ShiftModel(_Sampled):
    """Shift-operator (q) model x_{k+1} = A x_k + B u_k + E f_k + Bt τ_k, y_k = C x_k."""

    def delta(self) -> DeltaModel:
        """The δ twin A_δ = (A_q − I)/T, B_δ = B_q/T (inverse of :meth:`DeltaModel.shift`)."""
        A, B = q_to_delta(self.A, self.B, self.T)
        return DeltaModel(self.T, A, B, self.C, self.E / self.T, self.Bt / self.T)


@dataclass(frozen=True)
class DeltaModel(_Sampled):
    """δ-operator model δx_k = A x_k + B u_k + E f_k + Bt τ_k, y_k = C x_k, period T [s]."""

    def shift(self) -> ShiftModel:
        """The q twin A_q = I + T A_δ, B_q = T B_δ (also E, Bt)."""
        A, B = delta_to_q(self.A, self.B, self.T)
        return ShiftModel(self.T, A, B, self.C, self.T * self.E, self.T * self.Bt)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able matrices (nested lists)."""
        return {"T": self.T, "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "E": self.E.tolist()}


def c2delta(plant: Any, T: float) -> DeltaModel:
    """ZOH δ-model of a :class:`~sbw_design.model.plant.Plant` (or anything with A, B, C[, E, Bt]).

    All input matrices (B, E, Bt) share the one block exponential: B_δ = Ψ B, E_δ = Ψ E,
    Bt_δ = Ψ Bt, A_δ = A Ψ.
    """
    T = check_T(T)
    A = np.asarray(plant.A, dtype=float)
    B = np.asarray(plant.B, dtype=float)
    E = np.asarray(getattr(plant, "E", B), dtype=float)
    Bt = np.asarray(getattr(plant, "Bt", np.zeros((A.shape[0], 1))), dtype=float)
    check_sampling(A, T)
    with np.errstate(over="ignore", invalid="ignore"):
        psi = zoh_psi(A, T)
    if not np.all(np.isfinite(psi)):
        raise InputError("T", f"T = {T:g} s: the matrix exponential e^(AT) is not finite")
    return DeltaModel(T, A @ psi, psi @ B, np.asarray(plant.C, float).copy(), psi @ E, psi @ Bt)


def delta_to_q(A_delta: np.ndarray, B_delta: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """A_q = I + T A_δ, B_q = T B_δ."""
    n = A_delta.shape[0]
    return np.eye(n) + T * A_delta, T * B_delta


def q_to_delta(A_q: np.ndarray, B_q: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """A_δ = (A_q − I)/T, B_δ = B_q/T."""
    n = A_q.shape[0]
    return (A_q - np.eye(n)) / T, B_q / T




@dataclass(frozen=True)
class ConditioningRow:
    """Coefficient statistics of the δ and q models at one T (the §5.2 motivation).

    ``q_dist_identity`` = max|A_q − I| (→ 0 like T: q coefficients crowd at 0 and 1);
    ``*_bits`` = log2(max|a| / min nonzero |a − a_ref|): the bits a fixed-point word spends
    before it resolves the informative part of the coefficients (a_ref = 1 on q's diagonal,
    0 elsewhere); ``*_cond`` = 2-norm condition numbers (inf when singular).
    """

    T: float
    delta_max_abs: float
    delta_min_nonzero_abs: float
    delta_bits: float
    q_max_abs: float
    q_dist_identity: float
    q_bits: float
    delta_cond: float
    q_cond: float


def _bits(values: np.ndarray, reference_scale: float) -> float:
    nz = np.abs(values[np.abs(values) > 0])
    if nz.size == 0:
        return 0.0
    return float(math.log2(reference_scale / nz.min()))


def conditioning_report(plant: Any, Ts: list[float] | tuple[float, ...]) -> list[ConditioningRow]:
    """δ vs q coefficient spread for each T in ``Ts`` (thesis §5.2)."""
    rows = []
    for T in Ts:
        d = c2delta(plant, T)
        q = d.shift()
        n = d.A.shape[0]
        dq = q.A - np.eye(n)
        rows.append(ConditioningRow(
            T=float(T),
            delta_max_abs=float(np.max(np.abs(d.A))),
            delta_min_nonzero_abs=float(np.min(np.abs(d.A[np.abs(d.A) > 0]))),
            delta_bits=_bits(d.A, float(np.max(np.abs(d.A)))),
            q_max_abs=float(np.max(np.abs(q.A))),
            q_dist_identity=float(np.max(np.abs(dq))),
            q_bits=_bits(dq, float(np.max(np.abs(q.A)))),
            delta_cond=float(np.linalg.cond(d.A)),
            q_cond=float(np.linalg.cond(q.A)),
        ))
    return rows
