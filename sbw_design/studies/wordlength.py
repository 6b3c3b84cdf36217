"""Word-length study: the same controller in δ and q form, float64 and fixed point (Tables 5-1,
5-2, 5-4; thesis §5.3.3, §5.4.4, §5.5.3; protocol in docs/wordlength.md).

Protocol (choices where the thesis is silent are documented):

1. One controller, two realisations: :func:`build_pair` assembles the scheme's controller
   (``5.3``: Theorem 5.1 observer + δ-MPC; ``5.4``: Theorem 5.2 observer + FTC law (5-41) +
   nominal δ-MPC; ``5.5``: the same structure with the Theorem 5.3 gains, minimax QP = nominal QP
   because only the input is constrained) once with δ coefficients (A_δ, B_δ, L, …, δ⁻¹ as
   ``x ← x + T·δx``) and once with q coefficients (A_q = I + T A_δ, L_q = T L, …), the same
   gains for both; the QP is realised as the closed-form unconstrained move plus saturation
   (default, :func:`unconstrained_law`), the same move evaluated the thesis's way through the
   free response (:func:`prediction_law`), or embedded as ``qp``: the dual fast gradient
   (``fgm``) or the explicit law (:mod:`codegen.fixed_qp`; its float reference falls back to
   the online solver outside the law's box, where the fixed law clips p).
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
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from codegen.exceptions import FixedPointError
from codegen.fixed_core import COEF_SCALINGS, ROUNDINGS, FixedConfig
from codegen.fixed_eval import FixedController
from codegen.fixed_plan import FixedPlan, plan_fixed
from codegen.floateval import FloatController
from codegen.laws import prediction_law, unconstrained_law
from codegen.linearize import closed_loop_radius, read_gains
from codegen.program import Program
from mpc_qp.settings import MPCSettings
from mpc_qp.solvers import DEFAULT_ITERS
from sbw_design.control.adapter import LoopController
from sbw_design.control.controllers import build_program
from sbw_design.errors import InputError
from sbw_design.model.delta import DeltaModel, c2delta, check_T
from sbw_design.sim.closedloop import RunResult, simulate_loop

__all__ = [
    "OPERATORS", "SCHEMES", "MODES", "QUANTIZE", "DEFAULT_BITS", "SWEEP_BITS",
    "DEFAULT_QP_ITERS", "THESIS_TABLE", "StudyConfig", "Study", "build_pair", "fixed_config",
    "float_reference", "fixed_adapter", "LAWS", "STABLE_MARGIN", "fragility", "run_study",
    "min_bits", "sweep", "thesis_rows", "check_bits", "prepare", "evaluate", "StudyRun",
    "run_full", "verified_inputs", "QP_REALISATIONS",
]

OPERATORS = ("delta", "q")
SCHEMES = ("5.3", "5.4", "5.5")
MODES = ("coefficients", "all")
QUANTIZE = ("all", "observer", "mpc")
LAWS = ("unconstrained", "prediction", "embedded")
QP_REALISATIONS = ("fgm", "explicit")  # of the embedded QP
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
    fxpmath-named mode of every store and constant (default ``around``: the protocol's
    round(v·2^F)). ``law``: MPC move realisation, ``unconstrained`` (the thesis's closed-form
    optimal solution (5-36)/(5-69) with the constraints by saturation, :func:`unconstrained_law`)
    ``prediction`` (the same closed form evaluated the thesis's way, free response first:
    :func:`prediction_law`) or ``embedded`` (``qp``: ``fgm`` the dual fast gradient,
    ``qp_iters`` iterations, or ``explicit`` the explicit law, module doc);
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
    qp: str = "fgm"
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
                                    ("law", LAWS, "--law"), ("qp", QP_REALISATIONS, "--qp"),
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


def build_pair(model: DeltaModel, gains: Mapping[str, np.ndarray], scheme: str, *,
               settings: MPCSettings | None = None, law: str = "unconstrained",
               qp_iters: int = DEFAULT_QP_ITERS, split_p: bool = False,
               qp: str = "fgm") -> dict[str, Program]:
    """The scheme's controller as {"delta": Program, "q": Program}, the QP realised by ``law``
    (:func:`unconstrained_law`, :func:`prediction_law`, or embedded: ``qp`` of
    :func:`codegen.fixed_qp.fixed_qp_program`, fgm with ``qp_iters`` or explicit).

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
        cols = {"f_hat": model.E, "tau_a": model.Bt}
        return {k: prediction_law(p, model.A, model.C, cols) for k, p in progs.items()}
    from codegen.fixed_qp import fixed_qp_program

    return {k: fixed_qp_program(p, qp, iters=qp_iters)[0] for k, p in progs.items()}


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
    res = simulate_loop(plant, LoopController(fc), scenario, T=T, duration=duration,
                        section=section, seed=seed)
    return res, fc.ranges()


def fixed_adapter(program: Program, config: FixedConfig, ranges: Mapping[str, float]
                  ) -> tuple[LoopController, FixedPlan]:
    """Closed-loop adapter around ``FixedController(plan_fixed(program, config, ranges))``
    (``program`` already QP-expanded, ``ranges`` from :func:`float_reference`)."""
    plan = plan_fixed(program, config, ranges)
    return LoopController(FixedController(plan)), plan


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
    realises (:func:`codegen.linearize.read_gains`) on the exact δ model.

    ``holds``/``margin``/``binding``: δ-stability of the error dynamics and, when the design's
    Lyapunov matrices are given, the repaired LMIs re-evaluated at them with decay 0 (the same
    Lyapunov function still proves δ-stability); ``margin`` is the smallest named margin
    (positive = satisfied), ``binding`` its name. ``holds_decay``/``margin_decay``: the same
    with the design's decay rate ``decay`` [1/s] (the certified decay survives). Theorem 5.3
    also samples the gain perturbations (``uncertainty``, ``seed``, ``n_samples``).
    """
    g = read_gains(program, plan)
    if theorem == "5.3" and "H" not in g:  # scheme 5.5's q form is the 5.4 structure, G = H
        g["H"] = g.pop("G")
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


def _radius(program: Program, model: DeltaModel, plan: FixedPlan | None) -> tuple[float, float]:
    """(ρ, δ-margin) of the linear loop: the design model's ZOH twin with the (quantised)
    controller linearised at the origin (:func:`codegen.linearize.closed_loop_radius`)."""
    q = model.shift()
    return closed_loop_radius(program, q.A, q.B, q.C, plan)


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
                       law=cfg.law, qp_iters=cfg.qp_iters, split_p=cfg.split_p, qp=cfg.qp)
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
    rho, margin = _radius(prog, ctx.model, plan)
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
    rho, margin = _radius(ctx.programs[op], ctx.model, None)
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
                       "embedded": f"embedded dual FGM, {cfg.qp_iters} iterations"
                       if cfg.qp == "fgm" else "explicit law (integer box test, tree, affine "
                       "law; p clipped onto the box)"}[cfg.law])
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
    from sbw_design.thesis.load import table

    t = table(THESIS_TABLE[scheme])
    vals = t.values
    bits = [int(c[-1].split()[0]) for c in t.col_labels]
    return {"delta": {b: float(v) for b, v in zip(bits, vals[0], strict=True)},
            "q": {b: float(v) for b, v in zip(bits, vals[1], strict=True)}}


@dataclass(frozen=True)
class StudyRun:
    """What ``sbw-design wordlength`` computes: the study, and on request the minimum word
    length per operator (``tol`` [rad]) and the RMSE-vs-bits sweep rows."""

    study: Study
    min_bits: dict[str, dict[str, Any]] | None = None
    tol: float | None = None
    sweep: list[dict[str, Any]] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON the command prints: the study, the thesis's table, min bits and sweep."""
        out = self.study.to_dict()
        scheme = self.study.settings["scheme"]
        out["thesis"] = {"table": f"Table {THESIS_TABLE[scheme]}", "T": 0.01,
                         "rows": {op: {str(b): v for b, v in r.items()}
                                  for op, r in thesis_rows(scheme).items()}}
        if self.min_bits is not None:
            out["min_bits"] = self.min_bits
        if self.sweep is not None:
            keys = ("operator", "bits", "rmse_vs_float", "rmse_tracking", "overflows", "stable")
            out["sweep"] = [{k: r[k] for k in keys} for r in self.sweep]
        return out


def verified_inputs(trusted: Any, source: str) -> dict[str, Any]:
    """:func:`prepare` keyword arguments from a verified gain file
    (:class:`sbw_design.control.assemble.Trusted`): its plant and gains, and the Lyapunov
    matrices and decay the verifier itself proved (the robust ones for Theorem 5.3), so the
    fragility check re-evaluates a certificate nobody but the verifier produced."""
    from sbw_design.design.verify import DECAY_RTOL

    v = trusted.verification
    lyap, decay = v.lyapunov or None, (1.0 - DECAY_RTOL) * v.decay
    if v.robust is not None:
        lyap, decay = v.robust["lyapunov"], v.robust["proven_decay"]
    return {"plant": trusted.plant, "gains": dict(trusted.gainfile.gains), "lyapunov": lyap,
            "decay": decay, "source": f"gain file {source} (verified)"}


def run_full(cfg: StudyConfig, *, inputs: Mapping[str, Any] | None = None,
             tol: float | None = None, sweep_bits: Sequence[int] | None = None) -> StudyRun:
    """The study of ``cfg`` (:func:`prepare` with ``inputs``, then :func:`run_study`), plus
    :func:`min_bits` at ``tol`` [rad] and :func:`sweep` over ``sweep_bits`` when given, all on
    the one prepared context."""
    if tol is not None and not (math.isfinite(tol) and tol > 0):
        raise InputError("--tol", f"must be a finite number > 0 rad, got {tol}")
    t0 = time.perf_counter()
    ctx = prepare(cfg, **dict(inputs or {}))
    t_prep = time.perf_counter() - t0
    study = run_study(cfg, ctx=ctx)
    study.timings.update(prepare=t_prep, total=time.perf_counter() - t0)
    mb = min_bits(cfg, tol, ctx=ctx) if tol is not None else None
    rows = sweep(cfg, sweep_bits, ctx=ctx) if sweep_bits is not None else None
    return StudyRun(study, mb, tol, rows)
