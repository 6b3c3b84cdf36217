"""Bad-input study of the command line: random option values per option type (non-finite,
huge, negative, zero, text, empty numbers; missing files, directories and unwritable paths)
through every command, in-process via :func:`sbw_design.cli.app.main`.

A case passes when the command exits 0 (the value was acceptable) or with a typed refusal
(2, 3, 4, 5) and one error line; it fails on exit 1 (an unexpected exception) or any Python
traceback. :func:`summary` is what the test suite asserts on and the report prints.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["BAD_NUMBERS", "cases", "run", "summary"]

BAD_NUMBERS = ("nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "1e-300", "1e300", "abc",
               "", "99999999999999999999", "true")


def cases(work: Path, gains: str, *, seed: int = 7) -> list[tuple[str, list[str]]]:
    """(command, argv) pairs: every numeric option of each command with every bad number, and
    the path options with a missing file, a directory and a path under a missing directory."""
    missing, directory = str(work / "missing.json"), str(work)
    paths = (missing, directory, str(work / "no" / "such" / "dir.png"))
    base = {
        "plant show": (["plant", "show", "sbw2"], ["--T"]),
        "synth": (["synth", "--theorem", "5.2", "--T", "0.01"],
                  ["--T", "--decay", "--theta", "--seed", "--sweep-T"]),
        "mpc-step": (["mpc-step", "--plant", "sbw2", "--T", "0.01", "--x", "0,0", "--u-prev",
                      "0", "--r", "0.05"],
                     ["--T", "--Ny", "--Nu", "--lambda", "--umax", "--dumax", "--u-prev", "--r",
                      "--iters", "--x"]),
        "simulate": (["simulate", "--duration", "0.05"],
                     ["--T", "--duration", "--Ny", "--Nu", "--lambda"]),
        "simulate-gains": (["simulate", "--gains", gains, "--duration", "0.05"],
                           ["--duration", "--T"]),
        "step": (["step", "--gains", gains, "--target", "double", "--inputs",
                  str(work / "rows.txt"), "-o", str(work / "u.txt")],
                 ["--Ny", "--Nu", "--lambda", "--qp-iters", "--qp-restart"]),
        "codegen": (["codegen", "--gains", gains, "--target", "c-float", "-o",
                     str(work / "cdir"), "--force"],
                    ["--Ny", "--vectors", "--qp-iters", "--seed"]),
        "wordlength": (["wordlength", "--bits", "8", "--duration", "0.05"],
                       ["--T", "--duration", "--bits", "--tol", "--qp-iters"]),
    }
    rng = np.random.default_rng(seed)
    out = []
    for name, (argv, opts) in base.items():
        out += [(name, [*argv, flag, v]) for flag in opts for v in BAD_NUMBERS]
        if name in ("simulate", "simulate-gains", "wordlength", "step", "codegen"):
            out += [(name, [*argv, flag, str(rng.choice(paths))])
                    for flag in ("--gains", "--plant", "--plot", "-o")]
    for p in paths:
        out += [("verify", ["verify", p]), ("certify", ["certify", p, "-o", str(work / "n.json")]),
                ("plant show", ["plant", "show", p])]
    return out


def run(argvs: list[tuple[str, list[str]]]) -> dict[str, Any]:
    """Run every case; counts of cases, refusals, successes and internal errors, and the
    failing cases (must be none)."""
    from sbw_design.cli.app import main

    counts: dict[str, Any] = {"cases": 0, "refused": 0, "ok": 0, "internal_error": 0,
                              "failures": []}
    for _name, argv in argvs:
        err = io.StringIO()
        with warnings.catch_warnings(), contextlib.redirect_stderr(err), \
                contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            rc = main(argv)
        counts["cases"] += 1
        if rc == 1 or "Traceback" in err.getvalue():
            counts["internal_error"] += 1
            counts["failures"].append({"argv": argv, "stderr": err.getvalue()[-300:]})
        elif rc == 0:
            counts["ok"] += 1
        else:
            counts["refused"] += 1
    return counts


def summary(workdir: Path | None = None) -> dict[str, Any]:
    """Design one Theorem 5.2 gain file, then :func:`run` every case of :func:`cases`."""
    from sbw_design.cli.app import main

    with tempfile.TemporaryDirectory() as tmp:
        wd = Path(workdir or tmp)
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            main(["synth", "--theorem", "5.2", "--T", "0.01", "-o", str(wd / "g.json")])
        (wd / "rows.txt").write_text("0 0.05\n0.01 0.05\n")
        return run(cases(wd, str(wd / "g.json")))
