"""A controller program with the *exact* QP, in C and as its Python twin (kernel ``qp = "exact"``).

The QP of a :class:`codegen.program.QPSolve` is solved by the exact dual active-set method of
:mod:`mpc_qp.active_set` (warm-started from the previous step's working set). Its C is
:func:`codegen.qp_c.emit_qp_c` (double; the statement-by-statement twin of
:func:`mpc_qp.active_set.active_set_solve`); the other ops of the program (Affine, Clamp,
Integrate, Assign, Loop) are emitted here as plain C loops over one ``env`` array, with the
API of :mod:`codegen.casadi_c` (``sbw_ctrl_state``, ``sbw_ctrl_init``, ``sbw_ctrl_step``), so
the closed-loop kernel (:mod:`sbw_design.sim.kernel_c`) links either. Every op keeps the
operand order of :class:`codegen.floateval.FloatController` (terms left to right, the bias
last, or first in a scheduled Affine); only the summation order inside a matrix-vector
product can differ from numpy's.

:class:`ExactQPController` is the Python reference of the same program: FloatController with
its QP closure replaced by ``active_set_solve`` with the same warm start the C keeps (the
previous optimal result; cold after a cap, infeasible or bad-input step). A step that does not
end "optimal" is counted in ``qp_failures`` in both.

The C solver keeps its factor in static storage: one run at a time per library
(:class:`~sbw_design.sim.kernel.CompiledLoop` serialises calls).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from codegen.exceptions import ProgramError
from codegen.floateval import FloatController
from codegen.program import Affine, Assign, Clamp, Integrate, Loop, Program, QPSolve
from mpc_qp.active_set import ActiveSetData, active_set_matrices, active_set_solve
from mpc_qp.exceptions import QPParameterError

__all__ = ["ExactQPController", "exact_data", "program_sources"]


def exact_data(op: QPSolve) -> ActiveSetData:
    """Constants of the exact solver for the op's condensed QP (default tolerances and cap)."""
    return active_set_matrices(op.qp)


class ExactQPController(FloatController):
    """Float64 evaluator of ``program`` with every QPSolve solved exactly (active set)."""

    def __init__(self, program: Program) -> None:
        self._warm: dict[str, Any] = {}
        super().__init__(program)

    def _qp_closure(self, op: QPSolve) -> Callable[[], None]:
        data = exact_data(op)
        vals, ps, w, key = self._vals, self._slot[op.p], self._slot[op.out], op.out
        u0 = np.minimum(np.maximum(0.0, data.u_min), data.u_max)

        def f() -> None:
            try:
                r = active_set_solve(data, vals[ps][:, 0].tolist(), self._warm.get(key))
            except QPParameterError:
                self.qp_failures += 1
                self._warm[key], u = None, u0
            else:
                if r.status != "optimal":
                    self.qp_failures += 1
                self._warm[key], u = (r if r.status == "optimal" else None), r.u
            vals[w] = np.asarray(u, dtype=float).reshape(-1, 1)
        return f

    def reset(self) -> None:
        self._warm.clear()
        super().reset()


def _num(v: float) -> str:
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    s = repr(float(v))
    return s if ("e" in s or "." in s or "n" in s) else s + ".0"


class _Emitter:
    """C text of the ops over ``env`` (offsets ``off``), constant tables collected in ``tabs``."""

    def __init__(self, program: Program) -> None:
        self.off: dict[str, int] = {}
        n = 0
        for name in program.signals:
            self.off[name] = n
            n += program.sizes[name]
        self.n_env, self.sizes = n, dict(program.sizes)
        self.tabs: list[str] = []
        self.qps: list[tuple[str, QPSolve]] = []

    def table(self, vals: Any) -> str:
        a = np.asarray(vals, dtype=float).reshape(-1)
        name = f"sbw_t{len(self.tabs)}"
        body = ", ".join(_num(v) for v in a)
        self.tabs.append(f"static const double {name}[{a.size}] = {{{body}}};\n")
        return name

    def affine(self, op: Affine, ind: str, kvar: str | None) -> list[str]:
        n = self.sizes[op.out]
        out = [f"{ind}{{ double acc[{n}]; int i, j; (void)j;"]
        first = True
        if op.bias is not None and op.scheduled:
            out.append(f"{ind}  for (i = 0; i < {n}; ++i) acc[i] = {self.table(op.bias)}[i];")
            first = False
        for M, name in op.terms:
            src = self.off[name]
            if M.ndim == 1:
                expr = f"{self.table(M)}[{kvar}] * env[{src} + i]"
            else:
                m = M.shape[1]
                t = self.table(M)
                out.append(f"{ind}  for (i = 0; i < {n}; ++i) {{ double d = 0.0; for (j = 0; "
                           f"j < {m}; ++j) d += {t}[i * {m} + j] * env[{src} + j];")
                expr = "d"
            body = f"acc[i] = {expr};" if first else f"acc[i] = acc[i] + {expr};"
            if M.ndim == 1:
                out.append(f"{ind}  for (i = 0; i < {n}; ++i) {body}")
            else:
                out.append(f"{ind}    {body} }}")
            first = False
        if op.bias is not None and not op.scheduled:
            b = self.table(op.bias)
            rhs = f"{b}[i]" if first else f"acc[i] + {b}[i]"
            out.append(f"{ind}  for (i = 0; i < {n}; ++i) acc[i] = {rhs};")
        out.append(f"{ind}  for (i = 0; i < {n}; ++i) env[{self.off[op.out]} + i] = acc[i]; }}")
        return out

    def clamp(self, op: Clamp, ind: str) -> list[str]:
        n = self.sizes[op.inp]
        lo, hi = (np.broadcast_to(np.asarray(b, float).reshape(-1), (n,)) for b in (op.lo, op.hi))
        lines = [f"{ind}{{ int i; double v;"]
        src, dst = self.off[op.inp], self.off[op.out]
        tl, th = self.table(lo), self.table(hi)
        lines.append(f"{ind}  for (i = 0; i < {n}; ++i) {{ v = env[{src} + i]; v = (v < {tl}[i])"
                     f" ? {tl}[i] : v; env[{dst} + i] = (v > {th}[i]) ? {th}[i] : v; }} }}")
        return lines

    def ops(self, ops: tuple[Any, ...], ind: str, depth: int, kvar: str | None) -> list[str]:
        out: list[str] = []
        for op in ops:
            if isinstance(op, Affine):
                out += self.affine(op, ind, kvar)
            elif isinstance(op, Clamp):
                out += self.clamp(op, ind)
            elif isinstance(op, Integrate):
                s, r, n = self.off[op.state], self.off[op.rate], self.sizes[op.state]
                out.append(f"{ind}{{ int i; for (i = 0; i < {n}; ++i) env[{s} + i] = "
                           f"env[{s} + i] + {_num(op.T)} * env[{r} + i]; }}")
            elif isinstance(op, Assign):
                s, d, n = self.off[op.inp], self.off[op.out], self.sizes[op.out]
                out.append(f"{ind}memmove(&env[{d}], &env[{s}], {n} * sizeof(double));")
            elif isinstance(op, Loop):
                k = f"k{depth}"
                out.append(f"{ind}{{ int {k}; for ({k} = 0; {k} < {op.iters}; ++{k}) {{")
                out += self.ops(op.body, ind + "    ", depth + 1, k)
                out.append(f"{ind}}} }}")
            elif isinstance(op, QPSolve):
                pre = f"sbwqp{len(self.qps)}_"
                self.qps.append((pre, op))
                out.append(f"{ind}{{ double uq; int it; if ({pre}qp_solve(&env[{self.off[op.p]}],"
                           f" &uq, &it) != {pre}OPTIMAL) s->qp_fail += 1; "
                           f"env[{self.off[op.out]}] = uq; }}")
            else:  # Mul, Step: in the evaluators and C back ends only
                raise ProgramError(f"the compiled closed-loop kernel has no {type(op).__name__} "
                                   "op: run this controller on the python engine")
        return out


def program_sources(program: Program) -> tuple[dict[str, str], dict[str, int]]:
    """``sbw_ctrl.h``, ``sbw_ctrl.c`` and the exact QP solver(s) of ``program``, and the
    offset of every signal in the C ``env``."""
    from codegen.qp_c import emit_qp_c

    em = _Emitter(program)
    body = em.ops(program.ops, "    ", 0, None)
    files: dict[str, str] = {}
    for pre, op in em.qps:
        src = emit_qp_c(exact_data(op), prefix=pre)
        files[src.header_name], files[src.source_name] = src.header, src.source
    init = np.zeros(em.n_env)
    for st in program.states:
        init[em.off[st.name]:em.off[st.name] + st.size] = st.init[:, 0]
    ys = [n for n in program.input_names if n == "y"]
    rs = [n for n in program.input_names if n != "y"]
    copy_in, pos = [], 0
    for n in ys:
        copy_in.append(f"    for (i = 0; i < {em.sizes[n]}; ++i) env[{em.off[n]} + i] = y[i];")
    for n in rs:
        copy_in.append(f"    for (i = 0; i < {em.sizes[n]}; ++i) env[{em.off[n]} + i] = "
                       f"r[{pos} + i];")
        pos += em.sizes[n]
    (o,) = program.outputs
    files["sbw_ctrl.h"] = (
        "/* sbw_ctrl.h -- controller step with the exact QP (sbw_design.sim.kernel_ops). */\n"
        "#ifndef SBW_CTRL_H\n#define SBW_CTRL_H\n#define SBW_QP_FAILURES 1\n"
        f"typedef struct {{ double env[{max(em.n_env, 1)}]; int qp_fail; }} sbw_ctrl_state;\n"
        "void sbw_ctrl_init(sbw_ctrl_state *s);\n"
        "int sbw_ctrl_step(sbw_ctrl_state *s, const double *y, const double *r, double *u);\n"
        "#endif\n")
    includes = "".join(f'#include "{pre}qp.h"\n' for pre, _ in em.qps)
    resets = "".join(f"    {pre}qp_reset();\n" for pre, _ in em.qps)
    files["sbw_ctrl.c"] = (
        "/* sbw_ctrl.c -- generated by sbw_design.sim.kernel_ops; do not edit. */\n"
        "#include <math.h>\n#include <string.h>\n#include \"sbw_ctrl.h\"\n" + includes
        + "".join(em.tabs) + f"static const double sbw_init[{max(em.n_env, 1)}] = {{"
        + ", ".join(_num(v) for v in (init if init.size else [0.0])) + "};\n"
        "void sbw_ctrl_init(sbw_ctrl_state *s)\n{\n    memcpy(s->env, sbw_init, sizeof s->env);\n"
        "    s->qp_fail = 0;\n" + resets + "}\n"
        "int sbw_ctrl_step(sbw_ctrl_state *s, const double *y, const double *r, double *u)\n{\n"
        "    double *env = s->env;\n    int i;\n    (void)r;\n" + "\n".join(copy_in) + "\n"
        + "\n".join(body) + f"\n    u[0] = env[{em.off[o]}];\n"
        "    return isfinite(u[0]) ? 0 : 2;\n}\n")
    return files, dict(em.off)
