"""Cases: one grid point × one seed, a pure function of its definition.

A :class:`CaseDef` holds every case key resolved (defaults filled in, ``qp = "auto"`` turned
into the method that runs), the seed index and the uncertainty spreads. Its ``case_id`` is the
SHA-256 (first 20 hex digits) of the canonical JSON of that definition, in which a plant or
fault file is named by the SHA-256 of its bytes (so moving a file keeps the ids, editing it
changes them). The tool version is *not* part of the id.

Random draws (:func:`draws`): ``numpy.random.default_rng(SeedSequence(entropy))`` with
the entropy taken from a stable hash of (base_seed, seed) only, so all grid points share the
same standard variates per seed (common random numbers: controllers, periods and engines
are compared on the same perturbed plants, faults and noise). A spread scales its variate;
a zero spread still consumes its draw, so changing one spread never moves the others.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from sbw_design.campaign.spec import CampaignSpec, Uncertainty
from sbw_design.control.controllers import required_theorem
from sbw_design.sim.faults import Fault, Scenario, Term, vary_A

__all__ = ["CaseDef", "Draws", "draws", "enumerate_cases", "case_from_definition",
           "perturb_plant", "perturb_scenario", "DEFINITION_VERSION"]

#: bump when the meaning of a definition changes (it is part of every case id)
DEFINITION_VERSION = 1
_ID_HEX = 20


def _sha(obj: Any) -> str:
    blob = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class CaseDef:
    """One case. Units: T, duration in s; lam on Δu² [1/V²]; bits None = float64 controller.

    ``plant``/``scenario``: as written in the spec; ``plant_file``/``scenario_file``:
    (absolute path, SHA-256) of a TOML file, None for built-ins and catalogue names.
    """

    plant: str
    controller: str
    scheme: str
    scenario: str
    section: str
    T: float
    duration: float
    Ny: int
    Nu: int
    lam: float
    bits: int | None
    engine: str
    qp: str
    qp_iters: int
    qp_restart: int
    seed: int
    base_seed: int
    uncertainty: Uncertainty
    plant_file: tuple[str, str] | None = None
    scenario_file: tuple[str, str] | None = None

    @property
    def plant_ref(self) -> str:
        """Identity of the plant: built-in name or ``toml:<sha256>``."""
        return f"toml:{self.plant_file[1]}" if self.plant_file else self.plant

    @property
    def scenario_ref(self) -> str:
        """Identity of the fault scenario: catalogue name or ``toml:<sha256>``."""
        return f"toml:{self.scenario_file[1]}" if self.scenario_file else self.scenario

    @property
    def theorem(self) -> str | None:
        """Theorem of the gains the controller needs (None for pd)."""
        return required_theorem(self.controller, self.scheme)

    def canonical(self, *, with_seed: bool = True) -> dict[str, Any]:
        """The identity of the case as a JSON-able dict (what ``case_id`` hashes)."""
        d = {"v": DEFINITION_VERSION, "plant": self.plant_ref, "controller": self.controller,
             "scheme": self.scheme, "scenario": self.scenario_ref, "section": self.section,
             "T": self.T, "duration": self.duration, "Ny": self.Ny, "Nu": self.Nu,
             "lam": self.lam, "bits": self.bits, "engine": self.engine, "qp": self.qp,
             "qp_iters": self.qp_iters, "qp_restart": self.qp_restart,
             "base_seed": self.base_seed, "uncertainty": self.uncertainty.to_dict()}
        if with_seed:
            d["seed"] = self.seed
        return d

    @functools.cached_property
    def case_id(self) -> str:
        """Stable id: first 20 hex digits of the SHA-256 of :meth:`canonical` (computed once
        per instance: the case is frozen, and the planner, the writer and the worker ask for
        it many times)."""
        return _sha(self.canonical())[:_ID_HEX]

    @functools.cached_property
    def cell_id(self) -> str:
        """Id of the grid point (the case without its seed)."""
        return _sha(self.canonical(with_seed=False))[:_ID_HEX]

    @property
    def design_key(self) -> tuple[str, float, str] | None:
        """(plant identity, T, theorem) of the gains; None when no gains are needed."""
        th = self.theorem
        return None if th is None else (self.plant_ref, self.T, th)

    @functools.cached_property
    def program_id(self) -> str:
        """Id of the controller program (design + controller + settings + QP method)."""
        keys = ("plant", "controller", "scheme", "T", "Ny", "Nu", "lam", "qp", "qp_iters",
                "qp_restart")
        c = self.canonical()
        return _sha({k: c[k] for k in keys})[:_ID_HEX]

    def definition(self) -> dict[str, Any]:
        """Everything needed to rebuild the case (:func:`case_from_definition`)."""
        d = asdict(self)
        d["uncertainty"] = self.uncertainty.to_dict()
        return d


def case_from_definition(data: Mapping[str, Any]) -> CaseDef:
    """Inverse of :meth:`CaseDef.definition`."""
    d = dict(data)
    d["uncertainty"] = Uncertainty(**d["uncertainty"])
    for k in ("plant_file", "scenario_file"):
        if d.get(k) is not None:
            d[k] = tuple(d[k])
    return CaseDef(**d)


def _resolve_qp(pt: Mapping[str, Any]) -> str:
    """``auto``: DAQP on the Python engine, the exact active-set QP in the C kernel, the
    fixed-iteration method for fixed point."""
    if pt["qp"] != "auto":
        return str(pt["qp"])
    if pt["bits"] is not None:
        return "fgm"
    return "daqp" if pt["engine"] == "python" else "exact"


def enumerate_cases(spec: CampaignSpec) -> list[CaseDef]:
    """All cases of the spec: grid points in grid order, seeds 0 … seeds−1 within each."""
    out = []
    for pt in spec.points():
        pf = spec.plant_files.get(pt["plant"])
        sf = spec.scenario_files.get(pt["scenario"])
        for seed in range(spec.seeds):
            out.append(CaseDef(
                plant=pt["plant"], controller=pt["controller"], scheme=pt["scheme"],
                scenario=pt["scenario"], section=pt["section"], T=float(pt["T"]),
                duration=float(pt["duration"]), Ny=int(pt["Ny"]), Nu=int(pt["Nu"]),
                lam=float(pt["lam"]), bits=pt["bits"], engine=pt["engine"],
                qp=_resolve_qp(pt), qp_iters=int(pt["qp_iters"]),
                qp_restart=int(pt["qp_restart"]), seed=seed, base_seed=spec.base_seed,
                uncertainty=spec.uncertainty, plant_file=tuple(pf) if pf else None,
                scenario_file=tuple(sf) if sf else None))
    return out


@dataclass(frozen=True)
class Draws:
    """The realised perturbations of one case (relative factors are 1 + value).

    a, b, friction, fault_scale: relative changes [-]; fault_shift [s]; noise_seed: the seed
    of the output-noise generator handed to the closed loop.
    """

    a: float
    b: float
    friction: float
    fault_scale: float
    fault_shift: float
    noise_seed: int


def draws(case: CaseDef) -> Draws:
    """The case's draws: a pure function of (base_seed, seed) and the spreads."""
    h = hashlib.sha256(f"sbw-campaign/draws/v1/{case.base_seed}/{case.seed}".encode())
    rng = np.random.default_rng(np.random.SeedSequence(int.from_bytes(h.digest()[:16], "big")))
    u = case.uncertainty
    if u.distribution == "uniform":
        xi = rng.uniform(-1.0, 1.0, 5)
    else:
        xi = np.clip(rng.standard_normal(5), -3.0, 3.0)
    noise_seed = int(rng.integers(0, 2**62))
    return Draws(a=float(u.a_variation * xi[0]), b=float(u.b_variation * xi[1]),
                 friction=float(u.friction_variation * xi[2]),
                 fault_scale=float(u.fault_scale * xi[3]),
                 fault_shift=float(u.fault_shift * xi[4]), noise_seed=noise_seed)


def perturb_plant(plant: Any, d: Draws, mode: str = "dynamics") -> Any:
    """The simulated plant of a case: A, B = E and F_c changed by the draws (identity when all
    are zero); the controller keeps the nominal plant."""
    p = vary_A(plant, d.a, mode) if d.a else plant
    if d.b:
        p = replace(p, B=np.asarray(p.B) * (1.0 + d.b), E=np.asarray(p.E) * (1.0 + d.b))
    if d.friction:
        p = replace(p, friction=float(p.friction) * (1.0 + d.friction))
    return p


def _term(t: Term, scale: float, shift: float) -> Term:
    return replace(t, amplitude=t.amplitude * scale, offset=t.offset * scale,
                   slope=t.slope * scale, start=t.start + shift, end=t.end + shift,
                   times=tuple(x + shift for x in t.times))


def perturb_scenario(sc: Scenario, d: Draws, noise_sd: float) -> Scenario:
    """The scenario with fault size × (1 + fault_scale), fault times + fault_shift [s] and
    output noise of standard deviation ``noise_sd`` [rad] (sine and linear shapes keep their
    absolute time argument, as printed; only their windows move)."""
    out = sc
    if d.fault_scale or d.fault_shift:
        s, h = 1.0 + d.fault_scale, d.fault_shift
        f: Fault = sc.fault
        f = replace(f, additive=tuple(_term(t, s, h) for t in f.additive),
                    effectiveness=tuple(_term(t, s, h) for t in f.effectiveness))
        out = replace(out, fault=f)
    if noise_sd:
        out = replace(out, output_noise_sd=float(noise_sd))
    return out
