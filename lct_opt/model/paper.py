"""What the paper states, once: the requirement, the wind cases, its protocol and its numbers.

Owns the published facts every stage compares against, each with its place in the paper
(*Disturbance Observer-based Pointing Control of Leighton Chajnantor Telescope*). Must not
compute anything.
"""

from __future__ import annotations

REQUIREMENT_ARCSEC = 3.0
"""The LCT pointing requirement: RMS error below 3 arcsec (seed §1)."""

RELAXED_ARCSEC = 10.0
"""The looser level the paper names for strong wind: "above 3" but below 10"" (seed §4.2)."""

CLAIMED_REDUCTION_PCT = 90.0
"""H-inf+LQR-DOB cuts the RMS against P "by over 90 %" in all cases (seed §4.2)."""

MEAN_SPEEDS_MPS = (10.0, 15.0, 20.0)
"""Mean wind speeds of the experiment, m/s (seed §4.1)."""

GUST_AMPLITUDES_MPS = (2.0, 6.0, 10.0)
"""Gust amplitudes (Eq. 35) of the experiment, m/s (seed §4.1)."""

WIND_CASES = tuple((v, a) for v in MEAN_SPEEDS_MPS for a in GUST_AMPLITUDES_MPS)
"""The nine wind cases (mean speed, gust amplitude), m/s (seed §4.1)."""

FAILING_CASES = ("v15-a10", "v20-a6", "v20-a10")
"""Where the paper's H-inf+LQR-DOB misses 3 arcsec: (15, 10) and (20, >= 6) m/s (seed §4.2)."""

TABLE5_ARCSEC = {"v15-a6": 1.9860, "v20-a10": 7.8560}
"""Published RMS of H-inf+LQR-DOB on the mathematical model, arcsec (seed §4.2 B, Table 5)."""

TABLE5_COSIM_ARCSEC = {"v15-a6": 4.0290, "v20-a10": 18.3300}
"""The same on the co-simulation testbed with the Adams antenna, arcsec (seed §4.2 B)."""

TUNED_LAMBDA_S = {"v10-a2": 0.001, "v15-a6": 0.002, "v20-a10": 0.003}
"""The DOB filter parameter lambda the paper quotes for the mathematical model, read as a time
constant in s (seed §4.2 B, "change lambda from 0.001 to 0.006", ...)."""

PROTOCOL_FIXED = {"Q": 15.0, "k_b": 1.0, "k_f": 1.0, "delta_h": 0.1}
"""Values the paper holds for all cases while it tunes L, lambda and R (seed §4.2 A)."""

F1_HZ = 3.32
"""The paper's first-mode frequency (seed §2); it cannot follow from its own J_A and K_RDC."""

F2_HZ = 13.004
"""The reflector mode, Hz (seed Eq. 8)."""

ZETA2 = 0.01
"""The reflector mode's damping ratio (seed Eq. 6)."""


def case_name(mean_speed: float, gust_amplitude: float) -> str:
    """The scenario name of a wind case, e.g. ``"v15-a6"``."""
    return f"v{mean_speed:g}-a{gust_amplitude:g}"
