"""Word-length study: the same controller in δ and q form, float64 and fixed point (Tables 5-1,
5-2, 5-4; thesis §5.3.3, §5.4.4, §5.5.3; protocol in docs/wordlength.md).

Protocol (spec ch5-thm52.md §5.4; choices where the thesis is silent are documented):

1. One controller, two realisations: :func:`build_pair` assembles the scheme's controller
   (``5.3``: Theorem 5.1 observer + δ-MPC; ``5.4``: Theorem 5.2 observer + FTC law (5-41) +
   nominal δ-MPC; ``5.5``: the same structure with the Theorem 5.3 gains, minimax QP = nominal QP
   because only the input is constrained) once with δ coefficients (A_δ, B_δ, L, …, δ⁻¹ as
   ``x ← x + T·δx``) and once with q coefficients (A_q = I + T A_δ, L_q = T L, …), the same
   gains for both; the QP is realised as the closed-form unconstrained move plus saturation
   (default, :func:`unconstrained_law`), the same move evaluated the thesis's way through the
   free response (:func:`prediction_law`), or the embedded dual fast-gradient method
   (:func:`codegen.program.expand_qp`).
2. Float reference: each program runs in float64 on the closed loop (plant, vehicle, fault in
   float64, :func:`sbw_design.sim.closedloop.simulate_loop`), recording the range of every signal.
3. Fixed point: for each word length W the program is planned with :func:`codegen.fixed.plan_fixed`
   from those ranges (per-matrix Q formats, ``mode`` ``coefficients`` = coefficient word W with
   signals/states/accumulators at min(2W, 62) bits; ``all`` = everything at W; ``quantize``
   picks the op groups run in integers) and run by :class:`codegen.fixed.FixedController` on the
   *same* closed loop (plant in float64).
4. Rows per (operator, W): ``rmse_vs_float`` = RMSE of δ_f between the fixed and the float run
   of the same operator [rad]; ``rmse_tracking`` = RMSE of r − δ_f of the fixed run [rad];
   ``overflows`` (and all counters); ``stable``/``rho``: :func:`closed_loop_radius` of the
   quantised loop; ``fragility``: the LMI certificate re-run with the quantised gains
   (:func:`fragility`).

Everything here is a pure function of its arguments (plus the small closed-loop adapter class);
no global state.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from codegen.exceptions import FixedPointError
from codegen.fixed import (
    COEF_SCALINGS,
    ROUNDINGS,
    AffinePlan,
    FixedConfig,
    FixedController,
    FixedPlan,
    FloatOpPlan,
    IntegratePlan,
    plan_fixed,
)
from codegen.floateval import FloatController
from codegen.program import (
    Affine,
    Assign,
    Clamp,
    Integrate,
    Loop,
    Program,
    QPSolve,
    expand_qp,
)
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import DEFAULT_ITERS
from sbw_design.control.controllers import build_program
from sbw_design.errors import InputError
from sbw_design.model.delta import DeltaModel, c2delta, check_T
from sbw_design.sim.closedloop import RunResult, simulate_loop

__all__ = [
    "OPERATORS", "SCHEMES", "MODES", "QUANTIZE", "DEFAULT_BITS", "SWEEP_BITS",
    "DEFAULT_QP_ITERS", "THESIS_TABLE", "StudyConfig", "Study", "LoopAdapter", "build_pair",
    "fixed_config", "float_reference", "fixed_adapter", "closed_loop_matrix", "LAWS",
    "unconstrained_law", "prediction_law", "prediction_matrices", "STABLE_MARGIN",
    "closed_loop_radius", "quantised_gains", "fragility", "run_study", "min_bits", "sweep",
    "thesis_rows", "markdown_table", "sweep_figure", "check_bits", "prepare", "evaluate",
]

OPERATORS = ("delta", "q")
SCHEMES = ("5.3", "5.4", "5.5")
MODES = ("coefficients", "all")
QUANTIZE = ("all", "observer", "mpc")
LAWS = ("unconstrained", "prediction", "embedded")
DEFAULT_BITS = (4, 8, 12, 16)
SWEEP_BITS = tuple(range(4, 25))
#: embedded dual-FGM iterations with ``law="embedded"`` (docs/wordlength.md §2): the method
#: ``sbw-design codegen`` emits (mpc_qp.solvers.DEFAULT_ITERS, momentum restart every
#: DEFAULT_RESTART); the float reference runs the same method, so rmse_vs_float isolates
#: quantisation.
DEFAULT_QP_ITERS = DEFAULT_ITERS
THESIS_TABLE = {"5.3": "5-1", "5.4": "5-2", "5.5": "5-4"}
#: δ-margin 1 − ρ below which a loop counts as not δ-stable (a mode on the unit circle to
#: rounding, e.g. an observer frozen by T quantised to 0, is not asymptotically stable)
STABLE_MARGIN = 1e-9
#: the controller (and scheme) each study scheme builds (build_pair); its theorem comes from
#: the theorem registry
_CONTROLLER = {"5.3": ("delta-mpc", "5.3"), "5.4": ("delta-mpc", "5.4"), "5.5": ("minimax", "5.4")}
_GROUPS = {"all": None, "observer": frozenset({"observer"}), "mpc": frozenset({"mpc"})}


def check_bits(bits: Iterable[Any], field_name: str = "--bits") -> tuple[int, ...]:
    """Word lengths as ints in 2…64 (InputError naming ``field_name`` otherwise)."""
    out = []
    for b in bits:
        try:
            v = int(str(b).strip())
        except ValueError:
            raise InputError(field_name, f"{b!r} is not an integer number of bits") from None
        if not 2 <= v <= 64:
            raise InputError(field_name, f"word length {v} outside 2…64 bits")
        out.append(v)
    if not out:
        raise InputError(field_name, "no word lengths given")
    return tuple(dict.fromkeys(out))


@dataclass(frozen=True)
class StudyConfig:
    """Settings of one word-length study (units: T, duration in s; tol in rad).

    ``scenario``: fault name of the scheme's section (default f3, the gradual loss of
    effectiveness: the thesis does not say which fault its tables used). ``rounding``: the
    fxpmath-named mode of every store and constant (default ``around``: the spec protocol's
    round(v·2^F)). ``law``: MPC move realisation, ``unconstrained`` (the thesis's closed-form
    optimal solution (5-36)/(5-69) with the constraints by saturation, :func:`unconstrained_law`)
    ``prediction`` (the same closed form evaluated the thesis's way, free response first:
    :func:`prediction_law`) or ``embedded`` (dual fast gradient, ``qp_iters`` iterations);
    float reference and fixed
    runs use the same realisation, so rmse_vs_float isolates quantisation. ``Ny``: prediction
    horizon, default round(0.2 s / T) (the thesis's window "within 0.2 s the driver's intention
    doesn't change", Ny·T = 0.2 s: Ny = 20 at T = 0.01; with Ny = 20 at T = 0.001 the
    unconstrained loop is not stable, ρ ≈ 1.0038); ``Nu``: control horizon (thesis 4).
    ``split_p``: with the unconstrained law, give each source of the MPC parameter vector p its
    own Q format (:func:`unconstrained_law`).
    """

    plant: str = "sbw2"
    T: float = 0.01
    bits: tuple[int, ...] = DEFAULT_BITS
    scheme: str = "5.4"
    scenario: str = "f3"
    mode: str = "coefficients"
    quantize: str = "all"
    duration: float = 10.0
    Ny: int | None = None
    Nu: int = 4
    law: str = "unconstrained"
    split_p: bool = False
    qp_iters: int = DEFAULT_QP_ITERS
    rounding: str = "around"
    overflow: str = "saturate"
    margin_bits: int = 1
    coef_scaling: str = "matrix"
    fragility: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "T", check_T(self.T, "--T"))
        object.__setattr__(self, "bits", check_bits(self.bits))
        for name, allowed, flag in (("scheme", SCHEMES, "--scheme"), ("mode", MODES, "--mode"),
                                    ("quantize", QUANTIZE, "--quantize"),
                                    ("law", LAWS, "--law"),
                                    ("rounding", ROUNDINGS, "--rounding"),
                                    ("overflow", ("saturate", "wrap"), "--overflow"),
                                    ("coef_scaling", COEF_SCALINGS, "--coef-scaling")):
            if getattr(self, name) not in allowed:
                raise InputError(flag, f"must be one of {', '.join(allowed)}, got "
                                       f"{getattr(self, name)!r}")
        d = float(self.duration)
        if not (math.isfinite(d) and d > 0):
            raise InputError("--duration", f"must be a finite number > 0 s, got {self.duration}")
        object.__setattr__(self, "duration", d)
        if isinstance(self.qp_iters, bool) or int(self.qp_iters) != self.qp_iters \
                or not 1 <= self.qp_iters <= 10000:
            raise InputError("--qp-iters", f"must be an integer in 1…10000, got {self.qp_iters}")
        object.__setattr__(self, "qp_iters", int(self.qp_iters))
        ny = max(1, int(round(0.2 / self.T))) if self.Ny is None else self.Ny
        for name, v in (("--Ny", ny), ("--Nu", self.Nu)):
            if isinstance(v, bool) or int(v) != v or not 1 <= v <= 2000:
                raise InputError(name, f"must be an integer in 1…2000, got {v!r}")
        if self.Nu > ny:
            raise InputError("--Nu", f"must not exceed Ny = {ny}, got {self.Nu}")
        object.__setattr__(self, "Ny", int(ny))
        object.__setattr__(self, "Nu", int(self.Nu))

    @property
    def mpc_settings(self) -> MPCSettings:
        """Thesis MPC settings (λ = 1, |u| ≤ 2.5 V, |Δu| ≤ 0.2 V) with this Ny, Nu."""
        return MPCSettings(Ny=int(self.Ny or 20), Nu=self.Nu)

    @property
    def section(self) -> str:
        return self.scheme

    @property
    def theorem(self) -> str:
        from sbw_design.control.controllers import required_theorem

        return str(required_theorem(*_CONTROLLER[self.scheme]))

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["bits"] = list(self.bits)
        d["theorem"] = self.theorem
        d["section"] = self.section
        return d


# --------------------------------------------------------------------------------------------
# controllers
# --------------------------------------------------------------------------------------------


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
    eye1 = np.eye(1)
    drop: set[str] = set()
    for k, op in enumerate(program.ops):
        if not isinstance(op, QPSolve):
            ops.append(op)
            continue
        d = embedded_matrices(op.qp, 1)
        Ku = np.asarray(d.Ku_p, dtype=float).reshape(1, -1)
        e = np.zeros((1, Ku.shape[1]))
        e[0, int(d.i_uprev)] = 1.0
        src = None
        if split_p and op.p in builders and builders[op.p].bias is None:
            src = builders[op.p].terms
            if readers.get(op.p, 0) == 1:  # only the QP reads p
                drop.add(op.p)
        u1, dd, g = f"qp{k}_u1", f"qp{k}_d", op.group
        ops += [Affine(u1, _split_terms(Ku, src, op.p), group=g,
                       label="mpc: u = Ku_p p (unconstrained)"),
                Clamp(u1, u1, d.u_min, d.u_max, group=g, label="mpc: u in [u_min, u_max]"),
                Affine(dd, ((eye1, u1), *_split_terms(-e, src, op.p)), group=g,
                       label="mpc: du = u − u_prev"),
                Clamp(dd, dd, d.du_min, d.du_max, group=g, label="mpc: du in [du_min, du_max]"),
                Affine(op.out, (*_split_terms(e, src, op.p), (eye1, dd)), group=g,
                       label="mpc: u = u_prev + du")]
    ops = [op for op in ops if not (isinstance(op, Affine) and op.out in drop)]
    return replace(program, ops=tuple(ops),
                   meta={**program.meta, "qp_law": "unconstrained", "split_p": split_p})


def prediction_matrices(qp: Any, model: DeltaModel, operator: str
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(W_op, K_op, K_e) with u_unc = K_op (W_op p) + K_e p = Ku_p p (first unconstrained move).

    Sample domain (ch5-thm52.md §2.5): y − r = G_u U + C_c p, J = ‖G_u U + C_c p‖² +
    λ‖D U + E_e p‖², so u = −e₀ᵀ H_s⁻¹ (G_uᵀ C_c p + λ Dᵀ E_e p), H_s = G_uᵀG_u + λDᵀD, and
    K_s = −e₀ᵀ H_s⁻¹ G_uᵀ acts on the free response. ``q``: W_q = C_c (output samples
    y(t_{k+j}) − r, entries C A_q^j = O(1)), K_q = K_s. ``delta``: the thesis's δ-derivative
    free response w = [δ⁰(y − r); δ¹y; …; δ^{Ny}y] (5-19)/(5-44): rows C A_δ^j for x̂,
    [0; C E_δ; C A_δ E_δ; …] for f̂ (and B_t for τ_a), −e₀ for r, built from powers of A_δ
    (entries up to ‖A_δ‖^{Ny}), and K_δ = K_s Γ_{Ny} (binomial, entries C(j,i) T^i), since
    samples = Γ_{Ny} · δ-derivatives (5-46).
    """
    pr = qp.pred
    if pr is None:
        raise InputError("--law", "the QP carries no sample prediction (prediction law n/a)")
    Gu, Cc, Ee, D, lam = pr.Gu, pr.Cc, pr.Ee, pr.D, qp.lam
    Hs = Gu.T @ Gu + lam * D.T @ D
    e0 = np.zeros((1, Hs.shape[0]))
    e0[0, 0] = 1.0
    Ks = -e0 @ np.linalg.solve(Hs, Gu.T)
    Ke = -e0 @ np.linalg.solve(Hs, lam * D.T @ Ee)
    if operator == "q":
        return np.array(Cc, dtype=float), Ks, Ke
    from mpc_qp.condensed import binomial_matrix

    Ny = qp.Ny
    Ad, Cd = model.A, model.C
    Wd = np.zeros_like(Cc, dtype=float)
    sl = {name: slice(a, b) for name, a, b in qp.p_layout}
    cols = {"f_hat": model.E, "tau_a": model.Bt}
    Ap = np.eye(Ad.shape[0])
    for j in range(Ny + 1):
        Wd[j, sl["x"]] = (Cd @ Ap)[0]
        if j >= 1:
            for name, Bm in cols.items():
                if name in sl:
                    Wd[j, sl[name]] = (Cd @ np.linalg.matrix_power(Ad, j - 1) @ Bm)[0]
        Ap = Ap @ Ad
    Wd[0, sl["r"]] = -1.0
    return Wd, Ks @ binomial_matrix(Ny, model.T), Ke


def prediction_law(program: Program, model: DeltaModel) -> Program:
    """``program`` with every QPSolve replaced by the closed-form move computed the thesis's
    way (:func:`prediction_matrices`, operator of the program) plus saturation::

        w = W_op p;  u1 = clamp(K_op w + K_e p, u_min, u_max);
        d = clamp(u1 − u_prev, du_min, du_max);  u = u_prev + d
    """
    if not any(isinstance(op, QPSolve) for op in program.ops):
        return program
    ops: list[Any] = []
    eye1 = np.eye(1)
    what = "δ-derivatives" if program.operator == "delta" else "samples"
    for k, op in enumerate(program.ops):
        if not isinstance(op, QPSolve):
            ops.append(op)
            continue
        qp = op.qp
        Wm, Km, Ke = prediction_matrices(qp, model, program.operator)
        e = np.zeros((1, Wm.shape[1]))
        e[0, qp.slice_of("u_prev").start] = 1.0
        w, u1, dd, g = f"qp{k}_w", f"qp{k}_u1", f"qp{k}_d", op.group
        ops += [Affine(w, ((Wm, op.p),), group=g, label=f"mpc: free response w = W p ({what})"),
                Affine(u1, ((Km, w), (Ke, op.p)), group=g, label="mpc: u = K w + K_e p"),
                Clamp(u1, u1, qp.u_min, qp.u_max, group=g, label="mpc: u in [u_min, u_max]"),
                Affine(dd, ((eye1, u1), (-e, op.p)), group=g, label="mpc: du = u − u_prev"),
                Clamp(dd, dd, qp.du_min, qp.du_max, group=g, label="mpc: du in [du_min, du_max]"),
                Affine(op.out, ((e, op.p), (eye1, dd)), group=g, label="mpc: u = u_prev + du")]
    return replace(program, ops=tuple(ops), meta={**program.meta, "qp_law": "prediction"})


def build_pair(model: DeltaModel, gains: Mapping[str, np.ndarray], scheme: str, *,
               settings: MPCSettings | None = None, law: str = "unconstrained",
               qp_iters: int = DEFAULT_QP_ITERS, split_p: bool = False) -> dict[str, Program]:
    """The scheme's controller as {"delta": Program, "q": Program}, the QP realised by ``law``
    (:func:`unconstrained_law` or the embedded method, :func:`codegen.program.expand_qp`).

    ``gains``: δ-domain gains of the scheme's theorem (5.1: L, Gamma, theta; 5.2: K, L, G;
    5.3: K, L, H). Scheme 5.5's q form is the scheme-5.4 q controller with G = H (the minimax QP
    equals the nominal one when only the input is constrained, sbw_design.control.controllers).
    """
    g = {k: np.asarray(v, dtype=float) for k, v in gains.items()}
    if scheme == "5.3":
        progs = {"delta": build_program("delta-mpc", model, g, scheme="5.3", settings=settings),
                 "q": build_program("q-mpc", model, g, scheme="5.3", settings=settings)}
    elif scheme == "5.4":
        progs = {"delta": build_program("delta-mpc", model, g, scheme="5.4", settings=settings),
                 "q": build_program("q-mpc", model, g, scheme="5.4", settings=settings)}
    elif scheme == "5.5":
        gq = {"K": g.get("K"), "L": g.get("L"), "G": g.get("H")}
        if any(v is None for v in gq.values()):
            raise InputError("gains", "scheme 5.5 needs Theorem 5.3 gains K, L, H")
        progs = {"delta": build_program("minimax", model, g, scheme="5.4", settings=settings),
                 "q": build_program("q-mpc", model, gq, scheme="5.4", settings=settings)}
    else:
        raise InputError("--scheme", f"must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    if law == "unconstrained":
        return {k: unconstrained_law(p, split_p) for k, p in progs.items()}
    if law == "prediction":
        return {k: prediction_law(p, model) for k, p in progs.items()}
    return {k: expand_qp(p, qp_iters) for k, p in progs.items()}


class LoopAdapter:
    """A float or fixed-point program evaluator as a closed-loop controller
    (``reset()``, ``step(y, r, tau_a) -> u`` [V], ``fault_estimate``, ``qp_failures``)."""

    def __init__(self, evaluator: FloatController | FixedController) -> None:
        self.evaluator = evaluator
        prog = evaluator.program
        self._has_f = "fh" in prog.state_names
        self._tau = "tau" in prog.input_names
        self.fault_estimate: float | None = 0.0 if self._has_f else None

    @property
    def qp_failures(self) -> int:
        return int(getattr(self.evaluator, "qp_failures", 0))

    @property
    def counters(self) -> dict[str, int]:
        """Fixed-point counters (empty for a float evaluator)."""
        return dict(getattr(self.evaluator, "counters", {}))

    def reset(self) -> None:
        self.evaluator.reset()
        self.fault_estimate = 0.0 if self._has_f else None

    def step(self, y: float, r: float, tau_a_meas: float = 0.0) -> float:
        args = (y, r, tau_a_meas) if self._tau else (y, r)
        u = float(np.asarray(self.evaluator.step(*args)).reshape(-1)[0])
        if self._has_f:
            self.fault_estimate = float(np.asarray(self.evaluator.value("fh")).reshape(-1)[0])
        return u


def fixed_config(word: int, mode: str = "coefficients", quantize: str = "all", *,
                 rounding: str = "around", overflow: str = "saturate",
                 margin_bits: int = 1, coef_scaling: str = "matrix") -> FixedConfig:
    """FixedConfig of the study: ``coefficients`` = W-bit coefficients, data path at
    min(2W, 62) bits; ``all`` = everything at W; ``quantize`` = op groups in integers;
    ``coef_scaling``: "matrix" (one Q format per coefficient matrix, the thesis protocol) or
    "element" (block floating point: every coefficient keeps W significant bits, as the C
    targets store them; codegen.fixed)."""
    if mode not in MODES:
        raise InputError("--mode", f"must be one of {', '.join(MODES)}, got {mode!r}")
    if quantize not in QUANTIZE:
        raise InputError("--quantize", f"must be one of {', '.join(QUANTIZE)}, got {quantize!r}")
    kw = dict(rounding=rounding, overflow=overflow, quantize_groups=_GROUPS[quantize],
              margin_bits=margin_bits, coef_scaling=coef_scaling)
    try:
        if mode == "all":
            if word > 62:
                raise InputError("--bits", f"--mode all needs W ≤ 62 (int64 evaluator), got {word}")
            return FixedConfig.all_at(word, **kw)
        return FixedConfig(word, **kw)
    except FixedPointError as exc:
        raise InputError("--bits", str(exc)) from None


def float_reference(plant: Any, program: Program, scenario: Any, *, T: float, duration: float,
                    section: str, seed: int | None = None) -> tuple[RunResult, dict[str, float]]:
    """Float64 closed-loop run of ``program`` and the max |value| of every signal."""
    fc = FloatController(program, track_ranges=True)
    res = simulate_loop(plant, LoopAdapter(fc), scenario, T=T, duration=duration,
                        section=section, seed=seed)
    return res, fc.ranges()


def fixed_adapter(program: Program, config: FixedConfig, ranges: Mapping[str, float]
                  ) -> tuple[LoopAdapter, FixedPlan]:
    """Closed-loop adapter around ``FixedController(plan_fixed(program, config, ranges))``
    (``program`` already QP-expanded, ``ranges`` from :func:`float_reference`)."""
    plan = plan_fixed(program, config, ranges)
    return LoopAdapter(FixedController(plan)), plan


# --------------------------------------------------------------------------------------------
# δ-stability of the quantised loop
# --------------------------------------------------------------------------------------------


def _term_value(t: Any) -> np.ndarray:
    """Represented value of a plan term: raw · 2^−(frac + block exponent)."""
    return np.ldexp(t.coef.astype(float), -(t.coef_q.frac + t.coef_exp))


def _represented_terms(op: Affine, p: AffinePlan) -> list[np.ndarray]:
    """The represented coefficient of each of ``op``'s terms, in ``op.terms`` order: with
    per-matrix scaling one plan term per program term; with element scaling a term is split
    into blocks (same input, disjoint entries), which sum back to the represented matrix."""
    if len(p.terms) == len(op.terms):
        return [_term_value(t) for t in p.terms]
    names = [n for _, n in op.terms]
    if len(set(names)) != len(names):  # pragma: no cover - the controllers never repeat one
        raise ValueError(f"op {op.out!r}: repeated input with split coefficient blocks")
    out = []
    for M, n in op.terms:
        acc = np.zeros(np.shape(M))
        for t in p.terms:
            if t.input == n:
                acc = acc + _term_value(t)
        out.append(acc)
    return out


def _lin_tree(program: Program, plan: FixedPlan | None) -> list[Any]:
    """Op tree for :func:`_controller_jacobian`: ("aff", out, [(Mj, Mv, inp, sched)], bias),
    ("int", state, rate, Tj, Tv), ("clamp", out, inp, lo, hi), ("copy", out, inp),
    ("loop", iters, body). ``Mj``/``Tj`` (Jacobian constants) are the represented (quantised)
    values for the fixed-domain ops of ``plan``; ``Mv``/``Tv``, biases and clamp bounds (the
    operating point) are always the program's float64 values."""
    ops_by_uid = {f.uid: f.op for f in program.flat()}

    def from_op(op: Any, p: Any = None) -> Any:
        if isinstance(op, Affine):
            Mj = (_represented_terms(op, p) if isinstance(p, AffinePlan)
                  else [M for M, _ in op.terms])
            return ("aff", op.out, [(mj, M, n, M.ndim == 1)
                                    for mj, (M, n) in zip(Mj, op.terms, strict=True)], op.bias)
        if isinstance(op, Integrate):
            Tj = (math.ldexp(float(p.T_int), -(p.T_q.frac + p.T_exp))
                  if isinstance(p, IntegratePlan) else op.T)
            return ("int", op.state, op.rate, Tj, op.T)
        if isinstance(op, Clamp):
            return ("clamp", op.out, op.inp, op.lo, op.hi)
        if isinstance(op, Assign):
            return ("copy", op.out, op.inp)
        raise TypeError(op)  # pragma: no cover

    def walk_prog(ops: Sequence[Any]) -> list[Any]:
        return [("loop", op.iters, walk_prog(op.body)) if isinstance(op, Loop) else from_op(op)
                for op in ops]

    if plan is None:
        return walk_prog(program.ops)

    def walk_plan(ops: Sequence[Any]) -> list[Any]:
        out = []
        for p in ops:
            if isinstance(p, tuple):
                out.append(("loop", p[2], walk_plan(p[3])))
            else:
                out.append(from_op(ops_by_uid[p.uid], p))
        return out

    return walk_plan(plan.ops)


def _controller_jacobian(program: Program, plan: FixedPlan | None
                         ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """One controller step linearised at the origin (states, y, r, τ_a all 0; forward-mode:
    a Clamp passes the derivative where its float64 input lies strictly inside the bounds,
    else 0, so the QP's dual projections give multipliers 0 and the input/rate clamps are
    inactive there): next states S and output row U over z = [states; inputs]."""
    names = [s.name for s in program.states] + list(program.input_names)
    sizes = [program.sizes[n] for n in names]
    nz = int(sum(sizes))
    J: dict[str, np.ndarray] = {}
    V: dict[str, np.ndarray] = {}
    off = 0
    for n, k in zip(names, sizes, strict=True):
        E = np.zeros((k, nz))
        E[:, off:off + k] = np.eye(k)
        J[n] = E
        V[n] = np.zeros((k, 1))
        off += k
    it = [0]

    def run(tree: list[Any]) -> None:
        for t in tree:
            kind = t[0]
            if kind == "aff":
                n_out = program.sizes[t[1]]
                acc = np.zeros((n_out, nz))
                val = np.zeros((n_out, 1)) if t[3] is None else np.array(t[3], dtype=float)
                for Mj, Mv, n, sch in t[2]:
                    if sch:
                        acc = acc + Mj[it[-1]] * J[n]
                        val = val + Mv[it[-1]] * V[n]
                    else:
                        acc = acc + Mj @ J[n]
                        val = val + Mv @ V[n]
                J[t[1]], V[t[1]] = acc, val
            elif kind == "int":
                J[t[1]] = J[t[1]] + t[3] * J[t[2]]
                V[t[1]] = V[t[1]] + t[4] * V[t[2]]
            elif kind == "clamp":
                v, lo, hi = V[t[2]], t[3], t[4]
                inside = ((v > lo) & (v < hi)).astype(float)
                J[t[1]] = inside * J[t[2]]
                V[t[1]] = np.minimum(np.maximum(v, lo), hi)
            elif kind == "copy":
                J[t[1]], V[t[1]] = J[t[2]], V[t[2]]
            else:
                it.append(0)
                for k in range(t[1]):
                    it[-1] = k
                    run(t[2])
                it.pop()

    run(_lin_tree(program, plan))
    S = np.vstack([J[s.name] for s in program.states])
    U = J[program.outputs[0]]
    return S, U, names


def closed_loop_matrix(program: Program, model: DeltaModel, plan: FixedPlan | None = None
                       ) -> np.ndarray:
    """One-step matrix Φ of the linear loop: ZOH plant x⁺ = A_q x + B_q u, y = C x (float64,
    the design model) with the controller linearised at the origin (:func:`_controller_jacobian`:
    clamps inactive, QP multipliers 0), its constants quantised as in ``plan`` (float64 if
    None); r and τ_a are exogenous and left out. State order [x; controller states]."""
    S, U, names = _controller_jacobian(program, plan)
    q = model.shift()
    Aq, Bq, C = q.A, q.B, q.C
    ns = sum(program.sizes[s.name] for s in program.states)
    iy = ns + list(program.input_names).index("y")
    Ss, Sy = S[:, :ns], S[:, iy:iy + 1]
    Us, Uy = U[:, :ns], U[:, iy:iy + 1]
    return np.block([[Aq + Bq @ Uy @ C, Bq @ Us], [Sy @ C, Ss]])


def closed_loop_radius(program: Program, model: DeltaModel, plan: FixedPlan | None = None
                       ) -> tuple[float, float]:
    """(ρ, δ-margin): ρ = spectral radius of :func:`closed_loop_matrix` = max |1 + Tλ| over the
    eigenvalues λ of the δ-form loop matrix A_cl = (Φ − I)/T; margin = 1 − ρ computed in the δ
    form (lmi.certificate.delta_margin). δ-stable ⇔ ρ < 1 ⇔ margin > 0."""
    from lmi.certificate import delta_margin

    Phi = closed_loop_matrix(program, model, plan)
    if not np.all(np.isfinite(Phi)):
        return math.inf, -math.inf
    T = model.T
    Acl = (Phi - np.eye(Phi.shape[0])) / T
    m = delta_margin(Acl, T)
    rho = float(np.max(np.abs(np.linalg.eigvals(Phi))))
    return rho, m


# --------------------------------------------------------------------------------------------
# fragility: the LMI certificate with the quantised gains
# --------------------------------------------------------------------------------------------


def _term(program: Program, plan: FixedPlan | None, out: str, inp: str) -> np.ndarray:
    """Represented coefficient of input ``inp`` in the (top-level) Affine writing ``out``."""
    if plan is not None:
        for p in plan.flat:
            if isinstance(p, AffinePlan) and p.out == out:
                vals = [_term_value(t) for t in p.terms if t.input == inp]
                if vals:
                    return np.sum(vals, axis=0)
            if isinstance(p, FloatOpPlan) and isinstance(p.op, Affine) and p.op.out == out:
                for M, n in p.op.terms:
                    if n == inp:
                        return np.asarray(M, dtype=float)
    for op in program.ops:
        if isinstance(op, Affine) and op.out == out:
            for M, n in op.terms:
                if n == inp:
                    return np.asarray(M, dtype=float)
    raise KeyError(f"no term {inp!r} in the op writing {out!r}")


def quantised_gains(program: Program, plan: FixedPlan | None = None) -> dict[str, np.ndarray]:
    """The δ-domain gains the (quantised) program realises, read back from its coefficients.

    δ form: L, G/H (or Γ, θ) are the ``e``/``fh`` coefficients of δx̂, δf̂; q form: those of
    x̂⁺, f̂⁺ divided by T (θ = (c − 1)/T from f̂⁺ = c f̂ − …). K is the x̂ coefficient of the FTC
    law (negated); with floor rounding Q(−K) ≠ −Q(K), so the x_nom term may differ by one LSB.
    """
    T = program.T
    q = program.operator == "q"
    xo, fo = ("xh", "fh_next") if q else ("dxh", "dfh")
    s = 1.0 / T if q else 1.0
    has_ftc = any(isinstance(op, Affine) and op.out == "u_raw" for op in program.ops)
    g: dict[str, np.ndarray] = {}

    def put(name: str, out: str, inp: str, f: Any) -> None:
        try:
            g[name] = f(_term(program, plan, out, inp))
        except KeyError:  # not part of this program (e.g. classic MPC has no f̂)
            pass

    put("L", xo, "e", lambda M: M * s)
    if has_ftc:
        put("K", "u_raw", "xh", lambda M: -M)
        put("G", fo, "e", lambda M: M * s)
    else:
        put("Gamma", fo, "e", lambda M: -M * s)
        put("theta", fo, "fh", lambda M: (M - 1.0) / T if q else M)
    return g


def _certificate(theorem: str, model: DeltaModel, g: Mapping[str, np.ndarray],
                 lyap: dict[str, Any] | None, decay: float, uncertainty: Any, seed: int,
                 n_samples: int) -> Any:
    from sbw_design.design import theorems

    spec = theorems.get(theorem)
    return spec.check(model, spec.canonical(g), lyapunov=lyap, decay=decay,
                      uncertainty=uncertainty if spec.robust else None,
                      rng=np.random.default_rng(seed), n_samples=n_samples)


def fragility(program: Program, model: DeltaModel, theorem: str, plan: FixedPlan | None = None,
              *, lyapunov: Mapping[str, Any] | None = None, decay: float = 0.0,
              uncertainty: Any = None, seed: int = 0, n_samples: int = 100) -> dict[str, Any]:
    """Re-run the theorem's certificate (lmi.certificate) with the gains the quantised program
    realises (:func:`quantised_gains`) on the exact δ model.

    ``holds``/``margin``/``binding``: δ-stability of the error dynamics and, when the design's
    Lyapunov matrices are given, the repaired LMIs re-evaluated at them with decay 0 (the same
    Lyapunov function still proves δ-stability); ``margin`` is the smallest named margin
    (positive = satisfied), ``binding`` its name. ``holds_decay``/``margin_decay``: the same
    with the design's decay rate ``decay`` [1/s] (the certified decay survives). Theorem 5.3
    also samples the gain perturbations (``uncertainty``, ``seed``, ``n_samples``).
    """
    g = quantised_gains(program, plan)
    lyap = dict(lyapunov) if lyapunov else None
    out: dict[str, Any] = {}
    for key, a in (("", 0.0), ("_decay", decay)):
        c = _certificate(theorem, model, g, lyap, a, uncertainty, seed, n_samples)
        name, m = min(c.margins.items(), key=lambda kv: kv[1]) if c.margins else ("", math.nan)
        out[f"holds{key}"] = bool(c.holds)
        out[f"margin{key}"] = float(m)
        out[f"binding{key}"] = name
        out["spectral_radius"] = float(c.spectral_radius)
    out["decay"] = float(decay)
    out["gains"] = {k: np.asarray(v, dtype=float).ravel().tolist() for k, v in g.items()}
    return out


# --------------------------------------------------------------------------------------------
# the study
# --------------------------------------------------------------------------------------------


def _rmse(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    return float(np.sqrt(np.mean(a * a))) if a.size else math.nan


@dataclass(frozen=True)
class _Context:
    plant: Any
    model: DeltaModel
    programs: dict[str, Program]
    scenario: Any
    floats: dict[str, RunResult]
    ranges: dict[str, dict[str, float]]
    design: dict[str, Any]


@dataclass(frozen=True)
class Study:
    """Result of :func:`run_study`: rows (operator, bits, …), float reference per operator,
    settings, timings [s]."""

    rows: tuple[dict[str, Any], ...]
    float_runs: dict[str, dict[str, Any]]
    settings: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"rows": [dict(r) for r in self.rows], "float": dict(self.float_runs),
                "settings": dict(self.settings), "timings": dict(self.timings)}

    def row(self, operator: str, bits: int) -> dict[str, Any]:
        for r in self.rows:
            if r["operator"] == operator and r["bits"] == bits:
                return r
        raise KeyError((operator, bits))


def prepare(cfg: StudyConfig, *, plant: Any = None,
            gains: Mapping[str, np.ndarray] | None = None,
            settings: MPCSettings | None = None,
            lyapunov: Mapping[str, Any] | None = None, decay: float = 0.0,
            source: str = "given") -> _Context:
    """Design (unless ``gains``), build both programs and run the float references.

    With ``gains`` (δ-domain, the scheme's theorem), ``lyapunov``/``decay`` are the Lyapunov
    matrices and decay rate [1/s] the fragility check re-evaluates (e.g. from a gain file's
    certificate); without them only the error dynamics' δ-stability is checked."""
    from sbw_design.design.synth import DesignOptions, default_decay, plant_uncertainty, synthesize
    from sbw_design.model.plant import load_plant
    from sbw_design.sim.faults import scenario as make_scenario

    p = load_plant(cfg.plant) if plant is None else plant
    model = c2delta(p, cfg.T)
    design: dict[str, Any] = {"lyapunov": dict(lyapunov) if lyapunov else None,
                              "decay": float(decay) if lyapunov else 0.0, "uncertainty": None,
                              "source": source}
    if gains is None:
        d = synthesize(p, cfg.theorem, "repaired", cfg.T,
                       DesignOptions(decay=default_decay(cfg.T)))
        gains = {k: np.asarray(v, dtype=float) for k, v in d.gains.items()}
        design = {"lyapunov": d.lyapunov, "decay": float(d.settings.get("decay", 0.0)),
                  "uncertainty": None, "source": f"Theorem {cfg.theorem} repaired, "
                                                 f"decay {default_decay(cfg.T):g} 1/s"}
    if cfg.theorem == "5.3":
        design["uncertainty"] = plant_uncertainty(p)
    design["gains"] = {k: np.asarray(v, dtype=float) for k, v in gains.items()}
    progs = build_pair(model, gains, cfg.scheme, settings=settings or cfg.mpc_settings,
                       law=cfg.law, qp_iters=cfg.qp_iters, split_p=cfg.split_p)
    sc = make_scenario(cfg.scenario, cfg.section)
    floats, ranges = {}, {}
    for op, prog in progs.items():
        floats[op], ranges[op] = float_reference(p, prog, sc, T=cfg.T, duration=cfg.duration,
                                                 section=cfg.section, seed=cfg.seed)
    return _Context(p, model, progs, sc, floats, ranges, design)


def evaluate(ctx: _Context, cfg: StudyConfig, operator: str, bits: int,
             *, with_fragility: bool | None = None) -> dict[str, Any]:
    """One row: run ``operator`` at ``bits`` on the closed loop against its float reference."""
    prog = ctx.programs[operator]
    ref = ctx.floats[operator]
    row: dict[str, Any] = {"operator": operator, "bits": int(bits)}
    conf = fixed_config(bits, cfg.mode, cfg.quantize, rounding=cfg.rounding,
                        overflow=cfg.overflow, margin_bits=cfg.margin_bits,
                        coef_scaling=cfg.coef_scaling)
    try:
        ctl, plan = fixed_adapter(prog, conf, ctx.ranges[operator])
    except FixedPointError as exc:
        row.update(rmse_vs_float=None, rmse_tracking=None, overflows=None, stable=None,
                   rho=None, delta_margin=None, counters=None, fragility=None,
                   error=f"not realisable: {exc}")
        return row
    res = simulate_loop(ctx.plant, ctl, ctx.scenario, T=cfg.T, duration=cfg.duration,
                        section=cfg.section, seed=cfg.seed)
    cnt = ctl.counters
    rho, margin = closed_loop_radius(prog, ctx.model, plan)
    row.update(rmse_vs_float=_rmse(res.delta_f - ref.delta_f), rmse_tracking=_rmse(res.error),
               u_rmse_vs_float=_rmse(res.u - ref.u), overflows=int(cnt["overflows"]),
               stable=bool(margin > STABLE_MARGIN), rho=rho, delta_margin=margin, counters=cnt)
    frag = cfg.fragility if with_fragility is None else with_fragility
    if frag:
        d = ctx.design
        row["fragility"] = fragility(prog, ctx.model, cfg.theorem, plan,
                                     lyapunov=d["lyapunov"], decay=d["decay"],
                                     uncertainty=d["uncertainty"], seed=cfg.seed)
    else:
        row["fragility"] = None
    row["error"] = None
    return row


def _float_summary(ctx: _Context, op: str) -> dict[str, Any]:
    res = ctx.floats[op]
    rho, margin = closed_loop_radius(ctx.programs[op], ctx.model, None)
    return {"rmse_tracking": _rmse(res.error), "rho": rho, "delta_margin": margin,
            "stable": bool(margin > STABLE_MARGIN), "u_max_abs": float(np.max(np.abs(res.u))),
            "du_max_abs": float(np.max(np.abs(res.du)))}


def _settings(cfg: StudyConfig, ctx: _Context) -> dict[str, Any]:
    s = cfg.to_dict()
    s.update(samples=int(round(cfg.duration / cfg.T)), plant_name=ctx.plant.name,
             gains={k: np.asarray(v).ravel().tolist() for k, v in ctx.design["gains"].items()},
             gains_source=ctx.design["source"],
             plant_in="float64", rmse_units="rad (front-wheel angle δ_f)",
             rmse_vs_float="RMSE of δ_f(fixed) − δ_f(float64) of the same operator",
             rmse_tracking="RMSE of r − δ_f of the fixed-point run",
             stable="1 − ρ(Φ) > 1e-9; ρ(Φ): spectral radius of the one-step matrix of the linear "
                    "loop (ZOH "
                    "design plant + controller with quantised constants, clamps inactive, QP "
                    "multipliers 0) = max|1 + Tλ(A_cl,δ)|",
             data_word="min(2W, 62)" if cfg.mode == "coefficients" else "W",
             thesis_table=THESIS_TABLE[cfg.scheme],
             mpc_move={"unconstrained": "unconstrained law + saturation",
                       "prediction": "unconstrained law via the free response W p "
                                     "(thesis form) + saturation",
                       "embedded": f"embedded dual FGM, {cfg.qp_iters} iterations"}[cfg.law])
    return s


def run_study(cfg: StudyConfig, *, plant: Any = None,
              gains: Mapping[str, np.ndarray] | None = None,
              settings: MPCSettings | None = None, ctx: _Context | None = None) -> Study:
    """Float reference and every word length of ``cfg.bits`` for δ and q (module doc);
    ``ctx`` reuses a :func:`prepare` result (its timing is then not counted)."""
    t0 = time.perf_counter()
    ctx = ctx or prepare(cfg, plant=plant, gains=gains, settings=settings)
    t1 = time.perf_counter()
    rows = [evaluate(ctx, cfg, op, b) for op in OPERATORS for b in cfg.bits]
    t2 = time.perf_counter()
    return Study(tuple(rows), {op: _float_summary(ctx, op) for op in OPERATORS},
                 _settings(cfg, ctx), {"prepare": t1 - t0, "fixed_runs": t2 - t1,
                                       "total": t2 - t0})


def min_bits(cfg: StudyConfig, tol: float, *, lo: int = 2, hi: int = 32, plant: Any = None,
             gains: Mapping[str, np.ndarray] | None = None, ctx: _Context | None = None
             ) -> dict[str, dict[str, Any]]:
    """Smallest W in lo…hi per operator with rmse_vs_float ≤ tol [rad] and a δ-stable
    quantised loop (upward scan, like fxpopt's search over allowable word lengths; RMSE need
    not be monotone in W, so a larger W can still fail). None if no W in range passes."""
    if not (math.isfinite(tol) and tol > 0):
        raise InputError("--tol", f"must be a finite number > 0 rad, got {tol}")
    lo_, hi_ = check_bits((lo, hi), "--min-bits range")
    c = ctx or prepare(cfg, plant=plant, gains=gains)
    out: dict[str, dict[str, Any]] = {}
    for op in OPERATORS:
        scanned = []
        found = None
        for W in range(lo_, hi_ + 1):
            r = evaluate(c, cfg, op, W, with_fragility=False)
            ok = (r["error"] is None and r["stable"] and r["rmse_vs_float"] is not None
                  and r["rmse_vs_float"] <= tol)
            scanned.append({"bits": W, "rmse_vs_float": r["rmse_vs_float"],
                            "stable": r["stable"], "ok": bool(ok)})
            if ok:
                found = W
                break
        out[op] = {"min_bits": found, "tol": tol, "scanned": scanned}
    return out


def sweep(cfg: StudyConfig, bits: Sequence[int] = SWEEP_BITS, *, ctx: _Context | None = None,
          plant: Any = None, gains: Mapping[str, np.ndarray] | None = None
          ) -> list[dict[str, Any]]:
    """Rows (no fragility) for every W in ``bits`` and both operators (the RMSE-vs-bits plot)."""
    c = ctx or prepare(cfg, plant=plant, gains=gains)
    return [evaluate(c, cfg, op, b, with_fragility=False) for op in OPERATORS
            for b in check_bits(bits, "sweep bits")]


# --------------------------------------------------------------------------------------------
# thesis comparison, markdown, plot
# --------------------------------------------------------------------------------------------


def thesis_rows(scheme: str) -> dict[str, dict[int, float]]:
    """The thesis table of ``scheme`` (5-1, 5-2, 5-4) as {"delta"|"q": {bits: RMSE}} (T = 0.01)."""
    from sbw_design.thesis.tables import table

    t = table(THESIS_TABLE[scheme])
    vals = t.values
    bits = [int(c[-1].split()[0]) for c in t.col_labels]
    return {"delta": {b: float(v) for b, v in zip(bits, vals[0], strict=True)},
            "q": {b: float(v) for b, v in zip(bits, vals[1], strict=True)}}


def _fmt(v: Any, nd: int = 4) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.{nd}g}"
    return str(v)


def markdown_table(study: Study) -> str:
    """The study as Markdown: thesis layout (rows δ/q, columns W) with the thesis's values
    beside ours, then the per-row details."""
    s = study.settings
    bits = list(s["bits"])
    th = thesis_rows(s["scheme"])
    tid = THESIS_TABLE[s["scheme"]]
    lines = [f"### Word length, scheme {s['scheme']} (thesis Table {tid}), {s['plant_name']}, "
             f"T = {s['T']:g} s, scenario {s['scenario']}, mode {s['mode']}, quantize "
             f"{s['quantize']}", ""]
    head = "| row | " + " | ".join(f"{b} bits" for b in bits) + " | float64 |"
    lines += [head, "|---|" + "---|" * (len(bits) + 1)]
    for op, lab in (("delta", "δ"), ("q", "q")):
        lines.append(f"| {lab} thesis (T = 0.01) | " + " | ".join(
            _fmt(th[op].get(b)) for b in bits) + " | — |")
        lines.append(f"| {lab} ours rmse_vs_float | " + " | ".join(
            _fmt(study.row(op, b)["rmse_vs_float"]) for b in bits) + " | 0 |")
        lines.append(f"| {lab} ours rmse_tracking | " + " | ".join(
            _fmt(study.row(op, b)["rmse_tracking"]) for b in bits) + " | "
            + _fmt(study.float_runs[op]["rmse_tracking"]) + " |")
    lines += ["", "| operator | bits | rmse_vs_float | rmse_tracking | overflows | underflows "
              "| stable (ρ) | certificate α = 0 (margin); with design α |",
              "|---|---|---|---|---|---|---|---|"]
    for r in study.rows:
        if r.get("error"):
            lines.append(f"| {r['operator']} | {r['bits']} | — | — | — | — | — | "
                         f"{r['error']} |")
            continue
        f = r.get("fragility")
        fr = "—" if not f else (f"{_fmt(f['holds'])} ({f['margin']:.3g}); with α: "
                                f"{_fmt(f['holds_decay'])} ({f['margin_decay']:.2g})")
        lines.append(f"| {r['operator']} | {r['bits']} | {_fmt(r['rmse_vs_float'])} | "
                     f"{_fmt(r['rmse_tracking'])} | {r['overflows']} | "
                     f"{r['counters']['underflow']} | {_fmt(r['stable'])} ({r['rho']:.6f}, "
                     f"1 − ρ = {r['delta_margin']:.2g}) | "
                     f"{fr} |")
    lines += ["", f"RMSE in rad of front-wheel angle over {s['duration']:g} s "
                  f"({s['samples']} samples); plant in float64; data path {s['data_word']} bits; "
                  f"rounding {s['rounding']}, overflow {s['overflow']}; MPC move: "
                  f"{s['mpc_move']}.", ""]
    return "\n".join(lines)


def sweep_figure(rows: Sequence[Mapping[str, Any]], *,
                 thesis: Mapping[str, Mapping[int, float]] | None = None,
                 title: str = "") -> Any:
    """RMSE vs word length for δ and q (both readings) as a matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    style = {"delta": ("tab:blue", "δ"), "q": ("tab:red", "q")}
    for op, (col, lab) in style.items():
        rs = [r for r in rows if r["operator"] == op and r.get("rmse_vs_float") is not None]
        b = [r["bits"] for r in rs]
        ax.semilogy(b, [max(r["rmse_vs_float"], 1e-12) for r in rs], "-o", color=col, ms=4,
                    label=f"{lab}: RMSE vs float")
        ax.semilogy(b, [r["rmse_tracking"] for r in rs], "--", color=col, lw=1,
                    label=f"{lab}: tracking RMSE")
        if thesis:
            tb = sorted(thesis[op])
            ax.semilogy(tb, [thesis[op][k] for k in tb], "s", color=col, mfc="none", ms=7,
                        label=f"{lab}: thesis table")
    ax.set_xlabel("word length W [bits]")
    ax.set_ylabel("RMSE [rad]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    return fig
