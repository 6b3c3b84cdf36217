"""Compiled closed-loop kernel: a whole run of plant + controller in one C call.

The Python reference (:func:`sbw_design.sim.closedloop.simulate_loop` with a
:class:`~sbw_design.control.adapter.ProgramController`) spends ~0.1–1.5 ms per sample in
interpreter and numpy overhead (program closures, the DAQP call with its scaling and checks,
``PlantSim.step``). The kernel removes all of it:

* the controller is C from the code generators: with ``qp = "exact"`` the exact dual
  active-set QP of :func:`codegen.qp_c.emit_qp_c` called from plain C loops for the other ops
  (:mod:`sbw_design.sim.kernel_ops`); with ``qp = "fgm"`` the C of
  :func:`codegen.casadi_c.emit_c` (target ``c-double``) for the program with its QP expanded
  into the embedded fixed-iteration dual fast-gradient method
  (:func:`codegen.program.expand_qp`) -- the same C the code generator ships;
* the plant step and the sample loop are :data:`sbw_design.sim.kernel_c.KERNEL_C`, a
  transcription of ``PlantSim.step`` and ``simulate_loop``;
* both are compiled once per controller program (i.e. per design, T and settings) with
  ``gcc -O2 -ffp-contract=off`` into a shared library, cached on disk by the SHA-256 of the
  sources and flags (``$SBW_KERNEL_CACHE``, default ``~/.cache/sbw-design/kernels``) and in the
  process, and loaded with :mod:`ctypes`;
* the reference, fault, disturbance and noise sequences are computed in numpy exactly as
  ``simulate_loop`` computes them and passed in; the run comes back as the same
  :class:`~sbw_design.sim.closedloop.RunResult`, so :func:`~sbw_design.sim.closedloop.summarize`
  applies unchanged.

Agreement (tests/sbw_design/campaign/test_kernel.py, docs/campaign.md §6): against the Python
reference running the *same controller* (the same expanded program for ``fgm``, the Python twin
of the active-set solver for ``exact``) the runs agree to rounding -- |Δδ_f| ≤ 1e-9 rad,
|Δu| ≤ 1e-7 V; the C and numpy differ only in the summation order of small matrix-vector
products (~1e-16 relative per op), which the stable closed loop carries but does not amplify.
Against the DAQP reference the exact kernel agrees to the same tolerance; the ``fgm`` one
differs by the embedded method's truncation error (reported separately, not a tolerance of the
kernel).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from codegen.program import Program, QPSolve, expand_qp
from sbw_design.errors import InputError, SbwError
from sbw_design.model.driver import ConstantReference, Driver
from sbw_design.model.plantsim import PlantSim, build_plantsim
from sbw_design.model.vehicle import Vehicle
from sbw_design.sim import kernel_c as kc
from sbw_design.sim.closedloop import RunResult, resolve_run
from sbw_design.sim.faults import Scenario, vary_A

__all__ = ["CFLAGS", "KernelError", "CompiledLoop", "compile_loop", "simulate_kernel",
           "kernel_cache_dir", "LoopInputs", "loop_inputs"]

#: compiler flags: -O2, no FMA contraction and no fast-math, so the bits do not depend on
#: the machine (x86-64 and aarch64 alike); hidden symbols except the kernel entry point
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off",
          "-fno-math-errno")
_LOCK = threading.Lock()
_LOADED: dict[str, Any] = {}
_DBL = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_INT = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")


class KernelError(SbwError):
    """The kernel could not be built or run (no C compiler, compile error, bad plant)."""

    exit_code = 1


def kernel_cache_dir() -> Path:
    """Directory of compiled kernels: ``$SBW_KERNEL_CACHE`` or ``~/.cache/sbw-design/kernels``
    (``$XDG_CACHE_HOME`` respected)."""
    env = os.environ.get("SBW_KERNEL_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sbw-design" / "kernels"


@dataclass(frozen=True)
class CompiledLoop:
    """A controller program compiled into the closed-loop kernel.

    ``program``: the QP-free program the C implements; ``sha``: SHA-256 of sources + flags;
    ``library``: path of the shared library; ``fh_offset``: index of the fault estimate f̂ in
    the C ``env`` (−1 when the program has none).
    """

    program: Program
    sha: str
    library: Path
    fh_offset: int
    qp: str = "fgm"

    def function(self) -> tuple[Any, threading.Lock]:
        """The loaded ``sbw_kernel_run`` (loaded once per process) and the lock its calls take
        (the exact QP's C keeps static storage: one run at a time per library)."""
        with _LOCK:
            got = _LOADED.get(self.sha)
            if got is None:
                fn = ctypes.CDLL(str(self.library)).sbw_kernel_run
                fn.restype = ctypes.c_int
                fn.argtypes = ([ctypes.c_int] * 6 + [_DBL] * 10 + [ctypes.c_int]
                               + [_DBL] * 5 + [_DBL] * 7 + [_INT])
                got = _LOADED[self.sha] = (fn, threading.Lock())
        return got


def _sources(program: Program, qp: str) -> tuple[dict[str, str], int]:
    """Controller C (CasADi for an expanded program, kernel_ops for the exact QP) + loop C."""
    if qp == "exact":
        from sbw_design.sim.kernel_ops import program_sources

        files, offsets = program_sources(program)
    else:
        from codegen.casadi_c import emit_c

        em = emit_c(program, "c-double")
        files = {k: v for k, v in em.files.items() if k.endswith((".c", ".h"))}
        offsets = em.layout.offsets
    files["sbw_kernel.c"] = kc.KERNEL_C
    fh = offsets.get("fh", -1) if program.is_state("fh") else -1
    return files, int(fh)


def _gcc() -> str:
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise KernelError("engine 'c' needs a C compiler (gcc) on every worker; none found")
    return cc


def _build(files: dict[str, str], target: Path, cc: str) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".build-", dir=target.parent) as tmp:
        for name, text in files.items():
            Path(tmp, name).write_text(text, encoding="utf-8")
        out = Path(tmp, "k.so")
        srcs = sorted(n for n in files if n.endswith(".c"))
        cmd = [cc, *CFLAGS, "-o", str(out), *srcs, "-lm"]
        r = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, check=False)
        if r.returncode != 0:
            raise KernelError(f"compiling the closed-loop kernel failed: {r.stderr[-2000:]}")
        os.replace(out, target)  # atomic: concurrent builders of the same sha race harmlessly


def compile_loop(program: Program, *, qp: str = "fgm", qp_iters: int | None = None,
                 qp_restart: int | None | str = "default",
                 cache_dir: str | os.PathLike[str] | None = None) -> CompiledLoop:
    """Compile ``program`` into the kernel. Built once per distinct source (disk + process).

    ``qp = "fgm"``: a QPSolve is expanded into the embedded fixed-iteration dual fast gradient
    method (``qp_iters``/``qp_restart``, :func:`codegen.program.expand_qp`) and the controller
    is CasADi's C; ``qp = "exact"``: the QP is the exact dual active-set solver of
    :func:`codegen.qp_c.emit_qp_c` (:mod:`sbw_design.sim.kernel_ops`).
    """
    if qp not in ("fgm", "exact"):
        raise InputError("qp", f"the kernel runs qp = 'fgm' or 'exact', got {qp!r}")
    if qp == "fgm" and any(isinstance(op, QPSolve) for op in program.ops):
        program = expand_qp(program, iters=qp_iters, restart=qp_restart)
    files, fh = _sources(program, qp)
    cc = _gcc()
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    h.update(" ".join((cc, *CFLAGS)).encode())
    sha = h.hexdigest()
    lib = Path(cache_dir) if cache_dir is not None else kernel_cache_dir()
    target = lib / f"sbw-loop-{sha[:32]}.so"
    if not target.exists():
        _build(files, target, cc)
    return CompiledLoop(program=program, sha=sha, library=target, fh_offset=fh, qp=qp)


@dataclass(frozen=True)
class LoopInputs:
    """What a run needs besides the controller, as :func:`simulate_loop` prepares it.

    Arrays have one entry per sample: t [s], reference [rad], ρ [-], f_add [V], w [state/s],
    output noise [rad].
    """

    sim: PlantSim
    scenario: Scenario
    vehicle: Vehicle | None
    T: float
    duration: float
    N: int
    t: np.ndarray
    reference: np.ndarray
    rho: np.ndarray
    fadd: np.ndarray
    w: np.ndarray
    noise: np.ndarray
    ref_source: Any


@functools.lru_cache(maxsize=64)
def _cached_reference(ref_src: Any, Ts: float, N: int) -> np.ndarray:
    ref = np.asarray(ref_src.reference(np.arange(N) * Ts), dtype=float)
    ref.setflags(write=False)
    return ref


def _reference(ref_src: Any, Ts: float, N: int) -> np.ndarray:
    """r(t_k) [rad] of the driver model: a pure function of (driver, T, N), cached (the same
    for every case of a grid point; a driver that is not hashable is evaluated each time)."""
    try:
        return _cached_reference(ref_src, Ts, N)
    except TypeError:
        return np.asarray(ref_src.reference(np.arange(N) * Ts), dtype=float)


def loop_inputs(plant: Any, scenario: Scenario | str, T: float | None = None,
                duration: float | None = None, *, section: str = "5.4",
                vehicle: Vehicle | None | str = "default",
                driver: Driver | ConstantReference | None = None, seed: int | None = None,
                friction: bool = True, aligning: bool = True,
                h_max: float = 1e-3) -> LoopInputs:
    """The sequences and the plant simulator of a run, exactly as ``simulate_loop`` builds
    them (same validation, same numpy calls, same noise generator)."""
    sc, Ts, dur, N, veh = resolve_run(scenario, section, T, duration, seed, vehicle)
    ref_src = sc.reference if driver is None else driver
    true_plant = vary_A(plant, sc.a_variation, sc.a_variation_mode) if sc.a_variation else plant
    sim = build_plantsim(true_plant, Ts, veh, friction=friction, aligning=aligning, h_max=h_max)
    t = np.arange(N) * Ts
    ref = _reference(ref_src, Ts, N)
    rho = sc.fault.effectiveness_factor(t, Ts)
    fadd = sc.fault.additive_fault(t, Ts)
    wprof = sc.disturbance(t, Ts) if sc.disturbance is not None else np.zeros(N)
    rng = np.random.default_rng(seed)
    noise = (rng.normal(sc.output_noise_mean, sc.output_noise_sd, N)
             if (sc.output_noise_sd > 0 or sc.output_noise_mean != 0) else np.zeros(N))
    return LoopInputs(sim, sc, veh, Ts, dur, N, t, ref, rho, fadd, wprof, noise, ref_src)


def _flags(sim: PlantSim, has_fh: bool, saturate: bool) -> int:
    veh = sim.vehicle
    f = 0
    if veh is not None:
        f |= kc.FLAG_VEHICLE
        f |= kc.FLAG_DUGOFF if veh.tyre == "dugoff" else 0
        f |= kc.FLAG_ALIGN_TYRE if veh.aligning == "tyre" else 0
    f |= kc.FLAG_ALIGNING if sim.aligning else 0
    f |= kc.FLAG_SATURATE if saturate else 0
    f |= kc.FLAG_FAULT_ESTIMATE if has_fh else 0
    return f


def _dpar(sim: PlantSim, u_limit: float) -> np.ndarray:
    veh = sim.vehicle
    d = np.zeros(kc.N_DPAR)
    d[0], d[1], d[2] = sim.friction, sim.rate_gain, u_limit
    if veh is not None:
        d[3:13] = (veh.lf, veh.lr, veh.V, veh.C_f, veh.C_r, veh.Fz_f, veh.Fz_r, veh.mu,
                   veh.t_p + veh.t_m, veh.k_align)
    return d


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def simulate_kernel(plant: Any, loop: CompiledLoop, scenario: Scenario | str,
                    T: float | None = None, duration: float | None = None, *,
                    section: str = "5.4", vehicle: Vehicle | None | str = "default",
                    driver: Driver | ConstantReference | None = None, seed: int | None = None,
                    x0: Any = None, friction: bool = True, aligning: bool = True,
                    saturate: bool = False, h_max: float = 1e-3) -> RunResult:
    """The run of :func:`~sbw_design.sim.closedloop.simulate_loop` (same arguments, the
    controller given as a compiled program) in one C call; returns the same RunResult."""
    li = loop_inputs(plant, scenario, T, duration, section=section, vehicle=vehicle,
                     driver=driver, seed=seed, friction=friction, aligning=aligning, h_max=h_max)
    if abs(loop.program.T - li.T) > 1e-12 * li.T:
        raise InputError("T", f"the compiled controller runs at T = {loop.program.T} s, "
                              f"the loop at {li.T} s")
    sim, sc, N = li.sim, li.scenario, li.N
    if sim.m != 1 or (sim.C is not None and sim.C.shape[0] != 1):
        raise InputError("plant", f"the compiled loop kernel is single-input single-output; "
                                  f"{plant.name} has {sim.m} inputs: run it with "
                                  "simulate_loop (the Python engine)")
    s0 = sim.initial(x0)
    z = _c(s0.z.copy())
    logs = [np.empty(N) for _ in range(7)]
    counts = np.zeros(3, dtype=np.int32)
    fn, lock = loop.function()
    with lock:
        rc = fn(N, z.size, sim.n, sim.substeps, _flags(sim, loop.fh_offset >= 0, saturate),
                loop.fh_offset, _dpar(sim, sc.u_limit), _c(sim.Phi), _c(sim.Gam),
                _c(sim.Gam1), _c(sim.Az), _c(sim.Gz), _c(sim.c_out), _c(sim.c_rate),
                _c(sim.proj), z, int(s0.stuck), _c(li.reference), _c(li.noise), _c(li.rho),
                _c(li.fadd), _c(li.w), *logs, counts)
    if rc != 0:
        raise KernelError(f"kernel refused the plant: {z.size} states > the kernel's 64")
    y_log, u_log, fhat, tau_a, beta, yaw, tauf = logs
    du = np.diff(u_log, prepend=0.0)
    fault = (li.rho - 1.0) * u_log + li.fadd
    settings = {"plant": plant.name, "T": li.T, "duration": li.duration, "samples": N,
                "substeps": sim.substeps, "vehicle": li.vehicle.to_dict() if li.vehicle else None,
                "friction": sim.friction, "aligning": aligning and li.vehicle is not None,
                "saturate": saturate, "seed": seed, "controller": "CompiledLoop",
                "engine": "c", "qp": loop.qp, "kernel": loop.sha[:16], **sc.describe()}
    if driver is not None:
        settings["reference"] = driver.describe()
    return RunResult(t=li.t, reference=li.reference, delta_f=y_log, u=u_log, du=du,
                     fault=fault, fault_estimate=fhat, tau_a=tau_a, effectiveness=li.rho,
                     additive_fault=li.fadd, disturbance=li.w, beta=beta, yaw_rate=yaw,
                     tau_f=tauf, qp_failures=int(counts[2]), nonfinite_u=int(counts[0]),
                     fault_onset=sc.fault.onset, u_limit=sc.u_limit, du_limit=sc.du_limit,
                     settings=settings)

