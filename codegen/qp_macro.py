"""The embedded QP method as primitive program ops (:func:`qp_ops`, :func:`expand_qp`).

A :class:`~codegen.program.QPSolve` is declarative; back ends that need primitive ops (fixed
point, C) replace it by the embedded dual fast-gradient method of
:func:`mpc_qp.solvers.embedded_solve` written out as Affine/Clamp/Assign/Loop ops, for any
number m of inputs (the clamps are per input).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .exceptions import ProgramError
from .program import Affine, Assign, Clamp, Loop, Program, QPSolve

__all__ = ["qp_ops", "expand_qp"]



def qp_ops(data: Any, p: str, out: str, *, prefix: str = "qp_", group: str = "mpc",
           n_p: int | None = None) -> list[Any]:
    """Expand the embedded dual fast-gradient QP method into primitive ops.

    ``data``: :class:`mpc_qp.solvers.EmbeddedData` (duck-typed: Gm, g0, Gp, beta, lo, hi, Ku_p,
    Ku_y, i_uprev, u_min, u_max, du_min, du_max, iters, m), ``p``: name of the parameter signal
    p = [x̂; u_prev; r; f̂; (τ_a)] (built by the caller), ``out``: name of the move u(t_k).
    The ops reproduce ``mpc_qp.solvers.embedded_solve`` (to float rounding: w is formed as
    (1+β_k) y − β_k y_old)::

        c = g0 + Gp p;   y = y_old = 0
        Loop iters:  w = (1+β_k) y − β_k y_old;  y_old ← y;  t = Gm w − c;
                     s = clamp(t, lo, hi);  y = t − s
        u1 = clamp(Ku_p p + Ku_y y, u_min, u_max)
        d  = clamp(u1 − u_prev, du_min, du_max);   u = clamp(u_prev + d, u_min, u_max)

    (y, t, s have nr entries, one per two-sided constraint row.)  The clamps equal the
    single clamp onto [max(u_min, u_prev+du_min), min(u_max, u_prev+du_max)] of
    ``embedded_solve`` whenever u_min ≤ u_prev ≤ u_max and du_min ≤ 0 ≤ du_max (always the
    case when u_prev is the previous, clamped move).  The last one removes only rounding (u
    lies between u_prev and u1 in exact arithmetic); it keeps u within [u_min, u_max] in the
    rounded arithmetic too, which the proof of u_prev's range (``codegen.prove``) needs.
    Signals created: ``{prefix}c, {prefix}y, {prefix}yo, {prefix}w, {prefix}t, {prefix}s,
    {prefix}u1, {prefix}d``.
    """
    Gm = np.asarray(data.Gm, dtype=float)
    nc = Gm.shape[0]
    Gp = np.asarray(data.Gp, dtype=float)
    npar = Gp.shape[1] if n_p is None else n_p
    beta = np.asarray(data.beta, dtype=float).reshape(-1)
    iters = int(data.iters)
    if beta.shape[0] != iters:
        raise ProgramError(f"qp_ops: beta has {beta.shape[0]} entries, iters = {iters}")
    mu = int(getattr(data, "m", 1))
    e = np.zeros((mu, npar))
    e[:, int(data.i_uprev):int(data.i_uprev) + mu] = np.eye(mu)
    Im = np.eye(mu)
    c, y, yo, w, t, s = (f"{prefix}{k}" for k in ("c", "y", "yo", "w", "t", "s"))
    u1, d = f"{prefix}u1", f"{prefix}d"
    zero = np.zeros((nc, 1))
    eye = np.eye(nc)
    return [
        Affine(c, ((Gp, p),), bias=np.asarray(data.g0, dtype=float), group=group,
               label="qp: c = g0 + Gp p"),
        Affine(y, (), bias=zero, group=group, label="qp: y = 0"),
        Affine(yo, (), bias=zero, group=group, label="qp: y_old = 0"),
        Loop((
            Affine(w, ((1.0 + beta, y), (-beta, yo)), label="qp: w = y + β_k (y − y_old)"),
            Assign(yo, y, label="qp: y_old = y"),
            Affine(t, ((Gm, w), (-eye, c)), label="qp: t = Gm w − c"),
            Clamp(s, t, data.lo, data.hi, label="qp: s = clamp(t, lo, hi)"),
            Affine(y, ((eye, t), (-eye, s)), label="qp: y = t − s"),
        ), iters, group=group, label="qp: dual fast gradient"),
        Affine(u1, ((np.asarray(data.Ku_p, dtype=float), p),
                    (np.asarray(data.Ku_y, dtype=float), y)), group=group,
               label="qp: u = Ku_p p + Ku_y y"),
        Clamp(u1, u1, data.u_min, data.u_max, group=group, label="qp: u in [u_min, u_max]"),
        Affine(d, ((Im, u1), (-e, p)), group=group, label="qp: du = u − u_prev"),
        Clamp(d, d, data.du_min, data.du_max, group=group, label="qp: du in [du_min, du_max]"),
        Affine(out, ((e, p), (Im, d)), group=group, label="qp: u = u_prev + du"),
        Clamp(out, out, data.u_min, data.u_max, group=group, label="qp: u in [u_min, u_max]"),
    ]


def expand_qp(program: Program, iters: int | None = None,
              restart: int | None | str = "default") -> Program:
    """The same program with every :class:`QPSolve` replaced by the embedded method's ops.

    ``iters``: iteration count of the dual fast gradient method (None: mpc_qp's
    ``DEFAULT_ITERS``); ``restart``: momentum restart period ("default": mpc_qp's
    ``DEFAULT_RESTART``; None: plain FISTA), see :func:`mpc_qp.solvers.embedded_matrices`.
    Programs without a QPSolve are returned unchanged.
    """
    from dataclasses import replace as _replace

    from mpc_qp.solvers import DEFAULT_ITERS, DEFAULT_RESTART, embedded_matrices

    if not any(isinstance(op, QPSolve) for op in program.ops):
        return program
    n_it = DEFAULT_ITERS if iters is None else iters
    if isinstance(restart, str):
        if restart != "default":
            raise ProgramError(f"expand_qp: restart must be an integer, None or 'default', "
                               f"got {restart!r}")
        restart = DEFAULT_RESTART
    ops: list[Any] = []
    for k, op in enumerate(program.ops):
        if isinstance(op, QPSolve):
            data = embedded_matrices(op.qp, n_it, restart)
            ops += qp_ops(data, op.p, op.out, prefix=f"qp{k}_", group=op.group)
        else:
            ops.append(op)
    return _replace(program, ops=tuple(ops), meta={**program.meta, "qp_expanded": True,
                                                 "qp_iters": n_it, "qp_restart": restart})
