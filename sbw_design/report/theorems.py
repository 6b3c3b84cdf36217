"""What the report knows about Theorems 5.1, 5.2 and 5.3 (thesis §5.3, §5.4, §5.5).

Titles, error-dynamics equations, the expected outcome of the printed forms, the error matrix
of each theorem, the designed fault estimator and loop gain as python-control systems, and the
repaired design the report uses (:func:`_design`, run once per theorem/plant/T by the shared
``designs:*`` tasks of :mod:`sbw_design.report.shared`). The theorem sections themselves
(compute and render) are in :mod:`sbw_design.report.sections.theorems`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sbw_design.design import theorems as _registry

TITLES = {s.key: s.title for s in _registry.specs()}
ERROR_EQ = {s.key: s.equations["error"] for s in _registry.specs()}
PRINTED_EXPECTED_INFEASIBLE = {s.key: s.printed_expected_infeasible for s in _registry.specs()}
# 5.1 as printed: 1 + T·ε₃ = 0 at the thesis's ε₃ = −100, T = 0.01 s (block (3,3) of (5-5));
# 5.2: Ω(3,3) ⪰ 0 in (5-76); 5.3: Σ(1,1) slot 3 = 0 in (5-96).


def _g(x: float) -> str:
    return f"{x:.4g}"


def error_matrix(theorem: str, model: Any, gains: dict[str, np.ndarray]) -> np.ndarray:
    """A_err of the theorem's error dynamics (lmi.certificate's sign contract)."""
    spec = _registry.get(theorem)
    return spec.error_matrix(model, spec.canonical(gains))


def fault_estimator_ss(theorem: str, model: Any, gains: dict[str, np.ndarray]) -> Any:
    """q-domain system f → f̂ of the designed observer (discrete time, dt = T).

    In error coordinates e_x = x − x̂ (the plant's own modes cancel from f → f̂):
    e_x⁺ = (A_q − T L C) e_x + E_q (f − f̂);  f̂⁺ = f̂ + T·δf̂ with δf̂ = θ f̂ − Γ C e_x (5-3) or
    G C e_x (5-40) / H C e_x (5-87): the same updates sbw_design.control.controllers builds.
    """
    import control

    q, T = model.shift(), model.T
    n = q.A.shape[0]
    L = np.asarray(gains["L"]).reshape(n, 1)
    if theorem == "5.1":
        th = float(np.asarray(gains["theta"]).ravel()[0])
        rate_e, rate_f = -np.asarray(gains["Gamma"]).reshape(1, 1), th
    else:
        rate_e, rate_f = np.asarray(gains["G" if theorem == "5.2" else "H"]).reshape(1, 1), 0.0
    A = np.block([[q.A - T * L @ q.C, -q.E],
                  [T * rate_e @ q.C, np.array([[1.0 + T * rate_f]])]])
    B = np.vstack([q.E, np.zeros((1, 1))])
    C = np.hstack([np.zeros((1, n)), np.ones((1, 1))])
    return control.ss(A, B, C, np.zeros((1, 1)), dt=T)


def loop_gain_ss(model: Any, K: np.ndarray) -> Any:
    """q-domain loop gain at the plant input, K (zI − A_q)⁻¹ B_q, of the FTC law's u = −K x."""
    import control

    q = model.shift()
    return control.ss(q.A, q.B, np.atleast_2d(K), np.zeros((1, 1)), dt=model.T)


def _design(plant: Any, theorem: str, T: float) -> Any:
    from sbw_design.design.synth import DesignOptions, default_decay, synthesize

    return synthesize(plant, theorem, "repaired", T, DesignOptions(decay=default_decay(T)))
