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
   Before that, the multipliers are refined: a least-squares correction in the range of the
   adjoint map drives a to 0, followed by the cone projection again (three rounds).
3. c₀ and a are recomputed with the final, cone-projected Zⱼ (no normalisation after it).
   Entries of a that belong to nonneg variables and are ≤ 0 only strengthen the
   contradiction and are dropped; the rest, a⁺, is the residual.

Tolerance argument: any feasible x satisfies ‖a⁺‖₂‖x‖₂ ≥ a⁺ᵀx ≥ aᵀx ≥ |c₀|, so no feasible
point exists in the ball ‖x‖₂ < R = |c₀|/‖a⁺‖₂. The certificate is accepted as a proof when R
exceeds :data:`MIN_RADIUS` = 1e12 in the solver's unit-free, time-normalised coordinates. The
repaired LMIs normalise λ_min(P) ≥ 1 and t ≥ λ_max(P), so a solution outside the ball needs
cond(P) or the gain's size ≳ 1e12/√N there: a point whose LMI margins a float64 re-check could
not resolve (round-off ~1e-16·cond) and no implementable gain. The radius is stated in the
message: it is the whole tolerance argument. A solver's false "infeasible" cannot pass with a
moderate solution: a feasible x* gives R ≤ ‖x*‖₂ (measured: a stiff actuator's false claim
gives R ≈ 5e10, a truly unobservable unstable mode R ≈ 1e13). The caller also retries in other
coordinates (:func:`lmi.synthesis.with_placement_fallback`); a solution found there wins.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

#: radius (unit-free solver coordinates) a checked certificate must exclude to count as a proof
MIN_RADIUS = 1e12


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
                f"{self.radius:.3g} (unit-free solver coordinates, lambda_min(P) = 1) satisfies "
                "the LMIs: any design would need gains or cond(P) beyond float64 resolution")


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


def _maps(problem: cp.Problem, terms) -> tuple[list[np.ndarray], list[list[np.ndarray]],
                                                list[bool]]:
    """G_j0 and G_ji (re-evaluated from the expressions) and which x_i are nonneg."""
    variables = problem.variables()
    saved = [v.value for v in variables]
    G0: list[np.ndarray] = []
    Gi: list[list[np.ndarray]] = []
    nonneg: list[bool] = []
    try:
        for v in variables:
            v.value = np.zeros(v.shape) if v.shape else 0.0
        G0 = [_value(g) for _, g, _ in terms]
        for v in variables:
            for E in _basis(v):
                v.value = E
                Gi.append([_value(g) - g0 for (_, g, _), g0 in zip(terms, G0, strict=True)])
                nonneg.append(bool(v.attributes.get("nonneg")))
            v.value = np.zeros(v.shape) if v.shape else 0.0
    finally:
        for v, val in zip(variables, saved, strict=True):
            try:
                v.value = val
            except ValueError:  # pragma: no cover - a None value cannot always be restored
                pass
    return G0, Gi, nonneg


def _cone(kinds, mults):
    """Projection onto the cones (+τI for PSD blocks, see the module docstring)."""
    return [_psd_part(Z) if k == "psd" else np.maximum(Z, 0.0) for k, Z in zip(kinds, mults,
                                                                             strict=True)]


def _residual(mults, Gi, nonneg) -> np.ndarray:
    a = np.array([sum(float(np.sum(Z * G)) for Z, G in zip(mults, gs, strict=True))
                  for gs in Gi])
    return np.where(np.asarray(nonneg, dtype=bool), np.maximum(a, 0.0), a) if a.size else a


def _refine(mults, kinds, Gi, nonneg, steps: int = 3):
    """Least-squares correction of the multipliers onto {a = 0} (range of the adjoint), then
    back onto the cones; repeated ``steps`` times (each step shrinks the residual)."""
    if not Gi:
        return mults
    for _ in range(steps):
        a = _residual(mults, Gi, nonneg)
        if not np.any(a):
            break
        gram = np.array([[sum(float(np.sum(Gp * Gq)) for Gp, Gq in zip(gi, gj, strict=True))
                          for gj in Gi] for gi in Gi])
        y = np.linalg.lstsq(gram, -a, rcond=None)[0]
        new = []
        for j, Z in enumerate(mults):
            dZ = sum(yi * gs[j] for yi, gs in zip(y, Gi, strict=True))
            dZ = 0.5 * (dZ + dZ.T) if kinds[j] == "psd" else dZ
            new.append(Z + dZ)
        mults = _cone(kinds, new)
    return mults


def check_certificate(problem: cp.Problem) -> FarkasCertificate | None:
    """Check the duals CVXPY left on ``problem`` after an "infeasible" end (module docstring).

    The multipliers are first refined in numpy (:func:`_refine`: least-squares projection onto
    the equations a = 0, then back onto the cones); only the refined, cone-projected
    multipliers enter the argument. Returns None when no certificate is available (no duals,
    or a cone other than PSD / linear inequality, e.g. the second-order cone of a norm bound).
    """
    terms = []
    for con in problem.constraints:
        m = _constraint_maps(con)
        if m is None or con.dual_value is None:
            return None
        terms.append((m[0], m[1], np.atleast_2d(np.asarray(con.dual_value, dtype=float))))
    kinds = [k for k, _, _ in terms]
    min_eig = min(float(np.linalg.eigvalsh(0.5 * (Z + Z.T)).min()) if k == "psd"
                  else float(Z.min()) for k, _, Z in terms)
    mults = _cone(kinds, [Z for _, _, Z in terms])
    total = sum(float(np.trace(Z)) if k == "psd" else float(Z.sum())
                for k, Z in zip(kinds, mults, strict=True))
    if not total > 0:
        return None
    mults = [Z / total for Z in mults]
    G0, Gi, nonneg = _maps(problem, terms)
    mults = _refine(mults, kinds, Gi, nonneg)
    c0 = sum(float(np.sum(Z * g0)) for Z, g0 in zip(mults, G0, strict=True))
    a = _residual(mults, Gi, nonneg)
    res = float(np.linalg.norm(a))
    radius = float("inf") if res == 0 and c0 < 0 else (abs(c0) / res if c0 < 0 else 0.0)
    return FarkasCertificate(c0=float(c0), residual=res, radius=radius, min_eig=float(min_eig),
                             n_vars=int(a.size), proven=bool(c0 < 0 and radius >= MIN_RADIUS))
