"""Options shared by several commands (one declaration each) and the parsers behind them.

Every option that more than one command takes is declared here once as an ``Annotated`` type,
so its flag, help text and unit read the same everywhere. The parsers turn option values into
the library's types and raise :class:`~sbw_design.errors.InputError` naming the flag.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from codegen.atomic import check_target
from codegen.exceptions import OutputError
from mpc_qp.exceptions import SettingsError
from mpc_qp.settings import MPCSettings
from sbw_design.control.controllers import CONTROLLERS
from sbw_design.errors import InputError

PLOT_SUFFIXES = (".png", ".pdf", ".svg")

#: MPCSettings field -> the flag that sets it (error messages name the flag)
MPC_FLAGS = {"Ny": "--Ny", "Nu": "--Nu", "lam": "--lambda", "u_max": "--umax",
             "du_max": "--dumax", "u_min": "--umin", "du_min": "--dumin", "y_max": "--ymax"}

Plant = Annotated[str, typer.Option(
    "--plant", help="Built-in plant (sbw2, sbw6) or a plant .toml file.")]
SamplingT = Annotated[float, typer.Option("--T", help="Sampling period [s].")]
Controller = Annotated[str, typer.Option(
    "--controller", help=f"One of: {', '.join(CONTROLLERS)}.")]
Scheme = Annotated[str, typer.Option(
    "--scheme", help="5.3 (Theorem 5.1 observer + δ-MPC) or 5.4 (Theorem 5.2 + FTC law).")]
Ny = Annotated[int, typer.Option("--Ny", help="Prediction horizon [samples].")]
Nu = Annotated[int, typer.Option("--Nu", help="Control horizon (Nu+1 free input samples).")]
Lam = Annotated[float, typer.Option("--lambda", help="Weight λ on Δu² (≥ 0).")]
Umax = Annotated[float, typer.Option("--umax", help="Input limit |u| ≤ umax [V].")]
DUmax = Annotated[float, typer.Option("--dumax", help="Increment limit |Δu| ≤ dumax [V].")]
UmaxList = Annotated[str, typer.Option(
    "--umax", help="Input limit |u| ≤ umax [V]: one number, or one per input (comma "
                   "separated).")]
DUmaxList = Annotated[str, typer.Option(
    "--dumax", help="Increment limit |Δu| ≤ dumax [V]: one number, or one per input (comma "
                    "separated).")]
Ymax = Annotated[float | None, typer.Option(
    "--ymax", help="Optional output limit |y| ≤ ymax [rad] on the prediction.")]
GainsIn = Annotated[Path, typer.Option("--gains", help="Gain file (must verify).")]
Force = Annotated[bool, typer.Option("--force", help="Replace an existing output directory.")]
AsJson = Annotated[bool, typer.Option("--json", help="Print one JSON object.")]
Seed = Annotated[int, typer.Option("--seed", help="Seed of the random draws (≥ 0).")]


def option_group(cls: type, param: str) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """Decorator: the typer command ``fn(..., <param>: cls, ...)`` gets the fields of the
    dataclass ``cls`` (each annotated as a typer option) as its options in place of ``param``,
    and receives them as one ``cls`` instance, so a group of options several commands share is
    declared once."""
    hints = inspect.get_annotations(cls, eval_str=True)
    names = [f.name for f in fields(cls)]
    group = [inspect.Parameter(f.name, inspect.Parameter.POSITIONAL_OR_KEYWORD,
                               default=f.default, annotation=hints[f.name]) for f in fields(cls)]

    def wrap(fn: Callable[..., None]) -> Callable[..., None]:
        sig = inspect.signature(fn, eval_str=True)
        own = list(sig.parameters.values())
        cut = list(sig.parameters).index(param)

        @functools.wraps(fn)
        def command(**kw: Any) -> None:
            fn(**{param: cls(**{k: kw.pop(k) for k in names})}, **kw)

        command.__signature__ = sig.replace(  # type: ignore[attr-defined]
            parameters=[*own[:cut], *group, *own[cut + 1:]])
        return command
    return wrap


def mpc_settings(Ny: int = 20, Nu: int = 4, lam: float = 1.0, u_max: Any = 2.5,
                 du_max: Any = 0.2, y_max: float | None = None) -> MPCSettings:
    """:class:`MPCSettings` from option values (limits: a number or one per input); a bad
    value names its flag (exit 2)."""
    try:
        return MPCSettings(Ny=Ny, Nu=Nu, lam=lam, u_max=u_max, du_max=du_max, y_max=y_max)
    except SettingsError as exc:
        field = exc.field.split("[")[0]
        raise InputError(MPC_FLAGS.get(field, exc.field), exc.problem) from None


def channels(text: str, n: int, flag: str, *, broadcast: bool = False) -> np.ndarray:
    """One number per channel (``n`` comma-separated finite numbers); with ``broadcast`` a
    single number is also accepted and applies to every channel."""
    try:
        vals = [float(t) for t in str(text).split(",") if t.strip() != ""]
    except ValueError:
        raise InputError(flag, f"expected {n} comma-separated number(s), got {text!r}") from None
    if broadcast and len(vals) == 1:
        vals = vals * n
    if len(vals) != n:
        raise InputError(flag, f"expected {n} comma-separated number(s) (one per "
                               f"{'channel'}), got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise InputError(flag, "entries must be finite")
    return np.array(vals)


def output_file(path: Path | None, flag: str, suffixes: tuple[str, ...] | None = None
                ) -> Path | None:
    """Check an output file option before any work: not a directory, known suffix."""
    if path is None:
        return None
    try:
        check_target(path)
    except OutputError as exc:
        raise InputError(flag, str(exc)) from None
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise InputError(flag, f"suffix must be one of {', '.join(suffixes)}, got {str(path)!r}")
    return path


def output_dir(path: Path, flag: str, force: bool) -> Path:
    """Check an output directory option before any work (exists without --force, not a dir)."""
    try:
        check_target(path, directory=True, replace=force)
    except OutputError as exc:
        raise InputError(flag, str(exc)) from None
    return path


def finite(value: float, flag: str, *, positive: bool = False) -> float:
    """A finite number (and > 0 with ``positive``), else InputError naming ``flag``."""
    if not math.isfinite(value) or (positive and value <= 0):
        raise InputError(flag, f"must be a finite number{' > 0' if positive else ''}, "
                               f"got {value!r}")
    return float(value)


#: closed-loop samples at most (duration / T) for a run
MAX_SAMPLES = 1_000_000


def samples(duration: float, T: float, flag: str = "--duration") -> int:
    """Number of samples of a run, checked before work: 1 … :data:`MAX_SAMPLES`."""
    n = duration / T
    if not n >= 1:
        raise InputError(flag, f"{duration:g} s is shorter than one sample (T = {T:g} s)")
    if n > MAX_SAMPLES:
        raise InputError(flag, f"{duration:g} s at T = {T:g} s is {n:.3g} samples; at most "
                               f"{MAX_SAMPLES} are run")
    return int(round(n))


def seed(value: int, flag: str = "--seed") -> int:
    """A seed for numpy's Generator: an integer ≥ 0."""
    if value < 0 or value >= 2**63:
        raise InputError(flag, f"must be an integer in 0…2^63 − 1, got {value}")
    return int(value)


def vector(text: str, n: int, flag: str) -> np.ndarray:
    """``n`` comma-separated finite numbers."""
    try:
        vals = [float(s) for s in text.split(",") if s.strip() != ""]
    except ValueError:
        raise InputError(flag, f"expected {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise InputError(flag, f"expected {n} comma-separated numbers, got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise InputError(flag, "entries must be finite")
    return np.array(vals)


def number_list(text: str, flag: str) -> list[float]:
    """A non-empty comma-separated list of numbers."""
    try:
        vals = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise InputError(flag, f"comma-separated numbers expected, got {text!r}") from None
    if not vals:
        raise InputError(flag, "empty list")
    return vals
