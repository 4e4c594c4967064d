"""What is in the closed loop: the layout of its state, inputs and outputs, and the sampling.

Owns the names and orderings the compiled code is built on (:class:`LoopStructure`,
:class:`Sampling`). Must not build expressions, compute numbers or read files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lct_opt.controllers.catalog import CONTROLLER_NAMES, Controller

C_NAMES = (
    "r",
    "K_p",
    "k_b",
    "k_f",
    "delta_h",
    "hysteresis",
    "smooth_eps",
    "L1",
    "L2",
    "lam",
    "K_r",
    "bumpless",
    "U_COM",
    "J_A",
    "D1",
    "K_RDC",
    "N",
)
"""Entries of the scalar parameter vector ``c`` (units: rad, V/deg, 1, 1, deg, deg, deg,
N m/rad, N m s/rad, s, V/(N m), flag, V, kg m^2, N m s/rad, N m/rad, 1)."""

VARIANTS = ("exact", "smooth", "linear")
"""Step variants: the exact switch and saturation (simulation); the sigmoid switch
(gradients); fine tracking forced and saturation off (the linearised tracking loop)."""
CI = {n: i for i, n in enumerate(C_NAMES)}

Y_NAMES = ("theta_A", "u_c", "fine", "sat", "d_hat", "T_do", "u_d", "u_b")
"""Rows of the per-step output: rad, V, weight, flag, N m, N m, V, V."""
YI = {n: i for i, n in enumerate(Y_NAMES)}

MAT_NAMES = ("Ad", "Bu", "Bw", "Cy", "AK", "BK", "CK", "DK", "CKpinv", "Agd", "Bgd", "K1")
"""Matrix inputs of the compiled loop: the plant (Ad, Bu, Bw and the measurement map Cy),
the state-space feedback (AK, BK, CK, DK, CKpinv) and the LQR-DOB (Agd, Bgd, K1)."""

N_PLANT = 7
"""States of the modelled plant (:mod:`lct_opt.model.plant`)."""


def _plant_cy() -> np.ndarray:
    cy = np.zeros((3, N_PLANT))
    cy[0, 5] = 1.0  # theta_A = theta_2
    cy[1, 6] = 1.0  # omega_A = omega_2
    cy[2, 2] = 1.0  # theta_m
    cy.setflags(write=False)
    return cy


PLANT_CY = _plant_cy()
"""Measurement map of the 7-state plant, (3, 7): state to [theta_A (rad), omega_A (rad/s),
theta_m (rad)]."""


@dataclass(frozen=True)
class Sampling:
    """How the controller sees the plant: its rate and its sensors.

    Attributes
    ----------
    every : int
        Controller period in plant steps (1: the controller runs at the plant step). The
        command is held between controller updates.
    delay : int
        Measurement delay, whole controller periods.
    bits_A : int
        Antenna azimuth encoder resolution, bits per revolution (0: ideal).
    bits_m : int
        Motor encoder resolution, bits per motor revolution (0: ideal).
    diff_velocity : bool
        Antenna rate from differenced (quantised) encoder angles over one controller period,
        instead of the ideal rate.
    """

    every: int = 1
    delay: int = 0
    bits_A: int = 0
    bits_m: int = 0
    diff_velocity: bool = False

    def __post_init__(self) -> None:
        if self.every < 1 or self.delay < 0 or self.bits_A < 0 or self.bits_m < 0:
            raise ValueError("need every >= 1, delay >= 0 and encoder bits >= 0")
        from lct_opt.io.limits import check_delay

        check_delay(self.delay, "sampling.delay")

    @property
    def ideal(self) -> bool:
        return self == Sampling()

    @classmethod
    def at_rate(
        cls,
        rate_hz: float | None,
        dt: float,
        delay: int = 0,
        bits_A: int = 0,
        bits_m: int = 0,
        diff_velocity: bool = False,
    ) -> Sampling:
        """Sampling for a controller rate in Hz on a plant step ``dt`` (s).

        Raises
        ------
        ValueError
            When the controller period is not a whole number of plant steps.
        """
        every = 1
        if rate_hz is not None:
            if rate_hz <= 0:
                raise ValueError(f"controller rate must be > 0 Hz, got {rate_hz}")
            ratio = 1.0 / (rate_hz * dt)
            every = int(round(ratio))
            if every < 1 or abs(ratio - every) > 1e-9 * ratio:
                raise ValueError(
                    f"a {rate_hz:g} Hz controller period is not a whole number of "
                    f"{dt * 1e3:g} ms plant steps; choose a rate that divides {1 / dt:g} Hz"
                )
        return cls(every, delay, bits_A, bits_m, diff_velocity)

    @property
    def n_hold(self) -> int:
        """Held outputs between controller updates (command and the logged signals)."""
        return len(Y_NAMES) - 1 if self.every > 1 else 0

    @property
    def n_extra(self) -> int:
        """States the sampling adds: held outputs, delay line, previous encoder angle."""
        return self.n_hold + 3 * self.delay + int(self.diff_velocity)

    @property
    def key(self) -> str:
        return (
            ""
            if self.ideal
            else (
                f"_s{self.every}d{self.delay}a{self.bits_A}m{self.bits_m}v{int(self.diff_velocity)}"
            )
        )


@dataclass(frozen=True)
class LoopStructure:
    """What is in the loop; fixes the compiled code (not the numbers).

    Attributes
    ----------
    feedback : str
        ``"p"`` or ``"ss"`` (a discrete state-space controller such as H-inf).
    nk : int
        Order of the state-space feedback (1 for a dummy when ``feedback == "p"``).
    feedforward : bool
        TD-DOB + LQR-DOB present.
    csp : bool
        Switching policy present (P alone has none).
    sampling : Sampling
        Controller rate and sensors (ideal by default).
    n_plant : int
        States of the simulated (true) plant, 1; 7 for the modelled plant, more for a true
        plant with unmodelled dynamics (the controller only sees ``Cy x``, see
        :class:`DiscretePlant`).
    """

    feedback: str
    nk: int
    feedforward: bool
    csp: bool
    sampling: Sampling = Sampling()
    n_plant: int = N_PLANT

    def __post_init__(self) -> None:
        if self.n_plant < 1:
            raise ValueError(f"n_plant must be >= 1 plant state, got {self.n_plant}")

    @property
    def n_ctrl(self) -> int:
        """Controller state length [xK(nk), z, T_do, xg(3), mode]."""
        return self.nk + 6

    @property
    def n_state(self) -> int:
        """Length of the stacked state [x(n_plant), controller state, sampling states]."""
        return self.n_plant + self.n_ctrl + self.sampling.n_extra

    def active_states(self, sampling: bool = False) -> list[int]:
        """Indices of the dynamic states this structure uses (the mode flag excluded).

        With ``sampling``, the sampling states (held command, delay line, previous encoder
        angle) are included, as they are in the loop over one controller period.
        """
        n_p = self.n_plant
        idx = list(range(n_p))
        if self.feedback == "ss":
            idx += list(range(n_p, n_p + self.nk))
        if self.feedforward:
            idx += list(range(n_p + self.nk, n_p + self.nk + 5))
        if sampling:
            idx += list(range(n_p + self.n_ctrl, self.n_state))
        return idx

    @property
    def key(self) -> str:
        """Identifies the compiled code (the 7-state plant adds nothing, keeping old keys)."""
        return (
            f"fb{self.feedback}{self.nk}_ff{int(self.feedforward)}_csp{int(self.csp)}"
            + self.sampling.key
            + ("" if self.n_plant == N_PLANT else f"_np{self.n_plant}")
        )

    def with_sampling(self, sampling: Sampling) -> LoopStructure:
        from dataclasses import replace

        return replace(self, sampling=sampling)

    def with_plant_states(self, n_plant: int) -> LoopStructure:
        """The same loop around a true plant with ``n_plant`` states."""
        from dataclasses import replace

        return replace(self, n_plant=int(n_plant))

    @classmethod
    def for_controller(
        cls, name: str, nk: int = 1, sampling: Sampling | None = None, n_plant: int = N_PLANT
    ) -> LoopStructure:
        try:
            ctrl = Controller(name)
        except ValueError:
            raise ValueError(
                f"unknown controller {name!r}; use one of {', '.join(CONTROLLER_NAMES)}"
            ) from None
        fb = "ss" if ctrl.uses_hinf else "p"
        return cls(
            fb,
            nk if fb == "ss" else 1,
            ctrl.feedforward,
            ctrl.switching,
            sampling or Sampling(),
            n_plant,
        )


MEAS_NAMES = ("theta_A", "omega_A", "theta_m")
"""Measurements the controller uses: antenna angle (rad) and rate (rad/s), motor angle (rad)."""
