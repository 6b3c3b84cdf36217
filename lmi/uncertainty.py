"""Norm-bounded gain uncertainty of Theorem 5.3 (non-fragile observer / FTC law).

Theorem 5.3's own labelling (thesis (5-95) and every block of (5-96); (5-88)/(5-90) use another
numbering, see docs/errata.md):

    ΔK = E1 F1 M1,   E1 ∈ ℝ^{m×r1}, M1 ∈ ℝ^{r1×n}
    ΔL = E2 F2 M2,   E2 ∈ ℝ^{n×r2}, M2 ∈ ℝ^{r2×p}
    ΔH = E3 F3 M3,   E3 ∈ ℝ^{q×r3}, M3 ∈ ℝ^{r3×p}     with F_iᵀF_i ⪯ I.

The thesis gives no numbers for E_i, M_i. :meth:`Uncertainty.default` is this project's choice:
``E_i = σ_i·I`` and ``M_i = 1/√(rows·cols)`` times an all-ones matrix, so that
``‖ΔK‖₂, ‖ΔL‖₂, ‖ΔH‖₂ ≤ σ`` (spectral norm) with ``σ = 0.01`` for each gain (units of the gain).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

DEFAULT_SIGMA = 0.01


@dataclass(frozen=True)
class Uncertainty:
    """The six matrices (E1, M1, E2, M2, E3, M3), Theorem-5.3 labelling (see module doc)."""

    E1: np.ndarray
    M1: np.ndarray
    E2: np.ndarray
    M2: np.ndarray
    E3: np.ndarray
    M3: np.ndarray

    @staticmethod
    def default(n: int, m: int, p: int, sigma: float = DEFAULT_SIGMA) -> Uncertainty:
        """Project default: ``‖ΔK‖, ‖ΔL‖, ‖ΔH‖ ≤ sigma``; q = m (fault through B_δ)."""
        q = m

        def pair(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
            return sigma * np.eye(rows), np.ones((rows, cols)) / np.sqrt(rows * cols)

        E1, M1 = pair(m, n)
        E2, M2 = pair(n, p)
        E3, M3 = pair(q, p)
        return Uncertainty(E1, M1, E2, M2, E3, M3)

    @staticmethod
    def from_mapping(d: Mapping[str, object], n: int, m: int, p: int) -> Uncertainty:
        """Build from a mapping with keys E1, M1, E2, M2, E3, M3 (e.g. a plant TOML table).

        Raises ``ValueError`` naming the key on a missing key or a shape mismatch.
        """
        mats = {}
        for key in ("E1", "M1", "E2", "M2", "E3", "M3"):
            if key not in d:
                raise ValueError(f"uncertainty.{key}: missing")
            mats[key] = np.atleast_2d(np.asarray(d[key], dtype=float))
        u = Uncertainty(**mats)
        u.validate(n, m, p)
        return u

    def validate(self, n: int, m: int, p: int) -> None:
        """Check shapes against (n, m, p), q = m; raise ``ValueError`` naming the matrix."""
        q = m
        expect_rows = {"E1": m, "E2": n, "E3": q}
        expect_cols = {"M1": n, "M2": p, "M3": p}
        for i in (1, 2, 3):
            E, M = getattr(self, f"E{i}"), getattr(self, f"M{i}")
            if E.ndim != 2 or E.shape[0] != expect_rows[f"E{i}"]:
                raise ValueError(f"uncertainty.E{i}: shape {E.shape}, needs "
                                 f"{expect_rows[f'E{i}']} rows")
            if M.ndim != 2 or M.shape[1] != expect_cols[f"M{i}"]:
                raise ValueError(f"uncertainty.M{i}: shape {M.shape}, needs "
                                 f"{expect_cols[f'M{i}']} columns")
            if E.shape[1] != M.shape[0]:
                raise ValueError(f"uncertainty.E{i}/M{i}: inner sizes {E.shape[1]} != {M.shape[0]}")

    def to_dict(self) -> dict[str, list[list[float]]]:
        return {k: getattr(self, k).tolist() for k in ("E1", "M1", "E2", "M2", "E3", "M3")}

    def sample(self, rng: np.random.Generator, boundary: bool = False
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One draw (ΔK, ΔL, ΔH) with each F_i on the unit spectral-norm ball.

        ``boundary=True`` puts every F_i on the sphere ‖F_i‖₂ = 1 (where worst cases live for
        these affine perturbations); otherwise the radius is uniform in [0, 1].
        """
        out = []
        for i in (1, 2, 3):
            E, M = getattr(self, f"E{i}"), getattr(self, f"M{i}")
            G = rng.standard_normal((E.shape[1], M.shape[0]))
            nrm = np.linalg.norm(G, 2)
            r = 1.0 if boundary else float(rng.uniform())
            F = G * (r / nrm) if nrm > 0 else G
            out.append(E @ F @ M)
        return out[0], out[1], out[2]


def relative(K: np.ndarray, L: np.ndarray, H: np.ndarray, sigma: float = DEFAULT_SIGMA
             ) -> Uncertainty:
    """Multiplicative gain excursions relative to nominal gains (K, L, H), thesis (5-95) form:

        ΔK = σ·F1·K   (E1 = σI_m, M1 = K):   u = (I + σF1)K(x − x̂), a σ error of every input
        ΔL = σ·L·F2   (E2 = σL,  M2 = I_p),  ΔH = σ·H·F3 (E3 = σH, M3 = I_p): a σ error of
                                             every output channel of the innovation,

    so ‖ΔK‖ ≤ σ‖K‖ etc. and the perturbation follows the gain's own directions (an
    additive ball of radius σ‖L‖ would hit a stiff plant's small gain entries with the size of
    its largest). A gain with ‖G‖₂ < 1e-12 (a plant that needs none) gets the additive default
    pair of :meth:`Uncertainty.default` with σ, meant for unit-free coordinates
    (:mod:`lmi.scaling`), so no block is zero.
    """
    K, L, H = (np.atleast_2d(np.asarray(G, dtype=float)) for G in (K, L, H))
    m, n = K.shape
    p = L.shape[1]

    def tiny(G: np.ndarray) -> bool:
        return float(np.linalg.norm(G, 2)) < 1e-12

    d = Uncertainty.default(n, m, p, sigma)
    E1, M1 = (d.E1, d.M1) if tiny(K) else (sigma * np.eye(m), K)
    E2, M2 = (d.E2, d.M2) if tiny(L) else (sigma * L, np.eye(p))
    E3, M3 = (d.E3, d.M3) if tiny(H) else (sigma * H, np.eye(p))
    return Uncertainty(E1, M1, E2, M2, E3, M3)
