"""Controller blocks of the DOB-CPC chain, each a CasADi expression builder (seed §3).

Every block is a pure function of CasADi symbols (or floats) with its parameters as
arguments, so the simulator compiles them and the tuner differentiates through them.
"""

from .csp import csp_block, sigmoid
from .dob import dob_block
from .lqr_dob import LqrDobGains, lqr_dob_block, lqr_dob_gains, lqr_dob_sensitivity
from .p import p_block
from .statespace import ss_block

__all__ = [
    "LqrDobGains",
    "csp_block",
    "dob_block",
    "lqr_dob_block",
    "lqr_dob_gains",
    "lqr_dob_sensitivity",
    "p_block",
    "sigmoid",
    "ss_block",
]
