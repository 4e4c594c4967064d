"""The paper's protocol (seed §4.2 A) and the comparison's seeds."""

from __future__ import annotations

import argparse

import pytest

from lct_opt.cli import main as cli_main
from lct_opt.cli.common import EXIT_USAGE, seed_list
from lct_opt.controllers.gains import GainSet
from lct_opt.model.paper import PROTOCOL_FIXED
from lct_opt.model.params import load_model
from lct_opt.studies.protocol import PROTOCOL_SPEC, protocol_base
from lct_opt.tuning.gainfile import Scores, make_gainset
from lct_opt.tuning.spec import load_tuning_spec


def test_protocol_tunes_L_lambda_R_and_holds_the_rest():
    spec = load_tuning_spec(PROTOCOL_SPEC)
    assert set(spec.names) == {"L2", "lam", "R"}
    base = protocol_base(GainSet(Q=3.0, k_b=2.0, k_f=0.5, delta_h=0.3))
    # seed §4.2 A: Q = 15, k_b = k_f = 1, delta_h = 0.1 for all cases
    assert (base.Q, base.k_b, base.k_f, base.delta_h) == (15.0, 1.0, 1.0, 0.1)
    assert PROTOCOL_FIXED == {"Q": 15.0, "k_b": 1.0, "k_f": 1.0, "delta_h": 0.1}


def test_seed_lists():
    assert seed_list("100-103") == (100, 101, 102, 103)
    assert seed_list("5,7,9") == (5, 7, 9)
    assert seed_list("42") == (42,)
    for bad in ("3-1", "1,1", "-2", "a"):
        with pytest.raises(argparse.ArgumentTypeError):
            seed_list(bad)


def test_compare_refuses_the_training_seeds_of_tuned_sets(tmp_path, capsys):
    model = load_model()
    one = Scores((0, 1), {"v10-a2": (1.0, 1.0)})
    gs = make_gainset(
        controller="p+lqrdob",
        gains=GainSet(),
        model=model,
        scenarios=["v10-a2"],
        dt=1e-3,
        feedback=None,
        train=one,
        heldout=one,
        baseline_gains=GainSet(),
        baseline_train=one,
        baseline_heldout=one,
    )
    gs.write(tmp_path / "gains" / "v10-a2.json")
    code = cli_main.main(
        [
            "compare",
            "--tuned",
            str(tmp_path / "gains"),
            "--seeds",
            "0-3",
            "--no-figures",
            "--out",
            str(tmp_path / "cmp"),
        ]
    )
    assert code == EXIT_USAGE
    err = capsys.readouterr().err
    assert "training seeds" in err and "[0, 1]" in err
