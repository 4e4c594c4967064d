"""The analysis results set on disk: stationary, frequency and robustness reports.

Owns the layout of ``lct-opt analyze report``'s folder (``stationary/``, ``frequency/``,
``bands/``, ``robust/``) and writes an :class:`~lct_opt.studies.analysis.AnalysisSet` into
it. Must not compute.
"""

from __future__ import annotations

from pathlib import Path

from lct_opt.io.atomic import atomic_write_json, atomic_write_text
from lct_opt.io.runfile import write_run_file
from lct_opt.report.bands import write_bands_report
from lct_opt.report.frequency import write_frequency_report
from lct_opt.report.robust import write_robust_report
from lct_opt.report.stationary import comparison_tables, plot_exact_vs_simulated
from lct_opt.studies.analysis import AnalysisSet


def stationary_intro(seeds: tuple[int, ...]) -> str:
    """The Markdown introduction of the exact-against-simulated table."""
    return (
        "# Exact stationary RMS against the simulator\n\n"
        f'Default gains; simulated with gust_scaling = "expected", seeds {seeds[0]}..'
        f"{seeds[-1]}. *exact*: the stationary RMS of the linear fine-tracking loop with the "
        "torque linearised about the mean wind; *(v^2)*: with the dv^2 term kept (exact while "
        "v > 0). *simulated*: sqrt(mean over seeds of the window mean square) +- its "
        "delta-method standard error; z = (simulated - exact mean square) / its standard "
        "error. The simulation includes the slew, the switch to fine tracking, saturation and "
        "the torque k_T v|v|, so it is scored where the run has settled: the window starts "
        "at least 5 ringing time constants (the 13 Hz reflector mode in closed loop, which "
        "the switch excites) after the last run's switch. Where the scenario's own window "
        "starts too early (the H-inf loops), the run is made longer and a window of the same "
        "length is scored later (*window*); its gust amplitude is rescaled so the gust "
        "standard deviation, and the exact figure, are those of the 20 s scenario. *fine "
        "tracking*: the share of the window the runs spent in fine tracking; where |e| "
        "reaches delta_h the switch falls back to P, and the exact figure, which is the "
        "fine-tracking loop's, no longer applies. (!) marks a window that is still not "
        "settled, or whose runs spent under 99 % of it in fine tracking. "
        "exact_vs_simulated.csv has every number, including the ringing time constants "
        "and the estimate over the scenario's own window; exact_vs_simulated.png shows the "
        "agreement.\n\n"
        "![exact against simulated](exact_vs_simulated.png)\n\n"
    )


def write_analysis_set(aset: AnalysisSet, out_dir: str | Path) -> list[Path]:
    """Write the four parts of the set under ``out_dir``; returns the files."""
    out = Path(out_dir)
    csv_text, md = comparison_tables(aset.cells)
    files = [
        atomic_write_text(out / "stationary" / "exact_vs_simulated.csv", csv_text),
        atomic_write_text(
            out / "stationary" / "exact_vs_simulated.md", stationary_intro(aset.seeds) + md
        ),
        plot_exact_vs_simulated(aset.cells, out / "stationary" / "exact_vs_simulated.png"),
    ]
    files += write_frequency_report(list(aset.frequency), out / "frequency")
    files.append(
        atomic_write_json(out / "frequency" / "margins.json", [a.summary() for a in aset.frequency])
    )
    if aset.bands:
        files += write_bands_report(list(aset.bands), out / "bands", aset.dt)
    robust = out / "robust"
    files += write_robust_report(list(aset.robust), robust)
    files.append(atomic_write_json(robust / "robust.json", [r.to_dict() for r in aset.robust]))
    files.append(write_run_file(robust, "analyze report", {r.label: r.wall_s for r in aset.robust}))
    return files
