"""Small controller programs built directly from codegen.program ops (no sbw_design).

They follow the structure of the thesis controllers (δ-MPC scheme 5.4 with a nominal model,
FTC law and fault-estimation observer; scheme 5.3 with the Theorem 5.1 observer; the minimax
variant; the PD comparator) on the δ model of the built-in two-state steer-by-wire plant at
T = 0.01 s, with the Theorem 5.1/5.2/5.3 gains of that plant, and a smaller QP (Ny = 10,
Nu = 2, 20 iterations) so that an EVA run stays short.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from codegen.program import (
    Affine,
    Assign,
    Clamp,
    Input,
    Integrate,
    Program,
    QPSolve,
    State,
    expand_qp,
)
from mpc_qp.condensed import delta_mpc
from mpc_qp.settings import MPCSettings

T = 0.01
A = np.array([[-4.895707278807207, 0.0], [0.9753166844498732, 0.0]])
B = np.array([[32.89303327948592], [0.16584102635241463]])
E = B.copy()
BT = np.array([[-0.3824771311568131], [-0.00192838402735366]])
C = np.array([[0.0, 1.0]])
U_MAX, DU_MAX, ANGLE, TAU = 2.5, 0.2, 0.8, 400.0
#: Theorem 5.2 (K, L, G), 5.1 (L, Gamma, theta) and 5.3 (K, L, H) gains of that plant
G52 = {"K": np.array([[0.8380552638335871, 15.055793704996733]]),
       "L": np.array([[1187.4697687256937], [49.888615980599035]]),
       "G": np.array([[419.0810668720854]])}
G51 = {"L": np.array([[1067.329766996295], [48.40257320734919]]),
       "Gamma": np.array([[-341.46483035216295]]), "theta": np.array([[-1.1]])}
G53 = {"K": np.array([[0.8446804954118678, 14.497634857099674]]),
       "L": np.array([[1186.732285910839], [49.892602758179514]]),
       "H": np.array([[418.7250786395835]])}
NY, NU, QP_ITERS = 10, 2, 20
EYE1 = np.eye(1)


def _inputs(with_tau: bool = True) -> tuple[Input, ...]:
    xs = (Input("y", 1, ANGLE), Input("r", 1, ANGLE))
    return (*xs, Input("tau", 1, TAU)) if with_tau else xs


def _place(n_p: int, start: int, size: int) -> np.ndarray:
    M = np.zeros((n_p, size))
    M[start:start + size, :] = np.eye(size)
    return M


def _qp():  # noqa: ANN202 - a CondensedQP
    return delta_mpc(A, B, C, E, T, MPCSettings(Ny=NY, Nu=NU, u_max=U_MAX, du_max=DU_MAX), Bt=BT)


def scheme54(name: str = "delta-mpc-5.4", gains: dict | None = None,
             fgain: str = "G") -> Program:
    """Nominal δ-MPC + FTC law + fault-estimation observer (scheme 5.4 structure)."""
    g = gains or G52
    qp = _qp()
    n_p = qp.np_
    ix, iu, ir, it = (qp.slice_of(k).start for k in ("x", "u_prev", "r", "tau_a"))
    K, L, Gf = g["K"], g["L"], g[fgain]
    states = (State("xn", np.zeros((2, 1))), State("un_prev", np.zeros((1, 1)), U_MAX),
              State("xh", np.zeros((2, 1))), State("u_prev", np.zeros((1, 1)), U_MAX),
              State("fh", np.zeros((1, 1))))
    ops = [
        Affine("e", ((EYE1, "y"), (-C, "xh")), group="observer"),
        Affine("p", ((_place(n_p, ix, 2), "xn"), (_place(n_p, iu, 1), "un_prev"),
                     (_place(n_p, ir, 1), "r"), (_place(n_p, it, 1), "tau")), group="mpc"),
        QPSolve("un", "p", qp, hold="un_prev"),
        Affine("u_raw", ((K, "xn"), (-K, "xh"), (EYE1, "un"), (-EYE1, "fh")), group="ftc"),
        Affine("du", ((EYE1, "u_raw"), (-EYE1, "u_prev")), group="ftc"),
        Clamp("du", "du", -DU_MAX, DU_MAX, group="ftc"),
        Affine("u", ((EYE1, "u_prev"), (EYE1, "du")), group="ftc"),
        Clamp("u", "u", -U_MAX, U_MAX, group="ftc"),
        Affine("dxn", ((A, "xn"), (B, "un"), (BT, "tau")), group="mpc"),
        Integrate("xn", "dxn", T, group="mpc"),
        Affine("dxh", ((A, "xh"), (B, "u"), (BT, "tau"), (E, "fh"), (L, "e")),
               group="observer"),
        Affine("dfh", ((Gf, "e"),), group="observer"),
        Integrate("xh", "dxh", T, group="observer"),
        Integrate("fh", "dfh", T, group="observer"),
        Assign("un_prev", "un", group="mpc"),
        Assign("u_prev", "u", group="ftc"),
    ]
    return Program(_inputs(), states, tuple(ops), ("u",), T, "delta", name=name)


def scheme53() -> Program:
    """Theorem 5.1 observer + δ-MPC on p = [x̂; u_prev; r; f̂; τ_a] (scheme 5.3 structure)."""
    qp = _qp()
    n_p = qp.np_
    ix, iu, ir, iff, it = (qp.slice_of(k).start for k in ("x", "u_prev", "r", "f_hat", "tau_a"))
    L, gam, th = G51["L"], G51["Gamma"], G51["theta"]
    states = (State("xh", np.zeros((2, 1))), State("u_prev", np.zeros((1, 1)), U_MAX),
              State("fh", np.zeros((1, 1))))
    ops = [
        Affine("e", ((EYE1, "y"), (-C, "xh")), group="observer"),
        Affine("p", ((_place(n_p, ix, 2), "xh"), (_place(n_p, iu, 1), "u_prev"),
                     (_place(n_p, ir, 1), "r"), (_place(n_p, it, 1), "tau"),
                     (_place(n_p, iff, 1), "fh")), group="mpc"),
        QPSolve("u", "p", qp, hold="u_prev"),
        Affine("dxh", ((A, "xh"), (B, "u"), (BT, "tau"), (E, "fh"), (L, "e")),
               group="observer"),
        Affine("dfh", ((th, "fh"), (-gam, "e")), group="observer"),
        Integrate("xh", "dxh", T, group="observer"),
        Integrate("fh", "dfh", T, group="observer"),
        Assign("u_prev", "u", group="mpc"),
    ]
    return Program(_inputs(), states, tuple(ops), ("u",), T, "delta", name="delta-mpc-5.3")


def minimax() -> Program:
    """The scheme 5.4 structure with the Theorem 5.3 gains (K, L, H)."""
    return scheme54("minimax-5.4", G53, "H")


def pd(kp: float = 5.0, kd: float = 0.5) -> Program:
    """PD comparator u = kp e + kd (e − e_prev)/T, e = r − y, saturated."""
    ops = (Affine("e", ((EYE1, "r"), (-EYE1, "y")), group="ftc"),
           Affine("u_raw", ((np.array([[kp + kd / T]]), "e"), (np.array([[-kd / T]]), "e_prev")),
                  group="ftc"),
           Clamp("u", "u_raw", -U_MAX, U_MAX, group="ftc"),
           Assign("e_prev", "e", group="ftc"))
    return Program(_inputs(False), (State("e_prev", np.zeros((1, 1)), 2 * ANGLE),), ops, ("u",),
                   T, "delta", name="pd")


PROGRAMS: dict[str, Callable[[], Program]] = {
    "delta-mpc-5.4": scheme54, "delta-mpc-5.3": scheme53, "minimax": minimax, "pd": pd}


def expanded(name: str) -> Program:
    """The fixture program with its QP expanded (QP_ITERS iterations, default restart)."""
    return expand_qp(PROGRAMS[name](), iters=QP_ITERS)
