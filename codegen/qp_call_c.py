"""C of the exact-QP calls inside the CasADi controller wrapper (``sbw_ctrl.c``).

A :class:`~codegen.program.QPSolve` op carrying a generated solver (``op.solver``, see
:mod:`codegen.qp_embed`) is its own segment of the step: the wrapper calls the solver emitted
by :func:`codegen.qp_c.emit_qp_c` (files ``sbw_qp<k>_qp.c/.h``, every symbol prefixed
``sbw_qp<k>_``) on the parameter signal p in ``env`` and writes the move back.  The working
set of the warm start lives in the controller state (``s->qp_ws<k>``), cleared by
``sbw_ctrl_init`` (cold start); the solver's factor storage is static inside its file (one
per QP op; a second controller instance only costs a re-factorisation of its working set).
The explicit law, when present, is tried first; outside its box or cell the online solver
runs.  ``s->qp_status`` / ``s->qp_iters`` hold the status and iteration count of the last QP
call (:mod:`codegen.qp_embed` lists the codes).
"""

from __future__ import annotations

from typing import Any

from .program import QPSolve
from .qp_c import emit_qp_c

__all__ = ["is_call", "qp_prefix", "qp_files", "qp_includes", "qp_state_fields", "qp_call"]


def is_call(ops: tuple[Any, ...]) -> bool:
    """True for a segment that is one QPSolve with a generated solver."""
    return len(ops) == 1 and isinstance(ops[0], QPSolve) and ops[0].solver is not None


def qp_prefix(k: int) -> str:
    """C prefix of the k-th QP call's solver."""
    return f"sbw_qp{k}_"


def qp_files(calls: list[QPSolve], real: str) -> dict[str, str]:
    """Solver sources of every QP call (file name -> text), in the C real type ``real``."""
    out: dict[str, str] = {}
    for k, op in enumerate(calls):
        s = op.solver
        src = emit_qp_c(s.data, s.tree, prefix=qp_prefix(k), real=real)
        out[src.header_name] = src.header
        out[src.source_name] = src.source
    return out


def qp_includes(calls: list[QPSolve]) -> str:
    """``#include`` lines of the solver headers (for ``sbw_ctrl.h``)."""
    if not calls:
        return ""
    return (f"#define SBW_QP_CALLS {len(calls)} /* generated exact-QP calls in the step */\n"
            + "".join(f'#include "{qp_prefix(k)}qp.h"\n' for k in range(len(calls))))


def qp_state_fields(calls: list[QPSolve]) -> str:
    """Members of ``sbw_ctrl_state``: one working set per call, last status and count."""
    if not calls:
        return ""
    ws = "".join(f"    {qp_prefix(k)}ws qp_ws{k}; /* warm start of QP call {k} */\n"
                 for k in range(len(calls)))
    return (ws + "    int qp_status;  /* last QP call: 0 optimal, 1 cap, 2 infeasible, "
            "3 bad input */\n    int qp_iters;   /* its active-set iterations "
            "(0: explicit law) */\n")


def qp_call(k: int, op: QPSolve, p_off: int, out_off: int) -> str:
    """The statements of QP call k in ``sbw_ctrl_step`` (p at env[p_off], the m-vector u at
    env[out_off] … env[out_off + m − 1], m = ``{P}NM`` inputs; uq is static-size stack)."""
    P = qp_prefix(k)
    what = op.solver.method
    ex = ""
    if op.solver.tree is not None:
        ex = (f"        st = {P}explicit_eval(&s->env[{p_off}], uq);\n"
              f"        if (st != {P}EX_OK) {{\n    ")
    call = f"        st = {P}qp_solve_ws(&s->env[{p_off}], &s->qp_ws{k}, uq, &it);\n"
    close = "        }\n" if ex else ""
    return (f"    /* segment: exact QP ({what}), generated solver {P}qp.c */\n"
            f"    {{\n        sbw_real uq[{P}NM] = {{(sbw_real)0}};\n        int it = 0;\n"
            "        int st, q;\n" + ex + call + close
            + f"        s->qp_status = st;\n        s->qp_iters = it;\n"
            f"        for (q = 0; q < {P}NM; ++q) {{ s->env[{out_off} + q] = uq[q]; }}\n"
            "    }\n")
