"""Wind scenarios: the typed scenario and its TOML loader; no simulation, no wind numerics."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

from lct_opt.io import resources
from lct_opt.io.safetext import check_name
from lct_opt.io.toml import Fields, load_toml

GUST_SCALINGS = ("realization", "expected")

MAX_WIND_SPEED = 100.0
"""Largest accepted mean speed and gust amplitude, m/s: beyond any wind a telescope is
operated in (and near the strongest gusts ever measured); a larger value is a unit slip."""

DT_RANGE = (1e-6, 0.1)
"""Accepted simulation steps, s."""

MAX_HORIZON = 86400.0
"""Longest accepted horizon, s (a day); the memory limit may refuse a shorter one."""

MAX_STEP_DEG = 360.0
"""Largest accepted |azimuth step|, deg."""

MAX_SEED = 2**63 - 1
"""Largest accepted base seed."""


@dataclass(frozen=True)
class Scenario:
    """One wind case of the experiment (seed §4.1).

    Attributes
    ----------
    name : str
        Identifier, e.g. ``"v15-a6"``.
    mean_speed : float
        Mean wind speed vbar, m/s.
    gust_amplitude : float
        Gust amplitude (max dv - min dv)/2 over the horizon (seed Eq. 35), m/s.
    seed : int
        Base seed of the gust realisations; run seeds are combined with it.
    horizon : float
        Simulated time, s.
    step_deg : float
        Azimuth step target, deg.
    window : tuple of float
        Scoring window [t0, t1], s.
    dt : float
        Simulation step, s.
    gust_scaling : str
        ``"realization"``: each realisation scaled so Eq. 35 holds exactly (the paper);
        ``"expected"``: scaled by the expected amplitude (a stationary-variance option).
    """

    name: str
    mean_speed: float
    gust_amplitude: float
    seed: int
    horizon: float = 20.0
    step_deg: float = 10.0
    window: tuple[float, float] = (10.0, 20.0)
    dt: float = 1e-3
    gust_scaling: str = "realization"

    def __post_init__(self) -> None:
        values = (self.mean_speed, self.gust_amplitude, self.horizon, self.step_deg, self.dt)
        if not all(math.isfinite(v) for v in (*values, *self.window)):
            raise ValueError("every number of a scenario must be finite")
        if not (
            0 <= self.mean_speed <= MAX_WIND_SPEED and 0 <= self.gust_amplitude <= MAX_WIND_SPEED
        ):
            raise ValueError(
                f"mean_speed and gust_amplitude must be in [0, {MAX_WIND_SPEED:g}] m/s"
            )
        if self.dt <= 0 or self.horizon <= self.dt:
            raise ValueError("need 0 < dt < horizon (s)")
        t0, t1 = self.window
        if not 0 <= t0 < t1 <= self.horizon + 1e-12:
            raise ValueError("window must satisfy 0 <= t0 < t1 <= horizon (s)")
        if self.gust_scaling not in GUST_SCALINGS:
            raise ValueError(f"gust_scaling must be one of {GUST_SCALINGS}")

    @property
    def n_steps(self) -> int:
        """Number of simulation steps, horizon/dt rounded."""
        return int(round(self.horizon / self.dt))

    @property
    def hash(self) -> str:
        """SHA-256 of the scenario's values (provenance, cache keys)."""
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()

    def with_wind(
        self, mean_speed: float, gust_amplitude: float, name: str | None = None
    ) -> Scenario:
        """Copy with another wind (sweeps)."""
        from dataclasses import replace

        return replace(
            self,
            mean_speed=mean_speed,
            gust_amplitude=gust_amplitude,
            name=name or f"v{mean_speed:g}-a{gust_amplitude:g}",
        )

    def with_horizon(self, horizon: float) -> Scenario:
        """Copy simulated over ``horizon`` s (``lct-opt wind --duration``); Eq. 35 then holds
        over that horizon. The scoring window is kept when it fits, else it becomes the
        last half of the horizon.

        Raises
        ------
        ValueError
            Unless ``dt < horizon`` (s).
        """
        from dataclasses import replace

        if not horizon > self.dt:
            raise ValueError(f"the horizon must be longer than dt = {self.dt} s")
        window = self.window if self.window[1] <= horizon else (0.5 * horizon, horizon)
        return replace(self, horizon=float(horizon), window=window)


def load_scenario(ref: str | Path) -> Scenario:
    """Load a scenario by file path, or by the name of a shipped scenario.

    Parameters
    ----------
    ref : str or Path
        ``"v15-a6"`` or a path to a TOML file.

    Raises
    ------
    ConfigError
        Naming the file and the field, for any malformed entry.
    """
    p = resources.resolve(ref, "scenario", "scenario")
    root = Fields(load_toml(p), p)
    name = check_name(root.string("name", default=p.stem), p, "name")
    wind = root.table("wind")
    vbar = _within(wind, "mean_speed", 0.0, MAX_WIND_SPEED, "m/s")
    amp = _within(wind, "gust_amplitude", 0.0, MAX_WIND_SPEED, "m/s")
    seed = wind.integer("seed")
    if seed > MAX_SEED:
        raise wind.error("seed", f"{seed} is above {MAX_SEED}", "give a smaller seed")
    scaling = wind.string("gust_scaling", default="realization", choices=GUST_SCALINGS)
    wind.reject_unknown()
    sim = root.table("simulation")
    dt = _within(sim, "dt", *DT_RANGE, "s", default=1e-3)
    horizon = _within(sim, "horizon", 1e-6, MAX_HORIZON, "s", default=20.0)
    if horizon <= dt:
        raise sim.error("horizon", f"{horizon} s is not longer than dt = {dt} s", "lengthen it")
    step = _within(sim, "step_deg", -MAX_STEP_DEG, MAX_STEP_DEG, "deg", default=10.0)
    sim.reject_unknown()
    score = root.table("score")
    t0 = score.number("window_start", default=10.0, nonneg=True, unit="s")
    t1 = score.number("window_end", default=horizon, positive=True, unit="s")
    if t1 <= t0:
        raise score.error(
            "window_end",
            f"{t1} s is not after window_start = {t0} s",
            "make window_start < window_end",
        )
    if t1 > horizon + 1e-12:
        raise score.error(
            "window_end",
            f"{t1} s is beyond the horizon {horizon} s",
            "shorten the window or lengthen simulation.horizon",
        )
    score.reject_unknown()
    root.reject_unknown()
    return Scenario(name, vbar, amp, seed, horizon, step, (t0, t1), dt, scaling)


def _within(
    tab: Fields, key: str, lo: float, hi: float, unit: str, default: float | None = None
) -> float:
    """A number of ``tab`` inside [lo, hi] (its unit ``unit``), else a ConfigError."""
    v = tab.number(key, default, unit=unit, positive=lo > 0)
    if v < lo:
        raise tab.error(key, f"must be >= {lo:g} {unit}, got {v:g}", f"give a value >= {lo:g}")
    if v > hi:
        raise tab.error(
            key,
            f"must be <= {hi:g} {unit}, got {v:g} (a unit or exponent slip?)",
            f"give a value in [{lo:g}, {hi:g}] {unit}",
        )
    return v


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios, sorted by wind."""
    return sorted(
        resources.shipped_names("scenario"),
        key=lambda s: tuple(float(x[1:]) for x in s.split("-")) if s.startswith("v") else (1e9, 0),
    )
