"""The quasi-steady wind-to-torque law T_d = k_T v|v| on the azimuth axis.

Owns the conversion only. Must not generate or filter wind.
"""

from __future__ import annotations

import numpy as np

# --------------------------------------------------------------------- torque, realise


def wind_torque(v: np.ndarray | float, k_T: float) -> np.ndarray:
    """Wind torque on the azimuth axis ``T_d = k_T v |v|``.

    Parameters
    ----------
    v : float or ndarray, any shape
        Wind speed, m/s.
    k_T : float
        Conversion factor, N m s^2/m^2.

    Returns
    -------
    ndarray, same shape as ``v``
        Torque, N m.
    """
    v = np.asarray(v, dtype=float)
    return k_T * v * np.abs(v)
