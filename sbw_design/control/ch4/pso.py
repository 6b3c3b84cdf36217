"""Seeded swarm optimisers for the SMPC move (thesis §4.4.3, (4-89), (4-90); §4.4.4 Case I).

All minimise a *vectorised* objective f(X) -> (P,) over P candidate rows X (P, D) inside a box
lo ≤ x ≤ hi, for a fixed number of iterations (the thesis gives no stopping rule), with every
random number drawn from the ``numpy.random.Generator`` passed in (no global state: the same
generator state gives the same result).  Positions leaving the box are clamped to it and the
offending velocity components zeroed; velocities are clamped to ``v_max_frac``·(hi − lo).

* ``cpso``  chaotic PSO, (4-89)/(4-90): v ← w v + χ c₁ (pbest − x) + (1 − χ) c₂ (gbest − x),
  χ(k+1) = 4χ(k)(1 − χ(k)) (logistic map replacing r₁ = χ, r₂ = 1 − χ), w = 0.5 + rand/2;
  χ is one number per iteration as printed (``chaos="scalar"``) or one per particle and
  coordinate (``"coordinate"``).
* ``pso``   inertia-weight PSO with r₁, r₂ ~ U(0, 1) per coordinate and the same w.
* ``clpso`` comprehensive-learning PSO (Liang et al. 2006): each coordinate learns from the
  pbest of an exemplar chosen by a two-particle tournament with probability Pc_i, exemplars
  refreshed after ``refresh_gap`` stagnant iterations, w 0.9 → 0.4, c = 1.49445.
* ``hclpso`` heterogeneous CLPSO (Lynn & Suganthan 2015): an exploration group (CL only,
  c 3 → 1.5) and an exploitation group (CL + gbest, c₁ 2.5 → 0.5, c₂ 0.5 → 2.5), w 0.99 → 0.2.
* ``de``    differential evolution DE/rand/1/bin (F = 0.5, CR = 0.9).

Table 4-4 also names EPSO but prints no row for it; it is not implemented.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sbw_design.errors import InputError

__all__ = [
    "SwarmSettings",
    "SwarmResult",
    "logistic_map",
    "chaotic_pso",
    "inertia_pso",
    "clpso",
    "hclpso",
    "differential_evolution",
    "OPTIMIZERS",
    "minimize",
]

Objective = Callable[[np.ndarray], np.ndarray]
_CHAOS_FIXED = (0.0, 0.25, 0.5, 0.75, 1.0)


@dataclass(frozen=True)
class SwarmSettings:
    """Swarm parameters (thesis Case I: 10 particles, c₁ = c₂ = 2, w = 0.5 + rand/2;
    Case II: c₁ = c₂ = 2.05).  ``iterations`` per call and ``v_max_frac`` are not printed."""

    particles: int = 10
    iterations: int = 40
    c1: float = 2.0
    c2: float = 2.0
    w_min: float = 0.5
    w_max: float = 1.0
    v_max_frac: float = 0.5
    chaos: str = "scalar"
    refresh_gap: int = 7
    de_F: float = 0.5
    de_CR: float = 0.9

    def __post_init__(self) -> None:
        for name in ("particles", "iterations", "refresh_gap"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise InputError(name, f"must be an integer >= 1, got {v!r}")
        if self.particles < 2:
            raise InputError("particles", f"need at least 2, got {self.particles}")
        if self.chaos not in ("scalar", "coordinate"):
            raise InputError("chaos", f"must be 'scalar' or 'coordinate', got {self.chaos!r}")
        if not 0 <= self.w_min <= self.w_max:
            raise InputError("w_min", f"need 0 <= w_min <= w_max, got {self.w_min}, {self.w_max}")


@dataclass(frozen=True)
class SwarmResult:
    """Best point x (D,), its value f, best-so-far per iteration (iterations + 1,), the number of
    objective evaluations and the method name."""

    x: np.ndarray
    f: float
    history: np.ndarray
    evaluations: int
    method: str


def _box(lo: Any, hi: Any) -> tuple[np.ndarray, np.ndarray]:
    lo_ = np.asarray(lo, dtype=float).reshape(-1)
    hi_ = np.asarray(hi, dtype=float).reshape(-1)
    if lo_.shape != hi_.shape or lo_.size == 0 or not np.all(np.isfinite(lo_ + hi_)) \
            or np.any(hi_ <= lo_):
        raise InputError("bounds", "need finite lo < hi of equal, non-zero length")
    return lo_, hi_


def logistic_map(chi: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """χ ← 4χ(1 − χ); an entry that lands on a fixed or absorbing point is redrawn in (0, 1)."""
    nxt = 4.0 * chi * (1.0 - chi)
    bad = np.zeros(nxt.shape, dtype=bool)
    for p in _CHAOS_FIXED:
        bad |= np.abs(nxt - p) < 1e-10
    if bad.any():
        nxt = np.where(bad, _chaos_seed(rng, nxt.shape), nxt)
    return nxt


def _chaos_seed(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """χ(0) uniform in (0, 1) away from {0, 0.25, 0.5, 0.75, 1}."""
    out = rng.uniform(0.01, 0.99, size=shape)
    for p in _CHAOS_FIXED[1:-1]:
        out = np.where(np.abs(out - p) < 1e-3, out + 2e-3, out)
    return out


@dataclass
class _Swarm:
    """Mutable working set of one run (positions, velocities, personal and global bests)."""

    x: np.ndarray
    v: np.ndarray
    pbest: np.ndarray
    pf: np.ndarray
    g: int
    evals: int
    history: list[float]

    @property
    def gbest(self) -> np.ndarray:
        return self.pbest[self.g]


def _init(f: Objective, lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator,
          s: SwarmSettings, x0: np.ndarray | None) -> _Swarm:
    P, D = s.particles, lo.size
    x = lo + (hi - lo) * rng.uniform(size=(P, D))
    if x0 is not None:
        seeds = np.clip(np.atleast_2d(np.asarray(x0, dtype=float)), lo, hi)[:P]
        x[:seeds.shape[0]] = seeds
    vmax = s.v_max_frac * (hi - lo)
    v = rng.uniform(-1.0, 1.0, size=(P, D)) * vmax
    fx = np.asarray(f(x), dtype=float).reshape(P)
    g = int(np.argmin(fx))
    return _Swarm(x, v, x.copy(), fx.copy(), g, P, [float(fx[g])])


def _move(sw: _Swarm, f: Objective, lo: np.ndarray, hi: np.ndarray, s: SwarmSettings) -> None:
    """Clamp velocity and position, evaluate, update pbest/gbest and the history."""
    vmax = s.v_max_frac * (hi - lo)
    sw.v = np.clip(sw.v, -vmax, vmax)
    x = sw.x + sw.v
    out = (x < lo) | (x > hi)
    sw.x = np.clip(x, lo, hi)
    sw.v = np.where(out, 0.0, sw.v)
    fx = np.asarray(f(sw.x), dtype=float).reshape(-1)
    sw.evals += fx.size
    better = fx < sw.pf
    sw.pbest[better] = sw.x[better]
    sw.pf[better] = fx[better]
    sw.g = int(np.argmin(sw.pf))
    sw.history.append(float(sw.pf[sw.g]))


def _result(sw: _Swarm, method: str) -> SwarmResult:
    return SwarmResult(sw.gbest.copy(), float(sw.pf[sw.g]), np.array(sw.history), sw.evals,
                       method)


def chaotic_pso(f: Objective, lo: Any, hi: Any, rng: np.random.Generator,
                s: SwarmSettings | None = None, x0: Any = None) -> SwarmResult:
    """Chaotic PSO (4-89), (4-90); ``x0`` optional seed rows for the initial swarm."""
    s = s or SwarmSettings()
    lo_, hi_ = _box(lo, hi)
    sw = _init(f, lo_, hi_, rng, s, x0)
    shape = (1, 1) if s.chaos == "scalar" else sw.x.shape
    chi = _chaos_seed(rng, shape)
    for _ in range(s.iterations):
        w = s.w_min + (s.w_max - s.w_min) * rng.uniform(size=(sw.x.shape[0], 1))
        sw.v = (w * sw.v + chi * s.c1 * (sw.pbest - sw.x)
                + (1.0 - chi) * s.c2 * (sw.gbest[None, :] - sw.x))
        chi = logistic_map(chi, rng)
        _move(sw, f, lo_, hi_, s)
    return _result(sw, "cpso")


def inertia_pso(f: Objective, lo: Any, hi: Any, rng: np.random.Generator,
                s: SwarmSettings | None = None, x0: Any = None) -> SwarmResult:
    """Standard PSO with random inertia w = w_min + (w_max − w_min)·rand and r₁, r₂ ~ U(0, 1)."""
    s = s or SwarmSettings()
    lo_, hi_ = _box(lo, hi)
    sw = _init(f, lo_, hi_, rng, s, x0)
    for _ in range(s.iterations):
        P, D = sw.x.shape
        w = s.w_min + (s.w_max - s.w_min) * rng.uniform(size=(P, 1))
        r1, r2 = rng.uniform(size=(P, D)), rng.uniform(size=(P, D))
        sw.v = (w * sw.v + s.c1 * r1 * (sw.pbest - sw.x)
                + s.c2 * r2 * (sw.gbest[None, :] - sw.x))
        _move(sw, f, lo_, hi_, s)
    return _result(sw, "pso")


def _learning_probability(P: int) -> np.ndarray:
    """Pc_i = 0.05 + 0.45 (e^{10 i/(P−1)} − 1)/(e^{10} − 1), i = 0 … P−1 (CLPSO)."""
    i = np.arange(P)
    return 0.05 + 0.45 * (np.exp(10.0 * i / max(P - 1, 1)) - 1.0) / (math.exp(10.0) - 1.0)


def _exemplar(i: int, pool: np.ndarray, pf: np.ndarray, pc: float, D: int,
              rng: np.random.Generator) -> np.ndarray:
    """Particle index per coordinate whose pbest particle i learns from (tournament of two)."""
    others = pool[pool != i]
    ex = np.full(D, i)
    if others.size == 0:
        return ex
    learn = rng.uniform(size=D) < pc
    if not learn.any():
        learn[rng.integers(D)] = True
    for d in np.flatnonzero(learn):
        a, b = rng.choice(others, size=2, replace=others.size < 2)
        ex[d] = a if pf[a] <= pf[b] else b
    return ex


def _cl_run(f: Objective, lo: Any, hi: Any, rng: np.random.Generator, s: SwarmSettings,
            x0: Any, heterogeneous: bool) -> SwarmResult:
    """CLPSO / HCLPSO main loop (parameters in the module docstring)."""
    lo_, hi_ = _box(lo, hi)
    sw = _init(f, lo_, hi_, rng, s, x0)
    P, D = sw.x.shape
    n_explore = max(1, int(round(0.4 * P))) if heterogeneous else P
    pools = [np.arange(n_explore) if (heterogeneous and i < n_explore) else np.arange(P)
             for i in range(P)]
    pc = _learning_probability(P)
    ex = np.array([_exemplar(i, pools[i], sw.pf, pc[i], D, rng) for i in range(P)])
    stall = np.zeros(P, dtype=int)
    cols = np.arange(D)
    gap = 5 if heterogeneous else s.refresh_gap
    for it in range(s.iterations):
        frac = it / max(s.iterations - 1, 1)
        w = (0.99 - 0.79 * frac) if heterogeneous else (0.9 - 0.5 * frac)
        before = sw.pf.copy()
        for i in range(P):
            r = rng.uniform(size=D)
            target = sw.pbest[ex[i], cols]
            if not heterogeneous:
                sw.v[i] = w * sw.v[i] + 1.49445 * r * (target - sw.x[i])
            elif i < n_explore:
                sw.v[i] = w * sw.v[i] + (3.0 - 1.5 * frac) * r * (target - sw.x[i])
            else:
                r2 = rng.uniform(size=D)
                sw.v[i] = (w * sw.v[i] + (2.5 - 2.0 * frac) * r * (target - sw.x[i])
                           + (0.5 + 2.0 * frac) * r2 * (sw.gbest - sw.x[i]))
        _move(sw, f, lo_, hi_, s)
        stall = np.where(sw.pf < before, 0, stall + 1)
        for i in np.flatnonzero(stall >= gap):
            ex[i] = _exemplar(i, pools[i], sw.pf, pc[i], D, rng)
            stall[i] = 0
    return _result(sw, "hclpso" if heterogeneous else "clpso")


def clpso(f: Objective, lo: Any, hi: Any, rng: np.random.Generator,
          s: SwarmSettings | None = None, x0: Any = None) -> SwarmResult:
    """Comprehensive-learning PSO (Liang, Qin, Suganthan & Baskar 2006)."""
    return _cl_run(f, lo, hi, rng, s or SwarmSettings(), x0, heterogeneous=False)


def hclpso(f: Objective, lo: Any, hi: Any, rng: np.random.Generator,
           s: SwarmSettings | None = None, x0: Any = None) -> SwarmResult:
    """Heterogeneous comprehensive-learning PSO (Lynn & Suganthan 2015)."""
    return _cl_run(f, lo, hi, rng, s or SwarmSettings(), x0, heterogeneous=True)


def differential_evolution(f: Objective, lo: Any, hi: Any, rng: np.random.Generator,
                           s: SwarmSettings | None = None, x0: Any = None) -> SwarmResult:
    """DE/rand/1/bin: trial = x_r1 + F (x_r2 − x_r3), binomial crossover CR, greedy selection."""
    s = s or SwarmSettings()
    if s.particles < 4:
        raise InputError("particles", f"DE/rand/1 needs at least 4 individuals, got "
                                      f"{s.particles}")
    lo_, hi_ = _box(lo, hi)
    sw = _init(f, lo_, hi_, rng, s, x0)
    P, D = sw.x.shape
    pop, fit = sw.pbest, sw.pf
    for _ in range(s.iterations):
        idx = np.array([rng.choice(np.delete(np.arange(P), i), size=3, replace=False)
                        for i in range(P)])
        mutant = np.clip(pop[idx[:, 0]] + s.de_F * (pop[idx[:, 1]] - pop[idx[:, 2]]), lo_, hi_)
        cross = rng.uniform(size=(P, D)) < s.de_CR
        cross[np.arange(P), rng.integers(D, size=P)] = True
        trial = np.where(cross, mutant, pop)
        ft = np.asarray(f(trial), dtype=float).reshape(P)
        sw.evals += P
        better = ft <= fit
        pop[better], fit[better] = trial[better], ft[better]
        sw.g = int(np.argmin(fit))
        sw.history.append(float(fit[sw.g]))
    sw.x = pop.copy()
    return _result(sw, "de")


OPTIMIZERS: dict[str, Callable[..., SwarmResult]] = {
    "cpso": chaotic_pso, "pso": inertia_pso, "clpso": clpso, "hclpso": hclpso,
    "de": differential_evolution,
}


def minimize(method: str, f: Objective, lo: Any, hi: Any, rng: np.random.Generator,
             settings: SwarmSettings | None = None, x0: Any = None) -> SwarmResult:
    """Run optimiser ``method`` (a key of :data:`OPTIMIZERS`) on f over the box [lo, hi]."""
    if method not in OPTIMIZERS:
        raise InputError("method", f"unknown optimiser {method!r}; known: "
                                   f"{', '.join(OPTIMIZERS)}")
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng", "must be a numpy.random.Generator (seeded by the caller)")
    return OPTIMIZERS[method](f, lo, hi, rng, settings, x0)
