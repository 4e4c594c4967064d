"""Valid files of every kind the toolbox reads, for the bad-input and fuzz tests to break.

Each is either a shipped file's text or a document the toolbox itself writes (a gain set made
by ``make_gainset``, a wind record with a 0.1 s step), so a test that mutates it starts from
something every loader accepts.
"""

from __future__ import annotations

import json
from functools import cache
from typing import Any

import numpy as np

from lct_opt.io.atomic import dumps
from lct_opt.io.resources import data_file


@cache
def shipped_text(kind: str, name: str) -> str:
    """The text of a shipped data file."""
    return data_file(kind, name).read_text(encoding="utf-8")


@cache
def gainset_text() -> str:
    """A hinf+lqrdob gain set as ``lct-opt tune`` writes it, for the shipped model."""
    from lct_opt.controllers.gains import load_gains
    from lct_opt.loop.setup import default_hinf
    from lct_opt.model.params import load_model
    from lct_opt.tuning.gainfile import Scores, make_gainset

    model = load_model()
    gains = load_gains().replace(L2=7.5e6, R=5.1e9)
    sc = Scores((0, 1), {"v15-a6": (2.5, 2.25)})
    held = Scores((100, 101), {"v15-a6": (2.75, 3.0)})
    gs = make_gainset(
        controller="hinf+lqrdob",
        gains=gains,
        model=model,
        scenarios=["v15-a6"],
        dt=1e-3,
        feedback=default_hinf(model),
        train=sc,
        heldout=held,
        baseline_gains=load_gains(),
        baseline_train=Scores((0, 1), {"v15-a6": (10.5, 11.0)}),
        baseline_heldout=Scores((100, 101), {"v15-a6": (10.25, 10.75)}),
        spec_hash="0" * 64,
        spec_file="lct_opt:data/tuning/dob_cpc.toml",
        optimizer={"method": "two-stage", "seed": 1},
    )
    return dumps(gs.to_dict()) + "\n"


def gainset_doc() -> dict[str, Any]:
    """A fresh copy of :func:`gainset_text`, parsed."""
    return json.loads(gainset_text())


def wind_csv(step: float = 0.1, horizon: float = 21.0) -> str:
    """A wind-speed record (t in s, v in m/s) covering ``horizon`` s at ``step`` s."""
    t = np.arange(0.0, horizon + step / 2, step)
    v = 15.0 + 2.0 * np.sin(0.7 * t)
    return "t,v\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, v, strict=True))
