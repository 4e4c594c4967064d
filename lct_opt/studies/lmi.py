"""The LMI routes' results set: the gamma cost of pole regions, and H2/H-inf under wind.

Owns :func:`region_costs`, :func:`wind_comparison` and :func:`run_lmi_tables` (the set
``lct-opt synth --tables`` computes; :mod:`lct_opt.report.lmi` writes it). Every number comes from
:func:`lct_opt.synth.synthesize`, :func:`lct_opt.analysis.stationary.stationary_rms` and
:func:`lct_opt.analysis.robust.run_robust`; must not compute a figure of its own, plot or
write.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lct_opt.model.params import ModelData
from lct_opt.synth import HinfResult, HinfWeights, SynthesisOptions

REGION_CASES: tuple[tuple[str, str, str], ...] = (
    ("riccati", "", ""),
    ("lmi", "", ""),
    ("lmi", "alpha=0.5", ""),
    ("lmi", "radius=2000", ""),
    ("lmi", "alpha=0.5,radius=2000", ""),
    ("lmi", "sector=89", ""),
    ("lmi", "", "2000@300"),
)
"""(method, pole region, gain bound) of the region-cost table."""


@dataclass(frozen=True)
class RegionRow:
    """One design of the region-cost table.

    Attributes
    ----------
    method, region, gain_bound : str
        The request (empty: none).
    gamma : float
        The design's certified level (on the design weights), 1.
    hinf_norm : float
        Recomputed mixed-sensitivity norm on the paper's weights and the true plant, 1.
    cost : float
        hinf_norm over the LMI route's unconstrained norm, minus 1.
    slowest_re : float
        Largest real part of the loop poles (true plant with the controller), rad/s.
    fastest : float
        Largest |pole| of the loop, rad/s.
    max_angle_deg : float
        Largest angle of a loop pole from the negative real axis, deg.
    stable_true_plant : bool
    order : int
    """

    method: str
    region: str
    gain_bound: str
    gamma: float
    hinf_norm: float
    cost: float
    slowest_re: float
    fastest: float
    max_angle_deg: float
    stable_true_plant: bool
    order: int


@dataclass(frozen=True)
class WindRow:
    """One controller of the wind comparison.

    Attributes
    ----------
    controller : str
        ``P``, ``paper H-inf`` (Riccati), ``LMI H-inf`` or ``H2/H-inf``.
    structure : str
        ``alone`` or ``DOB-CPC`` (with the LQR-DOB feedforward and the switching).
    rms, std, bias : float
        Exact stationary RMS, standard deviation and mean of the pointing error, arcsec.
    stable_fraction : float
        Plants of the robustness Monte Carlo whose loop is stable with a finite stationary
        RMS, 1.
    median, p90 : float
        Of the Monte Carlo's stationary RMS, arcsec.
    """

    controller: str
    structure: str
    rms: float
    std: float
    bias: float
    stable_fraction: float
    median: float
    p90: float


def _angle(p: np.ndarray) -> float:
    return float(np.degrees(np.max(np.arctan2(np.abs(p.imag), -p.real))))


def region_costs(
    model, cases: Sequence[tuple[str, str, str]] = REGION_CASES
) -> tuple[list[RegionRow], dict[str, Any], dict[str, float]]:
    """Synthesise each case; return its row, its result (by label) and its wall time (s)."""
    from lct_opt.synth import GainBound, PoleRegion, SynthesisOptions, synthesize

    rows, results, walls = [], {}, {}
    base = math.nan
    for method, region, gain in cases:
        opts = SynthesisOptions(
            region=PoleRegion.parse(region) if region else PoleRegion(),
            gain_bound=GainBound.parse(gain) if gain else None,
        )
        t0 = time.perf_counter()
        res = synthesize(method, options=opts, model=model)
        label = "/".join(x for x in (method, region, gain) if x)
        walls[label] = time.perf_counter() - t0
        results[label] = res
        if method == "lmi" and not region and not gain:
            base = res.hinf_norm
        p = res.loop_poles
        rows.append(
            RegionRow(
                method,
                region,
                gain,
                res.gamma,
                res.hinf_norm,
                math.nan,
                float(p.real.max()),
                float(np.abs(p).max()),
                _angle(p),
                res.stable_true_plant,
                res.order,
            )
        )
    rows = [dataclasses.replace(r, cost=r.hinf_norm / base - 1.0) for r in rows]
    return rows, results, walls


def _wind_row(label: str, structure: str, setup, model, scenario, spec, n_samples) -> WindRow:
    from lct_opt.analysis.robust import run_robust
    from lct_opt.analysis.stationary import stationary_rms

    st = stationary_rms(setup, model, scenario)
    mc = run_robust(setup, model, spec, label=label, n_samples=n_samples).stats("stationary")
    return WindRow(
        label,
        structure,
        st.rms_arcsec,
        st.std_arcsec,
        st.bias_arcsec,
        mc.stable_fraction,
        mc.median,
        mc.p90,
    )


def wind_comparison(
    model,
    controllers: dict[str, Any],
    scenario: str = "v15-a6",
    n_samples: int | None = None,
    simulate: bool = False,
) -> list[WindRow]:
    """Stationary RMS and Monte Carlo stability of P and each H-inf controller, alone and
    inside DOB-CPC, with the shipped gains.

    Parameters
    ----------
    model : ModelData
    controllers : dict
        Label -> StateSpaceController for the H-inf feedback (the paper's H-inf among them).
    scenario : str
        The wind case of the stationary RMS; the Monte Carlo scores the spec's scenarios.
    n_samples : int, optional
        Plants of the Monte Carlo (the shipped spec's count by default).
    simulate : bool
        Also run the compiled simulator in the Monte Carlo (slow; the stable fraction is the
        stationary one either way).
    """
    from lct_opt.analysis.robust_spec import load_robust_spec
    from lct_opt.loop.setup import setup_controller
    from lct_opt.model.scenario import load_scenario

    sc = load_scenario(scenario)
    spec = dataclasses.replace(load_robust_spec(), simulate=simulate)
    rows = []
    for structure, p_name, h_name in (
        ("alone", "p", "hinf"),
        ("DOB-CPC", "p+lqrdob", "hinf+lqrdob"),
    ):
        rows.append(
            _wind_row(
                "P", structure, setup_controller(p_name, model=model), model, sc, spec, n_samples
            )
        )
        for label, K in controllers.items():
            setup = setup_controller(h_name, hinf=K, model=model)
            rows.append(_wind_row(label, structure, setup, model, sc, spec, n_samples))
    return rows


# --------------------------------------------------------------------------- the set


@dataclass(frozen=True, eq=False)
class LmiTables:
    """What ``lct-opt synth --tables`` computes.

    Attributes
    ----------
    regions : list of RegionRow
        The gamma cost of each pole region and of the gain bound.
    wind : list of WindRow
        Stationary RMS (and plant Monte Carlo) of the H-inf controllers under ``scenario``.
    scenario : str
    lmi, h2hinf, riccati : HinfResult
        The unconstrained LMI design, the mixed H2/H-inf one and the Riccati reference.
    walls : dict
        Wall times, s (run-dependent: for the run file only).
    """

    regions: list
    wind: list
    scenario: str
    lmi: Any
    h2hinf: Any
    riccati: Any
    walls: dict[str, float]

    def summary(self) -> dict[str, Any]:
        """The JSON summary of the set (no wall times)."""
        h2 = self.h2hinf
        return {
            "h2hinf": {
                "h2_norm": h2.h2_norm,
                "h2_norm_continuous": h2.h2_norm_continuous,
                "h2_bound": h2.h2_bound,
                "hinf_norm": h2.hinf_norm,
                "gamma_max": h2.gamma_max,
                "stable_true_plant": h2.stable_true_plant,
                "scenario": self.scenario,
            },
            "riccati_gamma_opt": self.riccati.gamma_opt,
            "lmi_gamma": self.lmi.gamma,
            "lmi_gamma_ratio": self.lmi.gamma / self.riccati.gamma_opt,
            "regions": [dataclasses.asdict(r) for r in self.regions],
            "wind": [dataclasses.asdict(r) for r in self.wind],
        }


def h2hinf_design(
    options: SynthesisOptions | None = None,
    model: ModelData | None = None,
    weights: HinfWeights | str | Path | None = None,
) -> HinfResult:
    """:func:`lct_opt.synth.synthesize` ``("h2hinf")`` with ``h2_norm`` recomputed.

    ``h2_norm`` is the stationary standard deviation of the pointing error, arcsec, of the
    H-inf loop sampled at the scenario's step (Tustin controller, torque held over the step)
    under the scenario's wind (:func:`lct_opt.analysis.stationary.stationary_rms`): the
    figure the simulations see, beside the SDP's continuous bound ``h2_bound`` and the
    continuous norm ``h2_norm_continuous``.
    """
    from lct_opt.analysis.stationary import stationary_rms
    from lct_opt.loop.setup import setup_controller
    from lct_opt.model.params import load_model
    from lct_opt.model.scenario import load_scenario
    from lct_opt.synth import synthesize

    opts = SynthesisOptions() if options is None else options
    m = load_model() if model is None else model
    res = synthesize("h2hinf", weights, opts, model=m)
    setup = setup_controller("hinf", hinf=res.controller, model=m)
    st = stationary_rms(setup, m, load_scenario(opts.scenario))
    return dataclasses.replace(res, h2_norm=float(st.std_linear_arcsec))


def run_lmi_tables(
    model=None,
    scenario: str = "v15-a6",
    n_samples: int | None = None,
    simulate: bool = False,
) -> LmiTables:
    """Design every region and the mixed H2/H-inf controller, and compare them under wind."""
    from lct_opt.loop.setup import default_hinf
    from lct_opt.model.params import load_model
    from lct_opt.synth import SynthesisOptions

    m = load_model() if model is None else model
    rows, results, walls = region_costs(m)
    t0 = time.perf_counter()
    h2 = h2hinf_design(SynthesisOptions(scenario=scenario), m)
    walls["h2hinf"] = time.perf_counter() - t0
    lmi = results["lmi"]
    ctrls = {"paper H-inf": default_hinf(m), "LMI H-inf": lmi.controller, "H2/H-inf": h2.controller}
    t0 = time.perf_counter()
    wind = wind_comparison(m, ctrls, scenario, n_samples, simulate)
    walls["wind_table"] = time.perf_counter() - t0
    return LmiTables(rows, wind, scenario, lmi, h2, results["riccati"], walls)
