"""Pareto fronts: the points a spec traces, the front's files, and its report section.

Nothing is tuned here: the fronts are written by hand (values chosen, not computed), and the
section must show exactly them.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from lct_opt.tuning.constraint_spec import ParetoSpec
from lct_opt.tuning.pareto import ParetoFront, ParetoPoint, load_front, point_specs
from lct_opt.tuning.spec import load_tuning_spec


def test_points_keep_the_ensemble_ratio_and_add_the_noise_on_the_bits_front():
    spec = load_tuning_spec("dob_cpc_constrained")
    c = spec.constraints.with_bound("modulus_margin", 0.5, 0.25)  # ensemble at half
    pts = point_specs(
        dataclasses.replace(spec, constraints=c, pareto=ParetoSpec((0.4, 0.6), (18,), 30))
    )
    assert [(a, v) for a, v, _ in pts] == [
        ("modulus_margin", 0.4),
        ("modulus_margin", 0.6),
        ("encoder_bits", 18.0),
    ]
    mm = pts[1][2].constraints.bound("modulus_margin")
    assert (mm.nominal, mm.ensemble) == (0.6, pytest.approx(0.3))
    bits = pts[2][2].constraints
    assert bits.encoder_bits == 18 and bits.encoder_in_objective and bits.bound("encoder") is None
    assert all(p[2].optimizer.global_evals == 30 for p in pts)


def test_margin_front_only_without_the_stationary_objective():
    spec = load_tuning_spec("dob_cpc_constrained")
    sim = dataclasses.replace(spec, objective="mean")
    assert {a for a, _, _ in point_specs(sim)} == {"modulus_margin"}


FRONT = ParetoFront(
    "dob_cpc_constrained.toml",
    "ab" * 32,
    "hinf+lqrdob",
    ("v10-a2", "v20-a10"),
    (
        ParetoPoint("modulus_margin", 0.4, True, 0.30, 0.41, 0.62, math.nan, "pareto/a.json"),
        ParetoPoint(
            "modulus_margin",
            0.7,
            False,
            math.nan,
            math.nan,
            math.nan,
            math.nan,
            "",
            "no feasible point: x",
        ),
        ParetoPoint("encoder_bits", 16.0, True, 2.9, 3.4, 0.55, 2.6, "pareto/b.json"),
    ),
)


def test_front_files_round_trip(tmp_path):
    files = FRONT.write(tmp_path)
    assert [f.name for f in files] == ["pareto.json", "pareto_modulus.csv", "pareto_bits.csv"]
    back = load_front(tmp_path)
    assert back.points[0] == FRONT.points[0] and not back.points[1].feasible
    assert math.isnan(back.points[1].objective)
    lines = (tmp_path / "pareto_modulus.csv").read_text().splitlines()
    assert lines[0].startswith("modulus_margin,feasible,objective")
    assert lines[1].split(",")[:3] == ["0.4", "True", "0.3"] and lines[2].split(",")[2] == ""


def test_sweep_report_shows_the_fronts(tmp_path):
    from lct_opt.report.sweep.page import write_report
    from tests.report.test_sweep_report import OFF_GRID, document

    doc = document(*OFF_GRID, {"hinf+lqrdob": [[2.0, None, 2.9], [3.5, 2.8, 5.0]]})
    doc.write(tmp_path / "results.json")
    FRONT.write(tmp_path / "fronts")
    files = write_report(tmp_path, pareto=tmp_path / "fronts")
    md = files.markdown.read_text(encoding="utf-8")
    sections = [line for line in md.splitlines() if line.startswith("## ")]
    assert "## 3. Pareto fronts of the constrained tuning" in sections
    assert sections[-1] == "## 5. Provenance"
    assert "| 0.4 | yes | 0.3 | 0.41 | 0.62 | — | pareto/a.json |" in md
    assert "| 16 | yes | 2.9 | 3.4 | 0.55 | 2.6 | pareto/b.json |" in md
    assert (tmp_path / "pareto.png").is_file()
    assert files.html.read_text(encoding="utf-8").count("data:image/png;base64,") == 3
