"""RMS against controller rate and encoder resolution for gain sets: the embedded study.

Owns the rate x resolution x rate-measurement grid. Each cell is a sampled-data simulation
(lct_opt.loop.structure.Sampling) of a gain set on its scenario. The antenna rate is either
the ideal (instantaneous) rate or differenced from the (quantised) encoder angle over one
controller period, so quantisation and the differenced rate are varied apart. A cell whose
linear fine-tracking loop is unstable at its rate is reported as such without simulating;
a diverging cell is reported as such, never as a number. Must not format.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lct_opt.loop.runs import simulate
from lct_opt.loop.setup import setup_controller
from lct_opt.loop.simulator import SimOptions, linear_jacobian
from lct_opt.loop.structure import Sampling
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import load_scenario
from lct_opt.tuning.gainfile import load_gainset

RATES_HZ = (1000.0, 500.0, 250.0, 200.0)
"""Controller rates, Hz (divisors of the 1 kHz plant step)."""
BITS = (0, 24, 22, 20, 18)
"""Encoder resolutions, bits per revolution, antenna and motor alike (0: ideal)."""
RATE_MEASUREMENTS = (False, True)
"""Antenna-rate measurements: the ideal rate (False) and the differenced encoder angle (True)."""

CHATTER_FINE_FRACTION = 0.99
"""A stable cell whose runs spend less than this fraction of the scoring window in fine
tracking is switching back and forth between the CSP modes (a limit cycle of the switch)."""


@dataclass(frozen=True)
class EmbeddedCell:
    """One gain set at one rate, resolution and antenna-rate measurement.

    Attributes
    ----------
    gain_set, scenario, controller : str
    rate_hz : float
    bits : int
        Encoder bits per revolution (0: ideal angles).
    diff_velocity : bool
        Antenna rate differenced from the encoder angle (else the ideal rate).
    rms_arcsec : float
        Mean RMS over the seeds, arcsec (NaN when unstable or diverged).
    status : str
        ``"ok"`` or why not (``unstable: ...``).
    seeds : tuple of int
        The wind seeds: held-out seeds of the gain set, never its training seeds.
    loop_spectral_radius : float
        Of the linear fine-tracking loop over one controller period (switch held,
        saturation off, encoders ideal), 1; >= 1 is unstable.
    loop_mode_hz : float
        Frequency of the eigenvalue that sets it, Hz (the mode that goes unstable first).
    fine_fraction : float
        Mean over the runs of the fraction of the scoring window spent in fine tracking, 1
        (NaN when not simulated).
    sat_fraction : float
        Mean over the runs of the fraction of the window with the command saturated, 1.
    """

    gain_set: str
    scenario: str
    controller: str
    rate_hz: float
    bits: int
    diff_velocity: bool
    rms_arcsec: float
    status: str
    seeds: tuple[int, ...] = ()
    loop_spectral_radius: float = math.nan
    loop_mode_hz: float = math.nan
    fine_fraction: float = math.nan
    sat_fraction: float = math.nan

    @property
    def chatters(self) -> bool:
        """A finite RMS, but the switch keeps leaving fine tracking in the window."""
        return self.status == "ok" and self.fine_fraction < CHATTER_FINE_FRACTION


def _cell(gs, name: str, sc, model: ModelData, seeds, rate: float, b: int, diff: bool):
    smp = Sampling.at_rate(rate, sc.dt, 0, b, b, diff)
    setup = setup_controller(gs.controller, gs.gains, gs.hinf, smp, model=model)
    rho, mode_hz = _dominant_mode(setup, model, sc)
    common = (name, sc.name, gs.controller, rate, b, diff)
    if rho >= 1.0:
        status = f"unstable: linear loop spectral radius {rho:.6g} >= 1 ({mode_hz:.3g} Hz mode)"
        return EmbeddedCell(*common, math.nan, status, tuple(seeds), rho, mode_hz)
    res = simulate(setup, sc, model, seeds, options=SimOptions(keep_traces=True))
    w = (res.t >= sc.window[0]) & (res.t < sc.window[1])
    fine = float(np.mean(res.fine[:, w])) if w.any() else math.nan
    sat = float(np.mean([s.sat_fraction for s in res.scores]))
    if any(s.diverged for s in res.scores):
        first = next(s for s in res.scores if s.diverged)
        rms, status = math.nan, f"unstable: {first.reason}"
    else:
        rms, status = float(np.mean([s.rms_arcsec for s in res.scores])), "ok"
    return EmbeddedCell(*common, rms, status, tuple(seeds), rho, mode_hz, fine, sat)


def _dominant_mode(setup, model: ModelData, sc) -> tuple[float, float]:
    """Spectral radius of the linear fine-tracking loop over one controller period (1) and
    the frequency of the eigenvalue that sets it (Hz)."""
    st = setup.structure
    A = linear_jacobian(st, setup.inputs(model, sc), sc.dt)
    idx = st.active_states(sampling=True)
    ev = np.linalg.eigvals(A[np.ix_(idx, idx)])
    k = int(np.argmax(np.abs(ev)))
    dt_c = sc.dt * st.sampling.every
    return float(np.abs(ev[k])), float(abs(np.angle(ev[k])) / (2.0 * math.pi * dt_c))


def embedded_grid(
    gainset_paths: list[Path],
    model: ModelData,
    n_seeds: int,
    rates: tuple[float, ...] = RATES_HZ,
    bits: tuple[int, ...] = BITS,
    rate_measurements: tuple[bool, ...] = RATE_MEASUREMENTS,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[EmbeddedCell]:
    """Simulate every gain set at every rate, resolution and antenna-rate measurement.

    Parameters
    ----------
    gainset_paths : list of Path
        Tuned JSON gain sets, each simulated on its own (first) scenario.
    model : ModelData
    n_seeds : int
        The first ``n_seeds`` held-out seeds of each gain set.
    rates : tuple of float
        Controller rates, Hz.
    bits : tuple of int
        Encoder resolutions, bits per revolution (0: ideal angles).
    rate_measurements : tuple of bool
        False: the ideal antenna rate; True: differenced from the encoder angle.
    progress : callable, optional
        ``progress(gain_set, done, total)`` at the start and after each cell of a gain set.

    Returns
    -------
    list of EmbeddedCell
        Gain-set, rate, rate-measurement and resolution major, in the order given.
    """
    out = []
    for path in gainset_paths:
        gs = load_gainset(path, model)
        sc = load_scenario(gs.scenarios[0])
        seeds = list(gs.heldout_seeds[:n_seeds])
        name = Path(path).stem
        grid = [(r, d, b) for r in rates for d in rate_measurements for b in bits]
        if progress is not None:
            progress(name, 0, len(grid))
        for k, (rate, diff, b) in enumerate(grid):
            out.append(_cell(gs, name, sc, model, seeds, rate, b, diff))
            if progress is not None:
                progress(name, k + 1, len(grid))
    return out


def load_embedded(path: str | Path) -> list[EmbeddedCell]:
    """The cells of a saved ``rate_resolution.json`` (as ``lct-opt embedded`` writes it).

    Fields the file lacks (it may predate them) take their defaults; nulls are NaN.
    """
    import json

    doc = json.loads(Path(path).read_text())
    names = EmbeddedCell.__dataclass_fields__
    cells = []
    for row in doc.get("cells", []):
        kw = {k: v for k, v in row.items() if k in names}
        for k in ("rms_arcsec", "loop_spectral_radius", "loop_mode_hz", "fine_fraction"):
            if kw.get(k) is None:
                kw[k] = math.nan
        if kw.get("sat_fraction") is None:
            kw["sat_fraction"] = math.nan
        kw["seeds"] = tuple(kw.get("seeds", ()))
        cells.append(EmbeddedCell(**kw))
    return cells
