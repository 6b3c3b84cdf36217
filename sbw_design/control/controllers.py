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
  u_f = K(x − x̂_f) + u − f̂, saturated to |u_f| ≤ u_max, |Δu_f| ≤ Δu_max.  The nominal model
  and observer states are clamped in place to declared limits (sbw_design.control.limits:
  2 × their bounded-input reachability bound, the nominal angle 2 × ANGLE_MAX) that
  do not bind in normal operation; they make the generated C's state box invariant.
* ``q-mpc``: the same controller realised with the shift model (A_q = I + T A_δ, L_q = T L, …)
  and the increment-form q-MPC; identical in exact arithmetic.
* ``classic-mpc``: δ-MPC without fault information (observer with L only, f̂ ≡ 0); its
  observer state is clamped in place to declared limits as the scheme-5.4 observer's is.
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
from sbw_design.control import limits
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

    ``model``: the δ model at the controller's T, m inputs, p outputs, q fault columns (E);
    ``gains``: named gain matrices as in gain files (δ-domain, the contract of
    lmi.certificate; shapes from the theorem registry: L (n,p), Γ (q,p), θ (1,1) for 5.1;
    K (m,n), L (n,p), G or H (m,p) for 5.2/5.3).  Program inputs y (p), r (p), τ_a (columns of
    B_t); output u (m).  Units: y, r in rad; u in V.
    """
    from sbw_design.control.ch4.factory import CH4_CONTROLLERS

    if controller in CH4_CONTROLLERS:
        raise InputError("--controller", f"{controller} is a Chapter 4 closed-loop object, not a "
                         "controller program: it runs in simulation (sbw-design simulate); "
                         f"programs and C exist for {', '.join(CONTROLLERS)}")
    check_names(controller, scheme)
    s = settings or MPCSettings()
    dims = theorems.Dims.of(model)
    meta = {"controller": controller, "scheme": scheme, "settings": s.to_dict()}
    if controller == "pd":
        return _pd_program(model, s, pd or PDGains(), dims, meta)
    title = name or f"{controller}-{scheme}"
    gains = dict(gains or {})
    parts = _Parts.make(controller, model, s, dims, gains)
    meta["gain_terms"] = {"L": (parts.xo, "e", parts.sc, 0.0)}
    if scheme == "5.3" and controller != "minimax" or controller == "classic-mpc":
        states, ops = _scheme53_ops(parts, gains, meta)
    else:
        states, ops = _scheme54_ops(parts, gains, meta)
    return Program(parts.inputs, tuple(states), tuple(ops), ("u",), model.T, parts.operator,
                   name=title, meta=meta)


def _pd_program(model: DeltaModel, s: MPCSettings, pdg: PDGains, dims: theorems.Dims,
                meta: dict[str, Any]) -> Program:
    """PD comparator u = k_p e + k_d (e − e_prev)/T, e = r − y (Table 5-3), one loop per
    output; needs as many inputs as outputs (m = p, input i driven by output i)."""
    if dims.m != dims.p:
        raise InputError("--controller", f"pd pairs input i with output i: it needs m = p, the "
                         f"plant has m = {dims.m}, p = {dims.p}")
    T, Ip = model.T, np.eye(dims.p)
    u_max = s.vector("u_max", dims.m).reshape(-1, 1)
    ops = [
        Affine("e", ((Ip, "r"), (-Ip, "y")), group="ftc", label="e = r − y"),
        Affine("u_raw", (((pdg.kp + pdg.kd / T) * Ip, "e"), (-pdg.kd / T * Ip, "e_prev")),
               group="ftc", label="u = kp e + kd (e − e_prev)/T"),
        Clamp("u", "u_raw", -u_max, u_max, group="ftc", label="|u| ≤ u_max"),
        Assign("e_prev", "e", group="ftc"),
    ]
    states = (State("e_prev", np.zeros((dims.p, 1)), 2 * ANGLE_MAX),)
    meta["pd"] = {"kp": pdg.kp, "kd": pdg.kd}
    inputs = (Input("y", dims.p, ANGLE_MAX), Input("r", dims.p, ANGLE_MAX))
    return Program(inputs, states, tuple(ops), ("u",), T, "delta", name="pd", meta=meta)


@dataclass(frozen=True)
class _Parts:
    """What both MPC schemes share: the model, the QP and its parameter placement, the
    observer output error op and the realisation (δ form or shift form)."""

    model: DeltaModel
    settings: MPCSettings
    dims: theorems.Dims
    operator: str
    qp: CondensedQP
    L: np.ndarray
    inputs: tuple[Input, ...]
    xo: str
    fo: str
    sc: float

    @staticmethod
    def make(controller: str, model: DeltaModel, s: MPCSettings, dims: theorems.Dims,
             gains: dict[str, np.ndarray]) -> _Parts:
        operator = "q" if controller == "q-mpc" else "delta"
        qp = condensed_qp(model, operator, s, with_tau=True,
                          fault_info=controller != "classic-mpc")
        nt = model.Bt.shape[1]
        inputs = (Input("y", dims.p, ANGLE_MAX), Input("r", dims.p, ANGLE_MAX),
                  Input("tau", nt, TAU_MAX))
        xo, fo, sc = ("xh", "fh_next", 1.0 / model.T) if operator == "q" else ("dxh", "dfh", 1.0)
        return _Parts(model, s, dims, operator, qp, _gain(gains, "L", (dims.n, dims.p)),
                      inputs, xo, fo, sc)

    def place(self, name: str) -> np.ndarray:
        """Selection matrix putting a signal into its slice of p."""
        sl = self.qp.slice_of(name)
        return _place(self.qp.np_, sl.start, sl.stop - sl.start)

    def state_limits(self, u_sig: str, states: tuple[State, ...], ops: list[Any], what: str,
                     C: np.ndarray | None = None) -> list[Clamp]:
        """In-place clamps of ``states`` of a subsystem driven by ``u_sig`` (within [u_min,
        u_max]), y and τ_a at their declared limits (:mod:`sbw_design.control.limits`)."""
        lows = self.settings.vector("u_min", self.dims.m)
        um = max(float(self.u_max() or 0.0), float(np.max(np.abs(lows))))
        ins = (Input(u_sig, self.dims.m, um), *(i for i in self.inputs if i.name != "r"))
        lims = limits.subsystem_limits(ins, states, ops, C, ANGLE_MAX)
        return limits.limit_ops(lims, "mpc" if what == "nominal model" else "observer", what)

    def e_op(self) -> Affine:
        return Affine("e", ((np.eye(self.dims.p), "y"), (-self.model.C, "xh")),
                      group="observer", label="e = y − C x̂")

    def u_max(self) -> float | None:
        """Fixed-point range of a u signal: the largest input limit."""
        return float(np.max(self.settings.vector("u_max", self.dims.m)))

    def observer_ops(self, u_sig: str, fault_term: list[tuple[np.ndarray, str]],
                     fault_rate: list[tuple[np.ndarray, str]] | None, nf: int) -> list[Any]:
        """x̂ (and f̂, nf entries) update, δ form (Integrate) or q form (Affine)."""
        md, T, L = self.model, self.model.T, self.L
        if self.operator == "delta":
            ops: list[Any] = [Affine("dxh", ((md.A, "xh"), (md.B, u_sig), (md.Bt, "tau"),
                                             *fault_term, (L, "e")), group="observer",
                                     label="δx̂ = A x̂ + B u + B_t τ_a + E f̂ + L e")]
            if fault_rate is not None:
                ops.append(Affine("dfh", tuple(fault_rate), group="observer", label="δf̂"))
            ops.append(Integrate("xh", "dxh", T, group="observer"))
            if fault_rate is not None:
                ops.append(Integrate("fh", "dfh", T, group="observer"))
            return ops
        q = md.shift()
        qt = [(T * M, nm) for M, nm in fault_term]
        ops = []
        if fault_rate is not None:  # compute f̂⁺ from the old values first
            ops.append(Affine("fh_next", ((np.eye(nf), "fh"),
                                          *[(T * M, nm) for M, nm in fault_rate]),
                              group="observer", label="f̂⁺ = f̂ + T δf̂"))
        ops.append(Affine("xh", ((q.A, "xh"), (q.B, u_sig), (q.Bt, "tau"), *qt, (T * L, "e")),
                          group="observer",
                          label="x̂⁺ = A_q x̂ + B_q u + B_tq τ_a + E_q f̂ + T L e"))
        if fault_rate is not None:
            ops.append(Assign("fh", "fh_next", group="observer"))
        return ops


def _scheme53_ops(pt: _Parts, gains: dict[str, np.ndarray], meta: dict[str, Any]):
    """Theorem 5.1 observer (5-3) + MPC with the fault estimate (§5.3); classic MPC: the same
    without f̂ (observer with L only)."""
    d, E = pt.dims, pt.model.E
    fault_info = meta["controller"] != "classic-mpc"
    p_terms = [(pt.place("x"), "xh"), (pt.place("u_prev"), "u_prev"), (pt.place("r"), "r"),
               (pt.place("tau_a"), "tau")]
    states = [State("xh", np.zeros((d.n, 1))),
              State("u_prev", np.zeros((d.m, 1)), pt.u_max())]
    fterm: list[tuple[np.ndarray, str]] = []
    frate = None
    if fault_info:
        Gam = _gain(gains, "Gamma", (d.q, d.p))
        th = _gain(gains, "theta", (1, 1))
        p_terms.append((pt.place("f_hat"), "fh"))
        states.append(State("fh", np.zeros((d.q, 1))))
        fterm = [(E, "fh")]
        frate = [(float(th[0, 0]) * np.eye(d.q), "fh"), (-Gam, "e")]
        theta_term: tuple[Any, ...] = (pt.fo, "fh", pt.sc, 1.0 if pt.operator == "q" else 0.0)
        meta["gain_terms"].update(Gamma=(pt.fo, "e", -pt.sc, 0.0),
                                  theta=theta_term + (("scalar",) if d.q > 1 else ()))
    observer = pt.observer_ops("u", fterm, frate, d.q)
    # classic MPC: its observer update has ρ(|M|) > 1 (no axis-aligned box is one-step
    # invariant), so x̂ gets declared limits as the scheme-5.4 observer does
    lims = (pt.state_limits("u", (states[0],), [pt.e_op(), *observer], "observer")
            if not fault_info else [])
    ops = [pt.e_op(), Affine("p", tuple(p_terms), group="mpc", label="p = [x̂; u_prev; r; f̂]"),
           QPSolve("u", "p", pt.qp, hold="u_prev"), *observer, *lims,
           Assign("u_prev", "u", group="mpc")]
    return states, ops


def _scheme54_ops(pt: _Parts, gains: dict[str, np.ndarray], meta: dict[str, Any]):
    """Scheme 5.4 (also minimax): nominal MPC on the nominal model (5-38), the FTC law (5-41)
    u_f = K(x − x̂_f) + u − f̂ with per-input saturation of u_f and Δu_f, and the
    fault-estimation observer (5-40) with f̂ in the m input channels (E = B); each state of
    the nominal model and of the observer clamped in place to its declared limit."""
    d, md, s = pt.dims, pt.model, pt.settings
    n, m = d.n, d.m
    if md.E.shape[1] != m:
        raise InputError("plant.E", f"scheme 5.4 estimates one fault per input: E needs {m} "
                         f"columns, has {md.E.shape[1]}")
    K = _gain(gains, "K", (m, n))
    fgain_name = "H" if meta["controller"] == "minimax" else "G"
    Gf = _gain(gains, fgain_name, (m, d.p))
    Im = np.eye(m)
    um = pt.u_max()
    states = [State("xn", np.zeros((n, 1))), State("un_prev", np.zeros((m, 1)), um),
              State("xh", np.zeros((n, 1))), State("u_prev", np.zeros((m, 1)), um),
              State("fh", np.zeros((m, 1)))]
    ops: list[Any] = [pt.e_op(),
                      Affine("p", ((pt.place("x"), "xn"), (pt.place("u_prev"), "un_prev"),
                                   (pt.place("r"), "r"), (pt.place("tau_a"), "tau")),
                             group="mpc", label="p = [x_nom; u_prev_nom; r; 0; τ_a]"),
                      QPSolve("un", "p", pt.qp, hold="un_prev"),
                      Affine("u_raw", ((K, "xn"), (-K, "xh"), (Im, "un"), (-Im, "fh")),
                             group="ftc", label="u_f = K(x − x̂_f) + u − f̂ (5-41)")]
    meta["gain_terms"].update({"K": ("u_raw", "xh", -1.0, 0.0),
                               fgain_name: (pt.fo, "e", pt.sc, 0.0)})
    du_hi, u_hi = (s.vector(k, m).reshape(-1, 1) for k in ("du_max", "u_max"))
    ops += [Affine("du", ((Im, "u_raw"), (-Im, "u_prev")), group="ftc"),
            Clamp("du", "du", -du_hi, du_hi, group="ftc", label="|Δu| ≤ Δu_max"),
            Affine("u", ((Im, "u_prev"), (Im, "du")), group="ftc"),
            Clamp("u", "u", -u_hi, u_hi, group="ftc", label="|u| ≤ u_max")]
    if pt.operator == "delta":
        nominal: list[Any] = [Affine("dxn", ((md.A, "xn"), (md.B, "un"), (md.Bt, "tau")),
                                     group="mpc", label="δx = A x + B u_nom + B_t τ_a"),
                              Integrate("xn", "dxn", md.T, group="mpc")]
    else:
        q = md.shift()
        nominal = [Affine("xn", ((q.A, "xn"), (q.B, "un"), (q.Bt, "tau")), group="mpc",
                          label="x⁺ = A_q x + B_q u_nom + B_tq τ_a")]
    observer = pt.observer_ops("u", [(md.E, "fh")], [(Gf, "e")], m)
    ops += nominal + pt.state_limits("un", states[:1], nominal, "nominal model", md.C)
    ops += observer + pt.state_limits("u", (states[2], states[4]), [pt.e_op(), *observer],
                                      "observer")
    ops += [Assign("un_prev", "un", group="mpc"), Assign("u_prev", "u", group="ftc")]
    return states, ops
