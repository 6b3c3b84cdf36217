"""The QP realisation of the fixed-point targets: the explicit law where it is small, else fgm.

:func:`fixed_qp_program` realises the QPSolve op of a controller program for c-fixed16 /
c-fixed32 (:mod:`codegen.fixed_c`):

* ``"explicit"`` (the default where it fits): the explicit law of :mod:`mpc_qp.explicit` over
  a parameter box, run in integers (:mod:`codegen.fixed_explicit`; outside the box p is clipped
  onto it and the status says so).  The box is the one given, else :func:`range_box`: the
  declared ranges (u_prev in [u_min, u_max], r and τ_a within their inputs' ``max_abs``) and,
  for the entries without one (x, f̂), 2^:data:`BOX_MARGIN_BITS` = 4 × the largest |p_j| of the
  same float run that fills the fixed-point ranges (:data:`codegen.fixed_c.RANGE_STEPS` steps of the
  deterministic golden inputs; an entry that stays 0 gets ±1).  The law is taken when it has at
  most :data:`MAX_REGIONS` critical regions (the enumeration stops as soon as there are more)
  and its tables at most :data:`MAX_TABLE_BYTES` (:func:`plane_table_bytes`: the tables the
  fixed-point C stores, one plane per distinct node plane and the laws, at 4-byte coefficients
  and 2-byte indices: an estimate of what c-fixed16 stores);
* ``"fgm"``: the fixed-iteration dual fast gradient (:func:`codegen.program.expand_qp`), the
  fallback when the law is too large or the plant has several inputs, and ``--qp fgm``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mpc_qp.exceptions import ExplicitTooLarge

from .exceptions import ProgramError
from .program import Program, QPSolve, expand_qp

__all__ = ["MAX_REGIONS", "MAX_TABLE_BYTES", "BOX_MARGIN_BITS", "range_box",
           "fixed_qp_program"]

#: the explicit law is the fixed-point default up to this many critical regions
MAX_REGIONS = 400
#: … and this table size (bytes, :func:`plane_table_bytes`)
MAX_TABLE_BYTES = 32 * 1024


def plane_table_bytes(tree: Any, real_bytes: int = 4, int_bytes: int = 2) -> int:
    """Bytes of the explicit law's tables in the fixed-point form (:mod:`codegen.fixed_explicit`
    materialises one plane per distinct node plane, ``tree.node_h``/``node_c``): box, planes,
    laws (np + 1 coefficients each) and per node a plane index and two children."""
    npar = tree.p_min.shape[0]
    planes = (np.unique(np.hstack([tree.node_h, tree.node_c.reshape(-1, 1)]), axis=0).shape[0]
              if tree.n_nodes else 0)
    reals = 2 * npar + planes * (npar + 1) + tree.n_laws * (npar + 1)
    return reals * real_bytes + 3 * tree.n_nodes * int_bytes


#: headroom of the box over the float run (×4: the δ-MPC's nominal-model angle reaches 2.2 × its
#: 500-step maximum on other golden sequences; ×4 costs 211 instead of 185 regions at Nu = 4)
BOX_MARGIN_BITS = 2


def range_box(program: Program, op: QPSolve, margin_bits: int = BOX_MARGIN_BITS
              ) -> tuple[np.ndarray, np.ndarray]:
    """The parameter box of ``op`` from declared ranges and a float run (module doc)."""
    from .build import golden_inputs
    from .fixed_c import RANGE_SEED, RANGE_STEPS
    from .floateval import FloatController
    from .qp_embed import declared_box

    lo, hi = declared_box(op.qp, program)
    miss = np.isnan(lo)
    if miss.any():
        fc = FloatController(program)
        seq = golden_inputs(program, RANGE_STEPS, RANGE_SEED)
        m = np.zeros(op.qp.np_)
        for k in range(RANGE_STEPS):
            fc.step(**{x: seq[x][k] for x in program.input_names})
            m = np.maximum(m, np.abs(fc.value(op.p)[:, 0]))
        m = np.where(m > 0, m * 2.0**margin_bits, 1.0)
        lo = np.where(miss, -m, lo)
        hi = np.where(miss, m, hi)
    return lo, hi


def _explicit(program: Program, box: Sequence[Any] | None, strict: bool,
              limits: tuple[int, int]) -> Program | None:
    """``program`` with its (single-input) QP as the explicit law, or None when the law is too
    large (``limits`` = max regions, max table bytes) and ``strict`` is False."""
    from mpc_qp.explicit import explicit_mpc

    from .qp_embed import embed_qp

    ops = [op for op in program.ops if isinstance(op, QPSolve)]
    if len(ops) != 1 or ops[0].qp.m != 1:
        if strict:
            raise ProgramError("explicit law: one QP with one input only")
        return None
    op = ops[0]
    lo, hi = box if box is not None else range_box(program, op)
    try:
        tree = explicit_mpc(op.qp, lo, hi, max_regions=None if strict else limits[0])
    except ExplicitTooLarge:
        return None
    if not strict and plane_table_bytes(tree) > limits[1]:
        return None
    return embed_qp(program, "explicit", "double", tree=tree)


def fixed_qp_program(program: Program, method: str | None, *,
                     box: Sequence[Any] | None = None, iters: int | None = None,
                     restart: int | None | str = "default", max_regions: int = MAX_REGIONS,
                     max_table_bytes: int = MAX_TABLE_BYTES) -> tuple[Program, str]:
    """(``program`` with its QP realised for a fixed-point target, the method used).

    ``method`` None: the explicit law where it has at most ``max_regions`` regions and
    ``max_table_bytes`` of tables (module doc), else fgm; "explicit": the law whatever its
    size (ProgramError for several inputs); "fgm": expanded.
    """
    if method not in (None, "explicit", "fgm"):
        raise ProgramError(f"fixed-point QP: method must be explicit or fgm, got {method!r}")
    if not any(isinstance(op, QPSolve) for op in program.ops):
        return program, "fgm" if method is None else method
    if method != "fgm":
        ex = _explicit(program, box, method == "explicit", (max_regions, max_table_bytes))
        if ex is not None:
            return ex, "explicit"
    return expand_qp(program, iters=iters, restart=restart), "fgm"
