"""Controller blocks of the DOB-CPC chain, each a CasADi expression builder (seed §3).

Every block is a pure function of CasADi symbols (or floats) with its parameters as
arguments, so the simulator compiles them and the tuner differentiates through them.
"""

from lct_opt.controllers.csp import csp_block, sigmoid
from lct_opt.controllers.dob import dob_block
from lct_opt.controllers.lqr_dob import (
    LqrDobGains,
    lqr_dob_block,
    lqr_dob_gains,
    lqr_dob_sensitivity,
)
from lct_opt.controllers.p import p_block
from lct_opt.controllers.statespace import ss_block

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
