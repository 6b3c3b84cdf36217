"""Condensed δ-MPC, q-MPC and classic MPC as one parametric QP (thesis 5-19…5-36, 5-42…5-69).

Problem (thesis conventions, §5.2): with the input samples
U = [u(t_k) … u(t_{k+Nu})] (Nu+1 free samples, held constant after t_{k+Nu}, 5-30),

    J = Σ_{j=0..Ny} (y(t_{k+j}) − r)² + λ Σ_{j=0..Nu} Δu(t_{k+j})²                  (5-26, 5-68)

with Γ_y = Γ_Nyᵀ Γ_Ny (a cost on output *samples*), r and the fault estimate f̂ constant over
the horizon (f̂ enters through E, the measured aligning torque τ_a through B_t, 5-44), and
|u| ≤ u_max, |Δu| ≤ Δu_max on all Nu+1 moves (5-24, 5-49…5-53).  With m inputs and p outputs
the squares are Euclidean norms, ‖y − r‖² and ‖Δu‖², and the limits hold per input (a vector
of m limits, :meth:`MPCSettings.vector`).  Every builder returns

    min_z ½ zᵀ H z + (F p)ᵀ z + ½ pᵀ Y p      s.t.  A_in z ≤ b0 + S p

whose objective value *equals* J (H = 2(…)), with the parameter vector

    p = [x̂ (n) ; u_prev (m) ; r (p) ; f̂ (n_f) ; τ_a (n_t, only if B_t is given)]

with n_f the columns of E (m when E is not given) and n_t the columns of B_t
(``CondensedQP.p_layout`` names the slices; SISO: 1 each).  The applied move and the whole
sample sequence are affine in (z, p): u(t_k) = u_z z + u_p p and U = U_z z + U_p p
(``first_move``, ``u_sequence``).  Every vector over the horizon is stacked sample-major:
z = [z_0 (m); z_1 (m); …], U = [u(t_k); u(t_{k+1}); …], 𝒴 = [y(t_k) (p); …].

Decision vector z ("basis"):
- δ-MPC (``delta_mpc``): ``basis="scaled"`` (default) z_i = T^i δ^i u(t_k), i = 0..Nu, the
  thesis δ-transforms u_u = [δ⁰u … δ^{Nu}u] under the diagonal scaling diag(T^i); then
  U = (Γ̂ ⊗ I_m) z with the integer binomial matrix Γ̂_{ji} = C(j,i) (well conditioned).
  ``basis="raw"`` is the thesis's own z = u_u (U = Γ_Nu z, Γ_Nu = Γ̂ diag(T^i), 5-21), kept for
  the word-length study; cond(H) grows like T^{-2Nu}.  ``basis="samples"``: z = U.
  In every δ basis u(t_k) = z[0] (δ⁰u).
- q-MPC (``q_mpc``): z = ΔU = [Δu(t_k) … Δu(t_{k+Nu})] (Ch. 4 increment form 4-30), so
  u(t_k) = z[0] + u_prev.  ``basis="samples"`` is also accepted.

Numerics: the prediction is never formed from the δ-powers W, G, Γ⃗_yy⁻¹ of (5-19)/(5-34)
(entries up to 1e54 at T = 1e-3).  It is built from the exact identities Γ_Ny W = Φ,
Γ_Ny G̃ = Θ S Γ_Nu, Γ_Ny Q Γ⁻¹ = Θ_E: sample responses computed by the
δ-form recursion v ← v + T (A_δ v) (delta_mpc) or by powers of A_q (q_mpc), which are
different floating-point paths to the same numbers.  ``thesis_delta_prediction`` builds the
literal thesis matrices for comparison.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import comb

import numpy as np

from .exceptions import QPParameterError
from .settings import MPCSettings

__all__ = [
    "CondensedQP",
    "delta_mpc",
    "q_mpc",
    "classic_mpc",
    "pack_p",
    "binomial_matrix",
    "SamplePrediction",
]


# --------------------------------------------------------------------------------------------
# data classes
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SamplePrediction:
    """Sample-domain prediction 𝒴 = G_u U + C_y p, j = 0..Ny (sample-major stacking).

    ``Gu``: ((Ny+1)p, (Nu+1)m) map of the Nu+1 free input samples (hold included);
    ``Cy``: ((Ny+1)p, np) map of p to the predicted outputs (x̂, f̂, τ_a columns);
    ``Cc``: same as Cy but with −I_p in the r columns, i.e. 𝒴 − r;
    ``Ee``: ((Nu+1)m, np) map of p to e_u = [−u_prev; 0; …];
    ``D``: ((Nu+1)m, (Nu+1)m) first-difference matrix (ΔU = D U + e_u), D = D_1 ⊗ I_m.
    """

    Gu: np.ndarray
    Cy: np.ndarray
    Cc: np.ndarray
    Ee: np.ndarray
    D: np.ndarray


@dataclass(frozen=True)
class CondensedQP:
    """min ½zᵀHz + (F p)ᵀz + ½pᵀYp  s.t.  A_in z ≤ b0 + S p   (objective = J of 5-26).

    Shapes (m inputs, nz = (Nu+1)m): H (nz,nz), F (nz,np), Y (np,np), A_in (nc,nz),
    b0 (nc,1), S (nc,np); u(t_k) = u_z z + u_p p with u_z (m,nz), u_p (m,np);
    U = [u(t_k) … u(t_{k+Nu})] = U_z z + U_p p with U_z ((Nu+1)m,nz), U_p ((Nu+1)m,np);
    ΔU = dU_z z + dU_p p.
    ``p_layout``: ((name, start, stop), …) for "x", "u_prev", "r", "f_hat" and maybe "tau_a".
    ``row_labels``: one label per constraint row ("u_max[j]", "u_min[j]", "du_max[j]", … for
    m = 1; "u_max[j,i]" for sample j of input i when m > 1; outputs likewise).
    """

    H: np.ndarray
    F: np.ndarray
    Y: np.ndarray
    A_in: np.ndarray
    b0: np.ndarray
    S: np.ndarray
    u_z: np.ndarray
    u_p: np.ndarray
    U_z: np.ndarray
    U_p: np.ndarray
    dU_z: np.ndarray
    dU_p: np.ndarray
    p_layout: tuple[tuple[str, int, int], ...]
    row_labels: tuple[str, ...]
    operator: str
    basis: str
    T: float
    settings: MPCSettings
    output_weight: str = "samples"
    uses_fault: bool = True
    pred: SamplePrediction | None = field(default=None, repr=False, compare=False)

    # ---- settings ---------------------------------------------------------------------
    Ny = property(lambda self: self.settings.Ny, doc="prediction horizon")
    Nu = property(lambda self: self.settings.Nu, doc="control horizon (Nu+1 free samples)")
    lam = property(lambda self: self.settings.lam, doc="weight λ on Δu²")
    u_min = property(lambda self: self.settings.u_min, doc="lower input limit")
    u_max = property(lambda self: self.settings.u_max, doc="upper input limit")
    du_min = property(lambda self: self.settings.du_min, doc="lower increment limit")
    du_max = property(lambda self: self.settings.du_max, doc="upper increment limit")
    y_max = property(lambda self: self.settings.y_max, doc="|y| limit (None: none)")

    # ---- sizes ------------------------------------------------------------------------
    nz = property(lambda self: self.H.shape[0], doc="number of decision variables")
    m = property(lambda self: self.u_z.shape[0], doc="number of inputs")
    np_ = property(lambda self: self.F.shape[1], doc="number of parameters")
    nc = property(lambda self: self.A_in.shape[0], doc="number of inequality rows")

    @property
    def n_out(self) -> int:
        """Number of outputs p (the r slice)."""
        sl = self.slice_of("r")
        return sl.stop - sl.start

    def slice_of(self, name: str) -> slice:
        for n, a, b in self.p_layout:
            if n == name:
                return slice(a, b)
        raise KeyError(name)

    # ---- parameter handling -----------------------------------------------------------
    def check_p(self, p: np.ndarray) -> np.ndarray:
        """Return p as an (np,1) float column; QPParameterError on bad shape or NaN/inf."""
        arr = np.asarray(p, dtype=float)
        if arr.size != self.np_:
            raise QPParameterError(f"p has {arr.size} entries, expected {self.np_} "
                                   f"(layout {[n for n, _, _ in self.p_layout]})")
        arr = arr.reshape(-1, 1)
        bad = ~np.isfinite(arr[:, 0])
        if bad.any():
            names = []
            for i in np.flatnonzero(bad):
                for n, a, b in self.p_layout:
                    if a <= i < b:
                        names.append(n if b - a == 1 else f"{n}[{i - a}]")
            raise QPParameterError(f"non-finite parameter entry: {', '.join(names)}")
        return arr

    def q(self, p: np.ndarray) -> np.ndarray:
        """Linear term F p, (nz,1)."""
        return self.F @ self.check_p(p)

    def b(self, p: np.ndarray) -> np.ndarray:
        """Right-hand side b0 + S p, (nc,1)."""
        return self.b0 + self.S @ self.check_p(p)

    def cost(self, z: np.ndarray, p: np.ndarray) -> float:
        """J(z, p) = ½zᵀHz + (Fp)ᵀz + ½pᵀYp (the thesis cost 5-26, ≥ 0)."""
        pc = self.check_p(p)
        zc = np.asarray(z, dtype=float).reshape(-1, 1)
        return (0.5 * zc.T @ self.H @ zc + (self.F @ pc).T @ zc + 0.5 * pc.T @ self.Y @ pc).item()

    def first_move(self, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        """First move u(t_k) = u_z z + u_p p as an (m,) array (input units)."""
        zc = np.asarray(z, dtype=float).reshape(-1, 1)
        return (self.u_z @ zc + self.u_p @ self.check_p(p))[:, 0]

    def u_from_z(self, z: np.ndarray, p: np.ndarray) -> float | np.ndarray:
        """First move u(t_k) (δ: z[0]; q increments: z[0] + u_prev): a float for m = 1,
        the (m,) array of :meth:`first_move` otherwise."""
        u = self.first_move(z, p)
        return float(u[0]) if u.size == 1 else u

    def u_sequence(self, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Input samples U = [u(t_k) … u(t_{k+Nu})], (Nu+1, m): row j is u(t_{k+j})."""
        zc = np.asarray(z, dtype=float).reshape(-1, 1)
        return (self.U_z @ zc + self.U_p @ self.check_p(p)).reshape(self.Nu + 1, self.m)

    def du_sequence(self, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Input increments ΔU = D U + e_u, (Nu+1, m)."""
        zc = np.asarray(z, dtype=float).reshape(-1, 1)
        return (self.dU_z @ zc + self.dU_p @ self.check_p(p)).reshape(self.Nu + 1, self.m)

    def violation(self, z: np.ndarray, p: np.ndarray) -> float:
        """max(A_in z − b(p)), ≤ 0 when feasible."""
        zc = np.asarray(z, dtype=float).reshape(-1, 1)
        return float(np.max(self.A_in @ zc - self.b(p)))


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def binomial_matrix(N: int, T: float | None = None) -> np.ndarray:
    """Γ_N of (5-21): (N+1)×(N+1) lower-triangular, entries C(j,i) T^i (T=None: C(j,i))."""
    G = np.zeros((N + 1, N + 1))
    for j in range(N + 1):
        for i in range(j + 1):
            G[j, i] = comb(j, i) * (1.0 if T is None else T**i)
    return G


def _binomial_inverse(N: int, T: float) -> np.ndarray:
    """Γ_N⁻¹ exactly: entries (−1)^{j−i} C(j,i) T^{−j}."""
    G = np.zeros((N + 1, N + 1))
    for j in range(N + 1):
        for i in range(j + 1):
            G[j, i] = (-1) ** (j - i) * comb(j, i) * T ** (-j)
    return G


def _diff_matrix(N1: int, m: int = 1) -> np.ndarray:
    """First differences of N1 stacked m-vectors: (D_1 ⊗ I_m)."""
    return np.kron(np.eye(N1) - np.eye(N1, k=-1), np.eye(m))


def _as2d(M: np.ndarray | None, rows: int | None = None) -> np.ndarray | None:
    if M is None:
        return None
    a = np.atleast_2d(np.asarray(M, dtype=float))
    if rows is not None and a.shape[0] != rows and a.shape[1] == rows:
        a = a.T
    return a


def _model(A, B, C, E=None, Bt=None) -> tuple[np.ndarray, ...]:
    """A (n,n), B, C, E, Bt as float 2-D arrays (B, E, Bt given as rows of length n are
    transposed to n rows; None stays None)."""
    A = _as2d(A)
    n = A.shape[0]
    return A, _as2d(B, n), _as2d(C), _as2d(E, n), _as2d(Bt, n)


def _layout(n: int, m: int = 1, p: int = 1, nf: int = 1,
            nt: int = 0) -> tuple[tuple[str, int, int], ...]:
    """p = [x (n); u_prev (m); r (p); f_hat (nf); tau_a (nt, omitted when 0)]."""
    sizes = [("x", n), ("u_prev", m), ("r", p), ("f_hat", nf)] + ([("tau_a", nt)] if nt else [])
    lay, a = [], 0
    for name, k in sizes:
        lay.append((name, a, a + k))
        a += k
    return tuple(lay)


def pack_p(qp: CondensedQP, x, u_prev, r, f_hat=0.0, tau_a=None) -> np.ndarray:
    """Assemble p = [x̂; u_prev; r; f̂; (τ_a)] for ``qp`` as an (np,1) column.

    Each argument is a number or a vector of its slice's size; a number is broadcast to every
    entry of its slice (so ``f_hat=0.0`` is "no fault" on every channel), a vector of another
    size is a QPParameterError.  ``tau_a`` None: zero.
    """
    parts = []
    for name, value in (("x", x), ("u_prev", u_prev), ("r", r), ("f_hat", f_hat),
                        ("tau_a", tau_a)):
        if name == "tau_a" and not any(nm == "tau_a" for nm, _, _ in qp.p_layout):
            continue
        sl = qp.slice_of(name)
        k = sl.stop - sl.start
        v = np.asarray(0.0 if value is None else value, dtype=float).reshape(-1)
        if v.size == 1 and k > 1 and name != "x":
            v = np.full(k, v[0])
        if v.size != k:
            raise QPParameterError(f"{name} has {v.size} entries, expected {k}")
        parts.append(v)
    return qp.check_p(np.concatenate(parts))


# --------------------------------------------------------------------------------------------
# sample-domain prediction (the well-conditioned core)
# --------------------------------------------------------------------------------------------


def _responses(step, C: np.ndarray, cols: np.ndarray, Ny: int) -> np.ndarray:
    """Outputs C v_k for k = 0..Ny−1 of the recursion v_{k+1} = step(v_k), v_0 = cols:
    (Ny, p, cols.shape[1])."""
    out = np.zeros((Ny, C.shape[0], cols.shape[1]))
    v = cols.copy()
    for k in range(Ny):
        out[k] = C @ v
        v = step(v)
    return out


def _cumulative(step, C: np.ndarray, cols: np.ndarray, Ny: int) -> np.ndarray:
    """Step responses of constant inputs through ``cols``: rows j = 0..Ny stacked,
    ((Ny+1)p, cols.shape[1]); block j is Σ_{k<j} C A_q^k cols (zero at j = 0)."""
    h = _responses(step, C, cols, Ny)
    out = np.zeros((Ny + 1, C.shape[0], cols.shape[1]))
    out[1:] = np.cumsum(h, axis=0)
    return out.reshape(-1, cols.shape[1])


def _sample_prediction(step, B1: np.ndarray, E1: np.ndarray | None, Bt1: np.ndarray | None,
                       C: np.ndarray, Ny: int, Nu: int, layout) -> SamplePrediction:
    """Build y(t_{k+j}) = Φ_j x + Σ_i h_{j−1−i} u_i + s^E_j f̂ + s^t_j τ_a (j = 0..Ny).

    ``step(V)`` advances a state matrix by one sample (x ↦ A_q x, realised either as
    x + T(A_δ x) or A_q x); B1 (n,m), E1 (n,n_f), Bt1 (n,n_t) are the one-sample input matrices
    T·B_δ (= B_q) etc.; C (p,n).  Blocks h_k = C A_q^k B_q are (p,m).
    """
    n = C.shape[1]
    po, m = C.shape[0], B1.shape[1]
    npar = layout[-1][2]
    sl = {name: slice(a, b) for name, a, b in layout}
    # free response Φ_j = C A_q^j
    Phi = np.zeros((Ny + 1, po, n))
    M = np.eye(n)
    for j in range(Ny + 1):
        Phi[j] = C @ M
        M = step(M)
    h = _responses(step, C, B1, Ny)  # (Ny, p, m)
    Theta = np.zeros((Ny + 1, po, Ny, m))
    for j in range(1, Ny + 1):
        for i in range(j):
            Theta[j, :, i, :] = h[j - 1 - i]
    Theta = Theta.reshape((Ny + 1) * po, Ny * m)
    Shold = np.zeros((Ny, Nu + 1))
    for i in range(Ny):
        Shold[i, min(i, Nu)] = 1.0
    Gu = Theta @ np.kron(Shold, np.eye(m))
    Cy = np.zeros(((Ny + 1) * po, npar))
    Cy[:, sl["x"]] = Phi.reshape(-1, n)
    if E1 is not None:
        Cy[:, sl["f_hat"]] = _cumulative(step, C, E1, Ny)
    if Bt1 is not None:
        Cy[:, sl["tau_a"]] = _cumulative(step, C, Bt1, Ny)
    Cc = Cy.copy()
    Cc[:, sl["r"]] = -np.kron(np.ones((Ny + 1, 1)), np.eye(po))
    Ee = np.zeros(((Nu + 1) * m, npar))
    Ee[:m, sl["u_prev"]] = -np.eye(m)
    return SamplePrediction(Gu=Gu, Cy=Cy, Cc=Cc, Ee=Ee, D=_diff_matrix(Nu + 1, m))


def _labels(name: str, N1: int, k: int, first: int = 0) -> list[str]:
    """Row labels name[j] (k = 1) or name[j,i] (sample j, channel i), j from ``first``."""
    if k == 1:
        return [f"{name}[{j}]" for j in range(first, first + N1)]
    return [f"{name}[{j},{i}]" for j in range(first, first + N1) for i in range(k)]


def _constraints(pr: SamplePrediction, s: MPCSettings, m: int, po: int, npar: int):
    """Rows in the sample basis U: U ≤ u_max, −U ≤ −u_min, D U + e ≤ Δu_max,
    −(D U + e) ≤ −Δu_min (5-49…5-53), then |𝒴_{1..Ny}| ≤ y_max if asked.  (A_U, b0, S_U, labels)."""
    N1 = s.Nu + 1
    D, Ee = pr.D, pr.Ee
    I = np.eye(N1 * m)

    def tile(name: str, sign: float) -> np.ndarray:
        return sign * np.tile(s.vector(name, m), N1).reshape(-1, 1)

    A_rows = [I, -I, D, -D]
    b_rows = [tile("u_max", 1.0), tile("u_min", -1.0), tile("du_max", 1.0),
              tile("du_min", -1.0)]
    S_rows = [np.zeros((N1 * m, npar)), np.zeros((N1 * m, npar)), -Ee, Ee]
    labels = sum((_labels(nm, N1, m) for nm in ("u_max", "u_min", "du_max", "du_min")), [])
    if s.y_max is not None:
        Ny = s.Ny
        ym = np.tile(s.vector("y_max", po), Ny).reshape(-1, 1)
        A_rows += [pr.Gu[po:], -pr.Gu[po:]]
        b_rows += [ym, ym]
        S_rows += [-pr.Cy[po:], pr.Cy[po:]]
        labels += _labels("y_max", Ny, po, 1) + _labels("y_min", Ny, po, 1)
    return np.vstack(A_rows), np.vstack(b_rows), np.vstack(S_rows), labels


def _qp_from_prediction(pr: SamplePrediction, settings: MPCSettings, *, operator: str,
                        basis: str, T: float, output_weight: str, layout,
                        uses_fault: bool) -> CondensedQP:
    s = settings
    Ny, Nu, lam = s.Ny, s.Nu, s.lam
    N1 = Nu + 1
    npar = pr.Cc.shape[1]
    sl = {name: slice(a, b) for name, a, b in layout}
    m = sl["u_prev"].stop - sl["u_prev"].start
    po = sl["r"].stop - sl["r"].start
    Gu, Cc, Ee, D = pr.Gu, pr.Cc, pr.Ee, pr.D
    if output_weight == "samples":
        Wy = np.eye((Ny + 1) * po)
    elif output_weight == "delta":  # Γ_y = I on δ-transforms: Σ(δ^j y − δ^j r)², NOT equivalent
        Gi = _binomial_inverse(Ny, T)
        Wy = np.kron(Gi.T @ Gi, np.eye(po))
    else:
        raise QPParameterError(f"output_weight must be 'samples' or 'delta', got {output_weight!r}")
    # cost in the sample basis U
    HU = 2.0 * (Gu.T @ Wy @ Gu + lam * D.T @ D)
    FU = 2.0 * (Gu.T @ Wy @ Cc + lam * D.T @ Ee)
    Y0 = 2.0 * (Cc.T @ Wy @ Cc + lam * Ee.T @ Ee)
    AU, b0, SU, labels = _constraints(pr, s, m, po, npar)
    if not uses_fault:  # classic MPC: the fault estimate is ignored
        fc = sl["f_hat"]
        FU = FU.copy()
        FU[:, fc] = 0.0
        Y0 = Y0.copy()
        Y0[:, fc] = 0.0
        Y0[fc, :] = 0.0
        SU = SU.copy()
        SU[:, fc] = 0.0
    # change of basis U = Mz z + Mp p
    Mp = np.zeros((N1 * m, npar))
    Im = np.eye(m)
    if basis == "samples":
        Mz = np.eye(N1 * m)
    elif basis == "increments":
        Mz = np.linalg.inv(D)  # lower all-ones ⊗ I_m
        Mp[:, sl["u_prev"]] = np.kron(np.ones((N1, 1)), Im)
    elif basis == "scaled":
        Mz = np.kron(binomial_matrix(Nu), Im)
    elif basis == "raw":
        Mz = np.kron(binomial_matrix(Nu, T), Im)
    else:
        raise QPParameterError(f"unknown basis {basis!r}")
    H = Mz.T @ HU @ Mz
    H = 0.5 * (H + H.T)
    F = Mz.T @ (FU + HU @ Mp)
    Y = Y0 + Mp.T @ HU @ Mp + FU.T @ Mp + Mp.T @ FU
    Y = 0.5 * (Y + Y.T)
    A_in = AU @ Mz
    S = SU - AU @ Mp
    return CondensedQP(
        H=H, F=F, Y=Y, A_in=A_in, b0=b0, S=S,
        u_z=Mz[:m].copy(), u_p=Mp[:m].copy(), U_z=Mz, U_p=Mp,
        dU_z=D @ Mz, dU_p=D @ Mp + Ee,
        p_layout=tuple(layout), row_labels=tuple(labels), operator=operator, basis=basis,
        T=float(T), settings=s, output_weight=output_weight, uses_fault=uses_fault, pred=pr,
    )




# --------------------------------------------------------------------------------------------
# public builders
# --------------------------------------------------------------------------------------------


def _plant_layout(A: np.ndarray, B: np.ndarray, C: np.ndarray, E: np.ndarray | None,
                  Bt: np.ndarray | None) -> tuple[tuple[str, int, int], ...]:
    """Check the model's shapes (A (n,n), B (n,m), C (p,n), E (n,n_f), B_t (n,n_t)) and return
    the parameter layout sized from them (n_f = m without E)."""
    n = A.shape[0]
    if A.shape != (n, n):
        raise QPParameterError(f"A must be square, got shape {A.shape}")
    for name, M in (("B", B), ("E", E), ("B_t", Bt)):
        if M is not None and M.shape[0] != n:
            raise QPParameterError(f"{name} must have {n} rows, got shape {M.shape}")
    if C.shape[1] != n:
        raise QPParameterError(f"C must have {n} columns, got shape {C.shape}")
    return _layout(n, B.shape[1], C.shape[0], B.shape[1] if E is None else E.shape[1],
                   0 if Bt is None else Bt.shape[1])


def delta_mpc(Ad, Bd, Cd, Ed, T: float, settings: MPCSettings | None = None, *, Bt=None,
              basis: str = "scaled", output_weight: str = "samples",
              use_fault: bool = True) -> CondensedQP:
    """Thesis δ-MPC (5-19…5-36; with aligning torque 5-42…5-69) as a CondensedQP.

    Ad (n,n), Bd (n,m), Cd (p,n), Ed (n,n_f) or None: δ-model (5-2) at sample time T [s];
    Bt (n,n_t): optional measured-torque input (τ_a, N·m), adds "tau_a" to p.  ``settings``:
    horizons, λ and limits (:class:`~mpc_qp.settings.MPCSettings`, thesis values by default;
    its ``y_max`` bounds y(t_{k+1..k+Ny}), not in the thesis QP).
    The prediction uses the δ-form one-sample update x ↦ x + T(A_δ x) (no A_q = I + TA_δ
    rounding), see the module docstring for ``basis`` and ``output_weight``.
    """
    Ad, Bd, Cd, Ed, Bt = _model(Ad, Bd, Cd, Ed, Bt)
    if basis not in ("scaled", "raw", "samples"):
        raise QPParameterError(f"delta_mpc basis must be scaled|raw|samples, got {basis!r}")
    T = float(T)
    if not T > 0:
        raise QPParameterError("T must be > 0")
    s = settings or MPCSettings()

    def step(V: np.ndarray) -> np.ndarray:
        return V + T * (Ad @ V)

    lay = _plant_layout(Ad, Bd, Cd, Ed, Bt)
    pr = _sample_prediction(step, T * Bd, None if Ed is None else T * Ed,
                            None if Bt is None else T * Bt, Cd, s.Ny, s.Nu, lay)
    return _qp_from_prediction(pr, s, operator="delta", basis=basis, T=T,
                               output_weight=output_weight, layout=lay, uses_fault=use_fault)


def q_mpc(Aq, Bq, Cq, Eq, settings: MPCSettings | None = None, *, T: float = float("nan"),
          Bt=None, basis: str = "increments", use_fault: bool = True) -> CondensedQP:
    """The same problem posed with the shift model x⁺ = A_q x + B_q u + E_q f̂ + B_t,q τ_a.

    Aq = I + T A_δ, Bq = T B_δ, Eq = T E_δ (Bt likewise, one-sample matrices); T is only
    recorded.  z = ΔU (``basis="increments"``, Ch. 4 form 4-30) or U (``"samples"``).
    """
    Aq, Bq, Cq, Eq, Bt = _model(Aq, Bq, Cq, Eq, Bt)
    if basis not in ("increments", "samples"):
        raise QPParameterError(f"q_mpc basis must be increments|samples, got {basis!r}")
    s = settings or MPCSettings()

    def step(V: np.ndarray) -> np.ndarray:
        return Aq @ V

    lay = _plant_layout(Aq, Bq, Cq, Eq, Bt)
    pr = _sample_prediction(step, Bq, Eq, Bt, Cq, s.Ny, s.Nu, lay)
    return _qp_from_prediction(pr, s, operator="q", basis=basis, T=T, output_weight="samples",
                               layout=lay, uses_fault=use_fault)


def classic_mpc(Ad, Bd, Cd, T: float, settings: MPCSettings | None = None, **kw) -> CondensedQP:
    """The thesis's "classic MPC" comparator: δ-MPC without fault information.

    Same p layout as ``delta_mpc`` (so controllers can swap them); the f̂ entry has zero
    columns in F, Y and S, i.e. the fault estimate is ignored.
    """
    kw.pop("use_fault", None)
    Ed = kw.pop("Ed", None)
    return delta_mpc(Ad, Bd, Cd, Ed, T, settings, use_fault=False, **kw)


# --------------------------------------------------------------------------------------------
# raw δ coordinates, literal thesis matrices, conditioning
# --------------------------------------------------------------------------------------------
