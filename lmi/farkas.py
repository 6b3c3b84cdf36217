"""Farkas-type certificates of LMI infeasibility, extracted from the solver and checked in numpy.

A problem handed to :func:`lmi.core.solve` is a list of conic constraints gⱼ(x) ∈ 𝒦ⱼ, each
gⱼ affine in the decision vector x ∈ ℝᴺ (every entry of every CVXPY variable)::

    PSD constraint  gⱼ(x) = Gⱼ₀ + Σᵢ xᵢ Gⱼᵢ ⪰ 0     (CVXPY ``A >> B``: g = A − B)
    inequality      gⱼ(x) = −(a − b) ≥ 0            (CVXPY ``a <= b``, elementwise)
    sign attribute  xᵢ ≥ 0                          (``nonneg=True`` variables)

Theorem of alternatives (weak form, all that is needed for a proof): if multipliers Zⱼ ⪰ 0
(resp. ≥ 0) give S(x) = Σⱼ ⟨Zⱼ, gⱼ(x)⟩ = c₀ + aᵀx with c₀ < 0, then every feasible x has
S(x) ≥ 0 (a sum of inner products of PSD matrices), hence aᵀx ≥ |c₀|.

The check (:func:`check_certificate`) never trusts the solver's numbers:

1. The affine maps Gⱼᵢ are re-evaluated from the CVXPY expressions at x = 0 and x = eᵢ
   (numeric evaluation of the expression tree, not the solver's compiled data).
2. The solver's duals are symmetrised and projected onto the PSD cone (eigenvalues < 0 set to
   0), then shifted by τI, τ = 64·k·ε_mach·‖Zⱼ‖₂ (k the size): by Weyl's inequality the
   rounding of the eigen-decomposition moves eigenvalues by less than τ, so Zⱼ ⪰ 0 holds for
   the matrix actually used, not only for its computed eigenvalues.
3. c₀ and a are recomputed with those Zⱼ. Entries of a that belong to nonneg variables and are
   ≤ 0 only strengthen the contradiction and are dropped; the rest, a⁺, is the residual.

Tolerance argument: any feasible x satisfies ‖a⁺‖₂‖x‖₂ ≥ a⁺ᵀx ≥ aᵀx ≥ |c₀|, so no feasible
point exists in the ball ‖x‖₂ < R = |c₀|/‖a⁺‖₂. The certificate is accepted as a proof when R
exceeds :data:`MIN_RADIUS` in the solver's unit-free coordinates (the repaired LMIs normalise
I ⪯ P ⪯ tI, so a solution, if one existed, has entries of order t and ‖L‖; 1e10 is far beyond
anything a design would use and far beyond the solver's own 1e3 box of the printed forms). A
solver's false "infeasible" cannot pass: a feasible x* gives R ≤ ‖x*‖₂.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

#: radius (unit-free solver coordinates) a checked certificate must exclude to count as a proof
MIN_RADIUS = 1e10


@dataclass(frozen=True)
class FarkasCertificate:
    """A numpy-checked dual certificate of infeasibility.

    ``c0`` < 0: Σⱼ⟨Zⱼ, gⱼ(0)⟩ with Σⱼ tr Zⱼ = 1; ``residual`` = ‖a⁺‖₂; ``radius`` R: no
    feasible point with ‖x‖₂ < R; ``proven``: R ≥ :data:`MIN_RADIUS` and c₀ < 0;
    ``min_eig``: smallest eigenvalue of the multipliers as returned by the solver (before the
    projection of step 2); ``n_vars``: N.
    """

    c0: float
    residual: float
    radius: float
    min_eig: float
    n_vars: int
    proven: bool

    def meaning(self) -> str:
        """One sentence saying what the certificate proves."""
        if not self.proven:
            return (f"the solver's infeasibility certificate does not check out in numpy (it only "
                    f"excludes solutions with |x| < {self.radius:.3g})")
        return (f"dual certificate checked in numpy: PSD multipliers Z with sum <Z, g(x)> = "
                f"{self.c0:.3g} + a'x, |a| = {self.residual:.2g}, so no point with |x| < "
                f"{self.radius:.3g} (unit-free solver coordinates) satisfies the LMIs")


def _constraint_maps(con: cp.Constraint) -> tuple[str, cp.Expression] | None:
    """(kind, g) with g ⪰ 0 ("psd") or g ≥ 0 ("ineq"); None for a cone not handled here."""
    if isinstance(con, cp.constraints.PSD):
        return "psd", con.expr
    if isinstance(con, cp.constraints.Inequality):
        return "ineq", -con.expr
    return None


def _basis(var: cp.Variable) -> list[np.ndarray]:
    """Unit directions of a variable (symmetric variables: E_ij + E_ji, i ≤ j)."""
    shape = var.shape if var.shape else ()
    out = []
    if var.attributes.get("symmetric"):
        n = shape[0]
        for i in range(n):
            for j in range(i, n):
                E = np.zeros(shape)
                E[i, j] = E[j, i] = 1.0
                out.append(E)
        return out
    size = int(np.prod(shape)) if shape else 1
    for k in range(size):
        e = np.zeros(size)
        e[k] = 1.0
        out.append(e.reshape(shape, order="F") if shape else np.asarray(1.0))
    return out


def _value(expr: cp.Expression) -> np.ndarray:
    return np.atleast_2d(np.asarray(expr.value, dtype=float))


def _psd_part(Z: np.ndarray) -> np.ndarray:
    Z = 0.5 * (Z + Z.T)
    w, V = np.linalg.eigh(Z)
    Zp = (V * np.maximum(w, 0.0)) @ V.T
    Zp = 0.5 * (Zp + Zp.T)
    tau = 64.0 * Z.shape[0] * np.finfo(float).eps * max(float(np.abs(w).max(initial=0.0)),
                                                       1e-300)
    return Zp + tau * np.eye(Z.shape[0])


def check_certificate(problem: cp.Problem) -> FarkasCertificate | None:
    """Check the duals CVXPY left on ``problem`` after an "infeasible" end (module docstring).

    Returns None when no certificate is available (no duals, or a cone other than PSD /
    linear inequality, e.g. the second-order cone of a norm bound).
    """
    terms = []
    for con in problem.constraints:
        m = _constraint_maps(con)
        if m is None or con.dual_value is None:
            return None
        terms.append((m[0], m[1], np.atleast_2d(np.asarray(con.dual_value, dtype=float))))
    mults, min_eig = [], np.inf
    for kind, _, Z in terms:
        if kind == "psd":
            min_eig = min(min_eig, float(np.linalg.eigvalsh(0.5 * (Z + Z.T)).min()))
            mults.append(_psd_part(Z))
        else:
            min_eig = min(min_eig, float(Z.min()))
            mults.append(np.maximum(Z, 0.0))
    total = sum(float(np.trace(Z)) if k == "psd" else float(Z.sum())
                for (k, _, _), Z in zip(terms, mults, strict=True))
    if not total > 0:
        return None
    mults = [Z / total for Z in mults]
    variables = problem.variables()
    saved = [v.value for v in variables]
    try:
        for v in variables:
            v.value = np.zeros(v.shape) if v.shape else 0.0
        c0 = sum(float(np.sum(Z * _value(g))) for (_, g, _), Z in zip(terms, mults, strict=True))
        a_pos = []
        for v in variables:
            nonneg = bool(v.attributes.get("nonneg"))
            for E in _basis(v):
                v.value = E
                ai = sum(float(np.sum(Z * _value(g)))
                         for (_, g, _), Z in zip(terms, mults, strict=True)) - c0
                a_pos.append(max(ai, 0.0) if nonneg else ai)
            v.value = np.zeros(v.shape) if v.shape else 0.0
    finally:
        for v, val in zip(variables, saved, strict=True):
            try:
                v.value = val
            except ValueError:  # pragma: no cover - a None value cannot always be restored
                pass
    a = np.asarray(a_pos)
    res = float(np.linalg.norm(a))
    radius = float("inf") if res == 0 else (abs(c0) / res if c0 < 0 else 0.0)
    return FarkasCertificate(c0=float(c0), residual=res, radius=radius, min_eig=float(min_eig),
                             n_vars=int(a.size), proven=bool(c0 < 0 and radius >= MIN_RADIUS))
