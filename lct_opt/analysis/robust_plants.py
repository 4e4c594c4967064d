"""Sampled true plants for the robustness Monte Carlo, with an unmodelled reflector mode.

Owns drawing plants from a spec and building the 9-state true plant. Must not score them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lct_opt.analysis.robust_spec import PLANT_FIELDS, RobustSpec
from lct_opt.loop.inputs import DiscretePlant
from lct_opt.model.params import PlantParams
from lct_opt.model.plant import RAD2ARCSEC, build_plant, zoh

# ----------------------------------------------------------------------------- sampling


@dataclass(frozen=True)
class ExtraMode:
    """One unmodelled reflector mode of a sampled true plant.

    Attributes
    ----------
    f_hz : float
        Frequency, Hz.
    zeta : float
        Damping ratio, 1.
    participation : float
        phi in ``theta_A = theta_2 + phi (theta_3 - theta_1)``, 1.
    """

    f_hz: float
    zeta: float
    participation: float


@dataclass(frozen=True)
class PlantSample:
    """One sampled true plant.

    Attributes
    ----------
    index : int
        Sample number i (its seed is ``[spec.seed, i]``); -1 for the nominal plant.
    plant : PlantParams
        The 7-state parameters.
    extra_mode : ExtraMode or None
    """

    index: int
    plant: PlantParams
    extra_mode: ExtraMode | None = None

    def values(self, names: Sequence[str]) -> dict[str, float]:
        """Sampled values of the named parameters (SI units), plus the extra mode's."""
        out = {n: float(getattr(self.plant, n)) for n in names}
        if self.extra_mode is not None:
            out.update(
                {
                    "mode3_f_hz": self.extra_mode.f_hz,
                    "mode3_zeta": self.extra_mode.zeta,
                    "mode3_participation": self.extra_mode.participation,
                }
            )
        return out


def _uniform_pair(lo: float, hi: float, u: float) -> float:
    return lo if lo == hi else lo + (hi - lo) * u


def sample_plants(
    spec: RobustSpec, nominal: PlantParams, n: int | None = None
) -> list[PlantSample]:
    """Draw the spec's plants around a nominal plant.

    Parameters
    ----------
    spec : RobustSpec
    nominal : PlantParams
        The centre of relative ranges (the model file's plant).
    n : int, optional
        Number of plants; ``spec.samples`` by default.

    Returns
    -------
    list of PlantSample
        Plant i from ``default_rng(SeedSequence([spec.seed, i]))``.
    """
    count = spec.samples if n is None else int(n)
    n_u = len(PLANT_FIELDS) + 3
    out = []
    for i in range(count):
        u = np.random.default_rng(np.random.SeedSequence([spec.seed, i])).random(n_u)
        changes = {}
        for r in spec.ranges:
            j = PLANT_FIELDS.index(r.name)
            changes[r.name] = r.value(float(getattr(nominal, r.name)), float(u[j]))
        plant = nominal.replace(**changes) if changes else nominal
        mode = None
        em = spec.extra_mode
        if em.enabled:
            k = len(PLANT_FIELDS)
            mode = ExtraMode(
                _uniform_pair(*em.f_hz, float(u[k])),
                _uniform_pair(*em.zeta, float(u[k + 1])),
                _uniform_pair(*em.participation, float(u[k + 2])),
            )
        out.append(PlantSample(i, plant, mode))
    return out


# ------------------------------------------------------------------- the 9-state plant


def plant_with_extra_mode(params: PlantParams, mode: ExtraMode, dt: float) -> DiscretePlant:
    """The 9-state true plant: the 7-state plant plus an unmodelled reflector mode.

    .. math::

        \\ddot\\theta_3 = \\omega_3^2 (\\theta_1 - \\theta_3)
            + 2 \\zeta_3 \\omega_3 (\\dot\\theta_1 - \\dot\\theta_3), \\qquad
        \\theta_A = \\theta_2 + \\phi (\\theta_3 - \\theta_1)

    (and ``omega_A`` alike), states ``[7 plant states, theta_3, omega_3]``, discretised by
    exact zero-order hold. The mode is driven by the rigid body and does not react on it,
    like the modelled one (spec); ``phi = 0`` leaves every input-output map unchanged. The
    result is the simulated plant of a 9-state loop structure
    (``setup.with_plant_states(9).inputs(..., plant_mats=plant)``) as well as of
    :func:`close_loop`.

    Parameters
    ----------
    params : PlantParams
    mode : ExtraMode
    dt : float
        Step, s.

    Returns
    -------
    DiscretePlant
        :class:`lct_opt.loop.inputs.DiscretePlant` with 9 states.
    """
    pm = build_plant(params)
    w3 = 2.0 * math.pi * mode.f_hz
    A = np.zeros((9, 9))
    A[:7, :7] = pm.A
    A[7, 8] = 1.0
    A[8, 3] = w3 * w3
    A[8, 4] = 2.0 * mode.zeta * w3
    A[8, 7] = -(w3 * w3)
    A[8, 8] = -2.0 * mode.zeta * w3
    B = np.vstack([np.hstack([pm.B, pm.Bd]), np.zeros((2, 2))])
    Ad, Bu, Bw = zoh(A, B, dt, split=(1, 1))
    phi = mode.participation
    Cy = np.zeros((3, 9))
    Cy[0, 5], Cy[0, 3], Cy[0, 7] = 1.0, -phi, phi
    Cy[1, 6], Cy[1, 4], Cy[1, 8] = 1.0, -phi, phi
    Cy[2, 2] = 1.0
    return DiscretePlant(Ad, Bu, Bw, Cy, dt)


def close_loop(loop, plant: DiscretePlant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Close a linearised controller around another plant (as linearize.discrete_loop does).

    Parameters
    ----------
    loop : lct_opt.loop.linearize.DiscreteLoop
        Supplies the controller ``Ac, Bc, Cc, Dc`` (nominal-model constants).
    plant : DiscretePlant

    Returns
    -------
    A : ndarray, (n + n_c, n + n_c)
        Closed loop [x; x_c].
    Bd : ndarray, (n + n_c, 1)
        Torque input, per N m.
    Ce : ndarray, (1, n + n_c)
        State to pointing error, arcsec.
    """
    n, n_c = plant.Ad.shape[0], loop.Ac.shape[0]
    A = np.zeros((n + n_c, n + n_c))
    A[:n, :n] = plant.Ad + plant.Bu @ loop.Dc @ plant.Cy
    A[:n, n:] = plant.Bu @ loop.Cc
    A[n:, :n] = loop.Bc @ plant.Cy
    A[n:, n:] = loop.Ac
    Bd = np.vstack([plant.Bw, np.zeros((n_c, 1))])
    Ce = np.hstack([-RAD2ARCSEC * plant.Cy[:1], np.zeros((1, n_c))])
    return A, Bd, Ce


TRUE_PLANT_STATES = 9
"""States of the true plant with the extra mode (:func:`plant_with_extra_mode`)."""
