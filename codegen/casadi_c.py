"""CasADi C code for a controller :class:`~codegen.program.Program` (float targets).

Two views of the same step (one Program, ARCHITECTURE.md):

* :func:`step_function` — the whole step as one CasADi ``Function``
  ``(states…, inputs…) -> (new states…, outputs…)``; every :class:`~codegen.program.Loop` becomes
  ``Function.fold``.  Used on the host (Python) to cross-check the op walk against the float
  reference; not what the C uses, because CasADi implements ``fold``/``mapaccum`` as a two-level
  *unrolled* tree of calls with an (n_carried × ~√iters) intermediate buffer (measured: a 40-signal
  carry over 50 iterations needs ``sz_w`` = 1204 reals, ~9.6 KiB in double: over the 2 KiB RAM
  budget).
* :func:`emit_c` — the C emitted for microcontrollers: the step is cut into *segments* (maximal
  runs of straight-line ops, and each Loop body).  Each segment is one CasADi SX function
  ``seg(env[, sched_k]) -> packed values written by the segment``, generated into one file with
  ``CodeGenerator`` (``casadi_real`` = double | float, ``casadi_int`` = int).  The wrapper
  ``sbw_ctrl.c`` keeps every signal of the program in one array ``env`` (inputs, states,
  temporaries) inside :c:type:`sbw_ctrl_state`, calls the segments in program order, copies
  their results back into ``env`` and runs each Loop as a bounded C ``for`` loop over its body
  segment (the iteration schedule β_k read from a ``static const`` table).  No heap, no
  recursion: CasADi's work arrays (``sz_iw``, ``sz_w``, max over the segments) and a result
  buffer live in the state.

  Cost: a segment returns only its *live* writes (read later, by the next
  Loop iteration, a state or an output; :func:`segments_of`), the env layout puts a Loop's
  live writes side by side in their packed order, so one iteration ends with one ``memcpy``
  (the embedded QP: y and y_old, 2 × nr reals); :func:`_lean` drops CasADi's per-element null
  tests and its double-precision ``fmax``/``fmin`` calls.  Measured on the δ-MPC FTC (Ny = 20,
  Nu = 4, nr = 10), c-float, host -O2: ≈ 420 instructions per QP iteration (was ≈ 2 100 with
  the one-sided 20-row dual, index-table scatter and libm fmax).

C API (``sbw_ctrl.h``)::

    typedef double|float sbw_real;
    void     sbw_ctrl_init(sbw_ctrl_state *s);
    int      sbw_ctrl_step(sbw_ctrl_state *s, const sbw_real *y, const sbw_real *r, sbw_real *u);
    sbw_real sbw_from_double(double v);
    double   sbw_to_double(sbw_real v);

``y`` points to the measured outputs (the program input named ``y``), ``r`` to the *other*
inputs in program order — for the thesis controllers ``r = {r [rad], tau_a [N·m]}`` — and ``u``
receives the program outputs (u [V]).  ``sbw_ctrl_step`` returns 0, 1 if a CasADi segment
reported an error, 2 if an output is not finite (the state is then left as computed).  The
status is accumulated without branches (every segment runs; the generated SX segments always
return 0), so the step has no dead error exits and a static analysis can reach every statement.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .exceptions import ProgramError
from .harness import MEASURED, io_split, pack_loops
from .program import Affine, Assign, Clamp, Integrate, Loop, Mul, Program, QPSolve, Step
from .qp_call_c import is_call, qp_call, qp_files, qp_includes, qp_state_fields

__all__ = ["TARGETS", "Layout", "Segment", "layout_of", "segments_of", "step_function",
           "emit_c", "CEmission"]

#: target name -> C real type
TARGETS = {"c-double": "double", "c-float": "float"}


@dataclass(frozen=True)
class Layout:
    """Offsets of every signal in the C ``env`` array (program.signals order)."""

    offsets: dict[str, int]
    sizes: dict[str, int]
    n_env: int

    def slice(self, name: str) -> slice:
        o = self.offsets[name]
        return slice(o, o + self.sizes[name])


@dataclass(frozen=True)
class Segment:
    """A straight-line run of primitive ops (``iters`` = None) or one Loop body.

    ``sched``: (n_sched, iters) schedule table of a Loop body (row j = schedule of the j-th
    scheduled Affine term in body order); ``writes``: the *live* signals the segment writes
    (read later, by the next iteration, a state or an output), in first-write order (the packed
    output of its CasADi function).
    """

    ops: tuple[Any, ...]
    iters: int | None
    sched: np.ndarray | None
    writes: tuple[str, ...]


def layout_of(program: Program, segs: list[Segment] | None = None) -> Layout:
    """Offsets in ``env``: inputs, states, then the stored writes of every Loop segment
    contiguously in their packed order (one ``memcpy`` per iteration), then the other
    temporaries in first-write order."""
    order = [x.name for x in program.inputs] + [s.name for s in program.states]
    for seg in segs or []:
        if seg.iters is not None:
            order += [w for w in seg.writes if w not in order]
    order += [n for n in program.signals if n not in order]
    offsets, off = {}, 0
    for name in order:
        offsets[name] = off
        off += program.sizes[name]
    return Layout(offsets, dict(program.sizes), off)


def _writes(ops: tuple[Any, ...]) -> tuple[str, ...]:
    seen: list[str] = []
    for op in ops:
        for w in op.writes:
            if w not in seen:
                seen.append(w)
    return tuple(seen)


def _exposed_reads(ops: tuple[Any, ...]) -> set[str]:
    """Signals an op run reads before writing them (upward-exposed reads)."""
    written: set[str] = set()
    out: set[str] = set()
    for op in ops:
        out |= {r for r in op.reads if r not in written}
        written |= set(op.writes)
    return out


def segments_of(program: Program) -> list[Segment]:
    """Cut the top-level ops into straight-line segments and Loop bodies (in order).

    ``Segment.writes`` keeps only the writes that are *live* afterwards (read by a later op,
    by the next Loop iteration, a state or an output): the C stores nothing else back into
    ``env``.
    """
    raw: list[tuple[tuple[Any, ...], Loop | None]] = []
    run: list[Any] = []

    def flush() -> None:
        if run:
            raw.append((tuple(run), None))
            run.clear()

    for op in program.ops:
        if isinstance(op, QPSolve) and op.solver is not None:  # a generated-solver call
            flush()
            raw.append(((op,), None))
            continue
        if isinstance(op, QPSolve):
            raise ProgramError("casadi_c: the program still has a QPSolve op; "
                               "call codegen.program.expand_qp or codegen.qp_embed.embed_qp "
                               "first")
        if isinstance(op, Loop):
            flush()
            for b in op.body:
                if isinstance(b, (Loop, QPSolve)):
                    raise ProgramError("casadi_c: nested Loop/QPSolve in a Loop body")
            raw.append((op.body, op))
        else:
            run.append(op)
    flush()
    # backward liveness over the segments; states and outputs are live at the end of a step
    live = set(program.state_names) | set(program.outputs)
    segs: list[Segment] = []
    for ops, loop in reversed(raw):
        exposed = _exposed_reads(ops)
        keep = live | exposed if loop is not None else live
        writes = tuple(w for w in _writes(ops) if w in keep)
        if loop is None:
            for op in reversed(ops):
                live -= set(op.writes)
                live |= set(op.reads)
            segs.append(Segment(ops, None, None, writes))
        else:
            live = live | exposed
            rows = [M for b in ops if isinstance(b, Affine) for M, _ in b.terms if M.ndim == 1]
            sched = np.array(rows, dtype=float).reshape(len(rows), loop.iters)
            segs.append(Segment(ops, loop.iters, sched, writes))
    return segs[::-1]


def _col(v: Any, n: int) -> list[float]:
    a = np.asarray(v, dtype=float).reshape(-1)
    return list(np.broadcast_to(a, (n,)) if a.size == 1 else a)


def _eval_ops(ops: tuple[Any, ...], vals: dict[str, Any], sched: Any) -> None:
    """Symbolic walk: update ``vals`` (name -> SX/MX column) op by op (float-reference order)."""
    j = 0
    for op in ops:
        if isinstance(op, Affine):
            acc = None if op.bias is None else ca.DM(op.bias)
            for M, name in op.terms:
                if M.ndim == 1:
                    v = sched[j] * vals[name]
                    j += 1
                else:
                    v = ca.mtimes(ca.sparsify(ca.DM(M)), vals[name])
                acc = v if acc is None else acc + v
            vals[op.out] = acc
        elif isinstance(op, Clamp):
            x = vals[op.inp]
            n = x.shape[0]
            lo, hi = _col(op.lo, n), _col(op.hi, n)
            el = []
            for i in range(n):
                e = x[i]
                if np.isfinite(lo[i]):
                    e = ca.fmax(e, lo[i])
                if np.isfinite(hi[i]):
                    e = ca.fmin(e, hi[i])
                el.append(e)
            vals[op.out] = ca.vertcat(*el)
        elif isinstance(op, Integrate):
            vals[op.state] = vals[op.state] + op.T * vals[op.rate]
        elif isinstance(op, Assign):
            vals[op.out] = vals[op.inp]
        elif isinstance(op, Mul):
            vals[op.out] = vals[op.a] * vals[op.b]  # elementwise; a (1,1) side broadcasts
        elif isinstance(op, Step):  # C: (x >= t ? 1 : 0)
            vals[op.out] = ca.if_else(vals[op.inp] >= op.threshold, 1.0, 0.0)
        else:  # pragma: no cover - segments_of rejects the rest
            raise ProgramError(f"casadi_c: unsupported op {op!r}")


def segment_function(seg: Segment, layout: Layout, name: str,
                     sym: type = ca.SX) -> ca.Function:
    """``name(env[, sched_k]) -> packed writes`` as a CasADi Function."""
    env = sym.sym("env", layout.n_env)
    vals = {n: env[layout.slice(n)] for n in layout.offsets}
    args = [env]
    sched = None
    if seg.iters is not None:
        sched = sym.sym("sched", max(1, seg.sched.shape[0]))
        args.append(sched)
    _eval_ops(seg.ops, vals, sched)
    out = ca.densify(ca.vertcat(*[vals[w] for w in seg.writes]))  # packed = dense
    return ca.Function(name, args, [out])


def step_function(program: Program, sym: type = ca.MX) -> ca.Function:
    """The whole step ``(states…, inputs…) -> (new states…, outputs…)``; Loops via ``fold``."""
    segs = segments_of(program)
    lay = layout_of(program, segs)
    st = [sym.sym(s.name, s.size) for s in program.states]
    ins = [sym.sym(x.name, int(x.size)) for x in program.inputs]
    # env starts with inputs and states; temporaries are defined before use (Program checks it)
    env_parts = []
    given = {x.name: v for x, v in zip(program.inputs, ins, strict=True)}
    given.update({s.name: v for s, v in zip(program.states, st, strict=True)})
    for name in program.signals:
        env_parts.append(given.get(name, sym.zeros(lay.sizes[name], 1)))
    env = ca.vertcat(*env_parts)
    for k, seg in enumerate(segs):
        if is_call(seg.ops):
            raise ProgramError("casadi_c: a generated QP call has no CasADi form "
                               "(step_function needs an expanded QP)")
        f = segment_function(seg, lay, f"seg{k}", ca.SX)
        if seg.iters is None:
            packed = f(env)
            env = _scatter(env, packed, seg.writes, lay)
        else:
            e_in, s_in = f.mx_in(0), f.mx_in(1)
            full = ca.Function(f"body{k}", [e_in, s_in],
                               [_scatter(e_in, f(e_in, s_in), seg.writes, lay)])
            sched = seg.sched if seg.sched.shape[0] else np.zeros((1, seg.iters))
            env = full.fold(seg.iters)(env, ca.DM(sched))
    outs = [env[lay.slice(s.name)] for s in program.states]
    outs += [env[lay.slice(o)] for o in program.outputs]
    return ca.Function(program.name.replace("-", "_").replace(".", "_"), st + ins, outs,
                       [s.name for s in program.states] + list(program.input_names),
                       [s.name + "_next" for s in program.states] + list(program.outputs))


def _scatter(env: Any, packed: Any, writes: tuple[str, ...], lay: Layout) -> Any:
    parts, pos, cur = [], 0, 0
    spans = []
    for w in writes:
        n = lay.sizes[w]
        spans.append((lay.offsets[w], packed[pos:pos + n]))
        pos += n
    spans.sort(key=lambda t: t[0])
    for off, v in spans:
        if off > cur:
            parts.append(env[cur:off])
        parts.append(v)
        cur = off + v.shape[0]
    if cur < lay.n_env:
        parts.append(env[cur:lay.n_env])
    return ca.vertcat(*parts)


# --------------------------------------------------------------------------------------------
# C emission
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CEmission:
    """Emitted C sources (file name -> text) and sizes baked into them."""

    files: dict[str, str]
    real: str
    n_env: int
    sz_w: int
    sz_iw: int
    n_tmp: int
    layout: Layout


def _c_array(ctype: str, name: str, vals: Any, per_line: int = 4) -> str:
    """A ``static const`` C array; reals printed with 17 significant digits (round trip)."""
    vals = list(vals)
    if not vals:
        vals = [0]
    fmt = (lambda v: str(int(v))) if ctype == "int" else (lambda v: f"{float(v):.17g}")
    lines = []
    for i in range(0, len(vals), per_line):
        lines.append("    " + ", ".join(fmt(v) for v in vals[i:i + per_line]))
    return f"static const {ctype} {name}[{len(vals)}] = {{\n" + ",\n".join(lines) + "\n};\n"


def emit_c(program: Program, target: str = "c-double", measured: str = MEASURED) -> CEmission:
    """C sources ``sbw_ctrl.h``, ``sbw_ctrl.c``, ``sbw_casadi.c``, ``sbw_casadi.h``.

    ``measured``: the program input passed as the step's ``y`` (the others are ``r``)."""
    if target not in TARGETS:
        raise ProgramError(f"casadi_c: target must be one of {', '.join(TARGETS)}, "
                           f"got {target!r}")
    real = TARGETS[target]
    if measured not in program.input_names:
        raise ProgramError(f"casadi_c: the program needs an input named {measured!r}")
    segs = segments_of(program)
    lay = layout_of(program, segs)
    funcs = [None if is_call(s.ops) else segment_function(s, lay, f"sbw_seg{k}")
             for k, s in enumerate(segs)]
    cfs = [f for f in funcs if f is not None]
    calls = [s.ops[0] for s in segs if is_call(s.ops)]
    cg = ca.CodeGenerator("sbw_casadi.c", {"with_header": True, "casadi_real": real,
                                           "casadi_int": "int", "prefix": "sbw_cs_"})
    for f in cfs:
        cg.add(f)
    code = _lean(cg.dump())
    header = "".join(_header_decls(cfs, real))
    sz_w = max((int(f.sz_w()) for f in cfs), default=1) or 1
    sz_iw = max((int(f.sz_iw()) for f in cfs), default=1) or 1
    sz_arg = max((int(f.sz_arg()) for f in cfs), default=1)
    sz_res = max((int(f.sz_res()) for f in cfs), default=1)
    n_tmp = max((sum(lay.sizes[w] for w in s.writes) for s in segs), default=1) or 1
    files = {
        "sbw_casadi.c": code,
        "sbw_casadi.h": header,
        "sbw_ctrl.h": _ctrl_h(program, lay, real, sz_w, sz_iw, n_tmp, target, calls,
                              measured),
        "sbw_ctrl.c": _ctrl_c(program, lay, segs, funcs, real, sz_arg, sz_res,
                              measured),
        **qp_files(calls, real),
    }
    return CEmission(files, real, lay.n_env, sz_w, sz_iw, n_tmp, lay)


_FMAX = """casadi_real casadi_fmax(casadi_real x, casadi_real y) {
/* Pre-c99 compatibility */
#if __STDC_VERSION__ < 199901L
  return x>y ? x : y;
#else
  return fmax(x, y);
#endif
}"""
_FMIN = _FMAX.replace("fmax", "fmin").replace("x>y", "x<y")


def _lean(code: str) -> str:
    """Post-process CasADi's C for a microcontroller (every rewrite is exact for our calls).

    * ``casadi_fmax/fmin`` call the *double* libm ``fmax``/``fmin`` even when casadi_real is
      float (a soft-double call on a Cortex-M4F): replaced by the comparison form, which
      gives the same result for every non-NaN second argument (the clamp bounds are
      constants) and the same result as fmax/fmin for a NaN first argument.
    * ``arg[i]? arg[i][j] : 0`` and ``if (res[i]!=0)``: sbw_ctrl.c always passes non-null
      argument and result pointers, so the null tests (a branch per element, and gcc's
      duplicated code paths for them) are dropped.
    """
    import re

    for old in (_FMAX, _FMIN):
        head = old.split("{", 1)[0]
        if head in code and old not in code:
            raise ProgramError("casadi_c: unexpected CasADi fmax/fmin definition "
                               "(CasADi version changed?)")
    code = code.replace(_FMAX, "static casadi_real casadi_fmax(casadi_real x, casadi_real y) "
                               "{\n  return x>y ? x : y;\n}")
    code = code.replace(_FMIN, "static casadi_real casadi_fmin(casadi_real x, casadi_real y) "
                               "{\n  return x<y ? x : y;\n}")
    code = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"arg[\1][\2]", code)
    code = re.sub(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)", r"\2", code)
    return code


def _header_decls(funcs: list[ca.Function], real: str) -> list[str]:
    out = ["/* Generated by codegen.casadi_c: declarations of the CasADi segment functions. */\n",
           "#ifndef SBW_CASADI_H\n#define SBW_CASADI_H\n\n",
           f"#ifndef casadi_real\n#define casadi_real {real}\n#endif\n",
           "#ifndef casadi_int\n#define casadi_int int\n#endif\n\n"]
    for f in funcs:
        out.append(f"int {f.name()}(const casadi_real** arg, casadi_real** res, "
                   "casadi_int* iw, casadi_real* w, int mem);\n")
    out.append("\n#endif /* SBW_CASADI_H */\n")
    return out


def _ctrl_h(program: Program, lay: Layout, real: str, sz_w: int, sz_iw: int, n_tmp: int,
            target: str, calls: list[QPSolve] | None = None, measured: str = MEASURED) -> str:
    ys, rs = io_split(program.input_names, measured)
    n_y = sum(program.sizes[n] for n in ys)
    n_r = sum(program.sizes[n] for n in rs)
    n_u = sum(program.sizes[n] for n in program.outputs)
    r_doc = ", ".join(f"{n}[{program.sizes[n]}]" for n in rs) or "(none)"
    states = ", ".join(f"{s.name}[{s.size}] @ env[{lay.offsets[s.name]}]"
                       for s in program.states)
    return f"""/* sbw_ctrl.h -- generated by codegen (target {target}); controller "{program.name}",
 * T = {program.T!r} s, {program.operator} realisation.  Do not edit.
 *
 * Stable API, identical for every target:
 *   sbw_ctrl_init(s)           reset to the declared initial states
 *   sbw_ctrl_step(s, y, r, u)  one controller step; returns 0 ok, 1 CasADi error, 2 non-finite u
 *     y : SBW_NY = {n_y} measured output(s): y [rad] (front-wheel angle)
 *     r : SBW_NR = {n_r} reference inputs, in this order: {r_doc}
 *         (r [rad] reference angle, tau [N*m] measured aligning torque)
 *     u : SBW_NU = {n_u} output(s): {", ".join(program.outputs)} [V]
 * No heap, no recursion, bounded loops; the state struct holds everything (also CasADi's work
 * arrays), so several controllers can run side by side.
 * States in env: {states}
 */
#ifndef SBW_CTRL_H
#define SBW_CTRL_H

#ifdef __cplusplus
extern "C" {{
#endif

typedef {real} sbw_real;
{qp_includes(calls or [])}
#define SBW_NY {n_y}
#define SBW_NR {n_r}
#define SBW_NU {n_u}
#define SBW_N_ENV {lay.n_env}
#define SBW_SZ_W {sz_w}
#define SBW_SZ_IW {sz_iw}
#define SBW_N_TMP {n_tmp}
{_range_macros(program, measured)}
typedef struct {{
    sbw_real env[SBW_N_ENV]; /* every program signal: inputs, states, temporaries */
    sbw_real tmp[SBW_N_TMP]; /* packed results of one segment call */
    sbw_real w[SBW_SZ_W];    /* CasADi real work array */
    int iw[SBW_SZ_IW];       /* CasADi integer work array */
{qp_state_fields(calls or [])}}} sbw_ctrl_state;

void     sbw_ctrl_init(sbw_ctrl_state *s);
int      sbw_ctrl_step(sbw_ctrl_state *s, const sbw_real *y, const sbw_real *r, sbw_real *u);
sbw_real sbw_from_double(double v);
double   sbw_to_double(sbw_real v);

#ifdef __cplusplus
}}
#endif

#endif /* SBW_CTRL_H */
"""


def _range_macros(program: Program, measured: str = MEASURED) -> str:
    """``SBW_IN_MAX_ABS_k``: declared |value| bound of input channel k (y, then r entries)."""
    from .meta import io_channels

    ins, _ = io_channels(program, measured)
    out = [f"#define SBW_IN_MAX_ABS_{k} {ch['max_abs']!r} /* {ch['signal']}[{ch['index']}] */\n"
           for k, ch in enumerate(ins) if ch["max_abs"] is not None]
    return ("/* declared input ranges (Input.max_abs): |channel k| <= SBW_IN_MAX_ABS_k */\n"
            + "".join(out)) if out else ""


def _runs(seg: Segment, lay: Layout) -> list[tuple[int, int, int]]:
    """(tmp offset, env offset, length) of the contiguous runs of a segment's packed writes."""
    out: list[list[int]] = []
    src = 0
    for w in seg.writes:
        d, n = lay.offsets[w], lay.sizes[w]
        if out and out[-1][0] + out[-1][2] == src and out[-1][1] + out[-1][2] == d:
            out[-1][2] += n
        else:
            out.append([src, d, n])
        src += n
    return [(a, b, c) for a, b, c in out]


def _ctrl_c(program: Program, lay: Layout, segs: list[Segment], funcs: list[ca.Function],
            real: str, sz_arg: int, sz_res: int, measured: str = MEASURED) -> str:
    ys, rs = io_split(program.input_names, measured)
    init = np.zeros(lay.n_env)
    for s in program.states:
        init[lay.slice(s.name)] = s.init[:, 0]
    parts = [f"""/* sbw_ctrl.c -- generated by codegen.casadi_c; controller "{program.name}".
 * Wrapper around the CasADi segment functions in sbw_casadi.c (see sbw_ctrl.h).  Do not edit.
 */
#include <float.h>
#include <string.h>
#include "sbw_ctrl.h"
#define casadi_real sbw_real
#define SBW_REAL_MAX {"FLT_MAX" if real == "float" else "DBL_MAX"}
#include "sbw_casadi.h"

#define SBW_SZ_ARG {max(sz_arg, 2)}
#define SBW_SZ_RES {max(sz_res, 1)}

""", _c_array("sbw_real", "sbw_env_init", init)]
    for k, seg in enumerate(segs):
        if seg.iters is not None:
            parts.append(_c_array("sbw_real", f"sbw_sched{k}",
                                  seg.sched.T.reshape(-1) if seg.sched.size else [0.0]))
    parts.append("""
sbw_real sbw_from_double(double v) { return (sbw_real)v; }

double sbw_to_double(sbw_real v) { return (double)v; }

void sbw_ctrl_init(sbw_ctrl_state *s)
{
    memset(s, 0, sizeof *s);
    memcpy(s->env, sbw_env_init, sizeof s->env);
}

int sbw_ctrl_step(sbw_ctrl_state *s, const sbw_real *y, const sbw_real *r, sbw_real *u)
{
    const sbw_real *arg[SBW_SZ_ARG];
    sbw_real *res[SBW_SZ_RES];
    int i, rc = 0, nonfinite = 0;
""")
    if any(seg.iters is not None for seg in segs):
        parts.append("    int k;\n")
    parts.append("    (void)r;\n    memset((void *)arg, 0, sizeof arg);\n"
                 "    memset((void *)res, 0, sizeof res);\n")
    for vec, names in (("y", ys), ("r", rs)):
        parts += pack_loops(names, program.sizes,
                            lambda n, p, v=vec: f"s->env[{lay.offsets[n]} + i] = {v}[{p} + i]")
    parts.append("    arg[0] = s->env;\n    res[0] = s->tmp;\n")
    n_call = 0
    for k, (seg, f) in enumerate(zip(segs, funcs, strict=True)):
        if f is None:  # a generated QP call
            op = seg.ops[0]
            parts.append(qp_call(n_call, op, lay.offsets[op.p], lay.offsets[op.out]))
            n_call += 1
            continue
        copies = "".join(
            f"{{ind}}memcpy(&s->env[{d}], &s->tmp[{src}], {n} * sizeof(sbw_real));\n"
            for src, d, n in _runs(seg, lay))
        call = f"rc |= {f.name()}(arg, res, s->iw, s->w, 0);\n" + copies
        if seg.iters is None:
            parts.append(f"    /* segment {k}: {len(seg.ops)} straight-line ops */\n    "
                         + call.format(ind="    "))
        else:
            ns = seg.sched.shape[0]
            sched = f"&sbw_sched{k}[k * {ns}]" if ns else f"sbw_sched{k}"  # no schedule: 1 zero
            parts.append(f"    /* segment {k}: loop of {seg.iters} iterations */\n"
                         f"    for (k = 0; k < {seg.iters}; ++k) {{\n"
                         f"        arg[1] = {sched};\n        "
                         + call.format(ind="        ") + "    }\n    arg[1] = 0;\n")
    parts += pack_loops(program.outputs, program.sizes,
                        lambda o, p: f"u[{p} + i] = s->env[{lay.offsets[o]} + i]")
    parts.append(_status_tail(sum(program.sizes[o] for o in program.outputs)))
    return "".join(parts)


def _status_tail(n_u: int) -> str:
    """End of ``sbw_ctrl_step``: the finite test of the outputs and the branch-free status."""
    return f"""    /* both comparisons are false for NaN, one is false for an infinity */
    for (i = 0; i < {n_u}; ++i)
        nonfinite |= 1 - ((u[i] >= -SBW_REAL_MAX) & (u[i] <= SBW_REAL_MAX));
    /* branch-free status (no dead error exits): 1 CasADi error, else 2 non-finite u, else 0 */
    return (rc != 0) + 2 * (nonfinite & (rc == 0));
}}
"""
