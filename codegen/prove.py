"""Prove a generated C directory free of runtime errors with Frama-C EVA.

``prove(directory)`` reads the directory's ``sbw_meta.json`` (:mod:`codegen.meta`), writes a
generated analysis driver ``sbw_prove_driver.c`` beside the code, runs ``frama-c -eva`` on the
driver and the controller sources, and writes ``proof.json`` (and EVA's property report
``proof_report.csv``) into the directory. From a shell: ``python -m codegen.prove DIR…``. The
verdict is ``"proven"`` only with 0 alarms, every statement of ``sbw_ctrl_step`` reached, and
(float targets) the state box shown invariant; otherwise ``"not proven: …"`` with what *was*
shown (``claims``), or ``"error: …"``.

What the drivers assume
-----------------------
Fixed-point targets (``c-fixed16``/``c-fixed32``): every input channel takes every value of
``sbw_real`` (the full integer range, ``Frama_C_interval``) on every step, for an unbounded
number of steps (``while (Frama_C_nondet(0, 1))``) from ``sbw_ctrl_init``; the state is
whatever the code holds (EVA computes its invariant itself).

Float targets (``c-double``/``c-float``): one step from *any* state inside the box of
``sbw_meta.json`` (:mod:`codegen.ranges`: a bound of every reachable state of the exact linear
abstraction, widened for rounding), every input channel in its declared range (``|v| ≤
max_abs``), every other byte of the state struct (temporaries, CasADi work arrays) arbitrary
(``Frama_C_make_unknown``: NaN and infinity bit patterns included, so a temporary read before
it is written would raise an alarm). The driver asserts that the step returns 0, its outputs
are finite and every state entry is back inside the box: if EVA shows all of them, the box is
invariant and, by induction from the initial state (inside the box), every step of every run is
free of runtime errors. An entry the range analysis cannot bound gets the metadata's *fallback*
box (a simulation range): one step from that box is still analysed, but the verdict cannot be
"proven".

A state the step clamps in place (a declared state limit, ``state_limits`` of the metadata:
the nominal model and observer of the scheme-5.4 MPCs, the observer of classic MPC,
:mod:`sbw_design.control.limits`) has the limit as its box, invariant by construction; the
claim names these limits, since the proven program is the one with them (they do not bind for
inputs in range, except the nominal angle's, a physical limit of twice the steering range: see
that module).

The generated exact QP solver (``sbw_qpN_qp.c``) keeps a work storage between calls (the
factor the warm start reuses): static, outside the state struct.  Its ``prove_havoc`` hook
(compiled for Frama-C only) sets it to any content the solver can leave in it (working-set
size in [0, NZ], row indices in [0, NR), signs in [−1, 1], every stored real within the
solver's saturation ±SAT, multipliers and pivots ≥ 0) before the step, and its
``prove_check`` asserts after the step that the content is in that set again: the storage
joins the induction.  The solver keeps its floats finite for this by construction (saturated
iterates, denominators bounded away from 0: :mod:`mpc_qp.active_set_kernel`).

EVA options (:data:`FIXED_OPTIONS`, :data:`FLOAT_OPTIONS`, measured on the thesis controllers,
sbw2, T = 0.01, 40 QP iterations): signed overflow, signed downcast (value-changing conversion
to a signed type), right shift of a negative value, invalid memory accesses, uninitialised
reads and non-finite floats are all alarms; ``-eva-auto-loop-unroll`` unrolls the bounded loops
(the QP iterations) so the float iterates are not widened; ``-machdep x86_32`` gives the
ILP32 data model of a Cortex-M.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import ProgramError
from .meta import META_FILE

__all__ = ["Alarm", "ProofResult", "prove", "main", "driver_source", "FIXED_OPTIONS",
           "FLOAT_OPTIONS", "PROOF_FILE", "DRIVER_FILE", "REPORT_FILE"]

PROOF_FILE = "proof.json"
DRIVER_FILE = "sbw_prove_driver.c"
REPORT_FILE = "proof_report.csv"
_COMMON = ["-machdep", "x86_32", "-warn-signed-overflow", "-warn-signed-downcast",
           "-warn-right-shift-negative", "-warn-left-shift-negative",
           "-warn-special-float", "non-finite", "-eva-no-show-progress",
           "-eva-warn-undefined-pointer-comparison", "all"]
#: EVA options of the fixed-point targets (unbounded run)
FIXED_OPTIONS = ["-eva-precision", "1", *_COMMON]
#: EVA options of the float targets (one step from the box)
FLOAT_OPTIONS = ["-eva-precision", "2", "-eva-auto-loop-unroll", "1024", *_COMMON]
_FIXED = ("c-fixed16", "c-fixed32")
_FLOAT = {"c-double": ("double", "Frama_C_double_interval"),
          "c-float": ("float", "Frama_C_float_interval")}
_OK = ("Valid", "Considered valid", "Valid under hyp.", "Valid but dead",
       "Valid (restricted to the reachable part)")


@dataclass(frozen=True)
class Alarm:
    """One property EVA could not show: where, what kind, the ACSL text, its status."""

    file: str
    line: int
    function: str
    kind: str
    property: str
    status: str


@dataclass
class ProofResult:
    """What :func:`prove` established (also written as ``proof.json``)."""

    directory: str
    target: str
    controller: str
    verdict: str
    reasons: list[str]
    claims: list[str]
    alarms: list[Alarm]
    checks: list[dict[str, Any]]
    coverage: dict[str, list[int]]
    step_coverage: float
    assumptions: dict[str, Any]
    analyser: str
    options: list[str]
    command: str
    seconds: float
    log_tail: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def proven(self) -> bool:
        """True iff the verdict is \"proven\"."""
        return self.verdict == "proven"

    def to_json(self) -> dict[str, Any]:
        """The JSON form written as ``proof.json``."""
        d = asdict(self)
        d["alarms"] = [asdict(a) for a in self.alarms]
        return d


# --------------------------------------------------------------------------------------------
# drivers
# --------------------------------------------------------------------------------------------


def _c_real(v: float, real: str) -> str:
    """A C literal of ``v`` exactly representable in ``real`` (the caller rounds outward)."""
    return f"{float(v)!r}" + ("f" if real == "float" else "")


def _outward(lo: float, hi: float, real: str) -> tuple[float, float]:
    """[lo, hi] rounded outward to ``real`` (float or double)."""
    t = np.float32 if real == "float" else np.float64
    a, b = t(lo), t(hi)
    if float(a) > lo:
        a = np.nextafter(a, t(-np.inf))
    if float(b) < hi:
        b = np.nextafter(b, t(np.inf))
    return float(a), float(b)


def _int_range(real: str) -> tuple[int, int]:
    """Raw range of an ``intN_t`` sbw_real."""
    bits = int(real.removeprefix("int").removesuffix("_t"))
    return -(1 << (bits - 1)), (1 << (bits - 1)) - 1


def _c_int(v: int) -> str:
    """An integer literal EVA's ACSL parser reads (no C suffixes needed)."""
    return str(int(v))


def _fixed_driver(meta: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """Driver of a fixed-point directory: every raw input, unbounded run (module doc)."""
    real = meta["real"]
    lo, hi = _int_range(real)
    clo = f"({lo + 1} - 1)"  # INT_MIN as a C constant expression
    reads = "".join(
        f"        sbw_{ch['arg']}[{ch['arg_index']}] = (sbw_real)Frama_C_interval({clo}, {hi});"
        f" /* {ch['signal']}[{ch['index']}] */\n" for ch in meta["inputs"])
    hints = "".join(f"    /*@ widen_hints sbw_s.{st['member']}, {_c_int(st['min_int'])}, "
                    f"{_c_int(st['max_int'])}; */\n" for st in meta.get("states", []))
    src = f"""/* {DRIVER_FILE} -- generated by codegen.prove: Frama-C EVA driver, target
 * {meta['target']}.  From sbw_ctrl_init, an unbounded number of steps; on every step every
 * input channel takes any value of sbw_real ({real}).  The widening hints are the raw ranges
 * of the states' Q formats (every store saturates or wraps into them): thresholds only, they
 * assume nothing.  Not part of the controller. */
#include "__fc_builtin.h"
#include "sbw_ctrl.h"

static sbw_ctrl_state sbw_s;
static sbw_real sbw_y[SBW_NY], sbw_r[SBW_NR + 1], sbw_u[SBW_NU];

int main(void)
{{
    sbw_ctrl_init(&sbw_s);
{hints}    while (Frama_C_nondet(0, 1)) {{
{reads}        (void)sbw_ctrl_step(&sbw_s, sbw_y, sbw_r, sbw_u);
    }}
    return 0;
}}
"""
    ranges = [{"channel": f"{c['signal']}[{c['index']}]", "raw_min": lo, "raw_max": hi,
               "word": c.get("word"), "frac": c.get("frac")}
              for c in meta["inputs"]]
    return src, {"inputs": ranges, "steps": "unbounded (any number, from sbw_ctrl_init)",
                 "state": "whatever the code holds (EVA's own invariant)"}


def _state_boxes(meta: dict[str, Any], real: str) -> list[dict[str, Any]]:
    """One entry per state word: env index, [lo, hi] (outward-rounded), source."""
    sb = meta["state_box"]
    fb = sb.get("fallback", {}).get("states", {})
    out = []
    for st in meta["states"]:
        b = sb["states"][st["name"]]
        for i in range(st["size"]):
            lo, hi = b["lo"][i], b["hi"][i]
            src = "bound"
            if lo is None or hi is None:
                lo, hi, src = -fb[st["name"]], fb[st["name"]], "fallback"
            lo, hi = _outward(lo, hi, real)
            out.append({"state": f"{st['name']}[{i}]", "env": st["env_offset"] + i,
                        "lo": lo, "hi": hi, "source": src})
    return out


def _float_driver(meta: dict[str, Any], qp: tuple[str, ...] = ()
                  ) -> tuple[str, dict[str, Any]]:
    """Driver of a float directory: one step from the state box (module doc); ``qp``: the
    prefixes of the generated exact QP solvers (their work storage is set to any content the
    solver can leave in it, and checked to be so again after the step)."""
    real, interval = _FLOAT[meta["target"]]
    boxes = _state_boxes(meta, real)
    ins = []
    for ch in meta["inputs"]:
        if ch["max_abs"] is None:
            raise ProgramError(f"prove: input {ch['signal']} has no declared range (max_abs)")
        lo, hi = _outward(-ch["max_abs"], ch["max_abs"], real)
        ins.append((ch, lo, hi))
    sets = "".join(f"    sbw_s.env[{b['env']}] = {interval}({_c_real(b['lo'], real)}, "
                   f"{_c_real(b['hi'], real)}); /* {b['state']} ({b['source']}) */\n"
                   for b in boxes)
    reads = "".join(f"    sbw_{ch['arg']}[{ch['arg_index']}] = {interval}({_c_real(lo, real)}, "
                    f"{_c_real(hi, real)}); /* {ch['signal']}[{ch['index']}] */\n"
                    for ch, lo, hi in ins)
    asserts = "".join(f"    /*@ assert sbw_box_{b['env']}: {b['lo']!r} <= sbw_s.env[{b['env']}]"
                      f" <= {b['hi']!r}; */ /* {b['state']} */\n" for b in boxes)
    decl = "".join(f"void {q}prove_havoc(void);\nvoid {q}prove_check(void);\n" for q in qp)
    havoc = "".join(f"    {q}prove_havoc(); /* QP work storage: any content it can hold */\n"
                    for q in qp)
    check = "".join(f"    {q}prove_check(); /* ... and after the step again */\n" for q in qp)
    src = f"""/* {DRIVER_FILE} -- generated by codegen.prove: Frama-C EVA driver, target
 * {meta['target']}.  One step from any state in the box of sbw_meta.json, every input in
 * its declared range, every other byte of the state struct arbitrary.  Not part of the
 * controller. */
#include "__fc_builtin.h"
#include "sbw_ctrl.h"

{decl}static sbw_ctrl_state sbw_s;
static sbw_real sbw_y[SBW_NY], sbw_r[SBW_NR + 1], sbw_u[SBW_NU];

int main(void)
{{
    int k, rc;
    sbw_ctrl_init(&sbw_s);
    /* every byte of the state arbitrary (also NaN/inf bit patterns), then the box */
    Frama_C_make_unknown((char *)&sbw_s, sizeof sbw_s);
{sets}{reads}{havoc}    rc = sbw_ctrl_step(&sbw_s, sbw_y, sbw_r, sbw_u);
    /*@ assert sbw_rc: rc == 0; */
    for (k = 0; k < SBW_NU; ++k) {{
        /*@ assert sbw_u_finite: \\is_finite(sbw_u[k]); */
    }}
{asserts}{check}    return 0;
}}
"""
    inputs = [{"channel": f"{ch['signal']}[{ch['index']}]", "min": lo, "max": hi,
               "declared_max_abs": ch["max_abs"]} for ch, lo, hi in ins]
    return src, {"inputs": inputs, "steps": "one step from the state box (induction)",
                 "state_box": boxes, "box_method": meta["state_box"]["method"],
                 "box_reasons": meta["state_box"]["reasons"],
                 "rho_abs": meta["state_box"].get("rho_abs", 0.0),
                 "fallback": meta["state_box"].get("fallback", {}).get("method"),
                 "state_limits": meta.get("state_limits", {}),
                 "qp_work_storage": [
                     f"{q}qp.c: any content the solver can leave in it (working-set size in "
                     "[0, NZ], rows in [0, NR), every stored real within ±SAT, multipliers and "
                     "pivots ≥ 0), checked to hold again after the step" for q in qp]}


def driver_source(meta: dict[str, Any], qp: tuple[str, ...] = ()
                  ) -> tuple[str, dict[str, Any]]:
    """(C text of the analysis driver, the assumptions it encodes) for a metadata dict;
    ``qp``: prefixes of the generated exact QP solvers of a float directory."""
    if meta["target"] in _FIXED:
        return _fixed_driver(meta)
    if meta["target"] in _FLOAT:
        return _float_driver(meta, qp)
    raise ProgramError(f"prove: unknown target {meta['target']!r}")


# --------------------------------------------------------------------------------------------
# running EVA and reading its results
# --------------------------------------------------------------------------------------------


def _sources(directory: Path, target: str) -> list[str]:
    """The controller's C files to analyse (checked to exist with header and metadata)."""
    names = ["sbw_ctrl.c"] + (["sbw_casadi.c"] if target in _FLOAT else [])
    names += sorted(p.name for p in directory.glob("sbw_qp*_qp.c"))  # generated exact QP
    missing = [n for n in names + ["sbw_ctrl.h", META_FILE] if not (directory / n).exists()]
    if missing:
        raise ProgramError(f"prove: {directory} lacks {', '.join(missing)}")
    return names


def _qp_prefixes(directory: Path, files: list[str]) -> tuple[str, ...]:
    """Prefixes of the generated exact QP solvers among ``files`` (each must define the
    Frama-C work-storage hooks: a directory written before they existed is refused)."""
    out = []
    for n in files:
        if n.endswith("_qp.c"):
            q = n.removesuffix("qp.c")
            if f"{q}prove_havoc" not in (directory / n).read_text(encoding="utf-8"):
                raise ProgramError(f"prove: {n} has no {q}prove_havoc (written by an older "
                                   "sbw-design codegen): regenerate the directory")
            out.append(q)
    return tuple(out)


def _read_report(path: Path) -> tuple[list[Alarm], list[dict[str, Any]]]:
    """(open alarms, driver checks) from EVA's CSV property report."""
    alarms: list[Alarm] = []
    checks: list[dict[str, Any]] = []
    with path.open(encoding="utf-8", newline="") as fh:
        for row in csv.DictReader(fh, delimiter="\t"):
            status, kind, prop = row["status"], row["property kind"], row["property"]
            if row["file"] == DRIVER_FILE and kind == "user assertion":
                checks.append({"line": int(row["line"]), "property": prop, "status": status,
                               "shown": status in _OK})
                continue
            if row["directory"].startswith("FRAMAC_SHARE") or status in _OK:
                continue
            alarms.append(Alarm(row["file"], int(row["line"] or 0), row["function"], kind,
                                prop, status))
    return alarms, checks


def _assert_lines(src: str) -> dict[int, str]:
    """Line → name of every named assertion of the driver (the CSV has no names)."""
    out = {}
    for n, line in enumerate(src.splitlines(), 1):
        if m := re.search(r"assert (sbw_\w+):", line):
            out[n] = m.group(1)
    return out


_COVER = re.compile(r"^\s*([A-Za-z_]\w*): (\d+) stmts out of (\d+)")


def _coverage(log: str) -> dict[str, list[int]]:
    """function → [statements reached, statements] from ``-metrics-eva-cover``."""
    out: dict[str, list[int]] = {}
    on = False
    for line in log.splitlines():
        if "Statements analyzed by Eva" in line:
            on = True
        elif on and (m := _COVER.match(line)):
            out[m.group(1)] = [int(m.group(2)), int(m.group(3))]
    return out


def _version(frama_c: str) -> str:
    """``frama-c -version``."""
    r = subprocess.run([frama_c, "-version"], capture_output=True, text=True, timeout=60)
    return r.stdout.strip() or r.stderr.strip()


def _command(frama_c: str, files: list[str], options: list[str]) -> list[str]:
    """The analysis command, run in the directory (file names relative to it)."""
    return [frama_c, "-eva", *options, "-main", "main", DRIVER_FILE, *files,
            "-report-csv", REPORT_FILE, "-then", "-metrics", "-metrics-eva-cover"]


def prove(directory: str | Path, *, options: list[str] | None = None, timeout: float = 900,
          frama_c: str = "frama-c") -> ProofResult:
    """Run EVA on the generated C directory ``directory``; write and return its verdict.

    ``options`` replaces the target's default EVA options (:data:`FIXED_OPTIONS` or
    :data:`FLOAT_OPTIONS`); ``timeout`` in s.  Raises ProgramError when the directory is not a
    generated one or ``frama_c`` is not installed.
    """
    d = Path(directory).resolve()
    if shutil.which(frama_c) is None:
        raise ProgramError(f"prove: {frama_c!r} not found (Debian package frama-c-base)")
    meta = json.loads((d / META_FILE).read_text(encoding="utf-8"))
    target = meta["target"]
    files = _sources(d, target)
    src, assumptions = driver_source(meta, _qp_prefixes(d, files))
    (d / DRIVER_FILE).write_text(src, encoding="utf-8")
    opts = list(options) if options is not None else list(
        FIXED_OPTIONS if target in _FIXED else FLOAT_OPTIONS)
    cmd = _command(frama_c, files, opts)
    (d / REPORT_FILE).unlink(missing_ok=True)
    t0 = time.perf_counter()
    try:
        # frama-c resolves relative file names against $PWD, not the process's cwd
        env = dict(os.environ, PWD=str(d))
        r = subprocess.run(cmd, cwd=d, env=env, capture_output=True, text=True,
                           timeout=timeout)
        log, rc = r.stdout + r.stderr, r.returncode
    except subprocess.TimeoutExpired as exc:
        log, rc = f"timeout after {timeout} s: {exc}", -1
    seconds = time.perf_counter() - t0
    res = _result(d, meta, assumptions, opts, cmd, log, rc, seconds, _version(frama_c))
    (d / PROOF_FILE).write_text(json.dumps(res.to_json(), indent=1, ensure_ascii=False) + "\n",
                                encoding="utf-8")
    return res


def _result(d: Path, meta: dict[str, Any], assumptions: dict[str, Any], opts: list[str],
            cmd: list[str], log: str, rc: int, seconds: float, version: str) -> ProofResult:
    """Collect the report, coverage and verdict of a finished run."""
    target = meta["target"]
    alarms: list[Alarm] = []
    checks: list[dict[str, Any]] = []
    if (d / REPORT_FILE).exists():
        alarms, checks = _read_report(d / REPORT_FILE)
    names = _assert_lines((d / DRIVER_FILE).read_text(encoding="utf-8"))
    for c in checks:
        c["name"] = names.get(c["line"], "")
    cov = _coverage(log)
    step = cov.get("sbw_ctrl_step", [0, 1])
    step_cov = step[0] / step[1] if step[1] else 0.0
    verdict, reasons, claims = _verdict(target, rc, alarms, checks, step_cov, assumptions)
    command = "cd " + str(d) + " && " + " ".join(cmd)
    tail = "\n".join(log.strip().splitlines()[-15:]) if verdict.startswith("error") else ""
    return ProofResult(str(d), target, meta["controller"], verdict, reasons, claims, alarms,
                       checks, cov, step_cov, assumptions, f"Frama-C {version} (EVA)", opts,
                       command, round(seconds, 2), tail)


def _verdict(target: str, rc: int, alarms: list[Alarm], checks: list[dict[str, Any]],
             step_cov: float, assumptions: dict[str, Any]) -> tuple[str, list[str], list[str]]:
    """(verdict, reasons it is not "proven", claims that hold)."""
    if rc != 0:
        return f"error: frama-c exited with status {rc}", [f"frama-c status {rc}"], []
    reasons: list[str] = []
    claims: list[str] = []
    if alarms:
        reasons.append(f"{len(alarms)} alarm(s)")
    if step_cov < 1.0:
        reasons.append(f"sbw_ctrl_step coverage {100 * step_cov:.1f}% (< 100%)")
    fixed = target in _FIXED
    if not reasons:
        claims.append("no runtime error in sbw_ctrl_init and in every sbw_ctrl_step of an "
                      "unbounded run, for every raw value of every input channel" if fixed else
                      "one sbw_ctrl_step from any state in the box, inputs in their declared "
                      "ranges: no runtime error")
    if not fixed:
        _float_claims(checks, assumptions, reasons, claims)
    if reasons:
        return "not proven: " + "; ".join(reasons), reasons, claims
    return "proven", reasons, claims


def _float_claims(checks: list[dict[str, Any]], assumptions: dict[str, Any],
                  reasons: list[str], claims: list[str]) -> None:
    """Status of the driver's assertions: return code, finite outputs, box invariance."""
    def shown(name: str) -> list[bool]:
        """Shown/not shown of every driver assertion named ``name``."""
        return [c["shown"] for c in checks if c.get("name") == name]
    rc_ok, fin_ok = shown("sbw_rc"), shown("sbw_u_finite")
    box = {b["env"]: b for b in assumptions["state_box"]}
    box_ok = {}
    for c in checks:
        m = re.search(r"sbw_s\.env\[(\d+)\]", c["property"])
        if m:
            box_ok[int(m.group(1))] = c["shown"]
    if rc_ok and all(rc_ok) and fin_ok and all(fin_ok):
        claims.append("sbw_ctrl_step returns 0 and its outputs are finite (one step from the box)")
    else:
        reasons.append("return code / finite outputs not shown")
    fall = [b["state"] for b in box.values() if b["source"] == "fallback"]
    if fall:
        reasons.append(f"no bound for {', '.join(fall)} ({'; '.join(assumptions['box_reasons'])})"
                       "; a simulation range was used for them")
    out = [box[e]["state"] for e, ok in sorted(box_ok.items()) if not ok]
    missing = [b["state"] for e, b in box.items() if e not in box_ok]
    if out or missing:
        why = ""
        if assumptions.get("rho_abs", 0.0) >= 1.0:
            why = (f" (no axis-aligned box is mapped into itself by one step of this update: "
                   f"ρ(|M|) = {assumptions['rho_abs']:.3g} ≥ 1, so a per-entry check cannot "
                   "succeed; the box bounds the reachable states by codegen.ranges' analysis, "
                   "which EVA does not check)")
        reasons.append(f"box invariance not shown for {', '.join(out + missing)}{why}")
    elif not fall:
        lim = assumptions.get("state_limits", {})
        qp = assumptions.get("qp_work_storage", [])
        claims.append("the state box is invariant (EVA)"
                      + (f", for {', '.join(lim)} by the step's declared state limits "
                         "(in-place clamps, sbw_meta.json state_limits)" if lim else "")
                      + (", and so is the set of QP work-storage contents" if qp else "")
                      + ": by induction every step of every run from sbw_ctrl_init is free of "
                      "runtime errors")


def main(argv: list[str] | None = None) -> int:
    """``python -m codegen.prove DIR…``: prove each directory, print its verdict.

    Exit status 0 when every directory is proven, 1 when some is not, 2 on an error.
    """
    import argparse

    ap = argparse.ArgumentParser(prog="python -m codegen.prove", description=main.__doc__)
    ap.add_argument("directories", nargs="+", type=Path)
    ap.add_argument("--timeout", type=float, default=900.0)
    args = ap.parse_args(argv)
    status = 0
    for d in args.directories:
        try:
            r = prove(d, timeout=args.timeout)
        except (ProgramError, OSError, ValueError) as exc:
            print(f"{d}: error: {exc}")
            status = 2
            continue
        print(f"{d}: {r.verdict} ({len(r.alarms)} alarms, sbw_ctrl_step coverage "
              f"{100 * r.step_coverage:.1f}%, {r.seconds:.1f} s)")
        for a in r.alarms:
            print(f"  {a.file}:{a.line}: {a.kind}: {a.property} ({a.status})")
        if r.verdict.startswith("error"):
            status = 2
        elif not r.proven:
            status = max(status, 1)
    return status


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
