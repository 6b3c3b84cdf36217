"""The exact QP of a controller program as a generated C call, and its Python twin.

A controller :class:`~codegen.program.Program` holds its MPC move as a declarative
:class:`~codegen.program.QPSolve` op (the first move u(t_k) of the condensed QP, thesis
(5-36)/(5-69)).  Three realisations reach the C:

* ``"fgm"``: :func:`codegen.program.expand_qp`, the fixed-iteration dual fast gradient as
  primitive ops (inexact; the fixed-point targets' fallback, :mod:`codegen.fixed_qp`);
* ``"active-set"``: the exact dual active-set solver of :mod:`mpc_qp.active_set`, emitted by
  :func:`codegen.qp_c.emit_qp_c` and called from the controller step (warm start from the
  previous step's working set, kept in the controller state);
* ``"explicit"``: the explicit law of :mod:`mpc_qp.explicit` over a parameter box; outside the
  box (or in an unresolved cell) the step falls back to the online active-set solver; the
  fixed-point targets run the same tree in integers (:mod:`codegen.fixed_explicit`), clipping
  p onto the box instead.

:func:`embed_qp` attaches the solver (an :class:`EmbeddedQP`) to each QPSolve op; the CasADi C
wrapper (:mod:`codegen.casadi_c`) then emits a call instead of the op, and the float reference
(:class:`codegen.floateval.FloatController`) runs :class:`QPTwin`, the Python twin of the C
call (same tables, tolerances, cap, warm start and fallback), so the golden vectors of the
generated directory test exactly what the C runs.

Status of one call (C ``sbw_ctrl_state.qp_status``): 0 optimal (or explicit law inside its
box), 1 iteration cap hit (the move is the unconstrained optimum's first move clamped to the
first-move box [max(u_min, u_prev + du_min), min(u_max, u_prev + du_max)] per input,
feasible),
2 infeasible, 3 bad parameter (NaN/huge); ``qp_iters``: active-set iterations (0 when the
explicit law served the step).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mpc_qp.active_set import (
    STATUS_CODES,
    ActiveSetData,
    ActiveSetResult,
    active_set_matrices,
    active_set_solve,
    saturation,
    without_chain,
)
from mpc_qp.exceptions import QPParameterError

from .exceptions import ProgramError
from .program import Program, QPSolve

__all__ = ["QP_METHODS", "EmbeddedQP", "QPTwin", "TwinStep", "embed_qp", "solver_data",
           "default_box", "declared_box", "parse_box", "DEFAULT_CAP_FACTOR"]

#: realisations of the QP op in the generated C
QP_METHODS = ("active-set", "explicit", "fgm")
#: iteration cap = DEFAULT_CAP_FACTOR × number of one-sided rows (see :func:`solver_data`)
DEFAULT_CAP_FACTOR = 2


@dataclass(frozen=True)
class EmbeddedQP:
    """The generated solver of one QPSolve op: method, active-set constants (tolerances of
    the C real type), optional explicit tree, C real type."""

    method: str
    data: ActiveSetData
    tree: Any
    real: str


@dataclass(frozen=True)
class TwinStep:
    """One twin call: move u (input units, V; a float for one input, the (m,) array for m
    inputs), status code (module docstring), active-set iterations, and whether the explicit
    law served it."""

    u: float | np.ndarray
    status: int
    iterations: int
    explicit: bool


def solver_data(qp: Any, real: str, cap: int | None = None, method: str = "active-set"
                ) -> ActiveSetData:
    """Active-set constants of ``qp`` with the tolerances the C of type ``real`` uses.

    With ``method`` "explicit" they are the online fallback's beside the law, which has no
    chain warm set (``without_chain``: flash first; it only serves steps outside the box).

    Cap: ``cap`` or DEFAULT_CAP_FACTOR · nc (nc = one-sided rows: 40 for Ny 20, Nu 4).  The
    dual active-set method adds or removes one row per iteration, and on the δ-MPC FTC QP the
    measured worst case over 1e5 box and closed-loop samples is far below 2·nc (see
    reports/qp-benchmarks.md), so 2·nc is a margin of several times the worst case.
    """
    from .qp_c import FLOAT_TOLERANCES

    if real == "float":
        tp, ed, tr = FLOAT_TOLERANCES
        data = replace(active_set_matrices(qp, tol_primal=tp, eps_dep=ed, tol_ratio=tr),
                       sat=saturation("float"))
    elif real == "double":
        data = active_set_matrices(qp)
    else:
        raise ProgramError(f"qp_embed: real must be 'double' or 'float', got {real!r}")
    n_cap = DEFAULT_CAP_FACTOR * data.nc if cap is None else int(cap)
    if n_cap < 1:
        raise ProgramError("qp_embed: the iteration cap must be >= 1")
    data = replace(data, max_iter=n_cap)
    return without_chain(data) if method == "explicit" else data


def declared_box(qp: Any, program: Program) -> tuple[np.ndarray, np.ndarray]:
    """Parameter box entries known from the program's declared ranges (NaN elsewhere).

    p = [x; u_prev; r; f̂; τ_a] (qp.p_layout): u_prev in [u_min, u_max], r and τ_a within
    their inputs' ``max_abs``; x and f̂ have no declared range.
    """
    lo = np.full(qp.np_, np.nan)
    hi = np.full(qp.np_, np.nan)
    for name, a, b in qp.p_layout:
        rng = {"u_prev": (qp.u_min, qp.u_max)}.get(name)
        src = {"r": "r", "tau_a": "tau"}.get(name)
        if src is not None and src in program.input_names:
            m = program.input_max_abs(src)
            rng = (-m, m) if m is not None else None
        if rng is not None:
            lo[a:b], hi[a:b] = rng
    return lo, hi


def default_box(qp: Any, program: Program) -> tuple[np.ndarray, np.ndarray]:
    """Parameter box of the explicit law from the program's declared ranges
    (:func:`declared_box`); x and f̂ have none, so the box needs ``--qp-box`` unless the
    caller gives it (ProgramError)."""
    lo, hi = declared_box(qp, program)
    if np.isnan(lo).any():
        names = [n for n, a, b in qp.p_layout if np.isnan(lo[a:b]).any()]
        raise ProgramError(f"explicit QP: no declared range for {', '.join(names)}; "
                           f"give the parameter box (--qp-box)")
    return lo, hi


def parse_box(text: str, n_p: int) -> tuple[np.ndarray, np.ndarray]:
    """``"lo:hi,lo:hi,…"`` (one pair per parameter entry, p order) -> (p_min, p_max)."""
    parts = [s.strip() for s in text.split(",") if s.strip()]
    if len(parts) != n_p:
        raise ProgramError(f"parameter box: {len(parts)} ranges given, the QP has {n_p} "
                           f"parameters")
    lo, hi = np.empty(n_p), np.empty(n_p)
    for k, s in enumerate(parts):
        try:
            a, b = (float(v) for v in s.split(":"))
        except ValueError:
            raise ProgramError(f"parameter box: entry {k} {s!r} is not lo:hi") from None
        if not (np.isfinite(a) and np.isfinite(b) and a < b):
            raise ProgramError(f"parameter box: entry {k} needs finite lo < hi, got {s!r}")
        lo[k], hi[k] = a, b
    return lo, hi


def embed_qp(program: Program, method: str, real: str, *, box: Sequence[Any] | None = None,
             cap: int | None = None, tree: Any = None) -> Program:
    """``program`` with each QPSolve carrying its generated solver (or expanded, "fgm").

    ``method``: one of :data:`QP_METHODS`; ``real``: "double" | "float"; ``box``: (p_min,
    p_max) of the explicit law (default :func:`default_box`); ``cap``: active-set cap;
    ``tree``: a prebuilt :class:`mpc_qp.explicit.ExplicitTree` of the (single) QP op instead.
    """
    from .program import expand_qp

    if method not in QP_METHODS:
        raise ProgramError(f"qp: method must be one of {', '.join(QP_METHODS)}, got {method!r}")
    if method == "fgm":
        return expand_qp(program)
    ops: list[Any] = []
    info: list[dict[str, Any]] = []
    for op in program.ops:
        if not isinstance(op, QPSolve):
            ops.append(op)
            continue
        data = solver_data(op.qp, real, cap, method)
        t = None
        if method == "explicit":
            t = tree if tree is not None else _build_tree(op.qp, program, box)
            if t.p_min.shape[0] != op.qp.np_:
                raise ProgramError("explicit QP: the tree's box does not match the QP")
            info.append({"regions": len(t.regions), "laws": t.n_laws, "nodes": t.n_nodes,
                         "depth": t.depth, "unresolved": t.n_unresolved,
                         "offline_s": t.offline_s})
        ops.append(replace(op, solver=EmbeddedQP(method, data, t, real)))
    meta = {**program.meta, "qp_method": method, "qp_cap": cap, "qp_explicit": info}
    return replace(program, ops=tuple(ops), meta=meta)


def _build_tree(qp: Any, program: Program, box: Sequence[Any] | None) -> Any:
    """The explicit law of ``qp`` over ``box`` (default :func:`default_box`)."""
    from mpc_qp.explicit import explicit_mpc

    lo, hi = box if box is not None else default_box(qp, program)
    return explicit_mpc(qp, lo, hi, data=active_set_matrices(qp))


class QPTwin:
    """Stateful Python twin of one generated QP call (warm start kept between steps)."""

    def __init__(self, solver: EmbeddedQP) -> None:
        self.solver = solver
        self._prev: ActiveSetResult | None = None

    def reset(self) -> None:
        """Cold start at the next call (the C: sbw_ctrl_init clears the working set)."""
        self._prev = None

    def solve(self, p: Any) -> TwinStep:
        """The move at parameter p (column or flat, the QP's p order)."""
        s = self.solver
        if s.tree is not None:
            from mpc_qp.explicit import explicit_eval

            u, st = explicit_eval(s.tree, p)
            if st == "ok":
                return TwinStep(u, 0, 0, True)
        try:
            r = active_set_solve(s.data, p, warm=self._prev)
        except QPParameterError:
            self._prev = None
            d = s.data
            u0 = np.minimum(np.maximum(0.0, d.u_min), d.u_max)  # the C: clamp(0, u_min, u_max)
            return TwinStep(float(u0[0]) if d.m == 1 else u0, STATUS_CODES["bad_input"], 0,
                            False)
        self._prev = r if r.status == "optimal" else None
        return TwinStep(r.u, STATUS_CODES[r.status], r.iterations, False)


def embedded_solution(qp: Any, p: Any, method: str = "active-set", real: str = "double", *,
                      box: Sequence[Any] | None = None, cap: int | None = None,
                      fgm_iters: int | None = None) -> Any:
    """One cold-start call of what the generated C runs at p, as a ``QPSolution``.

    ``method`` "fgm": the fixed-iteration fast gradient (``fgm_iters``); "active-set": the
    twin of the C solver of type ``real``; "explicit": the twin of the explicit law over
    ``box`` (its move), with z from the online solver (equal inside the box).  ``status``
    names the path ("optimal", "cap", "infeasible"; "explicit" when the law served it) and
    ``iterations`` the active-set iterations.  Raises QPParameterError on a bad p.
    """
    from mpc_qp.solvers import QPSolution, embedded_matrices, solve

    if method == "fgm":
        return solve(qp, p, "embedded", embedded=embedded_matrices(qp, fgm_iters)
                     if fgm_iters is not None else None)
    if method not in QP_METHODS:
        raise ProgramError(f"qp: method must be one of {', '.join(QP_METHODS)}, got {method!r}")
    pc = qp.check_p(p)
    data = solver_data(qp, real, cap, method)
    r = active_set_solve(data, pc)
    u, status = r.u, r.status
    if method == "explicit":
        from mpc_qp.explicit import explicit_eval, explicit_mpc

        if box is None:
            raise ProgramError("explicit QP: give the parameter box")
        tree = explicit_mpc(qp, box[0], box[1], data=active_set_matrices(qp))
        ue, st = explicit_eval(tree, pc)
        if st == "ok":
            u, status = ue, "explicit"
    z = r.z.reshape(-1, 1)
    return QPSolution(z=z, u=float(u) if qp.m == 1 else np.asarray(u, dtype=float),
                      u_sequence=qp.u_sequence(z, pc),
                      du_sequence=qp.du_sequence(z, pc), cost=qp.cost(z, pc), status=status,
                      solver=f"embedded {method} ({real})", iterations=r.iterations,
                      dual=r.dual)
