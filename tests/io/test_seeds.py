"""The seed grammar shared by the command line and the provenance written into files."""

from __future__ import annotations

import pytest

from lct_opt.io.seeds import parse_seeds, seed_text


@pytest.mark.parametrize(
    ("text", "seeds"),
    [
        ("7", (7,)),
        ("100-103", (100, 101, 102, 103)),
        ("1,3,5", (1, 3, 5)),
        ("1-3,7,9-10", (1, 2, 3, 7, 9, 10)),
    ],
)
def test_parse_and_text_round_trip(text, seeds):
    assert parse_seeds(text) == seeds
    assert seed_text(seeds) == text
    assert parse_seeds(seed_text(seeds)) == seeds


@pytest.mark.parametrize("text", ["", "a", "5-3", "1,1", "-2", "1-2,2"])
def test_bad_seed_text_names_the_grammar(text):
    with pytest.raises(ValueError, match="seeds"):
        parse_seeds(text)
