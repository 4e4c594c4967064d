"""The analysis results set: exact against simulated RMS, margins, error bands and robustness,
on disk.

Owns which analyses make up ``lct-opt analyze report``. Rendering is in lct_opt.report.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.parallel.executors import ExecutorOptions
from lct_opt.tuning.sources import load_gain_sources

# ------------------------------------------------------------------------------ results


def write_analysis_results(
    out_dir: str | Path,
    model,
    *,
    seeds: int = 64,
    gains: Sequence[str | Path] = (),
    spec: str | Path | None = None,
    n_samples: int | None = None,
    executor: ExecutorOptions | None = None,
    hinf: str | Path | None = None,
    force: bool = False,
) -> list[Path]:
    """Produce the analysis results under ``out_dir``.

    (a) ``stationary/``: exact stationary RMS (linear and v^2 torque) against the simulator
    (``gust_scaling = "expected"``, seeds ``0..seeds-1``) for the four default controllers on
    the nine scenarios, as CSV and Markdown with the Monte Carlo standard errors and z-values;
    (b) ``frequency/``: the Bode figure of S, T and T_d -> e and the margins table;
    (c) ``robust/``: the plant Monte Carlo of each given gain set and of the defaults
    (Markdown, CSV, box plots);
    (d) ``bands/``: the error variance by frequency band at v15-a6, without and with the
    admittance, for P and H-inf with the default gains and the LQR-DOB controllers with the
    given gain sets (:func:`lct_opt.studies.bands.band_sources`).

    Parameters
    ----------
    out_dir : str or Path
    model : lct_opt.model.params.ModelData
    seeds : int
        Wind seeds per cell of (a).
    gains : sequence of path
        Gain sets compared against the defaults in (c) and (d) (TOML or JSON).
    spec : path, optional
        Robustness spec; ``tuning/robust.toml`` by default.
    n_samples : int, optional
        Overrides the spec's plant count.
    executor : ExecutorOptions, optional
        Serial by default.
    hinf : path, optional
        H-inf controller for TOML gain sets.
    force : bool
        Accept JSON gain sets tuned on another model.

    Returns
    -------
    list of Path
    """
    from lct_opt.analysis.frequency import analyze_controller
    from lct_opt.analysis.robust import run_robust
    from lct_opt.analysis.robust_spec import load_robust_spec
    from lct_opt.analysis.validation import compare_grid
    from lct_opt.io.atomic import atomic_write_json, atomic_write_text
    from lct_opt.model.scenario import list_scenarios, load_scenario
    from lct_opt.report.frequency import write_frequency_report
    from lct_opt.report.robust import write_robust_report
    from lct_opt.report.stationary import comparison_tables
    from lct_opt.studies.bands import write_band_study

    out = Path(out_dir)
    opts = executor or ExecutorOptions(kind="serial")
    defaults = load_gain_sources(model, None, None, hinf)
    files: list[Path] = []

    cells = compare_grid(
        [s.setup for s in defaults],
        model,
        [load_scenario(n) for n in list_scenarios()],
        list(range(seeds)),
        labels=[s.setup.name for s in defaults],
        executor=opts,
    )
    csv_text, md = comparison_tables(cells)
    intro = (
        "# Exact stationary RMS against the simulator\n\n"
        f'Default gains; simulated with gust_scaling = "expected", seeds 0..{seeds - 1}, '
        "window as in each scenario. *exact*: bias and std of the linear fine-tracking loop "
        "with the torque linearised about the mean wind; *(v^2)*: with the dv^2 term kept "
        "(exact while v > 0). Simulated RMS = sqrt(mean over seeds of the window mean "
        "square) +- its delta-method standard error; z = (simulated - exact mean square) / "
        "its standard error. *tau slowest*: slowest closed-loop time constant; *tau "
        "ringing*: that of the slowest oscillatory mode (the 13 Hz reflector mode in closed "
        "loop), which the switch to fine tracking excites. *settled*: the window starts at "
        "least 5 ringing time constants after fine tracking starts; otherwise the 20 s run "
        "is still ringing in its window and the exact figure is the long-run limit, not the "
        "window's value. The H-inf loops' slowest mode, the integrator shifted to -1e-3 "
        "rad/s (1000 s), carries almost none of the error: with an 80 s run scored from "
        "40 s H-inf+LQR-DOB agrees with the exact figure "
        "(tests/test_stationary.py::test_hinf_dob_agrees_once_its_13hz_mode_has_settled).\n\n"
    )
    files.append(atomic_write_text(out / "stationary" / "exact_vs_simulated.csv", csv_text))
    files.append(atomic_write_text(out / "stationary" / "exact_vs_simulated.md", intro + md))

    analyses = [analyze_controller(s.setup, model, label=s.setup.name) for s in defaults]
    files += write_frequency_report(analyses, out / "frequency")
    files.append(
        atomic_write_json(out / "frequency" / "margins.json", [a.summary() for a in analyses])
    )

    files += write_band_study(out / "bands", model, load_scenario("v15-a6"), gains, hinf, force)[1]

    rspec = load_robust_spec(spec)
    sources = (
        list(defaults)
        if rspec.controllers == tuple(CONTROLLER_NAMES)
        else [s for s in defaults if s.setup.name in rspec.controllers]
    )
    for g in gains:
        ctrls = None if str(g).endswith(".json") else rspec.controllers
        sources += load_gain_sources(model, g, ctrls, hinf, force)
    results = [
        run_robust(s.setup, model, rspec, label=s.label, n_samples=n_samples, executor=opts)
        for s in sources
    ]
    files += write_robust_report(results, out / "robust")
    files.append(atomic_write_json(out / "robust" / "robust.json", [r.to_dict() for r in results]))
    return files
