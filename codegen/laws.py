"""Rewrites of a controller program's QP op into closed-form laws (the word-length study's
realisations of the MPC move; thesis (5-36)/(5-69)).

* :func:`unconstrained_law`: the unconstrained optimum's first move plus saturation.
* :func:`prediction_law`: the same move evaluated the thesis's way, through the free response
  W p (δ-derivatives (5-19)/(5-44) in δ form, output samples in q form), plus saturation.

Both leave every other op untouched and are exact in real arithmetic when no QP constraint is
active; in fixed point they differ in the ranges of their intermediate signals.  With m inputs
and p outputs the move, the clamps (per-input limits) and u_prev have m entries and the free
response stacks p outputs per sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from mpc_qp.condensed import CondensedQP, binomial_matrix

from .exceptions import ProgramError
from .program import Affine, Clamp, Program, QPSolve

__all__ = ["unconstrained_law", "prediction_matrices", "prediction_law"]


def _uprev(qp: CondensedQP) -> np.ndarray:
    """(m, np) selection of u_prev in p."""
    sl = qp.slice_of("u_prev")
    e = np.zeros((qp.m, qp.np_))
    e[:, sl] = np.eye(qp.m)
    return e


def _limits(qp: CondensedQP) -> tuple[np.ndarray, ...]:
    """(u_min, u_max, du_min, du_max) as (m,1) columns."""
    return tuple(qp.settings.vector(k, qp.m).reshape(-1, 1)
                 for k in ("u_min", "u_max", "du_min", "du_max"))


def _split_terms(M: np.ndarray, p_terms: Sequence[tuple[np.ndarray, str]] | None, p: str
                 ) -> tuple[tuple[np.ndarray, str], ...]:
    """M·p as terms on p itself, or (``p_terms`` = the Affine building p) on p's sources."""
    if p_terms is None:
        return ((M, p),)
    out = tuple((M @ P, n) for P, n in p_terms if np.any(M @ P != 0.0))
    return out or ((M @ p_terms[0][0], p_terms[0][1]),)


def unconstrained_law(program: Program, split_p: bool = False) -> Program:
    """``program`` with every QPSolve replaced by the unconstrained optimum's first move plus
    saturation (thesis (5-36)/(5-69) with no active constraint)::

        u1 = clamp(Ku_p p, u_min, u_max);  d = clamp(u1 − u_prev, du_min, du_max);
        u = u_prev + d

    Ku_p = u_z(−H⁻¹F) + u_p from :func:`mpc_qp.solvers.embedded_matrices` (identical to the
    embedded method's move when its multipliers are 0). ``split_p``: apply Ku_p to the sources
    of p (x̂ or x_nom, u_prev, r, f̂, τ_a, each with its own Q format in fixed point) instead of
    the packed vector p, whose single format is set by its largest entry (τ_a in N·m); the op
    building p is dropped when nothing else reads it. Same function in exact arithmetic.
    """
    from mpc_qp.solvers import embedded_matrices

    if not any(isinstance(op, QPSolve) for op in program.ops):
        return program
    builders = {op.out: op for op in program.ops if isinstance(op, Affine)}
    readers: dict[str, int] = {}
    for f in program.flat():
        for n in f.op.reads:
            readers[n] = readers.get(n, 0) + 1
    ops: list[Any] = []
    drop: set[str] = set()
    for k, op in enumerate(program.ops):
        if not isinstance(op, QPSolve):
            ops.append(op)
            continue
        d = embedded_matrices(op.qp, 1)
        Ku = np.asarray(d.Ku_p, dtype=float).reshape(op.qp.m, -1)
        e = _uprev(op.qp)
        eye1 = np.eye(op.qp.m)
        u_lo, u_hi, du_lo, du_hi = _limits(op.qp)
        src = None
        if split_p and op.p in builders and builders[op.p].bias is None:
            src = builders[op.p].terms
            if readers.get(op.p, 0) == 1:  # only the QP reads p
                drop.add(op.p)
        u1, dd, g = f"qp{k}_u1", f"qp{k}_d", op.group
        ops += [Affine(u1, _split_terms(Ku, src, op.p), group=g,
                       label="mpc: u = Ku_p p (unconstrained)"),
                Clamp(u1, u1, u_lo, u_hi, group=g, label="mpc: u in [u_min, u_max]"),
                Affine(dd, ((eye1, u1), *_split_terms(-e, src, op.p)), group=g,
                       label="mpc: du = u − u_prev"),
                Clamp(dd, dd, du_lo, du_hi, group=g, label="mpc: du in [du_min, du_max]"),
                Affine(op.out, (*_split_terms(e, src, op.p), (eye1, dd)), group=g,
                       label="mpc: u = u_prev + du")]
    ops = [op for op in ops if not (isinstance(op, Affine) and op.out in drop)]
    return replace(program, ops=tuple(ops),
                   meta={**program.meta, "qp_law": "unconstrained", "split_p": split_p})


def prediction_matrices(qp: CondensedQP, A: np.ndarray, C: np.ndarray, columns: dict[str, Any],
                        operator: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(W_op, K_op, K_e) with u_unc = K_op (W_op p) + K_e p = Ku_p p (first unconstrained move).

    Sample domain: y − r = G_u U + C_c p, J = ‖G_u U + C_c p‖² +
    λ‖D U + E_e p‖², so u = −e₀ᵀ H_s⁻¹ (G_uᵀ C_c p + λ Dᵀ E_e p), H_s = G_uᵀG_u + λDᵀD, and
    K_s = −e₀ᵀ H_s⁻¹ G_uᵀ acts on the free response. ``q``: W_q = C_c (output samples
    y(t_{k+j}) − r, entries C A_q^j = O(1)), K_q = K_s. ``delta``: the thesis's δ-derivative
    free response w = [δ⁰(y − r); δ¹y; …; δ^{Ny}y] (5-19)/(5-44): rows C A_δ^j for x̂,
    [0; C E_δ; C A_δ E_δ; …] for f̂ (and B_t for τ_a), −e₀ for r, built from powers of A_δ
    (entries up to ‖A_δ‖^{Ny}), and K_δ = K_s Γ_{Ny} (binomial, entries C(j,i) T^i), since
    samples = Γ_{Ny} · δ-derivatives (5-46). ``A``, ``C``: the δ-model's A_δ, C;
    ``columns``: input matrix of each further p entry by layout name (e.g. ``{"f_hat": E_δ,
    "tau_a": B_t,δ}``); T is the QP's.
    """
    pr = qp.pred
    if pr is None:
        raise ProgramError("the QP carries no sample prediction (prediction law n/a)")
    Gu, Cc, Ee, D, lam = pr.Gu, pr.Cc, pr.Ee, pr.D, qp.lam
    Hs = Gu.T @ Gu + lam * D.T @ D
    m, po = qp.m, qp.n_out
    e0 = np.zeros((m, Hs.shape[0]))
    e0[:, :m] = np.eye(m)
    Ks = -e0 @ np.linalg.solve(Hs, Gu.T)
    Ke = -e0 @ np.linalg.solve(Hs, lam * D.T @ Ee)
    if operator == "q":
        return np.array(Cc, dtype=float), Ks, Ke
    Ny = qp.Ny
    Ad, Cd = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    Wd = np.zeros_like(Cc, dtype=float)
    sl = {name: slice(a, b) for name, a, b in qp.p_layout}
    cols = dict(columns)
    Ap = np.eye(Ad.shape[0])
    for j in range(Ny + 1):
        rows = slice(j * po, (j + 1) * po)
        Wd[rows, sl["x"]] = Cd @ Ap
        if j >= 1:
            for name, Bm in cols.items():
                if name in sl:
                    Wd[rows, sl[name]] = Cd @ np.linalg.matrix_power(Ad, j - 1) @ Bm
        Ap = Ap @ Ad
    Wd[:po, sl["r"]] = -np.eye(po)
    return Wd, Ks @ np.kron(binomial_matrix(Ny, qp.T), np.eye(po)), Ke


def prediction_law(program: Program, A: np.ndarray, C: np.ndarray,
                   columns: dict[str, Any]) -> Program:
    """``program`` with every QPSolve replaced by the closed-form move computed the thesis's
    way (:func:`prediction_matrices` with the δ-model's ``A``, ``C``, ``columns``, operator of
    the program) plus saturation::

        w = W_op p;  u1 = clamp(K_op w + K_e p, u_min, u_max);
        d = clamp(u1 − u_prev, du_min, du_max);  u = u_prev + d
    """
    if not any(isinstance(op, QPSolve) for op in program.ops):
        return program
    ops: list[Any] = []
    what = "δ-derivatives" if program.operator == "delta" else "samples"
    for k, op in enumerate(program.ops):
        if not isinstance(op, QPSolve):
            ops.append(op)
            continue
        qp = op.qp
        Wm, Km, Ke = prediction_matrices(qp, A, C, columns, program.operator)
        e = _uprev(qp)
        eye1 = np.eye(qp.m)
        u_lo, u_hi, du_lo, du_hi = _limits(qp)
        w, u1, dd, g = f"qp{k}_w", f"qp{k}_u1", f"qp{k}_d", op.group
        ops += [Affine(w, ((Wm, op.p),), group=g, label=f"mpc: free response w = W p ({what})"),
                Affine(u1, ((Km, w), (Ke, op.p)), group=g, label="mpc: u = K w + K_e p"),
                Clamp(u1, u1, u_lo, u_hi, group=g, label="mpc: u in [u_min, u_max]"),
                Affine(dd, ((eye1, u1), (-e, op.p)), group=g, label="mpc: du = u − u_prev"),
                Clamp(dd, dd, du_lo, du_hi, group=g, label="mpc: du in [du_min, du_max]"),
                Affine(op.out, ((e, op.p), (eye1, dd)), group=g, label="mpc: u = u_prev + du")]
    return replace(program, ops=tuple(ops), meta={**program.meta, "qp_law": "prediction"})
