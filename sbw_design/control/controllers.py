"""Controllers assembled from a gain file and a condensed QP, each as one codegen Program.

One definition per controller (ARCHITECTURE.md): the :class:`codegen.program.Program` built here
is run by the float evaluator in simulation (its :class:`~codegen.program.QPSolve` solved by a
reference QP solver), and the same program, with the QP expanded into the embedded
fixed-iteration method (:func:`codegen.program.expand_qp`), feeds the fixed-point evaluator and
the C emitters.

Controllers (inputs y = δ_f [rad], r [rad], τ_a [N·m] measured aligning torque; output u [V]):

* ``delta-mpc`` scheme ``5.3`` (thesis §5.3): Theorem 5.1 observer (5-3)
  δx̂ = A_δx̂ + B_δu + E_δf̂ + L(y − Cx̂),  δf̂ = θf̂ − Γ(y − Cx̂), and δ-MPC on p = [x̂; u_prev; r; f̂]
  (5-19…5-36, fault estimate held constant over the horizon).
* ``delta-mpc`` scheme ``5.4`` (thesis §5.4, default): nominal δ-MPC on an internal nominal model
  δx = A_δx + B_δu (5-38), fault-estimation observer (5-40)
  δx̂_f = A_δx̂_f + B_δu_f + E_δf̂ + L(y − Cx̂_f), δf̂ = G(y − Cx̂_f), and the FTC law (5-41)
  u_f = K(x − x̂_f) + u − f̂, saturated to |u_f| ≤ u_max, |Δu_f| ≤ Δu_max.
* ``q-mpc``: the same controller realised with the shift model (A_q = I + T A_δ, L_q = T L, …)
  and the increment-form q-MPC; identical in exact arithmetic.
* ``classic-mpc``: δ-MPC without fault information (observer with L only, f̂ ≡ 0).
* ``minimax``: §5.5: the scheme-5.4 structure with Theorem 5.3 gains (K, L, H) and the tightened
  QP of :func:`mpc_qp.minimax.tightened` (equal to the nominal QP when only the input is
  constrained, as in the thesis).
* ``pd``: the thesis's PD comparator u = k_p e + k_d δe, e = r − y (Table 5-3), saturated.

The measured self-aligning torque τ_a enters as the thesis does in §5.4 (5-40), (5-42)…(5-69):
through B_t in the observer, in the nominal model and in the MPC prediction (held constant over
the horizon). It enters through the load-torque input B_t of the plant rather than through B_δ
as (5-40) prints it (a unit mismatch: τ_a is a torque, u a voltage); see docs/errata.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from codegen.program import Affine, Assign, Clamp, Input, Integrate, Program, QPSolve, State
from mpc_qp.condensed import CondensedQP, classic_mpc, delta_mpc, q_mpc
from mpc_qp.settings import MPCSettings
from sbw_design.design import theorems
from sbw_design.errors import InputError
from sbw_design.model.delta import DeltaModel

CONTROLLERS = ("delta-mpc", "q-mpc", "classic-mpc", "minimax", "pd")
SCHEMES = ("5.3", "5.4")
ANGLE_MAX = 0.8  # rad, ±45° front-wheel range (thesis §3) rounded up: fixed-point input range
TAU_MAX = 400.0  # N·m, aligning-torque input range assumed for fixed point


@dataclass(frozen=True)
class PDGains:
    """Gains of the PD comparator u = k_p e + k_d δe (Table 5-3; the thesis prints none we
    could use, so these are ours: k_p in V/rad, k_d in V·s/rad)."""

    kp: float = 5.0
    kd: float = 0.5

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                raise InputError(name, f"must be a finite number, got {v!r}")


def condensed_qp(model: DeltaModel, operator: str, settings: MPCSettings, *,
                 with_tau: bool = False, fault_info: bool = True) -> CondensedQP:
    """The controller's condensed QP (thesis (5-19)…(5-36), (5-42)…(5-69)) on ``model``:
    ``operator`` "delta" (δ-MPC in the T-scaled basis) or "q" (increment-form shift twin);
    ``with_tau`` adds the measured aligning torque τ_a to p through B_t; ``fault_info=False``
    is the classic MPC (the f̂ entry of p ignored)."""
    if operator not in ("delta", "q"):
        raise InputError("operator", f"must be delta or q, got {operator!r}")
    if operator == "delta":
        if not fault_info:
            return classic_mpc(model.A, model.B, model.C, model.T, settings, Ed=model.E,
                               Bt=model.Bt if with_tau else None)
        return delta_mpc(model.A, model.B, model.C, model.E, model.T, settings,
                         Bt=model.Bt if with_tau else None)
    q = model.shift()
    return q_mpc(q.A, q.B, q.C, q.E, settings, T=model.T, Bt=q.Bt if with_tau else None,
                 use_fault=fault_info)


def required_theorem(controller: str, scheme: str = "5.4") -> str | None:
    """Theorem whose gains ``controller`` needs (None for pd), from the theorem registry."""
    from sbw_design.control.ch4.factory import CH4_CONTROLLERS

    check_names(controller, scheme)
    if controller == "pd" or controller in CH4_CONTROLLERS:
        return None
    found = theorems.for_controller(controller, scheme)
    if found is None:
        raise InputError("--controller", f"no registered theorem provides gains for "
                                         f"{controller} (scheme {scheme})")
    return found[0].key


def needs(controller: str, scheme: str) -> tuple[str, tuple[str, ...]] | None:
    """(theorem, gain names) ``controller`` (``scheme``) reads, from the registry."""
    found = theorems.for_controller(controller, scheme)
    return None if found is None else (found[0].key, found[1].gains)


def check_names(controller: str, scheme: str) -> None:
    """Validate a controller name and scheme (InputError naming the field); the Chapter 4
    controllers (:mod:`sbw_design.control.ch4.factory`) are known names too."""
    from sbw_design.control.ch4.factory import CH4_CONTROLLERS

    if controller in CH4_CONTROLLERS:
        return
    if controller not in CONTROLLERS:
        raise InputError("--controller", f"unknown controller {controller!r}; known: "
                         f"{', '.join((*CONTROLLERS, *CH4_CONTROLLERS))}")
    if scheme not in SCHEMES:
        raise InputError("--scheme", f"must be one of {', '.join(SCHEMES)}, got {scheme!r}")


def _place(n_p: int, start: int, size: int) -> np.ndarray:
    M = np.zeros((n_p, size))
    M[start:start + size, :] = np.eye(size)
    return M


def _gain(gains: dict[str, np.ndarray], name: str, shape: tuple[int, int]) -> np.ndarray:
    if name not in gains:
        raise InputError("gains", f"missing gain {name!r} (has {', '.join(sorted(gains))})")
    g = np.asarray(gains[name], dtype=float)
    if g.size == shape[0] * shape[1]:
        g = g.reshape(shape)
    if g.shape != shape:
        raise InputError(f"gains.{name}", f"must have shape {shape}, got {g.shape}")
    return g


def build_program(controller: str, model: DeltaModel, gains: dict[str, np.ndarray] | None,
                  *, scheme: str = "5.4", settings: MPCSettings | None = None,
                  pd: PDGains | None = None, name: str | None = None) -> Program:
    """The controller step as a Program (QP left declarative as a QPSolve op).

    ``model``: the δ model at the controller's T; ``gains``: named gain matrices as in gain
    files (δ-domain, the contract of lmi.certificate). Units: y, r in rad; u in V.
    """
    from sbw_design.control.ch4.factory import CH4_CONTROLLERS

    if controller in CH4_CONTROLLERS:
        raise InputError("--controller", f"{controller} is a Chapter 4 closed-loop object, not a "
                         "controller program: it runs in simulation (sbw-design simulate); "
                         f"programs and C exist for {', '.join(CONTROLLERS)}")
    check_names(controller, scheme)
    s = settings or MPCSettings()
    pdg = pd or PDGains()
    T, n = model.T, model.A.shape[0]
    Ad, Bd, Cd, Ed = model.A, model.B, model.C, model.E
    q = model.shift()
    operator = "q" if controller == "q-mpc" else "delta"
    inputs = (Input("y", 1, ANGLE_MAX), Input("r", 1, ANGLE_MAX), Input("tau", 1, TAU_MAX))
    Bt = model.Bt
    meta = {"controller": controller, "scheme": scheme, "settings": s.to_dict()}
    title = name or f"{controller}-{scheme}" if controller != "pd" else "pd"
    eye1 = np.eye(1)

    if controller == "pd":
        ops = [
            Affine("e", ((eye1, "r"), (-eye1, "y")), group="ftc", label="e = r − y"),
            Affine("u_raw", ((np.array([[pdg.kp + pdg.kd / T]]), "e"),
                             (np.array([[-pdg.kd / T]]), "e_prev")), group="ftc",
                   label="u = kp e + kd (e − e_prev)/T"),
            Clamp("u", "u_raw", -s.u_max, s.u_max, group="ftc", label="|u| ≤ u_max"),
            Assign("e_prev", "e", group="ftc"),
        ]
        states = (State("e_prev", np.zeros((1, 1)), 2 * ANGLE_MAX),)
        meta["pd"] = {"kp": pdg.kp, "kd": pdg.kd}
        return Program(inputs[:2], states, tuple(ops), ("u",), T, "delta", name="pd", meta=meta)

    gains = dict(gains or {})
    L = _gain(gains, "L", (n, 1))
    e_op = Affine("e", ((eye1, "y"), (-Cd, "xh")), group="observer", label="e = y − C x̂")
    fault_info = controller != "classic-mpc"
    qp = condensed_qp(model, "q" if operator == "q" else "delta", s, with_tau=True,
                      fault_info=fault_info)
    n_p = qp.np_
    ix, iu, ir, iff, it = (qp.slice_of(k).start for k in ("x", "u_prev", "r", "f_hat", "tau_a"))
    tau_p = (_place(n_p, it, 1), "tau")

    def observer_ops(u_sig: str, fault_term: list[tuple[np.ndarray, str]],
                     fault_rate: list[tuple[np.ndarray, str]] | None) -> list[Any]:
        """x̂ (and f̂) update, δ form (Integrate) or q form (Affine) per ``operator``."""
        if operator == "delta":
            ops: list[Any] = [Affine("dxh", ((Ad, "xh"), (Bd, u_sig), (Bt, "tau"), *fault_term,
                                             (L, "e")), group="observer",
                                     label="δx̂ = A x̂ + B u + B_t τ_a + E f̂ + L e")]
            if fault_rate is not None:
                ops.append(Affine("dfh", tuple(fault_rate), group="observer", label="δf̂"))
            ops.append(Integrate("xh", "dxh", T, group="observer"))
            if fault_rate is not None:
                ops.append(Integrate("fh", "dfh", T, group="observer"))
            return ops
        qt = [(T * M, nm) for M, nm in fault_term]
        ops = []
        if fault_rate is not None:  # compute f̂⁺ from the old values first
            ops.append(Affine("fh_next", ((eye1, "fh"), *[(T * M, nm) for M, nm in fault_rate]),
                              group="observer", label="f̂⁺ = f̂ + T δf̂"))
        ops.append(Affine("xh", ((q.A, "xh"), (q.B, u_sig), (q.Bt, "tau"), *qt, (T * L, "e")),
                          group="observer",
                          label="x̂⁺ = A_q x̂ + B_q u + B_tq τ_a + E_q f̂ + T L e"))
        if fault_rate is not None:
            ops.append(Assign("fh", "fh_next", group="observer"))
        return ops

    # where each gain sits in the program (codegen.linearize.read_gains reads them back):
    # gain = (coefficient of input ``inp`` in the op writing ``out`` − offset) · scale
    xo, fo, sc = ("xh", "fh_next", 1.0 / T) if operator == "q" else ("dxh", "dfh", 1.0)
    meta["gain_terms"] = {"L": (xo, "e", sc, 0.0)}

    if scheme == "5.3" and controller != "minimax" or controller == "classic-mpc":
        # Theorem 5.1 observer + MPC with fault estimate (§5.3); classic MPC: same without f̂
        p_terms = [(_place(n_p, ix, n), "xh"), (_place(n_p, iu, 1), "u_prev"),
                   (_place(n_p, ir, 1), "r"), tau_p]
        states = [State("xh", np.zeros((n, 1))), State("u_prev", np.zeros((1, 1)), s.u_max)]
        fterm: list[tuple[np.ndarray, str]] = []
        frate = None
        if fault_info:
            Gam = _gain(gains, "Gamma", (1, 1))
            th = _gain(gains, "theta", (1, 1))
            p_terms.append((_place(n_p, iff, 1), "fh"))
            states.append(State("fh", np.zeros((1, 1))))
            fterm = [(Ed, "fh")]
            frate = [(th, "fh"), (-Gam, "e")]
            meta["gain_terms"].update(Gamma=(fo, "e", -sc, 0.0),
                                      theta=(fo, "fh", sc, 1.0 if operator == "q" else 0.0))
        ops = [e_op, Affine("p", tuple(p_terms), group="mpc", label="p = [x̂; u_prev; r; f̂]"),
               QPSolve("u", "p", qp, hold="u_prev"), *observer_ops("u", fterm, frate),
               Assign("u_prev", "u", group="mpc")]
        return Program(inputs, tuple(states), tuple(ops), ("u",), T, operator, name=title,
                       meta=meta)

    # scheme 5.4 structure (also minimax): nominal MPC + FTC law + fault-estimation observer
    K = _gain(gains, "K", (1, n))
    fgain_name = "H" if controller == "minimax" else "G"
    states = [State("xn", np.zeros((n, 1))), State("un_prev", np.zeros((1, 1)), s.u_max),
              State("xh", np.zeros((n, 1))), State("u_prev", np.zeros((1, 1)), s.u_max)]
    ops: list[Any] = [e_op,
                      Affine("p", ((_place(n_p, ix, n), "xn"), (_place(n_p, iu, 1), "un_prev"),
                                   (_place(n_p, ir, 1), "r"), tau_p), group="mpc",
                             label="p = [x_nom; u_prev_nom; r; 0; τ_a]"),
                      QPSolve("un", "p", qp, hold="un_prev")]
    Gf = _gain(gains, fgain_name, (1, 1))
    states.append(State("fh", np.zeros((1, 1))))
    ops += [Affine("u_raw", ((K, "xn"), (-K, "xh"), (eye1, "un"), (-eye1, "fh")),
                   group="ftc", label="u_f = K(x − x̂_f) + u − f̂ (5-41)")]
    fterm, frate = [(Ed, "fh")], [(Gf, "e")]
    meta["gain_terms"].update({"K": ("u_raw", "xh", -1.0, 0.0), fgain_name: (fo, "e", sc, 0.0)})
    ops += [Affine("du", ((eye1, "u_raw"), (-eye1, "u_prev")), group="ftc"),
            Clamp("du", "du", -s.du_max, s.du_max, group="ftc", label="|Δu| ≤ Δu_max"),
            Affine("u", ((eye1, "u_prev"), (eye1, "du")), group="ftc"),
            Clamp("u", "u", -s.u_max, s.u_max, group="ftc", label="|u| ≤ u_max")]
    # nominal model (5-38) driven by the nominal MPC move
    if operator == "delta":
        ops += [Affine("dxn", ((Ad, "xn"), (Bd, "un"), (Bt, "tau")), group="mpc",
                       label="δx = A x + B u_nom + B_t τ_a"),
                Integrate("xn", "dxn", T, group="mpc")]
    else:
        ops += [Affine("xn", ((q.A, "xn"), (q.B, "un"), (q.Bt, "tau")), group="mpc",
                       label="x⁺ = A_q x + B_q u_nom + B_tq τ_a")]
    ops += observer_ops("u", fterm, frate)
    ops += [Assign("un_prev", "un", group="mpc"), Assign("u_prev", "u", group="ftc")]
    return Program(inputs, tuple(states), tuple(ops), ("u",), T, operator, name=title, meta=meta)
