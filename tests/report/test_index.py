"""The results folder's index page: read from saved results only, links that exist, headline
sentences counted on the grid at hand, and the ``report`` command's two uses.

The results folder here is made in a temporary directory from hand-made results (a 3-wind,
2-controller comparison, a tuning summary, an embedded grid) plus one real frequency
analysis, so every expected count is known by construction.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest

from lct_opt.analysis.frequency import analyze_controller
from lct_opt.io.atomic import atomic_write_json
from lct_opt.loop.setup import setup_controller
from lct_opt.model.params import load_model
from lct_opt.report.compare import write_comparison
from lct_opt.report.embedded import write_embedded
from lct_opt.report.figures import plt, save_figure
from lct_opt.report.frequency import write_frequency_report
from lct_opt.report.index import write_index
from lct_opt.report.tuning import CSV_COLUMNS
from lct_opt.studies.compare import CellResult, ComparisonResult
from lct_opt.studies.embedded import EmbeddedCell

REPO = Path(__file__).resolve().parents[2]

MEANS = {
    ("w1", "p"): 5.0,
    ("w1", "p+lqrdob"): 1.0,
    ("w2", "p"): 2.5,
    ("w2", "p+lqrdob"): 2.0,
    ("w3", "p"): 9.0,
    ("w3", "p+lqrdob"): math.nan,  # diverged
}
"""Mean RMS per (wind, controller), arcsec: P meets 3" at 1 of 3, P+LQR-DOB at 2 of 3."""


class _Images(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.src: list[str] = []
        self.href: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.src.append(a["src"])
        if tag == "a" and not a.get("href", "#").startswith("#"):
            self.href.append(a["href"])


def _png(path: Path) -> None:
    fig, ax = plt.subplots(figsize=(2, 1))
    ax.plot([0, 1], [0, 1])
    save_figure(fig, path)


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("results")
    cells = {k: CellResult(k[0], k[1], [v, v], [math.isnan(v)] * 2) for k, v in MEANS.items()}
    cmp = ComparisonResult(cells, ["w1", "w2", "w3"], ["p", "p+lqrdob"], [0, 1], 0.0)
    write_comparison(cmp, [], root / "compare")
    _png(root / "compare" / "error_traces_a2.png")
    rows = [
        ("w1", "w1", 5.0, 1.0, -80.0, True, 0.9),
        ("w2", "w2", 4.0, 3.5, -12.5, False, 3.4),
    ]
    (root / "gains").mkdir()
    (root / "gains" / "summary.csv").write_text(
        ",".join(CSV_COLUMNS) + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n"
    )
    model = load_model()
    emb = [
        EmbeddedCell(
            "w1", "w1", "hinf+lqrdob", 1000.0, 0, False, 2.0, "ok", (100,), 0.99, 0.0, 1.0, 0.0
        ),
        EmbeddedCell(
            "w1", "w1", "hinf+lqrdob", 200.0, 0, True, 2.5, "ok", (100,), 0.99, 0.0, 1.0, 0.0
        ),
        EmbeddedCell(
            "w1", "w1", "hinf+lqrdob", 200.0, 18, True, 50.0, "ok", (100,), 0.99, 0.0, 0.5, 0.4
        ),
    ]
    write_embedded(emb, root / "embedded", model)
    an = [analyze_controller(setup_controller("p", model=model), model)]
    write_frequency_report(an, root / "analysis" / "frequency")
    atomic_write_json(root / "analysis" / "frequency" / "margins.json", [a.summary() for a in an])
    return root


def test_index_counts_on_the_grid_at_hand_and_links_only_what_exists(results):
    files = write_index(results)
    text = files.html.read_text()
    head = " ".join(files.headline)
    assert 'P meets 3" in 1 of 3 winds' in head
    assert 'P+LQR-DOB meets 3" in 2 of 3 winds' in head
    assert 'meets 3" in 1 of 2 winds on held-out seeds, lower RMS than its start in 2 of 2' in head
    assert "slowest rate that meets it is 200 Hz" in head
    assert "Margins: all 1 default loops are stable." in head
    assert files.sections == ("compare", "gains", "analysis", "embedded")
    parser = _Images()
    parser.feed(text)
    assert parser.src, "the page shows figures"
    for src in parser.src + parser.href:
        assert not src.startswith(("data:", "/", "file:", "http")), src
        assert (results / src).is_file(), src
    assert str(results) not in text  # no absolute paths
    assert "diverged" in text  # the P+LQR-DOB cell at w3
    assert {p.name for p in files.images} >= {"error_traces_a2.png", "rate_resolution.png"}


def test_report_all_and_report_dir_share_the_command(results, tmp_path, capsys):
    from lct_opt.cli.sweep import register

    ap = argparse.ArgumentParser(prog="lct-opt")
    register(ap.add_subparsers(dest="command", required=True))
    args = ap.parse_args(["report", "--all", "--out", str(results)])
    assert args.func(args) == 0
    assert (results / "index.html").is_file()
    assert "index:" in capsys.readouterr().out
    args = ap.parse_args(["report"])
    assert args.func(args) == 2
    assert "--all" in capsys.readouterr().err
    out = tmp_path / "page"
    args = ap.parse_args(["report", "--all", str(results), "--out", str(out)])
    assert args.func(args) == 0
    parser = _Images()
    parser.feed((out / "index.html").read_text())
    assert all((out / s).is_file() for s in parser.src)  # links relative to the page


@pytest.mark.skipif(shutil.which("chromium") is None, reason="no Chromium")
def test_screenshot_script_passes_and_finds_a_broken_image(results, tmp_path):
    write_index(results)
    script = REPO / "scripts" / "screenshot_report.py"
    png = tmp_path / "index.png"
    ok = subprocess.run(
        [sys.executable, str(script), str(results), str(png), "--height", "1200"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert ok.returncode == 0, ok.stderr
    assert png.read_bytes()[:4] == b"\x89PNG" and " 0 broken" in ok.stderr
    bad = results / "broken.html"
    bad.write_text("<html><body><img src='missing.png'></body></html>")
    try:
        fail = subprocess.run(
            [sys.executable, str(script), str(bad), str(tmp_path / "b.png")],
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        bad.unlink()
    assert fail.returncode == 1
    assert "missing file: missing.png" in fail.stderr
    assert "the browser could not load" in fail.stderr
