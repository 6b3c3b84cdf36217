"""The Chapter 4 controllers by name, for the simulation and the command line.

============  =======  ===========================================================
name          section  controller
============  =======  ===========================================================
atskf-mpc     4.3      ATSKF fault detection + reconfigured MPC (§4.3, FDIMPC)
ch4-mpc       4.3      the same MPC without FDI (the thesis's conventional MPC)
smpc-cpso     4.4      sliding-mode predictive control, move by chaotic PSO (§4.4)
smpc-qp       4.4      the same SMPC problem solved exactly as a QP
mpc-cpso      4.4      the Chapter 4 MPC with its move found by chaotic PSO (Case II)
============  =======  ===========================================================

They are closed-loop objects (``reset``/``step``), not controller programs: they run in the
Python simulation; code generation covers the Chapter 5 controller programs and the ATSKF fault
detector (``sbw-design codegen --component atskf``), which atskf-mpc can also run as its filter
(``fdi="program"``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from sbw_design.control.ch4.fdi_mpc import FDIMPC, FDIMPCSettings, conventional_settings
from sbw_design.control.ch4.smpc import SMPC, SMPCSettings
from sbw_design.errors import InputError

__all__ = ["CH4_CONTROLLERS", "chapter4_controller"]

#: name -> the thesis section whose scenarios it is built for
CH4_CONTROLLERS: dict[str, str] = {"atskf-mpc": "4.3", "ch4-mpc": "4.3", "smpc-cpso": "4.4",
                                   "smpc-qp": "4.4"}


def chapter4_controller(name: str, plant: Any, T: float, *, seed: int = 0,
                        fdi: str = "python") -> Any:
    """A fresh Chapter 4 controller ``name`` for ``plant`` at period ``T`` [s]; the swarm of
    the SMPC variants draws from ``numpy.random.default_rng(seed)``; ``fdi`` (atskf-mpc only):
    "python" (atskf.py) or "program" (the ATSKF controller program in float64)."""
    if name not in CH4_CONTROLLERS:
        raise InputError("--controller", f"unknown Chapter 4 controller {name!r}; known: "
                         f"{', '.join(CH4_CONTROLLERS)}")
    if fdi != "python" and name != "atskf-mpc":
        raise InputError("--fdi", f"the filter choice is for atskf-mpc, not {name}")
    if name == "atskf-mpc":
        return FDIMPC(plant, T, FDIMPCSettings(fdi=fdi))
    if name == "ch4-mpc":
        return FDIMPC(plant, T, conventional_settings())
    s = SMPCSettings() if name == "smpc-cpso" else replace(SMPCSettings(), optimizer="qp")
    return SMPC(plant, T, s, rng=np.random.default_rng(seed))
