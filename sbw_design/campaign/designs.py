"""Gains of a campaign: designed once per (plant, T, theorem), kept as verified gain files.

The client designs every gain file the pending cases need with the repaired LMIs and the
project defaults (:func:`sbw_design.design.synth.design`, ``DesignOptions()``) before any
case is scattered, and writes it to ``DIR/gains/`` (atomic, schema ``sbw-design/gains/v1``);
a re-run reads it back instead of re-solving. Workers receive the file's text and call
:func:`~sbw_design.design.synth.verify_gainfile` before use (:func:`verified_gains`, memoised
per process by the text's SHA-256). A design that fails (infeasible, solver error) is not an
abort: its cases are recorded with the error.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sbw_design.campaign.case import CaseDef
from sbw_design.campaign.memo import BoundedMemo
from sbw_design.design.gainfile import gainfile_from_dict, read_gainfile, write_gainfile
from sbw_design.errors import SbwError, VerificationFailed
from sbw_design.model.plant import load_plant

__all__ = ["Design", "gains_dir", "design_all", "verified_gains", "load_case_plant",
           "design_file_name"]

#: verified gains (or why they failed) by the SHA-256 of the gain file's text, on the worker
_VERIFIED = BoundedMemo(32)


@dataclass(frozen=True)
class Design:
    """Outcome of one design: the gain file's JSON text, or the error that prevented it."""

    key: tuple[str, float, str]
    text: str | None
    error: str | None
    seconds: float = 0.0


def gains_dir(out_dir: str | Path) -> Path:
    """``DIR/gains``."""
    return Path(out_dir) / "gains"


def design_file_name(key: tuple[str, float, str]) -> str:
    """File name of a design: ``<plant>-T<T>-th<theorem>.json`` (a plant file by its hash)."""
    plant, T, th = key
    tag = plant.replace("toml:", "toml-")[:21]
    return f"{tag}-T{T!r}-th{th}.json"


def load_case_plant(case: CaseDef) -> Any:
    """The nominal plant of a case (built-in, or its TOML file with the hash checked)."""
    if case.plant_file is None:
        return load_plant(case.plant)
    path, sha = case.plant_file
    raw = Path(path).read_bytes()
    if hashlib.sha256(raw).hexdigest() != sha:
        raise SbwError(f"plant file {path} changed since the campaign was defined")
    return load_plant(path)


def _one(case: CaseDef, folder: Path) -> Design:
    import time

    from sbw_design.design.synth import DesignOptions, design

    key = case.design_key
    assert key is not None
    target = folder / design_file_name(key)
    if target.exists():
        return Design(key, target.read_text(encoding="utf-8"), None)
    t0 = time.perf_counter()
    try:
        gf = design(load_case_plant(case), key[2], "repaired", case.T, DesignOptions())
        write_gainfile(target, gf)
        read_gainfile(target)  # what we ship must read back
    except Exception as exc:  # noqa: BLE001 - a failed design is recorded, not an abort
        return Design(key, None, f"design of Theorem {key[2]} at T = {case.T:g} s failed: "
                                 f"{exc}", time.perf_counter() - t0)
    return Design(key, target.read_text(encoding="utf-8"), None, time.perf_counter() - t0)


def design_all(cases: Iterable[CaseDef], out_dir: str | Path,
               on_design: Any = None) -> dict[tuple[str, float, str], Design]:
    """One design per distinct ``design_key`` of ``cases`` (existing files are reused).

    ``on_design(design)`` is called after each one (progress).
    """
    folder = gains_dir(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    out: dict[tuple[str, float, str], Design] = {}
    for case in cases:
        key = case.design_key
        if key is None or key in out:
            continue
        out[key] = _one(case, folder)
        if on_design is not None:
            on_design(out[key])
    return out


def verified_gains(text: str) -> dict[str, np.ndarray]:
    """Parse a gain file's text and verify its certificate (worker side, once per process per
    file); VerificationFailed when the certificate does not hold."""
    from sbw_design.design.synth import verify_gainfile

    def build() -> dict[str, np.ndarray] | str:
        gf = gainfile_from_dict(json.loads(text))
        cert = verify_gainfile(gf)
        if not cert.holds:  # remembered too: every case of the grid point fails the same way
            return (f"gain file (Theorem {gf.theorem}, T = {gf.T:g} s): certificate does not "
                    "hold: " + "; ".join(cert.reasons))
        return {k: np.asarray(v, dtype=float) for k, v in gf.gains.items()}

    got = _VERIFIED.get(hashlib.sha256(text.encode("utf-8")).hexdigest(), build)
    if isinstance(got, str):
        raise VerificationFailed(got)
    return got
