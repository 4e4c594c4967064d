"""Figure styles: every label of a figure looks different, each controller keeps its colour."""

from __future__ import annotations

from lct_opt.report.styles import CONTROLLER_COLORS, controller_styles, series_colors

SWEEP = [
    ("p", "p"),
    ("hinf", "hinf"),
    ("p+lqrdob", "p+lqrdob"),
    ("hinf+lqrdob", "hinf+lqrdob"),
    ("hinf+lqrdob tuned", "hinf+lqrdob"),
    ("hinf+lqrdob robust", "hinf+lqrdob"),
]
"""The shipped default sweep's entries (results/sweeps/default): three H-inf+LQR-DOB labels."""


def test_every_label_gets_its_own_colour_and_the_controllers_keep_theirs():
    looks = controller_styles(SWEEP)
    assert list(looks) == [lab for lab, _ in SWEEP]
    colors = [s.color for s in looks.values()]
    assert len(set(colors)) == len(colors)  # the tolerance figure drew three reds before
    for lab, ctrl in SWEEP[:4]:
        assert looks[lab].color == CONTROLLER_COLORS[ctrl] and looks[lab].ls == "-"
    # later entries of one controller also differ in line style and marker
    h = [looks[lab] for lab, c in SWEEP if c == "hinf+lqrdob"]
    assert len({s.ls for s in h}) == 3 and len({s.marker for s in h}) == 3
    assert "^" not in {s.marker for s in looks.values()}  # reserved for "beyond the grid"


def test_repeated_labels_keep_their_first_style_and_series_colours_differ():
    looks = controller_styles([("a", "p"), ("a", "p"), ("b", "p")])
    assert list(looks) == ["a", "b"] and looks["a"] != looks["b"]
    c = series_colors(["1000 Hz", "500 Hz", "250 Hz", "200 Hz"])
    assert len(set(c.values())) == 4
