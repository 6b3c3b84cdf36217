"""A condensed QP (and the embedded solver's constants) as plain arrays and a JSON-able header.

The interchange format of ``sbw-design qp export``: every matrix of
``min ½zᵀHz + (Fp)ᵀz + ½pᵀYp  s.t.  A_in z ≤ b0 + S p``, the maps from z to the applied move
and the input samples, and a header naming the layout of p and of the constraint rows.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .condensed import CondensedQP
from .solvers import EmbeddedData

__all__ = ["qp_arrays", "qp_header", "embedded_arrays", "FORM"]

FORM = ("min 0.5 z'Hz + (F p)'z + 0.5 p'Yp  s.t.  A_in z <= b0 + S p; "
        "u = u_z z + u_p p; U = U_z z + U_p p")
_QP_KEYS = ("H", "F", "Y", "A_in", "b0", "S", "u_z", "u_p", "U_z", "U_p", "dU_z", "dU_p")
_EMBEDDED_KEYS = ("Gm", "g0", "Gp", "beta", "lo", "hi", "rows", "Ku_p", "Ku_y", "Zp", "Zy",
                  "row_scale")


def qp_arrays(qp: CondensedQP) -> dict[str, np.ndarray]:
    """The QP's matrices by name."""
    return {k: getattr(qp, k) for k in _QP_KEYS}


def embedded_arrays(data: EmbeddedData) -> dict[str, np.ndarray]:
    """The embedded dual fast-gradient constants by name, prefixed ``embedded_``."""
    return {f"embedded_{k}": np.asarray(getattr(data, k)) for k in _EMBEDDED_KEYS}


def qp_header(qp: CondensedQP) -> dict[str, Any]:
    """Operator, basis, T [s], the settings, the p layout and the constraint row labels."""
    return {"operator": qp.operator, "basis": qp.basis, "T": qp.T,
            "settings": qp.settings.to_dict(), "p_layout": [list(t) for t in qp.p_layout],
            "row_labels": list(qp.row_labels), "form": FORM}
