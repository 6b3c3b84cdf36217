"""The vector-γ ATSKF (§4.3.1; m inputs, p outputs, n states) as a controller program.

:func:`atskf_vector_program` writes one step of :mod:`sbw_design.control.ch4.atskf` (time
update with u(k−1), w(k−1), then the measurement update with y(k)) as :mod:`codegen.program`
ops, in the model's units.  Matrix signals are stored column-major (:mod:`codegen.matrix_ops`),
full (not only the unique entries).  States: x̄ (n), P̄ (n·n), σ (n·m), γ̂ (m), P_γ (m·m);
with ``hypothesis=True`` also the window ``hist`` (L·m, newest first) and the per-input alarms
``al`` (m).  Outputs by default γ̂ (``gamma``) and x̂ = x̄ + σ γ̂ (``xhat``, 4-27); with the
hypothesis also h (``h``, m), the per-input alarms (``alarms``) and their "any" (``alarm``).

Equations (thesis numbers; as atskf.py, rearranged without changing them):

* forgetting (4-17)/(4-18): with the eigenpairs (α_i, ρ_i) of P_γ(k|k) and α_i ≤ α_max,
  α_i/ς_i = α_min + (1 − α_min/α_max) α_i, so Σ_i (α_i/ς_i) ρ_i ρ_iᵀ = α_min I +
  (1 − α_min/α_max) P_γ(k|k) and P_γ(k+1|k) = that + Q_γ: **affine in P_γ, no
  eigen-decomposition**.  Validity (Loewner order): 0 ≤ P_γ ≤ α_max I implies
  α_min I ≤ α_min I + (1 − α_min/α_max) P_γ ≤ α_max I; the update P_γ(k+1|k+1) =
  P_γ(k+1|k) − K_γ H P_γ(k+1|k) ≤ P_γ(k+1|k).  With Q_γ = 0 the set {0 ≤ P_γ ≤ α_max I} is
  therefore invariant; with Q_γ ≠ 0 the prediction may reach α_max + λ_max(Q_γ), and the
  affine branch holds only while the update removes at least that excess (checked on the runs
  by the tests: atskf.py's ς < 1 in every direction at every sample).  The builder requires
  P_γ(0) ≤ α_max I.  No clamp (eigenvalues cannot be clamped with these ops);
* σ(k+1|k) = U P_γ P_γ(k+1|k)⁻¹ (4-24), U = A σ + B diag(u) (4-23);
* U P_γ Uᵀ − σ(k+1|k) P_γ(k+1|k) σ(k+1|k)ᵀ = U M Uᵀ, M = P_γ P_γ(k+1|k)⁻¹ (P_γ(k+1|k) − P_γ)
  and P_γ(k+1|k) − P_γ = α_min I − (α_min/α_max) P_γ + Q_γ as one Affine (no cancellation)
  (4-20);
* K_x = P̄ Cᵀ S̃⁻¹, S̃ = C P̄ Cᵀ + R (4-22); K_γ = P_γ Hᵀ S_γ⁻¹, S_γ = H P_γ Hᵀ + S̃, H = C σ
  (4-25), (4-14); γ̂ ← γ̂ + K_γ (r̃ − H γ̂) (4-13); P_γ ← P_γ − K_γ (H P_γ) (4-16);
  x̄ ← x̄ + K_x r̃, P̄ ← P̄ − K_x (P̄ Cᵀ)ᵀ (4-21); σ ← σ − K_x H (4-26);
* P̄(k+1|k), P̄, P_γ and S_γ keep their symmetric part ((X + Xᵀ)/2 folded into the Affine
  that forms them, as atskf.py's ``_sym``): without it the antisymmetric rounding error grew
  by ~2× per sample on the 3-state test run and the filter diverged after ~60 samples;
* h_i = (1/L) Σ_window γ̂_i²/P_γ,ii (4-43) with 1/P_γ,ii a scalar Newton reciprocal over
  [P_ii,min, α_max + λ_max(Q_γ)]; input i alarms when h_i ≥ ε (4-45), latched per input.

The three inverses (P_γ(k+1|k), m×m; S̃ and S_γ, p×p) are Newton–Schulz iterations
(:func:`codegen.matrix_ops.spd_inverse_ops`) over declared eigenvalue ranges: P_γ(k+1|k) ∈
[α_min + λ_min(Q_γ), α_max + λ_max(Q_γ)] exactly; S̃, S_γ ≥ λ_min(R) with upper bounds measured
by :func:`vector_reference_bounds` on a run of atskf.py (× margin).  Fixed point would need the
scaled coordinates of the scalar program where the covariances are far below 1 (sbw2's
R = 1e-8); they are not built here.  In the model's units c-fixed32 runs the 3-state test model
(R ~ 1e-6) with no overflow; c-fixed16 is refused (:func:`emit_vector_fixed_c`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from codegen.matrix_ops import (
    kron_both,
    kron_left,
    kron_right,
    matmul_ops,
    spd_inverse_ops,
    sym_matrix,
    vec,
)
from codegen.newton import reciprocal_ops
from codegen.program import Affine, Assign, Clamp, Input, Mul, Program, State, Step
from sbw_design.errors import InputError

from .atskf import ATSKFModel, ATSKFSettings, ATSKFState, atskf_predict, atskf_step, initial_state

__all__ = ["ATSKFVectorBounds", "atskf_vector_program", "emit_vector_fixed_c",
           "vector_reference_bounds"]

TOL = 1e-12


@dataclass(frozen=True)
class ATSKFVectorBounds:
    """Declared eigenvalue ranges [lo, hi] of S̃ and S_γ (lo = λ_min(R)) and the lower bound
    of the diagonal of P_γ(k|k) (for 1/P_γ,ii of (4-43))."""

    S: tuple[float, float]
    S_gamma: tuple[float, float]
    P_gamma_diag_min: float


def vector_reference_bounds(model: ATSKFModel, s: ATSKFSettings, ys: Sequence[Any],
                            us: Sequence[Any], ws: Sequence[Any] | None = None,
                            margin: float = 2.0) -> ATSKFVectorBounds:
    """[λ_min(R), margin · max λ_max] of S̃ and S_γ and min P_γ,ii / margin over a run of the
    reference filter (from its first update)."""
    R = s.matrices(model)["R"]
    lo = float(np.linalg.eigvalsh(R)[0])
    st = atskf_step(model, s, initial_state(model, s), ys[0])
    s_max, sg_max, pd_min = lo, lo, float(np.min(np.diag(st.P_gamma)))
    for k in range(1, len(ys)):
        w = None if ws is None else ws[k - 1]
        pr = atskf_predict(model, s, st, us[k - 1], w)
        S = model.C @ pr.P_bar @ model.C.T + R
        H = model.C @ pr.sigma
        s_max = max(s_max, float(np.linalg.eigvalsh(S)[-1]))
        sg_max = max(sg_max, float(np.linalg.eigvalsh(S + H @ pr.P_gamma @ H.T)[-1]))
        st = atskf_step(model, s, st, ys[k], us[k - 1], w)
        pd_min = min(pd_min, float(np.min(np.diag(st.P_gamma))))
    return ATSKFVectorBounds((lo, margin * s_max), (lo, margin * sg_max), pd_min / margin)


def _check(s: ATSKFSettings, st: ATSKFState) -> None:
    if not s.forgetting or not s.estimate_bias:
        raise InputError("settings", "the ATSKF program needs forgetting=True and "
                                     "estimate_bias=True (the affine branch of (4-18))")
    ev = np.linalg.eigvalsh(0.5 * (st.P_gamma + st.P_gamma.T))
    if ev[0] < 0.0 or ev[-1] > s.alpha_max:
        raise InputError("P_gamma0", f"eigenvalues of P_γ in [{ev[0]}, {ev[-1]}], not in "
                                     f"[0, α_max = {s.alpha_max}]: (4-18) would leave its "
                                     "affine branch")


def _time_update(model: ATSKFModel, s: ATSKFSettings, grp: str) -> tuple[list[Any], dict]:
    """(4-15)…(4-24): Pgp, iPgp, sgp, xp, Pbp."""
    A, B, n, m = model.A, model.B, model.n, model.m
    Qg = s.matrices(model)["Q_gamma"]
    Qx = s.matrices(model)["Q_x"]
    am, aM = s.alpha_min, s.alpha_max
    qe = np.linalg.eigvalsh(Qg)
    inv = spd_inverse_ops("iPgp", "Pgp", m, am + qe[0], aM + qe[-1], TOL, grp,
                          "P_γ(k+1|k)⁻¹")
    Im = np.eye(m * m)
    Eu = np.zeros((n * m, m))  # vec(B diag u) = Eu u
    for j in range(m):
        Eu[j * n:(j + 1) * n, j] = B[:, j]
    w_terms = ((model.Bw, "w"),) if model.Bw.shape[1] else ()
    ops = [Affine("Pgp", (((1.0 - am / aM) * Im, "Pg"),), bias=vec(am * np.eye(m) + Qg), group=grp,
                  label="(4-18) affine branch"),
           Affine("U", ((kron_left(A, m), "sg"), (Eu, "u")), group=grp, label="(4-23)"),
           *inv.ops,
           *matmul_ops("ratio", "Pg", "iPgp", (m, m), (m, m), group=grp),
           *matmul_ops("sgp", "U", "ratio", (n, m), (m, m), group=grp, label="(4-24)"),
           Affine("dU", ((np.eye(n * m), "U"), (-np.eye(n * m), "sgp")), group=grp),
           *matmul_ops("dUg", "dU", "g", (n, m), (m, 1), group=grp),
           Affine("xp", ((A, "xb"), (B, "u"), *w_terms, (np.eye(n), "dUg")), group=grp,
                  label="(4-19)"),
           Affine("gap", ((-am / aM * Im, "Pg"),), bias=vec(am * np.eye(m) + Qg), group=grp,
                  label="P_γ(k+1|k) − P_γ(k|k)"),
           *matmul_ops("Mg", "ratio", "gap", (m, m), (m, m), group=grp),
           *matmul_ops("UM", "U", "Mg", (n, m), (m, m), group=grp),
           *matmul_ops("UMU", "UM", "U", (n, m), (n, m), trans_b=True, group=grp),
           Affine("Pbp", ((sym_matrix(n) @ kron_both(A, A), "Pb"), (sym_matrix(n), "UMU")),
                  bias=vec(Qx),
                  group=grp, label="(4-20)")]
    return ops, {"iPgp_iters": inv.iters}


def _measurement_update(model: ATSKFModel, s: ATSKFSettings, b: ATSKFVectorBounds,
                        grp: str) -> tuple[list[Any], dict]:
    """(4-12)…(4-16), (4-21), (4-22), (4-25)…(4-27) with y(k)."""
    C, n, m, p = model.C, model.n, model.m, model.p
    R = s.matrices(model)["R"]
    iS = spd_inverse_ops("iS", "S", p, *b.S, TOL, grp, "S̃⁻¹")
    iSg = spd_inverse_ops("iSg", "Sg", p, *b.S_gamma, TOL, grp, "S_γ⁻¹")
    ops = [Affine("rt", ((np.eye(p), "y"), (-C, "xp")), group=grp, label="(4-21) r̃"),
           Affine("S", ((kron_both(C, C), "Pbp"),), bias=vec(R), group=grp, label="S̃"),
           Affine("PC", ((kron_right(C.T, n), "Pbp"),), group=grp, label="P̄ Cᵀ"),
           Affine("H", ((kron_left(C, m), "sgp"),), group=grp, label="(4-25)"),
           *iS.ops,
           *matmul_ops("Kx", "PC", "iS", (n, p), (p, p), group=grp, label="(4-22)"),
           *matmul_ops("HP", "H", "Pgp", (p, m), (m, m), group=grp),
           *matmul_ops("HPH", "HP", "H", (p, m), (p, m), trans_b=True, group=grp),
           Affine("Sg", ((sym_matrix(p), "HPH"), (sym_matrix(p), "S")), group=grp),
           *iSg.ops,
           *matmul_ops("Kg", "HP", "iSg", (p, m), (p, p), trans_a=True, group=grp,
                       label="(4-14)"),
           *matmul_ops("Hg", "H", "g", (p, m), (m, 1), group=grp),
           Affine("inn", ((np.eye(p), "rt"), (-np.eye(p), "Hg")), group=grp),
           *matmul_ops("dg", "Kg", "inn", (m, p), (p, 1), group=grp),
           Affine("g", ((np.eye(m), "g"), (np.eye(m), "dg")), group=grp, label="(4-13)"),
           *matmul_ops("KHP", "Kg", "HP", (m, p), (p, m), group=grp),
           Affine("Pg", ((sym_matrix(m), "Pgp"), (-sym_matrix(m), "KHP")), group=grp,
                  label="(4-16)"),
           *matmul_ops("Kxr", "Kx", "rt", (n, p), (p, 1), group=grp),
           Affine("xb", ((np.eye(n), "xp"), (np.eye(n), "Kxr")), group=grp, label="(4-21)"),
           *matmul_ops("KPC", "Kx", "PC", (n, p), (n, p), trans_b=True, group=grp),
           Affine("Pb", ((sym_matrix(n), "Pbp"), (-sym_matrix(n), "KPC")), group=grp,
                  label="(4-21)"),
           *matmul_ops("KxH", "Kx", "H", (n, p), (p, m), group=grp),
           Affine("sg", ((np.eye(n * m), "sgp"), (-np.eye(n * m), "KxH")), group=grp,
                  label="(4-26)"),
           *matmul_ops("sgg", "sg", "g", (n, m), (m, 1), group=grp),
           Affine("xhat", ((np.eye(n), "xb"), (np.eye(n), "sgg")), group=grp, label="(4-27)"),
           Assign("gamma", "g", group=grp, label="γ̂ (an output word, not the state's)")]
    return ops, {"iS_iters": iS.iters, "iSg_iters": iSg.iters}


def _hypothesis(model: ATSKFModel, s: ATSKFSettings, b: ATSKFVectorBounds,
                grp: str) -> tuple[list[Any], int]:
    """h_i (4-43), the decisions h_i ≥ ε (4-45) and the per-input latch; ``alarm`` = any."""
    m, L = model.m, int(s.window)
    qmax = float(np.linalg.eigvalsh(s.matrices(model)["Q_gamma"])[-1])
    rp = reciprocal_ops("iPd", "Pd", b.P_gamma_diag_min, s.alpha_max + qmax, TOL, size=m,
                        group=grp, label="1/P_γ,ii")
    diag = np.zeros((m, m * m))
    for i in range(m):
        diag[i, i + i * m] = 1.0
    if s.latch:
        latch = [Affine("al_sum", ((np.eye(m), "al"), (np.eye(m), "hit")), group=grp),
                 Clamp("al", "al_sum", 0.0, 1.0, group=grp, label="alarm latch")]
    else:
        latch = [Assign("al", "hit", group=grp)]
    ops = [Affine("Pd", ((diag, "Pg"),), group=grp, label="diag P_γ"),
           *rp.ops,
           Mul("g2", "g", "g", group=grp),
           Mul("stat", "g2", "iPd", group=grp, label="γ̂_i²/P_γ,ii"),
           Affine("hist", ((np.kron(np.eye(L, k=-1), np.eye(m)), "hist"),
                           (np.kron(np.eye(L, 1), np.eye(m)), "stat")), group=grp,
                  label="(4-43) window"),
           Affine("h", ((np.kron(np.full((1, L), 1.0 / L), np.eye(m)), "hist"),), group=grp,
                  label="(4-43)"),
           Step("hit", "h", s.threshold, group=grp, label="(4-45) h_i ≥ ε"),
           *latch,
           Assign("alarms", "al", group=grp, label="per-input alarms (output word)"),
           Affine("al_any", ((np.ones((1, m)), "al"),), group=grp),
           Clamp("alarm", "al_any", 0.0, 1.0, group=grp, label="any input alarmed")]
    return ops, rp.iters


def _states(st: ATSKFState, s: ATSKFSettings, hypothesis: bool) -> tuple[State, ...]:
    states = [State("xb", st.x_bar), State("Pb", vec(st.P_bar)), State("sg", vec(st.sigma)),
              State("g", st.gamma), State("Pg", vec(st.P_gamma))]
    if hypothesis:
        m, L = st.gamma.shape[0], int(s.window)
        hist = np.zeros((L, m))
        recent = [np.asarray(v, float) for v in st.stats[::-1]][:L]  # newest first
        if recent:
            hist[:len(recent)] = recent
        states += [State("hist", hist.reshape(-1)),
                   State("al", np.asarray(st.alarms, float).reshape(m), max_abs=1.0)]
    return tuple(states)


def atskf_vector_program(model: ATSKFModel, s: ATSKFSettings, bounds: ATSKFVectorBounds,
                         start: ATSKFState | None = None, *, hypothesis: bool = False,
                         y_max: float = 1.0, u_max: float = 5.0, w_max: float = 500.0,
                         outputs: Sequence[str] = ("gamma", "xhat"), group: str = "observer",
                         name: str = "atskf_vec") -> Program:
    """One vector-γ ATSKF step (module doc) as a Program; inputs y(k) (p), u(k−1) (m) and
    w(k−1) (if the model has B_w), states from ``start`` (default :func:`initial_state`).
    ``meta["iterations"]``: the Newton–Schulz (and Newton) iteration counts."""
    st = initial_state(model, s) if start is None else start
    _check(s, st)
    ins = [Input("y", model.p, y_max), Input("u", model.m, u_max)]
    if model.Bw.shape[1]:
        ins.append(Input("w", model.Bw.shape[1], w_max))
    tu, it1 = _time_update(model, s, group)
    mu, it2 = _measurement_update(model, s, bounds, group)
    ops, its = [*tu, *mu], {**it1, **it2}
    if hypothesis:
        hyp, k = _hypothesis(model, s, bounds, group)
        ops += hyp
        its["iPd_iters"] = k
    T = model.T if np.isfinite(model.T) and model.T > 0 else 1.0  # recorded only
    meta = {"filter": "ATSKF (4-9)…(4-27), vector γ", "iterations": its}
    ranges = {"hit": 1.0, "alarms": 1.0, "alarm": 1.0, "al_sum": 2.0} if hypothesis else {}
    return Program(tuple(ins), _states(st, s, hypothesis), tuple(ops), tuple(outputs), T,
                   "q", name, ranges=ranges, meta=meta)


def emit_vector_fixed_c(program: Program, ranges: Mapping[str, float], out_dir: str | Path,
                        target: str = "c-fixed32", **kw: Any) -> Path:
    """Fixed-point C of the vector program (:func:`codegen.fixed_c.emit_fixed_c`, keywords
    passed on); c-fixed16 is refused: unscaled, its 16-bit words overflow (870 overflows and
    γ̂ off by 0.21 on the 3-state test run)."""
    from codegen.fixed_c import emit_fixed_c

    if target != "c-fixed32":
        raise InputError("target", f"{target}: the vector-γ ATSKF program runs in the model's "
                                   "units, whose covariances overflow 16-bit words; use "
                                   "c-fixed32")
    return emit_fixed_c(program, None, ranges, out_dir, target, **kw)
