"""Controller blocks of the DOB-CPC chain, each a CasADi expression builder (seed §3).

Every block is a pure function of CasADi symbols (or floats) with its parameters as
arguments, so the simulator compiles them and the tuner differentiates through them. Beside
the blocks: the controller catalogue, the gain-set parameters and the feedback controller
type. Names are loaded on first use, so that importing the catalogue costs nothing.
"""

from __future__ import annotations

import importlib
from typing import Any

_NAMES = {
    "csp_block": "csp",
    "sigmoid": "csp",
    "dob_block": "dob",
    "LqrDobGains": "lqr_dob",
    "lqr_dob_block": "lqr_dob",
    "lqr_dob_gains": "lqr_dob",
    "lqr_dob_sensitivity": "lqr_dob",
    "p_block": "p",
    "ss_block": "statespace",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str) -> Any:
    if name in _NAMES:
        return getattr(importlib.import_module(f"lct_opt.controllers.{_NAMES[name]}"), name)
    raise AttributeError(f"module 'lct_opt.controllers' has no attribute {name!r}")
