"""The numerical kernel of ``mpc_qp.active_set``: the statement-by-statement twin of the C.

Plain Python floats and lists, fixed loop structure and the operation order, guards and
tie-breaks of the C emitted by ``codegen.qp_c`` (see the ``active_set`` module docstring for
the method).  Nothing here uses numpy in the hot path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .exceptions import QPParameterError

if TYPE_CHECKING:
    from .active_set import ActiveSetData

#: |p_k| above this is a bad parameter (QPParameterError here, "bad_input" in the C)
P_LIMIT = 1e15
#: saturation of every stored iterate (factor L, D, y, l, multipliers, solves), per C real
#: type: never reached on the thesis QPs (|μ|, |L| stay below 1e6), it keeps every product of
#: three stored values (the rank-one update α p_j²) and every quotient by a guarded
#: denominator (≥ EPS_DEP, TOL_RATIO or DEN_MIN) finite, for any parameter with |p_k| ≤ P_LIMIT
#: and any content of the work storage: what Frama-C EVA needs to show the C free of
#: non-finite values (codegen.prove)
SATURATION = {"double": 1e100, "float": 1e12}
#: smallest denominator μ_i − μ*_i of a dual step ratio (below it the ratio is taken as 0)
DEN_MIN = 1e-20


# --------------------------------------------------------------------------------------------
# the twin of the C code: plain Python floats, fixed loops, same operation order
# --------------------------------------------------------------------------------------------


class _Work:
    """Working-set factorisation Ĝ_W = L D Lᵀ and multipliers (C: static arrays of size NZ)."""

    nz: int
    nr: int

    def __init__(self, nz: int, nr: int, sat: float = SATURATION["double"]) -> None:
        self.nz = nz
        self.nr = nr
        self.sat = sat
        self.nw = 0
        self.wr = [0] * nz
        self.ws = [1] * nz
        self.mu = [0.0] * nz
        self.L = [[0.0] * nz for _ in range(nz)]
        self.D = [1.0] * nz
        self.y = [0.0] * nz   # scratch of the last add: L y = ĝ
        self.l = [0.0] * nz   # scratch of the last add: l = D⁻¹ y
        self.inw = [0] * nr

    def copy(self) -> _Work:
        """An independent copy (the factor kept for the next warm start)."""
        w = _Work(self.nz, self.nr, self.sat)
        w.nw = self.nw
        w.wr, w.ws, w.mu = list(self.wr), list(self.ws), list(self.mu)
        w.L = [list(r) for r in self.L]
        w.D, w.y, w.l, w.inw = list(self.D), list(self.y), list(self.l), list(self.inw)
        return w


def _gram(G: list[list[float]], r1: int, s1: int, r2: int, s2: int) -> float:
    return G[r1][r2] if s1 == s2 else -G[r1][r2]


def _add_row(wk: _Work, G: list[list[float]], row: int, side: int, mu0: float, nz: int,
             eps_dep: float) -> int:
    """Append (row, side) to the factor if independent of W; returns 1 if appended, else 0."""
    n = wk.nw
    s = wk.sat
    for i in range(n):
        acc = _gram(G, wk.wr[i], wk.ws[i], row, side)
        for k in range(i):
            acc = acc - wk.L[i][k] * wk.y[k]
        acc = _clamp(acc, -s, s)
        wk.y[i] = acc
        wk.l[i] = _clamp(acc / wk.D[i], -s, s) if wk.D[i] > eps_dep else 0.0
    dn = G[row][row]
    for i in range(n):
        dn = dn - wk.l[i] * wk.y[i]
    if n >= nz or not dn > eps_dep:
        return 0
    for i in range(n):
        wk.L[n][i] = wk.l[i]
    wk.D[n] = _cap(dn, s)  # dn > eps_dep > 0: the upper bound only
    wk.wr[n] = row
    wk.ws[n] = side
    wk.mu[n] = mu0
    wk.inw[row] = 1
    wk.nw = n + 1
    return 1


def _remove_row(wk: _Work, k: int, nz: int, eps_dep: float) -> None:
    """Delete entry k of W; rank-one update (Gill et al. 1974, C1) of the trailing block."""
    n = wk.nw
    s = wk.sat
    w = [0.0] * nz
    for i in range(k + 1, n):
        w[i - 1] = wk.L[i][k]
    alpha = wk.D[k]
    wk.inw[wk.wr[k]] = 0
    for i in range(k, n - 1):  # shift rows/columns > k up/left by one
        wk.wr[i] = wk.wr[i + 1]
        wk.ws[i] = wk.ws[i + 1]
        wk.mu[i] = wk.mu[i + 1]
        wk.D[i] = wk.D[i + 1]
        for c in range(k):
            wk.L[i][c] = wk.L[i + 1][c]
        for c in range(k, i):
            wk.L[i][c] = wk.L[i + 1][c + 1]
    n = n - 1
    for j in range(k, n):
        pj = w[j]
        dn = wk.D[j] + alpha * pj * pj
        if dn > eps_dep:
            beta = _clamp(pj * alpha / dn, -s, s)
            alpha = _cap(wk.D[j] * alpha / dn, s)  # D, α ≥ 0, dn > 0
        else:
            beta = 0.0
        wk.D[j] = _cap(dn, s)  # D + α p² ≥ 0
        for r in range(j + 1, n):
            w[r] = _clamp(w[r] - pj * wk.L[r][j], -s, s)
            wk.L[r][j] = _clamp(wk.L[r][j] + beta * w[r], -s, s)
    wk.nw = n


def _rhs(dhi: list[float], dlo: list[float], row: int, side: int) -> float:
    return dhi[row] if side > 0 else -dlo[row]


def _lam_star(wk: _Work, dhi: list[float], dlo: list[float], nz: int,
              eps_dep: float) -> list[float]:
    """μ* = −Ĝ_W⁻¹ d̂_W by L y = −d̂, y ← D⁻¹y, Lᵀ μ* = y."""
    n = wk.nw
    s = wk.sat
    x = [0.0] * nz
    for i in range(n):
        acc = -_rhs(dhi, dlo, wk.wr[i], wk.ws[i])
        for k in range(i):
            acc = acc - wk.L[i][k] * x[k]
        x[i] = _clamp(acc, -s, s)
    for i in range(n):
        x[i] = x[i] / wk.D[i] if wk.D[i] > eps_dep else 0.0  # saturated by the back solve
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc = acc - wk.L[k][i] * x[k]
        x[i] = _clamp(acc, -s, s)
    return x


def _most_violated(wk: _Work, G: list[list[float]], dhi: list[float], dlo: list[float],
                   nr: int, tol: float, data: ActiveSetData | None = None
                   ) -> tuple[int, int, float]:
    """(row, side, violation) of the largest scaled violation above ``tol``; (−1, 0, tol) if
    none.

    Row values â_j w = −a_j with a = Σ_i (s_i μ_i) Ĝ[r_i, :] accumulated over i (one
    contiguous row of Ĝ per working-set entry; Ĝ is exactly symmetric).  With
    ``data.sum_k`` the u rows are then set from the Δu rows (:func:`_u_rows_from_du`; the C
    skips their sums, which this overwrites).
    """
    a = [0.0] * nr
    for i in range(wk.nw):
        yi = wk.mu[i] if wk.ws[i] > 0 else -wk.mu[i]
        g = G[wk.wr[i]]
        for j in range(nr):
            a[j] = a[j] + yi * g[j]
    if data is not None and u_rows_from_du(data):
        _u_rows_from_du(data, a)
    best = tol
    brow = -1
    bside = 0
    for j in range(nr):
        if wk.inw[j]:
            continue
        vhi = -a[j] - dhi[j]
        vlo = dlo[j] + a[j]
        if vhi > best:
            best = vhi
            brow = j
            bside = 1
        if vlo > best:
            best = vlo
            brow = j
            bside = -1
    return brow, bside, best


def _u_rows_from_du(data: ActiveSetData, a: list[float]) -> None:
    """u_k = u_prev + Σ_{l≤k} Δu_l (per input), so a_u(c) = rs_u·Σ_{l≤c} a_du(l) / rs_du: per
    sample c (input c mod m) cum += a[du row]·sum_k[c][0], a[u row] = cum·sum_k[c][1]."""
    cum = [0.0] * data.m
    for c in range(data.sum_k.shape[0]):
        i = c % data.m
        ru, rd = int(data.chain_rows[c][0]), int(data.chain_rows[c][1])
        cum[i] = cum[i] + a[rd] * float(data.sum_k[c][0])
        a[ru] = cum[i] * float(data.sum_k[c][1])


def _solve_lt(wk: _Work, n: int, nz: int) -> list[float]:
    """c = L⁻ᵀ l over the first n entries of W (l of the last add; Ĝ_W c = ĝ of its row)."""
    s = wk.sat
    c = [0.0] * nz
    for i in range(n - 1, -1, -1):
        acc = wk.l[i]
        for k in range(i + 1, n):
            acc = acc - wk.L[k][i] * c[k]
        c[i] = _clamp(acc, -s, s)
    return c


def _lam_added(wk: _Work, viol: float, nz: int, eps_dep: float) -> list[float]:
    """μ* of W after appending row j (last entry m) to a W whose μ was its own μ*, without a
    new solve: Ĝ_W c = ĝ_j (c = L⁻ᵀ l, l of the append), μ*_j = t = v_j / D_m with v_j the
    violation of row j, μ*_W = μ_W − t c (Goldfarb & Idnani 1983)."""
    m = wk.nw - 1
    s = wk.sat
    c = _solve_lt(wk, m, nz)
    t = _cap(viol / wk.D[m], s) if wk.D[m] > eps_dep else 0.0  # viol > tol_primal ≥ 0
    x = [0.0] * nz
    for i in range(m):
        x[i] = _clamp(wk.mu[i] - t * c[i], -s, s)
    x[m] = t
    return x


def _null_step(wk: _Work, nz: int, tol_ratio: float) -> tuple[int, float]:
    """Dependent pending row: c = L⁻ᵀ l (Ĝ_W c = ĝ); first blocking entry of μ − t c.

    Returns (k, t) with t = min_{c_i > tol_ratio} μ_i / c_i, or (−1, 0) if nothing blocks.
    μ_W ← max(μ_W − t c, 0) is applied here; the caller adds t to the pending multiplier.
    """
    n = wk.nw
    s = wk.sat
    c = _solve_lt(wk, n, nz)
    blk = -1
    t = 0.0
    for i in range(n):
        if c[i] > tol_ratio:
            r = wk.mu[i] / c[i]
            if blk < 0 or r < t:
                blk = i
                t = r
    if blk < 0:
        return -1, 0.0
    for i in range(n):
        m = wk.mu[i] - t * c[i]
        wk.mu[i] = _cap(m, s) if m > 0.0 else 0.0
    wk.mu[blk] = 0.0
    return blk, t


def _any_negative(wk: _Work, lam: list[float]) -> int:
    """1 if some μ*_i < 0 over the working set (the dual step would block), else 0."""
    neg = 0
    for i in range(wk.nw):
        neg = 1 if lam[i] < 0.0 else neg
    return neg


def _dual_step(wk: _Work, lam: list[float]) -> int:
    """Blocking test toward μ*: α = min_{μ*_i<0} μ_i/(μ_i − μ*_i); step and return its entry.

    Ties go to the more negative μ*_i.  Returns −1 (and leaves μ unchanged) if μ* ≥ 0.
    """
    n = wk.nw
    blk = -1
    amin = 1.0
    for i in range(n):
        if lam[i] < 0.0:
            den = wk.mu[i] - lam[i]
            r = _cap(wk.mu[i] / den, 1.0) if den > DEN_MIN else 0.0  # μ ≥ 0, den > 0
            if blk < 0 or r < amin or (r == amin and lam[i] < lam[blk]):
                blk = i
                amin = r
    if blk < 0:
        return -1
    for i in range(n):
        m = wk.mu[i] + amin * (lam[i] - wk.mu[i])
        wk.mu[i] = _cap(m, wk.sat) if m > 0.0 else 0.0
    wk.mu[blk] = 0.0
    return blk


def _drop_blocking(wk: _Work, lam: list[float], nz: int, eps_dep: float) -> None:
    """After a dual step: remove every entry with μ*_i < 0 and μ_i = 0, last index first.

    The blocking entry is one of them (its μ was set to 0); the others block at the same
    step (a zero step from μ_i = 0, e.g. every entry of a warm start with μ*_i < 0), and
    dropping an entry whose μ_i is 0 leaves the dual point unchanged.
    """
    for i in range(wk.nw - 1, -1, -1):
        if lam[i] < 0.0 and wk.mu[i] == 0.0:
            _remove_row(wk, i, nz, eps_dep)


def _params_ep(data: ActiveSetData, p: np.ndarray
               ) -> tuple[list[float], list[float], list[float], list[float]]:
    """p as floats, the bounds dhi = dhi0 + E p, dlo = dlo0 + E p (E p summed in k order,
    or for a derived row (``ep_src``) A·(E p)_ra + B·((E p)_rb or p_kp), after the others) and
    E p of the rows summed over p (0 on the derived rows)."""
    pc = [float(v) for v in np.asarray(p, dtype=float).reshape(-1)]
    if len(pc) != data.np_:
        raise QPParameterError(f"p has {len(pc)} entries, expected {data.np_}")
    if not all(-P_LIMIT <= v <= P_LIMIT for v in pc):
        raise QPParameterError(f"non-finite parameter entry or |p_k| > {P_LIMIT:g}")
    E = data.E.tolist()
    src = data.ep_src.tolist() if data.ep_src.shape[0] else [[-1, -1, -1]] * data.nr
    dhi = [0.0] * data.nr
    dlo = [0.0] * data.nr
    ep = [0.0] * data.nr
    for j in range(data.nr):  # the rows summed over p first, in row order
        if src[j][0] < 0:
            acc = 0.0
            for k in range(data.np_):
                acc = acc + E[j][k] * pc[k]
            ep[j] = acc
            dhi[j] = float(data.dhi0[j]) + acc
            dlo[j] = float(data.dlo0[j]) + acc
    for j in range(data.nr):  # then the derived rows (ActiveSetData.ep_src), in row order
        ra, rb, kp = src[j]
        if ra >= 0:
            a, b = float(data.ep_coef[j][0]), float(data.ep_coef[j][1])
            acc = a * ep[ra]
            acc = acc + b * (ep[rb] if rb >= 0 else pc[kp])
            dhi[j] = float(data.dhi0[j]) + acc
            dlo[j] = float(data.dlo0[j]) + acc
    return pc, dhi, dlo, ep


def _clamp(v: float, lo: float, hi: float) -> float:
    v = lo if v < lo else v
    return hi if v > hi else v


def _cap(v: float, hi: float) -> float:
    """min(v, hi): the saturation of a value known to be ≥ 0 (C: P_cap, one comparison where
    the two-sided saturation takes two)."""
    return hi if v > hi else v


def _first_box(data: ActiveSetData, pc: list[float]
               ) -> tuple[list[float], list[float], list[float], list[float]]:
    """Per input i: a = u_prev,i + du_min,i, b = u_prev,i + du_max,i and the first-move box
    lo1 = max(u_min,i, a), hi1 = min(u_max,i, b) (input units)."""
    a, b, lo1, hi1 = [], [], [], []
    for i in range(data.m):
        up = pc[data.i_uprev + i]
        ai = up + float(data.du_min[i])
        bi = up + float(data.du_max[i])
        umin, umax = float(data.u_min[i]), float(data.u_max[i])
        a.append(ai)
        b.append(bi)
        lo1.append(umin if umin > ai else ai)
        hi1.append(umax if umax < bi else bi)
    return a, b, lo1, hi1


def u_rows_from_du(data: ActiveSetData) -> bool:
    """Does the violation scan set the u rows from the Δu rows' prefix sums (``sum_k`` for
    every chain sample)?  The C emitter (codegen.qp_c, qp_c_unroll) asks the same."""
    return data.sum_k.shape[0] == data.chain_rows.shape[0] > 0


def uunc_from_ep(data: ActiveSetData) -> bool:
    """Is the unconstrained first move read off the u rows' E p (derived rows and the chain
    tables present)?  The C emitter (codegen.qp_c) asks the same."""
    return bool(data.ep_src.shape[0]) and data.chain_rows.shape[0] == data.chain_k.shape[0] \
        >= data.m


def _u_unconstrained(data: ActiveSetData, pc: list[float],
                     ep: list[float] | None = None) -> list[float]:
    """The unconstrained optimum's first move ku_p p, per input (sum in k order); with the
    derived rows (``ep_src``) and ``ep`` given, the first sample of each input read off its u
    row instead, ep_r · chain_k (ku_p = chain_s's first m rows)."""
    if ep is not None and uunc_from_ep(data):
        return [ep[int(data.chain_rows[i][0])] * float(data.chain_k[i]) for i in range(data.m)]
    out = []
    for i in range(data.m):
        kp = data.ku_p[i]
        acc = 0.0
        for k in range(data.np_):
            acc = acc + float(kp[k]) * pc[k]
        out.append(acc)
    return out


def _chain_set(data: ActiveSetData, pc: list[float], dhi: list[float]
               ) -> list[tuple[int, int]]:
    """The chain warm set: per sample k (and input i, k outer), the unconstrained sample
    s = (dhi_r − dhi0_r)·chain_k (r its u row: dhi_r − dhi0_r = E_r p = −s / chain_k) clipped to
    [max(u_min, s⁻ + du_min), min(u_max, s⁻ + du_max)] with s⁻ the previous clipped sample
    (u_prev at k = 0); where the clip binds, the u row (its bound is the tighter, ties included)
    or else the Δu row, on that side."""
    m = data.m
    prev = [pc[data.i_uprev + i] for i in range(m)]
    out = []
    for c in range(data.chain_s.shape[0]):
        i = c % m
        r = int(data.chain_rows[c][0])
        acc = (dhi[r] - float(data.dhi0[r])) * float(data.chain_k[c])
        ua = prev[i] + float(data.du_min[i])
        ub = prev[i] + float(data.du_max[i])
        umin, umax = float(data.u_min[i]), float(data.u_max[i])
        lo = umin if umin > ua else ua
        hi = umax if umax < ub else ub
        if acc > hi:
            acc = hi
            out.append((int(data.chain_rows[c][0 if umax <= ub else 1]), 1))
        elif acc < lo:
            acc = lo
            out.append((int(data.chain_rows[c][0 if umin >= ua else 1]), -1))
        prev[i] = acc
    return out


def _switch_chain(data: ActiveSetData, wk: _Work, G: list[list[float]], pc: list[float],
                  dhi: list[float], grow: int) -> int:
    """Replace W by the chain warm set (re-factored after the leading entries W shares with
    it, μ = 0) unless it is W already (same rows and sides, any order), or with ``grow``
    contains a non-empty W (the dual method then adds the rest), or there is none (nch = 0);
    returns 1 if W was replaced."""
    if data.chain_s.shape[0] == 0:
        return 0
    ch = _chain_set(data, pc, dhi)
    want = [0] * data.nr
    for row, side in ch:
        want[row] = side
    same = len(ch) == wk.nw or (grow and wk.nw > 0)
    for i in range(wk.nw):
        if want[wk.wr[i]] != wk.ws[i]:
            same = False
    if same:
        return 0
    keep = 0  # the leading entries W shares with the set keep their factor rows (μ = 0)
    while keep < wk.nw and keep < len(ch) and (wk.wr[keep], wk.ws[keep]) == ch[keep]:
        wk.mu[keep] = 0.0
        keep += 1
    for i in range(keep, wk.nw):
        wk.inw[wk.wr[i]] = 0
    wk.nw = keep
    for row, side in ch[keep:]:
        _add_row(wk, G, row, side, 0.0, data.nz, data.eps_dep)
    return 1


def _iterate(data: ActiveSetData, wk: _Work, dhi: list[float], dlo: list[float],
             max_iter: int, pc: list[float]) -> tuple[str, int]:
    """The dual active-set loop (module docstring, steps 1–2); returns (status, iterations).

    A first pass that does not end optimal (some μ* < 0, or a violated row) switches to the
    chain warm set (:func:`_switch_chain`) instead of stepping, unless W is that set (or,
    after a violated row, a non-empty part of it)."""
    nz, nr = data.nz, data.nr
    G = data.G.tolist()
    prow = -1
    pside = 0
    pmu = 0.0
    viol = 0.0
    added = 0
    for it in range(max_iter):
        if prow >= 0:
            blk, t = _null_step(wk, nz, data.tol_ratio)
            if blk < 0:
                return "infeasible", it + 1
            pmu = _cap(pmu + t, wk.sat)  # pmu, t ≥ 0
            _remove_row(wk, blk, nz, data.eps_dep)
            if _add_row(wk, G, prow, pside, pmu, nz, data.eps_dep):
                prow = -1
            continue
        if added:
            lam = _lam_added(wk, viol, nz, data.eps_dep)
        else:
            lam = _lam_star(wk, dhi, dlo, nz, data.eps_dep)
        added = 0
        # some μ* < 0 on a first pass: switch to the chain set before the dual step (whose μ
        # would be dropped with W)
        if it == 0 and _any_negative(wk, lam) and _switch_chain(data, wk, G, pc, dhi, 0):
            continue
        blk = _dual_step(wk, lam)
        if blk >= 0:
            if data.chain_s.shape[0] > 0:  # with the chain warm set: the blocking entry only
                _remove_row(wk, blk, nz, data.eps_dep)
            else:
                _drop_blocking(wk, lam, nz, data.eps_dep)
            continue
        for i in range(wk.nw):
            wk.mu[i] = lam[i] if lam[i] > 0.0 else 0.0
        prow, pside, viol = _most_violated(wk, G, dhi, dlo, nr, data.tol_primal, data)
        if prow < 0:
            return "optimal", it + 1
        if it == 0 and _switch_chain(data, wk, G, pc, dhi, 1):
            prow = -1
            continue
        pmu = 0.0
        if _add_row(wk, G, prow, pside, pmu, nz, data.eps_dep):
            prow = -1
            added = 1
    return "cap", max_iter
