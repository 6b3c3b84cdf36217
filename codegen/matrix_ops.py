"""Products and inverses of matrix-valued signals as program ops (Affine + Mul + Loop).

A program signal is a vector; an r×c matrix signal is stored **column-major**, entry (i, j) at
index i + j·r (``vec``).  With constant matrices only Affine is needed: vec(A X) =
(I ⊗ A) vec X, vec(X B) = (Bᵀ ⊗ I) vec X, vec(A X Bᵀ) = (B ⊗ A) vec X (:func:`kron_left`,
:func:`kron_right`, :func:`kron_both`).  A product of two signals (:func:`matmul_ops`) is

    a = S_A vec A,  b = S_B vec B      (Affine: constant selections, one row per (i, l, j))
    t = a ∘ b                          (Mul, elementwise)
    vec(A B) = Σ t                     (Affine: a constant 0/1 summation matrix)

:func:`spd_inverse_ops` inverts a symmetric positive definite k×k signal whose eigenvalues lie
in a declared range [λ_min, λ_max] by Newton–Schulz, X ← X (2I − A X) from X₀ = c I,
c = 2/(λ_min + λ_max).  E_j = I − A X_j obeys E_{j+1} = E_j² exactly (every X_j is a polynomial
in A, so it commutes with A), and ‖E₀‖₂ = max |1 − c λ| ≤ (ρ − 1)/(ρ + 1), ρ = λ_max/λ_min; the
iteration count is the scalar Newton one (:func:`codegen.newton.newton_iterations`), giving
‖I − A X‖₂ ≤ tol over the range.  Unlike the scalar reciprocal there is no clamp: a matrix
with an eigenvalue above 2/c = λ_min + λ_max makes the iteration diverge, so the declared range
must hold (the caller's obligation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .newton import newton_iterations
from .program import Affine, Loop, Mul

__all__ = ["MatrixInverse", "kron_both", "kron_left", "kron_right", "matmul_ops",
           "spd_inverse_ops", "sym_matrix", "transpose_matrix", "vec"]


def vec(M: np.ndarray) -> np.ndarray:
    """Column-major vector of a matrix (the signal layout of this module)."""
    return np.asarray(M, dtype=float).reshape(-1, order="F")


def kron_left(A: np.ndarray, cols: int) -> np.ndarray:
    """vec(A X) = kron_left(A, cols) @ vec X for X with ``cols`` columns."""
    return np.kron(np.eye(cols), A)


def kron_right(B: np.ndarray, rows: int) -> np.ndarray:
    """vec(X B) = kron_right(B, rows) @ vec X for X with ``rows`` rows."""
    return np.kron(np.asarray(B).T, np.eye(rows))


def kron_both(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """vec(A X Bᵀ) = kron_both(A, B) @ vec X."""
    return np.kron(B, A)


def transpose_matrix(r: int, c: int) -> np.ndarray:
    """vec(Xᵀ) = T @ vec X for an r×c X."""
    T = np.zeros((r * c, r * c))
    for i in range(r):
        for j in range(c):
            T[j + i * c, i + j * r] = 1.0
    return T


def sym_matrix(k: int) -> np.ndarray:
    """vec((X + Xᵀ)/2) = sym_matrix(k) @ vec X for a k×k X (the symmetric part)."""
    return 0.5 * (np.eye(k * k) + transpose_matrix(k, k))


def _index(i: int, j: int, rows: int, cols: int, trans: bool) -> int:
    """Storage index of entry (i, j) of X (or of Xᵀ when ``trans``; X is rows×cols)."""
    return j + i * rows if trans else i + j * rows


def matmul_ops(out: str, a: str, b: str, shape_a: tuple[int, int], shape_b: tuple[int, int],
               trans_a: bool = False, trans_b: bool = False, group: str = "",
               label: str = "") -> list[object]:
    """out = op(A) op(B) (module doc), op = transpose where ``trans_*``; ``shape_*`` are the
    stored shapes of A and B.  Temporaries ``{out}_a``, ``{out}_b``, ``{out}_t``."""
    ra, ca = shape_a[::-1] if trans_a else shape_a
    rb, cb = shape_b[::-1] if trans_b else shape_b
    if ca != rb:
        raise ValueError(f"matmul {out}: inner sizes {ca} and {rb} differ")
    rows = [(i, l, j) for j in range(cb) for i in range(ra) for l in range(ca)]
    Sa = np.zeros((len(rows), shape_a[0] * shape_a[1]))
    Sb = np.zeros((len(rows), shape_b[0] * shape_b[1]))
    Sum = np.zeros((ra * cb, len(rows)))
    for q, (i, l, j) in enumerate(rows):
        Sa[q, _index(i, l, shape_a[0], shape_a[1], trans_a)] = 1.0
        Sb[q, _index(l, j, shape_b[0], shape_b[1], trans_b)] = 1.0
        Sum[i + j * ra, q] = 1.0
    lab = label or f"{out} = {a}·{b}"
    return [Affine(f"{out}_a", ((Sa, a),), group=group, label=lab),
            Affine(f"{out}_b", ((Sb, b),), group=group, label=lab),
            Mul(f"{out}_t", f"{out}_a", f"{out}_b", group=group, label=lab),
            Affine(out, ((Sum, f"{out}_t"),), group=group, label=lab)]


@dataclass(frozen=True)
class MatrixInverse:
    """The ops computing ``out`` ≈ A⁻¹, the Newton–Schulz iteration count and the initial
    contraction bound ‖I − c A‖₂ ≤ e₀ = (ρ − 1)/(ρ + 1)."""

    ops: tuple[object, ...]
    iters: int
    e0: float


def spd_inverse_ops(out: str, a: str, k: int, lam_min: float, lam_max: float,
                    tol: float = 1e-12, group: str = "", label: str = "") -> MatrixInverse:
    """out ≈ A⁻¹ for a k×k SPD signal A with eigenvalues in [lam_min, lam_max] (module doc).
    For k = 1 this is the scalar Newton reciprocal without its clamp."""
    iters = newton_iterations(lam_min, lam_max, tol)
    c = 2.0 / (lam_min + lam_max)
    lab = label or f"{out} = {a}⁻¹ (Newton–Schulz, {iters} iterations)"
    ops: list[object] = [Affine(out, (), bias=vec(c * np.eye(k)), group=group, label=lab)]
    if iters:
        body = [*matmul_ops(f"{out}_e", a, out, (k, k), (k, k), group=group, label=lab),
                Affine(f"{out}_g", ((-np.eye(k * k), f"{out}_e"),), bias=vec(2.0 * np.eye(k)),
                       group=group, label=lab),
                *matmul_ops(out, out, f"{out}_g", (k, k), (k, k), group=group, label=lab)]
        ops.append(Loop(tuple(body), iters, group=group, label=lab))
    return MatrixInverse(tuple(ops), iters, (lam_max - lam_min) / (lam_max + lam_min))
