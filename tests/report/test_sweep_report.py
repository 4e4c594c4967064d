"""The sweep report on small synthetic grids: exact headline sentences, sections, no simulation.

Each document is built directly from the typed records of lct_opt.studies.sweep.results with
chosen RMS values, so the expected sentences are worked out by hand from those values (the
arithmetic is in the comments). Nothing is simulated.
"""

from __future__ import annotations

import pytest

from lct_opt.loop.simulator import SimOptions
from lct_opt.report.sweep.headline import headline
from lct_opt.report.sweep.page import write_report
from lct_opt.studies.sweep.results import (
    BaseScenarioRecord,
    CellRecord,
    ControllerRecord,
    GridAxes,
    Provenance,
    SpecRecord,
    SweepDocument,
)

REASON = "|e| exceeded 30 deg or a state became non-finite"
"""The simulator's divergence reason (lct_opt.loop.simulator)."""

SEEDS = (0, 1)


def _cell(label: str, v: float, a: float, rms: float | None) -> CellRecord:
    """A grid cell whose two seeds both score ``rms`` arcsec; None: the first seed diverged."""
    div = rms is None
    return CellRecord(
        key=f"{label}-{v:g}-{a:g}",
        kind="grid",
        label=label,
        controller=label,
        mean_speed=v,
        gust_amplitude=a,
        param=None,
        value=None,
        sweep=None,
        seeds=SEEDS,
        rms_arcsec=(None, None) if div else (rms, rms),
        max_abs_arcsec=(None, None) if div else (2 * rms, 2 * rms),
        diverged=(div, False),
        n_diverged=int(div),
        reason=REASON if div else "",
        mean_rms_arcsec=None if div else rms,
        std_rms_arcsec=None if div else 0.0,
        sat_fraction=(0.0, 0.0),
        spectral_radius=0.99,
        gain_set="0" * 64,
        retuned=None,
    )


def document(
    speeds: tuple[float, ...], gusts: tuple[float, ...], rms: dict[str, list[list[float | None]]]
) -> SweepDocument:
    """A sweep document with RMS ``rms[controller][gust index][speed index]``, arcsec."""
    cells = [
        _cell(label, v, a, grid[i][j])
        for label, grid in rms.items()
        for i, a in enumerate(gusts)
        for j, v in enumerate(speeds)
    ]
    base = BaseScenarioRecord("v15-a6", "1" * 64, 0.001, 20.0, (10.0, 20.0), 10.0, 1005, "x")
    prov = Provenance(
        model_hash="2" * 64,
        model_file="lct_opt/data/lct_azimuth.toml",
        calibration_file="",
        spec_hash="3" * 64,
        spec_file="synthetic.toml",
        package_version="0",
        numerics_hash="4" * 64,
        numerics_files=(),
        libraries={},
        cache_schema=1,
        base_scenario=base,
        seeds=SEEDS,
        seeding="",
        sim_options=SimOptions(keep_traces=False),
        requirement_arcsec=3.0,
    )
    return SweepDocument(
        name="synthetic",
        spec=SpecRecord("synthetic.toml", "3" * 64, ""),
        axes=GridAxes(speeds, gusts, SEEDS, {"mean_speed": "m/s"}),
        controllers=tuple(ControllerRecord(k, k, "default", False) for k in rms),
        param_sweeps=(),
        gain_sets={},
        provenance=prov,
        cells=tuple(cells),
    )


PAPER_GRID = ((10.0, 15.0, 20.0), (2.0, 6.0))
"""2 gusts x 3 mean speeds, m/s: six of the paper's nine cases are grid points."""

OFF_GRID = ((5.0, 7.0, 9.0), (1.0, 3.0))
"""2 x 3 with none of the paper's cases."""


def test_headline_on_a_grid_with_six_of_the_paper_cases():
    doc = document(
        *PAPER_GRID,
        {
            # meets 3" only at (10, 2): 1 of 6 = 17 %; at the paper's (10, 2) only
            "p": [[2.5, 4.0, 8.0], [3.5, 6.0, 12.0]],
            # meets at 5 of 6 (83 %): the whole 2 m/s row, up to 15 m/s with 6 m/s gusts
            "p+lqrdob": [[0.5, 1.0, 2.0], [1.0, 2.5, 3.5]],
        },
    )
    sentences, rows = headline(doc)
    # reductions 100 (1 - r / p): 80, 75, 75, 71.4, 58.3, 70.8 %; median (71.4 + 75) / 2
    assert sentences == [
        "P+LQR-DOB meets the 3 arcsec requirement on the most of the grid: 5 of 6 wind cases "
        "(83 %); it holds at every mean speed on the grid with 2 m/s gusts; up to 15 m/s mean "
        "with 6 m/s gusts.",
        "Of the 6 wind cases, the others meet it at 1 (17 %) with P.",
        "At the paper's cases on this grid ((10, 2), (10, 6), (15, 2), (15, 6), (20, 2) and "
        "(20, 6); 6 of nine), 3 arcsec is met by: P 1 of 6; P+LQR-DOB 5 of 6 (the paper: P "
        "none, H-inf+LQR-DOB all but (20, 6)).",
        "Median RMS reduction against P over the grid: P+LQR-DOB 73 % (the paper claims over "
        "90 % for H-inf+LQR-DOB).",
    ]
    assert [(r.label, r.meets_3, r.meets_10, r.paper_3, r.paper_n) for r in rows] == [
        ("P", 1, 5, 1, 6),
        ("P+LQR-DOB", 5, 6, 5, 6),
    ]
    middle = ((1 - 1.0 / 3.5) + (1 - 1.0 / 4.0)) / 2  # at (10, 6) and (15, 2)
    assert rows[1].median_reduction == pytest.approx(100 * middle, rel=1e-12)


def test_headline_single_controller_off_the_paper_cases_with_a_divergence():
    doc = document(
        *OFF_GRID,
        {
            # 1 m/s row: meets at 5 and 9 m/s, diverged at 7 m/s (so "up to 5");
            # 3 m/s row: meets only at 7 m/s (not at the lowest speed)
            "hinf+lqrdob": [[2.0, None, 2.9], [3.5, 2.8, 5.0]],
        },
    )
    sentences, rows = headline(doc)
    assert sentences == [
        "H-inf+LQR-DOB meets the 3 arcsec requirement at 3 of 6 wind cases (50 %); it holds up "
        "to 5 m/s mean with 1 m/s gusts; at 1 of 3 mean speeds but not at 5 m/s mean with "
        "3 m/s gusts.",
        f"H-inf+LQR-DOB diverged at 1 of 6 wind cases ({REASON}): hatched in the figures, "
        "never shown as a number.",
    ]
    assert rows[0].paper_n == 0 and rows[0].median_reduction is None


def test_headline_when_nothing_meets_the_requirement():
    doc = document(
        *PAPER_GRID,
        {
            "p": [[4.0, 5.0, 6.0], [5.0, 6.0, 8.0]],
            "hinf": [[8.0, 10.0, 12.0], [10.0, 12.0, 16.0]],  # twice P: -100 % everywhere
        },
    )
    sentences, _ = headline(doc)
    assert sentences == [
        "No controller meets the 3 arcsec requirement anywhere on the grid (10–20 m/s mean, "
        "2–6 m/s gusts).",
        "At the paper's cases on this grid ((10, 2), (10, 6), (15, 2), (15, 6), (20, 2) and "
        "(20, 6); 6 of nine), 3 arcsec is met by: P 0 of 6; H-inf 0 of 6 (the paper: P none, "
        "H-inf+LQR-DOB all but (20, 6)).",
        "Median RMS reduction against P over the grid: H-inf -100 % (the paper claims over "
        "90 % for H-inf+LQR-DOB).",
    ]


def test_headline_one_wind_case_with_a_tie():
    doc = document((15.0,), (6.0,), {"p": [[2.0]], "p+lqrdob": [[1.0]]})
    sentences, _ = headline(doc)
    assert sentences == [
        "P and P+LQR-DOB meet the 3 arcsec requirement on the most of the grid: 1 of 1 wind "
        "case (100 %) each; P holds it at 15 m/s mean with 6 m/s gusts.",
        "Of the one wind case, the others meet it at 1 (100 %) with P+LQR-DOB.",
        "At the paper's case on this grid ((15, 6); 1 of nine), 3 arcsec is met by: P 1 of 1; "
        "P+LQR-DOB 1 of 1 (the paper: P none, H-inf+LQR-DOB all).",
        "Median RMS reduction against P over the grid: P+LQR-DOB 50 % (the paper claims over "
        "90 % for H-inf+LQR-DOB).",
    ]


def test_single_controller_one_row_nothing_passes():
    doc = document((5.0, 10.0), (6.0,), {"p": [[3.0, 9.0]]})  # 3.0 is not below 3 arcsec
    sentences, _ = headline(doc)
    assert sentences == [
        "P does not meet the 3 arcsec requirement anywhere on the grid (5–10 m/s mean, 6 m/s "
        "gusts).",
        # (10, 6) is one of the paper's cases, where its H-inf+LQR-DOB meets 3"
        "At the paper's case on this grid ((10, 6); 1 of nine), 3 arcsec is met by: P 0 of 1 "
        "(the paper: P none, H-inf+LQR-DOB all).",
    ]


def test_report_of_a_synthetic_grid_numbers_only_its_sections(tmp_path):
    doc = document(*OFF_GRID, {"hinf+lqrdob": [[2.0, None, 2.9], [3.5, 2.8, 5.0]]})
    doc.write(tmp_path / "results.json")
    files = write_report(tmp_path)
    md = files.markdown.read_text(encoding="utf-8")
    sections = [line for line in md.splitlines() if line.startswith("## ")]
    # no P: no reduction section; no parameter sweeps: the rest is numbered without gaps
    assert sections == [
        "## 1. RMS over the wind grid",
        "## 2. The largest wind each controller tolerates",
        "## 3. Gain sets used",
        "## 4. Provenance",
    ]
    assert (
        "RMS of r − θ_A over 10–20 s in arcsec, mean over 2 seeds; 3 mean speeds (5–9 m/s) × "
        "2 gust amplitudes (1–3 m/s); requirement 3 arcsec RMS." in md
    )
    assert all(f"- {s}" in md for s in files.headline)
    assert [p.name for p in files.csv] == ["cells.csv", "tolerance.csv"]
    assert len(files.csv[0].read_text().splitlines()) == 1 + 6
    page = files.html.read_text(encoding="utf-8")
    assert page.count("data:image/png;base64,") == len(files.figures) == 2
