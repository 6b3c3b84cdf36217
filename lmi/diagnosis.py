"""Why a design is undecided: margins of the pairs the LMIs need, conditioning, pole placement.

Numbers reported (all dimensionless unless stated):

* **PBH margin** of a pair (A, B): min over the eigenvalues λ of A of
  σ_min([A − λI, B]) / ‖[A, B]‖₂ (Popov–Belevitch–Hautus test; 0 ⇔ an uncontrollable mode,
  and an upper bound of the relative distance to the nearest uncontrollable pair). The
  observability margin of (A, C) is that of (Aᵀ, Cᵀ). The repaired LMIs need the controller
  pair (A_δ, B_δ) controllable enough and the observer pair (A_o, C_o) observable enough;
  below :data:`LOSING_RANK` the pair is within round-off of losing rank.
* **cond(A)**: 2-norm condition number of A after diagonal balancing and the stiffness ratio
  max|λ| / min|λ≠0| (time scales the solver must resolve at once).
* **Pole placement** (:mod:`lmi.placement`): the decay [1/s] a placed loop reaches at the
  asked decay (≥ asked: a design exists, the LMI failure is numerical).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from lmi.placement import place

#: a PBH margin below this means the pair is within round-off of losing rank
LOSING_RANK = 1e-8


def pbh_margin(A: np.ndarray, B: np.ndarray) -> float:
    """min_λ σ_min([A − λI, B]) / ‖[A, B]‖₂ over the eigenvalues λ of A (see module doc)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    n = A.shape[0]
    scale = max(float(np.linalg.norm(np.hstack([A, B]), 2)), 1e-300)
    worst = np.inf
    for lam in np.linalg.eigvals(A):
        M = np.hstack([A - lam * np.eye(n), B.astype(complex)])
        worst = min(worst, float(np.linalg.svd(M, compute_uv=False)[-1]))
    return float(worst / scale)


def stiffness(A: np.ndarray) -> tuple[float, float]:
    """(cond₂ of the balanced A, max|λ|/min|λ ≠ 0|); inf for a singular A's condition."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    Ab, _ = scipy.linalg.matrix_balance(A, permute=False)
    cond = float(np.linalg.cond(Ab))
    mags = np.abs(np.linalg.eigvals(A))
    nz = mags[mags > 1e-12 * max(float(mags.max(initial=0.0)), 1e-300)]
    ratio = float(nz.max() / nz.min()) if nz.size else 1.0
    return cond, ratio


@dataclass(frozen=True)
class Diagnosis:
    """Margins and pole-placement reach of one design problem (see the module docstring).

    ``controllability``/``observability``: PBH margins (None when the theorem has no such
    pair); ``reach_controller``/``reach_observer``: decay [1/s] reached by pole placement at
    the asked ``decay`` (None: placement failed); ``cond``, ``stiffness``: of A_δ.
    """

    decay: float
    T: float
    controllability: float | None
    observability: float
    cond: float
    stiffness: float
    reach_controller: float | None
    reach_observer: float | None

    def losing_rank(self) -> list[str]:
        out = []
        if self.controllability is not None and self.controllability < LOSING_RANK:
            out.append("(A_δ, B_δ) is within round-off of losing controllability")
        if self.observability < LOSING_RANK:
            out.append("(A_o, C_o) is within round-off of losing observability")
        return out

    def advice(self) -> str:
        """What to try, from the numbers."""
        tips = self.losing_rank()
        reach = [r for r in (self.reach_controller, self.reach_observer) if r is not None]
        if tips:
            tips.append("the LMIs need a stabilisable, detectable pair: check the plant's "
                        "B and C (a state the inputs do not move, or the outputs do not see)")
        elif reach and min(reach) >= self.decay:
            tips.append(f"pole placement reaches the asked decay {self.decay:g} 1/s, so a "
                        "design exists: the LMI failure is numerical; try --solver scs, a "
                        f"smaller --decay (e.g. {0.5 * self.decay:g}), or rescale the plant")
        else:
            tips.append(f"pole placement does not reach the asked decay {self.decay:g} 1/s; "
                        "try a smaller --decay")
        return "; ".join(tips)

    def text(self) -> str:
        def f(x: float | None) -> str:
            return "n/a" if x is None else f"{x:.3g}"

        return (f"controllability margin {f(self.controllability)}, observability margin "
                f"{f(self.observability)} (PBH, relative), cond(A_δ) {self.cond:.3g}, "
                f"stiffness {self.stiffness:.3g}; decay asked {self.decay:g} 1/s, pole "
                f"placement reaches {f(self.reach_controller)} (controller) / "
                f"{f(self.reach_observer)} (observer) 1/s. Try: {self.advice()}")

    def to_dict(self) -> dict[str, float | None]:
        return dict(self.__dict__)


def diagnose(Ad: np.ndarray, Bd: np.ndarray | None, Ao: np.ndarray, Co: np.ndarray,
             T: float, decay: float) -> Diagnosis:
    """Diagnosis of a design with controller pair (A_δ, B_δ) (``Bd=None``: observer only,
    Theorem 5.1) and observer pair (A_o, C_o) at T [s] and decay α [1/s]."""
    ctrl = None if Bd is None else pbh_margin(Ad, Bd)
    obs = pbh_margin(np.asarray(Ao).T, np.asarray(Co).T)
    cond, stiff = stiffness(Ad)
    pc = None if Bd is None else place(Ad, Bd, T, decay, "dual")
    po = place(np.asarray(Ao).T, np.asarray(Co).T, T, decay, "primal")
    return Diagnosis(float(decay), float(T), ctrl, obs, cond, stiff,
                     None if pc is None else pc.decay_reached,
                     None if po is None else po.decay_reached)
