"""Shared inputs of the report, computed once and handed to the sections that use them.

* ``designs:5.1`` / ``designs:5.2`` / ``designs:5.3``: the repaired designs of one theorem on
  the report's grid of plants and sampling periods (the theorem sections, the closed loop,
  Table 5-3, Fig 5-12 and the word-length study all use them);
* ``wl-prep:5.4@0.01``: the Table 5-2 word-length preparation (design, both programs, float
  references) reused by the Table 5-2 cells, the word-length sweep and the minimum-bits search;
  ``wl-prep:5.4@0.001`` the same at T = 0.001 s for the part-only studies (and Table 5-2 at
  T = 0.001 s in the full run);
* ``gains``: the Theorem 5.2 gain file (sbw2, T = 0.01 s) written by ``sbw-design synth``;
* ``cdir:<controller>:<target>``: one ``sbw-design codegen`` directory, used by the generated-C
  section and by the runtime-error proofs.

Every design is made with the options ``sbw-design synth`` and the closed loop use (repaired
form, decay :func:`~sbw_design.design.synth.default_decay`), so handing it over changes no
number.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Mapping
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from sbw_design.report.compute import Context, Task

__all__ = ["design_grid", "designs", "design_key", "gains_of", "prepare_from", "tasks",
           "part_duration",
           "cli", "CODEGEN_CONTROLLERS", "C_TARGETS"]

THEOREMS = ("5.1", "5.2", "5.3")
C_TARGETS = ("c-double", "c-float", "c-fixed16", "c-fixed32")
#: controllers the generated-C sections build: label -> ``sbw-design codegen`` arguments
CODEGEN_CONTROLLERS: dict[str, tuple[str, ...]] = {
    "delta-mpc": (), "q-mpc": ("--controller", "q-mpc"),
    "classic-mpc": ("--controller", "classic-mpc"), "pd": ("--controller", "pd")}


def design_key(plant: str, T: float) -> str:
    """Key of one design in a ``designs:*`` value."""
    return f"{plant}@{T:g}"


def design_grid(quick: bool) -> tuple[tuple[str, float], ...]:
    """(plant, T) of every shared design: the theorem sections' grid plus what the closed
    loop, Table 5-3 and the word-length study use (all sbw2, T ≤ 0.1 s)."""
    if quick:
        return tuple(("sbw2", T) for T in (0.1, 0.01, 0.001))
    return tuple((p, T) for p in ("sbw2", "sbw6") for T in (0.1, 0.01, 0.001, 1e-4))


def designs(ctx: Context, inputs: Mapping[str, Any], *, theorem: str) -> dict[str, Any]:
    """Repaired designs of ``theorem`` on :func:`design_grid`: key -> Design, or the error
    text of a design that failed."""
    from sbw_design.model.plant import builtin
    from sbw_design.report.theorems import _design

    out: dict[str, Any] = {}
    for pname, T in design_grid(ctx.quick):
        try:
            out[design_key(pname, T)] = _design(builtin(pname), theorem, T)
        except Exception as exc:  # noqa: BLE001 - the theorem section shows it as failed
            out[design_key(pname, T)] = f"{type(exc).__name__}: {exc}"
    return out


def gains_of(inputs: Mapping[str, Any], theorem: str, T: float,
             plant: str = "sbw2") -> dict[str, np.ndarray]:
    """The gains of one shared design (raises when that design failed)."""
    d = inputs[f"designs:{theorem}"][design_key(plant, T)]
    if isinstance(d, str):
        raise RuntimeError(f"Theorem {theorem} design at {plant}, T = {T:g} failed: {d}")
    return {k: np.asarray(v, dtype=float) for k, v in d.gains.items()}


def prepare_from(cfg: Any, inputs: Mapping[str, Any]) -> Any:
    """:func:`sbw_design.studies.wordlength.prepare` with the shared design of the scheme's
    theorem (the same design, Lyapunov matrices, decay and source text it would make)."""
    from sbw_design.design.synth import default_decay
    from sbw_design.studies.wordlength import prepare

    d = inputs[f"designs:{cfg.theorem}"][design_key(cfg.plant, cfg.T)]
    if isinstance(d, str):
        raise RuntimeError(f"Theorem {cfg.theorem} design failed: {d}")
    return prepare(cfg, gains=d.gains, lyapunov=d.lyapunov,
                   decay=float(d.settings.get("decay", 0.0)),
                   source=f"Theorem {cfg.theorem} repaired, decay {default_decay(cfg.T):g} 1/s")


def part_duration(quick: bool) -> float:
    """Run length [s] of the word-length study's T = 0.001 s part-only studies."""
    return 2.0 if quick else 10.0


def wordlength_prep(ctx: Context, inputs: Mapping[str, Any], *, T: float) -> Any:
    """A scheme 5.4 word-length preparation: at T = 0.01 s the Table 5-2 one (10 s), at
    T = 0.001 s the one of the part-only studies (and of Table 5-2 at T = 0.001 s in the full
    run, where both last 10 s)."""
    from sbw_design.studies.wordlength import StudyConfig

    duration = 10.0 if T == 0.01 else part_duration(ctx.quick)
    return prepare_from(StudyConfig(scheme="5.4", T=T, duration=duration), inputs)


def cli(*args: str, cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    """Run ``sbw-design ARGS`` (this interpreter's package) in ``cwd``."""
    return subprocess.run([sys.executable, "-m", "sbw_design", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


GAINS_ARGS = ("synth", "--theorem", "5.2", "--plant", "sbw2", "--T", "0.01", "--decay", "30")


def gains_file(ctx: Context, inputs: Mapping[str, Any]) -> dict[str, str]:
    """``sbw-design synth`` of the generated-C sections' gain file, in the run's work
    directory; returns its path and the command (as a reviewer would type it)."""
    work = Path(ctx.work)
    work.mkdir(parents=True, exist_ok=True)
    r = cli(*GAINS_ARGS, "-o", str(work / "gains.json"), cwd=work)
    if r.returncode != 0:
        raise RuntimeError(f"synth failed: {r.stderr.strip()[-300:]}")
    return {"path": str(work / "gains.json"),
            "command": "sbw-design " + " ".join(GAINS_ARGS) + " -o gains.json"}


def codegen_dir(ctx: Context, inputs: Mapping[str, Any], *, controller: str,
                target: str) -> dict[str, str]:
    """``sbw-design codegen`` of one controller and target from the shared gain file."""
    work = Path(ctx.work)
    name = f"{controller}-{target}"
    extra = CODEGEN_CONTROLLERS[controller]
    r = cli("codegen", "--gains", inputs["gains"]["path"], "--target", target, *extra, "-o",
            str(work / name), cwd=work)
    if r.returncode != 0:
        raise RuntimeError(f"codegen {controller} {target} failed: {r.stderr.strip()[-300:]}")
    return {"path": str(work / name), "name": name,
            "command": " ".join(("sbw-design codegen --gains gains.json --target", target,
                                 *extra, "-o", name))}


def tasks(quick: bool, controllers: tuple[str, ...]) -> list[Task]:
    """The shared tasks of a run (weights: seconds on one core, measured)."""
    n = len(design_grid(quick))
    out = [Task(f"designs:{th}", partial(designs, theorem=th),
                weight=(0.25 if th == "5.3" else 0.06) * n) for th in THEOREMS]
    out += [Task(f"wl-prep:5.4@{T:g}", partial(wordlength_prep, T=T), ("designs:5.2",),
                 weight=w) for T, w in ((0.01, 1.0), (0.001, 3.0 if quick else 8.0))]
    out.append(Task("gains", gains_file, weight=1.5))
    out += [Task(f"cdir:{c}:{t}", partial(codegen_dir, controller=c, target=t), ("gains",),
                 weight=2.0) for c in controllers for t in C_TARGETS]
    return out
