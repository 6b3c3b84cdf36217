"""The scalar-γ ATSKF (§4.3.1) as a controller program: Affine, Clamp, Mul and Newton loops.

:func:`atskf_program` writes one step of :mod:`sbw_design.control.ch4.atskf` (time update with
u(k−1), w(k−1), then the measurement update with y(k)) for m = p = 1 (one input, one output,
any n; the SbW has n = 2) as :mod:`codegen.program` ops, so the four back ends (float64, fixed
point, CasADi C, fixed-point C) run the filter.  States: x̄ (n), the n(n+1)/2 unique entries of
P̄ (row-major upper triangle: p11, p12, p22 for n = 2), σ (n), γ̂ and P_γ; outputs γ̂ and
x̂ = x̄ + σ γ̂ (4-27) as ``gamma`` and ``xhat`` (``outputs`` may name any other signal); with
``hypothesis=True`` also h (4-43) (``h``) and the alarm (``alarm``): the decision h ≥ ε (4-45)
is a :class:`~codegen.program.Step` and the latch al ← clamp(al + step, 0, 1).

Equations (thesis numbers; the same as atskf.py, rearranged where the division-free form needs
it, all algebraically identical):

* forgetting (4-17)/(4-18) for scalar γ: α = P_γ, ρ = 1 and, for 0 ≤ P_γ ≤ α_max,
  P_γ(k+1|k) = α_min + (1 − α_min/α_max) P_γ + Q_γ, an Affine.  The branch α > α_max (ς = 1)
  is never taken: P_γ(0) ≤ α_max is required, the prediction maps [0, α_max] into
  [α_min, α_max] and the update only shrinks P_γ.  The program clamps P_γ(k|k) to [0, α_max]
  first (the identity in exact arithmetic; in fixed point it keeps rounding inside the
  affine branch);
* σ(k+1|k) = U ρ_γ with ρ_γ = P_γ(k|k)/P_γ(k+1|k) (4-24), U = A σ + B u (4-23);
* U P_γ Uᵀ − σ(k+1|k) P_γ(k+1|k) σ(k+1|k)ᵀ = c U Uᵀ with c = ρ_γ (P_γ(k+1|k) − P_γ(k|k)) and
  P_γ(k+1|k) − P_γ(k|k) = α_min − (α_min/α_max) P_γ + Q_γ formed as one Affine (no
  cancellation) (4-20);
* K_x = P̄ Cᵀ/S̃, K_γ = P_γ H/S_γ, S_γ = H² P_γ + S̃ (4-22), (4-14), (4-25);
  P_γ⁺ = P_γ S̃/S_γ (4-16 in the form that is positive by construction);
  P̄⁺ = P̄ − (P̄Cᵀ)(P̄Cᵀ)ᵀ/S̃ (4-21), σ⁺ = σ − K_x H (4-26).

The three divisions are Newton reciprocals (:func:`codegen.newton.reciprocal_ops`) over the
declared divisor ranges: P_γ(k+1|k) ∈ [α_min + Q_γ, α_max + Q_γ] exactly, and S̃ ≥ R,
S_γ ≥ S̃ with upper bounds the caller declares (:func:`reference_bounds` measures them on a
run of the reference filter).

Scaled coordinates (``scale=True``, for fixed point: a Q format cannot have more fraction bits
than its word, so a signal far below 1 loses bits; P̄ spans 1e-9…1e-4 and P_γ 1e-3…1e-2 in the
§4.3 runs).  The program runs the same filter in x' = D x, P̄' = D P̄ D / c, σ' = D σ,
P_γ,n = P_γ/κ with c = R (so S̃' = S̃/c ≥ 1), κ = α_max + Q_γ (so P_γ,n ≤ 1) and
D_ii = √(c / max P̄_ii) (so P̄'_ii ≤ 1 on the reference run): a similarity transform of the
model (A' = D A D⁻¹, B' = D B, C' = C D⁻¹, Q_x' = D Q_x D / c), exact in real arithmetic since
the Kalman gains are invariant under it; γ̂ and x̂ = D⁻¹(x̄' + σ' γ̂) come out in model units.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from codegen.newton import reciprocal_ops
from codegen.program import Affine, Assign, Clamp, Input, Mul, Program, State, Step
from sbw_design.errors import InputError

from .atskf import ATSKFModel, ATSKFSettings, ATSKFState, atskf_predict, atskf_step, initial_state

__all__ = ["ATSKFBounds", "atskf_program", "reference_bounds", "unique_entries"]


def _pairs(n: int) -> list[tuple[int, int]]:
    return [(i, j) for i in range(n) for j in range(i, n)]


def unique_entries(P: np.ndarray) -> np.ndarray:
    """The n(n+1)/2 unique entries of a symmetric P (row-major upper triangle)."""
    return np.array([P[i, j] for i, j in _pairs(P.shape[0])])


def _sym_of(v: np.ndarray, n: int) -> np.ndarray:
    P = np.zeros((n, n))
    for (i, j), x in zip(_pairs(n), v, strict=True):
        P[i, j] = P[j, i] = x
    return P


def _linear_map(f: Any, n: int) -> np.ndarray:
    """The matrix of a linear map of P's unique entries (applied to every unit vector)."""
    k = n * (n + 1) // 2
    return np.column_stack([np.atleast_1d(f(_sym_of(np.eye(k)[j], n))) for j in range(k)])


@dataclass(frozen=True)
class ATSKFBounds:
    """From a reference run: declared ranges [lo, hi] of S̃ = C P̄ Cᵀ + R and
    S_γ = H² P_γ + S̃ (lo = R for both), and max_k P̄(k+1|k)_ii (the state scaling)."""

    S: tuple[float, float]
    S_gamma: tuple[float, float]
    P_diag: tuple[float, ...]


def reference_bounds(model: ATSKFModel, s: ATSKFSettings, ys: Sequence[Any],
                     us: Sequence[Any], ws: Sequence[Any] | None = None,
                     margin: float = 2.0) -> ATSKFBounds:
    """[R, margin · max] of S̃ and S_γ and max P̄_ii over a run of the reference filter."""
    R = float(s.matrices(model)["R"][0, 0])
    st = atskf_step(model, s, initial_state(model, s), ys[0])
    s_max = sg_max = R
    p_diag = np.diag(st.P_bar).copy()
    for k in range(1, len(ys)):
        w = None if ws is None else ws[k - 1]
        pr = atskf_predict(model, s, st, us[k - 1], w)
        S = float((model.C @ pr.P_bar @ model.C.T)[0, 0]) + R
        H = float((model.C @ pr.sigma)[0, 0])
        s_max, sg_max = max(s_max, S), max(sg_max, S + H * H * float(pr.P_gamma[0, 0]))
        p_diag = np.maximum(p_diag, np.diag(pr.P_bar))
        st = atskf_step(model, s, st, ys[k], us[k - 1], w)
    return ATSKFBounds((R, margin * s_max), (R, margin * sg_max), tuple(map(float, p_diag)))


@dataclass(frozen=True)
class _Scaled:
    """The program's coordinates (module doc): x' = D x, P̄' = D P̄ D / c, σ' = D σ,
    P_γ = κ P_γ,n; c = R, κ = α_max + Q_γ, D_ii = √(c / max P̄_ii) (D = I unscaled)."""

    c: float
    kappa: float
    D: np.ndarray
    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    C: np.ndarray
    Qx: np.ndarray
    Qg: float
    R: float

    @classmethod
    def of(cls, model: ATSKFModel, s: ATSKFSettings, b: ATSKFBounds, scale: bool) -> _Scaled:
        m = s.matrices(model)
        c = float(m["R"][0, 0]) if scale else 1.0
        Qg = float(m["Q_gamma"][0, 0])
        d = np.sqrt(c / np.asarray(b.P_diag)) if scale else np.ones(model.n)
        D, Di = np.diag(d), np.diag(1.0 / d)
        kappa = s.alpha_max + Qg if scale else 1.0
        return cls(c, kappa, D, D @ model.A @ Di, D @ model.B, D @ model.Bw, model.C @ Di,
                   D @ m["Q_x"] @ D / c, Qg, float(m["R"][0, 0]))


def _check(model: ATSKFModel, s: ATSKFSettings, st: ATSKFState) -> None:
    if model.m != 1 or model.p != 1:
        raise InputError("model", f"the ATSKF program is scalar-γ SISO (m = p = 1), got "
                                  f"m = {model.m}, p = {model.p}")
    if not s.forgetting or not s.estimate_bias:
        raise InputError("settings", "the ATSKF program needs forgetting=True and "
                                     "estimate_bias=True (the affine branch of (4-18))")
    if not 0.0 <= float(st.P_gamma[0, 0]) <= s.alpha_max:
        raise InputError("P_gamma0", f"P_γ = {float(st.P_gamma[0, 0])} outside [0, α_max = "
                                     f"{s.alpha_max}]: (4-18) would leave its affine branch")


def _states(st: ATSKFState, z: _Scaled) -> tuple[State, ...]:
    D = z.D
    return (State("xb", D @ st.x_bar), State("Pb", unique_entries(D @ st.P_bar @ D) / z.c),
            State("sg", D @ st.sigma[:, 0]), State("g", st.gamma),
            State("Pg", st.P_gamma[0, 0] / z.kappa))


def _outer(out: str, v: str, n: int, grp: str) -> list[Any]:
    """out = unique entries of v vᵀ: two selections of v and their product."""
    pr = _pairs(n)
    Si, Sj = (np.eye(n)[[p[k] for p in pr]] for k in (0, 1))
    return [Affine(f"{out}_i", ((Si, v),), group=grp), Affine(f"{out}_j", ((Sj, v),), group=grp),
            Mul(out, f"{out}_i", f"{out}_j", group=grp)]


def _time_update(z: _Scaled, s: ATSKFSettings, grp: str) -> tuple[list[Any], dict[str, float]]:
    """(4-15)…(4-24) in the scaled coordinates: Pgp (P_γ(k+1|k)/κ), sgp, xp, Pbp."""
    A, B, n = z.A, z.B, z.A.shape[0]
    am, aM, k = s.alpha_min, s.alpha_max, z.kappa
    rp = reciprocal_ops("iPgp", "Pgp", (am + z.Qg) / k, (aM + z.Qg) / k, 1e-12, group=grp,
                        label="1/P_γ(k+1|k)")
    MA = _linear_map(lambda P: unique_entries(A @ P @ A.T), n)
    w_terms = ((z.Bw, "w"),) if z.Bw.shape[1] else ()
    ops = [Clamp("Pgc", "Pg", 0.0, aM / k, group=grp, label="(4-18): P_γ in the affine branch"),
           Affine("Pgp", ((1.0 - am / aM, "Pgc"),), bias=(am + z.Qg) / k, group=grp,
                  label="(4-18)"),
           Affine("U", ((A, "sg"), (B, "u")), group=grp, label="(4-23)"),
           *rp.ops,
           Mul("ratio", "Pgc", "iPgp", group=grp),
           Mul("sgp", "U", "ratio", group=grp, label="(4-24)"),
           Affine("dU", ((np.eye(n), "U"), (-np.eye(n), "sgp")), group=grp),
           Mul("dUg", "dU", "g", group=grp),
           Affine("xp", ((A, "xb"), (B, "u"), *w_terms, (np.eye(n), "dUg")), group=grp,
                  label="(4-19)"),
           # (P_γ(k+1|k) − P_γ(k|k)) / c, one Affine of P_γ(k|k) (no cancellation)
           Affine("gap", ((-am / aM * k / z.c, "Pgc"),), bias=(am + z.Qg) / z.c, group=grp),
           Mul("cc", "ratio", "gap", group=grp),
           *_outer("UU", "U", n, grp),
           Mul("cUU", "UU", "cc", group=grp),
           Affine("Pbp", ((MA, "Pb"), (np.eye(MA.shape[0]), "cUU")),
                  bias=unique_entries(z.Qx), group=grp, label="(4-20)")]
    return ops, rp.ranges


def _measurement_update(z: _Scaled, b: ATSKFBounds, grp: str) -> tuple[list[Any], dict[str, float]]:
    """(4-12)…(4-16), (4-21), (4-22), (4-25)…(4-27) with y(k), scaled coordinates."""
    C, n, kc = z.C, z.A.shape[0], z.kappa / z.c
    qC = _linear_map(lambda P: C @ P @ C.T, n)
    MPC = _linear_map(lambda P: (P @ C.T)[:, 0], n)
    rs = reciprocal_ops("iS", "S", *(v / z.c for v in b.S), 1e-12, group=grp, label="1/S̃")
    rg = reciprocal_ops("iSg", "Sg", *(v / z.c for v in b.S_gamma), 1e-12, group=grp,
                        label="1/S_γ")
    k, Di = MPC.shape[1], np.linalg.inv(z.D)
    ops = [Affine("rt", ((1.0, "y"), (-C, "xp")), group=grp, label="(4-21) r̃"),
           Affine("S", ((qC, "Pbp"),), bias=z.R / z.c, group=grp, label="S̃"),
           Affine("PC", ((MPC, "Pbp"),), group=grp),
           Affine("H", ((C, "sgp"),), group=grp, label="(4-25)"),
           *rs.ops,
           Mul("Kx", "PC", "iS", group=grp, label="(4-22)"),
           Mul("HPn", "H", "Pgp", group=grp),
           Affine("HP", ((kc, "HPn"),), group=grp),
           Mul("HPH", "HP", "H", group=grp),
           Affine("Sg", ((1.0, "HPH"), (1.0, "S")), group=grp),
           *rg.ops,
           Mul("Kg", "HP", "iSg", group=grp, label="(4-14)"),
           Mul("Hg", "H", "g", group=grp),
           Affine("inn", ((1.0, "rt"), (-1.0, "Hg")), group=grp),
           Mul("dg", "Kg", "inn", group=grp),
           Affine("g", ((1.0, "g"), (1.0, "dg")), group=grp, label="(4-13)"),
           Mul("Sr", "S", "iSg", group=grp),
           Mul("Pg", "Pgp", "Sr", group=grp, label="(4-16)"),
           Mul("Kxr", "Kx", "rt", group=grp),
           Affine("xb", ((np.eye(n), "xp"), (np.eye(n), "Kxr")), group=grp, label="(4-21)"),
           *_outer("PP", "PC", n, grp),
           Mul("PPs", "PP", "iS", group=grp),
           Affine("Pb", ((np.eye(k), "Pbp"), (-np.eye(k), "PPs")), group=grp, label="(4-21)"),
           Mul("KxH", "Kx", "H", group=grp),
           Affine("sg", ((np.eye(n), "sgp"), (-np.eye(n), "KxH")), group=grp, label="(4-26)"),
           Mul("sgg", "sg", "g", group=grp),
           Affine("xhat", ((Di, "xb"), (Di, "sgg")), group=grp, label="(4-27)"),
           Assign("gamma", "g", group=grp, label="γ̂ (an output word, not the state's)")]
    return ops, {**rs.ranges, **rg.ranges}


def _hypothesis(z: _Scaled, s: ATSKFSettings, grp: str) -> list[Any]:
    """h(k) = (1/L) Σ_{j=k−L+1..k} γ̂(j|j)²/P_γ(j|j) (4-43): the statistic needs no new
    division, 1/P_γ(k|k) = (1/P_γ(k+1|k)) · S_γ/S̃ from the update's reciprocals (4-16); the
    window is a delay line of L states (newest first) shifted by one Affine.  The decision
    h ≥ ε (4-45) is a Step; latched (``s.latch``) al ← clamp(al + step, 0, 1), else al ← step
    (the state ``al``, 0 or 1), copied to the output word ``alarm``."""
    L = int(s.window)
    shift = np.eye(L, k=-1)
    if s.latch:
        latch = [Affine("al_sum", ((1.0, "al"), (1.0, "hit")), group=grp),
                 Clamp("al", "al_sum", 0.0, 1.0, group=grp, label="alarm latch")]
    else:
        latch = [Assign("al", "hit", group=grp)]
    return [Mul("g2", "g", "g", group=grp),
            Mul("SgS", "Sg", "iS", group=grp),
            Mul("iPg", "iPgp", "SgS", group=grp, label="κ/P_γ(k|k)"),
            Mul("stat", "g2", "iPg", group=grp),
            Affine("hist", ((shift, "hist"), (np.eye(L, 1) / z.kappa, "stat")), group=grp,
                   label="(4-43) window"),
            Affine("h", ((np.full((1, L), 1.0 / L), "hist"),), group=grp, label="(4-43)"),
            Step("hit", "h", s.threshold, group=grp, label="(4-45) h ≥ ε"),
            *latch,
            Assign("alarm", "al", group=grp, label="alarm (an output word, not the state's)")]


def atskf_program(model: ATSKFModel, s: ATSKFSettings, bounds: ATSKFBounds,
                  start: ATSKFState | None = None, *, hypothesis: bool = False,
                  scale: bool = True, y_max: float = 1.0,
                  u_max: float = 5.0, w_max: float = 500.0,
                  outputs: Sequence[str] = ("gamma", "xhat"), group: str = "observer",
                  name: str = "atskf") -> Program:
    """One ATSKF step (module doc) as a Program; inputs y(k), u(k−1) (and w(k−1) if the model
    has a known disturbance), states from ``start`` (default :func:`initial_state`: the program
    then time-updates before the first measurement, where atskf.py does not).  ``scale``: the
    scaled coordinates (``meta["scaling"]``: c, κ, D); False runs in the model's units.
    ``hypothesis``: also the windowed statistic h (4-43) (output ``h``; L = ``s.window``
    states ``hist``), the decision h ≥ ε (4-45) (``hit``) and the alarm (output ``alarm``,
    state ``al``, 0 or 1, latched if ``s.latch``), as atskf.py's ``h`` and ``alarm``."""
    st = initial_state(model, s) if start is None else start
    _check(model, s, st)
    z = _Scaled.of(model, s, bounds, scale)
    ins = [Input("y", 1, y_max), Input("u", 1, u_max)]
    if model.Bw.shape[1]:
        ins.append(Input("w", model.Bw.shape[1], w_max))
    tu, r1 = _time_update(z, s, group)
    mu, r2 = _measurement_update(z, bounds, group)
    T = model.T if np.isfinite(model.T) and model.T > 0 else 1.0  # recorded only
    meta = {"filter": "ATSKF (4-9)…(4-27), scalar γ",
            "scaling": {"c": z.c, "kappa": z.kappa, "D": np.diag(z.D).tolist()}}
    states, hyp = _states(st, z), []
    if hypothesis:
        L = int(s.window)
        hist = np.zeros(L)
        recent = [float(v[0]) for v in st.stats[::-1]][:L]  # newest first
        hist[:len(recent)] = recent
        states = (*states, State("hist", hist),
                  State("al", np.array([1.0 if st.alarm else 0.0]), max_abs=1.0))
        hyp = _hypothesis(z, s, group)
        r2 = {**r2, "hit": 1.0, "alarm": 1.0, **({"al_sum": 2.0} if s.latch else {})}
    return Program(tuple(ins), states, (*tu, *mu, *hyp), tuple(outputs), T, "q", name,
                   ranges={**r1, **r2}, meta=meta)
