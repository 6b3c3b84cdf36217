"""Plain-array plants, parameter boxes and closed-loop-like parameter trajectories.

The plants are discretised here with scipy's matrix exponential (zero-order hold), not with
any project code:  A_q = e^{AT},  B_q = ∫₀ᵀ e^{Aη} dη B,  and the δ-model
A_δ = (A_q − I)/T,  B_δ = B_q/T  (same for the fault input E and the torque input B_t).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import scipy.linalg as sl

from mpc_qp.active_set import ActiveSetData, active_set_matrices
from mpc_qp.condensed import CondensedQP, delta_mpc, q_mpc
from mpc_qp.explicit import ExplicitTree, explicit_mpc

try:  # newer trees pass horizons and limits to the builders as one settings object
    from mpc_qp.settings import MPCSettings
except ImportError:  # builders with positional Ny, Nu
    MPCSettings = None


def _horizons() -> tuple:
    """The product's Ny = 20, Nu = 4 (thesis limits) in the builders' positional form."""
    return (MPCSettings(Ny=20, Nu=4),) if MPCSettings is not None else (20, 4)

#: 2-state motor: x = [angular rate (rad/s), angle (rad)], u in V, y = angle
MOTOR_A = np.array([[-5.0196, 0.0], [1.0, 0.0]])
MOTOR_B = np.array([[33.725], [0.0]])
MOTOR_C = np.array([[0.0, 1.0]])
MOTOR_BT = np.array([[-10.0], [0.0]])  # aligning torque input (rad/s² per N·m), ours
TS = (0.1, 0.01, 0.001)
#: parameter box p = [rate, angle, u_prev, r, f_hat, tau_a]: rate ±20 rad/s (steady state at
#: 2.5 V is 16.8 rad/s), angle and reference ±3 rad, u_prev inside the input range, fault
#: estimate ±0.2 V, torque ±1 N·m
P_MIN = np.array([-20.0, -3.0, -2.5, -3.0, -0.2, -1.0])
P_MAX = -P_MIN


def zoh_delta(A, B, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_δ, B_δ) of the zero-order-hold discretisation at sample time T [s]."""
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    n, m = A.shape[0], B.shape[1]
    M = sl.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * T)
    return (M[:n, :n] - np.eye(n)) / T, M[:n, n:] / T


@cache
def motor_delta_qp(T: float, with_tau: bool = True) -> CondensedQP:
    """The product-sized δ-MPC (Ny = 20, Nu = 4, λ = 1, |u| ≤ 2.5, |Δu| ≤ 0.2) on the motor."""
    Ad, Bin = zoh_delta(MOTOR_A, np.hstack([MOTOR_B, MOTOR_BT]), T)
    Bd, Btd = Bin[:, :1], Bin[:, 1:]
    return delta_mpc(Ad, Bd, MOTOR_C, Bd, T, *_horizons(), Bt=Btd if with_tau else None)


@cache
def motor_q_qp(T: float) -> CondensedQP:
    """The same problem as a q-MPC in increments (z = ΔU)."""
    Ad, Bd = zoh_delta(MOTOR_A, MOTOR_B, T)
    n = Ad.shape[0]
    return q_mpc(np.eye(n) + T * Ad, T * Bd, MOTOR_C, T * Bd, *_horizons(), T=T)


def random_plant(seed: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random SISO plant with n states: stable poles in [−8, −0.5] plus one integrator,
    random input/output directions (continuous time)."""
    rng = np.random.default_rng(seed)
    poles = np.concatenate([-rng.uniform(0.5, 8.0, n - 1), [0.0]])
    V = rng.normal(size=(n, n)) + 2.0 * np.eye(n)
    A = V @ np.diag(poles) @ np.linalg.inv(V)
    B = rng.normal(size=(n, 1))
    C = rng.normal(size=(1, n))
    return A, B, C


@cache
def random_delta_qp(seed: int, n: int, T: float) -> CondensedQP:
    A, B, C = random_plant(seed, n)
    Ad, Bd = zoh_delta(A, B, T)
    return delta_mpc(Ad, Bd, C, Bd, T, *_horizons())


def box_samples(rng: np.random.Generator, count: int, lo=P_MIN, hi=P_MAX) -> np.ndarray:
    """Uniform samples of the parameter box, (count, np)."""
    return rng.uniform(lo, hi, size=(count, len(lo)))


def closed_loop_params(qp: CondensedQP, T: float, steps: int, seed: int, solve) -> np.ndarray:
    """Parameters met along a closed loop on the motor (δ-model simulation, x ← x + T·δx).

    The reference is a random staircase in ±2.5 rad (held 0.05…1 s), the fault a random
    staircase in ±0.15 V added to u, the torque a slow sine of amplitude 0.8 N·m; the move is
    ``solve(p, warm) -> (u, active)`` (the caller's online solver).  Returns (steps, np).
    """
    rng = np.random.default_rng(seed)
    Ad, Bin = zoh_delta(MOTOR_A, np.hstack([MOTOR_B, MOTOR_BT]), T)
    x = np.zeros(2)
    u_prev, r, f, hold_r, hold_f = 0.0, 0.0, 0.0, 0, 0
    warm: tuple = ()
    out = np.empty((steps, qp.np_))
    for k in range(steps):
        if hold_r <= 0:
            r, hold_r = rng.uniform(-2.5, 2.5), int(rng.uniform(0.05, 1.0) / T) + 1
        if hold_f <= 0:
            f, hold_f = rng.uniform(-0.15, 0.15), int(rng.uniform(0.05, 1.0) / T) + 1
        hold_r, hold_f = hold_r - 1, hold_f - 1
        tau = 0.8 * np.sin(2.0 * np.pi * 0.5 * k * T)
        p = np.array([x[0], x[1], u_prev, r, f, tau][: qp.np_])
        out[k] = p
        u, warm = solve(p, warm)
        dx = Ad @ x + Bin[:, 0] * (u + f) + Bin[:, 1] * tau
        x = x + T * dx
        u_prev = u
    return out


@cache
def motor_solver(T: float) -> ActiveSetData:
    return active_set_matrices(motor_delta_qp(T))


@cache
def motor_tree(T: float) -> ExplicitTree:
    """Explicit law of the motor δ-MPC over P_MIN..P_MAX (built once per test session)."""
    return explicit_mpc(motor_delta_qp(T), P_MIN, P_MAX, data=motor_solver(T))


def check_kkt(qp: CondensedQP, res, p) -> None:
    """The active-set answer is optimal by its own KKT certificate: stationarity
    ‖Hz + Fp + A_inᵀy‖∞ ≤ 1e-8·(1 + ‖Fp‖∞), primal feasibility ≤ 1e-9 (scaled rows), y ≥ 0,
    complementarity |y_i s_i| ≤ 1e-7·(1 + ‖y‖∞), and the move is the first move of z."""
    pc = np.asarray(p, float).reshape(-1, 1)
    z, y = res.z.reshape(-1, 1), res.dual.reshape(-1, 1)
    stat = qp.H @ z + qp.F @ pc + qp.A_in.T @ y
    slack = qp.A_in @ z - qp.b(pc)
    assert np.abs(stat).max() <= 1e-8 * (1.0 + np.abs(qp.F @ pc).max())
    assert slack.max() <= 1e-9 * (1.0 + np.abs(qp.b(pc)).max())
    assert y.min() >= 0.0
    assert np.abs(y * slack).max() <= 1e-7 * (1.0 + np.abs(y).max())
    np.testing.assert_allclose(res.u, qp.first_move(res.z, pc), rtol=0, atol=1e-9)

