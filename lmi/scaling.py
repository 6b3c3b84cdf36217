"""Unit-free coordinates of a plant: diagonal state, input, output and fault scalings.

A user's units act on a plant ẋ = Ax + Bu + Ef, y = Cx by diagonal changes of variables
x' = Sₓx, u' = Sᵤu, y' = S_y y, f' = S_f f::

    A' = SₓASₓ⁻¹,  B' = SₓBSᵤ⁻¹,  C' = S_yCSₓ⁻¹,  E' = SₓES_f⁻¹.

:func:`unit_free` picks scalings D = (Dₓ, Dᵤ, D_y, D_f) (dimensionless ratios, powers of e) that
make every nonzero off-diagonal entry of A, and every nonzero entry of B, C, E, as close to
1 as possible in log scale (least squares in log|entry|, minimum-norm solution). The log
residual of an entry is log|wₑ| + (ξᵢ − ξⱼ), with ξ = log of the diagonal scalings; under the
user's scalings log|wₑ| changes by exactly the difference σᵢ − σⱼ of theirs, and the
minimum-norm least-squares solution shifts by the projection of −σ onto the range of the
incidence matrix, so the scaled plant D·(plant) is the same for every choice of units (up to
round-off; the test suite checks 1e-6 relative on the closed-loop eigenvalues). The design
is made for the scaled plant and mapped back (:meth:`Scaling.gain_back`): a gain from
signal b to signal a (a = G b) is G = Dₐ⁻¹ G̃ D_b.

For Theorems 5.2/5.3 the fault enters through B (f in input units): ``fault_is_input=True``
ties D_f to Dᵤ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Scaling:
    """Diagonal scalings (1-D arrays, positive): x̃ = dx·x, ũ = du·u, ỹ = dy·y, f̃ = df·f."""

    dx: np.ndarray
    du: np.ndarray
    dy: np.ndarray
    df: np.ndarray

    def plant(self, A, B, C, E) -> tuple[np.ndarray, ...]:
        """(Ã, B̃, C̃, Ẽ) = (DₓADₓ⁻¹, DₓBDᵤ⁻¹, D_yCDₓ⁻¹, DₓED_f⁻¹)."""
        dx, du, dy, df = self.dx, self.du, self.dy, self.df
        return (dx[:, None] * A / dx[None, :], dx[:, None] * B / du[None, :],
                dy[:, None] * C / dx[None, :], dx[:, None] * E / df[None, :])

    def gain_back(self, G: np.ndarray, to: str, frm: str) -> np.ndarray:
        """A gain a = G̃ b of the scaled plant in the user's units: G = Dₐ⁻¹ G̃ D_b.

        ``to`` / ``frm`` name the signals: "x", "u", "y" or "f".
        """
        d = {"x": self.dx, "u": self.du, "y": self.dy, "f": self.df}
        return np.atleast_2d(G) / d[to][:, None] * d[frm][None, :]

    def gain_to(self, G: np.ndarray, to: str, frm: str) -> np.ndarray:
        """The inverse of :meth:`gain_back`: G̃ = Dₐ G D_b⁻¹."""
        d = {"x": self.dx, "u": self.du, "y": self.dy, "f": self.df}
        return np.atleast_2d(G) * d[to][:, None] / d[frm][None, :]

    def primal_back(self, P: np.ndarray, blocks: str) -> np.ndarray:
        """A primal Lyapunov matrix (V = ẽᵀP̃ẽ) on the stacked signals ``blocks`` (e.g. "xf"):
        P = D P̃ D with D = diag of the blocks' scalings."""
        d = np.concatenate([{"x": self.dx, "u": self.du, "y": self.dy, "f": self.df}[b]
                            for b in blocks])
        return d[:, None] * P * d[None, :]

    def dual_back(self, X: np.ndarray) -> np.ndarray:
        """A dual state Lyapunov matrix (X = P⁻¹): X = Dₓ⁻¹ X̃ Dₓ⁻¹."""
        return X / self.dx[:, None] / self.dx[None, :]

    def to_dict(self) -> dict[str, list[float]]:
        return {k: np.asarray(getattr(self, k)).tolist() for k in ("dx", "du", "dy", "df")}


def identity(n: int, m: int, p: int, q: int) -> Scaling:
    """No scaling."""
    return Scaling(np.ones(n), np.ones(m), np.ones(p), np.ones(q))


def _edges(M: np.ndarray, rows: np.ndarray, cols: np.ndarray, skip_diag: bool
           ) -> list[tuple[int, int, float]]:
    out = []
    for i, j in zip(*np.nonzero(M), strict=True):
        if skip_diag and i == j:
            continue
        out.append((int(rows[i]), int(cols[j]), float(np.log(abs(M[i, j])))))
    return out


def unit_free(A, B, C, E, *, fault_is_input: bool = False) -> Scaling:
    """Scalings of the module docstring for a plant (A n×n, B n×m, C p×n, E n×q)."""
    A, B, C, E = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C, E))
    n, m, p, q = A.shape[0], B.shape[1], C.shape[0], E.shape[1]
    ix = np.arange(n)
    iu = n + np.arange(m)
    iy = n + m + np.arange(p)
    i_f = iu if fault_is_input else n + m + p + np.arange(q)
    N = n + m + p + (0 if fault_is_input else q)
    edges = (_edges(A, ix, ix, True) + _edges(B, ix, iu, False) + _edges(C, iy, ix, False)
             + ([] if fault_is_input else _edges(E, ix, i_f, False)))
    if not edges:
        return identity(n, m, p, q)
    G = np.zeros((len(edges), N))
    w = np.zeros(len(edges))
    for k, (i, j, lw) in enumerate(edges):
        G[k, i] += 1.0
        G[k, j] -= 1.0
        w[k] = lw
    # residual log|w| + ξᵢ − ξⱼ → min over ξ (minimum norm)
    xi = -np.linalg.lstsq(G, w, rcond=None)[0]
    d = np.exp(xi)
    return Scaling(d[ix], d[iu], d[iy], d[i_f])


#: the plant-aware decay target is min(TARGET_PER_T / T, TARGET_PER_OMEGA · ω)
TARGET_PER_T = 0.5
TARGET_PER_OMEGA = 10.0


def time_scale(A, B, C, E, *, fault_is_input: bool = False) -> float:
    """ω [1/s]: spectral norm of the unit-free A (≥ the fastest mode magnitude max|λ(A)|, and
    > 0 for a chain of integrators); independent of the plant's units."""
    s = unit_free(A, B, C, E, fault_is_input=fault_is_input)
    At = s.plant(*(np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C, E)))[0]
    lam = float(np.max(np.abs(np.linalg.eigvals(At)), initial=0.0))
    return float(max(np.linalg.norm(At, 2), lam, 1e-9))


def decay_target(A, B, C, E, T: float, *, fault_is_input: bool = False) -> float:
    """Largest decay α [1/s] the plant-aware default asks for: min(0.5/T, 10·ω) (the decay
    search never goes above it; 0.5/T keeps αT ≤ 0.5, 10·ω ties it to the plant's own time
    scale, :func:`time_scale`)."""
    return float(min(TARGET_PER_T / T,
                     TARGET_PER_OMEGA * time_scale(A, B, C, E, fault_is_input=fault_is_input)))
